"""The node-graph figure of docs/reference/topics.md, drawn from the wiring at every build.

On ``builder-inited`` (before any page is read) :func:`write_figure` draws the loop of
``hil_runtime.wiring`` into ``docs/_generated/node_graph.svg`` (ignored by git, so a clean
clone makes it at its first build); the file is rewritten only when its bytes change, so an
unchanged figure does not make Sphinx read the page again.

:func:`compute_layout` is pure: the loop nodes as boxes on a row, in the order that lets the
arrows cross least (ties: wiring order), and one arrow per (topic, reader) pair, routed above
the row when it runs to the right and below when it runs to the left, at the lowest height
where it overlaps no other arrow of its side. Readers of another graph mode only are dashed.
The recorder (sim_clock) is a box with a note instead of its arrows: it publishes /clock,
which every loop node reads, and records every loop topic. :func:`render` draws a layout with
matplotlib (Agg, no pyplot state); the SVG is deterministic (fixed hash salt, no date).
"""

from __future__ import annotations

import io
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from hil_runtime import wiring
from hil_runtime.wiring import Link, NodeSpec

#: Where the figure is written, relative to the docs' source folder (the page's figure
#: directive names it).
FIGURE = Path("_generated") / "node_graph.svg"
#: The node that holds the rig link to the rig controller (test_rig_bridge's bridge).
RIG_NODE = "bridge"
#: Above this many loop nodes the order is the wiring's (the search tries every order).
MAX_SEARCHED_NODES = 8

BoxKind = Literal["node", "recorder", "rig"]
Point = tuple[float, float]


@dataclass(frozen=True)
class Geometry:
    """Sizes of the drawing, in drawing units (``inch_per_unit`` inches each)."""

    box_width: float = 2.5
    box_height: float = 0.8
    spacing: float = 3.6
    level_step: float = 0.78
    attach_out: float = 0.75
    attach_step: float = 0.28
    attach_min: float = 0.1
    label_band: float = 0.5
    rig_gap: float = 1.6
    inch_per_unit: float = 0.6


@dataclass(frozen=True)
class Box:
    """A box: a loop node, the recorder or the external rig controller (centre x, y)."""

    name: str
    kind: BoxKind
    x: float
    y: float
    width: float
    height: float
    label: str
    sublabel: str = ""


@dataclass(frozen=True)
class Arrow:
    """One loop topic from its publisher to one reader, as a route of 4 points."""

    topic: str
    type_name: str
    publisher: str
    reader: str
    #: the graph modes in which the reader reads the topic
    modes: tuple[str, ...]
    #: not read in the drawn mode
    dashed: bool
    #: +1: routed above the row (to the right), -1: below (to the left)
    side: int
    level: int
    route: tuple[Point, Point, Point, Point]


@dataclass(frozen=True)
class Layout:
    """What :func:`render` draws."""

    mode: str
    boxes: tuple[Box, ...]
    arrows: tuple[Arrow, ...]
    #: the rig link: from the rig node's box to the rig controller's
    rig_link: tuple[Point, Point]
    note: str
    #: x min, x max, y min, y max
    extent: tuple[float, float, float, float]
    geometry: Geometry


@dataclass(frozen=True)
class _Span:
    """An arrow's place on the row: from position ``lo`` to ``hi``, to the right or not."""

    lo: int
    hi: int
    forward: bool

    def overlaps(self, other: _Span) -> bool:
        """On the same side and over a common stretch (arrows meeting at a box do not)."""
        return self.forward == other.forward and self.lo < other.hi and other.lo < self.hi

    def crosses(self, other: _Span) -> bool:
        """On the same side, each with one end strictly inside the other's stretch."""
        if self.forward != other.forward:
            return False
        return self.lo < other.lo < self.hi < other.hi or other.lo < self.lo < other.hi < self.hi


def _span(pos: dict[str, int], publisher: str, reader: str) -> _Span:
    a, b = pos[publisher], pos[reader]
    return _Span(min(a, b), max(a, b), b > a)


def _rig_side(spans: list[_Span], at: int, count: int) -> tuple[str, int]:
    """Where the rig controller goes beside the rig node at position ``at`` of ``count``, and
    how many arrows its link crosses there."""
    if at == count - 1:
        return "right", 0
    if at == 0:
        return "left", 0
    over = sum(1 for s in spans if s.forward and s.lo < at < s.hi)
    under = sum(1 for s in spans if not s.forward and s.lo < at < s.hi)
    return ("below", under) if under <= over else ("above", over)


def node_order(
    names: tuple[str, ...], edges: list[tuple[str, str]], rig_node: str
) -> tuple[str, ...]:
    """The row's order: fewest crossings (arrows and the rig link), then the shortest arrows,
    then the rig node at the right end, then the wiring's order."""
    if len(names) > MAX_SEARCHED_NODES:
        return names

    def cost(order: tuple[str, ...]) -> tuple[int, int, bool]:
        pos = {n: i for i, n in enumerate(order)}
        spans = [_span(pos, a, b) for a, b in edges]
        crossings = sum(1 for s, t in itertools.combinations(spans, 2) if s.crosses(t))
        rig = _rig_side(spans, pos[rig_node], len(order))[1] if rig_node in pos else 0
        return crossings + rig, sum(s.hi - s.lo for s in spans), order[-1] != rig_node

    return min(itertools.permutations(names), key=cost)


def _levels(spans: list[_Span]) -> list[int]:
    """Each arrow's height (1, 2, ...): shortest first, each above every arrow of its side
    that it overlaps."""
    levels = [0] * len(spans)
    placed: list[int] = []
    for i in sorted(range(len(spans)), key=lambda k: (spans[k].hi - spans[k].lo, k)):
        under = [levels[j] for j in placed if spans[j].overlaps(spans[i])]
        levels[i] = 1 + max(under, default=0)
        placed.append(i)
    return levels


def _route(
    x_from: float, x_to: float, side: int, level: int, g: Geometry
) -> tuple[Point, Point, Point, Point]:
    """Up (or down) from the publisher's box, across, and down (up) into the reader's; the
    higher an arrow, the nearer its legs to the boxes' centres, so that nested arrows do not
    cross."""
    offset = max(g.attach_min, g.attach_out - (level - 1) * g.attach_step)
    direction = 1.0 if x_to > x_from else -1.0
    x0, x1 = x_from + direction * offset, x_to - direction * offset
    y0 = side * g.box_height / 2
    y1 = y0 + side * level * g.level_step
    return (x0, y0), (x0, y1), (x1, y1), (x1, y0)


def _arrows(
    loop: tuple[Link, ...], mode: str, xs: dict[str, float], g: Geometry
) -> tuple[Arrow, ...]:
    pairs = [(lk, r) for lk in loop for r in lk.readers]
    pos = {n: i for i, n in enumerate(sorted(xs, key=xs.__getitem__))}
    spans = [_span(pos, lk.publisher, r.node) for lk, r in pairs]
    arrows = []
    for (lk, r), span, level in zip(pairs, spans, _levels(spans), strict=True):
        side = 1 if span.forward else -1
        arrows.append(
            Arrow(
                topic=lk.topic,
                type_name=lk.type_name,
                publisher=lk.publisher,
                reader=r.node,
                modes=r.modes,
                dashed=mode not in r.modes,
                side=side,
                level=level,
                route=_route(xs[lk.publisher], xs[r.node], side, level, g),
            )
        )
    return tuple(arrows)


def _rig_box(node: Box, side: str, depth: float, g: Geometry) -> tuple[Box, tuple[Point, Point]]:
    """The rig controller beside the rig node (``depth``: beyond the arrows above or below)."""
    dx = {"right": 1.0, "left": -1.0}.get(side, 0.0)
    dy = {"above": 1.0, "below": -1.0}.get(side, 0.0)
    x = node.x + dx * (g.box_width + g.rig_gap)
    y = node.y + dy * depth
    box = Box("rig", "rig", x, y, g.box_width, g.box_height, "rig controller", "(rig link, UDP)")
    start = (node.x + dx * node.width / 2, node.y + dy * node.height / 2)
    end = (x - dx * box.width / 2, y - dy * box.height / 2)
    return box, (start, end)


def _note(recorder: NodeSpec, nodes: tuple[NodeSpec, ...], loop: tuple[Link, ...]) -> str:
    return (
        f"{recorder.name}, the recorder, publishes /clock, which all {len(nodes)} loop nodes\n"
        f"read, and records all {len(loop)} loop topics into the bag (arrows left out)"
    )


def _node_boxes(order: tuple[str, ...], nodes: tuple[NodeSpec, ...], g: Geometry) -> list[Box]:
    """The loop nodes on a row, with their package and real-time release offset."""
    specs = {n.name: n for n in nodes}
    return [
        Box(
            name,
            "node",
            i * g.spacing,
            0.0,
            g.box_width,
            g.box_height,
            name,
            f"{specs[name].package}, +{specs[name].release_offset_us:g} us",
        )
        for i, name in enumerate(order)
    ]


def compute_layout(
    mode: str = "hil",
    nodes: tuple[NodeSpec, ...] = wiring.NODES,
    loop: tuple[Link, ...] = wiring.LOOP,
    recorder: NodeSpec = wiring.RECORDER,
    g: Geometry = Geometry(),  # frozen: one default shared on purpose
) -> Layout:
    """The figure's boxes and arrows for graph mode ``mode`` (pure)."""
    edges = [(lk.publisher, r.node) for lk in loop for r in lk.readers]
    order = node_order(tuple(n.name for n in nodes), edges, RIG_NODE)
    boxes = _node_boxes(order, nodes, g)
    arrows = _arrows(loop, mode, {b.name: b.x for b in boxes}, g)
    top = max((a.level for a in arrows if a.side > 0), default=0) * g.level_step
    bottom = max((a.level for a in arrows if a.side < 0), default=0) * g.level_step
    y_rec = -(g.box_height + bottom + g.label_band + 0.5)
    link: tuple[Point, Point] = ((0.0, 0.0), (0.0, 0.0))
    if RIG_NODE in order:
        spans = [_span({n: i for i, n in enumerate(order)}, a, b) for a, b in edges]
        side = _rig_side(spans, order.index(RIG_NODE), len(order))[0]
        depth = (top if side == "above" else bottom) + g.label_band + g.box_height * 1.5
        rig, link = _rig_box(boxes[order.index(RIG_NODE)], side, depth, g)
        boxes.append(rig)
        y_rec = min(y_rec, rig.y - 1.5 * g.box_height)  # under the rig controller if it is low
    boxes.append(
        Box(
            recorder.name,
            "recorder",
            0.0,
            y_rec,
            g.box_width,
            g.box_height,
            recorder.name,
            f"{recorder.package}, recorder",
        )
    )
    note = _note(recorder, nodes, loop)
    return Layout(mode, tuple(boxes), arrows, link, note, _extent(boxes, top, g), g)


def _extent(boxes: list[Box], top: float, g: Geometry) -> tuple[float, float, float, float]:
    margin = 0.3
    x0 = min(b.x - b.width / 2 for b in boxes) - margin
    x1 = max(b.x + b.width / 2 for b in boxes) + margin
    y0 = min(b.y - b.height / 2 for b in boxes) - margin
    y1 = max(g.box_height / 2 + top + g.label_band, *(b.y + b.height / 2 for b in boxes))
    return x0, x1, y0, y1 + margin


_STYLE: dict[BoxKind, dict[str, Any]] = {
    "node": {"facecolor": "#e6eef8", "edgecolor": "#2f5d8c", "linestyle": "-"},
    "recorder": {"facecolor": "#f0f0f0", "edgecolor": "#707070", "linestyle": "-"},
    "rig": {"facecolor": "#fbecdc", "edgecolor": "#a85a1f", "linestyle": "--"},
}
_INK = {False: "#262626", True: "#7a7a7a"}


def _draw_box(ax: Any, box: Box) -> None:
    from matplotlib.patches import FancyBboxPatch

    ax.add_patch(
        FancyBboxPatch(
            (box.x - box.width / 2, box.y - box.height / 2),
            box.width,
            box.height,
            boxstyle="round,pad=0,rounding_size=0.12",
            linewidth=1.2,
            **_STYLE[box.kind],
        )
    )
    ax.text(
        box.x, box.y + 0.1, box.label, ha="center", va="center", fontsize=9.5, fontweight="bold"
    )
    ax.text(
        box.x, box.y - 0.2, box.sublabel, ha="center", va="center", fontsize=6.5, color="#505050"
    )


def _label(ax: Any, x: float, y: float, text: str, va: str, color: str, topic: bool) -> None:
    ax.text(
        x,
        y,
        text,
        ha="center",
        va=va,
        color=color,
        fontsize=9 if topic else 6.5,
        family="monospace" if topic else "DejaVu Sans",
        bbox={"facecolor": "white", "edgecolor": "none", "pad": 0.6},
    )


def _draw_arrow(ax: Any, arrow: Arrow) -> None:
    """The route, its head at the reader, and above it (below it for an arrow under the row)
    the topic over its type name (and the one mode it is read in, if only one)."""
    color = _INK[arrow.dashed]
    xs, ys = (list(c) for c in zip(*arrow.route, strict=True))
    head = 0.18 * arrow.side
    ax.plot(
        xs,
        [*ys[:-1], ys[-1] + head],
        color=color,
        linewidth=1.1,
        linestyle="--" if arrow.dashed else "-",
    )
    ax.annotate(
        "",
        xy=arrow.route[-1],
        xytext=(xs[-1], ys[-1] + head),
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.1, "shrinkA": 0, "shrinkB": 0},
    )
    only = f", {arrow.modes[0]} only" if len(arrow.modes) == 1 else ""
    x, y = (xs[1] + xs[2]) / 2, ys[1] + 0.04 * arrow.side
    if arrow.side > 0:
        _label(ax, x, y, arrow.type_name + only, "bottom", color, topic=False)
        _label(ax, x, y + 0.2, arrow.topic, "bottom", color, topic=True)
    else:
        _label(ax, x, y, arrow.topic, "top", color, topic=True)
        _label(ax, x, y - 0.24, arrow.type_name + only, "top", color, topic=False)


def _draw_rig_link(ax: Any, link: tuple[Point, Point]) -> None:
    (x0, y0), (x1, y1) = link
    ax.annotate(
        "",
        xy=(x1, y1),
        xytext=(x0, y0),
        arrowprops={
            "arrowstyle": "<|-|>",
            "color": "#a85a1f",
            "lw": 1.4,
            "shrinkA": 0,
            "shrinkB": 0,
        },
    )
    xm, ym = (x0 + x1) / 2, (y0 + y1) / 2
    ax.text(xm, ym + 0.08, "set-point", ha="center", va="bottom", fontsize=6.5, color="#a85a1f")
    ax.text(xm, ym - 0.08, "measured force", ha="center", va="top", fontsize=6.5, color="#a85a1f")


def _draw_legend(ax: Any, layout: Layout) -> None:
    from matplotlib.lines import Line2D

    modes = sorted({m for a in layout.arrows for m in a.modes} - {layout.mode})
    handles = [Line2D([], [], color=_INK[False], lw=1.1, label=f"read in {layout.mode} mode")]
    if any(a.dashed for a in layout.arrows):
        others = " or ".join(modes)
        handles.append(
            Line2D(
                [],
                [],
                color=_INK[True],
                lw=1.1,
                linestyle="--",
                label=f"read in {others} mode only",
            )
        )
    ax.legend(handles=handles, loc="lower right", fontsize=8, frameon=False)


def render(layout: Layout, fmt: Literal["svg", "png"] = "svg") -> bytes:
    """The figure of ``layout`` as SVG (or PNG) bytes: the same layout gives the same bytes."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x0, x1, y0, y1 = layout.extent
    scale = layout.geometry.inch_per_unit
    rc = {"svg.hashsalt": "airspring-hil", "svg.fonttype": "path", "font.family": "DejaVu Sans"}
    with matplotlib.rc_context(rc):
        fig = Figure(figsize=((x1 - x0) * scale, (y1 - y0) * scale))
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_axis_off()
        for arrow in layout.arrows:
            _draw_arrow(ax, arrow)
        for box in layout.boxes:
            _draw_box(ax, box)
        if any(b.kind == "rig" for b in layout.boxes):
            _draw_rig_link(ax, layout.rig_link)
        recorder = next(b for b in layout.boxes if b.kind == "recorder")
        ax.text(
            recorder.x + recorder.width / 2 + 0.3,
            recorder.y,
            layout.note,
            ha="left",
            va="center",
            fontsize=8,
            color="#404040",
        )
        _draw_legend(ax, layout)
        out = io.BytesIO()
        metadata = {"Date": None} if fmt == "svg" else {"Software": None}
        fig.savefig(out, format=fmt, metadata=metadata, dpi=150)
    return out.getvalue()


def write_figure(path: Path, layout: Layout | None = None) -> bool:
    """Write the figure to ``path`` (its suffix: svg or png) unless it holds these bytes
    already; whether it wrote."""
    fmt: Literal["svg", "png"] = "png" if path.suffix == ".png" else "svg"
    data = render(compute_layout() if layout is None else layout, fmt)
    if path.is_file() and path.read_bytes() == data:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return True


def _builder_inited(app: Any) -> None:
    write_figure(Path(app.srcdir) / FIGURE)


def setup(app: Any) -> dict[str, Any]:
    """The Sphinx extension: the figure is written before the pages are read."""
    app.connect("builder-inited", _builder_inited)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
