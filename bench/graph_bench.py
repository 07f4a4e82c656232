"""Benchmark of the full graph (five nodes + sim_clock, real processes, real DDS).

* lockstep: real-time factor (sim seconds per wall second) of a 25 s stochastic preview run in
  hil mode: as the orchestrator runs it (SCHED_FIFO and a 0 us CPU latency request), without
  the latency request, and with neither; for the first, the CPU time per sample of every
  thread of every node process (from /proc) and its voluntary context switches;
* realtime: 60 s paced at 1 kHz: ticks, clock overruns, node overruns and late inputs, and
  p50 / p99 / max of the clock's period jitter and of the loop latency from the plant's
  set-point (rig/command k) to the force that answers it (rig/feedback k+1), both measured in
  the recorder process;
* analysis: wall time of analysing the 25 s run (metrics, CSV, plots);
* the cost of one Fast DDS publish to 0, 1 and 3 reader processes (bench/publish_bench.py),
  with and without the CPU latency request.

Writes bench/RESULTS.md (and bench/results.json). Usage: bench/run_bench [--quick]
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

from hil_tools.analysis import analyze
from hil_tools.bagio import read_topics
from hil_tools.orchestrator import Run
from hil_tools.scenario import apply_overrides, named

HERE = Path(__file__).resolve().parent


HZ = os.sysconf("SC_CLK_TCK")


def _threads(pid: int) -> dict[tuple[int, str], tuple[float, int]]:
    """CPU seconds and voluntary context switches of every thread of ``pid``."""
    out: dict[tuple[int, str], tuple[float, int]] = {}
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
        f = st[st.rindex(")") + 2:].split()
        cs = next(int(line.split()[1]) for line in status.splitlines()
                  if line.startswith("voluntary_ctxt_switches"))
        out[(int(t.name), comm)] = ((int(f[11]) + int(f[12])) / HZ, cs)
    return out


def _node_pids(r: Run) -> dict[str, int]:
    """The node processes below our own ``ros2 run`` wrappers."""
    pids = {}
    for p in r.procs:
        for task in Path(f"/proc/{p.popen.pid}/task").iterdir():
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


def _profile(r: Run, window_s: float = 8.0) -> dict:
    """CPU per sample of each thread kind over ``window_s`` of the running graph."""
    log = r.out / "logs" / "sim_clock.log"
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
        raise RuntimeError("the run ended before the profile window closed: make it longer")
    n = max(_tick(log) - k0, 1)
    prof: dict = {"samples": n}
    for name in b:
        kinds: dict[str, list[float]] = {}
        for key, (cpu, cs) in b[name].items():
            c0, s0 = a.get(name, {}).get(key, (0.0, 0))
            kind = "main" if key[1] == name[:15] else re.sub(r"[.\d]+$", "", key[1])
            acc = kinds.setdefault(kind, [0.0, 0.0])
            acc[0] += (cpu - c0) / n * 1e6
            acc[1] += (cs - s0) / n
        prof[name] = {k: {"cpu_us": round(v[0]), "wakeups": round(v[1], 2)}
                      for k, v in kinds.items() if v[0] >= 0.5 or v[1] >= 0.005}
    return prof


def _cpu_stat() -> list[int]:
    """The machine's CPU time counters (/proc/stat: user nice system idle iowait irq softirq
    steal), in clock ticks."""
    return [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]


def run(name: str, overrides: list[str], out: Path, rt: int, cpu_latency: bool = True,
        profile: float = 0.0) -> dict:
    sc = apply_overrides(named(name), overrides)
    t0 = time.monotonic()
    r = Run(sc, out, rt_priority=rt, progress=False, cpu_latency=cpu_latency)
    box: dict = {}
    stat0 = _cpu_stat()
    th = threading.Thread(target=lambda: box.setdefault("res", r.execute()))
    th.start()
    prof = _profile(r, profile) if profile else None
    th.join()
    stat1 = _cpu_stat()
    res = box["res"]
    wall = time.monotonic() - t0
    d_stat = [b - a for a, b in zip(stat0, stat1)]
    cpu = {"busy_s": round((d_stat[0] + d_stat[1] + d_stat[2] + d_stat[5] + d_stat[6]) / HZ, 1),
           "steal_s": round(d_stat[7] / HZ, 2), "wall_s": round(wall, 1)}
    timing = json.loads((out / "timing.json").read_text())
    bag = read_topics(out)
    late = {}
    overruns = {}
    last: dict = {}
    for d in bag.diagnostics:
        late[d["name"]] = max(late.get(d["name"], 0), int(d.get("late_inputs", 0)))
        overruns[d["name"]] = max(overruns.get(d["name"], 0), int(d.get("overruns", 0)))
        last[d["name"]] = d
    release = {n: {q: float(d[f"release_{q}_us"]) for q in ("p50", "p99", "max")}
               for n, d in last.items() if "release_p50_us" in d}
    plant = last.get("/plant", {})
    loop = ({q: float(plant[f"loop_latency_{q}_us"]) for q in ("p50", "p99", "max")}
            if "loop_latency_p50_us" in plant else None)
    manifest = json.loads((out / "manifest.json").read_text())
    return {"scenario": sc.name, "overrides": overrides, "status": res.status,
            "wall_incl_startup_s": round(wall, 1), "timing": timing,
            "node_late_inputs": late, "node_overruns": overruns, "cpu": cpu,
            "release_us": release, "plant_loop_latency_us": loop,
            "rt_priority": manifest["rt_priority"],
            "cpu_dma_latency": manifest["cpu_dma_latency"], "profile": prof}


def publish_costs(cpu_latency: bool) -> list[dict]:
    cmd = [sys.executable, str(HERE / "publish_bench.py"), "--readers", "0", "1", "3"]
    if cpu_latency:
        cmd.append("--cpu-latency")
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=600)
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke test)")
    ap.add_argument("--keep-other-sections", action="store_true",
                    help="keep the sections the other benches appended to RESULTS.md")
    args = ap.parse_args()
    lock_s, rt_s = (5, 10) if args.quick else (20, 60)
    results: dict = {"host": {"cpus": __import__("os").cpu_count(),
                              "platform": platform.platform()}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        base = [f"duration_s={lock_s + 5}", "transient_s=5"]
        results["lockstep_fifo"] = run("stochastic-preview-hil", base, tmp_p / "ls_fifo", 20,
                                       profile=2.0 if args.quick else 8.0)
        # the same run twice more: this VM's speed varies from minute to minute
        results["lockstep_repeats"] = [
            run("stochastic-preview-hil", base, tmp_p / f"ls_rep{i}", 20)["timing"]
            ["real_time_factor"] for i in range(2)]
        results["lockstep_fifo_halt"] = run("stochastic-preview-hil", base, tmp_p / "ls_halt",
                                            20, cpu_latency=False)
        results["lockstep_plain"] = run("stochastic-preview-hil", base, tmp_p / "ls_plain", 0,
                                        cpu_latency=False)
        t0 = time.monotonic()
        analyze([tmp_p / "ls_fifo"])
        results["analysis_20s_run_s"] = round(time.monotonic() - t0, 2)
        results["realtime"] = run("stochastic-preview-hil",
                                  [f"duration_s={rt_s}", "transient_s=1",
                                   "clock_mode=realtime"], tmp_p / "rt", 20)
    results["publish_halt"] = publish_costs(False)
    results["publish_poll"] = publish_costs(True)
    (HERE / "results.json").write_text(json.dumps(results, indent=2))
    f, h, p, r = (results[k] for k in ("lockstep_fifo", "lockstep_fifo_halt", "lockstep_plain",
                                       "realtime"))
    t = r["timing"]
    prof = f["profile"]
    total = sum(v["cpu_us"] for name, kinds in prof.items() if name != "samples"
                for v in kinds.values())
    prof_rows = []
    for name, kinds in prof.items():
        if name == "samples":
            continue
        prof_rows.append(f"{name} | {sum(v['cpu_us'] for v in kinds.values())} | " + ", ".join(
            f"{k} {v['cpu_us']} us ({v['wakeups']} wake-ups)" for k, v in kinds.items()))
    pub_rows = [f"{a['readers']} | {a['median_us']} | {b['median_us']}"
                for a, b in zip(results["publish_halt"], results["publish_poll"])]

    def rtf(x: dict) -> str:
        return f"{x['timing']['real_time_factor']:.2f}"

    lines = [
        "# Benchmark results", "",
        f"Command: `bench/run_bench{' --quick' if args.quick else ''}` "
        f"({results['host']['cpus']} cores, {results['host']['platform']}).", "",
        "## Lockstep (goal: at least 2x real time)", "",
        "run (stochastic-preview-hil, " f"{lock_s + 5} s) | real-time factor | wall time incl. start-up",
        "---|---|---",
        f"SCHED_FIFO, CPU latency request 0 us (the orchestrator's default; {f['cpu_dma_latency']}) "
        f"| {rtf(f)} | {f['wall_incl_startup_s']} s",
        "the same, run twice more right after | " + " and ".join(
            f"{x:.2f}" for x in results["lockstep_repeats"]) + " | ",
        f"SCHED_FIFO, idle CPUs halt (`--cpu-idle`) | {rtf(h)} | {h['wall_incl_startup_s']} s",
        f"normal scheduling, idle CPUs halt | {rtf(p)} | {p['wall_incl_startup_s']} s", "",
        f"CPU time per sample in the first run ({prof['samples']} samples measured; "
        f"total {total} us per sample on 2 cores):", "",
        "process | us per sample | threads: CPU per sample (voluntary context switches per sample)",
        "---|---|---", *prof_rows, "",
        f"## Real time, {rt_s} s at 1 kHz (goal: no overrun, p99 jitter under 200 us)", "",
        f"SCHED_FIFO and the CPU latency request ({r['cpu_dma_latency']}).", "",
        f"* ticks: {t['ticks']}, received per topic: {t['received']}",
        f"* clock overruns (a /clock more than 1 ms late): {t['clock_overruns']}",
        f"* node overruns: {r['node_overruns']}",
        f"* late inputs per node: {r['node_late_inputs']}",
        "* release delay of each node (start of computing sample k minus its due time "
        "epoch + k x 1 ms) [us], p50 / p99 / max: " + "; ".join(
            f"{n.strip('/')} {v['p50']:.0f} / {v['p99']:.0f} / {v['max']:.0f}"
            for n, v in r["release_us"].items()),
        "* loop latency rig/command k -> rig/feedback k+1 on the plant's clock [us]: " + (
            f"p50 {r['plant_loop_latency_us']['p50']:.0f}, "
            f"p99 {r['plant_loop_latency_us']['p99']:.0f}, "
            f"max {r['plant_loop_latency_us']['max']:.0f}" if r["plant_loop_latency_us"]
            else "not reported"),
        f"* the recorder's /clock pacing (every {r['timing'].get('clock_stride', 5)} samples), "
        f"jitter [us]: p50 {t['jitter_us']['p50']:.0f}, p99 {t['jitter_us']['p99']:.0f}, "
        f"max {t['jitter_us']['max']:.0f}",
        f"* the machine during the run (/proc/stat): {r['cpu']['busy_s']} CPU-seconds busy and "
        f"{r['cpu']['steal_s']} s stolen by the host in {r['cpu']['wall_s']} s of wall time "
        "(2 vCPUs)", "",
        "## One Fast DDS publish (bench/publish_bench.py)", "",
        "Reliable, transient local, keep-last 1000, one rclpy process to N reader processes, "
        "the publisher sleeping 0.8 ms between samples as a node does.", "",
        "readers | median [us], idle CPUs halt | median [us], CPU latency request 0 us",
        "---|---|---", *pub_rows, "",
        "## Analysis", "",
        f"* analysing the {lock_s + 5} s run (metrics, CSV, plots): "
        f"{results['analysis_20s_run_s']} s (goal for 20 s: under 5 s)", "",
        "## What limits it", "",
        "Six Python processes on two cores, and the machine is CPU-bound in lockstep: the "
        "table above adds up to about two cores' worth of CPU per wall second. The main thread of a node "
        "spends its time in the Fast DDS publish (native: shared-memory transport, one "
        "notification per reader), in the wait-set wake-up and take, and in Python glue; the "
        "models themselves take 5-12 us per sample (PlantCore, ActuatorCore). Measured fixes, "
        "each in the code: messages taken and published as CDR bytes instead of rclpy message "
        "objects (a take and decode 3-5 us instead of 12-18 us, bench/codec_bench.py); /clock in "
        "strides of half the "
        "lookahead in lockstep (5 deliveries per sample before); parameter services served by a "
        "thread of their own, not in the loop's wait set; SCHED_FIFO; and, the largest, the 0 us "
        "CPU latency request: this VM's cpuidle driver (haltpoll) halts an idle vCPU, and the "
        "woken thread then runs slowly for tens of microseconds (see the publish table). Tried "
        "and not kept: best-effort QoS, UDP instead of shared memory, asynchronous publishing, "
        "a history depth of 100, Fast DDS heartbeat tuning by XML profile, lookahead 20, the "
        "recorder at a higher priority than the nodes (it then woke for every message: 0.7x). "
        "Real time: the nodes pace themselves by the wall clock (time-triggered from the "
        "epoch that /clock gives them), so /clock is delivered only every 5 samples. All "
        "five are due at the same instant and queue on two cores, hence the release delays at "
        "the median. The tails come from two things this code cannot remove: the graph needs "
        "more CPU per sample in real time than in lockstep (every wake-up is a separate, cold "
        "event, where lockstep batches), and the host takes the vCPUs away for tens of "
        "milliseconds at a time (the steal time above; a node's compute() was seen taking "
        "30-40 ms, which is the process not running). A recorder up to 1000 samples "
        "behind still records every sample (reliable, keep-last 1000); with the recorder below the "
        "nodes' priority it fell behind and the writers' publish stalled for 40-60 ms, so it "
        "runs at their priority. The recorder also writes the bag in its loop (about 8 us per "
        "message with rosbags) and closes an MCAP chunk every 0.25 s (1-2 ms).",
    ]
    # bench/run_bench appends the other sections after this; run alone, keep the old ones
    old = (HERE / "RESULTS.md").read_text() if (HERE / "RESULTS.md").exists() else ""
    tail = ""
    if args.keep_other_sections and "\n## Long bag" in old:
        tail = old[old.index("\n## Long bag"):]
    (HERE / "RESULTS.md").write_text("\n".join(lines) + "\n" + tail)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
