"""The design model of section 4 (the quarter car with the actuator's dynamics and the road's form
filter, sampled at 1 ms) and the closed loop's sigmas by Lyapunov: what every design and the
Pareto lines evaluate.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
import numpy.typing as npt
from scipy import linalg, signal
from scipy.linalg import lapack

from quarter_car_sim.models import ParameterError
from quarter_car_sim.models.actuator import G_ACT_DEN, G_ACT_NUM, TABLE1_FORCE_RANGE_N
from quarter_car_sim.models.quarter_car import (
    OUTPUT_NAMES,
    QuarterCarParams,
    StrutMode,
    continuous_matrices,
)
from quarter_car_sim.models.road import (
    FORM_FILTER_DEN,
    FORM_FILTER_GAIN_M,
    white_noise_filter_road_matrices,
)

#: measurement variables of the design model, in order
#: state counts of the road filter eq. (9) and of the quarter car in the design model
ROAD_STATES, CAR_STATES = 3, 4

DESIGN_MEAS = ("z_b", "dz_b", "z_w", "dz_w", "z_r", "dz_r", "ddz_r")


#: the paper's scaling of structured gains [N per unit of the variable]
SCALE = {
    "z_b": 1000 / 0.01,
    "dz_b": 1000 / 0.1,
    "z_w": 1000 / 0.01,
    "dz_w": 1000 / 0.1,
    "z": 1000 / 0.01,
    "z_r": 1000 / 0.01,
    "dz_r": 1000 / 0.1,
    "ddz_r": 1000 / 10.0,
    "int_z": 1000 / 0.01,
}  # int_z: the integral of the compression [m s] (node: k_i)


STRUCTURES = {
    "state": ("z_b", "dz_b", "z_w", "dz_w"),
    "skyhook": ("dz_b",),
    "preview": ("dz_b", "z", "z_r", "dz_r", "ddz_r"),
    "preview_integral": ("dz_b", "z", "z_r", "dz_r", "ddz_r", "int_z"),
}


Z_MAX = 0.070


SIGMA_Z_MAX = Z_MAX / 3


SIGMA_U_MAX = TABLE1_FORCE_RANGE_N / 3


#: the road filter's outputs, in order
ROAD_OUTPUTS = ("z_r", "dz_r", "ddz_r")


@dataclass(frozen=True)
class DesignModel:
    """Open loop ``x' = A x + Bn n + Bu u``, performance outputs and measurements.

    ``x = [x_R, x_Q, x_A]`` stacks the road filter's states (3), the quarter car's (4) and the
    actuator's (na, none for the ideal actuator); n is the state count.

    Attributes
    ----------
    a, bn, bu : np.ndarray
        Shapes (n, n), (n, 1), (n, 1).
    c_perf, d_perf_u : np.ndarray
        Rows ddz_b, f_w, z: shapes (3, n), (3,); ``u`` itself is added separately.
    c_meas, d_meas_u : np.ndarray
        Rows :data:`DESIGN_MEAS` plus "z": shapes (8, n), (8,).
    f_w0 : float
        Static wheel load [N].
    c_force, d_force_u : np.ndarray, float
        The actuating force ``dF_Act = c_force x + d_force_u u``; c_force of shape (n,).
    """

    a: np.ndarray
    bn: np.ndarray
    bu: np.ndarray
    c_perf: np.ndarray
    d_perf_u: np.ndarray
    c_meas: np.ndarray
    d_meas_u: np.ndarray
    f_w0: float
    c_force: np.ndarray
    d_force_u: float

    @property
    def n(self) -> int:
        return int(self.a.shape[0])


def _actuator_matrices(
    ideal_actuator: bool,
    g_act: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``G_Act`` of eq. (8) in state space.

    Returns
    -------
    aa, ba, ca, da : np.ndarray
        Shapes (na, na), (na, 1), (1, na), (1, 1). The ideal actuator (``G_Act = 1``) has
        na = 0 and ``da = [[1]]``.
    """
    if ideal_actuator:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    num, den = g_act if g_act is not None else (G_ACT_NUM, G_ACT_DEN)
    aa, ba, ca, da = signal.tf2ss(num, den)
    return aa, ba, ca, da


@dataclass(frozen=True)
class _Parts:
    """The subsystems of the design model; their states are stacked as ``x = [x_R, x_Q, x_A]``.

    Attributes
    ----------
    ar, br, cr : np.ndarray
        Road filter of eq. (9), outputs z_R, dz_R, ddz_R: shapes (3, 3), (3, 1), (3, 3).
    aq, bq, cq, dq : np.ndarray
        Quarter car (internal strut), inputs ``[z_R, dz_R, F_Act]``, outputs
        ``OUTPUT_NAMES``: shapes (4, 4), (4, 3), (9, 4), (9, 3).
    aa, ba, ca, da : np.ndarray
        Actuator, see :func:`_actuator_matrices`.
    """

    ar: np.ndarray
    br: np.ndarray
    cr: np.ndarray
    aq: np.ndarray
    bq: np.ndarray
    cq: np.ndarray
    dq: np.ndarray
    aa: np.ndarray
    ba: np.ndarray
    ca: np.ndarray
    da: np.ndarray

    @property
    def na(self) -> int:
        return int(self.aa.shape[0])

    @property
    def n(self) -> int:
        return ROAD_STATES + CAR_STATES + self.na

    @property
    def road(self) -> slice:
        return slice(0, ROAD_STATES)

    @property
    def car(self) -> slice:
        return slice(ROAD_STATES, ROAD_STATES + CAR_STATES)

    @property
    def act(self) -> slice:
        return slice(ROAD_STATES + CAR_STATES, self.n)

    @property
    def road_to_car(self) -> np.ndarray:
        """The quarter car's road inputs ``[z_R, dz_R]`` from the road states, shape (2, 3)."""
        return self.cr[0:2]

    @property
    def d_act(self) -> float:
        """The actuator's feedthrough ``u -> F_Act``."""
        return float(self.da[0, 0])

    def car_row(self, name: str) -> tuple[np.ndarray, float]:
        """Quarter-car output ``name`` as ``c x + d u``: c of shape (n,), d a float."""
        i = OUTPUT_NAMES.index(name)
        row = np.zeros(self.n)
        row[self.car] = self.cq[i]
        row[self.road] = self.dq[i, 0:2] @ self.road_to_car
        if self.na:
            row[self.act] = self.dq[i, 2] * self.ca[0]
        return row, float(self.dq[i, 2] * self.da[0, 0])

    def measurement_row(self, name: str) -> tuple[np.ndarray, float]:
        """Measurement ``name`` (of :data:`DESIGN_MEAS` or "z") as ``c x + d u``."""
        if name in ROAD_OUTPUTS:
            row = np.zeros(self.n)
            row[self.road] = self.cr[ROAD_OUTPUTS.index(name)]
            return row, 0.0
        return self.car_row(name)


def _open_loop(parts: _Parts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A, Bn, Bu`` of the road filter, quarter car and actuator in series.

    Returns
    -------
    a, bn, bu : np.ndarray
        Shapes (n, n), (n, 1), (n, 1).
    """
    n, r, q, s = parts.n, parts.road, parts.car, parts.act
    a = np.zeros((n, n))
    bn = np.zeros((n, 1))
    bu = np.zeros((n, 1))
    a[r, r] = parts.ar
    bn[r] = parts.br
    # quarter car inputs: [z_R, dz_R] from the road states, F_act from the actuator
    a[q, q] = parts.aq
    a[q, r] = parts.bq[:, 0:2] @ parts.road_to_car
    a[q, s] = np.outer(parts.bq[:, 2], parts.ca[0]) if parts.na else 0.0
    bu[q, 0] = parts.bq[:, 2] * parts.d_act
    if parts.na:
        a[s, s] = parts.aa
        bu[s] = parts.ba
    return a, bn, bu


def design_model(
    ideal_actuator: bool = False,
    params: QuarterCarParams | None = None,
    g_act: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
) -> DesignModel:
    """The paper's design model (Fig. 7) with the identified (eq. 8, or ``g_act``: a fitted
    one, ``scripts/identify``) or the ideal actuator."""
    p = params or QuarterCarParams()
    parts = _Parts(
        *white_noise_filter_road_matrices(FORM_FILTER_GAIN_M, FORM_FILTER_DEN),
        *continuous_matrices(p, StrutMode.INTERNAL),
        *_actuator_matrices(ideal_actuator, g_act),
    )
    a, bn, bu = _open_loop(parts)
    perf = [parts.car_row(k) for k in ("ddz_b", "f_w", "z")]
    meas = [parts.measurement_row(k) for k in (*DESIGN_MEAS, "z")]
    c_force = np.zeros(parts.n)
    if parts.na:
        c_force[parts.act] = parts.ca[0]
    return DesignModel(
        a,
        bn,
        bu,
        np.array([x[0] for x in perf]),
        np.array([x[1] for x in perf]),
        np.array([x[0] for x in meas]),
        np.array([x[1] for x in meas]),
        p.static_wheel_load_n,
        c_force,
        parts.d_act,
    )


class StateSpaceSystem(Protocol):
    """A continuous state-space system ``(A, B, C, D)`` as python-control's ``StateSpace``."""

    A: npt.NDArray[np.float64]
    B: npt.NDArray[np.float64]
    C: npt.NDArray[np.float64]
    D: npt.NDArray[np.float64]


def abcd(k: StateSpaceSystem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``A, B, C, D`` of ``k`` as 2-d arrays."""
    ak, bk, ck, dk = (np.atleast_2d(np.asarray(x)) for x in (k.A, k.B, k.C, k.D))
    return ak, bk, ck, dk


def meas_index(name: str) -> int:
    return ((*DESIGN_MEAS, "z")).index(name)


class UnstableError(ParameterError):
    """The closed loop has an eigenvalue with real part ``max_real >= 0``."""

    def __init__(self, max_real: float) -> None:
        super().__init__(f"the closed loop is unstable (an eigenvalue's real part {max_real:.3g})")
        self.max_real = max_real


@dataclass(frozen=True)
class Sigmas:
    """Sigma of the design model's closed loop; the field names are the metric names of
    ``metrics.json`` (airspring_graph.metrics), actuator_command_std_n apart."""

    body_acc_std_mps2: float
    wheel_load_std_rel: float
    compression_std_m: float
    actuator_force_std_n: float  # sigma of dF_Act
    body_acc_std_0p1_1hz_mps2: float
    actuator_command_std_n: float  # sigma of u_Act (eq. 10's constraint)

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


class Schur:
    """``acl = u t u^T`` (real Schur form, LAPACK ``dgees``) with its eigenvalues' largest real
    part, and continuous Lyapunov equations in ``acl`` solved on it (Bartels-Stewart,
    ``dtrsyl``): one factorization for the stability test, the controllability Gramian and any
    number of observability Gramians (the adjoints of :class:`StaticProblem`'s gradients).

    ``lyap(q)`` takes scipy's ``solve_continuous_lyapunov(acl, q)``'s steps one by one (the
    same LAPACK calls, work size and products), so its result is scipy's to the last bit;
    scipy's argument checks and copies, which cost more than the solve at these sizes, are
    left out."""

    #: dgees's work size by matrix size, from LAPACK's own query
    _lwork: ClassVar[dict[int, int]] = {}

    def __init__(self, acl: np.ndarray) -> None:
        n = acl.shape[0]
        lwork = self._lwork.get(n)
        if lwork is None:
            lwork = int(lapack.dgees(_no_sort, acl, lwork=-1)[-2][0].real)
            self._lwork[n] = lwork
        t, _, wr, _, u, _, info = lapack.dgees(_no_sort, acl, lwork=lwork)
        if info != 0:
            raise np.linalg.LinAlgError(f"Schur form not found (dgees info {info})")
        self.t, self.u = t, u
        self.max_real = float(np.max(wr))

    def lyap(self, q: np.ndarray) -> np.ndarray:
        """X of ``acl X + X acl^T = q``."""
        return self._solve(q, "N", "T")

    def lyap_adjoint(self, q: np.ndarray) -> np.ndarray:
        """X of ``acl^T X + X acl = q``."""
        return self._solve(q, "T", "N")

    def _solve(self, q: np.ndarray, trana: str, tranb: str) -> np.ndarray:
        t, u = self.t, self.u
        f = u.T.dot(q.dot(u))
        y, scale, info = lapack.dtrsyl(t, t, f, trana=trana, tranb=tranb)
        if info < 0:
            raise ValueError(f"dtrsyl: illegal value in argument {-info}")
        if info == 1:
            warnings.warn(
                'Input "a" has an eigenvalue pair whose sum is very close to or exactly zero. '
                "The solution is obtained via perturbing the coefficients.",
                RuntimeWarning,
                stacklevel=3,
            )
        y *= scale
        out: np.ndarray = u.dot(y).dot(u.T)
        return out


def _no_sort(x: float, y: float | None = None) -> None:
    """dgees's selection function when no ordering of the eigenvalues is wanted."""


def closed_loop_sigmas(
    acl: np.ndarray, bcl: np.ndarray, c_out: np.ndarray, f_w0: float, band: bool = True
) -> Sigmas:
    sigmas, _, _ = closed_loop_gramian(acl, bcl, c_out, f_w0, band)
    return sigmas


def closed_loop_gramian(
    acl: np.ndarray, bcl: np.ndarray, c_out: np.ndarray, f_w0: float, band: bool = True
) -> tuple[Sigmas, np.ndarray, Schur]:
    """Sigmas of the closed loop's outputs ``c_out``, its controllability Gramian and its
    Schur form; :class:`UnstableError` when an eigenvalue is not in the open left half-plane."""
    schur = Schur(acl)
    if schur.max_real >= 0:
        raise UnstableError(schur.max_real)
    p = schur.lyap(-bcl @ bcl.T)
    var = np.einsum("ij,jk,ik->i", c_out, p, c_out)
    sd = np.sqrt(np.clip(var, 0.0, None))
    if not band:  # inside an optimization: the band integral is not needed there
        s = Sigmas(
            float(sd[0]), float(sd[1]) / f_w0, float(sd[2]), float(sd[4]), math.nan, float(sd[3])
        )
        return s, p, schur
    # band 0.1-1 Hz of ddz_b by integrating the PSD
    f = np.linspace(0.1, 1.0, 400)
    eye = np.eye(acl.shape[0])
    # the 400 resolvents in one batched solve (the same LAPACK solve per frequency as a loop)
    res = np.linalg.solve(2j * np.pi * f[:, None, None] * eye - acl, bcl[:, :1])
    h = res[:, :, 0] @ c_out[0]
    band_std = float(np.sqrt(np.trapezoid(2 * np.abs(h) ** 2, f)))
    s = Sigmas(
        float(sd[0]), float(sd[1]) / f_w0, float(sd[2]), float(sd[4]), band_std, float(sd[3])
    )
    return s, p, schur


def static_feedback(m: DesignModel, kvec: np.ndarray) -> tuple[np.ndarray, float]:
    """The state feedback ``u = ku x`` of the measurement gains ``kvec`` and its ``denom``:
    ``u = K (Cm x + Dm u)``  ->  ``u = K Cm x / (1 - K Dm)``."""
    denom = 1.0 - float(kvec @ m.d_meas_u)
    return (kvec @ m.c_meas) / denom, denom


def static_loop(m: DesignModel, ku: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop ``u = ku x`` without integral action: ``A_cl`` and the output rows
    ddz_b, f_w, z, u, dF_Act (shapes (n, n), (5, n))."""
    acl = m.a + np.outer(m.bu[:, 0], ku)
    c_out = np.vstack([m.c_perf + np.outer(m.d_perf_u, ku), ku, m.c_force + m.d_force_u * ku])
    return acl, c_out


def evaluate(
    gains: dict[str, float], model: DesignModel | None = None, band: bool = True
) -> Sigmas:
    """Sigma of the design model closed with static gains ``u = sum k_i m_i`` (N)."""
    m = model or design_model()
    kvec = np.zeros(len(DESIGN_MEAS) + 1)
    k_int = 0.0
    for name, g in gains.items():
        if name not in SCALE:
            raise ParameterError(f"unknown measurement {name!r}")
        if name == "int_z":
            k_int = g
        else:
            kvec[meas_index(name)] = g
    # u = K (Cm x + Dm u) + k_int x_I  ->  u = (K Cm x + k_int x_I) / (1 - K Dm)
    ku, denom = static_feedback(m, kvec)
    if k_int == 0.0:
        acl, c_out = static_loop(m, ku)
        return closed_loop_sigmas(acl, m.bn, c_out, m.f_w0, band)
    # the weak integral action: x_I' = z, augmented as one more state
    ki = k_int / denom
    zrow, zd = m.c_meas[meas_index("z")], float(m.d_meas_u[meas_index("z")])
    u_row = np.concatenate([ku, [ki]])
    acl = np.block(
        [
            [m.a + np.outer(m.bu[:, 0], ku), m.bu * ki],
            [(zrow + zd * ku)[None, :], np.array([[zd * ki]])],
        ]
    )
    bcl = np.vstack([m.bn, [[0.0]]])
    c_perf = np.hstack([m.c_perf, np.zeros((3, 1))]) + np.outer(m.d_perf_u, u_row)
    c_force = np.concatenate([m.c_force, [0.0]]) + m.d_force_u * u_row
    return closed_loop_sigmas(acl, bcl, np.vstack([c_perf, u_row, c_force]), m.f_w0, band)


def cost(s: Sigmas, alpha_f: float) -> float:
    """Eq. (10) objective, with sigma_FW in N (alpha_F in (m/s^2)/N)."""
    return s.body_acc_std_mps2**2 + (alpha_f * s.wheel_load_std_rel) ** 2


def h2_norm(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """H2 norm of a strictly proper stable system, by the controllability Gramian."""
    p = linalg.solve_continuous_lyapunov(a, -b @ b.T)
    return float(math.sqrt(np.trace(c @ p @ c.T)))
