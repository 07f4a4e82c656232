"""The verdict on a run: whether it is complete, and every reason why not, in one rule for every
backend and wiring (the recorder's integrity, the fidelity of the inputs, the rig's state from
the bag and its own log, real time held).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from airspring_graph import metrics as schema
from hil_runtime.vocabulary import ClockMode
from hil_tools.run.scenario import Scenario

if TYPE_CHECKING:
    pass
from hil_tools.analysis.rundata import (
    RunData,
)
from test_rig_bridge.rig import RigFault, RigStatus


def fmt(v: Any, nd: int = 3) -> str:
    """A metric's value as the verdict and the report print it ("n/a" for None)."""
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{nd}g}" if abs(v) < 1e-3 or abs(v) >= 1e4 else f"{v:.{nd}f}"
    return str(v)


def overruns_of(run: RunData) -> int:
    """The clock's overruns and, per node, the largest overrun count it reported."""
    node_overruns: dict[str, int] = {}
    for d in run.bag.diagnostics:
        if "overruns" in d:
            node_overruns[d["name"]] = max(node_overruns.get(d["name"], 0), int(d["overruns"]))
    return int(run.timing.get("clock_overruns", 0) or 0) + sum(node_overruns.values())


def integrity(timing: dict[str, Any]) -> dict[str, Any]:
    """What the recorder and the nodes saw of the record's integrity (timing.json), and the
    rig link's counters: a run with gaps, duplicates, foreign writers or out-of-order inputs
    is never complete."""
    nodes = timing.get("nodes") or {}
    out_of_order = sum(int(v.get("out_of_order_inputs", 0)) for v in nodes.values())
    out: dict[str, Any] = {
        schema.RECORDER_GAPS.name: sum((timing.get("gaps") or {}).values()),
        schema.RECORDER_DUPLICATES.name: sum((timing.get("duplicates") or {}).values()),
        schema.FOREIGN_WRITERS.name: len(timing.get("foreign_writers") or {}),
        schema.OUT_OF_ORDER_INPUTS.name: out_of_order,
    }
    bridge: dict[str, Any] = next((v for k, v in nodes.items() if k.endswith("bridge")), {})
    for m in schema.LINK:
        if m.name in bridge:
            out[m.name] = float(bridge[m.name])
    return out


def rig_name(enum: Any, value: int) -> str:
    """The name of a RigFeedback status or fault value (``test_rig_bridge.rig``'s enums)."""
    try:
        return str(enum(value).name)
    except ValueError:
        return str(value)


def rig_state(
    ticks: np.ndarray, status: np.ndarray, fault: np.ndarray, log: list[dict[str, Any]]
) -> dict[str, Any]:
    """Issue 34's rule, its inputs: was the rig RUNNING with no fault in every sample?

    Parameters
    ----------
    ticks, status, fault
        ``rig/feedback``'s tick, status and fault_code columns over the whole run (not only
        the analysis window: a rig that stopped in the transient stopped the run), shape (n,).
    log
        The rig server's own log (JSON lines, ``logs/rig_emulator.jsonl``), [] without one.

    Returns
    -------
    dict
        ``rig_not_running`` (samples), ``rig_stop`` (the first: tick, status, fault; or None)
        and ``rig_log_stops`` (the log's status changes away from RUNNING and its command
        timeouts during the run's session, i.e. before the session's BYE).
    """
    bad = (np.asarray(status) != 0) | (np.asarray(fault) != 0)
    first = None
    if bad.any():
        order = np.argsort(ticks, kind="stable")
        i = int(order[int(np.argmax(bad[order]))])
        first = {
            "tick": int(ticks[i]),
            "status": rig_name(RigStatus, int(status[i])),
            "fault": rig_name(RigFault, int(fault[i])),
        }
    stops: list[dict[str, Any]] = []
    for e in log:
        if e.get("event") == "bye":
            break
        if e.get("event") == "command_timeout" or (
            e.get("event") == "status" and e.get("status") != "RUNNING"
        ):
            stops.append({k: e[k] for k in ("event", "status", "fault", "tick") if k in e})
    return {
        schema.RIG_NOT_RUNNING.name: int(np.count_nonzero(bad)),
        schema.RIG_STOP.name: first,
        schema.RIG_LOG_STOPS.name: stops,
    }


def rig_log(run_dir: Path) -> list[dict[str, Any]]:
    """The rig server's log of a run folder (``logs/rig_emulator.jsonl``), [] when there is
    none; a line that is not JSON (a log cut by a crash) is skipped."""
    path = run_dir / "logs" / "rig_emulator.jsonl"
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            entry = json.loads(line)
        except ValueError:
            continue
        if isinstance(entry, dict):
            out.append(entry)
    return out


def rig_phrase(m: dict[str, Any]) -> list[str]:
    """The reasons of issue 34's rule: the rig not RUNNING in a sample, or its log says so."""
    why = []
    n = m.get(schema.RIG_NOT_RUNNING.name)
    if n:
        first = m.get(schema.RIG_STOP.name) or {}
        why.append(
            f"rig not RUNNING in {n} samples (first: {first.get('status')}, fault "
            f"{first.get('fault')} at tick {first.get('tick')})"
        )
    stops = m.get(schema.RIG_LOG_STOPS.name) or []
    if stops and not n:
        e = stops[0]
        why.append(
            f"the rig's log: {e.get('event')} {e.get('status', '')} {e.get('fault', '')} "
            f"at tick {e.get('tick', '?')} during the run".replace("  ", " ")
        )
    return why


def fidelity_threshold(sc: Scenario) -> float:
    """The fidelity a run must reach to be complete: every sample fresh in lockstep (a
    lockstep node that went on without an input is not the deterministic run), the scenario's
    ``min_fidelity`` in real time."""
    return 1.0 if sc.clock_mode == ClockMode.LOCKSTEP else sc.min_fidelity


def fidelity(timing: dict[str, Any], threshold: float) -> dict[str, Any]:
    """The run's real-time fidelity from the nodes' last diagnostics (timing.json): per node
    the share of samples computed from fresh inputs, the worst of them, and whether it meets
    ``threshold`` (the scenario's ``min_fidelity``)."""
    nodes = timing.get("nodes") or {}
    by = {
        k.lstrip("/"): float(v["fresh_fraction"]) for k, v in nodes.items() if "fresh_fraction" in v
    }
    worst = min(by.values()) if by else None
    return {
        schema.FIDELITY.name: worst,
        schema.FIDELITY_OK.name: worst is None or worst >= threshold,
        "fidelity_by_node": by,
        "min_fidelity": threshold,
    }


def realtime(timing: dict[str, Any], sc: Scenario) -> dict[str, Any]:
    """Issue 35's rule, its inputs: did a real-time run hold real time?

    From the nodes' last diagnostics (timing.json): per node the share of its samples released
    a period (1 ms) or more after they were due and its longest such stretch in a row; the
    worst node's share against the scenario's ``max_late_share``. The virtual rig steps with
    the loop, so its lateness never shows in the physics: this is where it shows. Lockstep,
    or a run with no release reported: nulls, no verdict.
    """
    nodes = timing.get("nodes") or {}
    by: dict[str, float] = {}
    stretch = 0
    for name, v in nodes.items():
        n = int(float(v.get("release_n", 0) or 0))
        if sc.clock_mode == ClockMode.REALTIME and n:
            by[name.lstrip("/")] = int(float(v.get("overruns", 0) or 0)) / n
            stretch = max(stretch, int(float(v.get("late_stretch_max", 0) or 0)))
    worst = max(by.values()) if by else None
    loop = timing.get("loop") or {}
    return {
        schema.LATE_SHARE.name: None if worst is None else round(worst, 6),
        "late_share_by_node": {k: round(x, 6) for k, x in by.items()},
        schema.LATE_STRETCH_MAX.name: stretch if by else None,
        "max_late_share": sc.max_late_share,
        schema.REALTIME_HELD.name: None if worst is None else worst <= sc.max_late_share,
        schema.LOOP_CPUS.name: loop.get("cpus"),
        schema.LOOP_ISOLATED.name: bool(loop.get("isolated", False)),
    }


def realtime_phrase(m: dict[str, Any]) -> list[str]:
    """The reason of issue 35's rule: more of the samples late than the budget allows."""
    if m.get(schema.REALTIME_HELD.name) is not False:
        return []
    return [
        f"real time not held: {100 * float(m[schema.LATE_SHARE.name]):.2f} % of samples 1 ms "
        f"or more late (budget {100 * float(m.get('max_late_share', 0.01)):.2f} %, longest "
        f"stretch {m.get(schema.LATE_STRETCH_MAX.name)} samples)"
    ]


#: The key of metrics.json that says why a run is not complete (empty when it is).
INCOMPLETE_BECAUSE = "incomplete_because"
#: The key of metrics.json that names a throttle of the loop by the kernel (None: none seen).
RT_THROTTLED = "rt_throttled"


def incomplete_because(m: dict[str, Any]) -> list[str]:
    """Why the run of metrics ``m`` is not complete, one phrase per reason (empty: complete).

    The one rule every path uses (metrics.json, the streamed metrics of a long run, the
    report, analyze_bag's exit code, the sweep's table): a run is complete only if it ran to
    its end (``run_status`` completed), every sample of the window is in an intact bag, the
    recorder and the nodes saw no gap, duplicate, out-of-order input or foreign writer, the rig
    link lost no sample, no watchdog fired, the fidelity met the scenario's threshold, and the
    rig was RUNNING with no fault in every sample of rig/feedback and by its own log
    (issue 34: :func:`rig_state`), and a real-time run held real time: no more of its samples
    1 ms or more late than the scenario's ``max_late_share`` (issue 35: :func:`realtime`).
    """
    why: list[str] = []
    status = m.get("run_status")
    if status != "completed":
        why.append(f"run {status or 'status unknown'}")
    if m.get(schema.TICKS.name) != m.get(schema.EXPECTED_TICKS.name):
        why.append(
            f"{m.get(schema.TICKS.name)} of {m.get(schema.EXPECTED_TICKS.name)} samples recorded"
        )
    if m.get(schema.MISSING_TICKS.name):
        why.append(f"{m[schema.MISSING_TICKS.name]} loop samples missing")
    if m.get(schema.BAG_TRUNCATED.name):
        why.append("bag truncated")
    if m.get(schema.BAG_DAMAGED.name):
        why.append("bag damaged")
    for metric in (*schema.INTEGRITY, schema.LINK_LOST, schema.WATCHDOG_EVENTS):
        if m.get(metric.name):
            why.append(f"{metric.name} {fmt(m[metric.name])}")
    if m.get(schema.FIDELITY_OK.name) is False:
        why.append(
            f"fidelity {fmt(m.get(schema.FIDELITY.name), 3)} < {m.get('min_fidelity', 0.99)}"
        )
    why.extend(rig_phrase(m))
    why.extend(realtime_phrase(m))
    if why and m.get(RT_THROTTLED):  # not a reason of its own: what may explain the others
        why.append(str(m[RT_THROTTLED]))
    return why


def judge(m: dict[str, Any]) -> dict[str, Any]:
    """``m`` with ``complete`` and ``incomplete_because`` set by :func:`incomplete_because`."""
    why = incomplete_because(m)
    m[schema.COMPLETE.name] = not why
    m[INCOMPLETE_BECAUSE] = why
    return m
