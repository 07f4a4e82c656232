"""Real time against the machine's floor, one process per node and composed (issue 13).

In one sitting, each graph run right after the floor it is judged against:

1. the floor: an empty SCHED_FIFO 1 kHz loop that only sleeps to its due times
   (bench/machine_latency.py), ``--seconds`` long, then the multi-process graph in real time
   (stochastic-preview-hil, ``--seconds``), with the CPU per sample of every thread;
2. a floor again, then the composed graph (``compose: true``) in real time;
3. a floor again, then the composed graph with every node's release offset 0 (one wake-up
   per period instead of six: the nodes computed back to back in the wiring's order); the
   same with the memory locked (``lock_memory``), and awake 50 us ahead of the due times
   (``wake_ahead_us``), each after a floor of its own;
4. lockstep, 35 s: the multi-process graph and the composed one (real-time factor, CPU per
   sample, the composed loop's own profile: takes, waits, nodes, recorder).

Goals (issue 13), each marked met or not:

* real time, multi-process: share of samples 1 ms or more late (worst node) at most
  1.5 x the floor's + 0.2 percentage points; release p50 (worst node) at most the floor's
  + 50 us; inputs late at most 1 % on every node;
* real time, composed: the same, with at most 0.5 % inputs late;
* CPU per sample in real time at most the lockstep figure (each wiring);
* lockstep: multi-process at least 3x real time, composed at least 8x.

Appends a section to bench/RESULTS.md. Usage: bench/run_bench --realtime [--seconds S]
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

from hil_tools.bagio import read_topics  # noqa: E402
from quarter_car_sim import wiring  # noqa: E402

SCENARIO = "stochastic-preview-hil"


def _sigma(out: Path, transient_s: float) -> float:
    qc = read_topics(out).topics["quarter_car/state"]
    keep = qc["tick"] >= round(transient_s * 1000)
    return float(np.std(qc["ddz_b"][keep]))


def _summary(r: dict, out: Path, transient_s: float) -> dict:
    """The worst node's figures of a real-time run (graph_bench.run's result)."""
    rel = r["release_us"]
    n = {k: v["n"] for k, v in rel.items()}
    late = {k: r["node_late_inputs"].get(k, 0) / max(n[k], 1) for k in rel}
    over = {k: r["node_overruns"].get(k, 0) / max(n[k], 1) for k in rel}
    fresh = {
        k: float(v["fresh_fraction"])
        for k, v in r["timing"]["nodes"].items()
        if "fresh_fraction" in v
    }
    prof = r["profile"] or {}
    cpu, _ = graph_bench._profile_rows(prof) if prof else (0, [])
    return {
        "status": r["status"],
        "speed_index_us": r["speed_index_us"],
        "release_p50_us": max(v["p50"] for v in rel.values()),
        "release_p99_us": max(v["p99"] for v in rel.values()),
        "late_200us": max(v["ge_200us"] / max(v["n"], 1) for v in rel.values()),
        "late_1ms": max(over.values()),
        "inputs_late": max(late.values()),
        "inputs_late_by_node": {k.strip("/"): round(v, 4) for k, v in late.items()},
        "fidelity": min(fresh.values()) if fresh else None,
        "cpu_us_per_sample": cpu,
        "steal_s": r["cpu"]["steal_s"],
        "sigma_ddz_b": _sigma(out, transient_s),
        "missing_in_bag": max(r["missing_in_bag"].values()),
        "page_faults_per_sample": prof.get("page_faults_per_sample", {}),
        "composed": r["timing"].get("composed"),
    }


def _goals(s: dict, fl: dict, late_bound: float) -> dict[str, tuple[bool, str]]:
    floor_1ms = fl["over_1ms"] / fl["samples"]
    bound_1ms = 1.5 * floor_1ms + 0.002
    return {
        "1 ms or later": (
            s["late_1ms"] <= bound_1ms,
            f"{100 * s['late_1ms']:.2f} % (bound {100 * bound_1ms:.2f} %)",
        ),
        "release p50": (
            s["release_p50_us"] <= fl["p50_us"] + 50.0,
            f"{s['release_p50_us']:.0f} us (bound {fl['p50_us'] + 50:.0f} us)",
        ),
        "inputs late": (
            s["inputs_late"] <= late_bound,
            f"{100 * s['inputs_late']:.2f} % (bound {100 * late_bound:.1f} %)",
        ),
    }


def _mark(ok: bool) -> str:
    return "met" if ok else "**not met**"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="each real-time run and floor")
    ap.add_argument("--lockstep-seconds", type=float, default=35.0)
    args = ap.parse_args()
    rt_s, ls_s = args.seconds, args.lockstep_seconds
    rt = [f"duration_s={rt_s}", "transient_s=1", "clock_mode=realtime"]
    one_wake = [f"{n}.release_offset_us=0" for n in wiring.NODE_NAMES]
    ls = [f"duration_s={ls_s + 5}", "transient_s=5"]
    variants = (
        ("multi-process", rt, 0.01),
        ("composed", [*rt, "compose=true"], 0.005),
        ("composed, one wake-up per period", [*rt, "compose=true", *one_wake], 0.005),
        (
            "composed, one wake-up, memory locked",
            [*rt, "compose=true", *one_wake, *(f"{n}.lock_memory=true" for n in wiring.NODE_NAMES)],
            0.005,
        ),
        (
            "composed, one wake-up, awake 50 us ahead",
            [*rt, "compose=true", *one_wake, *(f"{n}.wake_ahead_us=50" for n in wiring.NODE_NAMES)],
            0.005,
        ),
    )
    res: dict = {"date": time.strftime("%Y-%m-%d %H:%M"), "realtime": [], "lockstep": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        for i, (label, overrides, late_bound) in enumerate(variants):
            fl = graph_bench.floor(rt_s)
            out = tmp_p / f"rt{i}"
            r = graph_bench.run(SCENARIO, overrides, out, 20, profile=min(8.0, rt_s / 3))
            s = _summary(r, out, 1.0)
            res["realtime"].append(
                {"label": label, "floor": fl, "run": s, "goals": _goals(s, fl, late_bound)}
            )
            print(label, json.dumps(s), flush=True)
        for label, extra in (("multi-process", []), ("composed", ["compose=true"])):
            out = tmp_p / f"ls_{label}"
            r = graph_bench.run(SCENARIO, [*ls, *extra], out, 20, profile=min(8.0, ls_s / 4))
            total, rows = graph_bench._profile_rows(r["profile"])
            res["lockstep"][label] = {
                "rtf": r["timing"]["real_time_factor"],
                "speed_index_us": r["speed_index_us"],
                "cpu_us_per_sample": total,
                "rows": rows,
                "composed": r["timing"].get("composed"),
                "sigma_ddz_b": _sigma(out, 5.0),
            }
            print(label, "lockstep", res["lockstep"][label]["rtf"], total, flush=True)
    res["publish"] = {
        kind: graph_bench.publish_costs(True, ["--type", kind, "--readers", "1", "3"])
        for kind in ("rig_command", "clock")
    }
    (HERE / "realtime.json").write_text(json.dumps(res, indent=2, default=str))
    append(_section(res, rt_s, ls_s))


def _section(res: dict, rt_s: float, ls_s: float) -> list[str]:
    lines = [
        "",
        f"## Real time against the floor, multi-process and composed, {res['date']}",
        "",
        f"Command: `bench/run_bench --realtime --seconds {rt_s:g}` ({SCENARIO}, real time "
        f"{rt_s:g} s each, SCHED_FIFO, CPU latency request 0 us). Each run right after its "
        "own floor (the empty 1 kHz SCHED_FIFO loop, as long as the run). Release delay: "
        "start of computing sample k minus its due time; the worst node of each run.",
        "",
        "run | status | speed index [us] | floor p50 / 1 ms or later | release p50 | p99 | "
        "200 us or later | 1 ms or later | inputs late | fidelity | CPU per sample | sigma ddz_B",
        "---|---|---|---|---|---|---|---|---|---|---|---",
    ]
    for v in res["realtime"]:
        s, fl = v["run"], v["floor"]
        fid = "-" if s["fidelity"] is None else f"{s['fidelity']:.4f}"
        p99 = "50000 or more" if s["release_p99_us"] >= 50_000 else f"{s['release_p99_us']:.0f}"
        lines.append(
            f"{v['label']} | {s['status']} | {s['speed_index_us']} | {fl['p50_us']:.0f} us / "
            f"{100 * fl['over_1ms'] / fl['samples']:.2f} % | {s['release_p50_us']:.0f} us | "
            f"{p99} us | {100 * s['late_200us']:.1f} % | {100 * s['late_1ms']:.2f} % | "
            f"{100 * s['inputs_late']:.2f} % | {fid} | {s['cpu_us_per_sample']} us | "
            f"{s['sigma_ddz_b']:.4f} m/s2"
        )
    lines += [
        "",
        "Page faults per sample (minor and major, every thread, over the profile window):",
        "",
    ]
    for v in res["realtime"]:
        pf = v["run"]["page_faults_per_sample"]
        lines.append(f"* {v['label']}: {sum(pf.values()):.4f} ({pf})")
    lines += ["", "Goals (issue 13):", ""]
    for v in res["realtime"]:
        marks = "; ".join(f"{k} {_mark(ok)}: {text}" for k, (ok, text) in v["goals"].items())
        lines.append(f"* {v['label']}: {marks}")
    ls = res["lockstep"]
    lines += [
        "",
        f"Lockstep, {ls_s + 5:g} s:",
        "",
        "run | real-time factor | speed index [us] | CPU per sample | sigma ddz_B",
        "---|---|---|---|---",
    ]
    for label, v in ls.items():
        lines.append(
            f"{label} | {v['rtf']:.2f} | {v['speed_index_us']} | {v['cpu_us_per_sample']} us | "
            f"{v['sigma_ddz_b']:.4f} m/s2"
        )
    m, c = ls["multi-process"], ls["composed"]
    lines += [
        "",
        f"* lockstep multi-process at least 3x: {_mark(m['rtf'] >= 3.0)} ({m['rtf']:.2f}x); "
        f"composed at least 8x: {_mark(c['rtf'] >= 8.0)} ({c['rtf']:.2f}x)",
    ]
    for v in res["realtime"]:
        ref = c if v["label"].startswith("composed") else m
        cpu = v["run"]["cpu_us_per_sample"]
        lines.append(
            f"* CPU per sample in real time at most lockstep's, {v['label']}: "
            f"{_mark(cpu <= ref['cpu_us_per_sample'])} ({cpu} against "
            f"{ref['cpu_us_per_sample']} us)"
        )
    prof = c["composed"] or {}
    if prof:
        ps = prof["per_sample"]
        lines += [
            "",
            f"The composed loop's own profile in lockstep (wall time per sample): takes "
            f"(with the recorder's bag writes and the nodes' input checks) {ps['take_us']} us, "
            f"the nodes' samples {ps['nodes_us']} us, the recorder's steps "
            f"{ps['recorder_us']} us, waits {ps['wait_us']} us; {prof['rounds']} rounds, "
            f"{prof['waits']} waits.",
        ]
    pub = res["publish"]
    lines += [
        "",
        "Data sharing (bench/publish_bench.py, one publish to 1 / 3 reader processes, the "
        "loop's QoS and Fast DDS profile): the loop's RigCommand (std_msgs/Header: an "
        "unbounded string) "
        + " / ".join(f"{r['median_us']}" for r in pub["rig_command"])
        + " us; rosgraph_msgs/Clock, a bounded plain type "
        + " / ".join(f"{r['median_us']}" for r in pub["clock"])
        + " us; data-sharing segments Fast DDS made for it: "
        + ", ".join(str(r["datasharing_segments"]) for r in pub["clock"])
        + ".",
    ]
    lines += ["", "CPU per sample by thread, lockstep:", ""]
    for label, v in ls.items():
        lines += [f"* {label}: " + "; ".join(v["rows"])]
    return lines


if __name__ == "__main__":
    main()
