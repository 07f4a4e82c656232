"""Benchmark of the full graph (five nodes + sim_clock, real processes, real DDS).

* lockstep: real-time factor (sim seconds per wall second) of a 20 s stochastic preview run in
  hil mode, with and without SCHED_FIFO;
* realtime: 60 s paced at 1 kHz: ticks, clock overruns, node overruns and late inputs, and
  p50 / p99 / max of the clock's period jitter and of the loop latency from the plant's
  set-point (rig/command k) to the force that answers it (rig/feedback k+1), both measured in
  the recorder process;
* analysis: wall time of analysing the 20 s run (metrics, CSV, plots).

Writes bench/RESULTS.md (and bench/results.json). Usage: bench/run_bench [--quick]
"""
from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

from hil_tools.analysis import analyze
from hil_tools.bagio import read_topics
from hil_tools.orchestrator import Run
from hil_tools.scenario import apply_overrides, named

HERE = Path(__file__).resolve().parent


def run(name: str, overrides: list[str], out: Path, rt: int) -> dict:
    sc = apply_overrides(named(name), overrides)
    t0 = time.monotonic()
    res = Run(sc, out, rt_priority=rt, progress=False).execute()
    wall = time.monotonic() - t0
    timing = json.loads((out / "timing.json").read_text())
    bag = read_topics(out)
    late = {}
    overruns = {}
    for d in bag.diagnostics:
        late[d["name"]] = max(late.get(d["name"], 0), int(d.get("late_inputs", 0)))
        overruns[d["name"]] = max(overruns.get(d["name"], 0), int(d.get("overruns", 0)))
    return {"scenario": sc.name, "overrides": overrides, "status": res.status,
            "wall_incl_startup_s": round(wall, 1), "timing": timing,
            "node_late_inputs": late, "node_overruns": overruns, "rt_priority": rt}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    args = ap.parse_args()
    lock_s, rt_s = (5, 10) if args.quick else (20, 60)
    results: dict = {"host": {"cpus": __import__("os").cpu_count(),
                              "platform": platform.platform()}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        base = [f"duration_s={lock_s + 5}", "transient_s=5"]
        results["lockstep_fifo"] = run("stochastic-preview-hil", base, tmp_p / "ls_fifo", 20)
        results["lockstep_plain"] = run("stochastic-preview-hil", base, tmp_p / "ls_plain", 0)
        t0 = time.monotonic()
        analyze([tmp_p / "ls_fifo"])
        results["analysis_20s_run_s"] = round(time.monotonic() - t0, 2)
        results["realtime"] = run("stochastic-preview-hil",
                                  [f"duration_s={rt_s}", "transient_s=1",
                                   "clock_mode=realtime"], tmp_p / "rt", 20)
    (HERE / "results.json").write_text(json.dumps(results, indent=2))
    f, p, r = results["lockstep_fifo"], results["lockstep_plain"], results["realtime"]
    t = r["timing"]
    lines = [
        "# Benchmark results", "",
        f"Command: `bench/run_bench{' --quick' if args.quick else ''}` "
        f"({results['host']['cpus']} cores, {results['host']['platform']}).", "",
        "## Lockstep (goal: at least 2x real time)", "",
        "run | real-time factor | wall time incl. start-up",
        "---|---|---",
        f"stochastic-preview-hil {lock_s + 5} s, SCHED_FIFO | "
        f"{f['timing']['real_time_factor']:.2f} | {f['wall_incl_startup_s']} s",
        f"stochastic-preview-hil {lock_s + 5} s, normal scheduling | "
        f"{p['timing']['real_time_factor']:.2f} | {p['wall_incl_startup_s']} s", "",
        f"## Real time, {rt_s} s at 1 kHz (goal: no overrun, p99 jitter under 200 us)", "",
        f"* ticks: {t['ticks']}, received per topic: {t['received']}",
        f"* clock overruns (a /clock more than 1 ms late): {t['clock_overruns']}",
        f"* node overruns: {r['node_overruns']}",
        f"* late inputs per node: {r['node_late_inputs']}",
        f"* clock period jitter |T - 1 ms| [us]: p50 {t['jitter_us']['p50']:.0f}, "
        f"p99 {t['jitter_us']['p99']:.0f}, max {t['jitter_us']['max']:.0f}",
        f"* loop latency rig/command k -> rig/feedback k+1 [us]: "
        f"p50 {t['loop_latency_us']['p50']:.0f}, p99 {t['loop_latency_us']['p99']:.0f}, "
        f"max {t['loop_latency_us']['max']:.0f}", "",
        "## Analysis", "",
        f"* analysing the {lock_s + 5} s run (metrics, CSV, plots): "
        f"{results['analysis_20s_run_s']} s (goal for 20 s: under 5 s)", "",
        "## What limits it", "",
        "Profiled with py-spy and /proc per-thread CPU times (session notes): with six Python "
        "processes on two cores the machine is CPU-bound. Each node's main thread spends "
        "about 100-130 us per tick in compute() (of which the Python message objects are about "
        "10 us, numpy a few us, and the Fast DDS publish to 2-3 readers over shared memory the "
        "rest: sem_post and condition signalling per reader), plus the wait-set wake-up and "
        "take. A lone Fast DDS hop between two idle processes takes 240-290 us here (half a measured ping-pong round trip); in the "
        "full graph each hop is the critical path of one tick. SCHED_FIFO removes the "
        "run-queue wait behind other threads (compare the two lockstep rows). Real-time mode suffers from the same "
        "CPU load: ticks arrive in bursts, so inputs are late and the recorder's clock pacing "
        "(a timed wait-set wake-up in Python) jitters by hundreds of microseconds.",
    ]
    (HERE / "RESULTS.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
