"""The loop's cost against its period (issue 22): lockstep and real time, one process per node
and composed, the pure cores, each real-time run beside the machine's floor of the same sitting.

1. the pure cores, each alone, and the offline reference (bench/loop_cost.py);
2. lockstep, ``--lockstep-seconds`` of stochastic-preview-hil: multi-process and composed
   (real-time factor, steady-state CPU per sample of every thread, the composed loop's own
   profile, sigma ddz_B with its 95 % interval by batch means);
3. real time, ``--seconds`` each, every run right after its own floor (an empty SCHED_FIFO
   1 kHz loop that only sleeps to its due times, bench/machine_latency.py): multi-process;
   composed (the default in real time: the nodes staggered in the period by the wiring's
   release offsets, as in the multi-process graph); composed with every node at the period's
   start (one wake-up per period); composed awake 100 us before each due time
   (``wake_ahead_us``).

Issue 22's goals 1-3 are marked met or not (:func:`issue22_goals`). Appends a section to
bench/HISTORY.md and writes bench/realtime.json (RESULTS.md: tools/bench_results.py).
Usage: bench/run_bench --realtime [--seconds S] [--lockstep-seconds S]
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
import loop_cost  # noqa: E402
from results import append  # noqa: E402

from hil_runtime import wiring  # noqa: E402
from hil_tools.bags.bagio import read_topics  # noqa: E402

SCENARIO = "stochastic-preview-hil"


def _sigma(out: Path, transient_s: float, end_s: float | None = None) -> float:
    """sigma ddz_B of the run from ``transient_s`` (to ``end_s``) [m/s2]."""
    return _sigma_ci(out, transient_s, end_s)[0]


def _sigma_ci(
    out: Path, transient_s: float, end_s: float | None = None, batch_s: float = 1.0
) -> tuple[float, float, float]:
    """sigma ddz_B from ``transient_s`` to ``end_s`` and its 95 % interval by batch means:
    the record cut into ``batch_s`` batches (each several body periods, about independent),
    the interval sigma -+ 1.96 x the standard error of the batches' sigmas."""
    qc = read_topics(out).topics["quarter_car/state"]
    tick = qc["tick"]
    keep = tick >= round(transient_s * 1000)
    if end_s is not None:
        keep &= tick < round(end_s * 1000)
    acc = qc["ddz_b"][keep]
    sigma = float(np.std(acc))
    n = round(batch_s * 1000)
    batches = [float(np.std(acc[i : i + n])) for i in range(0, acc.size - n + 1, n)]
    half = 1.96 * float(np.std(batches, ddof=1)) / np.sqrt(len(batches)) if len(batches) > 1 else 0
    return sigma, sigma - half, sigma + half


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
    ap.add_argument("--seconds", type=float, default=20.0, help="each real-time run and floor")
    ap.add_argument("--lockstep-seconds", type=float, default=60.0)
    args = ap.parse_args()
    rt_s, ls_s = args.seconds, max(args.lockstep_seconds, args.seconds)
    rt = [f"duration_s={rt_s}", "transient_s=1", "clock_mode=realtime"]
    one_wake = [f"{n}.release_offset_us=0" for n in wiring.NODE_NAMES]
    variants = (
        ("multi-process", [*rt, "compose=false"], 0.01),
        ("composed", [*rt, "compose=true"], 0.0),
        ("composed, every node at the period's start", [*rt, "compose=true", *one_wake], 0.0),
        (
            "composed, awake 100 us ahead",
            [*rt, "compose=true", *(f"{n}.wake_ahead_us=100" for n in wiring.NODE_NAMES)],
            0.0,
        ),
    )
    res: dict = {"date": time.strftime("%Y-%m-%d %H:%M"), "realtime": [], "lockstep": {}}
    res["cores"] = loop_cost.cores()
    print("cores", json.dumps(res["cores"]), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        for label, extra in (("multi-process", ["compose=false"]), ("composed", ["compose=true"])):
            out = tmp_p / f"ls_{label}"
            g = loop_cost.graph(label, extra, ls_s, min(8.0, ls_s / 8), out)
            sigma, lo, hi = _sigma_ci(out, 1.0, rt_s)
            res["lockstep"][label] = {**g, "sigma_ddz_b": sigma, "sigma_ci": [lo, hi]}
            print(label, "lockstep", json.dumps(res["lockstep"][label]), flush=True)
        for i, (label, overrides, late_bound) in enumerate(variants):
            fl = graph_bench.floor(rt_s)
            out = tmp_p / f"rt{i}"
            r = graph_bench.run(SCENARIO, overrides, out, 20, profile=min(8.0, rt_s / 3))
            s = _summary(r, out, 1.0)
            s["release_p50_by_node"] = {k.strip("/"): v["p50"] for k, v in r["release_us"].items()}
            res["realtime"].append(
                {"label": label, "floor": fl, "run": s, "goals": _goals(s, fl, late_bound)}
            )
            print(label, json.dumps(s), flush=True)
    (HERE / "realtime.json").write_text(json.dumps(res, indent=2, default=str))
    append(_section(res, rt_s, ls_s))


def _rt(res: dict, label: str) -> dict:
    return next(v for v in res["realtime"] if v["label"] == label)


Goal = tuple[str, bool, str]


def _composed_goals(res: dict) -> list[Goal]:
    """Issue 22's goal 1: the composed graph, lockstep and real time."""
    ls_c = res["lockstep"]["composed"]
    rt_c = _rt(res, "composed")
    c, fl = rt_c["run"], rt_c["floor"]
    floor_1ms = fl["over_1ms"] / fl["samples"]
    lo, hi = ls_c["sigma_ci"]
    return [
        (
            "1: composed lockstep CPU <= 250 us",
            ls_c["cpu_us_per_sample"] <= 250,
            f"{ls_c['cpu_us_per_sample']} us ({ls_c['rtf']:.2f}x real time)",
        ),
        (
            "1: composed real-time CPU <= 300 us",
            c["cpu_us_per_sample"] <= 300,
            f"{c['cpu_us_per_sample']} us",
        ),
        (
            "1: composed, every node's share 1 ms or later <= 1.5 x floor + 0.2 pp",
            c["late_1ms"] <= 1.5 * floor_1ms + 0.002,
            f"{100 * c['late_1ms']:.2f} % (floor {100 * floor_1ms:.2f} %, bound "
            f"{100 * (1.5 * floor_1ms + 0.002):.2f} %)",
        ),
        (
            "1: composed, release p50 <= floor + 50 us",
            c["release_p50_us"] <= fl["p50_us"] + 50,
            f"worst node {c['release_p50_us']:.0f} us (floor {fl['p50_us']:.0f} us); by node "
            + ", ".join(f"{k} {v:.0f}" for k, v in c["release_p50_by_node"].items()),
        ),
        ("1: composed, no input late", c["inputs_late"] == 0.0, f"{100 * c['inputs_late']:.3f} %"),
        ("1: composed, fidelity 1", c["fidelity"] == 1.0, f"{c['fidelity']}"),
        (
            "1: composed, sigma ddz_B inside the lockstep run's 95 % interval",
            lo <= c["sigma_ddz_b"] <= hi,
            f"{c['sigma_ddz_b']:.4f} in [{lo:.4f}, {hi:.4f}] m/s2",
        ),
    ]


def _multi_goals(res: dict) -> list[Goal]:
    """Issue 22's goal 2: one process per node, lockstep and real time."""
    ls_m = res["lockstep"]["multi-process"]
    rt_m = _rt(res, "multi-process")
    return [
        (
            "2: multi-process lockstep CPU <= 900 us",
            ls_m["cpu_us_per_sample"] <= 900,
            f"{ls_m['cpu_us_per_sample']} us ({ls_m['rtf']:.2f}x)",
        ),
        (
            "2: multi-process real time fidelity >= 0.99",
            (rt_m["run"]["fidelity"] or 0.0) >= 0.99,
            f"{rt_m['run']['fidelity']}",
        ),
        (
            "2: multi-process real time inputs late <= 1 %",
            rt_m["run"]["inputs_late"] <= 0.01,
            f"{100 * rt_m['run']['inputs_late']:.2f} %",
        ),
        (
            "2: multi-process sigma ddz_B inside the lockstep run's interval",
            ls_m["sigma_ci"][0] <= rt_m["run"]["sigma_ddz_b"] <= ls_m["sigma_ci"][1],
            f"{rt_m['run']['sigma_ddz_b']:.4f} in [{ls_m['sigma_ci'][0]:.4f}, "
            f"{ls_m['sigma_ci'][1]:.4f}] m/s2",
        ),
    ]


def issue22_goals(res: dict) -> list[Goal]:
    """Issue 22's goals 1-3, each (name, met, the figures)."""
    out = [*_composed_goals(res), *_multi_goals(res)]
    for c3 in res["cores"]:
        out.append(
            (
                f"3: the five cores <= 30 us ({c3['case']})",
                c3["cores_total_us"] <= 30,
                f"{c3['cores_total_us']} us ({c3['cores_us']})",
            )
        )
        out.append(
            (
                f"3: offline reference >= 25 000 samples/s ({c3['case']})",
                c3["reference_samples_per_s"] >= 25_000,
                f"{c3['reference_samples_per_s']} samples/s",
            )
        )
    return out


def _realtime_rows(res: dict) -> list[str]:
    """The real-time runs' table."""
    lines = [
        "",
        "Real time:",
        "",
        "run | status | speed index [us] | floor p50 / 1 ms or later | release p50 (worst "
        "node) | p99 | 1 ms or later | inputs late | fidelity | CPU per sample | sigma ddz_B",
        "---|---|---|---|---|---|---|---|---|---|---",
    ]
    for v in res["realtime"]:
        s, fl = v["run"], v["floor"]
        fid = "-" if s["fidelity"] is None else f"{s['fidelity']:.4f}"
        p99 = "50000 or more" if s["release_p99_us"] >= 50_000 else f"{s['release_p99_us']:.0f}"
        lines.append(
            f"{v['label']} | {s['status']} | {s['speed_index_us']} | {fl['p50_us']:.0f} us / "
            f"{100 * fl['over_1ms'] / fl['samples']:.2f} % | {s['release_p50_us']:.0f} us | "
            f"{p99} us | {100 * s['late_1ms']:.2f} % | {100 * s['inputs_late']:.2f} % | {fid} | "
            f"{s['cpu_us_per_sample']} us | {s['sigma_ddz_b']:.4f} m/s2"
        )
    return lines


def _section(res: dict, rt_s: float, ls_s: float) -> list[str]:
    lines = [
        "",
        f"## The loop's cost against its period (issue 22), {res['date']}",
        "",
        f"Command: `bench/run_bench --realtime --seconds {rt_s:g} --lockstep-seconds {ls_s:g}` "
        f"({SCENARIO}). CPU per sample: every thread of every graph process over a window "
        "after start-up (steady state, /proc). Real time: SCHED_FIFO, CPU latency request "
        "0 us, each run right after its own floor (the empty 1 kHz SCHED_FIFO loop, as long "
        "as the run). Release delay: start of computing sample k minus its due time. sigma "
        f"ddz_B over 1 .. {rt_s:g} s of each run, the lockstep runs' 95 % interval by batch "
        "means (1 s batches).",
        "",
        "Lockstep:",
        "",
        "run | status | real-time factor | speed index [us] | CPU per sample | sigma ddz_B "
        "(95 % interval)",
        "---|---|---|---|---|---",
    ]
    for label, v in res["lockstep"].items():
        lo, hi = v["sigma_ci"]
        lines.append(
            f"{label} | {v['status']} | {v['rtf']:.2f} | {v['speed_index_us']} | "
            f"{v['cpu_us_per_sample']} us | {v['sigma_ddz_b']:.4f} ({lo:.4f} .. {hi:.4f}) m/s2"
        )
    lines += _realtime_rows(res)
    lines += ["", "The pure cores (each alone, inputs held) and the offline reference:", ""]
    for c in res["cores"]:
        lines.append(
            f"* {c['case']} (speed index {c.get('speed_index_us', '-')} us): "
            f"{c['cores_total_us']} us for the five ({c['cores_us']}); the reference "
            f"{c['reference_samples_per_s']} samples/s"
        )
    lines += ["", "Goals (issue 22):", ""]
    for name, ok, text in issue22_goals(res):
        lines.append(f"* {name}: {_mark(ok)}: {text}")
    prof = res["lockstep"]["composed"]["composed"] or {}
    if prof:
        ps = prof["per_sample"]
        lines += [
            "",
            f"The composed loop's own profile in lockstep (wall time per sample): takes "
            f"{ps['take_us']} us, the nodes' samples (with the in-process hand-over and the "
            f"recorder's bag writes) {ps['nodes_us']} us, the recorder's steps "
            f"{ps['recorder_us']} us; {prof['rounds']} rounds, {prof['waits']} waits.",
        ]
    lines += ["", "CPU per sample by thread, lockstep:", ""]
    for label, v in res["lockstep"].items():
        lines += [f"* {label}: " + "; ".join(v["rows"])]
    return lines


if __name__ == "__main__":
    main()
