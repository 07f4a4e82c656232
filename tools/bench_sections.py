"""The sections of bench/RESULTS.md, one per benchmark JSON file (tools/bench_results.py renders
the page and maps each file to its renderer): for each file, what its bench measures, the
command that writes it and its key numbers as Markdown tables. Here: the Markdown helpers and
the renderers of the link, load, hz and design benches; tools/bench_graph.py has those of the
graph benches (results.json, realtime.json, rig_server.json, startup.json).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

Json = dict[str, Any]


@dataclass(frozen=True)
class Section:
    """One benchmark's section: its title, what it measures, the command that writes its JSON
    file (Markdown) and the body (Markdown lines: tables and lists, each block ending blank)."""

    title: str
    measures: str
    command: str
    body: list[str] = field(default_factory=list)


Renderer = Callable[[Json], Section]

# -- Markdown ----------------------------------------------------------------------------------


def num(x: Any, spec: str = "") -> str:
    """``x`` formatted by ``spec``: ``-`` when missing, yes / no for a flag, a number string
    read as a number, any other text as it is."""
    if x is None or x == "":
        return "-"
    if isinstance(x, bool):
        return yes(x)
    if isinstance(x, str):
        try:
            x = float(x)
        except ValueError:
            return x
    return format(x, spec)


def pct(x: Any, digits: int = 2) -> str:
    """A share (0.0123) as a percentage (``1.23 %``)."""
    return "-" if x is None else f"{100 * float(x):.{digits}f} %"


def yes(flag: Any) -> str:
    return "yes" if flag else "no"


def met(flag: Any) -> str:
    return "met" if flag else "**not met**"


def span(values: Iterable[Any], spec: str) -> str:
    """``MIN-MAX`` of the values (one number when both ends read alike), ``-`` for none."""
    vals = sorted(float(v) for v in values if v is not None)
    if not vals:
        return "-"
    lo, hi = format(vals[0], spec), format(vals[-1], spec)
    return lo if lo == hi else f"{lo}-{hi}"


def interval(sigma: Any, lo: Any, hi: Any) -> str:
    return f"{num(sigma, '.4f')} [{num(lo, '.4f')}, {num(hi, '.4f')}]"


def cell(x: Any) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def table(head: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    """A Markdown table and the blank line after it."""
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return [*out, ""]


def para(text: str) -> list[str]:
    return [text, ""]


def bullets(items: Iterable[str]) -> list[str]:
    out = [f"* {item}" for item in items]
    return [*out, ""] if out else []


def floor_text(f: Json) -> str:
    """An empty-loop floor in a few words: p50 / p99 / max, the share of periods 1 ms late."""
    share = f.get("share_1ms", f["over_1ms"] / f["samples"] if f.get("samples") else None)
    return (
        f"{num(f.get('p50_us'), '.0f')} / {num(f.get('p99_us'), '.0f')} / "
        f"{num(f.get('max_us'), '.0f')} us, {pct(share)}"
    )


# -- ros2 topic hz (hz.json, hz_composed.json) -----------------------------------------------

HZ = (
    "`ros2 topic hz` on a 1 kHz loop topic as an operator reads it (issue 23): tries against one "
    "real-time run, every fourth started while the graph is stalled for 0.4 s (SIGSTOP of its "
    "node processes), so that its window opens on the writers' catch-up burst. Each try's rate "
    "must read within the band."
)


def _hz(data: Json, wiring: str, option: str) -> Section:
    tries = data.get("tries", [])
    lo, hi = data.get("band_hz", [None, None])
    body = para(
        f"{data.get('in_band')} of {data.get('of')} tries read {num(lo, '.0f')}-"
        f"{num(hi, '.0f')} Hz (the wiring as the file records it: `{data.get('wiring')}`)."
    )
    rows = [
        [t["try"], yes(t["after_stall"]), num(t["rate_hz"], ".1f"), yes(t["ok"])] for t in tries
    ]
    body += table(["try", "started during a stall", "rate [Hz]", "in the band"], rows)
    command = f"`python bench/hz_bench.py --tries {len(tries)}{option}`"
    return Section(f"`ros2 topic hz` on a loop topic, {wiring} (issue 23)", HZ, command, body)


def hz(data: Json) -> Section:
    return _hz(data, "one process per node", "")


def hz_composed(data: Json) -> Section:
    return _hz(data, "composed", " --wiring composed")


# -- real time over the rig link (link_realtime.json, link_realtime_10min.json) --------------

LINK = (
    "`stochastic-preview-hil-udp` in real time (linear spring, SCHED_FIFO) over the rig link, "
    "composed and one process per node, against the Python emulator and the C rig server, each "
    "run right after its own floor (the empty 1 kHz SCHED_FIFO loop, as long as the run unless "
    "the command gives `--floor-seconds`). Late: "
    "the worst node's samples released 1 ms or more after their due time, against the floor's "
    "share + 0.2 pp. CPU per sample: every thread of the graph's processes over a window after "
    "start-up (the rig server's apart, in brackets). sigma ddz_B from the transient on, against "
    "the offline reference of the same scenario (it carries the link's latency budget) and its "
    "95 % interval."
)
LINK_HEAD = (
    "run",
    "round",
    "status",
    "speed index [us]",
    "floor 1 ms late",
    "late (worst node)",
    "rig RUNNING",
    "complete",
    "fidelity",
    "link late",
    "RTT p50 / p99 [us]",
    "phase moves",
    "CPU per sample [us] (rig server)",
    "sigma ddz_B",
    "lockstep [95 %]",
)


SUMMARY_HEAD = (
    "configuration",
    "runs",
    "complete",
    "rig RUNNING throughout",
    "rig stopped itself",
    "kernel throttle named",
    "CPU per sample [us] (runs measured)",
)


def _summary_row(s: Json) -> list[Any]:
    cpu = (
        "-"
        if s["cpu_min_us"] is None
        else f"{s['cpu_min_us']}-{s['cpu_max_us']} ({s['cpu_measured']})"
    )
    return [
        s["label"],
        s["runs"],
        s["complete"],
        s["rig_running"],
        s["rig_stopped"],
        s["throttled"],
        cpu,
    ]


def _link_row(r: Json) -> list[Any]:
    lk = r.get("link") or {}
    lo, hi = r["lockstep_ci"]
    running = r["rig_not_running"] == 0
    return [
        r["label"],
        r.get("round", "-"),
        r["status"],
        num(r["speed_index_us"], ".2f"),
        pct(r["floor_1ms"]),
        pct(r["late_1ms"]),
        "yes" if running else f"no: {r['rig_not_running']} samples not, {r.get('rig_stop')}",
        yes(r["complete"]),
        num(r["fidelity"]),
        num(lk.get("link_late"), ".0f"),
        f"{num(lk.get('link_rtt_p50_us'), '.0f')} / {num(lk.get('link_rtt_p99_us'), '.0f')}",
        num(lk.get("link_phase_shifts"), ".0f"),
        f"{num(r['cpu_us_per_sample'])} ({num(r['rig_server_cpu_us_per_sample'])})",
        num(r["sigma_ddz_b"], ".4f"),
        interval(r["lockstep_sigma"], lo, hi),
    ]


def _link(data: Json, title: str) -> Section:
    runs = data.get("runs", [])
    body = para(f"{len(runs)} runs in {data.get('rounds')} round(s).")
    if data.get("summary"):
        body += para("Per configuration (the issue's *Done when*: every run complete):")
        body += table(SUMMARY_HEAD, [_summary_row(s) for s in data["summary"]])
    body += table(LINK_HEAD, [_link_row(r) for r in runs])
    body += para("Goals per run:")
    body += bullets(
        f"{r['label']}, round {r.get('round', '-')}: "
        + ", ".join(f"{k}: {met(v)}" for k, v in r["goals"].items())
        for r in runs
    )
    why = [r for r in runs if r["incomplete_because"]]
    if why:
        body += para("Not complete because:")
        body += bullets(
            f"{r['label']}, round {r.get('round', '-')}: " + "; ".join(r["incomplete_because"])
            for r in why
        )
    command = f"`python bench/link_realtime_bench.py {data.get('argv', '')}`".replace(" `", "`")
    command += " (the arguments as the file records them, joined by spaces)"
    return Section(title, LINK, command, body)


def link_realtime(data: Json) -> Section:
    return _link(data, "Real time over the rig link (issue 34)")


def link_realtime_10min(data: Json) -> Section:
    return _link(data, "Real time over the rig link (issue 34), 10 minutes")


# -- the phase lock's target (phase.json) ------------------------------------------------------

PHASE = (
    "The rig link's phase lock (issue 34): `stochastic-preview-hil-udp` composed in real time "
    "(linear spring) against each rig server, with the lock's target round trip and tolerance "
    "(`bridge.rig_phase_target_us` / `rig_phase_tolerance_us`) alternated in rounds. Late: the "
    "feedback a sample was owed had not come (the newest older one used, a stale sample); "
    "duplicates: the rig stepped again on the previous command, either because its step before "
    "was late and had taken it early (rig late) or because ours reached it after its step "
    "(command late)."
)
PHASE_HEAD = (
    "server",
    "target / tolerance [us]",
    "round",
    "speed index [us]",
    "link late",
    "duplicates (rig late / command late)",
    "RTT median held [us]",
    "bridge released 200 us or more late",
    "late 1 ms (worst node)",
    "fidelity",
    "complete",
)


def phase(data: Json) -> Section:
    runs = sorted(data.get("runs", []), key=lambda r: (r["server"], r["target_us"], r["round"]))
    rows = [
        [
            r["server"],
            f"{r['target_us']:g} / {r.get('tolerance_us', '-')}",
            r["round"],
            num(r["speed_index_us"], ".2f"),
            r["link_late"],
            f"{r['link_duplicates']} ({r.get('link_duplicates_rig_late', '-')} / "
            f"{r.get('link_duplicates_command_late', '-')})",
            num(r["rtt_window_median_us"], ".0f"),
            num(r["bridge_release_200us_or_more"], ".0f"),
            pct(r["late_1ms_worst"]),
            num(r["fidelity"]),
            yes(r["complete"]),
        ]
        for r in runs
    ]
    body = table(PHASE_HEAD, rows)
    body += para("Per server and target:")
    body += table(
        ("server", "target / tolerance [us]", "runs", "complete", "late share mean / max"),
        [
            [
                x["server"],
                f"{x['target_us']:g} / {x.get('tolerance_us', '-')}",
                x["runs"],
                x["complete"],
                f"{pct(x['link_late_share_mean'])} / {pct(x['link_late_share_max'])}",
            ]
            for x in data.get("summary", [])
        ],
    )
    command = f"`python bench/phase_bench.py {data.get('argv', '')}`".replace(" `", "`")
    return Section("The rig link's phase target (issue 34)", PHASE, command, body)


# -- what a wake-up costs (wake_cost.json) ------------------------------------------------------

WAKE = (
    "What a wake-up costs the work after it (issue 34): the thread CPU time of one fixed piece "
    "of plain-Python work, back to back (hot), after a sleep, and after as long awake "
    "(spinning), rounds alternated; the median of each. A real-time loop sleeps between its "
    "samples; on this VM an idle vCPU halts and the work after the wake-up finds cold caches."
)


def wake_cost(data: Json) -> Section:
    rows = [[r["round"], r["case"], num(r["median_us"], ".1f")] for r in data.get("rows", [])]
    body = para(
        f"{data.get('work_iterations')} iterations per piece; SCHED_FIFO: "
        f"{yes(data.get('sched_fifo'))}."
    )
    body += table(("round", "case", "median CPU [us]"), rows)
    command = f"`python bench/wake_cost.py {data.get('argv', '')}`".replace(" `", "`")
    return Section("What a wake-up costs (issue 34)", WAKE, command, body)


# -- real time beside other work (load.json) --------------------------------------------------

LOAD = (
    "Real time beside other work (issue 35): the floor and real-time runs (composed, "
    "SCHED_FIFO, the loop on one CPU, `loop_cpus`), quiet, under free load (on every CPU) and "
    "under load confined to the other CPUs, with and without the disk writer. The load is "
    "hil_tools.machine.loadgen's (CPU, memory bandwidth, disk writes with fsync, localhost UDP; "
    "ordinary processes). Per condition the floor is measured idle and with the loop's CPU kept "
    "busy below the loop (a SCHED_IDLE spinner); then the virtual rig and the rig over the link "
    "against the C rig server, and more link runs under each confined load. Late: the worst "
    "node's samples released 1 ms or more late (budget 1 %); stretch: the longest run of such "
    "samples in a row."
)
LOAD_HEAD = (
    "load",
    "rig",
    "status",
    "speed index [us]",
    "floor 1 ms late",
    "late",
    "longest stretch",
    "rig RUNNING",
    "complete",
    "fidelity",
    "sigma ddz_B",
    "lockstep [95 %]",
    "CPU per sample [us]",
    "page faults per sample",
    "host steal [s]",
)


def _load_row(c: Json, r: Json) -> list[Any]:
    sigma, lo, hi = r.get("lockstep") or (None, None, None)
    return [
        c["condition"],
        r["rig"],
        r["status"],
        num(r["speed_index_us"], ".2f"),
        pct(c["floor"].get("share_1ms")),
        pct(r["late_share"]),
        num(r["late_stretch_max"]),
        yes(r["rig_not_running"] == 0),
        yes(r["complete"]),
        num(r["fidelity"]),
        num(r["sigma_ddz_b"], ".4f"),
        interval(sigma, lo, hi),
        num(r["cpu_us_per_sample"]),
        num(r["page_faults_per_sample"]),
        num(r["steal_s"], ".2f"),
    ]


def load(data: Json) -> Section:
    conds = data.get("conditions", [])
    body = para(
        f"Runs of {num(data.get('seconds'), 'g')} s, the loop on CPU {data.get('loop_cpu')}, "
        f"floors of {num(data.get('floor_seconds'), 'g')} s right before each condition's runs."
    )
    body += table(LOAD_HEAD, [_load_row(c, r) for c in conds for r in c["runs"]])
    body += para("The floors (p50 / p99 / max wake-up latency, share of periods 1 ms late):")
    body += table(
        ["load", "where", "idle floor", "host steal [s]", "busy floor", "host steal [s]"],
        [
            [
                c["condition"],
                c["load"] or "no load",
                floor_text(c["floor"]),
                num(c["floor"].get("steal_s"), ".2f"),
                floor_text(c["busy_floor"]),
                num(c["busy_floor"].get("steal_s"), ".2f"),
            ]
            for c in conds
        ],
    )
    why = [(c, r) for c in conds for r in c["runs"] if r["incomplete_because"]]
    if why:
        body += para("Not complete because:")
        body += bullets(
            f"{c['condition']}, {r['rig']}: " + "; ".join(r["incomplete_because"]) for c, r in why
        )
    command = f"`python bench/load_bench.py {data.get('argv', '')}`".replace(" `", "`")
    return Section("Real time beside other work (issue 35)", LOAD, command, body)


# -- controller design (pareto.json) ----------------------------------------------------------

PARETO = (
    "The whole set of Fig. 8's Pareto lines (free and free-with-preview for both actuators, "
    "static state feedback, skyhook, skyhook with preview): each line's designs, its time and "
    "its checks (monotone, non-dominated, within the limits); the points of every line are in "
    "the file."
)
MARKERS = (
    ("body acc std [m/s2]", "body_acc_std_mps2", ".4f"),
    ("body acc std 0.1-1 Hz [m/s2]", "body_acc_std_0p1_1hz_mps2", ".4f"),
    ("wheel load std (rel.)", "wheel_load_std_rel", ".4f"),
    ("compression std [m]", "compression_std_m", ".5f"),
    ("actuator force std [N]", "actuator_force_std_n", ".1f"),
    ("actuator command std [N]", "actuator_command_std_n", ".1f"),
)


def _count(line: Json, key: str) -> Any:
    return len(line[key]) if key in line else "-"


def pareto(data: Json) -> Section:
    lines = data.get("lines", {})
    n = sum(len(v["points"]) for v in lines.values())
    body = para(
        f"{len(lines)} Pareto lines, {n} optimal designs in all: "
        f"{num(data.get('seconds'), '.1f')} s (goal: under 60 s)."
    )
    body += table(
        [
            "line",
            "kind",
            "actuator",
            "points",
            "s",
            "monotone, non-dominated, within limits",
            "points below the free line",
            "worse than the paper's gains",
        ],
        [
            [
                name,
                v["kind"],
                v["actuator"],
                len(v["points"]),
                num(v["seconds"], ".1f"),
                yes(v["check"]["ok"]),
                _count(v, "below_free_line"),
                _count(v, "worse_than_paper_gains"),
            ]
            for name, v in lines.items()
        ],
    )
    lim, alpha = data.get("limits", {}), data.get("alpha_range", [None, None])
    body += para(
        f"Limits: sigma_z {num(lim.get('sigma_z_m'), '.4f')} m, sigma_u "
        f"{num(lim.get('sigma_u_n'), '.1f')} N; alpha from {num(alpha[0])} to {num(alpha[-1])}."
        " The markers:"
    )
    marks = data.get("markers", {})
    body += table(
        ["marker", *(m[0] for m in MARKERS)],
        [[name, *(num(v.get(k), f) for _, k, f in MARKERS)] for name, v in marks.items()],
    )
    command = "`bench/run_bench --design` (`python bench/design_bench.py`)"
    return Section("Controller design (Fig. 8)", PARETO, command, body)


# -- the bag writer's scheduling and the real-time budget (writer_priority.json) --------------

WRITER = (
    "The bag writer's thread in real time over the rig link (issue 34), A/B in one sitting: at "
    "the loop's SCHED_FIFO priority (`writer_realtime` true, as before) or at normal priority "
    "(false, the default), rounds alternated; `stochastic-preview-hil-udp` against the C rig "
    "server (linear spring). Late: the worst node's samples released 1 ms or more after their "
    "due time, and its longest such stretch. RT time: the most any CPU's SCHED_FIFO threads ran "
    "in one of the kernel's 1 s periods, against its budget (`sched_rt_runtime_us`); throttled: "
    "the orchestrator saw a CPU throttled (it then runs no real-time thread until the second "
    "ends: a stall of up to 50 samples, where the rig's own watchdog stops the rig after 20)."
)
WRITER_HEAD = (
    "wiring",
    "writer at SCHED_FIFO",
    "round",
    "speed index [us]",
    "status",
    "complete",
    "rig stopped",
    "late 1 ms (worst node)",
    "longest late stretch",
    "CPU per sample [us]",
    "RT time, most of any CPU [ms of 1 s]",
    "throttled",
)


def writer_priority(data: Json) -> Section:
    runs = sorted(
        data.get("runs", []), key=lambda r: (r["wiring"], not r["writer_realtime"], r["round"])
    )
    rows = [
        [
            r["wiring"],
            yes(r["writer_realtime"]),
            r["round"],
            num(r["speed_index_us"], ".2f"),
            r["status"],
            yes(r["complete"]),
            f"{r['rig_stop']['fault']} at tick {r['rig_stop']['tick']}" if r["rig_stop"] else "no",
            pct(r["late_1ms_worst"]),
            r["late_stretch_max"],
            num(r["cpu_us_per_sample"], ".0f"),
            num(max((r["scheduler"].get("max_rt_time_ms") or {"-": None}).values()), ".1f"),
            len(r["scheduler"].get("throttled") or []),
        ]
        for r in runs
    ]
    body = table(WRITER_HEAD, rows)
    body += para(
        f"Floor (the empty 1 kHz SCHED_FIFO loop), before and after the sitting: "
        f"{data['floor_before']['over_1ms']} and {data['floor_after']['over_1ms']} of "
        f"{data['floor_before']['samples']} periods 1 ms or more late; real-time budget "
        f"{data.get('rt_runtime_us')} us per 1 s. Per wiring and variant:"
    )
    body += table(
        (
            "wiring",
            "writer at SCHED_FIFO",
            "runs",
            "complete",
            "rig stopped",
            "late share mean",
            "longest stretch",
            "CPU median [us]",
            "runs throttled",
            "RT time, most [ms]",
        ),
        [
            [
                x["wiring"],
                yes(x["writer_realtime"]),
                x["runs"],
                x["complete"],
                x["rig_stopped"],
                pct(x["late_1ms_mean"]),
                x["late_stretch_max"],
                num(x["cpu_us_median"], ".0f"),
                x["throttled_runs"],
                num(x["max_rt_time_ms"], ".1f"),
            ]
            for x in data.get("summary", [])
        ],
    )
    command = f"`python bench/writer_priority_bench.py {data.get('argv', '')}`".replace(" `", "`")
    title = "The bag writer's priority and the real-time budget (issue 34)"
    return Section(title, WRITER, command, body)
