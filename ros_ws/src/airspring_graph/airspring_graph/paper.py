"""The paper's headline numbers next to the linear model's (analytic, no simulation)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from . import metrics
from .analysis import graph_matrices, model_band_std, stationary_std
from .metrics import Metric
from .reference import GraphConfig, simulate

#: Section 6 of the paper: HiL changes relative to the passive air spring, by metric name (the
#: sigma on the stochastic road, the peak on the bump).
PAPER_HIL: dict[str, dict[str, float]] = {
    "skyhook": {metrics.BODY_ACC_STD.name: -0.23, metrics.BODY_ACC_PEAK.name: -0.10},
    # preview's bump peak: "more than -50 %"
    "preview": {metrics.BODY_ACC_STD.name: -0.36, metrics.BODY_ACC_PEAK.name: -0.50},
}

CONTROLLERS = ("passive", "skyhook", "preview")


@dataclass(frozen=True)
class ModelRow:
    """The linear model's numbers for one controller: each field after ``controller`` is the
    metric of :data:`METRICS` of the same name (the sigma on the stochastic road, the peak on
    the bump)."""

    controller: str
    body_acc_std_mps2: float
    body_acc_std_0p1_1hz_mps2: float
    wheel_load_std_rel: float
    compression_std_m: float
    actuator_demand_std_n: float
    body_acc_peak_mps2: float

    METRICS: ClassVar[tuple[Metric, ...]] = (
        metrics.BODY_ACC_STD,
        metrics.BODY_ACC_STD_0P1_1HZ,
        metrics.WHEEL_LOAD_STD_REL,
        metrics.COMPRESSION_STD,
        metrics.ACTUATOR_DEMAND_STD,
        metrics.BODY_ACC_PEAK,
    )


def model_rows(mode: str = "hil", bump_ticks: int = 3000) -> list[ModelRow]:
    """Analytic sigma under eq. (9) and the bump's peak abs(ddz_B) for the three controllers."""
    rows = []
    for ctrl in CONTROLLERS:
        cfg = GraphConfig(road="stochastic", controller=ctrl, mode=mode)
        lti = graph_matrices(cfg)
        s = stationary_std(lti)
        bump = simulate(GraphConfig(road="bump", controller=ctrl, mode=mode), bump_ticks)
        peak = float(np.max(np.abs(bump["quarter_car/state"]["ddz_b"])))
        fw0 = cfg.quarter_car.static_wheel_load_n
        rows.append(
            ModelRow(
                ctrl,
                s["ddz_b"],
                model_band_std(lti, "ddz_b", 0.1, 1.0),
                s["f_w"] / fw0,
                s["z"],
                s["u_act"],
                peak,
            )
        )
    return rows


def _paper_text(controller: str) -> str:
    paper = PAPER_HIL.get(controller)
    if not paper:
        return "reference"
    less = "<" if controller == "preview" else ""
    return (
        f"{paper[metrics.BODY_ACC_STD.name] * 100:+.0f} %, "
        f"{less}{paper[metrics.BODY_ACC_PEAK.name] * 100:+.0f} %"
    )


def format_table(rows: list[ModelRow]) -> str:
    base = rows[0]

    def rel(v: float, b: float) -> str:
        return f"{(v / b - 1) * 100:+.0f} %" if b else "n/a"

    lines = [
        "controller | sigma ddz_B [m/s^2] (vs passive) | 0.1-1 Hz [m/s^2] (vs passive) | "
        "sigma F_W/F_W0 | sigma z [mm] | sigma u_Act [N] | bump peak ddz_B [m/s^2] (vs passive)"
        " | paper HiL: sigma ddz_B, bump peak",
        "---|---|---|---|---|---|---|---",
    ]
    for r in rows:
        acc, band, peak = r.body_acc_std_mps2, r.body_acc_std_0p1_1hz_mps2, r.body_acc_peak_mps2
        lines.append(
            f"{r.controller} | {acc:.3f} ({rel(acc, base.body_acc_std_mps2)}) | "
            f"{band:.4f} ({rel(band, base.body_acc_std_0p1_1hz_mps2)}) | "
            f"{r.wheel_load_std_rel:.4f} | {r.compression_std_m * 1e3:.2f} | "
            f"{r.actuator_demand_std_n:.0f} | {peak:.3f} "
            f"({rel(peak, base.body_acc_peak_mps2)}) | {_paper_text(r.controller)}"
        )
    return "\n".join(lines)


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description="Linear model vs the paper's HiL figures")
    ap.add_argument(
        "--mode",
        choices=("sim", "hil"),
        default="hil",
        help="graph mode of the model (hil: rig delay and filter in the loop)",
    )
    args = ap.parse_args()
    print(
        f"Linear model of the node graph ({args.mode} mode, 1 ms), road of eq. (9) at "
        "100 km/h; bump 1 m x 50 mm at 10 km/h"
    )
    print(format_table(model_rows(args.mode)))


if __name__ == "__main__":
    main()
