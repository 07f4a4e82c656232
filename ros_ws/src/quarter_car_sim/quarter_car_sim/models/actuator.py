"""Hydraulic actuator of the active air spring (paper Fig. 5, eqs. (5)-(8), Table 1).

Chain of Fig. 5: force demand ``u_Act`` [N] -> hydraulics ``G_Act(s)`` (eq. 8) -> position of the
coupling element ``y_Act`` -> rolling piston radii (factor ``K_S``) -> load-carrying area
(eqs. 5, 6; factor ``K_AS``) -> actuating force ``dF_Act = (p_0 - p_a) dA_L`` (eq. 7).

``G_Act`` was identified from ``u_Act`` to the actuating force, so it is implemented as
``y_Act = (G_Act u_Act) / K_F`` with ``K_F = d dF_Act / d y_Act`` at ``y_Act = 0``. The chain
back to force is by default the paper's "simple linear factors" ``K_S``, ``K_AS``
(``dF_Act = K_F y_Act`` exactly); optionally eqs. (5), (6) exactly, which add a small quadratic
term in ``y_Act``.

Assumption (the paper gives no stroke of the coupling element): ``y_Act`` is measured as the
change of the upper piston radius, ``r_p1 = r_p1,0 + y_Act`` (``K_S1 = 1``), and the lower
piston moves the opposite way in the ratio of Table 1, ``r_p2 = r_p2,0 - (dr_p2 / dr_p1) y_Act``;
the stroke is therefore ``|y_Act| <= dr_p1``, where the actuator saturates.

Eq. (5) with the radii of Table 1 gives areas ``A_L1``, ``A_L2``, ``A_L`` and a force ``F_0``
close to the table's, but a wider stroke range of ``A_L`` and ``dF_Act`` than the table's
``+-910 mm^2`` and ``+-1 180 N`` (eq. (5) is an approximation; the table's ``A_L2`` range of
``-+340 mm^2`` is smaller than eq. (5)'s). The force range used for the paper's constraint
``sigma_u <= F_max / 3`` is the table's, :data:`TABLE1_FORCE_RANGE_N`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from . import SAMPLE_TIME_S, ParameterError, require_positive, zoh

#: eq. (8): numerator and denominator of G_Act(s), descending powers of s.
G_ACT_NUM: tuple[float, ...] = (6_097.0, 5.226e5)
G_ACT_DEN: tuple[float, ...] = (1.0, 209.1, 2.391e4, 5.272e5)

#: Table 1: the actuator's force range [N] (F(z=0) = 2 850 +- 1 180 N).
TABLE1_FORCE_RANGE_N = 1_180.0


@dataclass(frozen=True)
class AirSpringGeometry:
    """Geometry and operating point of the double-bellows active air spring (Table 1), SI."""

    p0_abs: float = 14.0e5  # static pressure at z = 0, absolute [Pa]
    p_amb: float = 1.01325e5  # ambient pressure [Pa]
    r_o1: float = 0.070  # outer guide radius, upper bellows [m]
    r_p1_0: float = 0.0525  # upper rolling piston radius at y_Act = 0 [m]
    dr_p1: float = 0.003  # upper piston radius range (+-) [m]
    r_l2: float = 0.0635  # outer radius, lower bellows [m]
    r_p2_0: float = 0.047  # lower rolling piston radius at y_Act = 0 [m]
    dr_p2: float = 0.0025  # lower piston radius range (-+) [m]
    v0: float = 2.8e-3  # air spring volume at z = 0 [m^3]
    z_max: float = 0.070  # maximal suspension travel (+-) [m]

    def __post_init__(self) -> None:
        for name in (
            "p0_abs",
            "p_amb",
            "r_o1",
            "r_p1_0",
            "dr_p1",
            "r_l2",
            "r_p2_0",
            "dr_p2",
            "v0",
            "z_max",
        ):
            require_positive(name, getattr(self, name))
        if self.p0_abs <= self.p_amb:
            msg = f"p0_abs ({self.p0_abs} Pa) must exceed p_amb ({self.p_amb} Pa)"
            raise ParameterError(msg)
        if self.area_total(0.0) <= 0.0:
            msg = "upper bellows area must exceed lower bellows area (A_L = A_L1 - A_L2 > 0)"
            raise ParameterError(msg)

    @property
    def y_max(self) -> float:
        """Stroke of the coupling element (+-) [m]; see the module's assumption."""
        return self.dr_p1

    @property
    def p0_gauge(self) -> float:
        """Static gauge pressure p_0 - p_a [Pa]."""
        return self.p0_abs - self.p_amb

    def radii(self, y_act: float) -> tuple[float, float]:
        """Rolling piston radii ``(r_p1, r_p2)`` [m] at coupling-element position ``y_act``."""
        return self.r_p1_0 + y_act, self.r_p2_0 - (self.dr_p2 / self.dr_p1) * y_act

    @staticmethod
    def area(r_p: float, r_o: float) -> float:
        """Eq. (5): load-carrying area ``A_L = pi/4 (r_p + r_o)^2`` [m^2]."""
        return 0.25 * math.pi * (r_p + r_o) ** 2

    def area_total(self, y_act: float) -> float:
        """Eq. (6): ``A_L = A_L1 - A_L2`` [m^2] at ``y_act``."""
        r1, r2 = self.radii(y_act)
        return self.area(r1, self.r_o1) - self.area(r2, self.r_l2)

    @property
    def a_l0(self) -> float:
        """Load-carrying area at the operating point [m^2]."""
        return self.area_total(0.0)

    @property
    def static_force_n(self) -> float:
        """Eq. (1) at z = 0: ``F_0 = (p_0 - p_a) A_L0`` [N]."""
        return self.p0_gauge * self.a_l0

    def delta_force(self, y_act: float) -> float:
        """Eq. (7): actuating force ``dF_Act = (p_0 - p_a)(A_L(y) - A_L0)`` [N]."""
        return self.p0_gauge * (self.area_total(y_act) - self.a_l0)

    @property
    def force_gain_n_per_m(self) -> float:
        """``K_F = d dF_Act / d y_Act`` at 0 [N/m] (the product K_S K_AS (p_0 - p_a))."""
        k = self.dr_p2 / self.dr_p1
        return (
            self.p0_gauge
            * 0.5
            * math.pi
            * ((self.r_p1_0 + self.r_o1) + k * (self.r_p2_0 + self.r_l2))
        )


class ActuatorOutput(NamedTuple):
    """Actuator state at one sample (a named tuple: made once per sample in the 1 ms path)."""

    delta_f_act: float  # [N]
    y_act: float  # [m]
    r_p1: float  # [m]
    r_p2: float  # [m]
    a_l: float  # [m^2]
    saturated: bool


def tf2ss(
    num: tuple[float, ...], den: tuple[float, ...]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B, C)`` of the strictly proper ``num(s) / den(s)`` in controller canonical form,
    the realization (and the arithmetic) of ``scipy.signal.tf2ss``; here so that a node does
    not import ``scipy.signal`` (about 1 s of CPU per process at start-up)."""
    d = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=np.float64)), "f")
    n = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=np.float64)), "f")
    if d.size < 2 or n.size >= d.size:
        raise ParameterError("G_Act must be strictly proper (fewer zeros than poles)")
    n, d = n / d[0], d / d[0]
    k = d.size
    padded = np.concatenate((np.zeros(k - n.size), n))[np.newaxis, :]
    a = np.r_[-np.array([d[1:]]), np.eye(k - 2, k - 1)]
    b = np.eye(k - 1, 1)
    c = padded[:, 1:] - np.outer(padded[:, 0], d[1:])
    return a, b, c


class HydraulicActuator:
    """Discrete actuator: ``G_Act`` by zero-order hold at ``dt``, then the geometric chain.

    ``step(x, u) -> x_next`` and ``output(x) -> ActuatorOutput`` are pure; ``G_Act`` is strictly
    proper, so the output at sample k depends on ``u`` up to sample k-1 only.
    """

    def __init__(
        self,
        geometry: AirSpringGeometry | None = None,
        dt: float = SAMPLE_TIME_S,
        ideal: bool = False,
        g_act: tuple[tuple[float, ...], tuple[float, ...]] = (G_ACT_NUM, G_ACT_DEN),
    ) -> None:
        require_positive("dt", dt)
        self.geometry = geometry or AirSpringGeometry()
        self.dt = dt
        self.ideal = ideal
        self.ad: NDArray[np.float64]
        self.bd: NDArray[np.float64]
        self.cd: NDArray[np.float64]
        if ideal:
            # G_Act = 1 held over one sample: dF_k = u_{k-1} (the paper's "ideal actuator").
            self.ad = np.zeros((1, 1))
            self.bd = np.ones((1, 1))
            self.cd = np.ones((1, 1))
        else:
            num, den = g_act
            if len(num) >= len(den):
                raise ParameterError("G_Act must be strictly proper (fewer zeros than poles)")
            if np.any(np.roots(den).real >= 0):
                raise ParameterError(f"G_Act must be stable; its poles are {np.roots(den)}")
            a_c, b_c, c_c = tf2ss(num, den)
            self.ad, self.bd = zoh(a_c, b_c, dt)
            self.cd = c_c
        self.n_states: int = self.ad.shape[0]
        g = self.geometry
        #: the chain's constants: K_F, y_max, A_L0, p_0 - p_a, r_p1,0, r_p2,0, dr_p2 / dr_p1
        self._chain = (
            g.force_gain_n_per_m,
            g.y_max,
            g.a_l0,
            g.p0_gauge,
            g.r_p1_0,
            g.r_p2_0,
            g.dr_p2 / g.dr_p1,
        )

    def initial_state(self) -> NDArray[np.float64]:
        return np.zeros(self.n_states)

    def step(self, x: NDArray[np.float64], u_act: float) -> NDArray[np.float64]:
        """``x_next = Ad x + Bd u_act`` (u_act in N)."""
        return self.ad @ x + self.bd[:, 0] * u_act

    def linear_force(self, x: NDArray[np.float64]) -> float:
        """``G_Act u`` at this sample [N] (before the stroke limit and geometry)."""
        return float(self.cd[0] @ x)

    def output(self, x: NDArray[np.float64], linear_geometry: bool = True) -> ActuatorOutput:
        """Actuator state at this sample.

        ``linear_geometry=True`` (default, the paper's model): the chain y -> r_p -> A_L -> dF
        is the linear factors ``K_S``, ``K_AS`` of Fig. 5, ``dF_Act = K_F y_Act``, and
        ``A_L = A_L0 + dF_Act / (p_0 - p_a)``. ``False``: eqs. (5), (6) exactly (with their
        quadratic term).
        """
        return self.output_of_force(self.linear_force(x), linear_geometry)

    def output_of_force(
        self, linear_force_n: float, linear_geometry: bool = True
    ) -> ActuatorOutput:
        """:meth:`output` from ``G_Act u`` of this sample [N] (:meth:`linear_force`): the stroke
        limit and the geometric chain, in plain floats (the geometry's constants taken once)."""
        k_f, y_max, a_l0, p0_gauge, r_p1_0, r_p2_0, ratio = self._chain
        y_unsat = linear_force_n / k_f
        y = min(max(y_unsat, -y_max), y_max)
        r1, r2 = r_p1_0 + y, r_p2_0 - ratio * y  # AirSpringGeometry.radii
        if linear_geometry:
            d_f = k_f * y
            a_l = a_l0 + d_f / p0_gauge
        else:
            g = self.geometry
            d_f = g.delta_force(y)
            a_l = g.area_total(y)
        return ActuatorOutput(d_f, y, r1, r2, a_l, abs(y_unsat) > y_max)
