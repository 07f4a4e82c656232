"""The offline reference of a scenario: the same discrete system, without ROS."""

from __future__ import annotations

from typing import Any

from quarter_car_sim.models.air_spring import ThermoParams
from quarter_car_sim.models.quarter_car import QuarterCarParams
from quarter_car_sim.models.road import BumpSpec, SweepSpec
from suspension_controller.control import ControllerKind, ControllerParams
from airspring_graph.reference import GraphConfig
from test_rig_bridge.rig import RigParams

from .scenario import Scenario, ScenarioError


def _pick(params: dict[str, Any], names: dict[str, str]) -> dict[str, Any]:
    return {field: params[p] for p, field in names.items() if p in params}


def graph_config(sc: Scenario) -> GraphConfig:
    """GraphConfig equal to what the nodes build from the scenario's parameters."""
    road = sc.nodes.get("road_preview", {})
    ctrl = dict(sc.nodes.get("controller", {}))
    plant = sc.nodes.get("plant", {})
    act = sc.nodes.get("actuator_valve", {})
    bridge = sc.nodes.get("bridge", {})
    supported_act = {"ideal", "linear_geometry"}
    if set(act) - supported_act:
        raise ScenarioError(
            f"the offline reference supports actuator_valve parameters "
            f"{sorted(supported_act)} only, got {sorted(act)}"
        )
    kind = ControllerKind(ctrl.pop("controller", "skyhook"))
    base = (
        ControllerParams.of_kind(kind)
        if kind not in (ControllerKind.STATIC, ControllerKind.STATE_SPACE)
        else ControllerParams()
    )
    gains = dict(base.gains)
    for k in list(ctrl):
        if k.startswith("k_") and k != "k_i":
            gains[k[2:]] = float(ctrl.pop(k))
    if kind is ControllerKind.STATE_SPACE:
        raise ScenarioError(
            "the offline reference of a state-space controller is built from "
            "its file; use airspring_graph.reference directly"
        )
    cparams = ControllerParams(
        gains={k: v for k, v in gains.items() if v != 0.0},
        k_i=float(ctrl.pop("k_i", 0.0)),
        u_max=float(ctrl.pop("u_max", 1180.0)),
    )
    rig_fields = {
        "delay_ticks": "delay_ticks",
        "filter_cutoff_hz": "filter_cutoff_hz",
        "spring": "spring",
        "stiffness_n_per_m": "stiffness_n_per_m",
        "static_force_n": "static_force_n",
        "travel_limit_m": "travel_limit_m",
        "force_limit_n": "force_limit_n",
        "noise_std_n": "noise_std_n",
        "noise_seed": "noise_seed",
        "hold_ticks": "hold_ticks",
        "ramp_speed_mps": "ramp_speed_mps",
    }
    rig = RigParams(**_pick(bridge, rig_fields))
    thermo = ThermoParams(
        stiffness_n_per_m=rig.stiffness_n_per_m,
        tau_th_s=float(bridge.get("thermo_tau_s", ThermoParams().tau_th_s)),
        k_fric_n_per_m=float(bridge.get("thermo_k_fric_n_per_m", 5000.0)),
        f_fric_n=float(bridge.get("thermo_f_fric_n", 20.0)),
    )
    bump = BumpSpec(
        **_pick(
            road,
            {
                "bump_length_m": "length_m",
                "bump_height_m": "height_m",
                "bump_speed_mps": "speed_mps",
                "bump_start_s": "start_s",
            },
        )
    )
    sweep = SweepSpec(
        **_pick(
            road,
            {
                "sweep_amplitude_m": "amplitude_m",
                "sweep_f_start_hz": "f_start_hz",
                "sweep_f_end_hz": "f_end_hz",
                "sweep_duration_s": "duration_s",
            },
        )
    )
    qc = QuarterCarParams(
        **_pick(plant, {n: n for n in ("m_b", "m_w", "c_s", "d_s", "c_t", "d_t")})
    )
    return GraphConfig(
        road=str(road.get("road", "stochastic")),
        seed=int(road.get("seed", sc.seed)),
        speed_mps=float(road.get("speed_mps", 100 / 3.6)),
        iso_class=str(road.get("iso_class", "B")),
        bump=bump,
        sweep=sweep,
        csv_path=str(road.get("csv_path", "")),
        controller=kind.value,
        controller_params=cparams,
        mode=sc.mode,
        quarter_car=qc,
        ideal_actuator=bool(act.get("ideal", False)),
        linear_geometry=bool(act.get("linear_geometry", True)),
        rig=rig,
        thermo=thermo,
    )
