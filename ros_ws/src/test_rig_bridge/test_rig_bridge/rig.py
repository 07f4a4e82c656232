"""Virtual single-axis test rig of the paper's HiL set-up (section 5), pure Python.

Signal path at sample k (``step``), with the inputs the bridge received for sample k-1:

1. the compression set-point enters the position-controlled machine, modelled as a pure delay
   of ``delay_ticks`` samples (paper: 10 ms, "coincides with known results");
2. the safety state machine may override the position (hold, then ramp to 0);
3. the air spring (linear eq. (7), or the thermodynamic model) turns the applied compression and
   the actuator's load-carrying area into the axial force ``F``;
4. optional force-sensor noise (seeded ``numpy.random.Generator``);
5. a 2nd-order Butterworth low pass at 170 Hz, sampled at 1 kHz (bilinear transform with
   pre-warping, ``scipy.signal.butter``), smooths the force as in the paper.

Safety: a set-point beyond the travel limit (clipped), a force beyond the force limit, a stale
or non-finite set-point, an actuator reporting a watchdog, or an emergency stop puts the rig in
its safe state: hold the last applied position for ``hold_ticks``, then ramp to zero compression
at ``ramp_speed_mps``, then stop. The safe state is latched; the first fault is reported.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError, require_positive
from quarter_car_sim.models.actuator import AirSpringGeometry
from quarter_car_sim.models.air_spring import LinearAirSpring, ThermodynamicAirSpring, ThermoParams


class RigStatus(IntEnum):
    RUNNING = 0
    SAFE_HOLD = 1
    SAFE_RAMP = 2
    STOPPED = 3


class RigFault(IntEnum):
    NONE = 0
    TRAVEL_LIMIT = 1
    FORCE_LIMIT = 2
    STALE_COMMAND = 3
    INVALID_COMMAND = 4
    EMERGENCY_STOP = 5
    ACTUATOR_FAULT = 6
    LINK_LOST = 7  # the bridge: the rig controller stopped answering
    FOREIGN_WRITER = 8  # the bridge: a loop input had a second writer


@dataclass(frozen=True)
class RigParams:
    """Parameters of the virtual rig, SI; defaults are the paper's."""

    delay_ticks: int = 10  # position control as a delay (paper: 10 ms)
    filter_cutoff_hz: float = 170.0  # force filter (paper: 2nd-order Butterworth, 170 Hz)
    dt: float = SAMPLE_TIME_S
    spring: str = "linear"  # "linear" (eq. 7) or "thermo" (section 3)
    stiffness_n_per_m: float = LinearAirSpring.stiffness_n_per_m
    static_force_n: float = LinearAirSpring.static_force_n  # F_0 of the linear spring: m_B g
    travel_limit_m: float = AirSpringGeometry.z_max  # Table 1: maximal suspension travel (+-)
    force_limit_n: float = 6_000.0  # |F - F_0| above this trips the rig
    noise_std_n: float = 0.0  # force-sensor noise (white, before the filter)
    noise_seed: int = 1
    hold_ticks: int = 200  # safe state: hold before ramping [samples]
    ramp_speed_mps: float = 0.02  # safe state: speed of the ramp to z = 0
    watchdog_ticks: int = 20  # a set-point older than this is stale

    def __post_init__(self) -> None:
        if self.delay_ticks < 0:
            raise ParameterError(f"delay_ticks must be >= 0, got {self.delay_ticks}")
        require_positive("dt", self.dt)
        require_positive("filter_cutoff_hz", self.filter_cutoff_hz)
        nyq = 0.5 / self.dt
        if self.filter_cutoff_hz >= nyq:
            msg = f"filter_cutoff_hz must be below the Nyquist frequency {nyq} Hz"
            raise ParameterError(msg)
        if self.spring not in ("linear", "thermo"):
            raise ParameterError(f"spring must be 'linear' or 'thermo', got {self.spring!r}")
        require_positive("stiffness_n_per_m", self.stiffness_n_per_m)
        require_positive("static_force_n", self.static_force_n, allow_zero=True)
        require_positive("travel_limit_m", self.travel_limit_m)
        require_positive("force_limit_n", self.force_limit_n)
        require_positive("noise_std_n", self.noise_std_n, allow_zero=True)
        if self.hold_ticks < 0 or self.watchdog_ticks < 1:
            raise ParameterError("hold_ticks must be >= 0 and watchdog_ticks >= 1")
        require_positive("ramp_speed_mps", self.ramp_speed_mps)


class Biquad:
    """A second-order IIR section (direct form II transposed) with a steady-state start."""

    def __init__(
        self, b: NDArray[np.float64], a: NDArray[np.float64], initial_value: float = 0.0
    ) -> None:
        self.b0, self.b1, self.b2 = (float(v) for v in b / a[0])
        _, self.a1, self.a2 = (float(v) for v in a / a[0])
        dc = (self.b0 + self.b1 + self.b2) / (1 + self.a1 + self.a2)
        # states such that a constant input x0 gives the constant output dc * x0
        y0 = dc * initial_value
        self.s2 = self.b2 * initial_value - self.a2 * y0
        self.s1 = self.b1 * initial_value - self.a1 * y0 + self.s2

    def __call__(self, x: float) -> float:
        y = self.b0 * x + self.s1
        self.s1 = self.b1 * x - self.a1 * y + self.s2
        self.s2 = self.b2 * x - self.a2 * y
        return y


def butterworth_coefficients(
    cutoff_hz: float, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(b, a)`` of the rig's 2nd-order Butterworth low pass: ``scipy.signal.butter(2,
    cutoff_hz, fs=1/dt)`` to the last bit, by scipy's own steps (analog prototype, pre-warped
    cut-off, bilinear transform, polynomials from the roots) in numpy, so that the bridge and
    the emulator do not import ``scipy.signal`` (about 1 s of CPU per process at start-up).
    ``tests/test_models.py`` compares it with scipy bit for bit."""
    fs = 1.0 / dt
    wn = float(cutoff_hz) / (fs / 2)
    if not 0.0 < wn < 1.0:
        raise ValueError(f"the cut-off must be in (0, {fs / 2} Hz), got {cutoff_hz!r}")
    # buttap(2): the analog prototype's poles, no zeros, gain 1
    pole = -np.exp(1j * np.pi * np.arange(-1.0, 2.0, 2.0) / 4)
    zero = np.asarray([], dtype=np.float64)
    wo = float(4.0 * np.tan(np.pi * np.float64(wn) / 2.0))  # pre-warped, scipy's fs = 2
    zero, pole, gain = wo * zero, wo * pole, wo**2  # lp2lp_zpk
    fs2 = 4.0  # bilinear_zpk with fs = 2
    z_z = np.concatenate(((fs2 + zero) / (fs2 - zero), -np.ones(2)))
    p_z = (fs2 + pole) / (fs2 - pole)
    k_z = gain * np.real(np.prod(fs2 - zero) / np.prod(fs2 - pole))
    b = np.multiply(np.atleast_1d(np.float64(k_z)), _poly(z_z))
    a = _poly(p_z)
    return np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64)


def _poly(roots: NDArray[Any]) -> NDArray[Any]:
    """The polynomial with these roots, highest power first (``numpy.poly``'s steps, as
    scipy.signal's ``zpk2tf`` takes them); real when the roots come in conjugate pairs."""
    a = np.ones((1,), dtype=roots.dtype)
    one = np.ones_like(roots[0])
    for r in roots:
        a = np.convolve(a, np.stack((one, -r)), mode="full")
    if np.iscomplexobj(a):
        rc = np.asarray(roots, dtype=np.complex128)
        if np.all(np.sort(np.imag(rc)) == np.sort(np.imag(np.conj(rc)))):
            a = np.real(a).copy()
    return a


class DelayLine:
    """``out_k = in_{k - n}``; initialized with ``initial`` for the first ``n`` samples."""

    def __init__(self, n: int, initial: float = 0.0) -> None:
        self._buf: deque[float] = deque([initial] * n, maxlen=n) if n > 0 else deque()
        self._n = n

    def __call__(self, x: float) -> float:
        if self._n == 0:
            return x
        out = self._buf[0]
        self._buf.append(x)
        return out


class RigInputs(NamedTuple):
    """What the rig received for sample k-1 (the newest it has); a named tuple (made once per
    sample in the 1 ms path)."""

    z_set: float  # compression set-point [m]
    command_age_ticks: int  # k-1 minus the tick of that set-point (0 when fresh)
    delta_f_act: float  # actuating force [N] (linear spring)
    a_l: float  # load-carrying area [m^2] (thermodynamic spring)
    actuator_fault: bool  # the actuator reported a watchdog / invalid input
    estop: bool  # emergency stop requested


class RigOutput(NamedTuple):
    z_meas: float
    f_meas: float
    f_static: float
    status: RigStatus
    fault: RigFault


class TestRig:
    """The rig's sample-by-sample behaviour; see the module docstring."""

    __test__ = False  # not a pytest class

    def __init__(self, params: RigParams | None = None, thermo: ThermoParams | None = None) -> None:
        self.params = p = params or RigParams()
        self._spring: LinearAirSpring | ThermodynamicAirSpring
        if p.spring == "linear":
            self._spring = LinearAirSpring(p.stiffness_n_per_m, p.static_force_n)
            self.f_static = p.static_force_n
        else:
            tp = thermo or ThermoParams(stiffness_n_per_m=p.stiffness_n_per_m)
            self._spring = ThermodynamicAirSpring(tp, p.dt)
            self.f_static = tp.geometry.static_force_n
        b, a = butterworth_coefficients(p.filter_cutoff_hz, p.dt)
        self._filter = Biquad(b, a, initial_value=self.f_static)
        self._linear = isinstance(self._spring, LinearAirSpring)
        #: the spring's force of (z, dF_Act) (linear) or (z, A_L) (thermodynamic)
        self._force = self._spring.force
        self._delay = DelayLine(p.delay_ticks)
        self._rng = np.random.default_rng(p.noise_seed)
        self.status = RigStatus.RUNNING
        self.fault = RigFault.NONE
        self._z_applied = 0.0
        self._hold_left = 0

    def trip(self, fault: RigFault) -> None:
        """Enter the safe state (latched); the first fault is kept."""
        if self.status is RigStatus.RUNNING:
            self.status = RigStatus.SAFE_HOLD
            self.fault = fault
            self._hold_left = self.params.hold_ticks

    def step(self, inp: RigInputs) -> RigOutput:
        p = self.params
        z = self._move(self._delay(self._checked_command(inp)))
        # The actuator belongs to the air spring, not to the rig: its force acts in every state.
        force = self._force(z, inp.delta_f_act if self._linear else inp.a_l)
        if p.noise_std_n > 0.0:
            force += p.noise_std_n * float(self._rng.standard_normal())
        f_meas = self._filter(force)
        if abs(f_meas - self.f_static) > p.force_limit_n:
            self.trip(RigFault.FORCE_LIMIT)
        return RigOutput(
            z_meas=z, f_meas=f_meas, f_static=self.f_static, status=self.status, fault=self.fault
        )

    def _checked_command(self, inp: RigInputs) -> float:
        """The set-point for the machine, clipped to the travel limit; trips on every fault."""
        p = self.params
        if inp.estop:
            self.trip(RigFault.EMERGENCY_STOP)
        if not (
            math.isfinite(inp.z_set) and math.isfinite(inp.delta_f_act) and math.isfinite(inp.a_l)
        ):
            self.trip(RigFault.INVALID_COMMAND)
            z_cmd = self._z_applied
        else:
            z_cmd = inp.z_set
        if inp.command_age_ticks > p.watchdog_ticks:
            self.trip(RigFault.STALE_COMMAND)
        if inp.actuator_fault:
            self.trip(RigFault.ACTUATOR_FAULT)
        if abs(z_cmd) > p.travel_limit_m:
            self.trip(RigFault.TRAVEL_LIMIT)
            z_cmd = math.copysign(p.travel_limit_m, z_cmd)
        return z_cmd

    def _move(self, z_machine: float) -> float:
        """The applied compression: the machine's position, or the safe state's hold and ramp."""
        p = self.params
        if self.status is RigStatus.RUNNING:
            self._z_applied = z_machine
        elif self.status is RigStatus.SAFE_HOLD:
            if self._hold_left <= 0:
                self.status = RigStatus.SAFE_RAMP
            self._hold_left -= 1
        if self.status is RigStatus.SAFE_RAMP:
            step = p.ramp_speed_mps * p.dt
            if abs(self._z_applied) <= step:
                self._z_applied = 0.0
                self.status = RigStatus.STOPPED
            else:
                self._z_applied -= math.copysign(step, self._z_applied)
        return self._z_applied
