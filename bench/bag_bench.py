"""What the recorder's chunk compression buys and costs, on real lockstep runs of
stochastic-preview-hil: bag size and the recorder's CPU per sample, with and without
compression, in alternating runs (this VM's speed drifts). The analysis time of each bag
(streamed) too. Appended to bench/HISTORY.md.

Command: ``bench/run_bench --bags [--seconds 120] [--pairs 2] [--variants none/full,zstd/full]``
(a pair of 120 s runs takes about 2.5 minutes here); a variant is ``bag_compression/bag_index``,
and every size is compared with the first variant's."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

import results  # noqa: E402

from hil_tools.analysis.runs import analyze_streaming  # noqa: E402
from hil_tools.run.orchestrator import Run  # noqa: E402
from hil_tools.run.scenario import apply_overrides, named  # noqa: E402


def one(seconds: float, variant: str, out: Path) -> dict:
    compression, index = variant.split("/")
    sc = apply_overrides(
        named("stochastic-preview-hil"),
        [f"duration_s={seconds}", f"bag_compression={compression}", f"bag_index={index}"],
    )
    res = Run(sc, out, progress=False).execute()
    timing = json.loads((out / "timing.json").read_text())
    size = sum(f.stat().st_size for f in (out / "bag").iterdir())
    t0 = time.monotonic()
    m = analyze_streaming(out)
    return {
        "compression": variant,
        "status": res.status,
        "rtf": timing.get("real_time_factor"),
        "bytes": size,
        "bytes_per_s": size / seconds,
        "cpu_us": timing.get("recorder_cpu_us_per_sample"),
        "analysis_s": time.monotonic() - t0,
        "complete": m.get("complete"),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--variants", default="none/full,zstd/full")
    args = ap.parse_args()
    variants = args.variants.split(",")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            for c in variants:
                rows.append(one(args.seconds, c, Path(tmp) / f"{i}-{c}"))
                print(rows[-1], flush=True)
    lines = [
        "",
        f"## Bag compression, {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"Command: `bench/run_bench --bags --seconds {args.seconds:g} --pairs {args.pairs} "
        f"--variants {args.variants}`; "
        f"stochastic-preview-hil, lockstep, {args.seconds:g} s, alternating runs",
        "",
        "| compression / index | status | real-time factor | bag [MB] | MB per hour | recorder CPU "
        "[us/sample] | streamed analysis [s] | complete |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['compression']} | {r['status']} | {r['rtf']:.2f} | {r['bytes'] / 1e6:.1f} | "
            f"{r['bytes_per_s'] * 3600 / 1e6:.0f} | {r['cpu_us']} | {r['analysis_s']:.2f} | "
            f"{r['complete']} |"
        )
    by = {c: [r for r in rows if r["compression"] == c] for c in variants}
    size = {c: sum(r["bytes"] for r in v) / len(v) for c, v in by.items()}
    cpu = {c: sum(r["cpu_us"] for r in v) / len(v) for c, v in by.items()}
    base = variants[0]
    lines.append("")
    for c in variants[1:]:
        lines.append(
            f"* {c}: 1/{size[base] / size[c]:.2f} of {base}; recorder CPU per sample "
            f"{cpu[c]:.0f} us against {cpu[base]:.0f} us ({cpu[c] / cpu[base] - 1:+.1%})"
        )
    results.append(lines)


if __name__ == "__main__":
    sys.exit(main())
