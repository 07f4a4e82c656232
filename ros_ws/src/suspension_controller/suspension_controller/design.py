"""Controller design of the paper's section 4: H2 synthesis, structured gain optimization of
eq. (10), Pareto lines of the conflict diagram (Fig. 8), export to the controller node.

The design model is the paper's (Fig. 7): continuous time, road filter eq. (9) driven by
normalized white noise n, the quarter car with c_S, the actuator G_Act of eq. (8) (or ideal,
G_Act = 1), no rig, no sampling. Scaled units of the paper for structured gains: forces
1 000 N, velocities 0.1 m/s, distances 0.01 m (accelerations 10 m/s^2 by the same pattern).

* :func:`evaluate` - sigma of ddz_B, F_W/F_W0, z, u_Act (and the 0.1-1 Hz band) of a static
  gain set, by the continuous Lyapunov equation;
* :func:`free_h2` - the free H2-optimal dynamic controller of eq. (11) with a small
  measurement noise (``control.h2syn``), alpha_z and alpha_u adapted iteratively until
  sigma_z <= z_max / 3 and sigma_u <= F_max / 3, as the paper does;
* :func:`optimize_static` - eq. (10) over a structure (full state feedback, skyhook only,
  skyhook with static preview = eq. (12)), gains limited to [-1, 1] scaled, constraints by
  penalty;
* :func:`pareto` - the lines of Fig. 8 by sweeping alpha_F.

The command line ``scripts/design_controller`` is :mod:`hil_tools.design_cli`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from scipy import linalg, optimize, signal

from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError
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

from .control import PAPER_PREVIEW_GAINS

#: measurement variables of the design model, in order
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
#: state counts of the road filter eq. (9) and of the quarter car in the design model
ROAD_STATES, CAR_STATES = 3, 4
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
    aa, ba, ca, da = signal.tf2ss(G_ACT_NUM, G_ACT_DEN)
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
    ideal_actuator: bool = False, params: QuarterCarParams | None = None
) -> DesignModel:
    """The paper's design model (Fig. 7) with the identified or the ideal actuator."""
    p = params or QuarterCarParams()
    parts = _Parts(
        *white_noise_filter_road_matrices(FORM_FILTER_GAIN_M, FORM_FILTER_DEN),
        *continuous_matrices(p, StrutMode.INTERNAL),
        *_actuator_matrices(ideal_actuator),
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


def _abcd(k: StateSpaceSystem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``A, B, C, D`` of ``k`` as 2-d arrays."""
    ak, bk, ck, dk = (np.atleast_2d(np.asarray(x)) for x in (k.A, k.B, k.C, k.D))
    return ak, bk, ck, dk


def _meas_index(name: str) -> int:
    return ((*DESIGN_MEAS, "z")).index(name)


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


def _closed_loop_sigmas(
    acl: np.ndarray, bcl: np.ndarray, c_out: np.ndarray, f_w0: float, band: bool = True
) -> Sigmas:
    if np.max(np.linalg.eigvals(acl).real) >= 0:
        raise ParameterError("the closed loop is unstable")
    p = linalg.solve_continuous_lyapunov(acl, -bcl @ bcl.T)
    var = np.einsum("ij,jk,ik->i", c_out, p, c_out)
    sd = np.sqrt(np.clip(var, 0.0, None))
    if not band:  # inside an optimization: the band integral is not needed there
        return Sigmas(
            float(sd[0]), float(sd[1]) / f_w0, float(sd[2]), float(sd[4]), math.nan, float(sd[3])
        )
    # band 0.1-1 Hz of ddz_b by integrating the PSD
    f = np.linspace(0.1, 1.0, 400)
    eye = np.eye(acl.shape[0])
    h = np.array([c_out[0] @ np.linalg.solve(2j * np.pi * fi * eye - acl, bcl[:, 0]) for fi in f])
    band_std = float(np.sqrt(np.trapezoid(2 * np.abs(h) ** 2, f)))
    return Sigmas(
        float(sd[0]), float(sd[1]) / f_w0, float(sd[2]), float(sd[4]), band_std, float(sd[3])
    )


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
            kvec[_meas_index(name)] = g
    # u = K (Cm x + Dm u) + k_int x_I  ->  u = (K Cm x + k_int x_I) / (1 - K Dm)
    denom = 1.0 - float(kvec @ m.d_meas_u)
    ku = (kvec @ m.c_meas) / denom
    if k_int == 0.0:
        acl = m.a + np.outer(m.bu[:, 0], ku)
        c_out = np.vstack([m.c_perf + np.outer(m.d_perf_u, ku), ku, m.c_force + m.d_force_u * ku])
        return _closed_loop_sigmas(acl, m.bn, c_out, m.f_w0, band)
    # the weak integral action: x_I' = z, augmented as one more state
    ki = k_int / denom
    zrow, zd = m.c_meas[_meas_index("z")], float(m.d_meas_u[_meas_index("z")])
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
    return _closed_loop_sigmas(acl, bcl, np.vstack([c_perf, u_row, c_force]), m.f_w0, band)


def cost(s: Sigmas, alpha_f: float) -> float:
    """Eq. (10) objective, with sigma_FW in N (alpha_F in (m/s^2)/N)."""
    return s.body_acc_std_mps2**2 + (alpha_f * s.wheel_load_std_rel) ** 2


def optimize_static(
    structure: str, alpha_f: float, model: DesignModel | None = None, x0: np.ndarray | None = None
) -> tuple[dict[str, float], Sigmas]:
    """Eq. (10) over static gains of ``structure`` (scaled gains in [-1, 1])."""
    if structure not in STRUCTURES:
        raise ParameterError(f"structure must be one of {sorted(STRUCTURES)}")
    m = model or design_model()
    names = STRUCTURES[structure]
    scale = np.array([SCALE[n] for n in names])

    def f(xs: np.ndarray) -> float:
        gains = dict(zip(names, xs * scale, strict=True))
        try:
            s = evaluate(gains, m, band=False)
        except ParameterError:
            return 1e6
        pen = (
            max(0.0, s.compression_std_m / SIGMA_Z_MAX - 1) ** 2
            + max(0.0, s.actuator_command_std_n / SIGMA_U_MAX - 1) ** 2
        )
        return cost(s, alpha_f) + 1e3 * pen

    start = np.zeros(len(names)) if x0 is None else x0
    best = optimize.minimize(
        f,
        start,
        method="Powell",
        bounds=[(-1, 1)] * len(names),
        options={"xtol": 1e-4, "ftol": 1e-10, "maxfev": 4000},
    )
    # Powell keeps the best point it saw; on a rugged boundary of the stable region that may
    # still be an unstable one, so fall back to the start (stable by construction, or zero)
    for cand in (best.x, start, np.zeros(len(names))):
        gains = {n: float(v) for n, v in zip(names, cand * scale, strict=True)}
        try:
            return gains, evaluate(gains, m)
        except ParameterError:
            continue
    raise ParameterError(f"no stable gains found for structure {structure!r}")


def free_h2(
    alpha_f: float,
    model: DesignModel | None = None,
    preview: bool = False,
    noise: float = 1e-4,
    iterations: int = 20,
) -> tuple[StateSpaceSystem, Sigmas]:
    """Free H2 synthesis of eq. (11); returns the controller (python-control StateSpace,
    measurements -> u) and the closed loop's sigma (from n only)."""
    import control

    m = model or design_model()
    meas = list(DESIGN_MEAS if preview else DESIGN_MEAS[:4])
    cm = m.c_meas[[_meas_index(k) for k in meas]]
    dm = m.d_meas_u[[_meas_index(k) for k in meas]]
    ny = len(meas)
    alpha_z, alpha_u = 1e-2, 1e-4  # small start; raised only while a constraint is violated
    result = None
    for _ in range(iterations):
        # outputs z = [ddz_b, alpha_F F_W/F_W0 ... in N: alpha_f * F_W / F_W0, alpha_z z, alpha_u u]
        cz = np.vstack(
            [m.c_perf[0], alpha_f * m.c_perf[1] / m.f_w0, alpha_z * m.c_perf[2], np.zeros(m.n)]
        )
        dzu = np.array(
            [
                [m.d_perf_u[0]],
                [alpha_f * m.d_perf_u[1] / m.f_w0],
                [alpha_z * m.d_perf_u[2]],
                [alpha_u],
            ]
        )
        # measurement noise scaled to each variable's unit
        nscale = np.array([1 / SCALE.get(k, 1.0) * 1000 for k in meas]) * noise
        b1 = np.hstack([m.bn, np.zeros((m.n, ny))])
        d21 = np.hstack([np.zeros((ny, 1)), np.diag(nscale)])
        b = np.hstack([b1, m.bu])
        c = np.vstack([cz, cm])
        d = np.block([[np.zeros((4, 1 + ny)), dzu], [d21, dm[:, None]]])
        plant = control.ss(m.a, b, c, d)
        k = control.h2syn(plant, ny, 1)
        s = _with_dynamic(m, k, cm, dm, band=False)
        result = (k, cm, dm)
        ok_z = s.compression_std_m <= SIGMA_Z_MAX * 1.001
        ok_u = s.actuator_command_std_n <= SIGMA_U_MAX * 1.001
        if ok_z and ok_u:
            break
        if not ok_z:
            alpha_z *= (s.compression_std_m / SIGMA_Z_MAX) ** 2
        if not ok_u:
            alpha_u *= (s.actuator_command_std_n / SIGMA_U_MAX) ** 2
    assert result is not None
    k, cm, dm = result
    return k, _with_dynamic(m, k, cm, dm)


def _with_dynamic(
    m: DesignModel, k: StateSpaceSystem, cm: np.ndarray, dm: np.ndarray, band: bool = True
) -> Sigmas:
    ak, bk, ck, dk = _abcd(k)
    nk = ak.shape[0]
    # u = Ck xk + Dk y, y = Cm x + Dm u  ->  u = (1 - Dk Dm)^-1 (Ck xk + Dk Cm x)
    denom = 1.0 - float(dk[0] @ dm)
    ux = (dk[0] @ cm) / denom
    uk = ck[0] / denom
    acl = np.block(
        [
            [m.a + np.outer(m.bu[:, 0], ux), np.outer(m.bu[:, 0], uk)],
            [bk @ cm + np.outer(bk @ dm, ux), ak + np.outer(bk @ dm, uk)],
        ]
    )
    bcl = np.vstack([m.bn, np.zeros((nk, 1))])
    u_row = np.concatenate([ux, uk])
    c_perf = np.hstack([m.c_perf, np.zeros((3, nk))]) + np.outer(m.d_perf_u, u_row)
    c_force = np.concatenate([m.c_force, np.zeros(nk)]) + m.d_force_u * u_row
    return _closed_loop_sigmas(acl, bcl, np.vstack([c_perf, u_row, c_force]), m.f_w0, band)


def pareto(kind: str, alphas: np.ndarray, ideal_actuator: bool = False) -> list[Sigmas]:
    """A line of Fig. 8: ``kind`` free | free_preview | state | skyhook | preview."""
    m = design_model(ideal_actuator)
    out = []
    x0 = None
    for a in alphas:
        if kind in ("free", "free_preview"):
            out.append(free_h2(float(a), m, preview=kind == "free_preview")[1])
        else:
            gains, s = optimize_static(kind, float(a), m, x0)
            names = STRUCTURES[kind]
            x0 = np.array([gains[n] / SCALE[n] for n in names])
            out.append(s)
    return out


def export_static(gains: dict[str, float], path: str) -> None:
    """A params file for the controller node (``--params-file`` or a scenario's nodes)."""
    import yaml

    params = {
        "controller": "static",
        **{("k_i" if k == "int_z" else f"k_{k}"): float(v) for k, v in gains.items()},
    }
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump({"/**": {"ros__parameters": params}}, fh, sort_keys=True)


def export_state_space(
    k: StateSpaceSystem, inputs: list[str], path: str, dt: float = SAMPLE_TIME_S
) -> None:
    """Discretize a continuous controller (ZOH at ``dt``) into the node's YAML format."""
    import yaml

    ak, bk, ck, dk = _abcd(k)
    ad, bd, cd, dd, _ = signal.cont2discrete((ak, bk, ck, dk), dt, method="zoh")
    data = {
        "state_space": {
            "a": ad.tolist(),
            "b": bd.tolist(),
            "c": cd.tolist(),
            "d": dd.tolist(),
            "inputs": list(inputs),
            "dt": dt,
        }
    }
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(data, fh)


def h2_norm(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """H2 norm of a strictly proper stable system, by the controllability Gramian."""
    p = linalg.solve_continuous_lyapunov(a, -b @ b.T)
    return float(math.sqrt(np.trace(c @ p @ c.T)))


#: the lines of Fig. 8 for the identified actuator (:func:`pareto` kinds)
LINES = ("free", "free_preview", "state", "skyhook", "preview")


def style_conflict_axes(ax: Any, title: str) -> None:
    """The axes of a conflict diagram (paper Fig. 8): labels, grid, legend, title."""
    ax.set_xlabel("sigma F_W / F_W0 [-]")
    ax.set_ylabel("sigma ddz_B [m/s^2]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title)


def plot_pareto(path: str, points: int = 8) -> dict[str, list[Sigmas]]:
    """Fig. 8: Pareto lines for the configurations, passive and the paper's HiL controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    alphas = np.logspace(-1, 2.3, points)
    lines: dict[str, list[Sigmas]] = {}
    fig, ax = plt.subplots(figsize=(7, 5.5))
    style = {"free": "-", "free_preview": "--", "state": "-.", "skyhook": "x", "preview": ":"}
    for ideal in (True, False):
        kinds = ("free", "free_preview") if ideal else LINES
        for kind in kinds:
            pts = pareto(kind, alphas, ideal_actuator=ideal)
            lines[f"{kind}{'_ideal' if ideal else ''}"] = pts
            ax.plot(
                [p.wheel_load_std_rel for p in pts],
                [p.body_acc_std_mps2 for p in pts],
                style[kind],
                color="0.6" if ideal else "k",
                label=f"{kind} ({'ideal' if ideal else 'identified'} actuator)",
            )
    m = design_model()
    p0 = evaluate({}, m)
    ph = evaluate(PAPER_PREVIEW_GAINS, m)
    ax.plot(
        p0.wheel_load_std_rel,
        p0.body_acc_std_mps2,
        "o",
        mfc="none",
        color="k",
        ms=9,
        label="passive",
    )
    ax.plot(
        ph.wheel_load_std_rel,
        ph.body_acc_std_mps2,
        "s",
        color="k",
        ms=8,
        label="paper's HiL controller",
    )
    style_conflict_axes(ax, "Pareto lines (cf. paper Fig. 8), road eq. (9) at 100 km/h")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return lines
