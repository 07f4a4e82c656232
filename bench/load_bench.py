"""Real time beside other work (issue 35): the floor and real-time runs, quiet, under free load
and under load confined away from the loop's CPU, in one sitting.

The load is hil_tools.machine.loadgen's (CPU, memory bandwidth, disk writes with fsync,
localhost UDP:
ordinary processes at normal priority). The loop runs on ``--loop-cpu`` (the scenario's
``loop_cpus``) in every condition; only where the load runs changes:

* quiet: no load;
* free: the load on every CPU (the loop's too), as on a lab PC that nobody configured;
* confined: the load on the other CPUs only, as ``isolcpus`` or ``scripts/isolate`` keep it;
* confined, no disk: the same without the disk writer (on this VM the disk's I/O makes the
  hypervisor take a busy vCPU away for tens of milliseconds: the busy floor shows it).

Per condition the floor is measured twice: idle, and with the loop's CPU kept busy below the
loop (a SCHED_IDLE spinner), which is what a real loop's vCPU looks like to the host.

Per condition: the floors (the empty 1 kHz SCHED_FIFO loop on the loop's CPU,
hil_tools.machine.rtcheck.floor), then in real time, composed, the virtual rig
(``stochastic-preview-hil``) and the rig over the link against the C rig server
(``stochastic-preview-hil-udp``, linear spring). Then the issue's "done when": ``--repeat``
more link runs under each confined load (3 of 3 with the first). Per run: status, the late share
(the worst node's samples released 1 ms or more late) and the longest late stretch against
the budget (1 %), the rig RUNNING, complete and its reasons, sigma ddz_B against the lockstep
run's 95 % interval, steady CPU and page faults per sample.

Writes bench/load.json and appends a section to bench/HISTORY.md
(bench/RESULTS.md is generated from the JSON: python tools/bench_results.py).
Usage: python bench/load_bench.py [--seconds 20] [--floor-seconds 10] [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import graph_bench  # noqa: E402
from results import append  # noqa: E402

from hil_tools.analysis.runs import analyze  # noqa: E402
from hil_tools.machine.loadgen import Load  # noqa: E402
from hil_tools.machine.realtime import CpuLatencyRequest  # noqa: E402
from hil_tools.machine.rtcheck import floor  # noqa: E402
from hil_tools.run.scenario import apply_overrides, named  # noqa: E402

KINDS = ("cpu", "mem", "disk", "net")
RIGS = {
    "virtual rig": ("stochastic-preview-hil", []),
    "link, C server": (
        "stochastic-preview-hil-udp",
        ["bridge.spring=linear", "rig_server=c"],
    ),
}


def _lockstep(name: str, overrides: list[str]) -> tuple[float, float, float]:
    """sigma ddz_B of the offline reference (= the lockstep run) and its 95 % interval."""
    from airspring_graph.reference import simulate
    from hil_tools.analysis.signals import std_ci
    from hil_tools.run.reference_config import graph_config

    sc = apply_overrides(named(name), [*overrides, "clock_mode=lockstep"])
    ref = simulate(graph_config(sc), sc.n_ticks)["quarter_car/state"]
    acc = ref["ddz_b"][ref["tick"] >= round(sc.transient_s * 1000)].astype(float)
    lo, hi, _ = std_ci(acc, 1e-3, None, None, level=0.95)
    return float(np.std(acc)), lo, hi


#: condition -> (the load's kinds, confined to the other CPUs?); quiet: no load
CONDITIONS: dict[str, tuple[tuple[str, ...], bool] | None] = {
    "quiet": None,
    "free": (KINDS, False),
    "confined": (KINDS, True),
    "confined, no disk": (("cpu", "mem", "net"), True),
}


def _load(condition: str, loop_cpu: int) -> Load | None:
    spec = CONDITIONS[condition]
    if spec is None:
        return None
    others = frozenset(os.sched_getaffinity(0)) - {loop_cpu}
    return Load(spec[0], cpus=others if spec[1] else None)


def _busy_floor(seconds: float, loop_cpu: int) -> dict[str, Any]:
    """The floor with the loop's CPU kept busy below it (loadgen's ``idle``: a SCHED_IDLE
    spinner there, which the SCHED_FIFO loop preempts at once): what the host does to a vCPU
    that wants to run. On this VM a busy vCPU beside disk load loses tens of milliseconds at a
    time to the hypervisor (steal), which no placement inside the guest can prevent."""
    with Load(("idle",), cpus=frozenset({loop_cpu})):
        time.sleep(0.2)
        return _floor(seconds, loop_cpu)


def _floor(seconds: float, loop_cpu: int) -> dict[str, Any]:
    req = CpuLatencyRequest()
    try:
        return floor(seconds, 20, loop_cpu)
    finally:
        req.release()


def _run(rig: str, seconds: float, loop_cpu: int, out: Path) -> dict[str, Any]:
    name, extra = RIGS[rig]
    overrides = [
        f"duration_s={seconds}",
        "transient_s=5" if seconds >= 20 else "transient_s=2",
        "clock_mode=realtime",
        f"loop_cpus={loop_cpu}",
        *extra,
    ]
    r = graph_bench.run(name, overrides, out, 20)
    (m,) = analyze([out], None, plots=False)
    sigma, lo, hi = _lockstep(name, [o for o in overrides if not o.startswith("loop_cpus")])
    t = r["timing"]
    got = m["body_acc_std_mps2"]
    return {
        "rig": rig,
        "status": r["status"],
        "speed_index_us": r["speed_index_us"],
        "late_share": m["late_share"],
        "late_stretch_max": m["late_stretch_max"],
        "realtime_held": m["realtime_held"],
        "rig_not_running": m["rig_not_running"],
        "complete": m["complete"],
        "incomplete_because": m["incomplete_because"],
        "fidelity": m["fidelity"],
        "sigma_ddz_b": got,
        "lockstep": [sigma, lo, hi],
        "sigma_inside": got is not None and lo <= got <= hi,
        "steal_s": r["cpu"]["steal_s"],
        "cpu_us_per_sample": t.get("cpu_us_per_sample_steady"),
        "page_faults_per_sample": t.get("page_faults_per_sample_steady"),
        "loop": t.get("loop"),
    }


def _condition(condition: str, args: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    load = _load(condition, args.loop_cpu)
    res: dict[str, Any] = {"condition": condition, "load": None, "runs": []}
    if load is not None:
        load.start()
        res["load"] = load.describe()
    try:
        time.sleep(1.0 if load is not None else 0.0)  # the load under way
        res["floor"] = _floor(args.floor_seconds, args.loop_cpu)
        res["busy_floor"] = _busy_floor(args.floor_seconds, args.loop_cpu)
        print(json.dumps({"condition": condition, "floor": res["floor"]}), flush=True)
        for i, rig in enumerate(RIGS):
            r = _run(rig, args.seconds, args.loop_cpu, tmp / f"{condition}_{i}")
            res["runs"].append(r)
            print(json.dumps({"condition": condition, **r}, default=str), flush=True)
        if condition.startswith("confined"):
            for j in range(args.repeat):
                out = tmp / f"rep_{condition[-4:]}_{j}"
                r = _run("link, C server", args.seconds, args.loop_cpu, out)
                res["runs"].append(r)
                print(json.dumps({"condition": condition, **r}, default=str), flush=True)
    finally:
        if load is not None:
            load.stop()
    return res


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.2f} %"


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.4f}"


def _row(c: dict[str, Any], r: dict[str, Any]) -> str:
    sigma, lo, hi = r["lockstep"]
    why = "; ".join(r["incomplete_because"])
    return (
        f"{c['condition']} | {r['rig']} | {r['status'][:50]} | {r['speed_index_us']} us | "
        f"{_pct(c['floor']['share_1ms'])} | {_pct(r['late_share'])} | "
        f"{r['late_stretch_max']} | {'yes' if r['rig_not_running'] == 0 else 'no'} | "
        f"{'yes' if r['complete'] else 'no: ' + why[:120]} | "
        f"{_num(r['sigma_ddz_b'])} | {sigma:.4f} [{lo:.4f}, {hi:.4f}] | "
        f"{r['cpu_us_per_sample']} us | {r['page_faults_per_sample']} | {r['steal_s']} s"
    )


def _section(res: dict[str, Any]) -> list[str]:
    lines = [
        "",
        f"## Real time beside other work (issue 35), {res['date']}",
        "",
        f"Command: `python bench/load_bench.py {res['argv']}` ({res['seconds']:g} s runs, real "
        f"time, composed, SCHED_FIFO, the loop on CPU {res['loop_cpu']} (`loop_cpus`) in every "
        "condition). Load: hil_tools.machine.loadgen, CPU + memory bandwidth + disk writes with "
        "fsync "
        "+ localhost UDP, ordinary processes at normal priority; free: on every CPU, confined: "
        "on the other CPUs only. Floor: the empty 1 kHz SCHED_FIFO loop on the loop's CPU, "
        f"{res['floor_seconds']:g} s, right before the condition's runs. Late: samples the "
        "worst node released 1 ms or more after they were due (budget 1 %); stretch: the "
        "longest run of such samples in a row.",
        "",
        "load | rig | status | speed index | floor 1 ms late | late | longest stretch | "
        "rig RUNNING | complete | sigma ddz_B | lockstep [95 %] | CPU per sample | page "
        "faults per sample | host steal (both vCPUs)",
        "---|---|---|---|---|---|---|---|---|---|---|---|---|---",
    ]
    for c in res["conditions"]:
        lines += [_row(c, r) for r in c["runs"]]
    lines += [
        "",
        "Floor per condition (p50 / p99 / max wake-up latency, share >= 1 ms, host steal), "
        "idle and with the loop's CPU kept busy below the loop (a SCHED_IDLE spinner):",
        "",
    ]
    for c in res["conditions"]:
        f, b = c["floor"], c["busy_floor"]
        lines.append(
            f"* {c['condition']} ({c['load'] or 'no load'}): {f['p50_us']:.0f} / "
            f"{f['p99_us']:.0f} / {f['max_us']:.0f} us, {_pct(f['share_1ms'])}, steal "
            f"{f['steal_s']:.2f} s; busy: {b['p99_us']:.0f} / {b['max_us']:.0f} us, "
            f"{_pct(b['share_1ms'])}, steal {b['steal_s']:.2f} s"
        )
    lines.append("")
    for cond in ("confined", "confined, no disk"):
        done = [r for c in res["conditions"] if c["condition"] == cond for r in c["runs"]]
        done = [r for r in done if r["rig"] == "link, C server"]
        ok = [r for r in done if _held(r)]
        lines.append(
            f"* Done when ({cond} load, over the link, C server): {len(ok)} of {len(done)} "
            "runs with at most 1 % late, the rig RUNNING throughout and sigma inside "
            "lockstep's interval."
        )
    return lines


def _held(r: dict[str, Any]) -> bool:
    return (
        r["late_share"] is not None
        and r["late_share"] <= 0.01
        and r["rig_not_running"] == 0
        and r["sigma_inside"]
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--floor-seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=2, help="more confined link runs")
    ap.add_argument("--loop-cpu", type=int, default=max(os.sched_getaffinity(0)))
    ap.add_argument("--only", nargs="*", choices=tuple(CONDITIONS))
    ap.add_argument("--out", type=Path, default=HERE / "load.json")
    ap.add_argument("--no-results", action="store_true", help="do not append to HISTORY.md")
    args = ap.parse_args()
    res: dict[str, Any] = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "argv": " ".join(sys.argv[1:]),
        "seconds": args.seconds,
        "floor_seconds": args.floor_seconds,
        "loop_cpu": args.loop_cpu,
        "conditions": [],
    }
    with tempfile.TemporaryDirectory() as tmp:
        for condition in args.only or tuple(CONDITIONS):
            res["conditions"].append(_condition(condition, args, Path(tmp)))
    args.out.write_text(json.dumps(res, indent=2, default=str))
    if not args.no_results:
        append(_section(res))


if __name__ == "__main__":
    main()
