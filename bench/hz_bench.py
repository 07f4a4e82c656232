"""``ros2 topic hz`` on a 1 kHz loop topic, as an operator reads it (issue 23): N tries against
one real-time run (``--wiring multi``: one process per node, the wiring whose readers see
catch-up bursts; ``composed``: the default real-time wiring, one process), every fourth try
started while the graph is stalled for 0.4 s (SIGSTOP of its node processes, as when the host
takes the vCPUs), so that its window opens on the writers' catch-up burst. Each try's rate must
read 980-1 020 Hz.

Usage: python bench/hz_bench.py [--tries 20] [--wiring multi|composed] [--out FILE]
Writes the rates to the JSON file and prints one line per try and a summary.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

from hil_runtime.vocabulary import Wiring, values
from hil_tools.run.orchestrator import Run, ros_env
from hil_tools.run.procs import children, run_in_thread, stall, wait_progress
from hil_tools.run.scenario import apply_overrides, named

ROOT = Path(__file__).resolve().parents[1]
ROS2 = str(ROOT / "tools" / "ros2cli" / "ros2")
LOW, HIGH = 980.0, 1020.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tries", type=int, default=20)
    ap.add_argument("--wiring", choices=values(Wiring), default=Wiring.MULTI_PROCESS.value)
    ap.add_argument(
        "--out", type=Path, help="default bench/hz.json (multi-process), hz_composed.json"
    )
    args = ap.parse_args(argv)
    if args.out is None:
        name = "hz.json" if args.wiring == Wiring.MULTI_PROCESS else "hz_composed.json"
        args.out = ROOT / "bench" / name
    compose = "true" if args.wiring == Wiring.COMPOSED else "false"
    sc = apply_overrides(
        named("stochastic-skyhook-sim"),
        ["duration_s=900", "transient_s=0", "clock_mode=realtime", f"compose={compose}"],
    )
    out = Path(tempfile.mkdtemp(prefix="hz_bench_")) / "run"
    run = Run(sc, out, progress=False)
    th, _box = run_in_thread(run)
    tries: list[dict[str, object]] = []
    try:
        wait_progress(run)
        env = ros_env(int(json.loads((out / "manifest.json").read_text())["ros_domain_id"]))
        # the processes that compute the loop (composed: the one process of the graph)
        nodes = [c for p in run.procs if p.name != "sim_clock" for c in children(p.popen.pid)]
        for i in range(args.tries):
            stalled = i % 4 == 3
            hz = subprocess.Popen(
                [ROS2, "topic", "hz", "--reports", "1", "quarter_car/state"],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
            if stalled:  # the try's first samples come from the writers' catch-up
                t = threading.Thread(target=lambda: (time.sleep(2.5), stall(nodes, 0.4)))
                t.start()
            text, _ = hz.communicate(timeout=120)
            if stalled:
                t.join()
            m = re.search(r"average rate: ([\d.]+)", text)
            rate = float(m.group(1)) if m else None
            ok = rate is not None and LOW <= rate <= HIGH
            tries.append({"try": i + 1, "after_stall": stalled, "rate_hz": rate, "ok": ok})
            print(f"try {i + 1:2d}{' (stall)' if stalled else '        '}: {rate} Hz {ok}")
    finally:
        run._on_signal(signal.SIGINT, None)
        th.join(timeout=180)
    good = sum(bool(t["ok"]) for t in tries)
    summary = {
        "wiring": args.wiring,
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "tries": tries,
        "in_band": good,
        "of": len(tries),
        "band_hz": [LOW, HIGH],
    }
    args.out.write_text(json.dumps(summary, indent=2), encoding="utf-8")
    print(f"{good} of {len(tries)} tries read {LOW:.0f}-{HIGH:.0f} Hz -> {args.out}")
    return 0 if good == len(tries) else 1


if __name__ == "__main__":
    raise SystemExit(main())
