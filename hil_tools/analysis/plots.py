"""The figures of a run and of a report: the run's time responses, and the paper's Figs. 8 (the
conflict diagram with the design's Pareto lines), 9 (frequency responses by H1 from z_R) and 10
(the bump), run beside model.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from airspring_graph import metrics as schema

if TYPE_CHECKING:
    pass
from hil_tools.analysis.rundata import (
    DT,
    RunData,
    series,
    window,
)
from hil_tools.analysis.signals import h1_estimate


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
    t, z_r = series(run, "road/preview", "z_r")
    tk, z_b = series(run, "quarter_car/state", "z_b")
    _, acc = series(run, "quarter_car/state", "ddz_b")
    ta, dfa = series(run, "actuator/state", "delta_f_act")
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
    t, z_r = series(run, "road/preview", "z_r")
    ts, acc = series(run, "quarter_car/state", "ddz_b")
    _, fw = series(run, "quarter_car/state", "f_w")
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
        t, z_r = series(r, "road/preview", "z_r")
        tk, z_b = series(r, "quarter_car/state", "z_b")
        _, acc = series(r, "quarter_car/state", "ddz_b")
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
    from hil_tools.design.pareto import pareto_lines, plot_conflict, style_conflict_axes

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


def report_figures(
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
