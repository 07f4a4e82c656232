"""The bridge node's parameters, written down once (pure; see hil_runtime.params)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from hil_runtime.params import Param, ParamTable, Value, param_of
from hil_runtime.vocabulary import RigBackend, values
from quarter_car_sim.models.air_spring import ThermoParams

from .rig import RigParams

#: The virtual rig's thermodynamic air spring: ThermoParams with the bellows friction of the
#: rig's strut (a friction element of 5 000 N/m with 20 N Coulomb friction), which the model's
#: own defaults leave out.
VIRTUAL_RIG_THERMO = ThermoParams(k_fric_n_per_m=5000.0, f_fric_n=20.0)

RIG_BACKENDS = values(RigBackend)

_RIG_FIELDS = (
    "delay_ticks",
    "filter_cutoff_hz",
    "spring",
    "stiffness_n_per_m",
    "static_force_n",
    "travel_limit_m",
    "force_limit_n",
    "noise_std_n",
    "noise_seed",
    "hold_ticks",
    "ramp_speed_mps",
)

BRIDGE = ParamTable(
    "bridge",
    (
        param_of(
            RigParams,
            "delay_ticks",
            "position control modelled as a delay",
            "samples",
            lo=0,
            hi=1000,
        ),
        param_of(
            RigParams,
            "filter_cutoff_hz",
            "Butterworth force filter cut-off",
            "Hz",
            lo=1.0,
            hi=499.0,
        ),
        param_of(RigParams, "spring", "air spring model", choices=("linear", "thermo")),
        param_of(RigParams, "stiffness_n_per_m", "air spring stiffness c", "N/m", lo=1.0, hi=1e7),
        param_of(
            RigParams, "static_force_n", "static force F_0 (linear spring)", "N", lo=0.0, hi=1e6
        ),
        param_of(RigParams, "travel_limit_m", "travel limit (+-)", "m", lo=1e-3, hi=1.0),
        param_of(RigParams, "force_limit_n", "limit of |F - F_0|", "N", lo=1.0, hi=1e6),
        param_of(RigParams, "noise_std_n", "force sensor noise (std)", "N", lo=0.0, hi=1e4),
        param_of(RigParams, "noise_seed", "seed of the sensor noise", "", lo=0, hi=2**31 - 1),
        param_of(
            RigParams, "hold_ticks", "safe state: hold before the ramp", "samples", lo=0, hi=10**7
        ),
        param_of(
            RigParams, "ramp_speed_mps", "safe state: ramp speed to z = 0", "m/s", lo=1e-4, hi=1.0
        ),
        Param(
            "thermo_tau_s",
            float,
            VIRTUAL_RIG_THERMO.tau_th_s,
            "thermal time constant (thermo)",
            "s",
            1e-3,
            1e9,
        ),
        Param(
            "thermo_k_fric_n_per_m",
            float,
            VIRTUAL_RIG_THERMO.k_fric_n_per_m,
            "bellows friction element stiffness (thermo)",
            "N/m",
            0.0,
            1e7,
        ),
        Param(
            "thermo_f_fric_n",
            float,
            VIRTUAL_RIG_THERMO.f_fric_n,
            "bellows Coulomb friction (thermo)",
            "N",
            0.0,
            1e4,
        ),
        Param(
            "rig_backend",
            str,
            RigBackend.VIRTUAL.value,
            "virtual: the rig above, in this process; udp: "
            "a rig controller over the rig link (docs/rig_link.md)",
            choices=RIG_BACKENDS,
        ),
        Param("rig_address", str, "127.0.0.1", "udp: the rig controller's address"),
        Param(
            "rig_port",
            int,
            0,
            "udp: the rig controller's UDP port (0: the orchestrator "
            "starts the rig emulator and sets it)",
            "",
            0,
            65535,
        ),
        Param("rig_key_file", str, "", "udp: the pre-shared key file (mode 0600)"),
        Param(
            "rig_reply_timeout_ms",
            float,
            50.0,
            "udp, lockstep: wait for the feedback of a "
            "sample this long before the command is sent again",
            "ms",
            1.0,
            10_000.0,
        ),
        Param(
            "rig_retries",
            int,
            20,
            "udp, lockstep: sends of a command after the first before the link counts as lost",
            "",
            0,
            1000,
        ),
        Param(
            "rig_link_timeout_ms",
            float,
            500.0,
            "udp, real time: no feedback newer than this "
            "counts as a lost link (the rig's own command timeout is the machine's guard; this "
            "VM's host stalls reach about 100 ms, bench/RESULTS.md)",
            "ms",
            10.0,
            60_000.0,
        ),
        Param(
            "rig_latency_ticks",
            int,
            1,
            "udp: the rig link's latency budget: the bridge's feedback of sample k is the rig's "
            "answer to the command of sample k - this. In real time the rig answers at its next "
            "step, so at least 1; lockstep, the offline reference and the linear model carry "
            "the same delay, so all of them compute the same loop (docs/rig_link.md, Timing)",
            "samples",
            1,
            50,
        ),
        Param(
            "rig_phase_target_us",
            float,
            600.0,
            "udp, real time: the median round trip the phase lock holds: the bridge's send "
            "moves so that the rig's feedback comes this long after its command. Larger puts the "
            "rig's step later after the send: more room for a late send (a command after the "
            "rig's step is a late sample), less for a late rig step or answer (bench/phase.json; "
            "docs/rig_link.md, Timing)",
            "us",
            100.0,
            900.0,
        ),
        Param(
            "rig_phase_tolerance_us",
            float,
            100.0,
            "udp, real time: how far the median round trip may be from rig_phase_target_us "
            "before the send time moves",
            "us",
            20.0,
            450.0,
        ),
    ),
)

#: Parameters of the rig link, not of the rig's physics (a rig controller gets the others).
LINK_PARAMS = (
    "rig_link_timeout_ms",
    "rig_backend",
    "rig_address",
    "rig_port",
    "rig_key_file",
    "rig_reply_timeout_ms",
    "rig_retries",
    "rig_latency_ticks",
    "rig_phase_target_us",
    "rig_phase_tolerance_us",
)


@dataclass(frozen=True)
class RigConfig:
    rig: RigParams
    thermo: ThermoParams
    #: the rig link's latency budget [samples] (rig_latency_ticks; 0 for the virtual rig)
    latency_ticks: int = 0


def rig_config(v: Mapping[str, Value], watchdog_ticks: int) -> RigConfig:
    """The virtual rig of the bridge's parameters ``v`` (``watchdog_ticks``: the loop's)."""
    rig = RigParams(**{n: v[n] for n in _RIG_FIELDS}, watchdog_ticks=watchdog_ticks)  # type: ignore[arg-type]
    thermo = ThermoParams(
        geometry=VIRTUAL_RIG_THERMO.geometry,
        stiffness_n_per_m=rig.stiffness_n_per_m,
        tau_th_s=float(v["thermo_tau_s"]),
        k_fric_n_per_m=float(v["thermo_k_fric_n_per_m"]),
        f_fric_n=float(v["thermo_f_fric_n"]),
    )
    latency = int(v.get("rig_latency_ticks", 1)) if v.get("rig_backend") == RigBackend.UDP else 0
    return RigConfig(rig, thermo, latency)
