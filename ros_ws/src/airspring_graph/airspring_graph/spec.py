"""The graph specification: every node's parameter table and the wiring, in one place.

The tables live beside the models they configure (``quarter_car_sim.params``,
``suspension_controller.params``, ``test_rig_bridge.params``) and the wiring in
``hil_runtime.wiring``; this module puts them together: the full table of each node (the
loop parameters every node shares, then its own), the validation of a run's parameters, the
loop cores built from them (the same objects the nodes run), and the reference's tables.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from hil_runtime import wiring
from hil_runtime.loopcore import LoopCore
from hil_runtime.params import LOOP, SIM_CLOCK, Param, ParamTable, Value
from quarter_car_sim.cores import ActuatorLoop, RoadLoop, plant_loop
from quarter_car_sim.models import ParameterError
from quarter_car_sim.params import ACTUATOR, PLANT, ROAD, actuator_config, road_config
from suspension_controller.control import ControllerLoop
from suspension_controller.params import CONTROLLER, controller_config, controller_table
from test_rig_bridge.loop import BridgeLoop
from test_rig_bridge.params import BRIDGE, rig_config

#: Each node's own parameters (without the shared :data:`~hil_runtime.params.LOOP`).
OWN_TABLES: dict[str, ParamTable] = {
    "road_preview": ROAD,
    "plant": PLANT,
    "actuator_valve": ACTUATOR,
    "controller": CONTROLLER,
    "bridge": BRIDGE,
}
if set(OWN_TABLES) != set(wiring.NODE_NAMES):  # pragma: no cover - a wiring/table mismatch
    raise ParameterError(f"parameter tables {sorted(OWN_TABLES)} != nodes {wiring.NODE_NAMES}")

#: Parameters the orchestrator sets from a scenario's top-level fields, per node.
ORCHESTRATED: dict[str, tuple[str, ...]] = {
    **{n: ("clock_mode", "end_tick", "schedule") for n in wiring.NODE_NAMES},
    "plant": ("clock_mode", "end_tick", "schedule", "mode"),
}


def table(node: str, given: Mapping[str, Any] | None = None) -> ParamTable:
    """The full parameter table of ``node``: the loop's shared parameters, then its own; for
    the controller with a ``plugin`` in ``given``, also the plugin's ``params.NAME``."""
    if node == wiring.RECORDER.name:
        return SIM_CLOCK
    if node not in OWN_TABLES:
        raise ParameterError(f"unknown node {node!r}; nodes: {sorted(OWN_TABLES)}")
    own = controller_table(given or {}) if node == "controller" else OWN_TABLES[node]
    return ParamTable(node, LOOP.params + own.params)


def resolve(node: str, given: Mapping[str, Any]) -> dict[str, Value]:
    """Every parameter of ``node``: ``given`` validated, the rest defaulted."""
    return table(node, given).resolve(given)


def resolve_graph(nodes: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Value]]:
    """Every parameter of every loop node (``nodes``: the given ones, by node)."""
    unknown = sorted(set(nodes) - set(wiring.NODE_NAMES))
    if unknown:
        raise ParameterError(f"unknown node(s) {unknown}; nodes: {list(wiring.NODE_NAMES)}")
    return {n: resolve(n, nodes.get(n, {})) for n in wiring.NODE_NAMES}


def build_loop(node: str, v: Mapping[str, Value]) -> LoopCore:
    """The loop core node ``node`` runs with its resolved parameters ``v``."""
    watchdog = int(v["watchdog_ticks"])
    if node == "road_preview":
        return RoadLoop(road_config(v), int(v["preview_ticks"]))
    if node == "plant":
        return plant_loop(v)
    if node == "actuator_valve":
        a = actuator_config(v)
        return ActuatorLoop(a.geometry, a.ideal, a.linear_geometry, watchdog, a.g_act)
    if node == "controller":
        return ControllerLoop(controller_config(v), watchdog)
    if node == "bridge":
        return BridgeLoop(rig_config(v, watchdog))
    raise ParameterError(f"unknown node {node!r}")


# --- the reference's tables ------------------------------------------------------------------
def _fmt(value: Any) -> str:
    if callable(value):
        return "the law's"
    if isinstance(value, float):
        return f"{value:.6g}"
    return repr(value) if isinstance(value, str) else str(value)


def _range(p: Param) -> str:
    if p.choices:
        return ", ".join(p.choices)
    if p.kind in (int, float) and (math.isfinite(p.lo) or math.isfinite(p.hi)):
        return f"{_fmt(p.lo) if math.isfinite(p.lo) else '-inf'} .. " + (
            _fmt(p.hi) if math.isfinite(p.hi) else "inf"
        )
    return ""


def parameter_table(tab: ParamTable) -> str:
    """A Markdown table of ``tab``: name, default, unit, range or choices, description."""
    rows = ["| parameter | default | unit | range | description |", "|---|---|---|---|---|"]
    for p in tab.params:
        rows.append(
            f"| `{p.name}` | {_fmt(p.default)} | {p.unit} | {_range(p)} | {p.description} |"
        )
    return "\n".join(rows)


def topic_table() -> str:
    """A Markdown table of the loop topics: type, publisher, readers (by mode), content."""
    rows = ["| topic | type | publisher | readers | content |", "|---|---|---|---|---|"]
    for lk in wiring.LOOP:
        readers = ", ".join(
            r.node + ("" if r.modes == wiring.MODES else f" ({'/'.join(r.modes)})")
            for r in lk.readers
        )
        rows.append(
            f"| `{lk.topic}` | `{lk.msg_type.replace('/msg/', '/')}` | {lk.publisher} | "
            f"{readers} | {lk.content} |"
        )
    return "\n".join(rows)


def doc_sections() -> dict[str, str]:
    """The generated blocks of the reference pages (docs/reference/topics.md and nodes.md), by
    marker name (tools/doc_tables.py writes them)."""
    out = {"topics": topic_table(), "params-loop": parameter_table(LOOP)}
    for node, tab in OWN_TABLES.items():
        out[f"params-{node}"] = parameter_table(tab)
    out["params-sim_clock"] = parameter_table(SIM_CLOCK)
    return out
