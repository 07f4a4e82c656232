"""What the recorder's chunk compression buys and costs, on real lockstep runs of
stochastic-preview-hil: bag size and the recorder's CPU per sample, with and without
compression, in alternating runs (this VM's speed drifts). The analysis time of each bag
(streamed) too. Appended to RESULTS.md.

Command: ``bench/run_bench --bags [--seconds 120] [--pairs 2]`` (a pair of 120 s runs takes
about 2.5 minutes here)."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

import results  # noqa: E402

from hil_tools.analysis import _analyze_streaming  # noqa: E402
from hil_tools.orchestrator import Run  # noqa: E402
from hil_tools.scenario import apply_overrides, named  # noqa: E402


def one(seconds: float, compression: str, out: Path) -> dict:
    sc = apply_overrides(
        named("stochastic-preview-hil"), [f"duration_s={seconds}", f"bag_compression={compression}"]
    )
    res = Run(sc, out, progress=False).execute()
    timing = json.loads((out / "timing.json").read_text())
    size = sum(f.stat().st_size for f in (out / "bag").iterdir())
    t0 = time.monotonic()
    m = _analyze_streaming(out)
    return {
        "compression": compression,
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
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            for c in ("none", "zstd"):
                rows.append(one(args.seconds, c, Path(tmp) / f"{i}-{c}"))
                print(rows[-1], flush=True)
    lines = [
        "",
        f"## Bag compression, {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"Command: `bench/run_bench --bags --seconds {args.seconds:g} --pairs {args.pairs}`; "
        f"stochastic-preview-hil, lockstep, {args.seconds:g} s, alternating runs",
        "",
        "| compression | status | real-time factor | bag [MB] | MB per hour | recorder CPU "
        "[us/sample] | streamed analysis [s] | complete |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['compression']} | {r['status']} | {r['rtf']:.2f} | {r['bytes'] / 1e6:.1f} | "
            f"{r['bytes_per_s'] * 3600 / 1e6:.0f} | {r['cpu_us']} | {r['analysis_s']:.2f} | "
            f"{r['complete']} |"
        )
    by = {c: [r for r in rows if r["compression"] == c] for c in ("none", "zstd")}
    ratio = sum(r["bytes"] for r in by["none"]) / sum(r["bytes"] for r in by["zstd"])
    cpu = {c: sum(r["cpu_us"] for r in v) / len(v) for c, v in by.items()}
    more = cpu["zstd"] / cpu["none"] - 1
    lines += [
        "",
        f"Size: zstd bags are 1/{ratio:.2f} of the uncompressed ones; recorder CPU per sample "
        f"{cpu['zstd']:.0f} us against {cpu['none']:.0f} us ({more:+.1%}).",
    ]
    results.append(lines)


if __name__ == "__main__":
    sys.exit(main())
