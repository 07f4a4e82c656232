"""bridge: the test rig. Takes the compression set-point, returns the measured axial force.

Here the rig is virtual (:mod:`test_rig_bridge.rig`); a bridge to a real machine would keep
this node's topics and replace the TestRig core by the machine's I/O.
"""

from __future__ import annotations

import math

from airspring_msgs.msg import ActuatorState, RigCommand, RigFeedback
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Bool

from quarter_car_sim.graph_node import GraphNode, run_node
from quarter_car_sim.models.air_spring import ThermoParams

from .rig import RigFault, RigInputs, RigParams, RigStatus, TestRig


class BridgeNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("bridge")
        d = RigParams()
        params = RigParams(
            delay_ticks=self.declare_int(
                "delay_ticks",
                d.delay_ticks,
                "position control modelled as a delay",
                "samples",
                0,
                1000,
            ),
            filter_cutoff_hz=self.declare_float(
                "filter_cutoff_hz",
                d.filter_cutoff_hz,
                "Butterworth force filter cut-off",
                "Hz",
                1.0,
                499.0,
            ),
            spring=self.declare_str(
                "spring", d.spring, "air spring model", choices=("linear", "thermo")
            ),
            stiffness_n_per_m=self.declare_float(
                "stiffness_n_per_m", d.stiffness_n_per_m, "air spring stiffness c", "N/m", 1.0, 1e7
            ),
            static_force_n=self.declare_float(
                "static_force_n",
                d.static_force_n,
                "static force F_0 (linear spring)",
                "N",
                0.0,
                1e6,
            ),
            travel_limit_m=self.declare_float(
                "travel_limit_m", d.travel_limit_m, "travel limit (+-)", "m", 1e-3, 1.0
            ),
            force_limit_n=self.declare_float(
                "force_limit_n", d.force_limit_n, "limit of |F - F_0|", "N", 1.0, 1e6
            ),
            noise_std_n=self.declare_float(
                "noise_std_n", d.noise_std_n, "force sensor noise (std)", "N", 0.0, 1e4
            ),
            noise_seed=self.declare_int(
                "noise_seed", d.noise_seed, "seed of the sensor noise", "", 0, 2**31 - 1
            ),
            hold_ticks=self.declare_int(
                "hold_ticks", d.hold_ticks, "safe state: hold before the ramp", "samples", 0, 10**7
            ),
            ramp_speed_mps=self.declare_float(
                "ramp_speed_mps",
                d.ramp_speed_mps,
                "safe state: ramp speed to z = 0",
                "m/s",
                1e-4,
                1.0,
            ),
            watchdog_ticks=self.watchdog_ticks,
        )
        t = ThermoParams()
        thermo = ThermoParams(
            stiffness_n_per_m=params.stiffness_n_per_m,
            tau_th_s=self.declare_float(
                "thermo_tau_s", t.tau_th_s, "thermal time constant (thermo)", "s", 1e-3, 1e9
            ),
            k_fric_n_per_m=self.declare_float(
                "thermo_k_fric_n_per_m",
                5000.0,
                "bellows friction element stiffness (thermo)",
                "N/m",
                0.0,
                1e7,
            ),
            f_fric_n=self.declare_float(
                "thermo_f_fric_n", 20.0, "bellows Coulomb friction (thermo)", "N", 0.0, 1e4
            ),
        )
        self.rig = TestRig(params, thermo)
        self.estop = False
        self.cmd = self.add_input(RigCommand, "rig/command", 0.0, lambda m: (m.tick, m.z_set))
        self.act = self.add_input(
            ActuatorState,
            "actuator/state",
            (0.0, self.rig_a_l0(thermo), ActuatorState.STATUS_OK),
            lambda m: (m.tick, (m.delta_f_act, m.a_l, m.status)),
        )
        self.add_aux_subscription(Bool, "rig/estop", self._on_estop)
        self.pub = self.create_loop_publisher(RigFeedback, "rig/feedback")
        self._last_status = RigStatus.RUNNING

    @staticmethod
    def rig_a_l0(thermo: ThermoParams) -> float:
        return thermo.geometry.a_l0

    def _on_estop(self, msg: Bool) -> None:
        if msg.data:
            self.estop = True

    def compute(self, k: int) -> None:
        cmd = self.cmd.select(k - 1)
        act = self.act.select(k - 1)
        d_f, a_l, act_status = act.value
        out = self.rig.step(
            RigInputs(
                z_set=cmd.value,
                command_age_ticks=max(cmd.age, act.age),
                delta_f_act=d_f,
                a_l=a_l,
                actuator_fault=act_status != ActuatorState.STATUS_OK,
                estop=self.estop,
            )
        )
        if out.status is not self._last_status:
            self._last_status = out.status
            level = (
                DiagnosticStatus.ERROR if out.fault is not RigFault.NONE else DiagnosticStatus.WARN
            )
            self.event(
                f"rig_status:{out.status.name}",
                level,
                f"rig {out.status.name} (fault {out.fault.name})",
                k,
                fault=int(out.fault),
                status=int(out.status),
            )
        self.pub.publish(
            k,
            z_meas=float(out.z_meas),
            f_meas=float(out.f_meas) if math.isfinite(out.f_meas) else 0.0,
            f_static=float(out.f_static),
            status=int(out.status),
            fault_code=int(out.fault),
        )


def main(args: list[str] | None = None) -> int:
    return run_node(BridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
