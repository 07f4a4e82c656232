"""The bridge node's per-sample logic (pure; see quarter_car_sim.loopcore)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from quarter_car_sim.loopcore import Fields, InputSpec, Level, LoopCore, LoopStatus
from quarter_car_sim.ticks import Selected

from .params import RigConfig
from .rig import RigFault, RigInputs, RigStatus, TestRig


class BridgeLoop(LoopCore):
    """The virtual test rig behind the bridge: set-point and actuator state in, feedback out.

    The rig's own watchdog (:class:`~test_rig_bridge.rig.TestRig`) sees the age of the older
    of its two inputs; an actuator that reports a fault, or the emergency stop
    (:attr:`estop`, set by the node), also puts it in its safe state. Every change of the
    rig's status is reported.
    """

    def __init__(self, cfg: RigConfig) -> None:
        super().__init__()
        self.rig = TestRig(cfg.rig, cfg.thermo)
        self.estop = False
        self._last_status = RigStatus.RUNNING
        self.inputs = (
            InputSpec(
                "actuator/state",
                (0.0, cfg.thermo.geometry.a_l0, int(LoopStatus.OK)),
                lambda m: (m.delta_f_act, m.a_l, m.status),
            ),
            InputSpec("rig/command", 0.0, lambda m: m.z_set),
        )

    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        cmd, act = inputs["rig/command"], inputs["actuator/state"]
        d_f, a_l, act_status = act.value
        out = self.rig.step(
            RigInputs(
                z_set=cmd.value,
                command_age_ticks=max(cmd.age, act.age),
                delta_f_act=d_f,
                a_l=a_l,
                actuator_fault=act_status != LoopStatus.OK,
                estop=self.estop,
            )
        )
        if out.status is not self._last_status:
            self._last_status = out.status
            level = Level.ERROR if out.fault is not RigFault.NONE else Level.WARN
            self.report(
                f"rig_status:{out.status.name}",
                level,
                f"rig {out.status.name} (fault {out.fault.name})",
                fault=int(out.fault),
                status=int(out.status),
            )
        return {
            "rig/feedback": {
                "z_meas": float(out.z_meas),
                "f_meas": float(out.f_meas) if math.isfinite(out.f_meas) else 0.0,
                "f_static": float(out.f_static),
                "status": int(out.status),
                "fault_code": int(out.fault),
            }
        }
