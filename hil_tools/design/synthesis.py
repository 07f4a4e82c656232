"""Controller design of the paper's section 4: H2 synthesis, structured gain optimization of
eq. (10) under its limits, export to the controller node.

The design model is the paper's (Fig. 7): continuous time, road filter eq. (9) driven by
normalized white noise n, the quarter car with c_S, the actuator G_Act of eq. (8) (or ideal,
G_Act = 1), no rig, no sampling. Scaled units of the paper for structured gains: forces
1 000 N, velocities 0.1 m/s, distances 0.01 m (accelerations 10 m/s^2 by the same pattern).

* :func:`evaluate` - sigma of ddz_B, F_W/F_W0, z, u_Act (and the 0.1-1 Hz band) of a static
  gain set, by the continuous Lyapunov equation;
* :func:`free_h2` - the free H2-optimal dynamic controller of eq. (11) with a small
  measurement noise (``control.h2syn``); alpha_z and alpha_u are the Lagrange multipliers of
  eq. (10)'s limits, found by root finding so that a binding limit is met to
  :data:`LIMIT_RTOL` and a limit that does not bind has its weight at the floor;
* :func:`optimize_static` - eq. (10) over a structure (full state feedback, skyhook only,
  skyhook with static preview = eq. (12)), gains limited to [-1, 1] scaled, the limits as
  explicit constraints (SLSQP), several starts, never worse than the best feasible start.

The lines of Fig. 8 are :mod:`hil_tools.design.pareto`.
The command line ``scripts/design_controller`` is :mod:`hil_tools.design.command`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import linalg, optimize, signal

from hil_tools.design.model import (
    DESIGN_MEAS,
    SCALE,
    SIGMA_U_MAX,
    SIGMA_Z_MAX,
    STRUCTURES,
    DesignModel,
    Schur,
    Sigmas,
    StateSpaceSystem,
    UnstableError,
    abcd,
    closed_loop_gramian,
    closed_loop_sigmas,
    cost,
    design_model,
    evaluate,
    meas_index,
    static_feedback,
    static_loop,
)
from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError
from suspension_controller.control import PAPER_PREVIEW_GAINS

#: a binding limit is met to this relative tolerance: limit (1 - LIMIT_RTOL) <= sigma <= limit
LIMIT_RTOL = 0.001
#: the smallest weight alpha_u [1/N]: h2syn needs D12 of full rank (the identified actuator has
#: no feedthrough), and at this value alpha_u^2 sigma_u^2 is below 1e-8 of eq. (10)'s cost
ALPHA_U_FLOOR = 1e-7
#: a point's eq. (10) cost may exceed the best start's by this relative amount (round-off)
COST_RTOL = 1e-9


class DesignError(ParameterError):
    """A design that could not meet its limits or find a stable controller."""


@dataclass(frozen=True)
class Limits:
    """The constraints of eq. (10): sigma_z and sigma_u at most a third of the travel and of
    the actuator's force range."""

    sigma_z_m: float = SIGMA_Z_MAX
    sigma_u_n: float = SIGMA_U_MAX

    def violation(self, s: Sigmas) -> float:
        """The larger relative excess of a limit; 0 when both are met."""
        return max(
            0.0,
            s.compression_std_m / self.sigma_z_m - 1.0,
            s.actuator_command_std_n / self.sigma_u_n - 1.0,
        )

    def binding(self, s: Sigmas) -> tuple[str, ...]:
        """The limits ``s`` meets within :data:`LIMIT_RTOL` of their value ("z", "u")."""
        out = []
        if s.compression_std_m >= self.sigma_z_m * (1 - LIMIT_RTOL):
            out.append("z")
        if s.actuator_command_std_n >= self.sigma_u_n * (1 - LIMIT_RTOL):
            out.append("u")
        return tuple(out)


@dataclass(frozen=True)
class StaticDesign:
    """An optimized static gain set (eq. 10 over a structure).

    ``certificate`` is the best eq. (10) cost among the feasible starts (the paper's gains,
    passive, the warm starts, random stable ones): ``cost`` is never above it.
    """

    structure: str
    alpha_f: float
    gains: dict[str, float]
    sigmas: Sigmas
    cost: float
    binding: tuple[str, ...]
    certificate: float
    starts: int


def _scaled(structure: str) -> tuple[tuple[str, ...], np.ndarray]:
    names = STRUCTURES[structure]
    return names, np.array([SCALE[n] for n in names])


def paper_start(structure: str) -> np.ndarray:
    """The paper's HiL gains (eq. 12) on ``structure``'s measurements, scaled and clipped."""
    names, scale = _scaled(structure)
    x = np.array([PAPER_PREVIEW_GAINS.get(n, 0.0) / s for n, s in zip(names, scale, strict=True)])
    out: np.ndarray = np.clip(x, -1.0, 1.0)
    return out


@dataclass
class _Point:
    """One evaluated gain set of a :class:`StaticProblem`; the gradients are made on demand."""

    sigmas: Sigmas | float  # a float: the closed loop's largest eigenvalue real part (>= 0)
    acl: np.ndarray | None = None
    c_out: np.ndarray | None = None
    ku: np.ndarray | None = None
    denom: float = 1.0
    p: np.ndarray | None = None
    schur: Schur | None = None
    grad_objective: np.ndarray | None = None
    jac_slack: np.ndarray | None = None


def _d_sigma(d_var: np.ndarray, sigma: float) -> np.ndarray:
    """The derivative of ``sigma = sqrt(var)`` from var's; 0 where sigma is 0 (no gain on the
    output yet, as passive for u: sigma is not differentiable there, 0 is a subgradient)."""
    if sigma == 0.0:
        return np.zeros_like(d_var)
    out: np.ndarray = d_var / (2.0 * sigma)
    return out


class StaticProblem:
    """Eq. (10) over the scaled gains ``x`` of a structure, with the limits as constraints.

    An unstable ``x`` gets a cost and constraint values that grow with its largest closed-loop
    eigenvalue's real part, so that a search is led back into the stable region.

    The search gets exact gradients (:meth:`objective_grad`, :meth:`slack_jac`) for structures
    without integral action: with ``A_cl P + P A_cl^T + B B^T = 0`` and, for an output row
    ``c``, ``A_cl^T Q + Q A_cl + c^T c = 0``, the variance ``c P c^T`` changes with a gain
    ``g`` as ``2 c P dc^T + 2 dk^T P Q b_u``, where ``dk`` is the feedback row's derivative
    (``u = ku x``, ``A_cl = A + b_u ku``) and ``dc`` the output row's. That is one Schur form and
    three adjoint Lyapunov solves on it (objective, sigma_z, sigma_u) per gradient, where
    finite differences needed a full evaluation per gain. A structure with ``int_z`` is
    searched with SLSQP's finite differences."""

    UNSTABLE_COST = 1e3

    def __init__(self, structure: str, alpha_f: float, m: DesignModel, limits: Limits) -> None:
        self.names, self.scale = _scaled(structure)
        self.alpha_f, self.m, self.limits = alpha_f, m, limits
        self._cache: dict[bytes, _Point] = {}
        self.exact = "int_z" not in self.names
        if self.exact:
            self._rows = np.array([meas_index(n) for n in self.names])
            self._cm, self._dm = m.c_meas[self._rows], m.d_meas_u[self._rows]
            # the output rows' feedthrough of u (ddz_b, f_w, z, u, dF_Act: static_loop's rows)
            self._d = np.concatenate([m.d_perf_u, [1.0, m.d_force_u]])

    def gains(self, x: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, np.asarray(x) * self.scale, strict=True)}

    def _point(self, x: np.ndarray) -> _Point:
        key = np.asarray(x, dtype=float).tobytes()
        hit = self._cache.get(key)
        if hit is None:
            hit = self._evaluate(np.asarray(x, dtype=float))
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def _evaluate(self, x: np.ndarray) -> _Point:
        if not self.exact:
            try:
                return _Point(evaluate(self.gains(x), self.m, band=False))
            except UnstableError as exc:
                return _Point(exc.max_real)
        m = self.m
        kvec = np.zeros(len(DESIGN_MEAS) + 1)
        kvec[self._rows] = x * self.scale
        ku, denom = static_feedback(m, kvec)
        acl, c_out = static_loop(m, ku)
        try:
            s, p, schur = closed_loop_gramian(acl, m.bn, c_out, m.f_w0, band=False)
        except UnstableError as exc:
            return _Point(exc.max_real, acl=acl, ku=ku, denom=denom)
        return _Point(s, acl, c_out, ku, denom, p, schur)

    def sigmas(self, x: np.ndarray) -> Sigmas | float:
        """Sigma of ``x``, or the largest real part of the closed loop's eigenvalues (>= 0)."""
        return self._point(x).sigmas

    def objective(self, x: np.ndarray) -> float:
        s = self.sigmas(x)
        if isinstance(s, float):
            return self.UNSTABLE_COST * (1.0 + s)
        return cost(s, self.alpha_f)

    def slack(self, x: np.ndarray) -> np.ndarray:
        """Constraint values, >= 0 when met: 1 - sigma / limit for z and u."""
        s = self.sigmas(x)
        if isinstance(s, float):
            return np.array([-1.0 - s, -1.0 - s])
        return np.array(
            [
                1.0 - s.compression_std_m / self.limits.sigma_z_m,
                1.0 - s.actuator_command_std_n / self.limits.sigma_u_n,
            ]
        )

    def objective_grad(self, x: np.ndarray) -> np.ndarray:
        """The gradient of :meth:`objective` in ``x`` (structures without ``int_z``)."""
        pt = self._gradients(x)
        assert pt.grad_objective is not None
        return pt.grad_objective

    def slack_jac(self, x: np.ndarray) -> np.ndarray:
        """The Jacobian of :meth:`slack` in ``x``, shape (2, len(x))."""
        pt = self._gradients(x)
        assert pt.jac_slack is not None
        return pt.jac_slack

    def _gradients(self, x: np.ndarray) -> _Point:
        if not self.exact:
            raise DesignError("exact gradients are made for structures without int_z only")
        pt = self._point(x)
        if pt.grad_objective is not None:
            return pt
        m, bu = self.m, self.m.bu[:, 0]
        assert pt.ku is not None and pt.acl is not None
        # dku / dg_j for each gain g_j of the structure, as rows
        dk = (self._cm + np.outer(self._dm, pt.ku)) / pt.denom
        if isinstance(pt.sigmas, float):
            # the largest real part's derivative: Re (w^H b_u)(dk v) / (w^H v)
            lam, vl, vr = linalg.eig(pt.acl, left=True, right=True)
            i = int(np.argmax(lam.real))
            wh, v = vl[:, i].conj(), vr[:, i]
            d_max_real = np.real((wh @ bu) * (dk @ v) / (wh @ v)) * self.scale
            pt.grad_objective = self.UNSTABLE_COST * d_max_real
            pt.jac_slack = -np.vstack([d_max_real, d_max_real])
            return pt
        assert pt.p is not None and pt.schur is not None and pt.c_out is not None
        p, c, s = pt.p, pt.c_out, pt.sigmas
        own = 2.0 * self._d[:, None] * ((c @ p) @ dk.T)  # 2 d_i c_i P dk_j, shape (5, n_gains)
        pbu_rows = dk @ p  # dk_j P, to be dotted with Q b_u

        def through_a(weights: dict[int, float]) -> np.ndarray:
            rows = np.array([c[i] * math.sqrt(w) for i, w in weights.items()])
            q = pt.schur.lyap_adjoint(-(rows.T @ rows))  # type: ignore[union-attr]
            out: np.ndarray = 2.0 * pbu_rows @ (q @ bu)
            return out

        w_fw = (self.alpha_f / m.f_w0) ** 2
        d_cost = own[0] + w_fw * own[1] + through_a({0: 1.0, 1: w_fw})
        d_var_z = own[2] + through_a({2: 1.0})
        d_var_u = own[3] + through_a({3: 1.0})
        pt.grad_objective = d_cost * self.scale
        pt.jac_slack = (
            np.vstack(
                [
                    _d_sigma(d_var_z, s.compression_std_m) / -self.limits.sigma_z_m,
                    _d_sigma(d_var_u, s.actuator_command_std_n) / -self.limits.sigma_u_n,
                ]
            )
            * self.scale
        )
        return pt

    def feasible_cost(self, x: np.ndarray) -> float:
        """Eq. (10) of ``x`` when stable and within the limits (to LIMIT_RTOL/10), else inf."""
        s = self.sigmas(x)
        if isinstance(s, float) or self.limits.violation(s) > LIMIT_RTOL / 10:
            return math.inf
        return cost(s, self.alpha_f)

    def search(self, x0: np.ndarray) -> np.ndarray:
        res = optimize.minimize(
            self.objective,
            x0,
            method="SLSQP",
            jac=self.objective_grad if self.exact else None,
            bounds=[(-1.0, 1.0)] * len(self.names),
            constraints=[
                {"type": "ineq", "fun": self.slack}
                | ({"jac": self.slack_jac} if self.exact else {})
            ],
            options={"maxiter": 300, "ftol": 1e-12},
        )
        out: np.ndarray = np.clip(np.asarray(res.x, dtype=float), -1.0, 1.0)
        return out


def optimize_static(
    structure: str,
    alpha_f: float,
    model: DesignModel | None = None,
    starts: list[np.ndarray] | None = None,
    limits: Limits | None = None,
    random_starts: int = 4,
    seed: int = 0,
) -> StaticDesign:
    """Eq. (10) over static gains of ``structure`` (scaled gains in [-1, 1]), subject to the
    limits: SLSQP with the limits as explicit constraints, from several starts (passive, the
    paper's HiL gains on the structure, ``starts``, and ``random_starts`` stable random points);
    the result is the best feasible point found, never worse than a feasible start."""
    if structure not in STRUCTURES:
        raise ParameterError(f"structure must be one of {sorted(STRUCTURES)}")
    lim = limits or Limits()
    prob = StaticProblem(structure, alpha_f, model or design_model(), lim)
    n = len(prob.names)
    rng = np.random.default_rng(seed)
    cands = [np.zeros(n), paper_start(structure), *(np.asarray(x, float) for x in starts or [])]
    tries = 0
    while random_starts > 0 and tries < 50 * random_starts:
        tries += 1
        x = rng.uniform(-0.3, 0.3, n)
        if not isinstance(prob.sigmas(x), float):
            cands.append(x)
            random_starts -= 1
    certificate = min(prob.feasible_cost(x) for x in cands)
    best_x, best = None, math.inf
    for x0 in cands:
        for x in (x0, prob.search(x0)):
            c = prob.feasible_cost(x)
            if c < best:
                best_x, best = x, c
    if best_x is None:
        raise DesignError(
            f"{structure}, alpha_F {alpha_f:g}: no stable gains within the limits found"
        )
    gains = prob.gains(best_x)
    s = evaluate(gains, prob.m)
    return StaticDesign(structure, alpha_f, gains, s, best, lim.binding(s), certificate, len(cands))


@dataclass(frozen=True)
class FreeDesign:
    """The free H2 controller of eq. (11) for one alpha_F, with the weights alpha_z, alpha_u
    that make it the optimum of eq. (10) under the limits."""

    alpha_f: float
    preview: bool
    controller: StateSpaceSystem
    sigmas: Sigmas
    cost: float
    alpha_z: float
    alpha_u: float
    binding: tuple[str, ...]
    syntheses: int

    @property
    def order(self) -> int:
        return int(np.asarray(self.controller.A).shape[0])


class _FreeProblem:
    """``control.h2syn`` for eq. (11) at given weights, counted."""

    def __init__(
        self, m: DesignModel, alpha_f: float, preview: bool, noise: float, limits: Limits
    ) -> None:
        self.m, self.alpha_f, self.limits = m, alpha_f, limits
        self.meas = list(DESIGN_MEAS if preview else DESIGN_MEAS[:4])
        self.cm = m.c_meas[[meas_index(k) for k in self.meas]]
        self.dm = m.d_meas_u[[meas_index(k) for k in self.meas]]
        self.noise = noise
        self.count = 0

    def synthesize(self, alpha_z: float, alpha_u: float) -> tuple[StateSpaceSystem, Sigmas]:
        import control

        m, ny = self.m, len(self.meas)
        # outputs: ddz_b, alpha_F F_W / F_W0, alpha_z z, alpha_u u
        cz = np.vstack(
            [m.c_perf[0], self.alpha_f * m.c_perf[1] / m.f_w0, alpha_z * m.c_perf[2], np.zeros(m.n)]
        )
        dzu = np.array(
            [
                [m.d_perf_u[0]],
                [self.alpha_f * m.d_perf_u[1] / m.f_w0],
                [alpha_z * m.d_perf_u[2]],
                [alpha_u],
            ]
        )
        # measurement noise V_ny, scaled to each variable's unit
        nscale = np.array([1 / SCALE.get(k, 1.0) * 1000 for k in self.meas]) * self.noise
        b1 = np.hstack([m.bn, np.zeros((m.n, ny))])
        d21 = np.hstack([np.zeros((ny, 1)), np.diag(nscale)])
        plant = control.ss(
            m.a,
            np.hstack([b1, m.bu]),
            np.vstack([cz, self.cm]),
            np.block([[np.zeros((4, 1 + ny)), dzu], [d21, self.dm[:, None]]]),
        )
        self.count += 1
        k = control.h2syn(plant, ny, 1)
        return k, _with_dynamic(m, k, self.cm, self.dm, band=False)


def _decreasing_root(
    g: Callable[[float], float], t0: float, t_min: float, rtol: float
) -> tuple[float, bool]:
    """For ``g`` non-increasing in ``t`` (a log weight): the smallest ``t >= t_min`` with
    ``g(t) <= 0``, to ``-rtol <= g(t) <= 0`` (Illinois regula falsi on a bracket found from
    ``t0``). Returns ``(t, True)`` when ``g(t_min) <= 0`` already (the limit does not bind)."""
    g_min = g(t_min)
    if g_min <= 0:
        return t_min, True
    lo, g_lo = t_min, g_min  # infeasible end
    hi = max(t0, t_min + 1.0)
    g_hi = g(hi)
    while g_hi > 0:  # expand upwards
        lo, g_lo = hi, g_hi
        hi += 4.0
        if hi > t_min + 200:
            raise DesignError("no weight meets the limit")
        g_hi = g(hi)
    if g_hi >= -rtol:
        return hi, False
    side = 0
    for _ in range(100):
        t = hi - g_hi * (hi - lo) / (g_hi - g_lo)
        if not lo < t < hi:
            t = 0.5 * (lo + hi)
        g_t = g(t)
        if g_t <= 0:
            hi, g_hi = t, g_t
            if g_t >= -rtol:
                return hi, False
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            lo, g_lo = t, g_t
            if side == 1:
                g_hi *= 0.5
            side = 1
        if hi - lo < 1e-10:
            break
    return hi, False


def free_h2(
    alpha_f: float,
    model: DesignModel | None = None,
    preview: bool = False,
    noise: float = 1e-4,
    limits: Limits | None = None,
    guess: tuple[float, float] | None = None,
) -> FreeDesign:
    """The free H2-optimal controller for eq. (10) under the limits, by eq. (11).

    Eq. (11) is eq. (10)'s Lagrangian with the multipliers ``alpha_z^2`` and ``alpha_u^2``.
    For a linear controller the closed-loop variances are convex in the Youla parameter, so the
    weights that meet the Karush-Kuhn-Tucker conditions give eq. (10)'s optimum: each weight is
    either at its floor with its limit met, or its limit is met with equality (to
    :data:`LIMIT_RTOL`). Each sigma falls monotonically with its own weight, so the weights are
    found by root finding in log space, the alpha_z search nested in the alpha_u search where
    both limits bind. ``guess`` (alpha_z, alpha_u) warm-starts the search (a neighbouring
    alpha_F's weights)."""
    lim = limits or Limits()
    m = model or design_model()
    prob = _FreeProblem(m, alpha_f, preview, noise, lim)
    t_u0 = 2 * math.log(ALPHA_U_FLOOR)
    gz0, gu0 = guess or (1e-3, 1e-5)
    last: dict[str, Any] = {}

    def solve(lz: float, lu: float) -> Sigmas:
        az = math.exp(lz / 2) if lz > -math.inf else 0.0
        k, s = prob.synthesize(az, math.exp(lu / 2))
        last.update(k=k, s=s, az=az, au=math.exp(lu / 2))
        return s

    def inner(lu: float) -> float:
        """alpha_z for this alpha_u (log of alpha_z^2; -inf when the z limit does not bind)."""

        def g(lz: float) -> float:
            return solve(lz, lu).compression_std_m / lim.sigma_z_m - 1.0

        if g(-math.inf) <= 0:
            return -math.inf
        t_min = 2 * math.log(1e-6)
        t, _ = _decreasing_root(g, 2 * math.log(max(gz0, 1e-6)), t_min, LIMIT_RTOL)
        return t

    def u_excess(lu: float) -> float:
        lz = inner(lu)
        return solve(lz, lu).actuator_command_std_n / lim.sigma_u_n - 1.0

    lu, _ = _decreasing_root(u_excess, 2 * math.log(max(gu0, ALPHA_U_FLOOR)), t_u0, LIMIT_RTOL)
    s = solve(inner(lu), lu)
    return _free_design(m, prob, lim, alpha_f, preview, last, s)


def _free_design(
    m: DesignModel,
    prob: _FreeProblem,
    lim: Limits,
    alpha_f: float,
    preview: bool,
    last: dict[str, Any],
    s: Sigmas,
) -> FreeDesign:
    """The free design found (its last synthesis), checked against the limits."""
    if lim.violation(s) > LIMIT_RTOL / 10:
        raise DesignError(f"free H2, alpha_F {alpha_f:g}: the limits are not met ({s})")
    k = last["k"]
    full = _with_dynamic(m, k, prob.cm, prob.dm)
    return FreeDesign(
        alpha_f,
        preview,
        k,
        full,
        cost(full, alpha_f),
        last["az"],
        last["au"],
        lim.binding(full),
        prob.count,
    )


def _with_dynamic(
    m: DesignModel, k: StateSpaceSystem, cm: np.ndarray, dm: np.ndarray, band: bool = True
) -> Sigmas:
    ak, bk, ck, dk = abcd(k)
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
    return closed_loop_sigmas(acl, bcl, np.vstack([c_perf, u_row, c_force]), m.f_w0, band)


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

    ak, bk, ck, dk = abcd(k)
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
