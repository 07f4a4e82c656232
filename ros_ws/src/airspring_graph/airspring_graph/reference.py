"""Offline reference simulation of the node graph, in one process and without ROS.

It runs the same cores as the five nodes with the graph's semantics: every node computes
sample k from its inputs' samples k-1, the values of sample -1 being the initial ones. With no
late sample, the node graph must reproduce these arrays exactly (the tests require 1e-9).

Usage::

    cfg = GraphConfig(road="bump", controller="preview", mode="hil")
    ref = simulate(cfg, n_ticks=2000)
    ref["quarter_car/state"]["ddz_b"]      # body acceleration, shape (2001,)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quarter_car_sim.cores import ActuatorCore, PlantCore, RoadStream
from quarter_car_sim.models import ParameterError
from quarter_car_sim.models.air_spring import ThermoParams
from quarter_car_sim.models.quarter_car import OUTPUT_NAMES, QuarterCarParams, StrutMode
from quarter_car_sim.models.road import BumpSpec, SweepSpec, make_road
from test_rig_bridge.rig import RigInputs, RigParams, TestRig

from suspension_controller.control import Controller, ControllerKind, ControllerParams


@dataclass(frozen=True)
class GraphConfig:
    """What a run of the graph is made of; mirrors the nodes' parameters."""

    road: str = "bump"
    seed: int = 0
    speed_mps: float = 100 / 3.6
    iso_class: str = "B"
    bump: BumpSpec = BumpSpec()
    sweep: SweepSpec = SweepSpec()
    csv_path: str = ""
    controller: str = "skyhook"
    controller_params: ControllerParams | None = None
    mode: str = "sim"
    quarter_car: QuarterCarParams = QuarterCarParams()
    ideal_actuator: bool = False
    linear_geometry: bool = True
    rig: RigParams = RigParams()
    thermo: ThermoParams = field(
        default_factory=lambda: ThermoParams(k_fric_n_per_m=5000.0, f_fric_n=20.0)
    )

    def control(self) -> ControllerParams:
        if self.controller_params is not None:
            return self.controller_params
        kind = ControllerKind(self.controller)
        if kind in (ControllerKind.STATIC, ControllerKind.STATE_SPACE):
            msg = f"controller {kind.value!r} needs explicit controller_params"
            raise ParameterError(msg)
        return ControllerParams.of_kind(kind)


_STATE_KEYS = OUTPUT_NAMES
_ACT_KEYS = ("delta_f_act", "y_act", "r_p1", "r_p2", "a_l", "saturated")


def simulate(cfg: GraphConfig, n_ticks: int) -> dict[str, dict[str, np.ndarray]]:
    """Samples 0 .. n_ticks of every loop topic, as the graph would publish them."""
    if n_ticks < 0:
        raise ParameterError("n_ticks must be >= 0")
    mode = StrutMode(cfg.mode)
    road = RoadStream(
        make_road(
            cfg.road,
            seed=cfg.seed,
            iso_class=cfg.iso_class,
            speed_mps=cfg.speed_mps,
            bump=cfg.bump,
            sweep=cfg.sweep,
            csv_path=cfg.csv_path,
        )
    )
    plant = PlantCore(cfg.quarter_car, mode)
    law = Controller(cfg.control())
    act = ActuatorCore(ideal=cfg.ideal_actuator, linear_geometry=cfg.linear_geometry)
    rig = TestRig(cfg.rig, cfg.thermo)
    n = n_ticks + 1
    out_road = np.zeros((n, 3))
    out_state = np.zeros((n, len(_STATE_KEYS)))
    out_cmd = np.zeros((n, 3))  # u_act, u_unsat, saturated
    out_act = np.zeros((n, len(_ACT_KEYS)))
    out_rigcmd = np.zeros((n, 2))
    out_fb = np.zeros((n, 5))  # z_meas, f_meas, f_static, status, fault
    # values of sample -1 (the nodes' initial values)
    road_prev = (0.0, 0.0, 0.0)
    state_prev = (0.0,) * 6
    u_prev = 0.0
    act_prev = (0.0, cfg.thermo.geometry.a_l0)
    zset_prev = 0.0
    fb_prev = 0.0
    for k in range(n):
        # every node computes k from the samples k-1 (in the graph: in parallel)
        road_k = road.samples(k, 1)[0]
        f_in = act_prev[0] if mode is StrutMode.INTERNAL else fb_prev
        p_out = plant.step(road_prev[0], road_prev[1], f_in)
        c_out = law.step(np.array(state_prev + road_prev))
        a_out = act.step(u_prev)
        r_out = rig.step(
            RigInputs(
                z_set=zset_prev,
                command_age_ticks=0,
                delta_f_act=act_prev[0],
                a_l=act_prev[1],
                actuator_fault=False,
                estop=False,
            )
        )
        y = p_out.y
        out_road[k] = road_k
        out_state[k] = y
        out_cmd[k] = (c_out.u_act, c_out.u_unsat, c_out.saturated)
        out_act[k] = [a_out[key] for key in _ACT_KEYS]
        out_rigcmd[k] = (p_out.z_set, p_out.dz_set)
        out_fb[k] = (
            r_out.z_meas,
            r_out.f_meas,
            r_out.f_static,
            int(r_out.status),
            int(r_out.fault),
        )
        # hand over: what was published for k is the input of k+1
        road_prev = (float(road_k[0]), float(road_k[1]), float(road_k[2]))
        state_prev = (float(y[0]), float(y[1]), float(y[3]), float(y[4]), float(y[5]), float(y[6]))
        u_prev = c_out.u_act
        act_prev = (float(a_out["delta_f_act"]), float(a_out["a_l"]))
        zset_prev = p_out.z_set
        fb_prev = r_out.f_meas - r_out.f_static
    ticks = np.arange(n)
    return {
        "road/preview": {
            "tick": ticks,
            "z_r": out_road[:, 0],
            "dz_r": out_road[:, 1],
            "ddz_r": out_road[:, 2],
        },
        "quarter_car/state": {
            "tick": ticks,
            **{k: out_state[:, i] for i, k in enumerate(_STATE_KEYS)},
        },
        "actuator/command": {
            "tick": ticks,
            "u_act": out_cmd[:, 0],
            "u_unsat": out_cmd[:, 1],
            "saturated": out_cmd[:, 2].astype(bool),
        },
        "actuator/state": {"tick": ticks, **{k: out_act[:, i] for i, k in enumerate(_ACT_KEYS)}},
        "rig/command": {"tick": ticks, "z_set": out_rigcmd[:, 0], "dz_set": out_rigcmd[:, 1]},
        "rig/feedback": {
            "tick": ticks,
            "z_meas": out_fb[:, 0],
            "f_meas": out_fb[:, 1],
            "f_static": out_fb[:, 2],
            "status": out_fb[:, 3].astype(int),
            "fault_code": out_fb[:, 4].astype(int),
        },
    }
