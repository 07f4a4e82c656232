"""The report of runs (report.md): the runs table, the paper's comparisons with their intervals and
the model beside each run, the fitted models' table and the figures.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from airspring_graph import metrics as schema

if TYPE_CHECKING:
    pass
from hil_tools.analysis.plots import report_figures
from hil_tools.analysis.rundata import (
    RunData,
)
from hil_tools.analysis.verdict import (
    INCOMPLETE_BECAUSE,
    fmt,
)


def _rel(v: float | None, b: float | None) -> str:
    if v is None or b is None or b == 0:
        return "n/a"
    return f"{(v / b - 1) * 100:+.0f} %"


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
            f"{fmt(m[schema.REAL_TIME_FACTOR.name], 2)}"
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
            ci_txt = f" [{fmt(seg[ci][0])}, {fmt(seg[ci][1])}]" if seg.get(ci) else ""
            changed = ", ".join(f"{k} = {v}" for k, v in seg["set"].items()) or "as configured"
            lines.append(
                f"{m['scenario']} | {seg['from_s']:.3f} | {seg['to_s']:.3f} | {changed} | "
                f"{fmt(seg.get(acc))}{ci_txt} | {fmt(seg.get(schema.WHEEL_LOAD_STD_REL.name), 4)}"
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
        return fmt(m.get(key)) + lost
    return f"{fmt(m.get(key))} [{fmt(ci[0])}, {fmt(ci[1])}]{lost}"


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
        cells = [c, r.scenario.mode, _with_ci(m, key), vs_passive, fmt(mo.get(key))]
        if has_ci:
            cells.append(_inside(mo.get(key), m.get(schema.CI95[key].name)))
        cells += [
            _rel(mo.get(key), base_mod.get(key) if base_mod else None),
            _paper_text(c, key),
        ]
        if has_ci:
            cells.append(_inside(paper, change) if c != "passive" else "-")
        cells += [
            f"{fmt(m.get(wl), 4)} ({fmt(mo.get(wl), 4)})",
            f"{_with_ci(m, band)} ({fmt(mo.get(band), 4)})",
            fmt(m.get(schema.BODY_ACC_WK_RMS.name)),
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
    for title, name in report_figures(out_dir, runs, results, models):
        lines += ["", f"## {title}", "", f"![{title}]({name})"]
    lines += _HOW_TO_READ
    path = out_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    (out_dir / "metrics.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    return path
