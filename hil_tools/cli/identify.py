"""``scripts/identify actuator RUN_DIR`` / ``scripts/identify spring RUN_DIR...``: the strut's
components identified from the bags of their component tests (``actuator-prbs-hil``,
``spring-sine-grid-hil``; the fits are :mod:`hil_tools.analysis.identify`'s).

Written to ``--out`` (default ``RUN_DIR/identified``): the model file (``actuator.yaml`` /
``spring.yaml``, read by ``scripts/design_controller --actuator-model / --spring-model``) and
the plots a test engineer expects: the actuator's frequency response with the fit and the
coherence, and its time-domain validation on the held-out data; the spring's |K*| and loss
angle over frequency, one line per amplitude, with the fitted model, and its hysteresis loops.
Exit 2 on a run that is not such a test or whose data cannot give the fit (one line why).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from airspring_graph import spec as graph_spec
from hil_tools.analysis import identify as ident
from hil_tools.analysis.plots import pyplot, save_figure
from hil_tools.analysis.rundata import RunData, load_run
from hil_tools.bags.bagscan import BagError
from quarter_car_sim.models import SAMPLE_TIME_S
from quarter_car_sim.models.actuator import G_ACT_DEN, G_ACT_NUM
from quarter_car_sim.params import test_program
from test_rig_bridge.params import rig_config
from test_rig_bridge.rig import butterworth_coefficients


class RunError(ValueError):
    """The run cannot be identified (the message says why)."""


def _column(run: RunData, topic: str, field: str) -> np.ndarray:
    """``field`` of ``topic`` by tick 0 .. n (every tick present, else a clear error)."""
    cols = run.bag.topics.get(topic)
    if cols is None:
        raise RunError(f"{run.path}: no {topic} in the bag")
    ticks = cols["tick"].astype(int)
    n = run.n_ticks + 1
    out = np.full(n, np.nan)
    ok = (ticks >= 0) & (ticks < n)
    out[ticks[ok]] = cols[field][ok].astype(float)
    missing = int(np.count_nonzero(np.isnan(out)))
    if missing:
        raise RunError(f"{run.path}: {missing} samples of {topic} are missing from the bag")
    return out


def _rig(run: RunData) -> tuple[tuple[np.ndarray, np.ndarray], dict[str, Any]]:
    v = graph_spec.resolve("bridge", run.scenario.node_parameters("bridge"))
    cfg = rig_config(v, int(v["watchdog_ticks"]))
    filt = butterworth_coefficients(cfg.rig.filter_cutoff_hz, SAMPLE_TIME_S)
    truth: dict[str, Any] = {"spring": cfg.rig.spring, "backend": v["rig_backend"]}
    if cfg.rig.spring == "thermo":
        truth.update(
            stiffness_n_per_m=cfg.thermo.stiffness_n_per_m,
            tau_th_s=cfg.thermo.tau_th_s,
            k_fric_n_per_m=cfg.thermo.k_fric_n_per_m,
            f_fric_n=cfg.thermo.f_fric_n,
        )
    else:
        truth.update(stiffness_n_per_m=cfg.rig.stiffness_n_per_m)
    return filt, truth


def _check_run(run: RunData) -> None:
    if run.scenario.mode != "hil":
        raise RunError(f"{run.path}: not a component test on the rig (mode {run.scenario.mode})")
    if run.bag.truncated or run.bag.damaged:
        raise RunError(f"{run.path}: the bag is not complete ({run.bag.note})")


def identify_actuator(
    run_dir: Path, out: Path, n_zeros: int, n_poles: int, holdout: float
) -> dict[str, Any]:
    run = load_run(run_dir)
    _check_run(run)
    ctrl = graph_spec.resolve("controller", run.scenario.node_parameters("controller"))
    if ctrl["controller"] != "excitation":
        raise RunError(
            f"{run_dir}: not an actuator test (the controller is {ctrl['controller']!r}, "
            "not 'excitation'; run actuator-prbs-hil)"
        )
    filt, truth = _rig(run)
    u = _column(run, "actuator/command", "u_act")
    force = _column(run, "rig/feedback", "f_meas")
    start = round(float(ctrl["excitation_start_s"]) / SAMPLE_TIME_S)
    fit = ident.fit_actuator(u, force, SAMPLE_TIME_S, filt, start, n_zeros, n_poles, holdout)
    paper = {
        "num": list(G_ACT_NUM),
        "den": list(G_ACT_DEN),
        "dc_gain": G_ACT_NUM[-1] / G_ACT_DEN[-1],
        "f_3db_hz": ident.f_3db(np.asarray(G_ACT_NUM), np.asarray(G_ACT_DEN)),
    }
    doc = {
        "model": "actuator",
        "form": "G_Act(s) = num(s) / den(s), descending powers of s; u_Act [N] -> dF_Act [N]",
        **fit.to_dict(),
        "paper_eq8": paper,
        "source": {"run": str(run_dir), "scenario": run.scenario.name, "rig": truth},
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "actuator.yaml").write_text(yaml.safe_dump(_plain(doc), sort_keys=False))
    _plot_actuator(fit, paper, out)
    return doc


def identify_spring(run_dirs: list[Path], out: Path) -> dict[str, Any]:
    dwells: list[ident.DwellStiffness] = []
    truth: dict[str, Any] = {}
    for run_dir in run_dirs:
        run = load_run(run_dir)
        _check_run(run)
        program = test_program(graph_spec.resolve("plant", run.scenario.node_parameters("plant")))
        if program is None or not hasattr(program, "dwells"):
            raise RunError(f"{run_dir}: not a sine-dwell test (run spring-sine-grid-hil)")
        filt, truth = _rig(run)
        z_set = _column(run, "rig/command", "z_set")
        z_meas = _column(run, "rig/feedback", "z_meas")
        f_meas = _column(run, "rig/feedback", "f_meas")
        lag = ident.lag_ticks(z_set, z_meas)
        dwells += ident.dwell_stiffness(z_meas, f_meas, program.dwells, SAMPLE_TIME_S, filt, lag)
    fit = ident.fit_spring(dwells)
    doc = {
        "model": "air_spring",
        "form": "K* = (c/gamma)(1 + j w gamma tau)/(1 + j w tau) + friction element "
        "(k_fric in series with Coulomb f_fric); linear: F = F_0 + c z + d dz",
        **fit.to_dict(),
        "source": {"runs": [str(r) for r in run_dirs], "rig": truth},
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "spring.yaml").write_text(yaml.safe_dump(_plain(doc), sort_keys=False))
    _plot_spring(fit, out)
    return doc


def _plain(x: Any) -> Any:
    """numpy scalars to Python (for YAML)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def _plot_actuator(fit: ident.ActuatorFit, paper: dict[str, Any], out: Path) -> None:
    plt = pyplot()
    fr = fit.frf
    f = np.asarray(fr["f_hz"])
    # the band the fit looked at, and a little beyond (the PRBS has its first null at
    # 1 / bit time; above it the response is noise)
    sel = (f > 0) & (f <= 150.0) & (np.asarray(fr["coherence"]) > 0.5)
    h = np.asarray(fr["measured_re"]) + 1j * np.asarray(fr["measured_im"])
    hm = np.asarray(fr["model_re"]) + 1j * np.asarray(fr["model_im"])
    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ax[0].semilogx(f[sel], 20 * np.log10(np.abs(h[sel])), ".", ms=2, label="measured (H1)")
    ax[0].semilogx(f[sel], 20 * np.log10(np.abs(hm[sel])), label="fit (with filter, delay)")
    hp = ident.tf_response(np.asarray(paper["num"]), np.asarray(paper["den"]), f[sel])
    ax[0].semilogx(f[sel], 20 * np.log10(np.abs(hp)), "--", label="paper eq. (8)")
    ax[0].set_ylabel("|dF_Act / u_Act| [dB]")
    ax[0].legend(fontsize=8)
    ax[1].semilogx(f[sel], np.degrees(np.unwrap(np.angle(h[sel]))), ".", ms=2)
    ax[1].semilogx(f[sel], np.degrees(np.unwrap(np.angle(hm[sel]))))
    ax[1].set_ylabel("phase [deg]")
    allf = (f > 0) & (f <= 150.0)
    ax[2].semilogx(f[allf], np.asarray(fr["coherence"])[allf])
    ax[2].set_ylabel("coherence")
    ax[2].set_xlabel("f [Hz]")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(
        f"G_Act fit: DC gain {fit.dc_gain:.4f} (eq. 8: {paper['dc_gain']:.4f}), "
        f"-3 dB {fit.f_3db_hz:.3f} Hz (eq. 8: {paper['f_3db_hz']:.3f})",
        fontsize=9,
    )
    save_figure(plt, fig, out, "", "actuator_frf.png")
    t, y, yh = (np.asarray(fr[k]) for k in ("t_s", "y", "y_hat"))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, y, lw=0.6, label="measured dF_Act")
    ax.plot(t, yh, lw=0.6, label="fit, simulated")
    ax.axvline(float(fr["holdout_from_s"]), color="k", ls=":", label="held out from here")
    ax.set_xlabel("t after the excitation's start [s]")
    ax.set_ylabel("dF_Act [N]")
    ax.set_title(
        f"validation: fit {fit.fit_percent_holdout:.1f} % on the held-out data", fontsize=9
    )
    ax.legend(fontsize=8)
    save_figure(plt, fig, out, "", "actuator_validation.png")


def _plot_spring(fit: ident.SpringFit, out: Path) -> None:
    plt = pyplot()
    amps = sorted({d.amplitude_m for d in fit.dwells})
    fig, ax = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    th = fit.thermo
    for a in amps:
        ds = sorted((d for d in fit.dwells if d.amplitude_m == a), key=lambda d: d.frequency_hz)
        f = np.asarray([d.frequency_hz for d in ds])
        (line,) = ax[0].semilogx(f, [d.k_abs for d in ds], "o", label=f"{a * 1e3:g} mm")
        ax[1].semilogx(f, [d.loss_deg for d in ds], "o", color=line.get_color())
        ff = np.logspace(math.log10(f.min()), math.log10(f.max()), 100)
        amp = np.full(ff.shape, float(np.mean([d.amplitude_meas_m for d in ds])))
        m = ident.thermo_kstar(
            ff, amp, th["stiffness_n_per_m"], th["tau_th_s"], th["k_fric_n_per_m"], th["f_fric_n"]
        )
        ax[0].semilogx(ff, np.abs(m), "-", color=line.get_color(), lw=0.8)
        ax[1].semilogx(ff, np.degrees(np.angle(m)), "-", color=line.get_color(), lw=0.8)
    ax[0].set_ylabel("|K*| [N/m]")
    ax[1].set_ylabel("loss angle [deg]")
    ax[1].set_xlabel("f [Hz]")
    ax[0].legend(title="amplitude (points: measured, lines: fitted model)", fontsize=8)
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(
        f"air spring: c = {th['stiffness_n_per_m']:.0f} N/m, tau = {th['tau_th_s']:.2f} s, "
        f"k_fric = {th['k_fric_n_per_m']:.0f} N/m, f_fric = {th['f_fric_n']:.1f} N",
        fontsize=9,
    )
    save_figure(plt, fig, out, "", "spring_stiffness.png")
    freqs = sorted({d.frequency_hz for d in fit.dwells})
    fig, axs = plt.subplots(1, len(freqs), figsize=(3 * len(freqs), 3), squeeze=False)
    for ax_, f0 in zip(axs[0], freqs, strict=True):
        for d in fit.dwells:
            if d.frequency_hz == f0:
                ax_.plot(
                    np.asarray(d.loop_z) * 1e3,
                    d.loop_f,
                    lw=0.7,
                    label=f"{d.amplitude_m * 1e3:g} mm",
                )
        ax_.set_title(f"{f0:g} Hz", fontsize=9)
        ax_.set_xlabel("z [mm]")
        ax_.grid(True, alpha=0.3)
    axs[0][0].set_ylabel("F - mean F [N] (measured, filtered)")
    axs[0][0].legend(fontsize=7)
    save_figure(plt, fig, out, "", "spring_loops.png")


def _summary_actuator(doc: dict[str, Any]) -> str:
    p = doc["paper_eq8"]
    return (
        f"G_Act(s) = {_poly(doc['num'])} / {_poly(doc['den'])}, pure delay "
        f"{doc['delay_ticks']} samples\n"
        f"  DC gain {doc['dc_gain']:.4f} (95 % {_ci(doc['ci95']['dc_gain'])}; eq. 8: "
        f"{p['dc_gain']:.4f}, {_rel(doc['dc_gain'], p['dc_gain'])})\n"
        f"  -3 dB {doc['f_3db_hz']:.3f} Hz (95 % {_ci(doc['ci95']['f_3db_hz'])}; eq. 8: "
        f"{p['f_3db_hz']:.3f} Hz, {_rel(doc['f_3db_hz'], p['f_3db_hz'])})\n"
        f"  fit on the held-out data {doc['fit_percent_holdout']:.1f} % "
        f"(estimation {doc['fit_percent_estimation']:.1f} %), residual {doc['noise_std_n']:.2f} N"
    )


def _summary_spring(doc: dict[str, Any]) -> str:
    th, ci, lin, truth = doc["thermo"], doc["thermo_ci95"], doc["linear"], doc["source"]["rig"]
    lines = [
        f"linear: c = {lin['stiffness_n_per_m']:.0f} N/m, "
        f"d_eq = {lin['damping_ns_per_m']:.1f} N s/m",
        "thermodynamic (95 % interval; the virtual rig's truth):",
    ]
    for k in ("stiffness_n_per_m", "tau_th_s", "k_fric_n_per_m", "f_fric_n"):
        t = truth.get(k)
        lines.append(
            f"  {k} = {th[k]:.4g} ({_ci(ci[k])})"
            + (f"; truth {t:.4g} ({_rel(th[k], t)})" if t else "")
        )
    lines.append(f"  rms relative misfit of K* {doc['thermo_rms_rel_error']:.2%}")
    return "\n".join(lines)


def _poly(c: list[float]) -> str:
    n = len(c) - 1
    return (
        "("
        + " + ".join(f"{v:.5g} s^{n - i}" if n - i else f"{v:.5g}" for i, v in enumerate(c))
        + ")"
    )


def _ci(v: list[float]) -> str:
    return f"{v[0]:.4g} .. {v[1]:.4g}"


def _rel(v: float, ref: float) -> str:
    return f"{(v / ref - 1):+.2%}"


def parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/identify``."""
    ap = argparse.ArgumentParser(prog="identify", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("actuator", help="G_Act from an actuator-prbs-hil run")
    a.add_argument("run", type=Path)
    a.add_argument("--zeros", type=int, default=1)
    a.add_argument("--poles", type=int, default=3)
    a.add_argument("--holdout", type=float, default=0.3, help="share of the record held out")
    a.add_argument("--out", type=Path)
    s = sub.add_parser("spring", help="the air spring from spring-sine-grid-hil runs")
    s.add_argument("runs", type=Path, nargs="+")
    s.add_argument("--out", type=Path)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.what == "actuator":
            out = args.out or args.run / "identified"
            doc = identify_actuator(args.run, out, args.zeros, args.poles, args.holdout)
            print(_summary_actuator(doc))
        else:
            out = args.out or args.runs[0] / "identified"
            doc = identify_spring(args.runs, out)
            print(_summary_spring(doc))
    except (RunError, ident.IdentificationError, BagError, FileNotFoundError) as exc:
        print(f"identify: error: {exc}", file=sys.stderr)
        return 2
    print(f"written: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
