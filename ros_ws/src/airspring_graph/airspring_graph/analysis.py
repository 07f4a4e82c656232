"""Linear analysis of the closed loop: the exact discrete system of the node graph, its
stationary standard deviations under the road of eq. (9) (discrete Lyapunov equation, no
simulation), frequency responses, and a vectorized simulation.

The graph's tick map is assembled here from the models' matrices, independently of the cores'
``step`` code: with ``S_k`` the stack of every internal state and every published output of
sample k,

    S_k = A S_{k-1} + E r_{k-1},      r = [z_R, dz_R, ddz_R] (the road published at k-1)

(see :func:`graph_matrices` for the blocks). It holds for the linear configurations: linear air
spring, linear actuator geometry, no saturation reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError
from quarter_car_sim.models.actuator import HydraulicActuator
from quarter_car_sim.models.quarter_car import OUTPUT_NAMES, QuarterCar, StrutMode
from quarter_car_sim.models.road import (
    FORM_FILTER_DEN,
    FORM_FILTER_GAIN_M,
    covariance_matched_discretization,
    white_noise_filter_road_matrices,
)
from test_rig_bridge.rig import butterworth_coefficients

from suspension_controller.control import MEASUREMENTS
from .reference import GraphConfig

#: Outputs of the analysis (metric names of metrics.json where they exist).
ANALYSIS_OUTPUTS = ("ddz_b", "f_w", "z", "u_act", "z_b", "delta_f_act", "f_meas_dev")


@dataclass
class GraphLTI:
    """``S_k = A S_{k-1} + E r_{k-1}``; ``y_k = Cy S_k`` for :data:`ANALYSIS_OUTPUTS`."""

    a: np.ndarray
    e: np.ndarray
    cy: np.ndarray
    names: tuple[str, ...]
    dt: float

    def output_index(self, name: str) -> int:
        return self.names.index(name)

    def simulate(self, road: np.ndarray) -> np.ndarray:
        """Outputs for samples 0..n-1 given the road samples ``road`` (n, 3); zero start.

        Vectorized over outputs; one matrix-vector product per sample.
        """
        n = road.shape[0]
        s = np.zeros(self.a.shape[0])
        out = np.empty((n, self.cy.shape[0]))
        r_prev = np.zeros(3)
        for k in range(n):
            s = self.a @ s + self.e @ r_prev
            out[k] = self.cy @ s
            r_prev = road[k]
        return out

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """``H(e^{j w dt})`` from the road vector ``r`` to the outputs, shape (nf, ny, 3).

        Includes the one-sample hand-over of the road (``S_k`` depends on ``r_{k-1}``).
        """
        z = np.exp(2j * np.pi * np.asarray(f_hz) * self.dt)
        eye = np.eye(self.a.shape[0])
        h = np.empty((z.size, self.cy.shape[0], 3), dtype=complex)
        for i, zi in enumerate(z):
            # S = A S z^-1 + E r z^-1  ->  S = (z I - A)^-1 E r
            h[i] = self.cy @ np.linalg.solve(zi * eye - self.a, self.e)
        return h


def graph_matrices(cfg: GraphConfig) -> GraphLTI:
    """Assemble the discrete tick map of the graph for ``cfg`` (linear configurations).

    State blocks of ``S_k``: plant x (4); plant outputs y (9); controller integral I (1) and
    state xc (nc); controller output u (1); actuator state xa (na) and force F (1); rig delay
    line (D, oldest first), biquad states (2), force deviation g = F_meas - F_0 (1).
    """
    if cfg.rig.spring != "linear" or not cfg.linear_geometry:
        raise ParameterError("the linear analysis needs the linear spring and geometry")
    dt = SAMPLE_TIME_S
    mode = StrutMode(cfg.mode)
    qc = QuarterCar(cfg.quarter_car, mode, dt)
    act = HydraulicActuator(ideal=cfg.ideal_actuator, dt=dt)
    ctrl = cfg.control()
    ss = ctrl.state_space
    nc = ss.a.shape[0] if ss is not None else 0
    na = act.n_states
    d_ticks = cfg.rig.delay_ticks
    b, a_f = butterworth_coefficients(cfg.rig.filter_cutoff_hz, dt)
    b = b / a_f[0]
    a_f = a_f / a_f[0]
    c_spring = cfg.rig.stiffness_n_per_m

    sizes = [
        ("x", 4),
        ("y", 9),
        ("i", 1),
        ("xc", nc),
        ("u", 1),
        ("xa", na),
        ("f", 1),
        ("dl", d_ticks),
        ("bq", 2),
        ("g", 1),
    ]
    idx: dict[str, slice] = {}
    pos = 0
    for name, n in sizes:
        idx[name] = slice(pos, pos + n)
        pos += n
    ns = pos
    A = np.zeros((ns, ns))
    E = np.zeros((ns, 3))

    def col(name: str, i: int = 0) -> int:
        return idx[name].start + i

    y_i = {n: i for i, n in enumerate(OUTPUT_NAMES)}
    # --- plant: x_k = Ad x_{k-1} + Bd [z_r, dz_r, f]_{k-1};  y_k = C x_k + D u_{k-1}
    f_src = "f" if mode is StrutMode.INTERNAL else "g"
    A[idx["x"], idx["x"]] = qc.ad
    E[idx["x"], 0:2] = qc.bd[:, 0:2]
    A[idx["x"], col(f_src)] = qc.bd[:, 2]
    # y_k = C (Ad x + Bd u) + D u
    A[idx["y"], idx["x"]] = qc.c @ qc.ad
    E[idx["y"], 0:2] = (qc.c @ qc.bd + qc.d)[:, 0:2]
    A[idx["y"], col(f_src)] = (qc.c @ qc.bd + qc.d)[:, 2]
    # --- controller: m_{k-1} from y_{k-1} and r_{k-1}
    m_rows = np.zeros((len(MEASUREMENTS), ns))
    m_road = np.zeros((len(MEASUREMENTS), 3))
    for j, name in enumerate(MEASUREMENTS):
        if name in ("z_r", "dz_r", "ddz_r"):
            m_road[j, ("z_r", "dz_r", "ddz_r").index(name)] = 1.0
        else:
            m_rows[j, col("y", y_i[name])] = 1.0
    kvec = ctrl.gain_vector()
    # I_k = I_{k-1} + dt z_{k-1} (left out when k_I = 0: it would be a mode at 1 that no
    # output sees, and the stability check would flag it)
    if ctrl.k_i != 0.0:
        A[col("i"), col("i")] = 1.0
        A[col("i"), col("y", y_i["z"])] += dt
    u_row = kvec @ m_rows
    u_road = kvec @ m_road
    u_row = u_row + ctrl.k_i * A[col("i")]
    if ss is not None:
        sel = [MEASUREMENTS.index(n) for n in ss.inputs]
        ms, mr = m_rows[sel], m_road[sel]
        A[idx["xc"], idx["xc"]] = ss.a
        A[idx["xc"]] += ss.b @ ms
        E[idx["xc"]] += ss.b @ mr
        u_row = u_row + ss.c[0] @ A[idx["xc"]] + ss.d[0] @ ms
        u_road = u_road + ss.c[0] @ E[idx["xc"]] + ss.d[0] @ mr
    A[col("u")] = u_row
    E[col("u")] = u_road
    # --- actuator: xa_k = Ad xa_{k-1} + Bd u_{k-1};  F_k = Cd xa_k (linear factors K_S K_AS)
    A[idx["xa"], idx["xa"]] = act.ad
    A[idx["xa"], col("u")] = act.bd[:, 0]
    A[col("f")] = act.cd[0] @ A[idx["xa"]]
    # --- rig: set-point z_{k-1} enters the delay line; z_app_k is its oldest entry
    z_cmd = np.zeros(ns)
    z_cmd[col("y", y_i["z"])] = 1.0
    if d_ticks > 0:
        z_app = np.zeros(ns)
        z_app[col("dl", 0)] = 1.0
        for i in range(d_ticks - 1):
            A[col("dl", i), col("dl", i + 1)] = 1.0
        A[col("dl", d_ticks - 1)] = z_cmd
    else:
        z_app = z_cmd
    # force deviation before the filter: c z_app + dF_Act_{k-1}
    force = c_spring * z_app
    force[col("f")] += 1.0
    # biquad (DF-II transposed) on the deviation: g = b0 x + s1; s1' = b1 x - a1 g + s2;
    # s2' = b2 x - a2 g
    s1 = np.zeros(ns)
    s1[col("bq", 0)] = 1.0
    s2 = np.zeros(ns)
    s2[col("bq", 1)] = 1.0
    g = b[0] * force + s1
    A[col("g")] = g
    A[col("bq", 0)] = b[1] * force - a_f[1] * g + s2
    A[col("bq", 1)] = b[2] * force - a_f[2] * g
    # --- outputs
    names = ANALYSIS_OUTPUTS
    cy = np.zeros((len(names), ns))
    cy[0, col("y", y_i["ddz_b"])] = 1.0
    cy[1, col("y", y_i["f_w"])] = 1.0
    cy[2, col("y", y_i["z"])] = 1.0
    cy[3, col("u")] = 1.0
    cy[4, col("y", y_i["z_b"])] = 1.0
    cy[5, col("f")] = 1.0
    cy[6, col("g")] = 1.0
    rho = max(abs(np.linalg.eigvals(A)))
    if rho >= 1.0:
        msg = f"the closed loop is unstable (spectral radius {rho:.6f} >= 1)"
        raise ParameterError(msg)
    return GraphLTI(A, E, cy, names, dt)


def road_model_discrete(dt: float = SAMPLE_TIME_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (9) discretized as the road node draws it: ``x' = Ad x + L w``, ``r = C x``."""
    a, b, c = white_noise_filter_road_matrices(FORM_FILTER_GAIN_M, FORM_FILTER_DEN)
    ad, l_fac = covariance_matched_discretization(a, b, dt)
    return ad, l_fac, c


def stationary_std(lti: GraphLTI) -> dict[str, float]:
    """Standard deviations of the outputs under the road of eq. (9), by the discrete
    Lyapunov equation of the graph augmented with the road filter."""
    ad_r, l_r, c_r = road_model_discrete(lti.dt)
    ns, nr = lti.a.shape[0], ad_r.shape[0]
    big = np.zeros((ns + nr, ns + nr))
    big[:ns, :ns] = lti.a
    big[:ns, ns:] = lti.e @ c_r
    big[ns:, ns:] = ad_r
    bw = np.zeros((ns + nr, nr))
    bw[ns:] = l_r
    p = linalg.solve_discrete_lyapunov(big, bw @ bw.T)
    cov = lti.cy @ p[:ns, :ns] @ lti.cy.T
    return {n: float(np.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(lti.names)}


def form_filter_response(f_hz: np.ndarray) -> np.ndarray:
    """``F_R,LP(j w)`` of eq. (9), shape (nf, 3): z_R, dz_R, ddz_R per unit white noise."""
    s = 2j * np.pi * np.asarray(f_hz)
    den = np.polyval(FORM_FILTER_DEN, s)
    base = FORM_FILTER_GAIN_M / den
    return np.stack([base, base * s, base * s**2], axis=1)


def response_to_noise(lti: GraphLTI, f_hz: np.ndarray) -> np.ndarray:
    """FRF from the normalized white noise n of eq. (9) to the outputs, shape (nf, ny)
    (the paper's Fig. 9: road model included)."""
    h = lti.frequency_response(f_hz)
    fr = form_filter_response(f_hz)
    return np.einsum("fyr,fr->fy", h, fr)


def model_band_std(lti: GraphLTI, output: str, f_lo: float, f_hi: float, n: int = 2000) -> float:
    """Standard deviation of an output within ``[f_lo, f_hi]`` Hz under eq. (9)'s road:
    ``sigma^2 = int 2 |H(j 2 pi f)|^2 df`` (one-sided, unit white noise)."""
    f = np.linspace(f_lo, f_hi, n)
    h = response_to_noise(lti, f)[:, lti.output_index(output)]
    return float(np.sqrt(np.trapezoid(2.0 * np.abs(h) ** 2, f)))
