"""Benchmark of the full graph (five nodes + sim_clock, real processes, real DDS).

* lockstep: real-time factor (sim seconds per wall second) of a 25 s stochastic preview run in
  hil mode: as the orchestrator runs it (SCHED_FIFO and a 0 us CPU latency request), without
  the latency request, and with neither; for the first, the CPU time per sample of every
  thread of every node process (from /proc) and its voluntary context switches;
* realtime: 60 s paced at 1 kHz: ticks, clock overruns, node overruns and late inputs,
  p50 / p99 / max of every node's release delay (its period jitter: start of computing sample
  k minus its due time) and of the loop latency from the plant's set-point (rig/command k) to
  the force that answers it (rig/feedback k+1, on the plant's clock), and the CPU time per
  sample of every thread; right before it, the machine's own floor for the same quantity: an
  empty 1 kHz SCHED_FIFO loop that only sleeps to its due times (bench/machine_latency.py);
* a speed index of the machine before each run (us per step of the plant's core model): this
  VM's speed varies from minute to minute;
* analysis: wall time of analysing the 25 s run (metrics, CSV, plots);
* the cost of one Fast DDS publish to 0, 1 and 3 reader processes (bench/publish_bench.py),
  with and without the CPU latency request.

Writes bench/results.json and appends its narrative to bench/HISTORY.md.
Usage: bench/run_bench [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from hil_tools.analysis.runs import analyze
from hil_tools.bags.bagio import read_topics, tick_report
from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import apply_overrides, named

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import machine_latency  # noqa: E402

HZ = os.sysconf("SC_CLK_TCK")


def _threads(pid: int) -> dict[tuple[int, str], tuple[float, int, int]]:
    """CPU seconds, voluntary context switches and page faults of every thread of ``pid``."""
    out: dict[tuple[int, str], tuple[float, int, int]] = {}
    task_dir = Path(f"/proc/{pid}/task")
    if not task_dir.exists():
        return out
    for t in task_dir.iterdir():
        try:
            st = (t / "stat").read_text()
            comm = (t / "comm").read_text().strip()
            status = (t / "status").read_text()
        except OSError:
            continue
        f = st[st.rindex(")") + 2 :].split()
        cs = next(
            int(line.split()[1])
            for line in status.splitlines()
            if line.startswith("voluntary_ctxt_switches")
        )
        out[(int(t.name), comm)] = ((int(f[11]) + int(f[12])) / HZ, cs, int(f[7]) + int(f[9]))
    return out


def _node_pids(r: Run) -> dict[str, int]:
    """The node processes below our own ``ros2 run`` wrappers."""
    pids = {}
    for p in r.procs:
        tasks = Path(f"/proc/{p.popen.pid}/task")
        if not tasks.is_dir():
            continue  # ended already (a run that failed early)
        for task in tasks.iterdir():
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            if kids:
                pids[p.name] = int(kids[0])
    return pids


def _tick(log: Path) -> int:
    ticks = re.findall(r"progress tick=(\d+)", log.read_text()) if log.exists() else []
    return int(ticks[-1]) if ticks else 0


def _profile(r: Run, window_s: float = 8.0, strict: bool = True) -> dict:
    """CPU per sample of each thread kind over ``window_s`` of the running graph (``strict``
    False: a run that ended before the window closed gives ``{"ended_early": True}``)."""
    log = r.recorder_log
    deadline = time.monotonic() + 60
    while _tick(log) == 0 and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    pids = _node_pids(r)
    a = {n: _threads(pid) for n, pid in pids.items()}
    k0 = _tick(log)
    time.sleep(window_s)
    b = {n: _threads(pid) for n, pid in pids.items()}
    if not all(b.values()):
        if not strict:
            return {"samples": 0, "ended_early": True}
        raise RuntimeError("the run ended before the profile window closed: make it longer")
    n = max(_tick(log) - k0, 1)
    prof: dict = {"samples": n}
    faults: dict[str, float] = {}
    for name in b:
        kinds: dict[str, list[float]] = {}
        for key, (cpu, cs, flt) in b[name].items():
            c0, s0, f0 = a.get(name, {}).get(key, (0.0, 0, 0))
            kind = "main" if key[1] == name[:15] else re.sub(r"[.\d]+$", "", key[1])
            acc = kinds.setdefault(kind, [0.0, 0.0])
            acc[0] += (cpu - c0) / n * 1e6
            acc[1] += (cs - s0) / n
            faults[name] = faults.get(name, 0.0) + (flt - f0) / n
        prof[name] = {
            k: {"cpu_us": round(v[0]), "wakeups": round(v[1], 2)}
            for k, v in kinds.items()
            if v[0] >= 0.5 or v[1] >= 0.005
        }
    prof["page_faults_per_sample"] = {k: round(v, 4) for k, v in faults.items()}
    return prof


#: A Fast DDS default profile that changes nothing (Fast DDS's own writer defaults), to
#: measure the run without config/fastdds_profile.xml.
PLAIN_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="plain_writer" is_default_profile="true">
    <qos><disable_heartbeat_piggyback>false</disable_heartbeat_piggyback></qos>
  </data_writer>
</profiles>
"""


def _node_report(out: Path, n_ticks: int) -> dict:
    """What the run's bag says of its nodes: the late inputs, overruns, release delays and
    dropped outputs by node, the samples missing by topic, the plant's loop latency."""
    bag = read_topics(out)
    missing = {t: v["missing"] for t, v in tick_report(bag, n_ticks).items()}
    late = {}
    overruns = {}
    last: dict = {}
    for d in bag.diagnostics:
        late[d["name"]] = max(late.get(d["name"], 0), int(d.get("late_inputs", 0)))
        overruns[d["name"]] = max(overruns.get(d["name"], 0), int(d.get("overruns", 0)))
        last[d["name"]] = d
    release = {
        n: {
            **{q: float(d[f"release_{q}_us"]) for q in ("p50", "p99", "max")},
            "n": int(d["release_n"]),
            "ge_200us": int(d["release_200us_or_more"]),
        }
        for n, d in last.items()
        if "release_p50_us" in d
    }
    plant = last.get("/plant", {})
    loop = (
        {q: float(plant[f"loop_latency_{q}_us"]) for q in ("p50", "p99", "max")}
        if "loop_latency_p50_us" in plant
        else None
    )
    return {
        "node_late_inputs": late,
        "node_overruns": overruns,
        "missing_in_bag": missing,
        "dropped_outputs": {n: int(d.get("dropped_outputs", 0)) for n, d in last.items()},
        "release_us": release,
        "plant_loop_latency_us": loop,
    }


def run(
    name: str,
    overrides: list[str],
    out: Path,
    rt: int,
    cpu_latency: bool = True,
    profile: float = 0.0,
    fastdds_profile: Path | None = None,
    strict: bool = True,
    clock_params: dict | None = None,
) -> dict:
    """One run as the orchestrator makes it; ``fastdds_profile`` replaces the run's Fast DDS
    profile; ``clock_params`` are given to the recorder on top of the orchestrator's."""
    args = (name, overrides, out, rt, cpu_latency, profile, strict, clock_params)
    if fastdds_profile is None:
        return _run(*args)
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(fastdds_profile)
    try:
        return _run(*args)
    finally:
        del os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]


def _run(name: str, overrides: list[str], out: Path, rt: int, *opts: Any) -> dict:
    cpu_latency, profile, strict, clock_params = opts  # as run() has them
    sc = apply_overrides(named(name), overrides)
    speed = machine_latency.speed_index()
    t0 = time.monotonic()
    r = Run(
        sc,
        out,
        rt_priority=rt,
        progress=False,
        cpu_latency=cpu_latency,
        extra_clock_params=clock_params,
    )
    box: dict = {}
    busy0, steal0 = machine_latency.cpu_seconds()
    th = threading.Thread(target=lambda: box.setdefault("res", r.execute()))
    th.start()
    try:
        prof = _profile(r, profile, strict) if profile else None
    finally:
        th.join()
    busy1, steal1 = machine_latency.cpu_seconds()
    res = box["res"]
    wall = time.monotonic() - t0
    cpu = {
        "busy_s": round(busy1 - busy0, 1),
        "steal_s": round(steal1 - steal0, 2),
        "wall_s": round(wall, 1),
    }
    timing = json.loads((out / "timing.json").read_text())
    nodes = _node_report(out, sc.n_ticks)
    manifest = json.loads((out / "manifest.json").read_text())
    return {
        "scenario": sc.name,
        "overrides": overrides,
        "status": res.status,
        "wall_incl_startup_s": round(wall, 1),
        "timing": timing,
        "cpu": cpu,
        **nodes,
        "rt_priority": manifest["rt_priority"],
        "speed_index_us": round(speed, 2),
        "cpu_dma_latency": manifest["cpu_dma_latency"],
        "profile": prof,
    }


def publish_costs(cpu_latency: bool, args: list[str] | None = None) -> list[dict]:
    cmd = [sys.executable, str(HERE / "publish_bench.py"), *(args or ["--readers", "0", "1", "3"])]
    if cpu_latency:
        cmd.append("--cpu-latency")
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=600)
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def _profile_rows(prof: dict) -> tuple[int, list[str]]:
    total = sum(
        v["cpu_us"] for name, kinds in prof.items() if name not in _META for v in kinds.values()
    )
    rows = []
    for name, kinds in prof.items():
        if name in _META:
            continue
        rows.append(
            f"{name} | {sum(v['cpu_us'] for v in kinds.values())} | "
            + ", ".join(f"{k} {v['cpu_us']} us ({v['wakeups']} wake-ups)" for k, v in kinds.items())
        )
    return total, rows


#: keys of a profile that are not processes
_META = ("samples", "page_faults_per_sample")


def _rtf(x: dict) -> str:
    return f"{x['timing']['real_time_factor']:.2f}"


def _pct(n: int, d: int) -> str:
    return f"{100.0 * n / d:.1f} %" if d else "-"


def _release_rows(r: dict, fl: dict) -> list[str]:
    """Release delay rows of the real-time run ``r``, the machine's floor ``fl`` first."""
    rows = [
        f"empty loop, right before (the machine's floor) | {fl['p50_us']:.0f} | "
        f"{fl['p99_us']:.0f} | {fl['max_us']:.0f} | {_pct(fl['over_200us'], fl['samples'])}"
        f" | {_pct(fl['over_1ms'], fl['samples'])}"
    ]
    for n, v in r["release_us"].items():
        # a percentile in the histogram's overflow bin (50 ms or more) is reported as the max
        p99 = "50000 or more" if v["p99"] >= 50_000 else f"{v['p99']:.0f}"
        rows.append(
            f"{n.strip('/')} | {v['p50']:.0f} | {p99} | {v['max']:.0f} | "
            f"{_pct(v['ge_200us'], v['n'])} | "
            f"{_pct(r['node_overruns'].get(n, 0), v['n'])}"
        )
    return rows


def floor(seconds: float) -> dict:
    """The empty 1 kHz loop (bench/machine_latency.py) under the orchestrator's conditions."""
    from hil_tools.machine.realtime import CpuLatencyRequest

    req = CpuLatencyRequest()
    try:
        r = machine_latency.measure(seconds, 20)
    finally:
        req.release()
    r["cpu_dma_latency"] = req.reason
    r["spin"] = [machine_latency.spin_gaps(min(seconds, 10.0), cpu) for cpu in (0, 1)]
    return r


def measure(quick: bool) -> dict:
    """Every run of the benchmark (results.json's content)."""
    lock_s, rt_s = (15, 10) if quick else (35, 60)
    results: dict = {"host": {"cpus": os.cpu_count(), "platform": platform.platform()}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        base = [f"duration_s={lock_s + 5}", "transient_s=5"]
        results["lockstep_fifo"] = run(
            "stochastic-preview-hil",
            base,
            tmp_p / "ls_fifo",
            20,
            profile=2.0 if quick else 8.0,
        )
        # the same run twice more: this VM's speed varies from minute to minute
        results["lockstep_repeats"] = [
            run("stochastic-preview-hil", base, tmp_p / f"ls_rep{i}", 20) for i in range(2)
        ]
        results["lockstep_fifo_halt"] = run(
            "stochastic-preview-hil", base, tmp_p / "ls_halt", 20, cpu_latency=False
        )
        results["lockstep_plain"] = run(
            "stochastic-preview-hil", base, tmp_p / "ls_plain", 0, cpu_latency=False
        )
        plain_xml = tmp_p / "plain_profile.xml"
        plain_xml.write_text(PLAIN_PROFILE, encoding="utf-8")
        results["lockstep_no_profile"] = [
            run(
                "stochastic-preview-hil",
                base,
                tmp_p / f"ls_noprof{i}",
                20,
                fastdds_profile=plain_xml,
            )
            for i in range(2)
        ]
        # the analysis goal is for a 20 s run
        run("stochastic-preview-hil", ["duration_s=20", "transient_s=5"], tmp_p / "an", 20)
        t0 = time.monotonic()
        analyze([tmp_p / "an"])
        results["analysis_20s_run_s"] = round(time.monotonic() - t0, 2)
        results["floor"] = floor(rt_s)
        rt_base = [f"duration_s={rt_s}", "transient_s=1", "clock_mode=realtime"]
        results["realtime"] = run(
            "stochastic-preview-hil", rt_base, tmp_p / "rt", 20, profile=2.0 if quick else 8.0
        )
        # the option: after a stall of 10 samples or more, compute without publishing
        results["realtime_catchup"] = run(
            "stochastic-preview-hil",
            rt_base
            + [
                f"{n}.catchup_ticks=10"
                for n in ("road_preview", "plant", "controller", "actuator_valve", "bridge")
            ],
            tmp_p / "rt_catchup",
            20,
        )
    results["publish_halt"] = publish_costs(False)
    results["publish_poll"] = publish_costs(True)
    return results


def _lockstep_lines(results: dict, quick: bool, lock_s: int) -> list[str]:
    f, h, p = (results[k] for k in ("lockstep_fifo", "lockstep_fifo_halt", "lockstep_plain"))
    total, prof_rows = _profile_rows(f["profile"])
    return [
        "# Benchmark results",
        "",
        f"Command: `bench/run_bench{' --quick' if quick else ''}` "
        f"({results['host']['cpus']} cores, {results['host']['platform']}).",
        "",
        "The machine's speed index before each run is the time of one step of the plant's "
        "core model in a plain loop (us; lower is faster): this VM's speed changes from minute "
        "to minute (measured once, right before the run, it is only a hint).",
        "",
        "## Lockstep (goal: at least 2x real time)",
        "",
        f"run (stochastic-preview-hil, {lock_s + 5} s) | real-time factor | wall time incl. "
        "start-up | speed index [us]",
        "---|---|---|---",
        f"SCHED_FIFO, CPU latency request 0 us (the orchestrator's default; "
        f"{f['cpu_dma_latency']}) | {_rtf(f)} | {f['wall_incl_startup_s']} s | "
        f"{f['speed_index_us']}",
        *[
            f"the same, run again right after | {_rtf(x)} | {x['wall_incl_startup_s']} s | "
            f"{x['speed_index_us']}"
            for x in results["lockstep_repeats"]
        ],
        *[
            f"the same without config/fastdds_profile.xml (Fast DDS's writer defaults) | {_rtf(x)} "
            f"| {x['wall_incl_startup_s']} s | {x['speed_index_us']}"
            for x in results["lockstep_no_profile"]
        ],
        f"SCHED_FIFO, idle CPUs halt (`--cpu-idle`) | {_rtf(h)} | {h['wall_incl_startup_s']} s "
        f"| {h['speed_index_us']}",
        f"normal scheduling, idle CPUs halt | {_rtf(p)} | {p['wall_incl_startup_s']} s | "
        f"{p['speed_index_us']}",
        "",
        f"CPU time per sample in the first run ({f['profile']['samples']} samples measured; "
        f"total {total} us per sample on 2 cores):",
        "",
        "process | us per sample | threads: CPU per sample (voluntary context switches per sample)",
        "---|---|---",
        *prof_rows,
        "",
    ]


def _realtime_lines(results: dict, rt_s: int) -> list[str]:
    r, fl = results["realtime"], results["floor"]
    t = r["timing"]
    ticks = t["ticks"]
    rel_rows = _release_rows(r, fl)
    loop = r["plant_loop_latency_us"]
    return [
        f"## Real time, {rt_s} s at 1 kHz (goal: no overrun, p99 jitter under 200 us)",
        "",
        f"SCHED_FIFO and the CPU latency request ({r['cpu_dma_latency']}); the nodes "
        'staggered within the period (docs, "Timing"); speed index '
        f"{r['speed_index_us']} us.",
        "",
        f"* ticks: {ticks}, received per topic: {t['received']}",
        f"* clock overruns (a /clock more than 1 ms late): {t['clock_overruns']}",
        f"* node overruns: {r['node_overruns']}",
        f"* late inputs per node: {r['node_late_inputs']}",
        "* loop latency rig/command k -> rig/feedback k+1 on the plant's clock [us]: "
        + (
            f"p50 {loop['p50']:.0f}, p99 {loop['p99']:.0f}, max {loop['max']:.0f}"
            if loop
            else "not reported"
        ),
        f"* the machine during the run (/proc/stat): {r['cpu']['busy_s']} CPU-seconds busy and "
        f"{r['cpu']['steal_s']} s stolen by the host in {r['cpu']['wall_s']} s of wall time "
        "(2 vCPUs)",
        "",
        "Period jitter: the release delay of each node (start of computing sample k minus its "
        "due time), against the same quantity of an empty SCHED_FIFO loop that only sleeps to "
        f"its 1 kHz due times, measured for {rt_s} s right before the graph "
        f"(bench/machine_latency.py; {fl['cpu_dma_latency']}; meanwhile {fl['steal_s']:.2f} s "
        "stolen by the host). A thread that only reads the clock in a loop, on an otherwise "
        "idle machine, right after: "
        + "; ".join(
            f"vCPU {g['cpu']}: {g['gaps']} gaps of 200 us or more in {g['seconds']:.0f} s, "
            f"{g['gaps_over_10ms']} of 10 ms or more, {g['lost_s']:.2f} s lost, the longest "
            f"{g['max_gap_us'] / 1e3:.1f} ms"
            for g in fl["spin"]
        )
        + ".",
        "",
        "loop | p50 [us] | p99 [us] | max [us] | 200 us or later | 1 ms or later (overrun)",
        "---|---|---|---|---|---",
        *rel_rows,
        "",
    ]


def _catchup_lines(results: dict) -> list[str]:
    r = results["realtime"]
    ticks = r["timing"]["ticks"]
    rt_total, rt_rows = _profile_rows(r["profile"])
    pub_rows = [
        f"{a['readers']} | {a['median_us']} | {b['median_us']}"
        for a, b in zip(results["publish_halt"], results["publish_poll"], strict=True)
    ]
    c = results["realtime_catchup"]
    c_loop = c["plant_loop_latency_us"]
    c_rel = max(v["p99"] for v in c["release_us"].values())
    c_over = max(c["node_overruns"].values())
    c_miss = max(c["missing_in_bag"].values())
    return [
        "The same run with `catchup_ticks` = 10 on every node (a node 10 or more samples "
        'behind computes without publishing, docs, "Timing"): '
        f"overruns at most {c_over} per node ({_pct(c_over, ticks)}), release p99 at most "
        f"{c_rel:.0f} us, loop latency p50 / p99 / max "
        + (
            f"{c_loop['p50']:.0f} / {c_loop['p99']:.0f} / {c_loop['max']:.0f} us"
            if c_loop
            else "not reported"
        )
        + f", and up to {c_miss} samples ({_pct(c_miss, ticks)}) missing from the bag on a "
        f"topic (dropped outputs per node: {c['dropped_outputs']}); the default run above "
        f"misses {max(r['missing_in_bag'].values())}.",
        "",
        f"CPU time per sample in real time ({r['profile']['samples']} samples measured; total "
        f"{rt_total} us per sample on 2 cores):",
        "",
        "process | us per sample | threads: CPU per sample (voluntary context switches per sample)",
        "---|---|---",
        *rt_rows,
        "",
        "## One Fast DDS publish (bench/publish_bench.py)",
        "",
        "Reliable, transient local, keep-last 1000, the run's Fast DDS profile, one rclpy "
        "process to N reader processes, the publisher sleeping 0.8 ms between samples as a "
        "node does.",
        "",
        "readers | median [us], idle CPUs halt | median [us], CPU latency request 0 us",
        "---|---|---",
        *pub_rows,
        "",
        "## Analysis",
        "",
        "* analysing a 20 s run (metrics, CSV, plots): "
        f"{results['analysis_20s_run_s']} s (goal for 20 s: under 5 s)",
        "",
        "## What limits it",
        "",
        *LIMITS,
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    args = ap.parse_args()
    lock_s, rt_s = (15, 10) if args.quick else (35, 60)
    results = measure(args.quick)
    (HERE / "results.json").write_text(json.dumps(results, indent=2))
    lines = [
        *_lockstep_lines(results, args.quick, lock_s),
        *_realtime_lines(results, rt_s),
        *_catchup_lines(results),
    ]
    # the dated narrative goes to HISTORY.md; RESULTS.md is generated from results.json
    with open(HERE / "HISTORY.md", "a") as fh:
        fh.write("\n" + "\n".join(lines) + "\n")
    print("\n".join(lines))


#: The analysis of the numbers above (what they have shown in every run of this bench so far).
LIMITS = [
    "* **The machine's floor.** Even the empty loop, alone on the idle machine, wakes a whole "
    "period late or more for several per cent of its samples, and its p99 is in the "
    "milliseconds: the host takes the vCPUs away for 10-100 ms at a time (the spinning "
    'thread\'s gaps). No program on this VM can meet "no overrun, p99 under 200 us". The '
    "graph's tail is these stalls, amplified: after one, every node computes each sample it "
    "missed, and with the CPU per sample of the real-time table on two cores it catches up at "
    "not much more than real time, so a stall costs a few times its length in late samples "
    "(the overrun column: the graph against the floor). At the median the graph is within "
    "about 100 us of the floor. `catchup_ticks` trades bag completeness for a faster "
    "recovery (the paragraph above the table).",
    "* **Lockstep is CPU-bound.** The CPU per sample adds up to about two cores' worth per "
    "wall second. A node's main thread spends it in the Fast DDS publish (native: "
    "shared-memory transport, about 20 us per reader), in the wait-set wake-up and take, "
    "and in Python glue; the models take 5-12 us per sample. Before the Fast DDS profile (below) "
    "the same code ranged from 1.5x to 2.2x between runs of this bench and single runs on "
    "this VM; the rows with and without it above show what it changes.",
    "* **Real time costs more CPU per sample than lockstep** (the tables): every wake-up is a "
    "separate, cold event where lockstep batches several samples per wake-up, and the "
    "interpreter runs cold after each 1 ms sleep. The graph then keeps the two vCPUs "
    "mostly busy, so any stall of the host queues every node behind it.",
    "* **Measured fixes, each in the code:** messages taken and published as CDR bytes "
    "instead of rclpy message objects (a take and decode 3-5 us instead of 12-18 us, "
    "bench/codec_bench.py); /clock in strides of half the lookahead (5 deliveries per sample "
    "before); parameter services served by a thread of their own; SCHED_FIFO; a Fast DDS "
    "profile for the run's writers (config/fastdds_profile.xml: no heartbeat piggybacked on "
    "the data, a heartbeat every 100 ms; in 4 + 4 lockstep runs of 40 s with and without it, "
    "in alternating rounds, 692-965 us of CPU per sample and 2.13-2.52x against 920-1047 us "
    "and 1.77-2.15x; the rows above repeat it; the A/B was a script of its own, not this "
    "bench); the 0 us CPU "
    "latency request (this VM's cpuidle driver, haltpoll, halts an idle vCPU and the woken "
    "thread then runs slowly: see the publish table); in real time, time-triggered nodes "
    "(/clock only every 5 samples, for the epoch), staggered release offsets (all five were "
    "due at one instant and queued on two cores: release p50 100-300 us before, about 100 us "
    "after), and inputs taken when a sample is due rather than on arrival (one wake-up per "
    "sample and node).",
    "* **Tried and not kept (measured):** best-effort QoS, UDP instead of shared memory, "
    "asynchronous publishing, a history depth of 100, a shorter heartbeat period alone "
    "(piggybacked heartbeats left on: 1.95x in two runs of the A/B above), lookahead 20, the "
    "recorder above the nodes' priority (it then woke for every "
    "message: 0.7x), the recorder below it (it fell behind and the writers' publish stalled "
    "for 40-60 ms), each node process pinned to one vCPU (lockstep 1.8-2.05x against "
    "1.8-2.2x unpinned, no gain).",
    "* **Left as it is:** the recorder writes the bag in its loop (rosbags: a few us per "
    "message, bench/codec_bench.py) and closes an MCAP chunk every 0.25 s (1-2 ms).",
]


if __name__ == "__main__":
    main()
