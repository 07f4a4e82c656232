"""The machine's own wake-up latency floor at 1 kHz (a cyclictest-like loop in Python).

One SCHED_FIFO thread sleeps to absolute due times ``t0 + k * 1 ms`` on CLOCK_MONOTONIC
(clock_nanosleep, TIMER_ABSTIME) and records how late it wakes; nothing else runs. It is the
best a node of the graph could do on this machine: a release delay above this is the graph's,
below it no node can go. Also the CPU time the host stole during the run (/proc/stat).
The floor itself is ``hil_tools.machine.rtcheck.floor`` (``measure`` here is it, unpinned), the one
that ``scripts/rt_check`` reports.

    python bench/machine_latency.py [--seconds 60] [--priority 20] [--cpu-latency] [--out F]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from hil_tools.machine.rtcheck import cpu_seconds, floor

__all__ = ["cpu_seconds", "floor", "measure", "speed_index", "spin_gaps"]


def speed_index(steps: int = 20_000) -> float:
    """The machine's speed right now: microseconds per step of the quarter car as the plant's
    core stepped it before issue 22 (numpy, ``Ad @ x + Bd @ u`` and ``C @ x + D @ u``;
    single-threaded, lower is faster), kept so that the index stays comparable with the
    earlier benches. This VM's speed varies from minute to minute, and the graph's real-time
    factor with it."""
    import numpy as np

    from quarter_car_sim.models.quarter_car import QuarterCar, QuarterCarParams, StrutMode

    qc = QuarterCar(QuarterCarParams(), StrutMode("hil"))

    def step(x: np.ndarray, r0: float, r1: float) -> np.ndarray:
        x = qc.step(x, np.array([0.5 * (r0 + r1), 0.0, 0.0]))
        qc.output(x, np.array([r1, 0.0, 0.0]))
        return x

    x = np.zeros(4)
    for k in range(2000):  # warm-up
        x = step(x, 1e-3 * (k % 7), 1e-3 * (k % 5))
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(steps // 5):
            x = step(x, 1e-3 * (k % 7), 1e-3 * (k % 5))
        times.append((time.perf_counter() - t0) / (steps // 5) * 1e6)
    return sorted(times)[2]


def spin_gaps(seconds: float, cpu: int = 0, gap_ns: int = 200_000) -> dict:
    """A thread that only reads CLOCK_MONOTONIC in a loop (normal scheduling, pinned to
    ``cpu``) on an otherwise idle machine: every gap of ``gap_ns`` or more between two reads is
    time the vCPU did not run this thread (with nothing else runnable: the host's doing)."""
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpu})
    gaps = []
    try:
        now = time.monotonic_ns
        last = now()
        end = last + int(seconds * 1e9)
        while last < end:
            t = now()
            if t - last >= gap_ns:
                gaps.append(t - last)
            last = t
    finally:
        os.sched_setaffinity(0, old)
    g = np.array(gaps, dtype=np.float64) / 1e3
    return {
        "seconds": seconds,
        "cpu": cpu,
        "gaps": int(g.size),
        "lost_s": float(g.sum() / 1e6),
        "max_gap_us": float(g.max()) if g.size else 0.0,
        "gaps_over_10ms": int((g >= 10_000).sum()),
    }


def measure(seconds: float, priority: int, period_ns: int = 1_000_000) -> dict:
    """The floor, unpinned: ``hil_tools.machine.rtcheck.floor`` (scripts/rt_check's; one code)."""
    return floor(seconds, priority, period_ns=period_ns)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--priority", type=int, default=20)
    ap.add_argument(
        "--cpu-latency",
        action="store_true",
        help="hold a 0 us /dev/cpu_dma_latency request, as the orchestrator does",
    )
    ap.add_argument("--out", type=Path, help="append a section to this Markdown file")
    args = ap.parse_args()
    from hil_tools.machine.realtime import CpuLatencyRequest

    req = CpuLatencyRequest(enabled=args.cpu_latency)
    held = req.reason
    try:
        r = measure(args.seconds, args.priority)
    finally:
        req.release()
    r["cpu_dma_latency"] = held
    print(r)
    spin = spin_gaps(min(args.seconds, 10.0))
    print(spin)
    if args.out:
        text = (
            f"\n* {args.seconds:.0f} s, SCHED_FIFO {r['sched_fifo']} (priority "
            f"{args.priority}), CPU latency request: {held}: wake-up late by p50 "
            f"{r['p50_us']:.0f} / p99 {r['p99_us']:.0f} / p99.9 {r['p999_us']:.0f} / max "
            f"{r['max_us']:.0f} us; {r['over_200us']} wake-ups 200 us or more late, "
            f"{r['over_1ms']} 1 ms or more (of {r['samples']}); the machine meanwhile: "
            f"{r['busy_cpu_s']:.1f} CPU-s busy, {r['steal_s']:.2f} s stolen in "
            f"{r['wall_s']:.1f} s. A spinning thread on vCPU 0 for {spin['seconds']:.0f} s: "
            f"{spin['gaps']} gaps of 200 us or more, {spin['gaps_over_10ms']} of 10 ms or "
            f"more, {spin['lost_s']:.2f} s lost, the longest {spin['max_gap_us']:.0f} us\n"
        )
        with open(args.out, "a", encoding="utf-8") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
