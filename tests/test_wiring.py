"""The wiring and the parameter tables: one specification, checked against the code that uses
it (pure; the message classes are read, no ROS graph is started)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from airspring_graph import spec
from airspring_graph.reference import GraphConfig
from hil_runtime import wiring
from hil_runtime.cdr import message_class
from hil_runtime.loopcore import LoopStatus
from hil_runtime.params import LOOP, Param, ParamTable
from quarter_car_sim.models import ParameterError

ROOT = Path(__file__).resolve().parents[1]


def test_every_loop_topic_has_one_publishing_node_and_a_reader() -> None:
    names = set(wiring.NODE_NAMES)
    for lk in wiring.LOOP:
        assert lk.publisher in names
        for mode in wiring.MODES:
            assert set(lk.readers_in(mode)) <= names
        assert any(lk.readers_in(m) for m in wiring.MODES)


@pytest.mark.parametrize("mode", wiring.MODES)
def test_each_core_reads_exactly_what_the_wiring_says(mode: str) -> None:
    loops = GraphConfig(mode=mode).loops()
    for node, core in loops.items():
        assert {i.topic for i in core.inputs} == {lk.topic for lk in wiring.inputs_of(node, mode)}
    # and publishes exactly its outputs (one sample of every node)
    for node, core in loops.items():
        sel = {i.topic: _initial(i) for i in core.inputs}
        assert set(core.compute(0, sel)) == {lk.topic for lk in wiring.outputs_of(node)}


def _initial(inp):
    from hil_runtime.ticks import TickInput

    return TickInput(inp.topic, inp.initial).select(-1)


@pytest.mark.parametrize("mode", wiring.MODES)
def test_published_fields_are_the_messages_scalar_fields(mode: str) -> None:
    """What the cores publish is what the .msg files define (nothing missing or extra)."""
    loops = GraphConfig(mode=mode, nodes={"road_preview": {"preview_ticks": 3}}).loops()
    for core in loops.values():
        sel = {i.topic: _initial(i) for i in core.inputs}
        for topic, fields in core.compute(0, sel).items():
            cls = message_class(wiring.link(topic).msg_type)
            declared = set(cls.get_fields_and_field_types()) - {"header", "tick"}
            assert set(fields) == declared, topic


def test_expected_subscribers_count_the_readers_and_the_recorder() -> None:
    # sim: the plant reads the actuator's state; hil: the rig's feedback instead
    sim, hil = wiring.expected_subscribers("sim"), wiring.expected_subscribers("hil")
    assert sim["actuator/state"] == 3 and hil["actuator/state"] == 2
    assert sim["rig/feedback"] == 1 and hil["rig/feedback"] == 2
    assert sim["road/preview"] == hil["road/preview"] == 3
    assert sim["/clock"] == len(wiring.NODES) == 5
    with pytest.raises(wiring.WiringError, match="unknown graph mode"):
        wiring.expected_subscribers("x")


def test_release_offsets_leave_every_hop_more_than_half_a_period() -> None:
    off = {n.name: n.release_offset_us for n in wiring.NODES}
    slack = [1000.0 + off[r] - off[p] for m in wiring.MODES for p, _, r in wiring.hops(m)]
    assert min(slack) == 550.0  # plant -> controller
    assert len(set(off.values())) == len(off) and all(0 < o < 1000 for o in off.values())


def test_loop_status_is_the_messages_status() -> None:
    for name in ("ActuatorCommand", "ActuatorState"):
        cls = message_class(f"airspring_msgs/msg/{name}")
        for s in LoopStatus:
            assert getattr(cls, f"STATUS_{s.name}") == s.value


def test_a_table_refuses_unknown_names_and_bad_values_and_fills_defaults() -> None:
    t = ParamTable(
        "n",
        (
            Param("a", float, 1.0, "", "m", 0.0, 2.0),
            Param("b", int, lambda v: int(v["a"] * 3), "", "", 0, 10),
        ),
    )
    assert t.resolve({}) == {"a": 1.0, "b": 3}
    assert t.resolve({"a": 2}) == {"a": 2.0, "b": 6}  # an int for a float; b follows a
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) \['c'\]"):
        t.resolve({"c": 1})
    with pytest.raises(ParameterError, match=r"a=3\.0 must be a finite number >= 0 and <= 2 m"):
        t.resolve({"a": 3})
    with pytest.raises(ParameterError, match="b=True must be an integer"):
        t.resolve({"b": True})
    with pytest.raises(ParameterError, match="declared twice"):
        ParamTable("n", (Param("a", float, 1.0, ""), Param("a", float, 1.0, "")))


def test_physical_defaults_come_from_the_models() -> None:
    from quarter_car_sim.models.quarter_car import QuarterCarParams
    from test_rig_bridge.rig import RigParams

    assert spec.resolve("plant", {})["m_b"] == QuarterCarParams().m_b
    assert spec.resolve("bridge", {})["delay_ticks"] == RigParams().delay_ticks
    # the controller's gains default to the chosen law's
    assert spec.resolve("controller", {"controller": "skyhook"})["k_dz_b"] == -1750.0
    assert spec.resolve("controller", {"controller": "passive"})["k_dz_b"] == 0.0
    # every node shares the loop parameters
    for node in wiring.NODE_NAMES:
        assert set(LOOP.names) <= set(spec.table(node).names)


def test_reference_tables_are_generated_from_the_specification() -> None:
    """The reference pages' blocks between <!-- spec:NAME --> and <!-- /spec:NAME --> are
    current (regenerate with `python tools/doc_tables.py`), each in one page."""
    pages = [ROOT / "docs" / "reference" / f"{p}.md" for p in ("topics", "nodes")]
    text = "\n".join(p.read_text(encoding="utf-8") for p in pages)
    for name, body in spec.doc_sections().items():
        found = re.findall(rf"<!-- spec:{name} -->\n(.*?)\n<!-- /spec:{name} -->", text, re.S)
        assert len(found) == 1, f"docs/reference has {len(found)} blocks spec:{name}"
        assert found[0] == body, f"docs/reference block spec:{name} is stale"
