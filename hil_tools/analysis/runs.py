"""Bags to the paper's metrics, frequency responses, time responses and a report.

``scripts/analyze_bag RUN_DIR...`` writes into each run folder ``metrics.json``, ``csv/`` (every
loop topic) and ``plots/``; ``--report OUT_DIR`` also writes ``OUT_DIR/report.md`` with the
figures of the paper (Figs. 8, 9, 10) and the comparison table run / linear model / paper.
Exit code 0 when every run is complete (:func:`incomplete_because`), 1 when a run was analysed
but is not complete (the line says why), 2 on an error.
"""

from __future__ import annotations

import csv
import functools
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from airspring_graph import metrics as schema
from hil_tools.bags.bagio import BagData, read_topics, tick_report
from hil_tools.bags.bagscan import BagError, bag_info
from hil_tools.bags.matexport import MatExportError
from hil_tools.run.scenario import Scenario, ScenarioError, from_dict
from quarter_car_sim.cdr import LOOP_TOPICS
from quarter_car_sim.models import SAMPLE_TIME_S
from quarter_car_sim.vocabulary import ClockMode, Wiring

if TYPE_CHECKING:
    import argparse

    from quarter_car_sim.fitted import FittedModels
from hil_tools.analysis.signals import band_std, h1_estimate, std_ci, wk_rms
from test_rig_bridge.rig import RigFault, RigStatus

DT = SAMPLE_TIME_S
#: metrics.json: how the bag was read, in one line ("" when it was read whole)
BAG_NOTE = "bag_note"


def static_wheel_load(sc: Scenario) -> float:
    """F_W0 = (m_B + m_W) g of the scenario's plant [N]."""
    from quarter_car_sim.models.quarter_car import QuarterCarParams

    plant = sc.nodes.get("plant", {})
    return QuarterCarParams(
        **{k: float(plant[k]) for k in ("m_b", "m_w") if k in plant}
    ).static_wheel_load_n


@dataclass
class RunData:
    path: Path
    scenario: Scenario
    bag: BagData
    status: dict[str, Any]
    timing: dict[str, Any]

    @property
    def n_ticks(self) -> int:
        return self.scenario.n_ticks


#: Loop messages above which a bag is analysed in one streaming pass (hil_tools.analysis.stream):
#: metrics only, bounded memory; below it, in memory with CSV and plots.
STREAM_THRESHOLD = 3_000_000


def message_count(bag: Path) -> int:
    """Messages in a bag, from its metadata (0 when it has none, a truncated bag, or one that
    cannot be read: the bag's reader then says what it found)."""
    meta = bag / "metadata.yaml"
    if not meta.is_file():
        return 0
    info, _why = bag_info(meta)
    return 0 if info is None else int(info["message_count"])


class RunFolderError(ValueError):
    """A file of a run folder that cannot be read (said with its path)."""


def _json_of(path: Path) -> dict[str, Any]:
    """A run's JSON file as a mapping ({} when it is not there)."""
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def load_run(path: str | Path, read_bag: bool = True) -> RunData:
    path = Path(path)
    if not (path / "scenario.yaml").is_file():
        raise FileNotFoundError(f"{path} is not a run folder (no scenario.yaml)")
    try:
        sc_data = yaml.safe_load((path / "scenario.yaml").read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path / 'scenario.yaml'}: not valid YAML ({exc})") from None
    sc = from_dict(sc_data, str(path))
    status = _json_of(path / "status.json") or {
        "status": "unknown (no status.json: the orchestrator did not finish)"
    }
    timing = _json_of(path / "timing.json")
    from hil_tools.bags.bagio import BagData

    bag = read_topics(path / "bag") if read_bag else BagData(path=path / "bag", truncated=False)
    return RunData(path, sc, bag, status, timing)


def _series(run: RunData, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
    cols = run.bag.topics.get(topic)
    if cols is None:
        return np.zeros(0, dtype=int), np.zeros(0)
    order = np.argsort(cols["tick"], kind="stable")
    return cols["tick"][order].astype(int), cols[field][order].astype(float)


def window(run: RunData) -> tuple[int, int]:
    """Analysis window [k0, k1] in ticks: after the scenario's transient, to the end."""
    return round(run.scenario.transient_s / DT), run.n_ticks


def _describe(run: RunData) -> dict[str, Any]:
    """What ran: the first keys of ``metrics.json``."""
    sc = run.scenario
    return {
        "scenario": sc.name,
        "controller": sc.controller,
        "mode": sc.mode,
        "road": sc.road,
        "seed": sc.seed,
        "clock_mode": sc.clock_mode,
        # which wiring ran: the graph in one process, or one process per node
        "wiring": Wiring.of(sc.compose).value,
        "run_status": run.status.get("status"),
    }


def _overruns(run: RunData) -> int:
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


def _rig_name(enum: Any, value: int) -> str:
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
            "status": _rig_name(RigStatus, int(status[i])),
            "fault": _rig_name(RigFault, int(fault[i])),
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


def _rig_phrase(m: dict[str, Any]) -> list[str]:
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


def _realtime_phrase(m: dict[str, Any]) -> list[str]:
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
            why.append(f"{metric.name} {_fmt(m[metric.name])}")
    if m.get(schema.FIDELITY_OK.name) is False:
        why.append(
            f"fidelity {_fmt(m.get(schema.FIDELITY.name), 3)} < {m.get('min_fidelity', 0.99)}"
        )
    why.extend(_rig_phrase(m))
    why.extend(_realtime_phrase(m))
    return why


def judge(m: dict[str, Any]) -> dict[str, Any]:
    """``m`` with ``complete`` and ``incomplete_because`` set by :func:`incomplete_because`."""
    why = incomplete_because(m)
    m[schema.COMPLETE.name] = not why
    m[INCOMPLETE_BECAUSE] = why
    return m


def _std(x: np.ndarray) -> float | None:
    return float(np.std(x)) if x.size > 1 else None


def _ci(x: np.ndarray, band: tuple[float, float] | None, scale: float) -> list[float] | None:
    """The 95 % interval [low, high] of a sigma (of ``x`` / ``scale``, within ``band`` Hz)."""
    if x.size < 16 or not np.any(x != x[0]):
        return None
    f_lo, f_hi = band if band else (None, None)
    lo, hi, _ = std_ci(x, DT, f_lo, f_hi, level=schema.CI_LEVEL)
    return [lo / scale, hi / scale]


def parameter_changes(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The tunable parameters' changes in a run (events ``param_set:NAME@TICK``), by tick."""
    out = []
    for e in events:
        key = str(e.get("key", ""))
        if key.startswith("param_set:") and "@" in key:
            name, tick = key[len("param_set:") :].rsplit("@", 1)
            out.append(
                {
                    "tick": int(tick),
                    "t_s": int(tick) * DT,
                    "node": str(e.get("name", "")).lstrip("/"),
                    "name": name,
                    "value": yaml.safe_load(str(e.get("value", ""))),
                    "source": e.get("source", ""),
                }
            )
    return sorted(out, key=lambda c: c["tick"])


def _segments(
    run: RunData, changes: list[dict[str, Any]], k0: int, k1: int, fw0: float
) -> list[dict[str, Any]]:
    """The analysis window split at the parameter changes: sigma per segment, each with its
    interval, and the parameters in force (a run retuned mid-way is never averaged over)."""
    cuts = sorted({k0, *(c["tick"] for c in changes if k0 < c["tick"] <= k1), k1 + 1})
    ticks, acc = _series(run, "quarter_car/state", "ddz_b")
    _, fw = _series(run, "quarter_car/state", "f_w")
    out = []
    for a, b in itertools.pairwise(cuts):
        sel = (ticks >= a) & (ticks < b)
        in_force = {f"{c['node']}.{c['name']}": c["value"] for c in changes if c["tick"] <= a}
        seg: dict[str, Any] = {"from_s": a * DT, "to_s": (b - 1) * DT, "set": in_force}
        seg[schema.BODY_ACC_STD.name] = _std(acc[sel])
        seg[schema.CI95[schema.BODY_ACC_STD.name].name] = _ci(acc[sel], None, 1.0)
        seg[schema.WHEEL_LOAD_STD_REL.name] = (
            float(np.std(fw[sel])) / fw0 if np.count_nonzero(sel) > 1 else None
        )
        out.append(seg)
    return out


def _peak(x: np.ndarray) -> float | None:
    return float(np.max(np.abs(x))) if x.size else None


def metrics(run: RunData) -> dict[str, Any]:
    """``metrics.json`` of a run read into memory (names: :mod:`airspring_graph.metrics`)."""
    k0, k1 = window(run)
    report = tick_report(run.bag, run.n_ticks)
    missing = sum(r["missing"] for r in report.values())
    missing += sum(run.n_ticks + 1 for t, _ in LOOP_TOPICS if t not in report)

    def win(topic: str, field: str) -> np.ndarray:
        ticks, x = _series(run, topic, field)
        return x[(ticks >= k0) & (ticks <= k1)]

    acc = win("quarter_car/state", "ddz_b")
    fw = win("quarter_car/state", "f_w")
    z = win("quarter_car/state", "z")
    dfa = win("actuator/state", "delta_f_act")
    sat = win("actuator/state", "saturated")
    fw0 = static_wheel_load(run.scenario)
    expected = k1 - k0 + 1
    events = run.bag.events
    integ = integrity(run.timing)
    fid = fidelity(run.timing, fidelity_threshold(run.scenario))
    sigma_of = {
        schema.BODY_ACC_STD.name: (acc, None, 1.0),
        schema.BODY_ACC_STD_0P1_1HZ.name: (acc, (0.1, 1.0), 1.0),
        schema.WHEEL_LOAD_STD_REL.name: (fw, None, fw0),
        schema.COMPRESSION_STD.name: (z, None, 1.0),
        schema.ACTUATOR_FORCE_STD.name: (dfa, None, 1.0),
    }
    changes = parameter_changes(events)
    fb = run.bag.topics.get("rig/feedback") or {}
    rig = rig_state(
        np.asarray(fb.get("tick", np.zeros(0, dtype=int))),
        np.asarray(fb.get("status", np.zeros(0, dtype=int))),
        np.asarray(fb.get("fault_code", np.zeros(0, dtype=int))),
        rig_log(run.path),
    )
    m = {
        **_describe(run),
        **{schema.CI95[k].name: _ci(*v) for k, v in sigma_of.items()},
        "parameter_changes": changes,
        "segments": _segments(run, changes, k0, k1, fw0) if changes else [],
        schema.BAG_TRUNCATED.name: run.bag.truncated,
        schema.BAG_DAMAGED.name: run.bag.damaged,
        BAG_NOTE: run.bag.note,
        **fid,
        **realtime(run.timing, run.scenario),
        schema.COMPLETE.name: None,  # set by judge(), below
        INCOMPLETE_BECAUSE: [],
        **integ,
        **rig,
        "window_s": [k0 * DT, k1 * DT],
        schema.TICKS.name: int(acc.size),
        schema.EXPECTED_TICKS.name: int(expected),
        schema.MISSING_TICKS.name: int(missing),
        schema.OVERRUNS.name: _overruns(run),
        schema.WATCHDOG_EVENTS.name: sum(
            1 for e in events if str(e.get("key", "")).startswith("watchdog")
        ),
        schema.EVENTS.name: len(events),
        schema.BODY_ACC_STD.name: _std(acc),
        schema.BODY_ACC_STD_0P1_1HZ.name: band_std(acc, DT, 0.1, 1.0) if acc.size > 1 else None,
        schema.BODY_ACC_WK_RMS.name: wk_rms(acc, DT) if acc.size > 1 else None,
        schema.WHEEL_LOAD_STD_REL.name: (float(np.std(fw)) / fw0) if fw.size > 1 else None,
        schema.COMPRESSION_STD.name: _std(z),
        schema.ACTUATOR_FORCE_STD.name: _std(dfa),
        schema.BODY_ACC_PEAK.name: _peak(acc),
        schema.WHEEL_LOAD_PEAK.name: _peak(fw),
        schema.COMPRESSION_PEAK.name: _peak(z),
        schema.ACTUATOR_SATURATED.name: float(np.mean(sat)) if sat.size else None,
        schema.REAL_TIME_FACTOR.name: run.timing.get("real_time_factor"),
        schema.STATIC_WHEEL_LOAD.name: fw0,
    }
    return judge(m)


def export_csv(run: RunData) -> Path:
    out = run.path / "csv"
    out.mkdir(exist_ok=True)
    for topic, cols in run.bag.topics.items():
        names = list(cols)
        order = np.argsort(cols["tick"], kind="stable")
        # column by column as Python values (tolist), the text of each value as before:
        # repr of the float, booleans as 0/1 (3x faster than indexing numpy per value)
        columns = [[f"{t * DT:.3f}" for t in cols["tick"][order].astype(np.int64).tolist()]]
        for n in names:
            a = np.asarray(cols[n])[order]
            if a.dtype == np.bool_:
                columns.append(a.astype(np.int64).tolist())
            else:
                columns.append([repr(float(v)) for v in a.tolist()])
        with open(out / (topic.replace("/", "__") + ".csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", *names])
            w.writerows(zip(*columns, strict=True))
    return out


# ------------------------------------------------------------------------------------ model side
def model_prediction(
    sc: Scenario, fitted: FittedModels | None = None, upto: int | None = None
) -> dict[str, Any]:
    """The linear model of the same configuration: analytic sigma (Lyapunov) for the stochastic
    road, the offline reference's peaks for the bump; None where the model does not apply.
    ``fitted``: with the fitted component models in place of the paper's. ``upto``: the newest
    tick a run cut short recorded; the reference then runs to it, not to the planned end (its
    peaks are over the samples the run has; an interrupted hour-long run is not simulated for
    the hour), and no peak is given when that is before the transient's end.

    The paper's model of a scenario is computed once per process (a report or a sweep over
    runs of one scenario asks for it once per run); the result is shared, not to be changed.
    """
    n = sc.n_ticks if upto is None else max(0, min(sc.n_ticks, upto))
    if fitted is None or not fitted.any:
        return _paper_model(json.dumps(sc.to_dict(), sort_keys=True, default=str), n)
    return _model_prediction(sc, fitted, n)


@functools.lru_cache(maxsize=8)
def _paper_model(scenario_json: str, n_ticks: int) -> dict[str, Any]:
    return _model_prediction(from_dict(json.loads(scenario_json), "<model>"), None, n_ticks)


def _model_prediction(sc: Scenario, fitted: FittedModels | None, n_ticks: int) -> dict[str, Any]:
    from airspring_graph.analysis import graph_matrices, model_band_std, stationary_std
    from airspring_graph.reference import GraphConfig, simulate
    from hil_tools.run.reference_config import graph_config
    from quarter_car_sim.models import ParameterError

    cfg = graph_config(sc)
    out: dict[str, Any] = {}
    nodes = {n: dict(v) for n, v in cfg.params.items()}
    if cfg.rig.spring != "linear" or not cfg.linear_geometry:
        # the model is the paper's linear one (eq. 7, linear factors), whatever the rig ran
        out["model_note"] = f"linear model; the run used the '{cfg.rig.spring}' air spring" + (
            "" if cfg.linear_geometry else " and eqs. (5), (6)"
        )
        nodes["bridge"]["spring"] = "linear"
        nodes["actuator_valve"]["linear_geometry"] = True
    if fitted is not None and fitted.any:
        for node, values in fitted.node_overrides().items():
            nodes[node].update(values)
        out["models"] = fitted.describe()
    if nodes != cfg.params:
        cfg = GraphConfig(nodes=nodes, controller_params=cfg.controller_params)
    try:
        lti = graph_matrices(cfg)
    except ParameterError as exc:  # e.g. an unstable loop: reported in the output, not hidden
        return {"error": str(exc)}
    fw0 = cfg.quarter_car.static_wheel_load_n
    if sc.road == "stochastic":
        s = stationary_std(lti)
        out.update(
            {
                schema.BODY_ACC_STD.name: s["ddz_b"],
                schema.BODY_ACC_STD_0P1_1HZ.name: model_band_std(lti, "ddz_b", 0.1, 1.0),
                schema.WHEEL_LOAD_STD_REL.name: s["f_w"] / fw0,
                schema.COMPRESSION_STD.name: s["z"],
                schema.ACTUATOR_FORCE_STD.name: s["delta_f_act"],
            }
        )
    ref = simulate(cfg, n_ticks)
    k0 = round(sc.transient_s / DT)
    st = ref["quarter_car/state"]
    if st["ddz_b"].size > k0:
        out.update(
            {
                schema.BODY_ACC_PEAK.name: float(np.max(np.abs(st["ddz_b"][k0:]))),
                schema.WHEEL_LOAD_PEAK.name: float(np.max(np.abs(st["f_w"][k0:]))),
                schema.COMPRESSION_PEAK.name: float(np.max(np.abs(st["z"][k0:]))),
            }
        )
    out["_reference"] = ref
    out["_lti"] = lti
    return out


# ------------------------------------------------------------------------------------ plots
def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(run: RunData, model: dict[str, Any]) -> list[Path]:
    plt = pyplot()
    out = run.path / "plots"
    out.mkdir(exist_ok=True)
    files = []
    # each signal on its own topic's ticks: a damaged bag may hold more samples of one topic
    # than of another (issue 24)
    t, z_r = _series(run, "road/preview", "z_r")
    tk, z_b = _series(run, "quarter_car/state", "z_b")
    _, acc = _series(run, "quarter_car/state", "ddz_b")
    ta, dfa = _series(run, "actuator/state", "delta_f_act")
    ref = model.get("_reference")
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(t * DT, z_r * 1e3, label="recorded")
    ax[0].set_ylabel("z_R [mm]")
    ax[1].plot(tk * DT, z_b * 1e3, label="recorded")
    ax[2].plot(tk * DT, acc, label="recorded")
    ax[3].plot(ta * DT, dfa, label="recorded")
    if ref is not None:
        rt = ref["quarter_car/state"]["tick"] * DT
        ax[1].plot(rt, ref["quarter_car/state"]["z_b"] * 1e3, "--", label="model")
        ax[2].plot(rt, ref["quarter_car/state"]["ddz_b"], "--", label="model")
        ax[3].plot(rt, ref["actuator/state"]["delta_f_act"], "--", label="model")
    ax[1].set_ylabel("z_B [mm]")
    ax[2].set_ylabel("ddz_B [m/s^2]")
    ax[3].set_ylabel("dF_Act [N]")
    ax[3].set_xlabel("t [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[1].legend(loc="upper right")
    fig.suptitle(run.scenario.name)
    fig.tight_layout()
    files.append(out / "time_response.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def frf(run: RunData) -> dict[str, np.ndarray] | None:
    """H1 estimate from z_R to ddz_B and F_W over the analysis window (stochastic road)."""
    k0, k1 = window(run)
    t, z_r = _series(run, "road/preview", "z_r")
    ts, acc = _series(run, "quarter_car/state", "ddz_b")
    _, fw = _series(run, "quarter_car/state", "f_w")
    if ts.size < 4096 or t.size != ts.size:
        return None
    # the plant at tick k is driven by the road of tick k-1: align u_{k-1} with y_k
    sel = (ts >= k0 + 1) & (ts <= k1)
    u = z_r[np.searchsorted(t, ts[sel] - 1)]
    f, h_acc, c_acc = h1_estimate(u, acc[sel], DT)
    _, h_fw, c_fw = h1_estimate(u, fw[sel], DT)
    return {"f": f, "acc": h_acc, "acc_coh": c_acc, "fw": h_fw, "fw_coh": c_fw}


def model_frf_from_zr(lti: Any, f: np.ndarray) -> dict[str, np.ndarray]:
    """Model FRF from z_R (with dz_R = s z_R, ddz_R = s^2 z_R) to ddz_B and F_W, aligned like
    :func:`frf` (one sample of road hand-over removed)."""
    h = lti.frequency_response(f)
    s = 2j * np.pi * f
    vec = np.stack([np.ones_like(s), s, s**2], axis=1)
    shift = np.exp(2j * np.pi * f * lti.dt)
    out = np.einsum("fyr,fr->fy", h, vec) * shift[:, None]
    return {"acc": out[:, lti.output_index("ddz_b")], "fw": out[:, lti.output_index("f_w")]}


# ------------------------------------------------------------------------------------ report


def _rel(v: float | None, b: float | None) -> str:
    if v is None or b is None or b == 0:
        return "n/a"
    return f"{(v / b - 1) * 100:+.0f} %"


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{nd}g}" if abs(v) < 1e-3 or abs(v) >= 1e4 else f"{v:.{nd}f}"
    return str(v)


def _runs_table(results: list[dict[str, Any]]) -> list[str]:
    """The report's section "Runs": status and quality of every run."""
    lines = [
        "## Runs",
        "",
        "scenario | status | complete | ticks | missing | overruns | "
        "watchdog events | real-time factor",
        "---|---|---|---|---|---|---|---",
    ]
    for m in results:
        lines.append(
            f"{m['scenario']} | {m['run_status']} | {_complete_cell(m)} | "
            f"{m[schema.TICKS.name]} | {m[schema.MISSING_TICKS.name]} | "
            f"{m[schema.OVERRUNS.name]} | {m[schema.WATCHDOG_EVENTS.name]} | "
            f"{_fmt(m[schema.REAL_TIME_FACTOR.name], 2)}"
        )
    return lines


def _complete_cell(m: dict[str, Any]) -> str:
    why = m.get(INCOMPLETE_BECAUSE) or []
    return "yes" if m[schema.COMPLETE.name] else "**INCOMPLETE**: " + "; ".join(why)


def _segments_table(results: list[dict[str, Any]]) -> list[str]:
    """Runs retuned during the run: sigma per segment between parameter changes."""
    tuned = [m for m in results if m.get("segments")]
    if not tuned:
        return []
    acc, ci = schema.BODY_ACC_STD.name, schema.CI95[schema.BODY_ACC_STD.name].name
    lines = [
        "",
        "## Runs retuned while running (sigma per segment, never averaged over a change)",
        "",
        "scenario | from [s] | to [s] | parameters changed | sigma ddz_B [95 %] | sigma F_W/F_W0",
        "---|---|---|---|---|---",
    ]
    for m in tuned:
        for seg in m["segments"]:
            ci_txt = f" [{_fmt(seg[ci][0])}, {_fmt(seg[ci][1])}]" if seg.get(ci) else ""
            changed = ", ".join(f"{k} = {v}" for k, v in seg["set"].items()) or "as configured"
            lines.append(
                f"{m['scenario']} | {seg['from_s']:.3f} | {seg['to_s']:.3f} | {changed} | "
                f"{_fmt(seg.get(acc))}{ci_txt} | {_fmt(seg.get(schema.WHEEL_LOAD_STD_REL.name), 4)}"
            )
    return lines


#: The report's comparison tables: (road, the metric compared, its label).
_COMPARISONS = (
    ("stochastic", schema.BODY_ACC_STD, "sigma of ddz_B [m/s^2]"),
    ("bump", schema.BODY_ACC_PEAK, "peak |ddz_B| [m/s^2]"),
)


def _paper_text(controller: str, key: str) -> str:
    """The paper's HiL change of the metric ``key`` against passive, as the report states it."""
    from airspring_graph.paper import PAPER_HIL

    if controller == "passive":
        return "reference"
    if controller == "preview" and key == schema.BODY_ACC_PEAK.name:
        return "more than -50 %"
    paper = PAPER_HIL.get(controller, {}).get(key)
    if paper is None:
        return "n/a"
    return (
        f"{paper * 100:+.0f} %"
        if key == schema.BODY_ACC_STD.name
        else f"about {paper * 100:+.0f} %"
    )


def _with_ci(m: dict[str, Any], key: str) -> str:
    """A run's value with its 95 % interval when it has one: ``0.307 [0.281, 0.338]``; a
    real-time run that lost real time says so beside it (issue 35: the virtual rig steps
    with the loop, so its numbers look right but are not a real-time measurement)."""
    ci = m.get(schema.CI95[key].name) if key in schema.CI95 else None
    lost = " **real time not held**" if m.get(schema.REALTIME_HELD.name) is False else ""
    if m.get(key) is None or not ci:
        return _fmt(m.get(key)) + lost
    return f"{_fmt(m.get(key))} [{_fmt(ci[0])}, {_fmt(ci[1])}]{lost}"


def _inside(value: float | None, ci: list[float] | None) -> str:
    """Whether ``value`` is inside the interval ``ci``: the difference is within the run's
    uncertainty ("yes") or larger than it ("NO")."""
    if value is None or not ci:
        return "n/a"
    return "yes" if ci[0] <= value <= ci[1] else "NO"


def _change_ci(m: dict[str, Any], base: dict[str, Any] | None, key: str) -> list[float] | None:
    """95 % interval of the relative change ``m / base - 1`` of a sigma, from the two runs'
    intervals (log-normal, the runs taken as independent: runs on the same road realization
    are correlated, and the interval is then wider than the truth)."""
    if key not in schema.CI95:  # a peak: no interval
        return None
    ci, ci0 = (None if d is None else d.get(schema.CI95[key].name) for d in (m, base))
    v, v0 = m.get(key), (base or {}).get(key)
    if not ci or not ci0 or not v or not v0:
        return None
    z = 1.959964
    se = math.hypot(*(math.log(c[1] / c[0]) / (2 * z) for c in (ci, ci0)))
    r = math.log(v / v0)
    return [math.exp(r - z * se) - 1, math.exp(r + z * se) - 1]


def _comparison_table(
    road: str,
    metric: schema.Metric,
    label: str,
    group: list[tuple[RunData, dict[str, Any], dict[str, Any]]],
) -> list[str]:
    """One comparison table: run (with its 95 % interval), linear model and paper for the runs
    of one road, and whether each difference is larger than the run's uncertainty."""
    from airspring_graph.paper import PAPER_HIL

    key = metric.name
    wl, band = schema.WHEEL_LOAD_STD_REL.name, schema.BODY_ACC_STD_0P1_1HZ.name
    by_ctrl = {r.scenario.controller: (m, mo) for r, m, mo in group}
    base_run, base_mod = by_ctrl.get("passive", (None, None))
    has_ci = key in schema.CI95
    lines = [
        "",
        f"## {road} road: {label}",
        "",
        "controller | mode | this run"
        + (" [95 % interval]" if has_ci else "")
        + " | vs passive | linear model | "
        + ("model inside the run's interval | " if has_ci else "")
        + "vs passive | paper HiL vs passive | "
        + ("paper inside the run's change interval | " if has_ci else "")
        + "wheel load sigma/F_W0 run (model) | 0.1-1 Hz sigma run [95 %] (model) | W_k r.m.s. run"
        + " | fidelity (fresh inputs, worst node)",
        "---|" * (11 + 2 * has_ci - 1) + "---",
    ]
    for r, m, mo in group:
        c = r.scenario.controller
        change = _change_ci(m, base_run, key) if c != "passive" else None
        paper = PAPER_HIL.get(c, {}).get(key)
        vs_passive = _rel(m.get(key), base_run.get(key) if base_run else None)
        if change:
            vs_passive += f" [{change[0] * 100:+.0f}, {change[1] * 100:+.0f} %]"
        cells = [c, r.scenario.mode, _with_ci(m, key), vs_passive, _fmt(mo.get(key))]
        if has_ci:
            cells.append(_inside(mo.get(key), m.get(schema.CI95[key].name)))
        cells += [
            _rel(mo.get(key), base_mod.get(key) if base_mod else None),
            _paper_text(c, key),
        ]
        if has_ci:
            cells.append(_inside(paper, change) if c != "passive" else "-")
        cells += [
            f"{_fmt(m.get(wl), 4)} ({_fmt(mo.get(wl), 4)})",
            f"{_with_ci(m, band)} ({_fmt(mo.get(band), 4)})",
            _fmt(m.get(schema.BODY_ACC_WK_RMS.name)),
            _fidelity_text(m),
        ]
        lines.append(" | ".join(cells))
    return lines


def _fidelity_text(m: dict[str, Any]) -> str:
    """The run's fidelity for the report, flagged when it is below the scenario's minimum."""
    f = m.get(schema.FIDELITY.name)
    if f is None:
        return "-"
    text = f"{f:.2%}"
    if m.get("wiring"):
        text += f" ({m['wiring']}, {m.get('clock_mode', '')})"
    if not m.get(schema.FIDELITY_OK.name, True):
        text += f" LOW (< {m.get('min_fidelity', 0.99):.0%}: not complete)"
    return text


def save_figure(plt: Any, fig: Any, out_dir: Path, title: str, name: str) -> tuple[str, str]:
    fig.tight_layout()
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return title, name


def _fig9_frf(
    plt: Any, out_dir: Path, stoch: list[tuple[RunData, dict[str, Any]]]
) -> tuple[str, str]:
    """Fig. 9: recorded (H1) and model frequency responses from the road's white noise."""
    from airspring_graph.analysis import form_filter_response

    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for r, mo in stoch:
        est = frf(r)
        if est is None:
            continue
        f = est["f"]
        keep = (f >= 0.5) & (f <= 20)
        fr = form_filter_response(f[keep])[:, 0]  # n -> z_R: the road model included
        (line,) = ax[0, 0].semilogx(
            f[keep], np.abs(est["acc"][keep] * fr), "-", label=f"{r.scenario.controller} (run)"
        )
        if "_lti" in mo:
            mf = model_frf_from_zr(mo["_lti"], f[keep])
            ax[0, 0].semilogx(
                f[keep],
                np.abs(mf["acc"] * fr),
                "--",
                color=line.get_color(),
                label=f"{r.scenario.controller} (model)",
            )
            ax[0, 1].semilogx(f[keep], np.abs(mf["fw"] * fr), "--", color=line.get_color())
        ax[0, 1].semilogx(f[keep], np.abs(est["fw"][keep] * fr), "-", color=line.get_color())
        ax[1, 0].semilogx(f[keep], est["acc_coh"][keep], color=line.get_color())
        ax[1, 1].semilogx(f[keep], est["fw_coh"][keep], color=line.get_color())
    ax[0, 0].set_ylabel("|ddz_B / n| [m/s^2]")
    ax[0, 1].set_ylabel("|F_W / n| [N]")
    ax[1, 0].set_ylabel("coherence z_R -> ddz_B")
    ax[1, 1].set_ylabel("coherence z_R -> F_W")
    for a in ax.flat:
        a.grid(True, which="both", alpha=0.3)
    ax[1, 0].set_xlabel("f [Hz]")
    ax[1, 1].set_xlabel("f [Hz]")
    ax[0, 0].legend(fontsize=7)
    fig.suptitle("Frequency responses (cf. paper Fig. 9): solid recorded (H1, Welch), dashed model")
    return save_figure(plt, fig, out_dir, "Frequency responses (Fig. 9)", "fig9_frf.png")


def _fig10_bump(
    plt: Any, out_dir: Path, bumps: list[tuple[RunData, dict[str, Any]]]
) -> tuple[str, str]:
    """Fig. 10: recorded and model time responses over the bump."""
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for r, mo in bumps:
        t, z_r = _series(r, "road/preview", "z_r")
        tk, z_b = _series(r, "quarter_car/state", "z_b")
        _, acc = _series(r, "quarter_car/state", "ddz_b")
        if r is bumps[0][0]:
            ax[0].plot(t * DT, z_r * 1e3, "k")
        (line,) = ax[1].plot(tk * DT, z_b * 1e3, label=f"{r.scenario.controller} (run)")
        ax[2].plot(tk * DT, acc, color=line.get_color())
        ref = mo.get("_reference")
        if ref is not None:
            rt = ref["quarter_car/state"]["tick"] * DT
            ax[1].plot(
                rt,
                ref["quarter_car/state"]["z_b"] * 1e3,
                "--",
                color=line.get_color(),
                label=f"{r.scenario.controller} (model)",
            )
            ax[2].plot(rt, ref["quarter_car/state"]["ddz_b"], "--", color=line.get_color())
    ax[0].set_ylabel("z_R [mm]")
    ax[1].set_ylabel("z_B [mm]")
    ax[2].set_ylabel("ddz_B [m/s^2]")
    ax[2].set_xlabel("t [s]")
    ax[1].legend(fontsize=7)
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.suptitle("Speed bump 1 m x 50 mm at 10 km/h (cf. paper Fig. 10)")
    title = "Time responses over the bump (Fig. 10)"
    return save_figure(plt, fig, out_dir, title, "fig10_bump.png")


def _fig8_conflict(
    plt: Any, out_dir: Path, stoch: list[tuple[RunData, dict[str, Any], dict[str, Any]]]
) -> tuple[str, str]:
    """Fig. 8: runs and model in the conflict diagram, with the design model's Pareto lines."""
    from suspension_controller.pareto import pareto_lines, plot_conflict, style_conflict_axes

    acc_k, wl_k = schema.BODY_ACC_STD.name, schema.WHEEL_LOAD_STD_REL.name
    fig, ax = plt.subplots(figsize=(6, 5))
    for r, m, mo in stoch:
        if m[wl_k] is None:
            continue
        c = r.scenario.controller
        mk = {"passive": "o", "skyhook": "s", "preview": "^"}.get(c, "x")
        ax.plot(
            m[wl_k],
            m[acc_k],
            mk,
            ms=9,
            mfc="none" if c == "passive" else None,
            label=f"{c} (run)",
        )
        if wl_k in mo:
            ax.plot(mo[wl_k], mo[acc_k], mk, ms=6, color="gray", label=f"{c} (model)")
    # every Pareto line of the paper's Fig. 8 on the design model, saved beside the report
    data = pareto_lines()
    (out_dir / "pareto.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    plot_conflict(ax, data, lw=1.0)
    style_conflict_axes(ax, "Conflict diagram (cf. paper Fig. 8)")
    return save_figure(plt, fig, out_dir, "Conflict diagram (Fig. 8)", "fig8_conflict.png")


def _figures(
    out_dir: Path, runs: list[RunData], results: list[dict[str, Any]], models: list[dict[str, Any]]
) -> list[tuple[str, str]]:
    """The report's figures (Figs. 9, 10, 8 of the paper, those the runs have roads for), saved
    in ``out_dir``: their (title, file name)."""
    plt = pyplot()
    both = list(zip(runs, results, models, strict=True))
    stoch = [(r, m, mo) for r, m, mo in both if r.scenario.road == "stochastic"]
    bumps = [(r, mo) for r, _, mo in both if r.scenario.road == "bump"]
    figs = []
    if stoch:
        figs.append(_fig9_frf(plt, out_dir, [(r, mo) for r, _, mo in stoch]))
    if bumps:
        figs.append(_fig10_bump(plt, out_dir, bumps))
    if stoch:
        figs.append(_fig8_conflict(plt, out_dir, stoch))
    return figs


_HOW_TO_READ = [
    "",
    "## How to read this",
    "",
    "* *this run*: computed from the recorded bag over the analysis window "
    "(stochastic road: after the 5 s transient, 20 s as in the paper; bump: whole run).",
    "* *linear model*: the same discrete system (1 ms, hops, rig delay and filter) "
    "analysed without simulation (Lyapunov) for sigma; the offline reference for peaks.",
    "* *paper HiL*: section 6 of the paper, measured with the real air spring.",
    "* The run and the model agree when the rig's spring is linear; where the paper's "
    "measurements differ from the model, the docs' page 'Model vs paper' says why.",
    "",
]


#: the metrics the fitted-model table compares: (metric, label)
_FITTED_METRICS = (
    (schema.BODY_ACC_STD, "sigma ddz_B"),
    (schema.WHEEL_LOAD_STD_REL, "sigma F_W/F_W0"),
    (schema.COMPRESSION_STD, "sigma z"),
    (schema.BODY_ACC_PEAK, "peak ddz_B"),
)


def _gap_closed(run: float | None, paper: float | None, fitted: float | None) -> str:
    """How much of the run-vs-model gap the fitted model closes: 100 % when it predicts the
    run, 0 % when it is no better than the paper's model, negative when worse."""
    if run is None or paper is None or fitted is None or paper == run:
        return "n/a"
    if abs(paper - run) < 0.01 * abs(run):
        return "- (the paper's model within 1 %)"
    return f"{(1 - abs(fitted - run) / abs(paper - run)) * 100:+.0f} %"


def _fitted_table(runs: list[RunData], results: list[dict[str, Any]]) -> list[str]:
    """Each run against the paper's linear model and the fitted one (the models' run folders
    and files named), and how much of the gap the fitted model closes."""
    rows = [(r, m) for r, m in zip(runs, results, strict=True) if m.get("model_fitted")]
    if not rows:
        return []
    desc = rows[0][1]["model_fitted"].get("models", "")
    lines = [
        "",
        "## The run against the paper's model and the fitted one",
        "",
        f'Fitted models: {desc}. The paper\'s: eq. (8) and c = 10 000 N/m. "gap closed": '
        "1 - |fitted - run| / |paper's model - run| (100 %: the fitted model predicts the run).",
        "",
        "scenario | metric | run | paper's model | fitted model | gap closed",
        "---|---|---|---|---|---",
    ]
    for r, m in rows:
        for metric, label in _FITTED_METRICS:
            key = metric.name
            run_v, paper_v, fit_v = m.get(key), m["model"].get(key), m["model_fitted"].get(key)
            if run_v is None or paper_v is None:
                continue
            lines.append(
                f"{r.scenario.name} | {label} | {run_v:.4g} | {paper_v:.4g} | "
                f"{'n/a' if fit_v is None else f'{fit_v:.4g}'} | "
                f"{_gap_closed(run_v, paper_v, fit_v)}"
            )
    return lines


def write_report(
    out_dir: Path, runs: list[RunData], results: list[dict[str, Any]], models: list[dict[str, Any]]
) -> Path:
    """``out_dir/report.md`` (runs, comparison tables, figures) and ``out_dir/metrics.json``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = ["# Active air spring HiL: reproduction report", ""]
    lines += ["Runs: " + ", ".join(f"`{r.scenario.name}`" for r in runs), ""]
    lines += _runs_table(results)
    lines += _segments_table(results)
    for road, metric, label in _COMPARISONS:
        group = [
            (r, m, mo)
            for r, m, mo in zip(runs, results, models, strict=True)
            if r.scenario.road == road
        ]
        if group:
            lines += _comparison_table(road, metric, label, group)
    lines += _fitted_table(runs, results)
    for title, name in _figures(out_dir, runs, results, models):
        lines += ["", f"## {title}", "", f"![{title}]({name})"]
    lines += _HOW_TO_READ
    path = out_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    (out_dir / "metrics.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    return path


def export_mat(run: RunData, m: dict[str, Any]) -> Path:
    """``run.mat`` of a run folder: its topics, metrics and scenario (MATLAB 5 format)."""
    from hil_tools import __version__
    from hil_tools.bags.matexport import write_mat

    info = {"run": str(run.path), "toolkit_version": __version__, "bag_note": run.bag.note}
    return write_mat(run.path / "run.mat", run.bag.topics, m, run.scenario.to_dict(), info)


def analyze(
    paths: list[Path],
    report_dir: Path | None = None,
    plots: bool = True,
    fitted: FittedModels | None = None,
    mat: bool = False,
) -> list[dict[str, Any]]:
    """Metrics of every run against the linear model (the paper's, and with ``fitted``: also
    the fitted models' as ``model_fitted``), the plots, the report in ``report_dir`` and, with
    ``mat``, each run as ``run.mat`` (:mod:`hil_tools.bags.matexport`)."""
    runs, results, models = [], [], []
    for p in paths:
        if message_count(Path(p) / "bag") > STREAM_THRESHOLD:
            results.append(analyze_streaming(Path(p)))
            continue
        run = load_run(p)
        m = metrics(run)
        # a run cut short (interrupted, failed, a bag read in part): the model to its last tick
        upto = run.bag.last_tick if run.bag.last_tick < run.n_ticks else None
        mo = model_prediction(run.scenario, upto=upto)
        m["model"] = {k: v for k, v in mo.items() if not k.startswith("_")}
        if fitted is not None and fitted.any:
            mf = model_prediction(run.scenario, fitted, upto)
            m["model_fitted"] = {k: v for k, v in mf.items() if not k.startswith("_")}
        (run.path / "metrics.json").write_text(json.dumps(m, indent=2), encoding="utf-8")
        export_csv(run)
        if mat:
            export_mat(run, m)
        if plots:
            plot_run(run, mo)
        runs.append(run)
        results.append(m)
        models.append(mo)
    if report_dir is not None:
        in_memory = [m for m in results if not m.get("streamed")]
        write_report(report_dir, runs, in_memory, models)
    return results


def analyze_streaming(path: Path) -> dict[str, Any]:
    """A long run: metrics in one pass with bounded memory; no CSV, plots or report figures."""
    from hil_tools.analysis.stream import stream_metrics

    run = load_run(path, read_bag=False)
    k0, k1 = window(run)
    fw0 = static_wheel_load(run.scenario)
    s = stream_metrics(path / "bag", run.n_ticks, k0, fw0)
    rig_bad, (tick, status, fault) = s.pop("_rig")
    # issue 34's rule, as for a run read into memory: the counts from the pass, the first
    # sample named the same way
    rig = rig_state(
        np.asarray([tick] if tick >= 0 else [], dtype=np.int64),
        np.asarray([status] if tick >= 0 else [], dtype=np.int64),
        np.asarray([fault] if tick >= 0 else [], dtype=np.int64),
        rig_log(path),
    )
    rig[schema.RIG_NOT_RUNNING.name] = rig_bad
    m = {
        **_describe(run),
        "window_s": [k0 * DT, k1 * DT],
        "streamed": True,
        schema.OVERRUNS.name: int(run.timing.get("clock_overruns", 0) or 0),
        schema.REAL_TIME_FACTOR.name: run.timing.get("real_time_factor"),
        schema.STATIC_WHEEL_LOAD.name: fw0,
        **s,
    }
    integ = integrity(run.timing)
    m.update(integ)
    m.update(rig)
    fid = fidelity(run.timing, fidelity_threshold(run.scenario))
    m.update(fid)
    m.update(realtime(run.timing, run.scenario))
    judge(m)
    (path / "metrics.json").write_text(json.dumps(m, indent=2), encoding="utf-8")
    return m


def parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/analyze_bag``."""
    import argparse

    ap = argparse.ArgumentParser(prog="analyze_bag", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders")
    ap.add_argument(
        "--report", type=Path, metavar="OUT_DIR", help="also write OUT_DIR/report.md over all runs"
    )
    ap.add_argument("--no-plots", action="store_true", help="metrics and CSV only")
    ap.add_argument(
        "--mat", action="store_true", help="also write RUN_DIR/run.mat (MATLAB 5 format)"
    )
    ap.add_argument("--actuator-model", metavar="FILE", help="a fitted G_Act (scripts/identify)")
    ap.add_argument("--spring-model", metavar="FILE", help="a fitted air spring")
    ap.add_argument(
        "--spring-amplitude-mm", type=float, help="the spring's stiffness at this amplitude"
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    import sys

    args = parser().parse_args(argv)
    from quarter_car_sim import fitted as fitted_models
    from quarter_car_sim.models import ParameterError

    try:
        fitted = fitted_models.load(
            args.actuator_model, args.spring_model, args.spring_amplitude_mm
        )
        results = analyze(
            args.runs, args.report, plots=not args.no_plots, fitted=fitted, mat=args.mat
        )
    except ParameterError as exc:
        print(f"analyze_bag: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, BagError, RunFolderError, ScenarioError, MatExportError) as exc:
        print(f"analyze_bag: error: {exc}", file=sys.stderr)
        return 2
    for m in results:
        why = m.get(INCOMPLETE_BECAUSE) or []
        flag = f"  [INCOMPLETE: {'; '.join(why)}]" if why else ""
        if m.get(BAG_NOTE):
            flag += f"\n  bag: {m[BAG_NOTE]}"
        if args.mat and m.get("streamed"):
            flag += (
                "\n  run.mat not written: a run this long is analysed in one streaming pass, "
                "its signals are not held in memory (scripts/reindex_bag, then the bag itself)"
            )
        print(
            f"{m['scenario']}: sigma ddz_B {_fmt(m[schema.BODY_ACC_STD.name])} m/s^2"
            + (" (real time not held)" if m.get(schema.REALTIME_HELD.name) is False else "")
            + ", peak "
            f"{_fmt(m[schema.BODY_ACC_PEAK.name])} m/s^2, sigma F_W/F_W0 "
            f"{_fmt(m[schema.WHEEL_LOAD_STD_REL.name], 4)}{flag}"
        )
    if args.report:
        print(f"report: {args.report / 'report.md'}")
    # 1: analysed, but a run is not complete (its numbers are not the scenario's); 2: error
    return 0 if all(m[schema.COMPLETE.name] for m in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
