"""The Pareto lines of Fig. 8: every line of the paper, each a true Pareto line (monotone,
non-dominated, within the limits), the free lines below the static ones with the same
measurements, refined where they bend, written as JSON by the command line."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil_tools.design.model import Sigmas
from hil_tools.design.pareto import (
    BOUNDED_BY,
    LINES,
    Point,
    below,
    check_line,
    pareto_lines,
)

#: every test of the module on one pytest-xdist worker (scripts/test: --dist loadgroup), so
#: that the module's lines are computed once
pytestmark = pytest.mark.xdist_group("pareto")

#: a coarser grid than the default, for the test's time; the checks are the same
GRID: dict[str, Any] = {"initial_points": 6, "max_points": 14}


@pytest.fixture(scope="module")
def data() -> dict[str, Any]:
    return pareto_lines(**GRID)


def _pts(line: dict[str, Any]) -> list[dict[str, Any]]:
    return list(line["points"])


def test_every_line_of_the_papers_figure_is_there(data: dict[str, Any]) -> None:
    assert set(data["lines"]) == set(LINES)
    assert {"passive", "paper_hil"} <= set(data["markers"])
    for name, line in data["lines"].items():
        assert len(line["points"]) >= GRID["initial_points"], name
        for p in line["points"]:
            assert {
                "alpha_f",
                "body_acc_std_mps2",
                "wheel_load_std_rel",
                "compression_std_m",
                "actuator_command_std_n",
                "binding",
                "cost",
            } <= set(p)
            assert ("gains" in p) == (line["kind"] not in ("free", "free_preview"))
            assert ("order" in p) == (line["kind"] in ("free", "free_preview"))


@pytest.mark.parametrize("name", list(LINES))
def test_each_line_is_monotone_non_dominated_and_within_the_limits(
    data: dict[str, Any], name: str
) -> None:
    check = data["lines"][name]["check"]
    assert check["ok"], check
    pts = _pts(data["lines"][name])
    x = np.array([p["wheel_load_std_rel"] for p in pts])
    y = np.array([p["body_acc_std_mps2"] for p in pts])
    # by increasing alpha_F from the bottom right to the top left, as the paper says
    assert x[0] > x[-1] and y[0] < y[-1]
    lim = data["limits"]
    for p in pts:
        assert p["compression_std_m"] <= lim["sigma_z_m"] * (1 + 1e-3)
        assert p["actuator_command_std_n"] <= lim["sigma_u_n"] * (1 + 1e-3)


def test_the_preview_line_beats_the_papers_gains_at_every_point(data: dict[str, Any]) -> None:
    assert data["lines"]["preview"]["worse_than_paper_gains"] == []
    paper = data["markers"]["paper_hil"]
    for p in _pts(data["lines"]["preview"]):
        a = p["alpha_f"]
        paper_cost = paper["body_acc_std_mps2"] ** 2 + (a * paper["wheel_load_std_rel"]) ** 2
        assert p["cost"] <= paper_cost * (1 + 1e-9), a


@pytest.mark.parametrize("static", list(BOUNDED_BY))
def test_free_line_is_at_or_below_the_static_line_with_the_same_measurements(
    data: dict[str, Any], static: str
) -> None:
    assert data["lines"][static]["below_free_line"] == []
    # the check can fail: points 3 % under the free line are caught
    free = [_point(p) for p in _pts(data["lines"][BOUNDED_BY[static]])]
    under = [_point(p, dy=0.97) for p in _pts(data["lines"][BOUNDED_BY[static]])]
    assert below(free, under) == [p.alpha_f for p in under]


def _point(p: dict[str, Any], dy: float = 1.0) -> Point:
    s = Sigmas(
        p["body_acc_std_mps2"] * dy,
        p["wheel_load_std_rel"],
        p["compression_std_m"],
        p["actuator_force_std_n"],
        math.nan,
        p["actuator_command_std_n"],
    )
    return Point(p["alpha_f"], s, p["cost"], tuple(p["binding"]))


def test_the_check_finds_a_dominated_and_a_non_monotone_point(data: dict[str, Any]) -> None:
    pts = [_point(p) for p in _pts(data["lines"]["free"])]
    assert check_line(pts).ok
    worse = list(pts)
    i = len(worse) // 2
    q = worse[i]
    worse[i] = Point(q.alpha_f, Sigmas(q.y * 1.2, q.x * 1.2, 0.0, 0.0, 0.0, 0.0), q.cost, ())
    c = check_line(worse)
    assert not c.ok and q.alpha_f in c.dominated and c.not_monotone


def test_the_ideal_actuator_reaches_a_lower_wheel_load_and_the_same_comfort(
    data: dict[str, Any],
) -> None:
    """The paper (section 4): the actuator's dynamics raise the minimal wheel-load fluctuation
    (its variance comes from the wheel's 10 Hz mode), not the body acceleration (1 Hz)."""
    lines = data["lines"]
    min_x = {n: min(p["wheel_load_std_rel"] for p in _pts(lines[n])) for n in lines}
    assert min_x["free_ideal"] < min_x["free"]
    assert min_x["free_preview_ideal"] < min_x["free_preview"]


def test_alpha_f_is_refined_where_the_line_bends(data: dict[str, Any]) -> None:
    """A segment of a line is at most MAX_SEGMENT of the line's span unless the point budget
    ran out; the refined points are not on the first grid (the module's lines, computed once)."""
    pts = _pts(data["lines"]["state"])
    lo, hi = data["alpha_range"]
    grid = set(np.round(np.geomspace(lo, hi, GRID["initial_points"]), 9))
    extra = [p for p in pts if round(p["alpha_f"], 9) not in grid]
    assert extra
    x = np.array([p["wheel_load_std_rel"] for p in pts])
    y = np.array([p["body_acc_std_mps2"] for p in pts])
    seg = np.hypot(np.diff(x) / np.ptp(x), np.diff(y) / np.ptp(y)) / math.sqrt(2)
    assert len(pts) == GRID["max_points"] or seg.max() <= 0.08


def test_cli_pareto_writes_every_line_as_json(tmp_path: Path) -> None:
    from hil_tools.design.command import main

    f = tmp_path / "pareto.json"
    png = tmp_path / "pareto.png"
    rc = main(
        [
            "pareto",
            "--json",
            str(f),
            "--out",
            str(png),
            "--line",
            "skyhook",
            "--line",
            "free",
            "--points",
            "4",
            "--max-points",
            "6",
        ]
    )
    assert rc == 0
    out = json.loads(f.read_text())
    assert set(out["lines"]) == {"skyhook", "free"}
    assert out["lines"]["skyhook"]["below_free_line"] == []
    assert png.stat().st_size > 1000
    with pytest.raises(SystemExit) as exc:
        main(["pareto", "--line", "nonsense"])
    assert exc.value.code == 2


@pytest.mark.parametrize(
    ("lower", "upper"),
    [("free_preview", "free"), ("free_ideal", "free"), ("free_preview_ideal", "free_preview")],
)
def test_more_measurements_or_a_better_actuator_are_not_worse(
    data: dict[str, Any], lower: str, upper: str
) -> None:
    """The preview's road measurements, or the ideal actuator, can only move a free line down
    (the paper: the preview lines are hardly to be seen beside the others)."""
    low = [_point(p) for p in _pts(data["lines"][lower])]
    up = [_point(p) for p in _pts(data["lines"][upper])]
    assert below(low, up) == []
