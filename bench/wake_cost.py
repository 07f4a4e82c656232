"""What a wake-up costs the work after it (issue 34): the same Python work, back to back and
after a sleep, under SCHED_FIFO where it may be had.

A real-time loop sleeps between its samples; on a VM an idle vCPU halts and the host may run
other work on it, so the caches are cold when the loop wakes. This measures the thread CPU
time of one fixed piece of plain-Python work (``--work`` iterations of a float and dict loop,
as the loop's per-sample bookkeeping is) run hot (back to back), after a sleep of each of
``--sleeps-us``, and after spinning awake as long, rounds alternated, the median of each.

Writes bench/wake_cost.json (``--out``); bench/RESULTS.md is generated from it.
Usage: python bench/wake_cost.py [--work 3000] [--n 2000] [--rounds 2]
       [--sleeps-us 100 500 900]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from results import write_json  # noqa: E402


def work(n: int) -> float:
    """Plain-Python floats and a small dict: the kind of work a loop node does per sample."""
    s = 0.0
    d: dict[int, float] = {}
    for i in range(n):
        s += i * 0.5
        d[i & 63] = s
    return s


def median_us(n_work: int, n: int, gap_s: float, spin: bool) -> float:
    """The median thread CPU time of ``work(n_work)`` [us], ``gap_s`` asleep (or awake,
    ``spin``) between two pieces."""
    times = []
    for _ in range(n):
        t0 = time.thread_time_ns()
        work(n_work)
        times.append(time.thread_time_ns() - t0)
        if gap_s > 0 and spin:
            end = time.perf_counter() + gap_s
            while time.perf_counter() < end:
                pass
        elif gap_s > 0:
            time.sleep(gap_s)
    return statistics.median(times) / 1e3


def sitting(n_work: int, n: int, rounds: int, sleeps_us: list[float]) -> list[dict[str, Any]]:
    cases = [("hot", 0.0, False)]
    for us in sleeps_us:
        cases += [(f"after {us:g} us asleep", us, False), (f"after {us:g} us awake", us, True)]
    rows = []
    for rnd in range(rounds):
        for name, us, spin in cases if rnd % 2 == 0 else cases[::-1]:
            rows.append(
                {
                    "round": rnd + 1,
                    "case": name,
                    "gap_us": us,
                    "spin": spin,
                    "median_us": round(median_us(n_work, n, us * 1e-6, spin), 1),
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=int, default=3000, help="iterations of the work")
    ap.add_argument("--n", type=int, default=2000, help="pieces of work per case")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--sleeps-us", type=float, nargs="+", default=[100.0, 500.0, 900.0])
    ap.add_argument("--out", type=Path, default=HERE / "wake_cost.json")
    a = ap.parse_args()
    fifo = False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
        fifo = True
    except (OSError, AttributeError) as exc:
        print(f"SCHED_FIFO not applied ({exc}): normal scheduling", file=sys.stderr)
    rows = sitting(a.work, a.n, a.rounds, a.sleeps_us)
    write_json(
        a.out,
        {
            "sched_fifo": fifo,
            "work_iterations": a.work,
            "rows": rows,
        },
    )


if __name__ == "__main__":
    main()
