"""Analysis speed and memory: a 20 s run in memory (metrics, CSV, plots, model) and a long bag
streamed (metrics only). The long bag is synthesized: six loop topics at 1 kHz with realistic
messages, written as CDR by the recorder's own BagRecorder (compressed, checksummed chunks).

Usage: python bench/analysis_bench.py [--minutes 60]   (its section appended to bench/HISTORY.md)
"""

from __future__ import annotations

import argparse
import math
import resource
import struct
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
TYPES = {
    "road/preview": ("RoadPreview", 5),
    "quarter_car/state": ("QuarterCarState", 9),
    "actuator/command": ("ActuatorCommand", 2),
    "actuator/state": ("ActuatorState", 5),
    "rig/command": ("RigCommand", 2),
    "rig/feedback": ("RigFeedback", 3),
}
TAILS = {
    "road/preview": struct.pack("<d", 0.0) + struct.pack("<I", 0) * 3,
    "actuator/command": b"\x00\x00",
    "actuator/state": b"\x00\x00",
    "rig/feedback": b"\x00\x00\x00\x00",
}


def cdr(tick: int, vals: np.ndarray, tail: bytes) -> bytes:
    head = struct.pack(
        "<4siIIxxxx", b"\x00\x01\x00\x00", tick // 1000, (tick % 1000) * 1_000_000, 1
    )
    return head + struct.pack("<Q", tick) + vals.tobytes() + tail


def write_long_bag(path: Path, n: int, compression: str) -> None:
    """The bag as the recorder writes it (its BagRecorder: chunk compression and CRC, a chunk
    flushed every 250 samples)."""
    from hil_runtime.bagwriter import BagRecorder

    path.mkdir(parents=True)
    (path / "scenario.yaml").write_text(
        yaml.safe_dump(
            {
                "name": "long-synthetic",
                "duration_s": (n - 1) * 1e-3,
                "transient_s": 0.0,
                "nodes": {"road_preview": {"road": "stochastic"}},
            }
        )
    )
    rec = BagRecorder(
        path / "bag", [(t, f"airspring_msgs/msg/{m}") for t, (m, _) in TYPES.items()], compression
    )
    rng = np.random.default_rng(0)
    block = 10_000
    for k0 in range(0, n, block):
        noise = rng.standard_normal((block, 9))
        for i in range(min(block, n - k0)):
            k = k0 + i
            for t, (_, nf) in TYPES.items():
                rec.write(t, k * 1_000_000, cdr(k, noise[i, :nf], TAILS.get(t, b"")))
            if k % 250 == 249:
                rec.flush()
    rec.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--compression", default="zstd")
    args = ap.parse_args()
    from hil_tools.analysis.runs import analyze

    n = int(args.minutes * 60_000) + 1
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "long"
        t0 = time.monotonic()
        write_long_bag(run, n, args.compression)
        t_write = time.monotonic() - t0
        size = sum(f.stat().st_size for f in (run / "bag").iterdir())
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        t0 = time.monotonic()
        m = analyze([run], plots=False)[0]
        t_an = time.monotonic() - t0
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    lines = [
        "",
        f"## Long bag, streamed ({args.minutes:g} min at 1 kHz, six loop topics, "
        f"{args.compression} chunks)",
        "",
        f"Command: `bench/run_bench --long` (python bench/analysis_bench.py --minutes "
        f"{args.minutes:g} --compression {args.compression}); {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"* bag: {6 * n:,} messages, {size / 2**20:.0f} MiB (written in {t_write:.0f} s)",
        f"* analysis (streamed: {m.get('streamed', False)}): {t_an:.1f} s, "
        f"{6 * n / t_an / 1e6:.2f} M messages/s",
        f"* peak RSS of the process: {rss0 / 1024:.0f} MiB before, {rss1 / 1024:.0f} MiB "
        f"after (the bag is {size / 2**20:.0f} MiB; tick counts, 2 bytes per sample and "
        f"topic, take {12 * n / 2**20:.0f} MiB)",
        f"* result: {m['ticks']} ticks, missing {m['missing_ticks']}, "
        f"sigma ddz_B {m['body_acc_std_mps2']:.4f} (white noise of unit variance: 1)",
    ]
    text = "\n".join(lines) + "\n"
    with open(HERE / "HISTORY.md", "a") as fh:
        fh.write(text)
    print(text)
    assert math.isfinite(m["body_acc_std_mps2"])


if __name__ == "__main__":
    main()
