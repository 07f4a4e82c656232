"""The node-graph figure (docs/_ext/graph_figure.py, drawn into the docs at every build): its
layout has every loop node once and one arrow per (topic, reader) pair of the wiring, the hil
mode's solid and the sim-only ones dashed; arrows start at their publisher's box and end at
their reader's, no two run along each other, and none cross; the drawing is deterministic and
the page names the file the build writes. Pure and fast (no ROS process)."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import pytest
from pathload import load

from hil_runtime import wiring

ROOT = Path(__file__).resolve().parents[1]


gf = load(ROOT / "docs" / "_ext" / "graph_figure.py")


@pytest.fixture(scope="module")
def layout() -> object:
    return gf.compute_layout("hil")


def _pairs(arrows: object, dashed: bool) -> list[tuple[str, str, str]]:
    return sorted((a.publisher, a.topic, a.reader) for a in arrows if a.dashed == dashed)


def test_one_solid_arrow_per_hil_hop_and_a_dashed_one_per_sim_only_hop(layout: object) -> None:
    hil, sim = set(wiring.hops("hil")), set(wiring.hops("sim"))
    assert _pairs(layout.arrows, dashed=False) == sorted(hil)
    assert _pairs(layout.arrows, dashed=True) == sorted(sim - hil)
    assert len(layout.arrows) == len(hil | sim)  # each pair once


def test_the_sim_mode_figure_dashes_the_hil_only_readers() -> None:
    sim_layout = gf.compute_layout("sim")
    hil, sim = set(wiring.hops("hil")), set(wiring.hops("sim"))
    assert _pairs(sim_layout.arrows, dashed=False) == sorted(sim)
    assert _pairs(sim_layout.arrows, dashed=True) == sorted(hil - sim)


def test_every_node_once_the_recorder_and_the_rig_controller(layout: object) -> None:
    kinds = [(b.kind, b.name) for b in layout.boxes]
    assert sorted(n for k, n in kinds if k == "node") == sorted(wiring.NODE_NAMES)
    assert [n for k, n in kinds if k == "recorder"] == [wiring.RECORDER.name]
    assert [k for k, _ in kinds].count("rig") == 1
    assert len({n for _, n in kinds}) == len(kinds)
    assert "/clock" in layout.note and wiring.RECORDER.name in layout.note


def _inside(box: object, point: tuple[float, float]) -> bool:
    x, y = point
    eps = 1e-9
    return abs(x - box.x) <= box.width / 2 + eps and abs(y - box.y) <= box.height / 2 + eps


def test_arrows_run_from_the_publishers_box_to_the_readers(layout: object) -> None:
    boxes = {b.name: b for b in layout.boxes}
    for a in layout.arrows:
        assert _inside(boxes[a.publisher], a.route[0]), a
        assert _inside(boxes[a.reader], a.route[-1]), a
    rig = next(b for b in layout.boxes if b.kind == "rig")
    start, end = layout.rig_link
    assert _inside(boxes[gf.RIG_NODE], start) and _inside(rig, end)
    assert gf.RIG_NODE in wiring.NODE_NAMES


def _runs(arrow: object) -> tuple[float, float, float]:
    (x0, _), (_, y), (x1, _), _ = arrow.route
    return min(x0, x1), max(x0, x1), y


def test_no_two_arrows_run_along_each_other_or_cross(layout: object) -> None:
    """Two horizontal runs at one height overlap nowhere, and no vertical leg of one arrow cuts
    the horizontal run of another (the real wiring has a crossing-free order)."""
    for a, b in itertools.combinations(layout.arrows, 2):
        (a0, a1, ya), (b0, b1, yb) = _runs(a), _runs(b)
        assert not (ya == yb and a0 < b1 and b0 < a1), (a.topic, b.topic)
        for leg, run in ((a, b), (b, a)):
            r0, r1, yr = _runs(run)
            for (x, y_box), (_, y_run) in (leg.route[:2], leg.route[2:][::-1]):
                low, high = sorted((y_box, y_run))
                assert not (r0 < x < r1 and low < yr < high), (leg.topic, run.topic)


def test_the_order_minimises_crossings_of_a_crossing_wiring() -> None:
    """a -> c and b -> d in the order a, b, c, d cross; the order found has no crossing."""
    order = gf.node_order(("a", "b", "c", "d"), [("a", "c"), ("b", "d")], "d")
    pos = {n: i for i, n in enumerate(order)}
    (a0, a1), (b0, b1) = (pos["a"], pos["c"]), (pos["b"], pos["d"])
    same_side = (a1 > a0) == (b1 > b0)
    lo_a, hi_a, lo_b, hi_b = min(a0, a1), max(a0, a1), min(b0, b1), max(b0, b1)
    assert not (same_side and (lo_a < lo_b < hi_a < hi_b or lo_b < lo_a < hi_b < hi_a))


def test_rendering_writes_the_same_svg_every_time(tmp_path: Path, layout: object) -> None:
    path = tmp_path / "sub" / "node_graph.svg"
    assert gf.write_figure(path, layout) is True
    data = path.read_bytes()
    assert data.startswith(b"<?xml") and b"<dc:date>" not in data
    text = data.decode("utf-8")
    for lk in wiring.LOOP:  # matplotlib keeps each text as a comment beside its paths
        assert lk.topic in text and lk.type_name in text
    assert gf.write_figure(path, gf.compute_layout("hil")) is False  # the same bytes
    assert path.read_bytes() == data


def test_rendering_a_png(tmp_path: Path, layout: object) -> None:
    path = tmp_path / "node_graph.png"
    gf.write_figure(path, layout)
    assert path.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_the_page_shows_the_file_the_build_writes() -> None:
    page = (ROOT / "docs" / "reference" / "topics.md").read_text(encoding="utf-8")
    target = Path(os.path.relpath(ROOT / "docs" / gf.FIGURE, ROOT / "docs" / "reference"))
    assert f"```{{figure}} {target.as_posix()}" in page
    conf = (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")
    assert '"graph_figure"' in conf
    ignored = (ROOT / ".gitignore").read_text(encoding="utf-8").splitlines()
    assert f"docs/{gf.FIGURE.parent.as_posix()}/" in ignored
