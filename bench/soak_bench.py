"""Soak: a long run through the real graph, watched from outside while it runs: the resident
memory of every process of the graph (at the start and every ``--every`` s), the bag file's
growth (the recorder closes a chunk every 0.25 s of sim time: the longest wall time without
growth is reported), and at the end whether anything is missing from the bag. Appended to
bench/HISTORY.md.

Command: ``bench/run_bench --soak [--minutes 60] [--clock lockstep|realtime] [--set K=V ...]``
(a lockstep hour takes about 30-40 minutes here, a real-time one an hour). The analysis of the
bag (``scripts/analyze_bag``'s, streamed for a long bag) is timed too, and every process's RSS
growth from start to end is checked against ``--rss-bound-mib``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

import results  # noqa: E402

from hil_runtime.vocabulary import ClockMode, values  # noqa: E402
from hil_tools.analysis.runs import analyze  # noqa: E402
from hil_tools.run.orchestrator import Run  # noqa: E402
from hil_tools.run.procs import children, run_in_thread, wait_progress  # noqa: E402
from hil_tools.run.scenario import Scenario, apply_overrides, named  # noqa: E402


def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def watch(run: Run, out: Path, every: float, stop: threading.Event, log: dict) -> None:
    """RSS of each node process and the bag's size, until ``stop``."""
    pids: dict[str, int] = {}
    for p in run.procs:
        kids = children(p.popen.pid)
        pids[p.name] = kids[0] if kids else p.popen.pid
    log["rss"] = {n: [] for n in pids}
    last_size, last_growth = -1, time.monotonic()
    log["max_no_growth_s"] = 0.0
    next_sample = 0.0
    while not stop.is_set():
        now = time.monotonic()
        size = sum(f.stat().st_size for f in (out / "bag").glob("*.mcap"))
        if size != last_size:
            last_size, last_growth = size, now
        log["max_no_growth_s"] = max(log["max_no_growth_s"], now - last_growth)
        if now >= next_sample:
            next_sample = now + every
            for n, pid in pids.items():
                v = rss_kib(pid)
                if v is not None:
                    log["rss"][n].append(v)
        stop.wait(0.05)


def _soak(sc: Scenario, keep: Path | None, every: float) -> dict:
    """The soak run, its RSS watched every ``every`` s, then its analysis."""
    with tempfile.TemporaryDirectory() as tmp:
        out = keep or Path(tmp) / "soak"
        run = Run(sc, out, progress=False)
        t0 = time.monotonic()
        th, box = run_in_thread(run)
        wait_progress(run, timeout=120)
        stop, log = threading.Event(), {}
        w = threading.Thread(target=watch, args=(run, out, every, stop, log))
        w.start()
        th.join()
        stop.set()
        w.join()
        wall = time.monotonic() - t0
        res = box["result"]
        t_an = time.monotonic()
        m = analyze([out], plots=False)[0]
        t_an = time.monotonic() - t_an
        timing = json.loads((out / "timing.json").read_text())
        size = sum(f.stat().st_size for f in (out / "bag").glob("*.mcap"))
    return {
        "result": res,
        "metrics": m,
        "log": log,
        "timing": timing,
        "wall_s": wall,
        "analysis_s": t_an,
        "bag_bytes": size,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--clock", choices=values(ClockMode), default=ClockMode.LOCKSTEP.value)
    ap.add_argument("--every", type=float, default=10.0, help="RSS sample period [s]")
    ap.add_argument("--out", type=Path, help="keep the run folder here (default: a temp dir)")
    ap.add_argument("--set", action="append", default=[], help="scenario override K=V")
    ap.add_argument("--rss-bound-mib", type=float, default=16.0, help="allowed RSS growth")
    args = ap.parse_args()
    seconds = args.minutes * 60
    sc = apply_overrides(
        named("stochastic-preview-hil"),
        [f"duration_s={seconds}", f"clock_mode={args.clock}", *args.set],
    )
    soak = _soak(sc, args.out, args.every)
    res, m, log, timing = soak["result"], soak["metrics"], soak["log"], soak["timing"]
    wall, t_an, size = soak["wall_s"], soak["analysis_s"], soak["bag_bytes"]
    sets = "".join(f" --set {x}" for x in args.set)
    growth = {n: (xs[-1] - xs[0]) / 1024 for n, xs in log.get("rss", {}).items() if xs}
    over = {n: g for n, g in growth.items() if g > args.rss_bound_mib}
    lines = [
        "",
        f"## Soak: {args.minutes:g} min {args.clock}, {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"Command: `bench/run_bench --soak --minutes {args.minutes:g} --clock {args.clock}"
        f"{sets}`; "
        f"stochastic-preview-hil; {wall:.0f} s wall; run {res.status}",
        "",
        f"* bag: {size / 1e6:.0f} MB ({timing.get('bag_compression')}), ticks "
        f"{m.get('ticks')} of {m.get('expected_ticks')}, missing {m.get('missing_ticks')}, "
        f"complete {m.get('complete')}, fidelity {m.get('fidelity')}",
        f"* the bag file grew at least every {log.get('max_no_growth_s', 0):.2f} s of wall time "
        "(a chunk is closed every 0.25 s of sim time)",
        f"* recorder CPU {timing.get('recorder_cpu_us_per_sample')} us per sample",
        f"* bag files: {len(timing.get('bag_files', [])) or 1} (index {timing.get('bag_index')}, "
        f"out of order {timing.get('bag_out_of_order')})",
        f"* analysis of the bag (scripts/analyze_bag's, streamed: {bool(m.get('streamed'))}): "
        f"{t_an:.1f} s",
        f"* RSS growth start to end, bound {args.rss_bound_mib:g} MiB per process: "
        + (
            "within it"
            if not over
            else "EXCEEDED by " + ", ".join(f"{n} {g:+.1f} MiB" for n, g in over.items())
        ),
        "",
        "| process | RSS at the start [MiB] | at the end [MiB] | max [MiB] |",
        "|---|---|---|---|",
    ]
    for n, xs in log.get("rss", {}).items():
        if xs:
            lines.append(
                f"| {n} | {xs[0] / 1024:.1f} | {xs[-1] / 1024:.1f} | {max(xs) / 1024:.1f} |"
            )
    results.append(lines)


if __name__ == "__main__":
    sys.exit(main())
