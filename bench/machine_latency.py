"""The machine's own wake-up latency floor at 1 kHz (a cyclictest-like loop in Python).

One SCHED_FIFO thread sleeps to absolute due times ``t0 + k * 1 ms`` on CLOCK_MONOTONIC
(clock_nanosleep, TIMER_ABSTIME) and records how late it wakes; nothing else runs. It is the
best a node of the graph could do on this machine: a release delay above this is the graph's,
below it no node can go. Also the CPU time the host stole during the run (/proc/stat).

    python bench/machine_latency.py [--seconds 60] [--priority 20] [--cpu-latency] [--out F]
"""
from __future__ import annotations

import argparse
import ctypes
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _stat() -> tuple[int, int]:
    """(busy, steal) jiffies of all CPUs."""
    with open("/proc/stat", encoding="ascii") as fh:
        f = [int(x) for x in fh.readline().split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = f[:8]
    return user + nice + system + irq + softirq, steal


def measure(seconds: float, priority: int, period_ns: int = 1_000_000) -> dict:
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    sleep = libc.clock_nanosleep
    sleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec),
                      ctypes.POINTER(_Timespec)]
    fifo = False
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            fifo = True
        except OSError as exc:
            print(f"SCHED_FIFO not applied: {exc}", file=sys.stderr)
    n = int(round(seconds * 1e9 / period_ns))
    late = np.empty(n, dtype=np.int64)
    ts = _Timespec()
    busy0, steal0 = _stat()
    wall0 = time.monotonic()
    t0 = time.monotonic_ns() + 10 * period_ns
    try:
        for k in range(n):
            due = t0 + k * period_ns
            ts.tv_sec, ts.tv_nsec = divmod(due, 1_000_000_000)
            sleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None)
            late[k] = time.monotonic_ns() - due
    finally:
        if fifo:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    busy1, steal1 = _stat()
    hz = os.sysconf("SC_CLK_TCK")
    us = late / 1e3
    return {"samples": n, "sched_fifo": fifo, "priority": priority,
            "p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "p999_us": float(np.percentile(us, 99.9)), "max_us": float(us.max()),
            "over_200us": int((us > 200).sum()), "over_1ms": int((us > 1000).sum()),
            "wall_s": time.monotonic() - wall0,
            "busy_cpu_s": (busy1 - busy0) / hz, "steal_s": (steal1 - steal0) / hz}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--priority", type=int, default=20)
    ap.add_argument("--cpu-latency", action="store_true",
                    help="hold a 0 us /dev/cpu_dma_latency request, as the orchestrator does")
    ap.add_argument("--out", type=Path, help="append a section to this Markdown file")
    args = ap.parse_args()
    from hil_tools.orchestrator import CpuLatencyRequest

    req = CpuLatencyRequest(enabled=args.cpu_latency)
    held = req.reason
    try:
        r = measure(args.seconds, args.priority)
    finally:
        req.release()
    r["cpu_dma_latency"] = held
    print(r)
    if args.out:
        text = (f"\n* {args.seconds:.0f} s, SCHED_FIFO {r['sched_fifo']} (priority "
                f"{args.priority}), CPU latency request: {held}: wake-up late by p50 "
                f"{r['p50_us']:.0f} / p99 {r['p99_us']:.0f} / p99.9 {r['p999_us']:.0f} / max "
                f"{r['max_us']:.0f} us; {r['over_200us']} wake-ups over 200 us, "
                f"{r['over_1ms']} over 1 ms (of {r['samples']}); the machine meanwhile: "
                f"{r['busy_cpu_s']:.1f} CPU-s busy, {r['steal_s']:.2f} s stolen in "
                f"{r['wall_s']:.1f} s\n")
        with open(args.out, "a", encoding="utf-8") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
