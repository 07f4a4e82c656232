"""controller: passive / skyhook / preview (eq. 12) / static / state-space, every 1 ms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml
from airspring_msgs.msg import ActuatorCommand, QuarterCarState, RoadPreview
from diagnostic_msgs.msg import DiagnosticStatus

from quarter_car_sim.graph_node import GraphNode, run_node
from quarter_car_sim.models import ParameterError

from .control import (
    MEASUREMENTS,
    Controller,
    ControllerKind,
    ControllerParams,
    StateSpaceController,
)


def load_state_space(path: str) -> StateSpaceController:
    """Read a discrete state-space controller from YAML (keys a, b, c, d, inputs, dt)."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"state-space controller file {path!r} does not exist")
    data = yaml.safe_load(p.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ParameterError(f"{path}: expected a mapping with keys a, b, c, d, inputs")
    ss = data.get("state_space", data)
    for key in ("a", "b", "c", "d", "inputs"):
        if key not in ss:
            raise ParameterError(f"{path}: missing key {key!r}")
    return StateSpaceController(
        a=np.array(ss["a"], dtype=float),
        b=np.array(ss["b"], dtype=float),
        c=np.array(ss["c"], dtype=float),
        d=np.array(ss["d"], dtype=float),
        inputs=tuple(ss["inputs"]),
        dt=float(ss.get("dt", 1e-3)),
    )


class ControllerNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("controller")
        kind = ControllerKind(
            self.declare_str(
                "controller",
                "skyhook",
                "control law",
                choices=tuple(k.value for k in ControllerKind),
            )
        )
        base = ControllerParams.of_kind(kind)
        gains = {}
        for name in MEASUREMENTS:
            unit = (
                "N s^2/m"
                if name.startswith("ddz")
                else ("N s/m" if name.startswith("dz") else "N/m")
            )
            gains[name] = self.declare_float(
                f"k_{name}", base.gains.get(name, 0.0), f"static gain on {name}", unit
            )
        ss_file = self.declare_str(
            "state_space_file",
            "",
            "YAML file of a discrete state-space controller (controller: state_space)",
        )
        ss = load_state_space(ss_file) if kind is ControllerKind.STATE_SPACE else None
        if kind is ControllerKind.PASSIVE and any(gains.values()):
            raise ParameterError("controller 'passive' takes no gains; use 'static'")
        self.params = ControllerParams(
            gains={k: v for k, v in gains.items() if v != 0.0},
            k_i=self.declare_float(
                "k_i", 0.0, "integral gain on the compression", "N/(m s)", -1e7, 1e7
            ),
            u_max=self.declare_float("u_max", 1180.0, "output limit", "N", 1.0, 1e6),
            state_space=ss,
        )
        self.law = Controller(self.params)
        self.state = self.add_input(
            QuarterCarState,
            "quarter_car/state",
            (0.0,) * 6,
            lambda m: (m.tick, (m.z_b, m.dz_b, m.z_w, m.dz_w, m.z, m.dz)),
        )
        self.road = self.add_input(
            RoadPreview,
            "road/preview",
            (0.0, 0.0, 0.0),
            lambda m: (m.tick, (m.z_r, m.dz_r, m.ddz_r)),
        )
        self.pub = self.create_loop_publisher(ActuatorCommand, "actuator/command")

    def compute(self, k: int) -> None:
        st = self.state.select(k - 1)
        rd = self.road.select(k - 1)
        m = np.array(st.value + rd.value)
        u_act, u_unsat, saturated = 0.0, 0.0, False
        status = ActuatorCommand.STATUS_OK
        age = max(st.age, rd.age)
        if age > self.watchdog_ticks:
            status = ActuatorCommand.STATUS_WATCHDOG
            self.event(
                "watchdog",
                DiagnosticStatus.ERROR,
                f"controller input {age} samples old (limit {self.watchdog_ticks}): u_Act = 0",
                k,
                age=age,
            )
        elif not all(math.isfinite(v) for v in m):
            status = ActuatorCommand.STATUS_INVALID_INPUT
            self.event(
                "invalid_input", DiagnosticStatus.ERROR, "non-finite controller input: u_Act = 0", k
            )
        else:
            out = self.law.step(m)
            u_act, u_unsat, saturated = out.u_act, out.u_unsat, out.saturated
        self.pub.publish(
            k,
            u_act=float(u_act),
            u_unsat=float(u_unsat),
            saturated=bool(saturated),
            status=int(status),
        )


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
