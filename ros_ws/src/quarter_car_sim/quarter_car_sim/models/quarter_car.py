"""Linear quarter car of the paper (Fig. 6, Table 2), exactly discretized at the sample time.

States ``x = [z_B, dz_B, z_W, dz_W]`` (m, m/s), deviations from the static operating point,
positive up. The compression is ``z = z_W - z_B`` (positive when the strut is compressed).
The strut force on the body (deviation from the static load F_0) is

* ``StrutMode.INTERNAL`` (the paper's design model, graph mode ``sim``):
  ``F_S = c_S z + d_S dz + dF_Act``, inputs ``u = [z_R, dz_R, dF_Act]``;
* ``StrutMode.EXTERNAL`` (the paper's HiL set-up, section 5, graph mode ``hil``): ``c_S`` is
  removed and the spring force is the one measured on the rig,
  ``F_S = d_S dz + (F_meas - F_0)``, inputs ``u = [z_R, dz_R, F_meas - F_0]``.

Equations of motion: ``m_B ddz_B = F_S``, ``m_W ddz_W = -F_S + F_W`` with the wheel-load
fluctuation ``F_W = c_T (z_R - z_W) + d_T (dz_R - dz_W)``.

Discretization: zero-order hold of the inputs over each step, ``x_{k+1} = Ad x_k + Bd u_k`` with
``(Ad, Bd)`` from the matrix exponential (:func:`quarter_car_sim.models.zoh`). This is exact for
piecewise-constant inputs. Holding ``z_R`` and ``dz_R`` of the step's start would act on average
like a delay of half a sample of the road (a phase lag of ``pi f dt`` at the frequency ``f``);
the graph's plant (:class:`quarter_car_sim.cores.PlantCore`) holds the mean of the step's two
ends instead and evaluates the outputs with the road of the same instant.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from . import SAMPLE_TIME_S, require_positive, zoh

STANDARD_GRAVITY_MPS2 = 9.80665

#: Names of the outputs of :meth:`QuarterCar.output`, in order.
OUTPUT_NAMES: tuple[str, ...] = ("z_b", "dz_b", "ddz_b", "z_w", "dz_w", "z", "dz", "f_w", "f_strut")


class StrutMode(Enum):
    """Where the strut force comes from."""

    INTERNAL = "sim"  # c_S z + d_S dz + dF_Act computed in the model
    EXTERNAL = "hil"  # measured air-spring force from the rig, d_S still simulated


@dataclass(frozen=True)
class QuarterCarParams:
    """Quarter-car parameters, SI units; defaults are the paper's Table 2."""

    m_b: float = 290.0  # body mass [kg]
    m_w: float = 40.0  # wheel mass [kg]
    c_s: float = 10_000.0  # suspension (air spring) stiffness [N/m]
    d_s: float = 1_140.0  # suspension damping [N s/m]
    c_t: float = 200_000.0  # tyre stiffness [N/m]
    d_t: float = 566.0  # tyre damping [N s/m]
    g: float = STANDARD_GRAVITY_MPS2  # gravity, for the static loads [m/s^2]

    def __post_init__(self) -> None:
        require_positive("m_b", self.m_b)
        require_positive("m_w", self.m_w)
        require_positive("c_s", self.c_s, allow_zero=True)
        require_positive("d_s", self.d_s, allow_zero=True)
        require_positive("c_t", self.c_t)
        require_positive("d_t", self.d_t, allow_zero=True)
        require_positive("g", self.g)

    @property
    def static_body_load_n(self) -> float:
        """Static strut force F_0 = m_B g [N] (about the rig's 2 850 N of Table 1)."""
        return self.m_b * self.g

    @property
    def static_wheel_load_n(self) -> float:
        """Static wheel load F_W0 = (m_B + m_W) g [N]."""
        return (self.m_b + self.m_w) * self.g


def continuous_matrices(
    p: QuarterCarParams, mode: StrutMode = StrutMode.INTERNAL
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Continuous state space ``(A, B, C, D)``; ``C, D`` give :data:`OUTPUT_NAMES`.

    Shapes: ``A (4, 4)``, ``B (4, 3)``, ``C (9, 4)``, ``D (9, 3)``.
    """
    c_s = p.c_s if mode is StrutMode.INTERNAL else 0.0
    # strut force row: F_S = fs_x @ x + fs_u @ u
    fs_x = np.array([-c_s, -p.d_s, c_s, p.d_s])
    fs_u = np.array([0.0, 0.0, 1.0])
    fw_x = np.array([0.0, 0.0, -p.c_t, -p.d_t])
    fw_u = np.array([p.c_t, p.d_t, 0.0])
    a = np.zeros((4, 4))
    b = np.zeros((4, 3))
    a[0, 1] = 1.0
    a[2, 3] = 1.0
    a[1] = fs_x / p.m_b
    b[1] = fs_u / p.m_b
    a[3] = (-fs_x + fw_x) / p.m_w
    b[3] = (-fs_u + fw_u) / p.m_w
    c = np.zeros((9, 4))
    d = np.zeros((9, 3))
    c[0, 0] = 1.0
    c[1, 1] = 1.0
    c[2], d[2] = a[1], b[1]
    c[3, 2] = 1.0
    c[4, 3] = 1.0
    c[5] = [-1.0, 0.0, 1.0, 0.0]
    c[6] = [0.0, -1.0, 0.0, 1.0]
    c[7], d[7] = fw_x, fw_u
    c[8], d[8] = fs_x, fs_u
    return a, b, c, d


def natural_frequencies_hz(p: QuarterCarParams) -> NDArray[np.float64]:
    """Damped natural frequencies of the passive quarter car [Hz], ascending (body, wheel)."""
    a, _, _, _ = continuous_matrices(p, StrutMode.INTERNAL)
    ev = np.linalg.eigvals(a)
    return np.sort(np.abs(ev[ev.imag > 0].imag)) / (2 * np.pi)


class QuarterCar:
    """Discrete quarter car: ``x_next = Ad x + Bd u``, ``y = C x + D u``.

    ``u = [z_R, dz_R, f]`` with ``f`` = dF_Act (INTERNAL) or F_meas - F_0 (EXTERNAL), in
    m, m/s, N. The instance holds no state: :meth:`step` is pure.
    """

    def __init__(
        self,
        params: QuarterCarParams | None = None,
        mode: StrutMode = StrutMode.INTERNAL,
        dt: float = SAMPLE_TIME_S,
    ) -> None:
        require_positive("dt", dt)
        self.params = params or QuarterCarParams()
        self.mode = mode
        self.dt = dt
        self.a, self.b, self.c, self.d = continuous_matrices(self.params, mode)
        self.ad, self.bd = zoh(self.a, self.b, dt)

    def step(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Advance one sample: ``x_next = Ad @ x + Bd @ u`` (shapes (4,), (3,) -> (4,))."""
        return self.ad @ x + self.bd @ u

    def output(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Outputs :data:`OUTPUT_NAMES` at a sample: ``C @ x + D @ u`` (shape (9,))."""
        return self.c @ x + self.d @ u
