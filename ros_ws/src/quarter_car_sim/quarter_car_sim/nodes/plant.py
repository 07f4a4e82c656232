"""plant: the virtual quarter car; publishes its state and the rig's compression set-point."""
from __future__ import annotations

import math

from airspring_msgs.msg import (ActuatorState, QuarterCarState, RigCommand, RigFeedback,
                                RoadPreview)
from diagnostic_msgs.msg import DiagnosticStatus

from ..cores import DDZ_B, DZ, DZ_B, DZ_W, F_STRUT, F_W, Z, Z_B, Z_W, PlantCore
from ..graph_node import LOOP_QOS, GraphNode, run_node, stamp_of
from ..models.quarter_car import QuarterCarParams, StrutMode


class PlantNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("plant")
        mode = self.declare_str("mode", "sim", "sim: strut force computed here (c_S z + d_S dz "
                                "+ dF_Act); hil: measured rig force, c_S removed",
                                choices=("sim", "hil"))
        d = QuarterCarParams()
        params = QuarterCarParams(
            m_b=self.declare_float("m_b", d.m_b, "body mass", "kg", 1.0, 1e5),
            m_w=self.declare_float("m_w", d.m_w, "wheel mass", "kg", 0.1, 1e4),
            c_s=self.declare_float("c_s", d.c_s, "suspension stiffness (sim mode)", "N/m",
                                   0.0, 1e7),
            d_s=self.declare_float("d_s", d.d_s, "suspension damping", "N s/m", 0.0, 1e6),
            c_t=self.declare_float("c_t", d.c_t, "tyre stiffness", "N/m", 1.0, 1e8),
            d_t=self.declare_float("d_t", d.d_t, "tyre damping", "N s/m", 0.0, 1e6))
        self.mode = StrutMode(mode)
        self.core = PlantCore(params, self.mode)
        self.road = self.add_input(RoadPreview, "road/preview", (0.0, 0.0),
                                   lambda m: (m.tick, (m.z_r, m.dz_r)))
        if self.mode is StrutMode.INTERNAL:
            self.force = self.add_input(ActuatorState, "actuator/state", 0.0,
                                        lambda m: (m.tick, m.delta_f_act))
        else:
            self.force = self.add_input(RigFeedback, "rig/feedback", 0.0,
                                        lambda m: (m.tick, m.f_meas - m.f_static))
        self.pub_state = self.create_publisher(QuarterCarState, "quarter_car/state", LOOP_QOS)
        self.pub_cmd = self.create_publisher(RigCommand, "rig/command", LOOP_QOS)

    def compute(self, k: int) -> None:
        road = self.road.select(k - 1)
        force = self.force.select(k - 1)
        z_r, dz_r = road.value
        f = force.value
        if not (math.isfinite(z_r) and math.isfinite(dz_r) and math.isfinite(f)):
            self.event("invalid_input", DiagnosticStatus.ERROR,
                       "non-finite road or force input; using 0 for it", k)
            z_r, dz_r, f = (v if math.isfinite(v) else 0.0 for v in (z_r, dz_r, f))
        out = self.core.step(z_r, dz_r, f)
        y = out.y
        stamp = stamp_of(k, self.dt)
        st = QuarterCarState()
        st.header.stamp = stamp
        st.tick = k
        st.z_b, st.dz_b, st.ddz_b = float(y[Z_B]), float(y[DZ_B]), float(y[DDZ_B])
        st.z_w, st.dz_w = float(y[Z_W]), float(y[DZ_W])
        st.z, st.dz, st.f_w, st.f_strut = float(y[Z]), float(y[DZ]), float(y[F_W]), float(y[F_STRUT])
        cmd = RigCommand()
        cmd.header.stamp = stamp
        cmd.tick = k
        cmd.z_set, cmd.dz_set = out.z_set, out.dz_set
        self.pub_cmd.publish(cmd)
        self.pub_state.publish(st)


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
