"""The paper's headline numbers next to the linear model's (analytic, no simulation)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .analysis import graph_matrices, model_band_std, stationary_std
from .reference import GraphConfig, simulate

#: Section 6 of the paper: HiL changes relative to the passive air spring.
PAPER_HIL = {
    "skyhook": {"body_acc_std": -0.23, "bump_peak": -0.10},
    "preview": {"body_acc_std": -0.36, "bump_peak": -0.50},  # "more than -50 %"
}

CONTROLLERS = ("passive", "skyhook", "preview")


@dataclass(frozen=True)
class ModelRow:
    controller: str
    body_acc_std_mps2: float
    body_acc_std_0p1_1hz_mps2: float
    wheel_load_std_rel: float
    compression_std_m: float
    actuator_force_std_n: float
    bump_peak_body_acc_mps2: float


def model_rows(mode: str = "hil", bump_ticks: int = 3000) -> list[ModelRow]:
    """Analytic sigma under eq. (9) and the bump's peak |ddz_B| for the three controllers."""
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
        paper = PAPER_HIL.get(r.controller)
        ptxt = (
            f"{paper['body_acc_std'] * 100:+.0f} %, "
            f"{'<' if r.controller == 'preview' else ''}{paper['bump_peak'] * 100:+.0f} %"
            if paper
            else "reference"
        )
        lines.append(
            f"{r.controller} | {r.body_acc_std_mps2:.3f} ({rel(r.body_acc_std_mps2, base.body_acc_std_mps2)}) | "
            f"{r.body_acc_std_0p1_1hz_mps2:.4f} ({rel(r.body_acc_std_0p1_1hz_mps2, base.body_acc_std_0p1_1hz_mps2)}) | "
            f"{r.wheel_load_std_rel:.4f} | {r.compression_std_m * 1e3:.2f} | "
            f"{r.actuator_force_std_n:.0f} | {r.bump_peak_body_acc_mps2:.3f} "
            f"({rel(r.bump_peak_body_acc_mps2, base.bump_peak_body_acc_mps2)}) | {ptxt}"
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
