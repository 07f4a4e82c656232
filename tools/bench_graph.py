"""The sections of bench/RESULTS.md for the graph benches (tools/bench_results.py renders the
page): the full graph (results.json), the loop's cost against its period (realtime.json), the C
rig server (rig_server.json) and a run's start-up (startup.json). The Markdown helpers are
tools/bench_sections.py's.
"""

from __future__ import annotations

from typing import Any

from bench_sections import Json, Section, bullets, floor_text, met, num, para, pct, span, table

# -- the full graph (results.json) ------------------------------------------------------------

GRAPH = (
    "The full graph (five nodes and sim_clock, real processes, real DDS) on "
    "stochastic-preview-hil: lockstep real-time factor as the orchestrator runs it (SCHED_FIFO, "
    "the 0 us CPU latency request, config/fastdds_profile.xml) and with each of them left out; "
    "real time at 1 kHz: overruns, late inputs, every node's release delay (start of computing "
    "sample k minus its due time) and the loop latency (rig/command k to rig/feedback k+1 on the "
    "plant's clock); right before it, the machine's own floor (an empty 1 kHz SCHED_FIFO loop "
    "that only sleeps to its due times, bench/machine_latency.py); the CPU per sample of every "
    "thread; the analysis of a 20 s run; one Fast DDS publish to reader processes (by default "
    "0, 1 and 3; bench/publish_bench.py)."
)
#: what each run of results.json is (graph_bench.py's keys); another key is shown as it is
GRAPH_RUNS = {
    "lockstep_fifo": "as the orchestrator runs it",
    "lockstep_repeats": "the same, run again right after",
    "lockstep_no_profile": "the same without config/fastdds_profile.xml",
    "lockstep_fifo_halt": "SCHED_FIFO, idle CPUs halt (no CPU latency request)",
    "lockstep_plain": "normal scheduling, idle CPUs halt",
    "realtime": "real time at 1 kHz, as the orchestrator runs it",
    "realtime_catchup": "the same with catchup_ticks = 10 on every node",
}
GRAPH_HEAD = (
    "run",
    "clock",
    "status",
    "real-time factor",
    "wall incl. start-up [s]",
    "RT priority",
    "CPU latency request",
    "speed index [us]",
    "clock overruns",
    "node overruns (worst)",
    "late inputs (worst)",
    "loop latency p50 / p99 / max [us]",
    "missing in the bag (worst)",
    "CPU busy / stolen [s]",
)


def graph_runs(data: Json) -> list[tuple[str, Json]]:
    """The runs of results.json, named by key (``key[i]`` in a list), in the file's order."""
    out: list[tuple[str, Json]] = []
    for key, v in data.items():
        items = v if isinstance(v, list) else [v]
        for i, item in enumerate(items):
            if isinstance(item, dict) and "timing" in item:
                out.append((f"{key}[{i}]" if isinstance(v, list) else key, item))
    return out


def _worst(d: Json | None) -> str:
    return num(max(d.values())) if d else "-"


def _graph_row(name: str, r: Json) -> list[Any]:
    t, lat, cpu = r["timing"], r.get("plant_loop_latency_us") or {}, r.get("cpu") or {}
    return [
        name,
        t.get("clock_mode"),
        r["status"],
        num(t.get("real_time_factor"), ".2f"),
        num(r.get("wall_incl_startup_s"), ".1f"),
        num(r.get("rt_priority")),
        r.get("cpu_dma_latency"),
        num(r.get("speed_index_us"), ".2f"),
        num(t.get("clock_overruns")),
        _worst(r.get("node_overruns")),
        _worst(r.get("node_late_inputs")),
        " / ".join(num(lat.get(k), ".0f") for k in ("p50", "p99", "max")),
        _worst(r.get("missing_in_bag")),
        f"{num(cpu.get('busy_s'), '.1f')} / {num(cpu.get('steal_s'), '.2f')}",
    ]


def _graph_release(runs: list[tuple[str, Json]]) -> list[str]:
    rows = [
        [
            name,
            node,
            num(v["p50"], ".0f"),
            num(v["p99"], ".0f"),
            num(v["max"], ".0f"),
            pct(v["ge_200us"] / v["n"] if v.get("n") else None, 1),
        ]
        for name, r in runs
        for node, v in (r.get("release_us") or {}).items()
    ]
    if not rows:
        return []
    head = ["run", "node", "p50 [us]", "p99 [us]", "max [us]", "200 us or later"]
    return para("Release delay per node (the runs that pace):") + table(head, rows)


def _graph_floor(f: Json | None) -> list[str]:
    if not f:
        return []
    n = f["samples"]
    body = para(
        f"The floor right before the real-time run ({n} periods; CPU latency request: "
        f"{f.get('cpu_dma_latency')}): "
        f"p50 / p99 / max {floor_text(f)} of the periods 1 ms or later, "
        f"{pct(f['over_200us'] / n, 1)} 200 us or later, {num(f.get('steal_s'), '.2f')} s "
        "stolen by the host. A thread that only reads the clock, on the idle machine, right "
        "after:"
    )
    rows = [
        [
            s["cpu"],
            num(s["seconds"], "g"),
            s["gaps"],
            s["gaps_over_10ms"],
            num(s["lost_s"], ".2f"),
            num(s["max_gap_us"] / 1000, ".1f"),
        ]
        for s in f.get("spin", [])
    ]
    head = ["vCPU", "s", "gaps of 200 us or more", "of 10 ms or more", "lost [s]", "longest [ms]"]
    return body + table(head, rows)


def _graph_publish(data: Json) -> list[str]:
    rows = [
        [
            key,
            p["readers"],
            num(p["median_us"], ".1f"),
            num(p["mean_us"], ".1f"),
            p.get("cpu_dma_latency"),
        ]
        for key, v in data.items()
        if key.startswith("publish_") and isinstance(v, list)
        for p in v
    ]
    if not rows:
        return []
    head = ["series", "readers", "median [us]", "mean [us]", "CPU latency request"]
    return para("One Fast DDS publish (bench/publish_bench.py):") + table(head, rows)


def _graph_profiles(runs: list[tuple[str, Json]]) -> list[str]:
    body: list[str] = []
    for name, r in runs:
        prof = r.get("profile")
        if not prof:
            continue
        rows = [
            [
                proc,
                sum(t["cpu_us"] for t in threads.values()),
                ", ".join(
                    f"{k} {t['cpu_us']} us ({t['wakeups']} wake-ups)" for k, t in threads.items()
                ),
            ]
            for proc, threads in prof.items()
            if isinstance(threads, dict)
        ]
        body += para(f"CPU per sample, {name} ({prof.get('samples')} samples measured):")
        head = ["process", "us per sample", "threads: CPU per sample (voluntary wake-ups)"]
        body += table(head, rows)
    return body


def graph(data: Json) -> Section:
    runs = graph_runs(data)
    host = data.get("host") or {}
    body = para(f"Host: {host.get('cpus')} CPUs, {host.get('platform')}.")
    body += table(
        ["run", "what", "scenario", "overrides"],
        [
            [
                name,
                GRAPH_RUNS.get(name.split("[")[0], "-"),
                r.get("scenario"),
                ", ".join(r.get("overrides", [])),
            ]
            for name, r in runs
        ],
    )
    body += table(GRAPH_HEAD, [_graph_row(name, r) for name, r in runs])
    body += _graph_release(runs) + _graph_floor(data.get("floor"))
    body += _graph_publish(data)
    if "analysis_20s_run_s" in data:
        body += para(
            f"Analysing a 20 s run (metrics, CSV, plots): {num(data['analysis_20s_run_s'])} s "
            "(goal: under 5 s)."
        )
    body += _graph_profiles(runs)
    command = (
        "`bench/run_bench` (`python bench/graph_bench.py`; `--quick`: short runs); the file "
        "records neither its arguments nor its date"
    )
    return Section(
        "The full graph: lockstep, real time, the floor, one publish", GRAPH, command, body
    )


# -- the loop's cost against its period (realtime.json) ---------------------------------------

REALTIME = (
    "The loop's cost against its period (issue 22), stochastic-preview-hil: the pure cores, "
    "each alone, and the offline reference; lockstep, one process per node and composed (CPU "
    "per sample of every thread over a window after start-up, sigma ddz_B with its 95 % "
    "interval by batch means); real time, each run right after its own floor (the empty 1 kHz "
    "SCHED_FIFO loop, as long as the run): release delay (start of computing sample k minus its "
    "due time, the worst node), inputs late, fidelity, CPU per sample and sigma ddz_B."
)


def _rt_lockstep(lock: Json) -> list[str]:
    rows = [
        [
            label,
            v["status"],
            num(v["rtf"], ".2f"),
            num(v["speed_index_us"], ".2f"),
            num(v["cpu_us_per_sample"]),
            f"{num(v['sigma_ddz_b'], '.4f')} ({num(v['sigma_ci'][0], '.4f')} .. "
            f"{num(v['sigma_ci'][1], '.4f')})",
        ]
        for label, v in lock.items()
    ]
    head = ["run", "status", "real-time factor", "speed index [us]", "CPU per sample [us]"]
    return para("Lockstep:") + table([*head, "sigma ddz_B (95 % interval) [m/s2]"], rows)


def _rt_realtime(runs: list[Json]) -> list[str]:
    rows: list[list[Any]] = []
    for v in runs:
        s, f = v["run"], v["floor"]
        rows.append(
            [
                v["label"],
                s["status"],
                num(s["speed_index_us"], ".2f"),
                f"{num(f['p50_us'], '.0f')} us / {pct(f['over_1ms'] / f['samples'])}",
                num(s["release_p50_us"], ".0f"),
                num(s["release_p99_us"], ".0f"),
                pct(s["late_200us"], 1),
                pct(s["late_1ms"]),
                pct(s["inputs_late"]),
                num(s["fidelity"], ".4f"),
                num(s["cpu_us_per_sample"]),
                num(s["sigma_ddz_b"], ".4f"),
            ]
        )
    head = [
        "run",
        "status",
        "speed index [us]",
        "floor p50 / 1 ms or later",
        "release p50 (worst node) [us]",
        "p99 [us]",
        "200 us or later",
        "1 ms or later",
        "inputs late",
        "fidelity",
        "CPU per sample [us]",
        "sigma ddz_B [m/s2]",
    ]
    return para("Real time:") + table(head, rows)


def _rt_cores(cores: list[Json]) -> list[str]:
    rows = [
        [
            c["case"],
            num(c["speed_index_us"], ".2f"),
            num(c["cores_total_us"], ".2f"),
            ", ".join(f"{k} {num(x, '.2f')}" for k, x in c["cores_us"].items()),
            num(c["reference_samples_per_s"]),
        ]
        for c in cores
    ]
    head = ["case", "speed index [us]", "the five cores [us]", "each [us]", "reference [samples/s]"]
    return para("The pure cores (each alone, inputs held) and the offline reference:") + table(
        head, rows
    )


def _rt_composed(data: Json) -> list[str]:
    loops = [(f"{k}, lockstep", v.get("composed")) for k, v in data.get("lockstep", {}).items()]
    loops += [(f"{v['label']}, real time", v["run"].get("composed")) for v in data["realtime"]]
    rows = [
        [
            name,
            c["rounds"],
            c["waits"],
            *(
                num(c["per_sample"].get(k), ".1f")
                for k in ("take_us", "wait_us", "nodes_us", "recorder_us")
            ),
            " / ".join(num(c["max_us"].get(k)) for k in ("housekeeping", "nodes", "recorder")),
        ]
        for name, c in loops
        if c
    ]
    head = ["run", "rounds", "waits", "take", "wait", "nodes", "recorder"]
    text = "The composed loop's own profile (wall time per sample [us]; the longest step [us]):"
    return para(text) + table([*head, "longest housekeeping / nodes / recorder"], rows)


def realtime(data: Json) -> Section:
    runs = data.get("realtime", [])
    body = _rt_lockstep(data.get("lockstep", {})) + _rt_realtime(runs)
    body += _rt_cores(data.get("cores", [])) + _rt_composed(data)
    body += para("Goals (issue 22) per real-time run:")
    body += bullets(
        f"{v['label']}: "
        + "; ".join(f"{k}: {met(ok)}: {why}" for k, (ok, why) in v["goals"].items())
        for v in runs
    )
    seconds = runs[0]["floor"]["samples"] / 1000 if runs else None
    command = (
        "`bench/run_bench --realtime [--seconds S] [--lockstep-seconds S]` "
        "(`python bench/realtime_bench.py`); the file records no arguments: its real-time runs "
        f"and floors took {num(seconds, 'g')} s"
    )
    return Section("The loop's cost against its period (issue 22)", REALTIME, command, body)


# -- the C rig server (rig_server.json) -------------------------------------------------------

RIG_SERVER = (
    "The C rig server's own timing in real time (issue 26), in alternating rounds against the "
    "machine's floor of the same sitting: the floor (an empty SCHED_FIFO clock_nanosleep loop at "
    "1 kHz), then `rig_link_c/build/rig_server --clock realtime` with a session open, a client "
    "sending a COMMAND every millisecond. The server measures its own loop's release delay, the "
    "client the round trip."
)


def _rig_row(r: Json) -> list[Any]:
    f, s = r["floor"], r["server"]
    d, c = s["release_delay_us"], s["client"]
    return [
        r["round"],
        f"{num(f['p50_us'], '.0f')} / {num(f['p99_us'], '.0f')}",
        f"{f['over_1ms']} of {f['samples']}",
        f"{num(d['p50'])} / {num(d['p99'])} / {num(d['max'])}",
        f"{d['late_1ms']} of {d['periods']}",
        f"{c['feedback']} / {c['commands']}",
        f"{num(c['rtt_p50_us'], '.0f')} / {num(c['rtt_p99_us'], '.0f')}",
        sum((s.get("rejected") or {}).values()),
        len(s.get("not_applied") or []),
    ]


def rig_server(data: Json) -> Section:
    rounds = data.get("rounds", [])
    head = [
        "round",
        "floor p50 / p99 [us]",
        "floor periods >= 1 ms late",
        "server p50 / p99 / max [us]",
        "server periods >= 1 ms late",
        "FEEDBACK received / COMMANDs sent",
        "RTT p50 / p99 [us]",
        "rejected",
        "not applied",
    ]
    body = table(head, [_rig_row(r) for r in rounds])
    command = (
        f"`python bench/rig_server_bench.py --seconds {num(data.get('seconds'), 'g')} --rounds "
        f"{len(rounds)} --priority {data.get('priority')}`"
    )
    return Section(
        "The C rig server in real time against the floor (issue 26)", RIG_SERVER, command, body
    )


# -- a run's start-up (startup.json) ----------------------------------------------------------

STARTUP = (
    "What a run costs before and after its loop (issue 23): the CPU each node executable "
    "spends on its imports (a fresh interpreter, the smallest of three), and the phases of "
    "`bump-preview-hil` with `duration_s=2` in lockstep, one process per node and composed: "
    "ready (from every process started to the recorder's graph ready), the loop and the whole "
    "run; the median of the rounds of a sitting."
)


def startup(data: Json) -> Section:
    sits = [(k, v) for k, v in data.items() if isinstance(v, dict) and "median" in v]
    wirings = list(sits[0][1]["median"]) if sits else []
    rows = [
        [
            key,
            v.get("when", "-"),
            span(v["import_cpu_s"].values(), ".2f"),
            *(
                " / ".join(
                    num(v["median"][w][k], ".2f") for k in ("ready_after_s", "loop_s", "total_s")
                )
                for w in wirings
            ),
        ]
        for key, v in sits
    ]
    head = ["sitting", "when", "import CPU per node [s]"]
    head += [f"{w}: ready / loop / whole run [s]" for w in wirings]
    body = para(f"The file's note: {data['note']}.") if "note" in data else []
    body += table(head, rows)
    nodes = list(sits[0][1]["import_cpu_s"]) if sits else []
    body += para("Import CPU per executable [s]:")
    body += table(
        ["executable", *(k for k, _ in sits)],
        [[n, *(num(v["import_cpu_s"].get(n), ".3f") for _, v in sits)] for n in nodes],
    )
    n = len(sits[0][1]["runs"][wirings[0]]) if wirings else 0
    command = f"`python bench/startup_bench.py --rounds {n}` (the file's note, below: its sittings)"
    return Section("A run's start-up (issue 23)", STARTUP, command, body)
