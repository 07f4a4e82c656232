"""Bags to the paper's metrics, frequency responses, time responses and a report.

``scripts/analyze_bag RUN_DIR...`` writes into each run folder ``metrics.json``, ``csv/`` (every
loop topic) and ``plots/``; ``--report OUT_DIR`` also writes ``OUT_DIR/report.md`` with the
figures of the paper (Figs. 8, 9, 10) and the comparison table run / linear model / paper.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from quarter_car_sim.cdr import LOOP_TOPICS

from .bagio import BagData, read_topics, tick_report
from .scenario import Scenario, from_dict
from .signals import band_std, h1_estimate, wk_rms

DT = 1e-3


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


#: Loop messages above which a bag is analysed in one streaming pass (hil_tools.stream):
#: metrics only, bounded memory; below it, in memory with CSV and plots.
STREAM_THRESHOLD = 3_000_000


def message_count(bag: Path) -> int:
    """Messages in a bag, from its metadata (0 when it has none: a truncated bag)."""
    meta = bag / "metadata.yaml"
    if not meta.is_file():
        return 0
    info = yaml.safe_load(meta.read_text())
    return int(info["rosbag2_bagfile_information"]["message_count"])


def load_run(path: str | Path, read_bag: bool = True) -> RunData:
    path = Path(path)
    if not (path / "scenario.yaml").is_file():
        raise FileNotFoundError(f"{path} is not a run folder (no scenario.yaml)")
    sc = from_dict(yaml.safe_load((path / "scenario.yaml").read_text()), str(path))
    status = (
        json.loads((path / "status.json").read_text())
        if (path / "status.json").is_file()
        else {"status": "unknown (no status.json: the orchestrator did not finish)"}
    )
    timing = (
        json.loads((path / "timing.json").read_text()) if (path / "timing.json").is_file() else {}
    )
    from .bagio import BagData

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


def metrics(run: RunData) -> dict[str, Any]:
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
    complete = acc.size == expected and missing == 0 and not run.bag.truncated

    def std(x: np.ndarray) -> float | None:
        return float(np.std(x)) if x.size > 1 else None

    def peak(x: np.ndarray) -> float | None:
        return float(np.max(np.abs(x))) if x.size else None

    overruns = int(run.timing.get("clock_overruns", 0) or 0)
    node_overruns = {}
    for d in run.bag.diagnostics:
        if "overruns" in d:
            node_overruns[d["name"]] = max(node_overruns.get(d["name"], 0), int(d["overruns"]))
    events = run.bag.events
    return {
        "scenario": run.scenario.name,
        "controller": run.scenario.controller,
        "mode": run.scenario.mode,
        "road": run.scenario.road,
        "seed": run.scenario.seed,
        "clock_mode": run.scenario.clock_mode,
        "run_status": run.status.get("status"),
        "bag_truncated": run.bag.truncated,
        "complete": complete,
        "window_s": [k0 * DT, k1 * DT],
        "ticks": int(acc.size),
        "expected_ticks": int(expected),
        "missing_ticks": int(missing),
        "overruns": overruns + sum(node_overruns.values()),
        "watchdog_events": sum(1 for e in events if str(e.get("key", "")).startswith("watchdog")),
        "events": len(events),
        "body_acc_std_mps2": std(acc),
        "body_acc_std_0p1_1hz_mps2": band_std(acc, DT, 0.1, 1.0) if acc.size > 1 else None,
        "body_acc_wk_rms_mps2": wk_rms(acc, DT) if acc.size > 1 else None,
        "wheel_load_std_rel": (float(np.std(fw)) / fw0) if fw.size > 1 else None,
        "compression_std_m": std(z),
        "actuator_force_std_n": std(dfa),
        "body_acc_peak_mps2": peak(acc),
        "wheel_load_peak_n": peak(fw),
        "compression_peak_m": peak(z),
        "actuator_saturated_fraction": float(np.mean(sat)) if sat.size else None,
        "real_time_factor": run.timing.get("real_time_factor"),
        "static_wheel_load_n": fw0,
    }


def export_csv(run: RunData) -> Path:
    out = run.path / "csv"
    out.mkdir(exist_ok=True)
    for topic, cols in run.bag.topics.items():
        names = list(cols)
        order = np.argsort(cols["tick"], kind="stable")
        with open(out / (topic.replace("/", "__") + ".csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", *names])
            for i in order:
                w.writerow(
                    [f"{int(cols['tick'][i]) * DT:.3f}"]
                    + [
                        repr(float(cols[n][i]))
                        if not isinstance(cols[n][i], (bool, np.bool_))
                        else int(cols[n][i])
                        for n in names
                    ]
                )
    return out


# ------------------------------------------------------------------------------------ model side
def model_prediction(sc: Scenario) -> dict[str, Any]:
    """The linear model of the same configuration: analytic sigma (Lyapunov) for the stochastic
    road, the offline reference's peaks for the bump; None where the model does not apply."""
    import dataclasses

    from quarter_car_sim.models import ParameterError
    from airspring_graph.analysis import model_band_std as model_band
    from airspring_graph.analysis import graph_matrices, stationary_std
    from airspring_graph.reference import simulate

    from .reference import graph_config

    cfg = graph_config(sc)
    out: dict[str, Any] = {}
    if cfg.rig.spring != "linear" or not cfg.linear_geometry:
        # the model is the paper's linear one (eq. 7, linear factors), whatever the rig ran
        out["model_note"] = f"linear model; the run used the '{cfg.rig.spring}' air spring" + (
            "" if cfg.linear_geometry else " and eqs. (5), (6)"
        )
        cfg = dataclasses.replace(
            cfg, rig=dataclasses.replace(cfg.rig, spring="linear"), linear_geometry=True
        )
    try:
        lti = graph_matrices(cfg)
    except ParameterError as exc:  # e.g. an unstable loop: reported in the output, not hidden
        return {"error": str(exc)}
    fw0 = cfg.quarter_car.static_wheel_load_n
    if sc.road == "stochastic":
        s = stationary_std(lti)
        out.update(
            body_acc_std_mps2=s["ddz_b"],
            body_acc_std_0p1_1hz_mps2=model_band(lti, "ddz_b", 0.1, 1.0),
            wheel_load_std_rel=s["f_w"] / fw0,
            compression_std_m=s["z"],
            actuator_force_std_n=s["delta_f_act"],
        )
    ref = simulate(cfg, sc.n_ticks)
    k0 = round(sc.transient_s / DT)
    st = ref["quarter_car/state"]
    out.update(
        body_acc_peak_mps2=float(np.max(np.abs(st["ddz_b"][k0:]))),
        wheel_load_peak_n=float(np.max(np.abs(st["f_w"][k0:]))),
        compression_peak_m=float(np.max(np.abs(st["z"][k0:]))),
    )
    out["_reference"] = ref
    out["_lti"] = lti
    return out


# ------------------------------------------------------------------------------------ plots
def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(run: RunData, model: dict[str, Any]) -> list[Path]:
    plt = _plt()
    out = run.path / "plots"
    out.mkdir(exist_ok=True)
    files = []
    t, z_r = _series(run, "road/preview", "z_r")
    _, z_b = _series(run, "quarter_car/state", "z_b")
    tk, acc = _series(run, "quarter_car/state", "ddz_b")
    _, dfa = _series(run, "actuator/state", "delta_f_act")
    ref = model.get("_reference")
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(t * DT, z_r * 1e3, label="recorded")
    ax[0].set_ylabel("z_R [mm]")
    ax[1].plot(tk * DT, z_b * 1e3, label="recorded")
    ax[2].plot(tk * DT, acc, label="recorded")
    ax[3].plot(tk * DT, dfa, label="recorded")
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


def write_report(
    out_dir: Path, runs: list[RunData], results: list[dict[str, Any]], models: list[dict[str, Any]]
) -> Path:
    plt = _plt()
    from airspring_graph.analysis import form_filter_response
    from airspring_graph.paper import PAPER_HIL

    out_dir.mkdir(parents=True, exist_ok=True)
    lines = ["# Active air spring HiL: reproduction report", ""]
    lines += ["Runs: " + ", ".join(f"`{r.scenario.name}`" for r in runs), ""]
    lines += [
        "## Runs",
        "",
        "scenario | status | complete | ticks | missing | overruns | "
        "watchdog events | real-time factor",
        "---|---|---|---|---|---|---|---",
    ]
    for run, m in zip(runs, results):
        lines.append(
            f"{m['scenario']} | {m['run_status']} | {m['complete']} | {m['ticks']} | "
            f"{m['missing_ticks']} | {m['overruns']} | {m['watchdog_events']} | "
            f"{_fmt(m['real_time_factor'], 2)}"
        )
    # --- comparison tables
    for road, key, label in (
        ("stochastic", "body_acc_std_mps2", "sigma of ddz_B [m/s^2]"),
        ("bump", "body_acc_peak_mps2", "peak |ddz_B| [m/s^2]"),
    ):
        group = [(r, m, mo) for r, m, mo in zip(runs, results, models) if r.scenario.road == road]
        if not group:
            continue
        by_ctrl = {r.scenario.controller: (m, mo) for r, m, mo in group}
        base_run = by_ctrl.get("passive", (None, None))[0]
        base_mod = by_ctrl.get("passive", (None, None))[1]
        lines += [
            "",
            f"## {road} road: {label}",
            "",
            "controller | mode | this run | vs passive | linear model | vs passive | "
            "paper HiL vs passive | wheel load sigma/F_W0 run (model) | "
            "0.1-1 Hz sigma run (model) | W_k r.m.s. run",
            "---|---|---|---|---|---|---|---|---|---",
        ]
        for r, m, mo in group:
            c = r.scenario.controller
            pk = "body_acc_std" if road == "stochastic" else "bump_peak"
            paper = PAPER_HIL.get(c, {}).get(pk)
            paper = None if paper is None else paper * 100
            ptxt = (
                "reference"
                if c == "passive"
                else (
                    (f"{paper:+.0f} %" if pk == "body_acc_std" else f"about {paper:+.0f} %")
                    if c != "preview" or pk != "bump_peak"
                    else "more than -50 %"
                )
            )
            lines.append(
                f"{c} | {r.scenario.mode} | {_fmt(m.get(key))} | "
                f"{_rel(m.get(key), base_run.get(key) if base_run else None)} | "
                f"{_fmt(mo.get(key))} | {_rel(mo.get(key), base_mod.get(key) if base_mod else None)} | "
                f"{ptxt} | {_fmt(m.get('wheel_load_std_rel'), 4)} "
                f"({_fmt(mo.get('wheel_load_std_rel'), 4)}) | "
                f"{_fmt(m.get('body_acc_std_0p1_1hz_mps2'), 4)} "
                f"({_fmt(mo.get('body_acc_std_0p1_1hz_mps2'), 4)}) | "
                f"{_fmt(m.get('body_acc_wk_rms_mps2'))}"
            )
    # --- Fig. 9: frequency responses
    stoch = [(r, mo) for r, mo in zip(runs, models) if r.scenario.road == "stochastic"]
    figs = []
    if stoch:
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
        fig.suptitle(
            "Frequency responses (cf. paper Fig. 9): solid recorded (H1, Welch), dashed model"
        )
        fig.tight_layout()
        figs.append(("Frequency responses (Fig. 9)", "fig9_frf.png"))
        fig.savefig(out_dir / figs[-1][1], dpi=110)
        plt.close(fig)
    bumps = [(r, mo) for r, mo in zip(runs, models) if r.scenario.road == "bump"]
    if bumps:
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
        fig.tight_layout()
        figs.append(("Time responses over the bump (Fig. 10)", "fig10_bump.png"))
        fig.savefig(out_dir / figs[-1][1], dpi=110)
        plt.close(fig)
    if stoch:
        fig, ax = plt.subplots(figsize=(6, 5))
        for (r, mo), m in zip(
            stoch, [m for r, m in zip(runs, results) if r.scenario.road == "stochastic"]
        ):
            if m["wheel_load_std_rel"] is None:
                continue
            mk = {"passive": "o", "skyhook": "s", "preview": "^"}.get(r.scenario.controller, "x")
            ax.plot(
                m["wheel_load_std_rel"],
                m["body_acc_std_mps2"],
                mk,
                ms=9,
                mfc="none" if r.scenario.controller == "passive" else None,
                label=f"{r.scenario.controller} (run)",
            )
            if "wheel_load_std_rel" in mo:
                ax.plot(
                    mo["wheel_load_std_rel"],
                    mo["body_acc_std_mps2"],
                    mk,
                    ms=6,
                    color="gray",
                    label=f"{r.scenario.controller} (model)",
                )
        # Pareto lines of the design model (paper section 4), identified actuator
        from suspension_controller.design import pareto, style_conflict_axes

        alphas = np.logspace(-1, 2.3, 6)
        for kind, style in (("free", "k-"), ("state", "k-."), ("skyhook", "kx:")):
            pts = pareto(kind, alphas)
            ax.plot(
                [p.wheel_load_std_rel for p in pts],
                [p.body_acc_std_mps2 for p in pts],
                style,
                lw=1,
                label=f"Pareto: {kind} (design model)",
            )
        style_conflict_axes(ax, "Conflict diagram (cf. paper Fig. 8)")
        fig.tight_layout()
        figs.append(("Conflict diagram (Fig. 8)", "fig8_conflict.png"))
        fig.savefig(out_dir / figs[-1][1], dpi=110)
        plt.close(fig)
    for title, name in figs:
        lines += ["", f"## {title}", "", f"![{title}]({name})"]
    lines += [
        "",
        "## How to read this",
        "",
        "* *this run*: computed from the recorded bag over the analysis window "
        "(stochastic road: after the 5 s transient, 20 s as in the paper; bump: whole run).",
        "* *linear model*: the same discrete system (1 ms, hops, rig delay and filter) "
        "analysed without simulation (Lyapunov) for sigma; the offline reference for peaks.",
        "* *paper HiL*: section 6 of the paper, measured with the real air spring.",
        "* The run and the model agree when the rig's spring is linear; where the paper's "
        "measurements differ from the model, README section 'Model vs paper' says why.",
        "",
    ]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    (out_dir / "metrics.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    return path


def analyze(
    paths: list[Path], report_dir: Path | None = None, plots: bool = True
) -> list[dict[str, Any]]:
    runs, results, models = [], [], []
    for p in paths:
        if message_count(Path(p) / "bag") > STREAM_THRESHOLD:
            results.append(_analyze_streaming(Path(p)))
            continue
        run = load_run(p)
        m = metrics(run)
        mo = model_prediction(run.scenario)
        m["model"] = {k: v for k, v in mo.items() if not k.startswith("_")}
        (run.path / "metrics.json").write_text(json.dumps(m, indent=2), encoding="utf-8")
        export_csv(run)
        if plots:
            plot_run(run, mo)
        runs.append(run)
        results.append(m)
        models.append(mo)
    if report_dir is not None:
        in_memory = [m for m in results if not m.get("streamed")]
        write_report(report_dir, runs, in_memory, models)
    return results


def _analyze_streaming(path: Path) -> dict[str, Any]:
    """A long run: metrics in one pass with bounded memory; no CSV, plots or report figures."""
    from .stream import stream_metrics

    run = load_run(path, read_bag=False)
    k0, k1 = window(run)
    fw0 = static_wheel_load(run.scenario)
    s = stream_metrics(path / "bag", run.n_ticks, k0, fw0)
    m = {
        "scenario": run.scenario.name,
        "controller": run.scenario.controller,
        "mode": run.scenario.mode,
        "road": run.scenario.road,
        "seed": run.scenario.seed,
        "clock_mode": run.scenario.clock_mode,
        "run_status": run.status.get("status"),
        "bag_truncated": False,
        "window_s": [k0 * DT, k1 * DT],
        "streamed": True,
        "overruns": int(run.timing.get("clock_overruns", 0) or 0),
        "real_time_factor": run.timing.get("real_time_factor"),
        "static_wheel_load_n": fw0,
        **s,
    }
    m["complete"] = s["missing_ticks"] == 0 and s["ticks"] == s["expected_ticks"]
    (path / "metrics.json").write_text(json.dumps(m, indent=2), encoding="utf-8")
    return m


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="analyze_bag", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders")
    ap.add_argument(
        "--report", type=Path, metavar="OUT_DIR", help="also write OUT_DIR/report.md over all runs"
    )
    ap.add_argument("--no-plots", action="store_true", help="metrics and CSV only")
    args = ap.parse_args(argv)
    try:
        results = analyze(args.runs, args.report, plots=not args.no_plots)
    except FileNotFoundError as exc:
        print(f"analyze_bag: error: {exc}", file=sys.stderr)
        return 2
    for m in results:
        flag = "" if m["complete"] else "  [INCOMPLETE: see missing_ticks / bag_truncated]"
        print(
            f"{m['scenario']}: sigma ddz_B {_fmt(m['body_acc_std_mps2'])} m/s^2, peak "
            f"{_fmt(m['body_acc_peak_mps2'])} m/s^2, sigma F_W/F_W0 "
            f"{_fmt(m['wheel_load_std_rel'], 4)}{flag}"
        )
    if args.report:
        print(f"report: {args.report / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
