"""actuator_valve: the hydraulic actuator of the active air spring (G_Act, eq. 8, and Fig. 5)."""

from __future__ import annotations

import math

from airspring_msgs.msg import ActuatorCommand, ActuatorState
from diagnostic_msgs.msg import DiagnosticStatus

from ..cores import ActuatorCore
from ..graph_node import GraphNode, run_node
from ..models.actuator import AirSpringGeometry


class ActuatorValveNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("actuator_valve")
        ideal = self.declare_bool("ideal", False, "ideal actuator G_Act = 1 instead of eq. (8)")
        linear = self.declare_bool(
            "linear_geometry",
            True,
            "linear factors K_S, K_AS (paper) instead of eqs. (5), (6) exactly",
        )
        g = AirSpringGeometry()
        geometry = AirSpringGeometry(
            p0_abs=self.declare_float(
                "p0_abs", g.p0_abs, "static pressure, absolute", "Pa", 2e5, 1e7
            ),
            r_p1_0=self.declare_float("r_p1_0", g.r_p1_0, "upper piston radius", "m", 1e-3, 1.0),
            r_p2_0=self.declare_float("r_p2_0", g.r_p2_0, "lower piston radius", "m", 1e-3, 1.0),
            dr_p1=self.declare_float("dr_p1", g.dr_p1, "upper piston radius range", "m", 1e-5, 0.1),
            dr_p2=self.declare_float("dr_p2", g.dr_p2, "lower piston radius range", "m", 1e-5, 0.1),
        )
        self.core = ActuatorCore(geometry, ideal=ideal, linear_geometry=linear)
        self.cmd = self.add_input(
            ActuatorCommand,
            "actuator/command",
            (0.0, ActuatorCommand.STATUS_OK),
            lambda m: (m.tick, (m.u_act, m.status)),
        )
        self.pub = self.create_loop_publisher(ActuatorState, "actuator/state")

    def compute(self, k: int) -> None:
        sel = self.cmd.select(k - 1)
        u, upstream = sel.value
        status = ActuatorState.STATUS_OK
        if sel.age > self.watchdog_ticks:
            status = ActuatorState.STATUS_WATCHDOG
            self.event(
                "watchdog",
                DiagnosticStatus.ERROR,
                f"actuator command {sel.age} samples old (limit {self.watchdog_ticks}): "
                "valve to u = 0",
                k,
                age=sel.age,
            )
        elif not math.isfinite(u):
            status = ActuatorState.STATUS_INVALID_INPUT
            self.event(
                "invalid_input",
                DiagnosticStatus.ERROR,
                "non-finite actuator command: valve to u = 0",
                k,
            )
        elif upstream != ActuatorCommand.STATUS_OK:
            status = upstream  # the controller's own watchdog / invalid input, passed on
        if status != ActuatorState.STATUS_OK:
            u = 0.0
        out = self.core.step(u)
        self.pub.publish(
            k,
            delta_f_act=float(out["delta_f_act"]),
            y_act=float(out["y_act"]),
            r_p1=float(out["r_p1"]),
            r_p2=float(out["r_p2"]),
            a_l=float(out["a_l"]),
            saturated=bool(out["saturated"]),
            status=int(status),
        )


def main(args: list[str] | None = None) -> int:
    return run_node(ActuatorValveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
