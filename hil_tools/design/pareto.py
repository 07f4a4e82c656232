"""The Pareto lines of the paper's conflict diagram (Fig. 8), computed, checked and drawn.

Every line is eq. (10) minimized under the limits of :class:`design.Limits` for a range of
alpha_F, on the design model (Fig. 7):

* ``free``, ``free_preview`` - the free H2 controller (eq. 11) with the mechanical states, and
  with the road's z_R, dz_R, ddz_R in addition, each for the identified actuator (eq. 8) and the
  ideal one (``*_ideal``, G_Act = 1);
* ``state`` - static feedback of z_B, dz_B, z_W, dz_W; ``skyhook`` - of dz_B alone;
  ``preview`` - the skyhook with static preview of eq. (12); identified actuator, gains in
  [-1, 1] scaled as in the paper.

alpha_F is refined where a line bends: a segment longer than :data:`MAX_SEGMENT` of the line's
span in the diagram gets a point at its alpha_F's geometric mean. The static lines are made
consistent: each point's optimization starts, among others, from every other point's gains, so
that no point is worse than a gain set the line already knows (the line is then monotone).

:func:`pareto_lines` gives the lines as a JSON-ready dict (``scripts/design_controller pareto
--json``); :func:`check_line` says whether a line is monotone and non-dominated;
:func:`plot_conflict` draws the diagram from that dict.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil_tools.design.model import (
    SCALE,
    STRUCTURES,
    DesignModel,
    Sigmas,
    cost,
    design_model,
    evaluate,
)
from hil_tools.design.synthesis import (
    DesignError,
    FreeDesign,
    Limits,
    StaticDesign,
    StaticProblem,
    free_h2,
    optimize_static,
)
from suspension_controller.control import PAPER_PREVIEW_GAINS

#: the lines of Fig. 8: name -> (kind, ideal actuator)
LINES: dict[str, tuple[str, bool]] = {
    "free_ideal": ("free", True),
    "free_preview_ideal": ("free_preview", True),
    "free": ("free", False),
    "free_preview": ("free_preview", False),
    "state": ("state", False),
    "skyhook": ("skyhook", False),
    "preview": ("preview", False),
}
#: which free line bounds which static line from below (the same or more measurements)
BOUNDED_BY = {"state": "free", "skyhook": "free", "preview": "free_preview"}
#: alpha_F range [m/s^2] and the first grid's size
ALPHA_RANGE = (0.1, 300.0)
INITIAL_POINTS = 9
MAX_POINTS = 41
#: a segment longer than this share of the line's span (diagonal, normalized axes) is refined
MAX_SEGMENT = 0.08
#: relative tolerance of the monotonicity and dominance checks
CHECK_RTOL = 1e-3


@dataclass
class Point:
    """One optimal design on a line."""

    alpha_f: float
    sigmas: Sigmas
    cost: float
    binding: tuple[str, ...]
    gains: dict[str, float] = field(default_factory=dict)  # static lines
    order: int = 0  # free lines: the controller's state count
    alpha_z: float = 0.0  # free lines: the weights of eq. (11)
    alpha_u: float = 0.0

    @property
    def x(self) -> float:
        return self.sigmas.wheel_load_std_rel

    @property
    def y(self) -> float:
        return self.sigmas.body_acc_std_mps2

    def as_dict(self) -> dict[str, Any]:
        s = self.sigmas
        out: dict[str, Any] = {
            "alpha_f": self.alpha_f,
            "body_acc_std_mps2": s.body_acc_std_mps2,
            "wheel_load_std_rel": s.wheel_load_std_rel,
            "compression_std_m": s.compression_std_m,
            "actuator_command_std_n": s.actuator_command_std_n,
            "actuator_force_std_n": s.actuator_force_std_n,
            "cost": self.cost,
            "binding": list(self.binding),
        }
        if self.gains:
            out["gains"] = self.gains
        else:
            out.update(order=self.order, alpha_z=self.alpha_z, alpha_u=self.alpha_u)
        return out


def _free_point(d: FreeDesign) -> Point:
    return Point(
        d.alpha_f, d.sigmas, d.cost, d.binding, order=d.order, alpha_z=d.alpha_z, alpha_u=d.alpha_u
    )


def _static_point(d: StaticDesign) -> Point:
    return Point(d.alpha_f, d.sigmas, d.cost, d.binding, gains=d.gains)


class _Line:
    """One line being computed: its points by alpha_F."""

    def __init__(self, kind: str, m: DesignModel, limits: Limits) -> None:
        self.kind, self.m, self.limits = kind, m, limits
        self.points: dict[float, Point] = {}

    def _nearest(self, a: float) -> Point | None:
        if not self.points:
            return None
        return self.points[min(self.points, key=lambda b: abs(math.log(b / a)))]

    def _scaled(self, p: Point) -> np.ndarray:
        return np.array([p.gains.get(n, 0.0) / SCALE[n] for n in STRUCTURES[self.kind]])

    def compute(self, a: float, extra: list[np.ndarray] | None = None) -> Point:
        near = self._nearest(a)
        if self.kind in ("free", "free_preview"):
            guess = (near.alpha_z, near.alpha_u) if near else None
            pt = _free_point(
                free_h2(a, self.m, self.kind == "free_preview", limits=self.limits, guess=guess)
            )
        else:
            starts = [self._scaled(near)] if near else []
            pt = _static_point(
                optimize_static(self.kind, a, self.m, [*starts, *(extra or [])], self.limits)
            )
        self.points[a] = pt
        return pt

    def sorted(self) -> list[Point]:
        return [self.points[a] for a in sorted(self.points)]

    def make_consistent(self, passes: int = 4) -> int:
        """Static lines: a point worse at its alpha_F than another point's gains is optimized
        again from those gains. Returns the number of points improved."""
        if self.kind in ("free", "free_preview"):
            return 0
        improved = 0
        for _ in range(passes):
            changed = False
            for a, p in sorted(self.points.items()):
                prob = StaticProblem(self.kind, a, self.m, self.limits)
                better = [
                    self._scaled(q)
                    for b, q in self.points.items()
                    if b != a and prob.feasible_cost(self._scaled(q)) < p.cost * (1 - 1e-9)
                ]
                if better:
                    new = _static_point(
                        optimize_static(self.kind, a, self.m, better, self.limits, 0)
                    )
                    if new.cost < p.cost:
                        self.points[a] = new
                        improved += 1
                        changed = True
            if not changed:
                break
        return improved

    def refine(self, max_points: int, max_segment: float) -> None:
        while len(self.points) < max_points:
            pts = self.sorted()
            xs, ys = np.array([p.x for p in pts]), np.array([p.y for p in pts])
            span_x, span_y = np.ptp(xs) or 1.0, np.ptp(ys) or 1.0
            seg = np.hypot(np.diff(xs) / span_x, np.diff(ys) / span_y) / math.sqrt(2)
            order = np.argsort(seg)[::-1]
            todo = [i for i in order if seg[i] > max_segment][: max_points - len(pts)]
            if not todo:
                return
            for i in todo:
                self.compute(math.sqrt(pts[i].alpha_f * pts[i + 1].alpha_f))


def compute_line(
    name: str,
    alpha_range: tuple[float, float] = ALPHA_RANGE,
    initial_points: int = INITIAL_POINTS,
    max_points: int = MAX_POINTS,
    max_segment: float = MAX_SEGMENT,
    limits: Limits | None = None,
) -> list[Point]:
    """Line ``name`` of :data:`LINES`, alpha_F refined where it bends, sorted by alpha_F."""
    if name not in LINES:
        raise DesignError(f"unknown Pareto line {name!r}; lines: {sorted(LINES)}")
    kind, ideal = LINES[name]
    line = _Line(kind, design_model(ideal), limits or Limits())
    for a in np.geomspace(*alpha_range, initial_points):
        line.compute(float(a))
    line.make_consistent()
    line.refine(max_points, max_segment)
    line.make_consistent()
    return line.sorted()


@dataclass(frozen=True)
class LineCheck:
    """What :func:`check_line` found: empty lists when the line is a Pareto line."""

    not_monotone: list[float]  # alpha_F where sigma_FW rises or sigma_acc falls with alpha_F
    dominated: list[float]  # alpha_F of points another point of the line dominates
    violations: list[float]  # alpha_F of points that break a limit
    loose: list[float]  # alpha_F of points far inside both limits that a weight still shapes

    @property
    def ok(self) -> bool:
        return not (self.not_monotone or self.dominated or self.violations)

    def as_dict(self) -> dict[str, Any]:
        return {**self.__dict__, "ok": self.ok}


def check_line(points: list[Point], limits: Limits | None = None) -> LineCheck:
    """Monotone in alpha_F, non-dominated, within the limits (to the design tolerance)."""
    lim = limits or Limits()
    pts = sorted(points, key=lambda p: p.alpha_f)
    bad_mono = [
        b.alpha_f
        for a, b in itertools.pairwise(pts)
        if b.x > a.x * (1 + CHECK_RTOL) or b.y < a.y * (1 - CHECK_RTOL)
    ]
    dominated = [
        p.alpha_f
        for p in pts
        if any(
            q.x <= p.x * (1 - CHECK_RTOL) and q.y <= p.y * (1 - CHECK_RTOL)
            for q in pts
            if q is not p
        )
    ]
    viol = [p.alpha_f for p in pts if lim.violation(p.sigmas) > CHECK_RTOL]
    loose = [p.alpha_f for p in pts if not p.binding and (p.alpha_z > 1e-5 or p.alpha_u > 1e-6)]
    return LineCheck(bad_mono, dominated, viol, loose)


def below(free: list[Point], static: list[Point], rtol: float = 2e-3) -> list[float]:
    """alpha_F of the static line's points that lie below the free line (interpolated at their
    sigma_FW, within the free line's range) by more than ``rtol``: none for a true free line."""
    fx = np.array([p.x for p in free])
    fy = np.array([p.y for p in free])
    order = np.argsort(fx)
    fx, fy = fx[order], fy[order]
    out = []
    for p in static:
        if fx[0] <= p.x <= fx[-1] and p.y < np.interp(p.x, fx, fy) * (1 - rtol):
            out.append(p.alpha_f)
    return out


def markers() -> dict[str, dict[str, Any]]:
    """Passive and the paper's HiL controller (eq. 12 gains) on the design model."""
    m = design_model()
    out = {}
    for name, gains in (("passive", {}), ("paper_hil", PAPER_PREVIEW_GAINS)):
        s = evaluate(gains, m)
        out[name] = {**s.as_dict(), "gains": dict(gains)}
    return out


def pareto_lines(
    names: tuple[str, ...] | None = None,
    alpha_range: tuple[float, float] = ALPHA_RANGE,
    initial_points: int = INITIAL_POINTS,
    max_points: int = MAX_POINTS,
) -> dict[str, Any]:
    """Every line of Fig. 8 with its points, checks and time, and the markers: the content of
    ``design_controller pareto --json``."""
    lim = Limits()
    lines: dict[str, Any] = {}
    computed: dict[str, list[Point]] = {}
    t_all = time.monotonic()
    for name in names or tuple(LINES):
        t0 = time.monotonic()
        pts = compute_line(name, alpha_range, initial_points, max_points, limits=lim)
        computed[name] = pts
        kind, ideal = LINES[name]
        lines[name] = {
            "kind": kind,
            "actuator": "ideal" if ideal else "identified",
            "seconds": round(time.monotonic() - t0, 2),
            "check": check_line(pts, lim).as_dict(),
            "points": [p.as_dict() for p in pts],
        }
    if "preview" in computed:
        # the paper's HiL gains are a point of eq. (12)'s structure: never better than the line
        lines["preview"]["worse_than_paper_gains"] = [
            p.alpha_f for p in computed["preview"] if p.cost > paper_gains_cost(p.alpha_f)
        ]
    for static, free in BOUNDED_BY.items():
        if static in computed and free in computed:
            lines[static]["below_free_line"] = below(computed[free], computed[static])
    return {
        "limits": {"sigma_z_m": lim.sigma_z_m, "sigma_u_n": lim.sigma_u_n},
        "alpha_range": list(alpha_range),
        "lines": lines,
        "markers": markers(),
        "seconds": round(time.monotonic() - t_all, 2),
    }


def paper_gains_cost(alpha_f: float) -> float:
    """Eq. (10) of the paper's HiL gains at ``alpha_f`` (design model, identified actuator)."""
    return cost(evaluate(PAPER_PREVIEW_GAINS), alpha_f)


#: drawing of each line: (line style, colour); grey for the ideal actuator as in the paper
STYLE = {
    "free_ideal": ("-", "0.6"),
    "free_preview_ideal": ("--", "0.6"),
    "free": ("-", "k"),
    "free_preview": ("--", "k"),
    "state": ("-.", "k"),
    "skyhook": ("x-", "tab:blue"),
    "preview": (":", "k"),
}
LABEL = {
    "free_ideal": "free H2 (ideal actuator)",
    "free_preview_ideal": "free H2 with preview (ideal actuator)",
    "free": "free H2",
    "free_preview": "free H2 with preview",
    "state": "static state feedback",
    "skyhook": "skyhook (dz_B)",
    "preview": "skyhook with static preview, eq. (12)",
}


def plot_conflict(ax: Any, data: dict[str, Any], lw: float = 1.2) -> None:
    """Draw the lines and markers of :func:`pareto_lines` ``data`` into ``ax``."""
    for name, line in data["lines"].items():
        ls, color = STYLE.get(name, ("-", "k"))
        pts = line["points"]
        ax.plot(
            [p["wheel_load_std_rel"] for p in pts],
            [p["body_acc_std_mps2"] for p in pts],
            ls,
            color=color,
            lw=lw,
            ms=4,
            label=LABEL.get(name, name),
        )
    mk = data["markers"]
    ax.plot(
        mk["passive"]["wheel_load_std_rel"],
        mk["passive"]["body_acc_std_mps2"],
        "o",
        mfc="none",
        color="k",
        ms=9,
        label="passive (design model)",
    )
    ax.plot(
        mk["paper_hil"]["wheel_load_std_rel"],
        mk["paper_hil"]["body_acc_std_mps2"],
        "s",
        color="k",
        ms=7,
        label="paper's HiL gains (design model)",
    )


def style_conflict_axes(ax: Any, title: str) -> None:
    """The axes of a conflict diagram (paper Fig. 8): labels, grid, legend, title."""
    ax.set_xlabel("sigma F_W / F_W0 [-]")
    ax.set_ylabel("sigma ddz_B [m/s^2]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title)
