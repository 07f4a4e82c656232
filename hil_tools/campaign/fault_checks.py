"""What every row of the fault campaign shares (:mod:`hil_tools.campaign.faults`): a row's
record and its checks, the campaign's scenario, and what a row reads of its run (the bridge's
diagnostics, the rig's log, the recorded error against the offline reference, a rig that
left RUNNING)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from airspring_graph.reference import simulate
from hil_runtime.vocabulary import RigServer
from hil_tools.bags.bagio import read_topics
from hil_tools.run.orchestrator import Run
from hil_tools.run.procs import run_in_thread, wait_progress
from hil_tools.run.reference_config import graph_config
from hil_tools.run.scenario import Scenario, apply_overrides, named

#: the campaign's scenario: lockstep, 2 s of the bump, a short reply timeout so that a lost
#: datagram costs little wall time; the graph composed in one process (the link's two ends are
#: the bridge and the emulator either way, and a composed lockstep graph starts and runs in a
#: third of the time), one process per node where a row kills the bridge
BASE = (
    "bump-preview-hil-udp",
    ["duration_s=2.0", "bridge.rig_reply_timeout_ms=5", "compose=true"],
)


@dataclass
class Row:
    """One fault: what was done, what the rig did, what the run reported, pass or fail."""

    name: str
    fault: str
    expected: str
    rig: str = ""
    run: str = ""
    bag: str = ""
    ok: bool = False
    problems: list[str] = field(default_factory=list)


def scenario(server: str = RigServer.PYTHON.value) -> Scenario:
    """The campaign's scenario against ``server``: the Python emulator or the C rig server
    (rig_link_c's example server)."""
    return apply_overrides(named(BASE[0]), [*BASE[1], f"rig_server={server}"])


def bridge_diag(run_dir: Path) -> dict[str, Any]:
    diags = [d for d in read_topics(run_dir).diagnostics if d["name"].endswith("bridge")]
    return diags[-1] if diags else {}


def rig_log(run_dir: Path) -> list[dict[str, Any]]:
    path = run_dir / "logs" / "rig_emulator.jsonl"
    if not path.exists():
        return []
    return [json.loads(x) for x in path.read_text().splitlines() if x.startswith("{")]


def record_error(run_dir: Path, sc: Scenario) -> float:
    """Largest difference of any recorded loop field from the offline reference."""
    bag = read_topics(run_dir)
    ref = simulate(graph_config(sc), sc.n_ticks)
    err = 0.0
    for topic, cols in ref.items():
        got = bag.topics[topic]
        order = np.argsort(got["tick"])
        if got["tick"].size != cols["tick"].size:
            return float("inf")
        for f, x in cols.items():
            diff = np.abs(np.asarray(got[f])[order].astype(float) - x.astype(float))
            err = max(err, float(diff.max()) if diff.size else 0.0)
    return err


def left_running(bag: Any, out: Path) -> str:
    """Why the rig left RUNNING, as far as the record tells: the first sample that was not,
    its fault code, the rig emulator's status changes and the nodes' warnings and errors."""
    fb = bag.topics["rig/feedback"]
    order = np.argsort(fb["tick"])
    status, ticks = np.asarray(fb["status"])[order], np.asarray(fb["tick"])[order]
    first = int(np.argmax(status != 0))
    codes = sorted({int(c) for c in np.asarray(fb["fault_code"])[order][first:]})
    rig = [
        f"{e.get('event')}:{e.get('status', '')}@{e.get('tick', '')}"
        for e in rig_log(out)
        if e.get("event") not in ("listening", "exit")
    ]
    noted = [f"{e['name']} {e['key']}" for e in bag.events if int(e.get("level", 0)) >= 1]
    return (
        f"left RUNNING at sample {int(ticks[first])} (statuses {sorted(set(status.tolist()))}, "
        f"fault codes {codes}); emulator: {rig}; events: {noted}"
    )


def check(row: Row, cond: bool, problem: str) -> None:
    if not cond:
        row.problems.append(problem)
    row.ok = not row.problems


def start_and_wait(run: Run) -> tuple[Any, dict[str, Any]]:
    th, box = run_in_thread(run)
    wait_progress(run, timeout=90.0)
    return th, box


#: how late the emulator may reach STOPPED on this VM beyond its own hold and ramp [s]
EMULATOR_LATE_S = 5.0
