"""Real time over the rig link (issue 34): each rig server and wiring beside the machine's floor
of the same sitting.

For every configuration (composed and one process per node, each against the Python emulator
and the C rig server), in rounds, in one sitting: the floor (the empty 1 kHz SCHED_FIFO loop,
bench/machine_latency.py, as long as the run), then ``stochastic-preview-hil-udp`` in real time
(linear spring) for ``--seconds``. Per run:

* the verdict: status, the rig RUNNING in every sample (``rig/feedback``), ``complete`` and its
  reasons (hil_tools.analysis.runs: the one rule);
* the late share: per node the samples released 1 ms or more after their due time (the
  nodes' ``overruns``), the worst node, against the floor's share + 0.2 percentage points;
* the link: feedback late, round trip p50 / p99 (the kernel's receive stamps), the phase lock's
  median round trip and moves;
* steady CPU per 1 ms sample of the graph's processes (every thread, /proc, over a window after
  start-up; the rig server apart: it is the rig's), against 300 us composed and 900 us one
  process per node;
* sigma ddz_B from the transient on, against the 95 % interval of the lockstep value (the
  offline reference of the same scenario, which carries the link's latency as the run does).

Writes bench/link_realtime.json and appends a section to bench/HISTORY.md
(bench/RESULTS.md is generated from the JSON: python tools/bench_results.py).
Usage: python bench/link_realtime_bench.py [--seconds 25] [--rounds 1] [--only LABEL ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import graph_bench  # noqa: E402
from results import append  # noqa: E402

from hil_tools.analysis.runs import analyze  # noqa: E402
from hil_tools.analysis.verdict import RT_THROTTLED  # noqa: E402
from hil_tools.run.scenario import apply_overrides, named  # noqa: E402

SCENARIO = "stochastic-preview-hil-udp"
CONFIGS = {
    "composed, python": ["compose=true", "rig_server=python"],
    "composed, c": ["compose=true", "rig_server=c"],
    "one process per node, python": ["compose=false", "rig_server=python"],
    "one process per node, c": ["compose=false", "rig_server=c"],
}
CPU_GOAL_US = {"composed": 300, "one process per node": 900}


def _lockstep(overrides: list[str]) -> tuple[float, float, float]:
    """sigma ddz_B of the offline reference (= lockstep over the link) and its 95 % interval."""
    from airspring_graph.reference import simulate
    from hil_tools.analysis.signals import std_ci
    from hil_tools.run.reference_config import graph_config

    sc = apply_overrides(named(SCENARIO), [*overrides, "clock_mode=lockstep"])
    ref = simulate(graph_config(sc), sc.n_ticks)["quarter_car/state"]
    acc = ref["ddz_b"][ref["tick"] >= round(sc.transient_s * 1000)].astype(float)
    lo, hi, _ = std_ci(acc, 1e-3, None, None, level=0.95)
    return float(np.std(acc)), lo, hi


def graph_cpu(prof: dict) -> tuple[float, float]:
    """Steady CPU per sample [us]: the graph's processes, and the rig server's (Python)."""
    meta = ("samples", "page_faults_per_sample")
    graph = rig = 0.0
    for name, kinds in prof.items():
        if name in meta or not isinstance(kinds, dict):
            continue  # the profile's own fields (samples, ended_early: a run that ended early)
        cpu = sum(v["cpu_us"] for v in kinds.values())
        if name == "rig_emulator":
            rig += cpu
        else:
            graph += cpu
    return graph, rig


def one(
    label: str, overrides: list[str], seconds: float, out: Path, floor_s: float | None = None
) -> dict:
    fl = graph_bench.floor(floor_s or seconds)
    r = graph_bench.run(
        SCENARIO, overrides, out, 20, profile=min(10.0, seconds / 2.5), strict=False
    )
    (m,) = analyze([out], None, plots=False)
    t = r["timing"]
    nodes = t["nodes"]
    n = {k: max(int(v.get("release_n", 0)), 1) for k, v in nodes.items()}
    late = {k.strip("/"): r["node_overruns"].get(k, 0) / n[k] for k in nodes}
    bridge = nodes["/bridge"]
    graph_us, rig_cpu = graph_cpu(r["profile"] or {})
    sigma, lo, hi = _lockstep(overrides)
    floor_1ms = fl["over_1ms"] / fl["samples"]
    worst = max(late.values())
    wiring = label.split(",")[0]
    res = {
        "label": label,
        "status": r["status"],
        "speed_index_us": r["speed_index_us"],
        "floor": {k: fl[k] for k in ("samples", "p50_us", "p99_us", "over_1ms", "max_us")},
        "floor_1ms": floor_1ms,
        "late_1ms_by_node": {k: round(v, 5) for k, v in late.items()},
        "late_1ms": worst,
        "rig_not_running": m["rig_not_running"],
        "rig_stop": m["rig_stop"],
        # the kernel's throttle of the loop's real-time threads, as the verdict names it (None)
        "rt_throttled": m.get(RT_THROTTLED),
        "complete": m["complete"],
        "incomplete_because": m["incomplete_because"],
        "fidelity": m["fidelity"],
        "fidelity_by_node": m["fidelity_by_node"],
        "link": {k: bridge.get(k) for k in sorted(bridge) if k.startswith("link_")},
        "cpu_us_per_sample": round(graph_us) if res_cpu_measured(r, graph_us) else None,
        # the Python emulator's, where the profile has it (the C server is not profiled)
        "rig_server_cpu_us_per_sample": round(rig_cpu) if rig_cpu > 0 else None,
        "cpu_by_process": {
            k: sum(x["cpu_us"] for x in v.values())
            for k, v in (r["profile"] or {}).items()
            if isinstance(v, dict) and k != "page_faults_per_sample"
        },
        "sigma_ddz_b": m["body_acc_std_mps2"],
        "lockstep_sigma": sigma,
        "lockstep_ci": [lo, hi],
    }
    res["goals"] = {
        "rig RUNNING throughout": m["rig_not_running"] == 0 and r["status"] == "completed",
        "complete": bool(m["complete"]),
        "late share <= floor + 0.2 pp": worst <= floor_1ms + 0.002,
        f"CPU <= {CPU_GOAL_US[wiring]} us": res_cpu_ok(r, graph_us, CPU_GOAL_US[wiring]),
        # a failed run's sigma is of the samples before it ended: no measurement of the run
        "sigma inside lockstep's 95 %": r["status"] == "completed"
        and m["body_acc_std_mps2"] is not None
        and lo <= m["body_acc_std_mps2"] <= hi,
    }
    return res


def res_cpu_measured(r: dict, cpu_us: float) -> bool:
    """Whether the run has a steady CPU per sample: the profile window closed (a run that
    ended early has no steady state) and saw the graph's processes (a run whose graph was
    gone before the window found nothing: 0 us, which is no measurement)."""
    return not (r["profile"] or {}).get("ended_early") and cpu_us > 0


def res_cpu_ok(r: dict, cpu_us: float, goal_us: float) -> bool:
    """The CPU goal: met only where it was measured (:func:`res_cpu_measured`)."""
    return res_cpu_measured(r, cpu_us) and cpu_us <= goal_us


def _section(res: dict, seconds: float, floor_s: float | None = None) -> list[str]:
    lines = [
        "",
        f"## Real time over the rig link (issue 34), {res['date']}",
        "",
        f"Command: `python bench/link_realtime_bench.py {res['argv']}` "
        f"({SCENARIO}, {seconds:g} s each, real time, linear spring, "
        "SCHED_FIFO; the rig server one level above the graph). Each run right after its own "
        f"floor (the empty 1 kHz SCHED_FIFO loop, {_floor_text(floor_s)}). Late: samples a node "
        "released 1 ms or more after their due time, the worst node. CPU: every thread of "
        "the graph's processes over a window after start-up (the rig server apart). sigma "
        "ddz_B from the transient on; lockstep: the offline reference of the same scenario "
        "(it carries the link's latency budget, 1 sample) with its 95 % interval.",
        "",
        "run | status | speed index | floor 1 ms late | late (worst node) | rig RUNNING | "
        "complete | fidelity | link late | RTT p50 / p99 | phase moves | CPU per sample "
        "(rig server) | sigma ddz_B | lockstep [95 %]",
        "---|---|---|---|---|---|---|---|---|---|---|---|---|---",
    ]
    for r in res["runs"]:
        lk = r["link"]
        lo, hi = r["lockstep_ci"]
        lines.append(
            f"{r['label']} | {r['status'][:60]} | {r['speed_index_us']} us | "
            f"{100 * r['floor_1ms']:.2f} % | {100 * r['late_1ms']:.2f} % | "
            f"{'yes' if r['rig_not_running'] == 0 else 'no: ' + str(r['rig_stop'])} | "
            f"{'yes' if r['complete'] else 'no: ' + '; '.join(r['incomplete_because'])} | "
            f"{r['fidelity']} | {lk.get('link_late')} | {lk.get('link_rtt_p50_us')} / "
            f"{lk.get('link_rtt_p99_us')} us | {lk.get('link_phase_shifts')} | "
            f"{_us(r['cpu_us_per_sample'])} ({_us(r['rig_server_cpu_us_per_sample'])}) | "
            f"{_num(r['sigma_ddz_b'])} | {r['lockstep_sigma']:.4f} [{lo:.4f}, {hi:.4f}]"
        )
    lines += ["", "Goals per run (met / not met):", ""]
    for r in res["runs"]:
        marks = ", ".join(f"{k}: {'met' if v else '**not met**'}" for k, v in r["goals"].items())
        lines.append(f"* {r['label']}, round {r.get('round', '-')}: {marks}")
    return lines


def summary(runs: list[dict]) -> list[dict]:
    """Per configuration, the issue's "Done when": runs, complete ones, runs whose rig stayed
    RUNNING, runs stopped by the rig, and the CPU per sample where it was measured (None:
    in no run)."""
    out = []
    for label in dict.fromkeys(r["label"] for r in runs):
        rs = [r for r in runs if r["label"] == label]
        cpu = [r["cpu_us_per_sample"] for r in rs if r["cpu_us_per_sample"] is not None]
        out.append(
            {
                "label": label,
                "runs": len(rs),
                "complete": sum(bool(r["complete"]) for r in rs),
                "rig_running": sum(r["goals"]["rig RUNNING throughout"] for r in rs),
                "rig_stopped": sum(r["rig_stop"] is not None for r in rs),
                "throttled": sum(bool(r.get("rt_throttled")) for r in rs),
                "cpu_measured": len(cpu),
                "cpu_min_us": min(cpu, default=None),
                "cpu_max_us": max(cpu, default=None),
            }
        )
    return out


def _floor_text(floor_s: float | None) -> str:
    return "as long as the run" if floor_s is None else f"{floor_s:g} s"


def _us(x: float | None) -> str:
    """A CPU per sample, or "-" where it was not measured."""
    return "-" if x is None else f"{x} us"


def _num(x: float | None) -> str:
    """A sigma to four places, or "-" for a run that ended before it could be measured."""
    return "-" if x is None else f"{x:.4f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=25.0)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument(
        "--floor-seconds", type=float, help="the floor's length (default: as long as the run)"
    )
    ap.add_argument("--only", nargs="*", choices=sorted(CONFIGS), help="these configurations")
    ap.add_argument("--out", type=Path, default=HERE / "link_realtime.json")
    ap.add_argument("--no-results", action="store_true", help="do not append to HISTORY.md")
    args = ap.parse_args()
    labels = args.only or list(CONFIGS)
    base = [
        f"duration_s={args.seconds}",
        "transient_s=5" if args.seconds >= 20 else "transient_s=2",
        "clock_mode=realtime",
        "bridge.spring=linear",
    ]
    res: dict = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "argv": " ".join(sys.argv[1:]),
        "rounds": args.rounds,
        "runs": [],
    }
    with tempfile.TemporaryDirectory() as tmp:
        for rnd in range(args.rounds):
            for i, label in enumerate(labels):
                out = Path(tmp) / f"r{rnd}_{i}"
                r = one(label, [*base, *CONFIGS[label]], args.seconds, out, args.floor_seconds)
                r["round"] = rnd + 1
                res["runs"].append(r)
                print(json.dumps(r, default=str), flush=True)
    res["summary"] = summary(res["runs"])
    args.out.write_text(json.dumps(res, indent=2, default=str))
    if not args.no_results:
        append(_section(res, args.seconds, args.floor_seconds))


if __name__ == "__main__":
    main()
