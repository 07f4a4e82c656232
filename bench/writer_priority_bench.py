"""The bag writer's scheduling in real time over the rig link (issue 34): A/B in one sitting.

In real time the recorder compresses each closed 1 MiB chunk of the bag in a thread of its own
(zstd, 14-17 ms for 1 MiB of random doubles here). Before, that thread ran at the loop's SCHED_FIFO
priority (the recorder's ``writer_realtime`` true): a loop thread of the same priority cannot
preempt it, so for the chunk's milliseconds the loop had one core less. Now it runs at normal
priority (the default, ``false``). A second effect, read from the scheduler: the graph's
real-time load per CPU (``rt_time`` of ``/sys/kernel/debug/sched/debug``, the time SCHED_FIFO
threads ran in the current 1 s period) against the kernel's RT budget (``sched_rt_runtime_us``,
950 ms of 1 s): a CPU whose real-time threads reach it is throttled for the rest of the period,
a stall of up to 50 samples, and the rig's own watchdog stops it after 20.

For each wiring, in rounds with the order alternated: ``stochastic-preview-hil-udp`` in real
time (linear spring, the C rig server) for ``--seconds``; per run the verdict, the rig's stop,
the worst node's late share and longest late stretch, the link's late feedback, the graph's
CPU per sample, the highest ``rt_time`` of each CPU and the throttles seen (the
orchestrator's watch of the budget, hil_tools/machine/rtbudget.py, in status.json). The
machine's floor (the empty 1 kHz SCHED_FIFO loop) at the start and end of the sitting.

Writes bench/writer_priority.json (``--out``); bench/RESULTS.md is generated from it
(``python tools/bench_results.py``).
Usage: python bench/writer_priority_bench.py [--seconds 25] [--rounds 3]
       [--wirings "one process per node" composed]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import graph_bench  # noqa: E402
from link_realtime_bench import graph_cpu, res_cpu_measured  # noqa: E402
from results import write_json  # noqa: E402

from hil_tools.analysis.runs import analyze  # noqa: E402
from hil_tools.machine.rtbudget import rt_runtime_us  # noqa: E402

SCENARIO = "stochastic-preview-hil-udp"
WIRINGS = {"composed": "compose=true", "one process per node": "compose=false"}


def one(wiring: str, writer_realtime: bool, seconds: float, out: Path) -> dict[str, Any]:
    """One run; its verdict, timing and scheduler numbers."""
    overrides = [
        "clock_mode=realtime",
        "bridge.spring=linear",
        WIRINGS[wiring],
        "rig_server=c",
        f"duration_s={seconds:g}",
        "transient_s=2",
    ]
    r = graph_bench.run(
        SCENARIO,
        overrides,
        out,
        20,
        profile=min(10.0, seconds / 2.5),
        strict=False,
        clock_params={"writer_realtime": writer_realtime},
    )
    budget = json.loads((out / "status.json").read_text())["rt_budget"] or {}
    (m,) = analyze([out], None, plots=False)
    nodes = r["timing"]["nodes"]
    late = {
        k.strip("/"): r["node_overruns"].get(k, 0) / max(int(v.get("release_n", 0)), 1)
        for k, v in nodes.items()
    }
    prof = r["profile"] or {}
    # the graph's processes and the rig server's together, as before (the C server's is 0);
    # measured by the link bench's rule (a window that closed and saw the graph)
    cpu_us = sum(graph_cpu(prof))
    cpu = round(cpu_us) if res_cpu_measured(r, cpu_us) else None
    return {
        "wiring": wiring,
        "writer_realtime": writer_realtime,
        "status": r["status"],
        "speed_index_us": r["speed_index_us"],
        "steal_s": r["cpu"]["steal_s"],
        "complete": bool(m["complete"]),
        "incomplete_because": m["incomplete_because"],
        "rig_stop": m["rig_stop"],
        "late_1ms_worst": max(late.values()),
        "late_stretch_max": max(int(v.get("late_stretch_max", 0)) for v in nodes.values()),
        "link_late": int(nodes["/bridge"].get("link_late", 0)),
        "fidelity": m["fidelity"],
        "cpu_us_per_sample": cpu,
        "scheduler": {
            k: budget.get(k)
            for k in ("max_rt_time_ms", "throttled_samples", "throttled", "samples")
        },
    }


def sitting(wirings: list[str], seconds: float, rounds: int) -> list[dict[str, Any]]:
    """Every (wiring, variant) once per round, the variants' order reversed every round."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for rnd in range(rounds):
            order = (True, False) if rnd % 2 == 0 else (False, True)
            for wiring in wirings:
                for variant in order:
                    path = Path(tmp) / f"r{rnd}_{wiring.replace(' ', '_')}_{variant}"
                    res = one(wiring, variant, seconds, path)
                    res["round"] = rnd + 1
                    runs.append(res)
                    print(json.dumps(res), flush=True)
    return runs


def summary(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (wiring, variant): runs, complete, late share and stretch, CPU, throttling."""
    out = []
    for wiring in dict.fromkeys(r["wiring"] for r in runs):
        for variant in (True, False):
            rs = [r for r in runs if r["wiring"] == wiring and r["writer_realtime"] is variant]
            if not rs:
                continue
            cpus = [r["cpu_us_per_sample"] for r in rs if r["cpu_us_per_sample"] is not None]
            out.append(
                {
                    "wiring": wiring,
                    "writer_realtime": variant,
                    "runs": len(rs),
                    "complete": sum(r["complete"] for r in rs),
                    "rig_stopped": sum(bool(r["rig_stop"]) for r in rs),
                    "late_1ms_mean": sum(r["late_1ms_worst"] for r in rs) / len(rs),
                    "late_stretch_max": max(r["late_stretch_max"] for r in rs),
                    "cpu_us_median": sorted(cpus)[len(cpus) // 2] if cpus else None,
                    "throttled_runs": sum(bool(r["scheduler"]["throttled"]) for r in rs),
                    "max_rt_time_ms": max(
                        (max(r["scheduler"]["max_rt_time_ms"].values(), default=0.0) for r in rs),
                        default=0.0,
                    ),
                }
            )
    return out


def _floor(seconds: float) -> dict[str, Any]:
    fl = graph_bench.floor(seconds)
    return {k: fl[k] for k in ("samples", "p50_us", "p99_us", "over_1ms", "max_us")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=25.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--wirings", nargs="+", choices=sorted(WIRINGS), default=list(WIRINGS)[::-1])
    ap.add_argument("--floor-seconds", type=float, default=20.0)
    ap.add_argument("--out", type=Path, default=HERE / "writer_priority.json")
    a = ap.parse_args()
    floor_before = _floor(a.floor_seconds)
    runs = sitting(a.wirings, a.seconds, a.rounds)
    floor_after = _floor(a.floor_seconds)
    write_json(
        a.out,
        {
            "seconds": a.seconds,
            "rt_runtime_us": rt_runtime_us(),
            "floor_before": floor_before,
            "floor_after": floor_after,
            "runs": runs,
            "summary": summary(runs),
        },
    )


if __name__ == "__main__":
    main()
