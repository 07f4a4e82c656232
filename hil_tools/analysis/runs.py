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
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from airspring_graph import metrics as schema
from hil_runtime.cdr import LOOP_TOPICS
from hil_runtime.vocabulary import Wiring
from hil_tools.bags.bagio import tick_report
from hil_tools.bags.bagscan import BagError
from hil_tools.bags.matexport import MatExportError
from hil_tools.run.scenario import Scenario, ScenarioError, from_dict

if TYPE_CHECKING:
    import argparse

    from quarter_car_sim.fitted import FittedModels
from hil_tools.analysis.plots import plot_run
from hil_tools.analysis.report import write_report
from hil_tools.analysis.rundata import (
    BAG_NOTE,
    DT,
    STREAM_THRESHOLD,
    RunData,
    RunFolderError,
    load_run,
    message_count,
    series,
    static_wheel_load,
    window,
)
from hil_tools.analysis.signals import band_std, std_ci, wk_rms
from hil_tools.analysis.verdict import (
    INCOMPLETE_BECAUSE,
    RT_THROTTLED,
    fidelity,
    fidelity_threshold,
    fmt,
    integrity,
    judge,
    overruns_of,
    realtime,
    rig_log,
    rig_state,
)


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
        # real time: a throttle of the loop's real-time threads by the kernel, if one was seen
        # (the orchestrator's watch of the real-time budget, status.json; issue 34)
        RT_THROTTLED: (run.status.get("rt_budget") or {}).get("throttle"),
    }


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
    ticks, acc = series(run, "quarter_car/state", "ddz_b")
    _, fw = series(run, "quarter_car/state", "f_w")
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


def _rig_of(run: RunData) -> dict[str, Any]:
    """The rig's state over the run, from the bag's rig/feedback and the rig server's log."""
    fb = run.bag.topics.get("rig/feedback") or {}
    return rig_state(
        np.asarray(fb.get("tick", np.zeros(0, dtype=int))),
        np.asarray(fb.get("status", np.zeros(0, dtype=int))),
        np.asarray(fb.get("fault_code", np.zeros(0, dtype=int))),
        rig_log(run.path),
    )


def _counts(run: RunData, k0: int, k1: int, n_window: int) -> dict[str, Any]:
    """The record's own numbers: samples in the window, missing, overruns, events."""
    report = tick_report(run.bag, run.n_ticks)
    missing = sum(r["missing"] for r in report.values())
    missing += sum(run.n_ticks + 1 for t, _ in LOOP_TOPICS if t not in report)
    events = run.bag.events
    return {
        "window_s": [k0 * DT, k1 * DT],
        schema.TICKS.name: n_window,
        schema.EXPECTED_TICKS.name: int(k1 - k0 + 1),
        schema.MISSING_TICKS.name: int(missing),
        schema.OVERRUNS.name: overruns_of(run),
        schema.WATCHDOG_EVENTS.name: sum(
            1 for e in events if str(e.get("key", "")).startswith("watchdog")
        ),
        schema.EVENTS.name: len(events),
    }


def _statistics(
    acc: np.ndarray, fw: np.ndarray, z: np.ndarray, dfa: np.ndarray, sat: np.ndarray, fw0: float
) -> dict[str, Any]:
    """The paper's sigmas and peaks over the window."""
    return {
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
    }


def metrics(run: RunData) -> dict[str, Any]:
    """``metrics.json`` of a run read into memory (names: :mod:`airspring_graph.metrics`)."""
    k0, k1 = window(run)

    def win(topic: str, field: str) -> np.ndarray:
        ticks, x = series(run, topic, field)
        return x[(ticks >= k0) & (ticks <= k1)]

    acc = win("quarter_car/state", "ddz_b")
    fw = win("quarter_car/state", "f_w")
    z = win("quarter_car/state", "z")
    dfa = win("actuator/state", "delta_f_act")
    fw0 = static_wheel_load(run.scenario)
    sigma_of = {
        schema.BODY_ACC_STD.name: (acc, None, 1.0),
        schema.BODY_ACC_STD_0P1_1HZ.name: (acc, (0.1, 1.0), 1.0),
        schema.WHEEL_LOAD_STD_REL.name: (fw, None, fw0),
        schema.COMPRESSION_STD.name: (z, None, 1.0),
        schema.ACTUATOR_FORCE_STD.name: (dfa, None, 1.0),
    }
    changes = parameter_changes(run.bag.events)
    m = {
        **_describe(run),
        **{schema.CI95[k].name: _ci(*v) for k, v in sigma_of.items()},
        "parameter_changes": changes,
        "segments": _segments(run, changes, k0, k1, fw0) if changes else [],
        schema.BAG_TRUNCATED.name: run.bag.truncated,
        schema.BAG_DAMAGED.name: run.bag.damaged,
        BAG_NOTE: run.bag.note,
        **fidelity(run.timing, fidelity_threshold(run.scenario)),
        **realtime(run.timing, run.scenario),
        schema.COMPLETE.name: None,  # set by judge(), below
        INCOMPLETE_BECAUSE: [],
        **integrity(run.timing),
        **_rig_of(run),
        **_counts(run, k0, k1, int(acc.size)),
        **_statistics(acc, fw, z, dfa, win("actuator/state", "saturated"), fw0),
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


# ------------------------------------------------------------------------------------ report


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
            f"{m['scenario']}: sigma ddz_B {fmt(m[schema.BODY_ACC_STD.name])} m/s^2"
            + (" (real time not held)" if m.get(schema.REALTIME_HELD.name) is False else "")
            + ", peak "
            f"{fmt(m[schema.BODY_ACC_PEAK.name])} m/s^2, sigma F_W/F_W0 "
            f"{fmt(m[schema.WHEEL_LOAD_STD_REL.name], 4)}{flag}"
        )
    if args.report:
        print(f"report: {args.report / 'report.md'}")
    # 1: analysed, but a run is not complete (its numbers are not the scenario's); 2: error
    return 0 if all(m[schema.COMPLETE.name] for m in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
