"""Controllers of the active air spring (paper section 4), pure Python.

At sample k the controller uses the measurements of sample k-1 (one sample of computation
delay, as every hop of the node graph) and returns the actuator force demand ``u_Act`` [N]::

    u_k = sat( sum_i K_i m_i,k-1  +  k_I I_k  +  y_ss,k )

* ``m`` are the measured variables :data:`MEASUREMENTS` (quarter-car state and road preview);
  static output feedback covers passive (no gains), skyhook ``u = k_zB dz_B`` and the preview
  law of eq. (12) ``u = k_dzB dz_B + k_z z + k_zR z_R + k_dzR dz_R + k_ddzR ddz_R``;
* ``I_k = I_{k-1} + dt z_{k-1}`` is the weak integral action on the compression the paper
  mentions (``k_I`` in N/(m s));
* ``y_ss`` is the output of an optional discrete state-space controller (an H2 design),
  ``xc_{k} = Ac xc_{k-1} + Bc m_{k-1}``, ``y_ss,k = Cc xc_k + Dc m_{k-1}``.

Saturation at ``+-u_max`` with anti-windup by conditional integration: while the output is
saturated, the integrator and the state-space controller's state are not advanced in the
direction that would deepen the saturation (both are frozen for that sample).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from operator import attrgetter
from time import thread_time
from typing import Any, NamedTuple

import numpy as np

from hil_runtime.loopcore import (
    Fields,
    InputSpec,
    Level,
    LoopCore,
    LoopStatus,
    all_finite,
    guard_status,
)
from hil_runtime.ticks import Selected
from hil_runtime.vocabulary import ControllerKind as ControllerKind  # (re-exported)
from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError, require_positive
from quarter_car_sim.models.actuator import TABLE1_FORCE_RANGE_N
from quarter_car_sim.models.linear import AffineMap

from .plugin import PREFIX, Measurements, PluginSpec, retune_plugin

#: Measured variables available to a controller, in this order (m, m/s, m/s^2).
MEASUREMENTS: tuple[str, ...] = ("z_b", "dz_b", "z_w", "dz_w", "z", "dz", "z_r", "dz_r", "ddz_r")

#: The paper's HiL gains (section 4, "filled square" of Fig. 8).
PAPER_SKYHOOK_GAIN_NS_PER_M = -1_750.0
PAPER_PREVIEW_GAINS: dict[str, float] = {
    "dz_b": -1_750.0,
    "z": 0.0,
    "z_r": -3_860.0,
    "dz_r": -1_016.0,
    "ddz_r": -18.29,
}


@dataclass(frozen=True)
class StateSpaceController:
    """Discrete controller ``(Ac, Bc, Cc, Dc)`` on the measurements named in ``inputs``."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    inputs: tuple[str, ...]
    dt: float = SAMPLE_TIME_S

    def __post_init__(self) -> None:
        a, b, c, d = (
            np.atleast_2d(np.asarray(m, dtype=float)) for m in (self.a, self.b, self.c, self.d)
        )
        n, m = a.shape[0], len(self.inputs)
        if a.shape != (n, n) or b.shape != (n, m) or c.shape != (1, n) or d.shape != (1, m):
            msg = (
                f"state-space controller shapes A{a.shape} B{b.shape} C{c.shape} D{d.shape} "
                f"do not fit {n} states and {m} inputs {self.inputs}"
            )
            raise ParameterError(msg)
        unknown = set(self.inputs) - set(MEASUREMENTS)
        if unknown:
            raise ParameterError(f"unknown controller inputs {sorted(unknown)}")
        if not all(np.all(np.isfinite(x)) for x in (a, b, c, d)):
            raise ParameterError("state-space controller matrices must be finite")
        rho = max(abs(np.linalg.eigvals(a))) if n else 0.0
        if rho >= 1.0:
            msg = f"state-space controller is unstable (spectral radius {rho:.6g} >= 1)"
            raise ParameterError(msg)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "d", d)


@dataclass(frozen=True)
class ControllerParams:
    """A controller configuration; see the module docstring for the law."""

    gains: dict[str, float] = field(default_factory=dict)  # static gains on MEASUREMENTS
    k_i: float = 0.0  # integral gain on the compression [N/(m s)]
    u_max: float = TABLE1_FORCE_RANGE_N  # output limit [N] (Table 1 force range)
    state_space: StateSpaceController | None = None
    #: the actuator test's force demand (controller: excitation), a function of the sample
    excitation: Any = None
    dt: float = SAMPLE_TIME_S
    #: a lab's own law (controller: plugin): its spec, built into a plugin per run
    plugin: PluginSpec | None = None

    def __post_init__(self) -> None:
        unknown = set(self.gains) - set(MEASUREMENTS)
        if unknown:
            msg = f"unknown measurement(s) {sorted(unknown)}; choose from {MEASUREMENTS}"
            raise ParameterError(msg)
        for name, g in self.gains.items():
            if not math.isfinite(g):
                raise ParameterError(f"gain {name} must be finite, got {g}")
        if not math.isfinite(self.k_i):
            raise ParameterError("k_i must be finite")
        require_positive("u_max", self.u_max)
        require_positive("dt", self.dt)

    @classmethod
    def of_kind(
        cls,
        kind: ControllerKind | str,
        gains: Mapping[str, float] | None = None,
        **overrides: Any,
    ) -> ControllerParams:
        """The paper's passive, skyhook or preview configuration (with overrides)."""
        kind = ControllerKind(kind)
        law: dict[str, float] = {}
        if kind is ControllerKind.SKYHOOK:
            law = {"dz_b": PAPER_SKYHOOK_GAIN_NS_PER_M}
        elif kind is ControllerKind.PREVIEW:
            law = dict(PAPER_PREVIEW_GAINS)
        return cls(gains={**law, **(gains or {})}, **overrides)

    def gain_vector(self) -> np.ndarray:
        return np.array([self.gains.get(n, 0.0) for n in MEASUREMENTS])


class ControllerOutput(NamedTuple):
    u_act: float
    u_unsat: float
    saturated: bool


class Controller:
    """Stateful controller; :meth:`step` takes the measurements of sample k-1.

    In plain floats (no numpy per sample): the static law is the sum over the non-zero gains,
    in the order of :data:`MEASUREMENTS`; a state-space controller steps through
    :class:`~quarter_car_sim.models.linear.AffineMap` (states, then its inputs)."""

    def __init__(self, params: ControllerParams) -> None:
        self._iz = MEASUREMENTS.index("z")
        self.integral = 0.0  # I = int z dt [m s]
        self.params = params  # the setter below derives the gains
        ss = params.state_space
        self._ss_idx = [MEASUREMENTS.index(n) for n in ss.inputs] if ss else []
        self._ss_map = AffineMap(ss.a, ss.b, ss.c, ss.d) if ss else None
        self.xc: tuple[float, ...] = self._ss_map.zero_state() if self._ss_map else ()

    @property
    def params(self) -> ControllerParams:
        return self._params

    @params.setter
    def params(self, params: ControllerParams) -> None:
        """New parameters (a retune): the gains' (index, value) pairs taken again."""
        self._params = params
        k = params.gain_vector().tolist()
        self._gains = tuple((i, g) for i, g in enumerate(k) if g != 0.0)

    def step(self, m_prev: Sequence[float]) -> ControllerOutput:
        """``m_prev``: :data:`MEASUREMENTS` of sample k-1 (9 floats)."""
        p = self._params
        integral = self.integral + p.dt * m_prev[self._iz]
        u = 0.0
        for i, g in self._gains:
            u += g * m_prev[i]
        u += p.k_i * integral
        ss = self._ss_map
        xc = self.xc
        if ss is not None:
            mi = [m_prev[i] for i in self._ss_idx]
            xc = ss.step(*self.xc, *mi)
            u += ss.output(*xc, *mi)[0]
        sat = abs(u) > p.u_max
        u_out = max(-p.u_max, min(p.u_max, u))
        if not sat:
            self.integral = integral
            self.xc = xc
        return ControllerOutput(u_out, u, sat)


#: The controller's inputs: the fields of quarter_car/state and road/preview it measures, in
#: the order of :data:`MEASUREMENTS`.
STATE_MEASUREMENTS: tuple[str, ...] = MEASUREMENTS[:6]
ROAD_MEASUREMENTS: tuple[str, ...] = MEASUREMENTS[6:]


class ControllerLoop(LoopCore):
    """The controller node's per-sample logic: the law behind a watchdog and an input check.

    An input older than ``watchdog_ticks`` samples (status WATCHDOG) or a non-finite
    measurement (INVALID_INPUT) gives u_Act = 0, and the law is not stepped for that sample.

    One path for every law (issue 36): ``step(k, m)`` gives u before the limit (a built-in
    law through :class:`Controller`, a plugin through its own ``step``), and the loop applies
    ``u_max`` and the saturation flag. A step that raises or returns NaN/inf latches a fault:
    u_Act = 0 with status INVALID_INPUT from then on, one event ``controller_fault`` naming
    the law, the sample and the message (the recorder fails the run with it, safe stop), the
    traceback kept in :attr:`fault_traceback` for the node's log.
    """

    def __init__(self, params: ControllerParams, watchdog_ticks: int = 20) -> None:
        super().__init__()
        self.law = Controller(params)
        self.watchdog_ticks = watchdog_ticks
        self.inputs = (
            InputSpec(
                "quarter_car/state",
                (0.0,) * len(STATE_MEASUREMENTS),
                attrgetter(*STATE_MEASUREMENTS),
            ),
            InputSpec(
                "road/preview",
                (0.0,) * len(ROAD_MEASUREMENTS),
                attrgetter(*ROAD_MEASUREMENTS),
            ),
        )
        spec = params.plugin
        self.plugin: Any = None
        self._given: dict[str, Any] = {}
        self.step: Any = self._builtin_step
        self.law_name = "the built-in law"
        if spec is not None:
            self.plugin, self._given = spec.make()
            self.step = self.plugin.step
            self.law_name = f"controller plugin {spec.name}"
        #: the first failure of the law: (sample, message), then u_Act = 0
        self.fault: tuple[int, str] | None = None
        self.fault_traceback = ""
        #: real time, a plugin: the CPU time its step may take [s] (the period; None: not
        #: timed, as in lockstep and the offline reference). CPU time, not wall time: a step
        #: preempted by the machine is the machine's lateness, which the verdict counts
        self.step_budget_s: float | None = None

    def _builtin_step(self, _k: int, m: Sequence[float]) -> float:
        return self.law.step(m).u_unsat

    def retune(self, name: str, value: Any) -> None:
        """A gain ``k_<measurement>``, ``k_i`` or ``u_max`` changes from the next sample on
        (the integral and the state-space state are kept: no bump); a plugin's ``params.NAME``
        goes to the plugin."""
        p = self.law.params
        if name == "u_max":
            new = replace(p, u_max=float(value))
        elif name == "k_i":
            new = replace(p, k_i=float(value))
        elif name.startswith("k_") and name[2:] in MEASUREMENTS:
            new = replace(p, gains={**p.gains, name[2:]: float(value)})
        elif name.startswith(PREFIX) and self.plugin is not None:
            retune_plugin(self.plugin, self._given, name, value)
            return
        else:
            super().retune(name, value)
            return
        self.law.params = new

    def _law(self, k: int, m: tuple[float, ...]) -> tuple[float, float, bool]:
        """u_Act, u before the limit, saturated: the law's step, limited."""
        budget = self.step_budget_s
        t0 = thread_time() if budget is not None else 0.0
        try:
            u = float(self.step(k, Measurements._make(m)))
        except Exception as exc:  # the law's own failure: named, the run fails cleanly
            import traceback

            self.fault_traceback = traceback.format_exc()
            return self._fail(k, f"{type(exc).__name__}: {exc}")
        if not math.isfinite(u):
            return self._fail(k, f"returned {u} (not a finite force)")
        if budget is not None and thread_time() - t0 > budget:
            took = (thread_time() - t0) * 1e3
            return self._fail(
                k, f"its step took {took:.1f} ms of CPU, longer than the {budget * 1e3:g} ms period"
            )
        u_max = self.law.params.u_max
        return max(-u_max, min(u_max, u)), u, abs(u) > u_max

    def _fail(self, k: int, message: str) -> tuple[float, float, bool]:
        self.fault = (k, message)
        self.report(
            "controller_fault",
            Level.ERROR,
            f"{self.law_name} failed at sample {k}: {message}",
            sample=k,
        )
        return 0.0, 0.0, False

    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        st, rd = inputs["quarter_car/state"], inputs["road/preview"]
        m = st.value + rd.value
        age = max(st.age, rd.age)
        status = guard_status(age, self.watchdog_ticks, all_finite(m))
        u_act, u_unsat, saturated = 0.0, 0.0, False
        if status is LoopStatus.WATCHDOG:
            self.report(
                "watchdog",
                Level.ERROR,
                f"controller input {age} samples old (limit {self.watchdog_ticks}): u_Act = 0",
                age=age,
            )
        elif status is LoopStatus.INVALID_INPUT:
            self.report("invalid_input", Level.ERROR, "non-finite controller input: u_Act = 0")
        elif self.law.params.excitation is not None:
            u_unsat = float(self.law.params.excitation.value(k))
            u_max = self.law.params.u_max
            saturated = abs(u_unsat) > u_max
            u_act = max(-u_max, min(u_max, u_unsat))
        elif self.fault is None:
            u_act, u_unsat, saturated = self._law(k, m)
        if self.fault is not None:
            status = LoopStatus.INVALID_INPUT
        return {
            "actuator/command": {
                "u_act": float(u_act),
                "u_unsat": float(u_unsat),
                "saturated": bool(saturated),
                "status": int(status),
            }
        }
