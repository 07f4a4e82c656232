"""plant: the virtual quarter car; publishes its state and the rig's compression set-point."""

from __future__ import annotations

import math
import time
from typing import Any

from airspring_msgs.msg import ActuatorState, QuarterCarState, RigCommand, RigFeedback, RoadPreview
from diagnostic_msgs.msg import DiagnosticStatus

from ..cores import DDZ_B, DZ, DZ_B, DZ_W, F_STRUT, F_W, Z_B, Z_W, PlantCore, Z
from ..graph_node import GraphNode, run_node
from ..models.quarter_car import QuarterCarParams, StrutMode
from ..ticks import Histogram


class PlantNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("plant")
        mode = self.declare_str(
            "mode",
            "sim",
            "sim: strut force computed here (c_S z + d_S dz "
            "+ dF_Act); hil: measured rig force, c_S removed",
            choices=("sim", "hil"),
        )
        d = QuarterCarParams()
        params = QuarterCarParams(
            m_b=self.declare_float("m_b", d.m_b, "body mass", "kg", 1.0, 1e5),
            m_w=self.declare_float("m_w", d.m_w, "wheel mass", "kg", 0.1, 1e4),
            c_s=self.declare_float(
                "c_s", d.c_s, "suspension stiffness (sim mode)", "N/m", 0.0, 1e7
            ),
            d_s=self.declare_float("d_s", d.d_s, "suspension damping", "N s/m", 0.0, 1e6),
            c_t=self.declare_float("c_t", d.c_t, "tyre stiffness", "N/m", 1.0, 1e8),
            d_t=self.declare_float("d_t", d.d_t, "tyre damping", "N s/m", 0.0, 1e6),
        )
        self.mode = StrutMode(mode)
        self.core = PlantCore(params, self.mode)
        self.road = self.add_input(
            RoadPreview, "road/preview", (0.0, 0.0), lambda m: (m.tick, (m.z_r, m.dz_r))
        )
        if self.mode is StrutMode.INTERNAL:
            self.force = self.add_input(
                ActuatorState, "actuator/state", 0.0, lambda m: (m.tick, m.delta_f_act)
            )
        else:
            # eager: taken on arrival also in real time, to time it
            self.force = self.add_input(
                RigFeedback, "rig/feedback", 0.0, self._on_feedback, eager=True
            )
        # hil: the loop latency from our set-point k to the rig's force k+1 that answers it,
        # both ends on this process's clock (wall time of the publish, of the arrival)
        self._cmd_sent: dict[int, float] = {}
        self.loop_latency = Histogram()
        self.pub_state = self.create_loop_publisher(QuarterCarState, "quarter_car/state")
        self.pub_cmd = self.create_loop_publisher(RigCommand, "rig/command")

    def _on_feedback(self, m: Any) -> tuple[int, float]:
        sent = self._cmd_sent.pop(m.tick - 1, None)
        if sent is not None:
            self.loop_latency.add(time.monotonic() - sent)
        return m.tick, m.f_meas - m.f_static

    def extra_timing(self) -> dict[str, Any]:
        if self.mode is StrutMode.INTERNAL or not self.loop_latency.n:
            return {}
        h = self.loop_latency
        return {
            "loop_latency_p50_us": round(h.percentile(50) * 1e6, 1),
            "loop_latency_p99_us": round(h.percentile(99) * 1e6, 1),
            "loop_latency_max_us": round(h.max * 1e6, 1),
            "loop_latency_n": h.n,
        }

    def compute(self, k: int) -> None:
        road = self.road.select(k - 1)
        force = self.force.select(k - 1)
        z_r, dz_r = road.value
        f = force.value
        if not (math.isfinite(z_r) and math.isfinite(dz_r) and math.isfinite(f)):
            self.event(
                "invalid_input",
                DiagnosticStatus.ERROR,
                "non-finite road or force input; using 0 for it",
                k,
            )
            z_r, dz_r, f = (v if math.isfinite(v) else 0.0 for v in (z_r, dz_r, f))
        out = self.core.step(z_r, dz_r, f)
        y = out.y
        self.pub_cmd.publish(k, z_set=float(out.z_set), dz_set=float(out.dz_set))
        if self.mode is not StrutMode.INTERNAL and not self.pub_cmd.hold:
            self._cmd_sent[k] = time.monotonic()
            self._cmd_sent.pop(k - 1000, None)  # answers that never came
        self.pub_state.publish(
            k,
            z_b=float(y[Z_B]),
            dz_b=float(y[DZ_B]),
            ddz_b=float(y[DDZ_B]),
            z_w=float(y[Z_W]),
            dz_w=float(y[DZ_W]),
            z=float(y[Z]),
            dz=float(y[DZ]),
            f_w=float(y[F_W]),
            f_strut=float(y[F_STRUT]),
        )


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
