"""Air spring of the active strut: the linear spring of eq. (7) and the physical model of
section 3 (conservation of mass and energy of the enclosed air, pressure, density and
temperature as states), with an optional friction element of the bellows.

Both take the compression ``z`` [m] applied by the rig and the load-carrying area ``A_L``
[m^2] set by the actuator, and return the axial force ``F`` [N] (absolute, ``F_0`` included).

Thermodynamic model (per unit time, ideal gas, closed volume so ``dm = 0``)::

    V(z)      = V_0 - A_D0 z                         displacement area A_D0 = -dV/dz (eq. 3)
    d rho/dt  = -rho / V dV/dt                      mass balance
    dT/dt     = (-p dV/dt + h_A (T_w - T)) / (m c_v) energy balance (1st law, internal energy)
    p         = rho R T                             thermal equation of state
    F         = (p - p_a) A_L + F_fric               eq. (1) plus bellows friction

Its small-signal stiffness without heat exchange is ``dF/dz = gamma p_0 A_D0 A_L0 / V_0``,
eq. (4)'s ``c``; ``A_D0`` is chosen so that this equals the stiffness the paper measured,
:attr:`ThermoParams.stiffness_n_per_m` (the paper gives no A_D0). Heat exchange with the wall
(time constant ``tau_th``) lowers the stiffness towards ``c / gamma`` at slow excitation. The
bellows friction is a Maxwell-slip element (spring ``k_fric`` in series with Coulomb friction
``f_fric``): stiffer for small amplitudes (``c + k_fric`` below ``f_fric / k_fric``), ``c`` plus
hysteresis for large ones: the amplitude-dependent stiffness the paper observed in its HiL
results (section 5).

The compression is taken as linear between two samples (first-order hold), so ``dV/dt`` is
constant within a step; the step is integrated with ``n_sub`` classical Runge-Kutta substeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from . import SAMPLE_TIME_S, ParameterError, require_positive
from .actuator import AirSpringGeometry
from .quarter_car import QuarterCarParams

GAS_CONSTANT_AIR = 287.05  # specific gas constant of dry air [J/(kg K)]
GAMMA_AIR = 1.4  # isentropic exponent of air [-]


@dataclass(frozen=True)
class LinearAirSpring:
    """Eq. (7): ``F = F_0 + c z + dF_Act``; by default ``c = c_S``, ``F_0 = m_B g`` (Table 2)."""

    stiffness_n_per_m: float = QuarterCarParams.c_s
    static_force_n: float = QuarterCarParams.m_b * QuarterCarParams.g

    def __post_init__(self) -> None:
        require_positive("stiffness_n_per_m", self.stiffness_n_per_m, allow_zero=True)
        require_positive("static_force_n", self.static_force_n, allow_zero=True)

    def force(self, z: float, delta_f_act: float) -> float:
        return self.static_force_n + self.stiffness_n_per_m * z + delta_f_act


@dataclass(frozen=True)
class ThermoParams:
    """Parameters of the thermodynamic air spring, SI."""

    geometry: AirSpringGeometry = field(default_factory=AirSpringGeometry)
    stiffness_n_per_m: float = QuarterCarParams.c_s  # eq. (4) c, sets A_D0 [N/m]
    t_wall_k: float = 293.15  # wall (ambient) temperature [K]
    tau_th_s: float = 3.0  # thermal time constant m c_v / h_A [s]; inf: adiabatic
    k_fric_n_per_m: float = 0.0  # friction element stiffness [N/m]
    f_fric_n: float = 0.0  # Coulomb friction force of the bellows [N]
    n_sub: int = 2  # RK4 substeps per sample

    def __post_init__(self) -> None:
        require_positive("stiffness_n_per_m", self.stiffness_n_per_m)
        require_positive("t_wall_k", self.t_wall_k)
        if not self.tau_th_s > 0:
            raise ParameterError(f"tau_th_s must be > 0 (inf = adiabatic), got {self.tau_th_s}")
        require_positive("k_fric_n_per_m", self.k_fric_n_per_m, allow_zero=True)
        require_positive("f_fric_n", self.f_fric_n, allow_zero=True)
        if self.n_sub < 1:
            raise ParameterError(f"n_sub must be >= 1, got {self.n_sub}")

    @property
    def displacement_area_m2(self) -> float:
        """``A_D0 = c V_0 / (gamma p_0 A_L0)`` so that eq. (4) gives ``c``."""
        g = self.geometry
        return self.stiffness_n_per_m * g.v0 / (GAMMA_AIR * g.p0_abs * g.a_l0)


class ThermodynamicAirSpring:
    """Stateful air spring; ``force(z, a_l)`` advances one sample and returns ``F`` [N]."""

    def __init__(self, params: ThermoParams | None = None, dt: float = SAMPLE_TIME_S) -> None:
        require_positive("dt", dt)
        self.params = params or ThermoParams()
        self.dt = dt
        g = self.params.geometry
        self._a_d = self.params.displacement_area_m2
        self._cv = GAS_CONSTANT_AIR / (GAMMA_AIR - 1.0)
        self.temperature_k = self.params.t_wall_k
        self.density_kgpm3 = g.p0_abs / (GAS_CONSTANT_AIR * self.temperature_k)
        self.mass_kg = self.density_kgpm3 * g.v0
        self._z_prev = 0.0
        self._fric_spring_defl = 0.0  # deflection of the friction element's spring [m]
        tau = self.params.tau_th_s
        self._h_a = 0.0 if math.isinf(tau) else self.mass_kg * self._cv / tau

    @property
    def pressure_pa(self) -> float:
        return self.density_kgpm3 * GAS_CONSTANT_AIR * self.temperature_k

    def volume(self, z: float) -> float:
        v = self.params.geometry.v0 - self._a_d * z
        if v <= 0:
            raise ParameterError(f"compression {z} m collapses the air volume")
        return v

    def _rhs(self, rho: float, temp: float, z: float, dz: float) -> tuple[float, float]:
        v = self.volume(z)
        dv = -self._a_d * dz
        p = rho * GAS_CONSTANT_AIR * temp
        d_rho = -rho / v * dv
        d_temp = (-p * dv + self._h_a * (self.params.t_wall_k - temp)) / (self.mass_kg * self._cv)
        return d_rho, d_temp

    def force(self, z: float, a_l: float) -> float:
        """Advance from the previous sample to compression ``z`` and return ``F`` [N]."""
        if not math.isfinite(z) or not math.isfinite(a_l):
            raise ParameterError("air spring inputs must be finite")
        n = self.params.n_sub
        h = self.dt / n
        dz = (z - self._z_prev) / self.dt
        rho, temp = self.density_kgpm3, self.temperature_k
        for i in range(n):
            zi = self._z_prev + dz * i * h
            k1 = self._rhs(rho, temp, zi, dz)
            k2 = self._rhs(rho + 0.5 * h * k1[0], temp + 0.5 * h * k1[1], zi + 0.5 * h * dz, dz)
            k3 = self._rhs(rho + 0.5 * h * k2[0], temp + 0.5 * h * k2[1], zi + 0.5 * h * dz, dz)
            k4 = self._rhs(rho + h * k3[0], temp + h * k3[1], zi + h * dz, dz)
            rho += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            temp += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        self.density_kgpm3, self.temperature_k = rho, temp
        f_fric = self._friction(z - self._z_prev)
        self._z_prev = z
        p_gauge = self.pressure_pa - self.params.geometry.p_amb
        return p_gauge * a_l + f_fric

    def _friction(self, dz_step: float) -> float:
        """Maxwell-slip element: spring k_fric in series with Coulomb friction f_fric."""
        k, f_max = self.params.k_fric_n_per_m, self.params.f_fric_n
        if k == 0.0 or f_max == 0.0:
            return 0.0
        s = self._fric_spring_defl + dz_step
        s_max = f_max / k
        self._fric_spring_defl = min(max(s, -s_max), s_max)
        return k * self._fric_spring_defl


def small_signal_stiffness(
    spring: ThermodynamicAirSpring, amplitude_m: float = 1e-5, a_l: float | None = None
) -> float:
    """Numerical ``dF/dz`` of a fresh spring from a fast symmetric step (for tests)."""
    g = spring.params.geometry
    area = g.a_l0 if a_l is None else a_l
    f_plus = spring.force(amplitude_m, area)
    f_minus = spring.force(-amplitude_m, area)
    return (f_plus - f_minus) / (2 * amplitude_m)
