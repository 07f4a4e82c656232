"""Parameter tables of this package's nodes (road_preview, plant, actuator_valve), and the
model objects built from them (the ``*_config`` functions beside each table; pure, no rclpy).
The machinery and the parameters every loop node shares are :mod:`hil_runtime.params`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from hil_runtime.params import Param, ParamTable, Value, param_of
from hil_runtime.wiring import MODES

from .excitation import Chirp, Hold, SineGrid, parse_list
from .models import ParameterError
from .models.actuator import G_ACT_DEN, G_ACT_NUM, AirSpringGeometry
from .models.quarter_car import QuarterCarParams, StrutMode
from .models.road import PAPER_SPEED_MPS, ROAD_TYPES, BumpSpec, Road, SweepSpec, make_road

# --- road_preview ---------------------------------------------------------------------------
ROAD = ParamTable(
    "road_preview",
    (
        Param("road", str, "stochastic", "road excitation", choices=ROAD_TYPES),
        Param("seed", int, 0, "seed of the white noise of stochastic roads", "", 0, 2**31 - 1),
        Param("speed_mps", float, PAPER_SPEED_MPS, "driving speed (iso8608)", "m/s", 0.1, 100.0),
        Param("iso_class", str, "B", "ISO 8608 road class", choices=tuple("ABCDEFGH")),
        param_of(
            BumpSpec, "bump_length_m", "bump length", "m", field="length_m", lo=0.01, hi=100.0
        ),
        param_of(BumpSpec, "bump_height_m", "bump height", "m", field="height_m", lo=0.0, hi=0.5),
        param_of(
            BumpSpec,
            "bump_speed_mps",
            "speed over the bump",
            "m/s",
            field="speed_mps",
            lo=0.1,
            hi=100.0,
        ),
        param_of(
            BumpSpec,
            "bump_start_s",
            "time the wheel reaches the bump",
            "s",
            field="start_s",
            lo=0.0,
            hi=1e6,
        ),
        param_of(
            SweepSpec,
            "sweep_amplitude_m",
            "sweep amplitude",
            "m",
            field="amplitude_m",
            lo=1e-6,
            hi=0.5,
        ),
        param_of(
            SweepSpec,
            "sweep_f_start_hz",
            "sweep start frequency",
            "Hz",
            field="f_start_hz",
            lo=0.01,
            hi=400.0,
        ),
        param_of(
            SweepSpec,
            "sweep_f_end_hz",
            "sweep end frequency",
            "Hz",
            field="f_end_hz",
            lo=0.01,
            hi=400.0,
        ),
        param_of(
            SweepSpec,
            "sweep_duration_s",
            "sweep duration",
            "s",
            field="duration_s",
            lo=0.01,
            hi=1e6,
        ),
        Param("csv_path", str, "", "road profile CSV (road: csv)"),
        Param(
            "preview_ticks", int, 0, "samples ahead sent in the *_ahead arrays", "samples", 0, 5000
        ),
    ),
)


def bump_config(v: Mapping[str, Value]) -> BumpSpec:
    """The bump of road_preview's parameters ``v``."""
    return BumpSpec(
        length_m=float(v["bump_length_m"]),
        height_m=float(v["bump_height_m"]),
        speed_mps=float(v["bump_speed_mps"]),
        start_s=float(v["bump_start_s"]),
    )


def sweep_config(v: Mapping[str, Value]) -> SweepSpec:
    """The sine sweep of road_preview's parameters ``v``."""
    return SweepSpec(
        amplitude_m=float(v["sweep_amplitude_m"]),
        f_start_hz=float(v["sweep_f_start_hz"]),
        f_end_hz=float(v["sweep_f_end_hz"]),
        duration_s=float(v["sweep_duration_s"]),
    )


def road_config(v: Mapping[str, Value]) -> Road:
    """The road that road_preview generates from its parameters ``v``."""
    bump, sweep = bump_config(v), sweep_config(v)
    return make_road(
        str(v["road"]),
        seed=int(v["seed"]),
        iso_class=str(v["iso_class"]),
        speed_mps=float(v["speed_mps"]),
        bump=bump,
        sweep=sweep,
        csv_path=str(v["csv_path"]),
    )


# --- plant ----------------------------------------------------------------------------------
#: ``test_signal``: the plant's slot runs the quarter car (none) or a component test
TEST_SIGNALS = ("none", "sine_grid", "chirp", "hold")

PLANT = ParamTable(
    "plant",
    (
        Param(
            "mode",
            str,
            "sim",
            "sim: strut force computed here (c_S z + d_S dz + dF_Act); "
            "hil: measured rig force, c_S removed",
            choices=MODES,
        ),
        param_of(QuarterCarParams, "m_b", "body mass", "kg", lo=1.0, hi=1e5),
        param_of(QuarterCarParams, "m_w", "wheel mass", "kg", lo=0.1, hi=1e4),
        param_of(QuarterCarParams, "c_s", "suspension stiffness (sim mode)", "N/m", lo=0.0, hi=1e7),
        param_of(QuarterCarParams, "d_s", "suspension damping", "N s/m", lo=0.0, hi=1e6),
        param_of(QuarterCarParams, "c_t", "tyre stiffness", "N/m", lo=1.0, hi=1e8),
        param_of(QuarterCarParams, "d_t", "tyre damping", "N s/m", lo=0.0, hi=1e6),
        # component tests (quarter_car_sim.excitation): the plant's slot drives the rig
        Param(
            "test_signal",
            str,
            "none",
            "none: the quarter car; a component test in its place (hil mode): sine_grid "
            "(dwells), chirp, hold (the compression held, for the actuator test)",
            choices=TEST_SIGNALS,
        ),
        Param("test_amplitudes_mm", str, "1,3,10", "sine_grid: amplitudes", "mm"),
        Param("test_frequencies_hz", str, "0.5,1,2,5,10,20", "sine_grid: frequencies", "Hz"),
        Param("test_settle_cycles", int, 3, "sine_grid: cycles before measuring", "", 0, 1000),
        Param("test_measure_cycles", int, 5, "sine_grid: cycles measured", "", 1, 1000),
        Param(
            "test_offset_mm", float, 0.0, "compression the signal is centred on", "mm", -100, 100
        ),
        Param("test_chirp_amplitude_mm", float, 2.0, "chirp: amplitude", "mm", 0.01, 100.0),
        Param("test_chirp_f0_hz", float, 0.5, "chirp: start frequency", "Hz", 0.01, 100.0),
        Param("test_chirp_f1_hz", float, 20.0, "chirp: end frequency", "Hz", 0.02, 100.0),
        Param("test_chirp_s", float, 60.0, "chirp: sweep duration", "s", 0.1, 1e5),
        Param(
            "test_velocity_limit_mps",
            float,
            1.5,
            "the rig's velocity limit a test program is checked against",
            "m/s",
            0.001,
            100.0,
        ),
    ),
)


def test_program(v: Mapping[str, Value]) -> SineGrid | Chirp | Hold | None:
    """The component test of the plant's parameters ``v`` (None: the quarter car)."""
    kind = str(v["test_signal"])
    off = float(v["test_offset_mm"]) * 1e-3
    if kind == "none":
        return None
    if kind == "hold":
        return Hold(off)
    if kind == "chirp":
        return Chirp(
            float(v["test_chirp_amplitude_mm"]) * 1e-3,
            float(v["test_chirp_f0_hz"]),
            float(v["test_chirp_f1_hz"]),
            float(v["test_chirp_s"]),
            off,
        )
    return SineGrid(
        parse_list(str(v["test_amplitudes_mm"]), "test_amplitudes_mm", 1e-3),
        parse_list(str(v["test_frequencies_hz"]), "test_frequencies_hz"),
        int(v["test_settle_cycles"]),
        int(v["test_measure_cycles"]),
        off,
    )


def plant_config(v: Mapping[str, Value]) -> tuple[QuarterCarParams, StrutMode]:
    """The quarter car and strut mode of the plant's parameters ``v``."""
    qc = QuarterCarParams(**{n: float(v[n]) for n in ("m_b", "m_w", "c_s", "d_s", "c_t", "d_t")})
    return qc, StrutMode(str(v["mode"]))


# --- actuator_valve -------------------------------------------------------------------------
ACTUATOR = ParamTable(
    "actuator_valve",
    (
        Param("ideal", bool, False, "ideal actuator G_Act = 1 instead of eq. (8)"),
        Param(
            "linear_geometry",
            bool,
            True,
            "linear factors K_S, K_AS (paper) instead of eqs. (5), (6) exactly",
        ),
        param_of(AirSpringGeometry, "p0_abs", "static pressure, absolute", "Pa", lo=2e5, hi=1e7),
        param_of(AirSpringGeometry, "r_p1_0", "upper piston radius", "m", lo=1e-3, hi=1.0),
        param_of(AirSpringGeometry, "r_p2_0", "lower piston radius", "m", lo=1e-3, hi=1.0),
        param_of(AirSpringGeometry, "dr_p1", "upper piston radius range", "m", lo=1e-5, hi=0.1),
        param_of(AirSpringGeometry, "dr_p2", "lower piston radius range", "m", lo=1e-5, hi=0.1),
        Param(
            "g_act_num",
            str,
            ", ".join(f"{c:g}" for c in G_ACT_NUM),
            "G_Act numerator, descending powers of s (eq. 8; or a fitted model's, "
            "scripts/identify)",
        ),
        Param("g_act_den", str, ", ".join(f"{c:g}" for c in G_ACT_DEN), "G_Act denominator"),
    ),
)


@dataclass(frozen=True)
class ActuatorConfig:
    geometry: AirSpringGeometry
    ideal: bool
    linear_geometry: bool
    g_act: tuple[tuple[float, ...], tuple[float, ...]] = (G_ACT_NUM, G_ACT_DEN)


def actuator_config(v: Mapping[str, Value]) -> ActuatorConfig:
    """The actuator model of actuator_valve's parameters ``v``."""
    geometry = AirSpringGeometry(
        **{n: float(v[n]) for n in ("p0_abs", "r_p1_0", "r_p2_0", "dr_p1", "dr_p2")}
    )
    g_act = (
        coefficients(str(v["g_act_num"]), "g_act_num"),
        coefficients(str(v["g_act_den"]), "g_act_den"),
    )
    return ActuatorConfig(geometry, bool(v["ideal"]), bool(v["linear_geometry"]), g_act)


def coefficients(text: str, name: str) -> tuple[float, ...]:
    """``"1, 209.1, 2.391e4"`` -> the polynomial's coefficients (finite, the first not 0)."""
    try:
        c = tuple(float(x) for x in text.replace(";", ",").split(",") if x.strip())
    except ValueError:
        raise ParameterError(f"{name} must be comma-separated numbers, got {text!r}") from None
    if not c or not all(math.isfinite(x) for x in c) or c[0] == 0.0:
        raise ParameterError(f"{name} must be finite numbers, the first not 0, got {text!r}")
    return c
