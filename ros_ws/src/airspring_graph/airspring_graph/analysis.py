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
import numpy.typing as npt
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
from suspension_controller.control import MEASUREMENTS, ControllerParams
from test_rig_bridge.rig import butterworth_coefficients

from .reference import GraphConfig

#: Outputs of the analysis (metric names of metrics.json where they exist).
ANALYSIS_OUTPUTS = ("ddz_b", "f_w", "z", "u_act", "z_b", "delta_f_act", "f_meas_dev")


@dataclass
class GraphLTI:
    """``S_k = A S_{k-1} + E r_{k-1} + E_next r_k``; ``y_k = Cy S_k`` for
    :data:`ANALYSIS_OUTPUTS` (the road node sends each sample with the next one, for the plant).
    """

    a: np.ndarray
    e: np.ndarray
    e_next: np.ndarray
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
            s = self.a @ s + self.e @ r_prev + self.e_next @ road[k]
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
            # S = A S z^-1 + E r z^-1 + E_next r  ->  S = (z I - A)^-1 (E + z E_next) r
            h[i] = self.cy @ np.linalg.solve(zi * eye - self.a, self.e + zi * self.e_next)
        return h


#: The road vector r, in order (the columns of E).
ROAD_VECTOR = ("z_r", "dz_r", "ddz_r")


@dataclass
class _TickMap:
    """The tick map ``S_k = A S_{k-1} + E r_{k-1} + E_next r_k`` under assembly.

    Attributes
    ----------
    a : np.ndarray
        ``A``, shape (ns, ns).
    e, e_next : np.ndarray
        ``E``, ``E_next``, shape (ns, 3); columns :data:`ROAD_VECTOR`.
    blocks : dict[str, slice]
        Where every block of ``S`` sits, by name.
    """

    a: np.ndarray
    e: np.ndarray
    e_next: np.ndarray
    blocks: dict[str, slice]

    @classmethod
    def empty(cls, sizes: list[tuple[str, int]]) -> _TickMap:
        """Zero ``A``, ``E`` for the blocks ``sizes`` (name, length), stacked in that order."""
        blocks: dict[str, slice] = {}
        pos = 0
        for name, n in sizes:
            blocks[name] = slice(pos, pos + n)
            pos += n
        nr = len(ROAD_VECTOR)
        return cls(np.zeros((pos, pos)), np.zeros((pos, nr)), np.zeros((pos, nr)), blocks)

    @property
    def ns(self) -> int:
        return int(self.a.shape[0])

    def col(self, name: str, i: int = 0) -> int:
        """Index of element ``i`` of block ``name`` in ``S``."""
        return int(self.blocks[name].start) + i

    def unit(self, name: str, i: int = 0) -> np.ndarray:
        """The row vector (ns,) that picks element ``i`` of block ``name`` out of ``S``."""
        v = np.zeros(self.ns)
        v[self.col(name, i)] = 1.0
        return v


def _add_plant(tm: _TickMap, qc: QuarterCar, f_src: str) -> None:
    """Plant x (4) and its outputs y (9, :data:`OUTPUT_NAMES`).

    As :class:`quarter_car_sim.cores.PlantCore`: ``x_k = Ad x_{k-1} + Bd [(r_{k-1} + r_k) / 2,
    F_{k-1}]``, ``y_k = C x_k + D [r_k, F_{k-1}]`` (r = z_R, dz_R), with ``F`` the block
    ``f_src`` of ``S``: the actuator force "f" (internal strut) or the rig's filtered force
    deviation "g" (HiL).
    """
    x, y, f = tm.blocks["x"], tm.blocks["y"], tm.col(f_src)
    road_b = 0.5 * qc.bd[:, 0:2]
    tm.a[x, x] = qc.ad
    tm.e[x, 0:2] = road_b
    tm.e_next[x, 0:2] = road_b
    tm.a[x, f] = qc.bd[:, 2]
    # y_k = C x_k + D [r_k, F_{k-1}]
    tm.a[y, x] = qc.c @ qc.ad
    tm.e[y, 0:2] = qc.c @ road_b
    tm.e_next[y, 0:2] = qc.c @ road_b + qc.d[:, 0:2]
    tm.a[y, f] = (qc.c @ qc.bd + qc.d)[:, 2]


def _measurements(tm: _TickMap) -> tuple[np.ndarray, np.ndarray]:
    """The controller's measurements :data:`MEASUREMENTS` of sample k-1,
    ``m_{k-1} = M S_{k-1} + R r_{k-1}``.

    Returns
    -------
    m_rows, m_road : np.ndarray
        ``M`` of shape (nm, ns) (from the plant outputs y) and ``R`` of shape (nm, 3) (the road
        preview), nm = len(MEASUREMENTS).
    """
    m_rows = np.zeros((len(MEASUREMENTS), tm.ns))
    m_road = np.zeros((len(MEASUREMENTS), len(ROAD_VECTOR)))
    for j, name in enumerate(MEASUREMENTS):
        if name in ROAD_VECTOR:
            m_road[j, ROAD_VECTOR.index(name)] = 1.0
        else:
            m_rows[j, tm.col("y", OUTPUT_NAMES.index(name))] = 1.0
    return m_rows, m_road


def _add_controller(tm: _TickMap, ctrl: ControllerParams, dt: float) -> None:
    """Controller integral I (1), state xc (nc) and output u (1) from the measurements of k-1.

    ``I_k = I_{k-1} + dt z_{k-1}``; ``xc_k = Ac xc_{k-1} + Bc m_{k-1}``;
    ``u_k = K m_{k-1} + k_I I_k + Cc xc_k + Dc m_{k-1}`` (no saturation).
    """
    m_rows, m_road = _measurements(tm)
    kvec = ctrl.gain_vector()
    i_col, xc, ss = tm.col("i"), tm.blocks["xc"], ctrl.state_space
    # left out when k_I = 0: it would be a mode at 1 that no output sees, and the stability
    # check would flag it
    if ctrl.k_i != 0.0:
        tm.a[i_col, i_col] = 1.0
        tm.a[i_col, tm.col("y", OUTPUT_NAMES.index("z"))] += dt
    u_row = kvec @ m_rows
    u_road = kvec @ m_road
    u_row = u_row + ctrl.k_i * tm.a[i_col]
    if ss is not None:
        sel = [MEASUREMENTS.index(n) for n in ss.inputs]
        ms, mr = m_rows[sel], m_road[sel]
        tm.a[xc, xc] = ss.a
        tm.a[xc] += ss.b @ ms
        tm.e[xc] += ss.b @ mr
        u_row = u_row + ss.c[0] @ tm.a[xc] + ss.d[0] @ ms
        u_road = u_road + ss.c[0] @ tm.e[xc] + ss.d[0] @ mr
    tm.a[tm.col("u")] = u_row
    tm.e[tm.col("u")] = u_road


def _add_actuator(tm: _TickMap, act: HydraulicActuator) -> None:
    """Actuator state xa (na) and force F (1).

    ``xa_k = Ad xa_{k-1} + Bd u_{k-1}``, ``F_k = Cd xa_k`` (the linear factors K_S K_AS).
    """
    xa, u = tm.blocks["xa"], tm.col("u")
    tm.a[xa, xa] = act.ad
    tm.a[xa, u] = act.bd[:, 0]
    tm.a[tm.col("f")] = act.cd[0] @ tm.a[xa]


def _add_rig_delay(tm: _TickMap, d_ticks: int) -> np.ndarray:
    """The rig's position control as a delay line dl (D, oldest first).

    The set-point ``z_{k-1}`` enters the line; the applied compression ``z_app_k`` is its oldest
    entry (``z_{k-1}`` itself for D = 0).

    Returns
    -------
    np.ndarray
        The row (ns,) with ``z_app_k = row @ S_{k-1}``.
    """
    z_cmd = tm.unit("y", OUTPUT_NAMES.index("z"))
    if d_ticks == 0:
        return z_cmd
    for i in range(d_ticks - 1):
        tm.a[tm.col("dl", i), tm.col("dl", i + 1)] = 1.0
    tm.a[tm.col("dl", d_ticks - 1)] = z_cmd
    return tm.unit("dl", 0)


def _add_rig_filter(
    tm: _TickMap, z_app: np.ndarray, c_spring: float, b: np.ndarray, a_f: np.ndarray
) -> None:
    """The rig's force filter: biquad states bq (2) and force deviation g = F_meas - F_0 (1).

    The deviation before the filter is ``c z_app + dF_Act_{k-1}``; the biquad (DF-II
    transposed, ``b``, ``a_f`` of shape (3,), normalized to ``a_f[0] = 1``) runs on it:
    ``g = b0 x + s1``, ``s1' = b1 x - a1 g + s2``, ``s2' = b2 x - a2 g``.
    """
    force = c_spring * z_app
    force[tm.col("f")] += 1.0
    g = b[0] * force + tm.unit("bq", 0)
    tm.a[tm.col("g")] = g
    tm.a[tm.col("bq", 0)] = b[1] * force - a_f[1] * g + tm.unit("bq", 1)
    tm.a[tm.col("bq", 1)] = b[2] * force - a_f[2] * g


def _add_link_delay(tm: _TickMap, n: int) -> None:
    """The rig link's latency budget as a delay line gl (``n``, oldest first) on the rig's
    feedback: ``gl_0`` of sample k is the deviation g of sample k - n, the feedback the bridge
    publishes at k (``bridge.rig_latency_ticks``; none for the virtual rig)."""
    for i in range(n - 1):
        tm.a[tm.col("gl", i), tm.col("gl", i + 1)] = 1.0
    if n:
        tm.a[tm.col("gl", n - 1), tm.col("g")] = 1.0


def _output_matrix(tm: _TickMap) -> np.ndarray:
    """``Cy`` of shape (len(ANALYSIS_OUTPUTS), ns): the outputs as elements of ``S_k``."""
    y = {n: OUTPUT_NAMES.index(n) for n in ("ddz_b", "f_w", "z", "z_b")}
    picks = {
        "ddz_b": ("y", y["ddz_b"]),
        "f_w": ("y", y["f_w"]),
        "z": ("y", y["z"]),
        "u_act": ("u", 0),
        "z_b": ("y", y["z_b"]),
        "delta_f_act": ("f", 0),
        "f_meas_dev": ("gl" if tm.blocks["gl"].stop > tm.blocks["gl"].start else "g", 0),
    }
    return np.array([tm.unit(*picks[name]) for name in ANALYSIS_OUTPUTS])


def graph_matrices(cfg: GraphConfig) -> GraphLTI:
    """Assemble the discrete tick map of the graph for ``cfg`` (linear configurations).

    State blocks of ``S_k``: plant x (4); plant outputs y (9); controller integral I (1) and
    state xc (nc); controller output u (1); actuator state xa (na) and force F (1); rig delay
    line (D, oldest first), biquad states (2), force deviation g = F_meas - F_0 (1).

    Raises
    ------
    ParameterError
        For a nonlinear spring or geometry, or an unstable closed loop.
    """
    if cfg.rig.spring != "linear" or not cfg.linear_geometry:
        raise ParameterError("the linear analysis needs the linear spring and geometry")
    dt = SAMPLE_TIME_S
    mode = StrutMode(cfg.mode)
    act = HydraulicActuator(ideal=cfg.ideal_actuator, dt=dt, g_act=cfg.g_act)
    ctrl = cfg.control()
    ss = ctrl.state_space
    d_ticks = cfg.rig.delay_ticks
    link = cfg.link_latency_ticks
    b, a_f = butterworth_coefficients(cfg.rig.filter_cutoff_hz, dt)
    tm = _TickMap.empty(
        [
            ("x", 4),
            ("y", len(OUTPUT_NAMES)),
            ("i", 1),
            ("xc", ss.a.shape[0] if ss is not None else 0),
            ("u", 1),
            ("xa", act.n_states),
            ("f", 1),
            ("dl", d_ticks),
            ("bq", 2),
            ("g", 1),
            ("gl", link),
        ]
    )
    f_src = "f" if mode is StrutMode.INTERNAL else ("gl" if link else "g")
    _add_plant(tm, QuarterCar(cfg.quarter_car, mode, dt), f_src)
    _add_controller(tm, ctrl, dt)
    _add_actuator(tm, act)
    z_app = _add_rig_delay(tm, d_ticks)
    _add_rig_filter(tm, z_app, cfg.rig.stiffness_n_per_m, b / a_f[0], a_f / a_f[0])
    _add_link_delay(tm, link)
    rho = max(abs(np.linalg.eigvals(tm.a)))
    if rho >= 1.0:
        msg = f"the closed loop is unstable (spectral radius {rho:.6f} >= 1)"
        raise ParameterError(msg)
    return GraphLTI(tm.a, tm.e, tm.e_next, _output_matrix(tm), ANALYSIS_OUTPUTS, dt)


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
    # r_k = C_r (Ad_r xr_{k-1} + L w_{k-1}): the next sample shares the road's noise
    big[:ns, ns:] = lti.e @ c_r + lti.e_next @ c_r @ ad_r
    big[ns:, ns:] = ad_r
    bw = np.zeros((ns + nr, nr))
    bw[:ns] = lti.e_next @ c_r @ l_r
    bw[ns:] = l_r
    p = linalg.solve_discrete_lyapunov(big, bw @ bw.T)
    cov = lti.cy @ p[:ns, :ns] @ lti.cy.T
    return {n: float(np.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(lti.names)}


def form_filter_response(f_hz: np.ndarray) -> np.ndarray:
    """``F_R,LP(j w)`` of eq. (9), shape (nf, 3): z_R, dz_R, ddz_R per unit white noise."""
    s = 2j * np.pi * np.asarray(f_hz)
    den = np.polyval(FORM_FILTER_DEN, s)
    base = FORM_FILTER_GAIN_M / den
    out: npt.NDArray[np.complex128] = np.stack([base, base * s, base * s**2], axis=1)
    return out


def response_to_noise(lti: GraphLTI, f_hz: np.ndarray) -> np.ndarray:
    """FRF from the normalized white noise n of eq. (9) to the outputs, shape (nf, ny)
    (the paper's Fig. 9: road model included)."""
    h = lti.frequency_response(f_hz)
    fr = form_filter_response(f_hz)
    out: npt.NDArray[np.complex128] = np.einsum("fyr,fr->fy", h, fr)
    return out


def model_band_std(lti: GraphLTI, output: str, f_lo: float, f_hi: float, n: int = 2000) -> float:
    """Standard deviation of an output within ``[f_lo, f_hi]`` Hz under eq. (9)'s road:
    ``sigma^2 = int 2 |H(j 2 pi f)|^2 df`` (one-sided, unit white noise)."""
    f = np.linspace(f_lo, f_hi, n)
    h = response_to_noise(lti, f)[:, lti.output_index(output)]
    return float(np.sqrt(np.trapezoid(2.0 * np.abs(h) ** 2, f)))
