"""The composed graph (``compose: true``): the five nodes and the recorder in one process, one
loop, over the same topics and rmw; through the orchestrator, real DDS."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from graphutil import children, run_in_thread, stall, wait_progress
from test_graph import _assert_equals_reference

from hil_runtime import wiring
from hil_tools.bags.bagio import read_topics, tick_report
from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import ScenarioError, apply_overrides, named

pytestmark = pytest.mark.graph


def _last_diagnostics(bag) -> dict:  # type: ignore[no-untyped-def]
    last: dict = {}
    for d in bag.diagnostics:
        last[d["name"]] = d
    return last


@pytest.mark.parametrize("mode", ["sim", "hil"])
def test_composed_lockstep_equals_offline_reference(tmp_path: Path, mode: str) -> None:
    """One process (not six), the same record: every sample of every loop topic equals the
    offline reference to 1e-9, as the graph of one process per node does."""
    sc = apply_overrides(named(f"bump-preview-{mode}"), ["duration_s=2.0", "compose=true"])
    run = Run(sc, tmp_path / "run", progress=False)
    result = run.execute()
    assert result.ok, result.reason
    assert [p.name for p in run.procs] == ["compose"]
    assert "airspring_compose" in run.procs[0].cmd and "compose" in run.procs[0].cmd
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    # one thread in rounds; the samples handed over in the process, so a round computes as many
    # samples as the wiring allows (the loop's cycle, plant -> controller -> actuator -> bridge
    # -> plant, takes one round per hop), never fewer rounds than ticks per lookahead
    lookahead = max(
        int(sc.node_parameters(n).get("lookahead_ticks", 10)) for n in wiring.NODE_NAMES
    )
    assert sc.n_ticks / (lookahead + 1) <= timing["composed"]["rounds"] <= 2 * sc.n_ticks
    # nothing between the nodes of the process went through the middleware: no take per sample
    assert timing["composed"]["per_sample"]["take_us"] < 20.0
    bag = read_topics(tmp_path / "run")
    assert not bag.truncated
    report = tick_report(bag, sc.n_ticks)
    assert all(r["missing"] == 0 and r["duplicates"] == 0 for r in report.values()), report
    last = _last_diagnostics(bag)
    assert set(last) == {f"/{n}" for n in wiring.NODE_NAMES}
    for name, d in last.items():  # the last report is the one after the last sample
        assert int(d["tick"]) == sc.n_ticks, (name, d["tick"])
        if "fresh_fraction" in d:
            assert float(d["fresh_fraction"]) == 1.0, name
    _assert_equals_reference(bag, sc)


def test_composed_realtime_keeps_every_input_fresh_through_a_stall(tmp_path: Path) -> None:
    """Real time, composed: the process stopped for 300 ms (SIGSTOP, SIGCONT) catches up
    sample by sample, every node in turn, so every node still computes every sample from its
    inputs' previous samples (fidelity 1.0, no late input) and the bag misses nothing; the
    graph of one process per node cannot promise that (test_graph: a stalled node's readers
    count late inputs). So the real-time run's record is the offline reference's, to 1e-9."""
    sc = apply_overrides(
        named("stochastic-passive-hil"),
        ["duration_s=4.0", "transient_s=0.0", "clock_mode=realtime", "compose=true"],
    )
    run = Run(sc, tmp_path / "run", progress=False)
    th, box = run_in_thread(run)
    wait_progress(run)
    stall(children(run.procs[0].popen.pid), 0.3)
    th.join(timeout=120)
    assert box["result"].ok, box["result"].reason
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    assert timing["clock_mode"] == "realtime"
    assert timing["wall_time_s"] >= 0.95 * timing["sim_time_s"]
    bag = read_topics(tmp_path / "run")
    report = tick_report(bag, sc.n_ticks)
    assert all(r["missing"] == 0 for r in report.values()), report
    last = _last_diagnostics(bag)
    assert set(last) == {f"/{n}" for n in wiring.NODE_NAMES}
    for name, d in last.items():
        assert int(d["late_inputs"]) == 0, (name, d["late_inputs"])
        assert int(d["release_n"]) >= sc.n_ticks, name
        if "fresh_fraction" in d:
            assert float(d["fresh_fraction"]) == 1.0, name
    # the stall was seen: samples computed 300 ms late
    assert max(float(d["release_max_us"]) for d in last.values()) >= 250_000
    # and yet the record is the lockstep one: every sample from its inputs' samples k-1
    _assert_equals_reference(bag, sc)
    # but it was not real time: 300 of 4 000 samples late, over the 1 % budget (issue 35)
    from hil_tools.analysis.runs import analyze

    (m,) = analyze([tmp_path / "run"], None, plots=False)
    assert m["late_share"] >= 0.05 and m["late_stretch_max"] >= 250, m["late_share_by_node"]
    assert m["realtime_held"] is False and not m["complete"]
    assert any(w.startswith("real time not held") for w in m["incomplete_because"])


# The composed nodes answer the operator's verbs as nodes of their own (listed by name, each
# one's parameters served by the process's one services thread): tests/test_ros2_verbs.py,
# whose run is composed (node list, node info, and param list/get/describe/dump of /controller
# and get of /plant), and tests/test_tuning.py (param set, applied at a named sample).


def test_compose_must_be_a_boolean() -> None:
    with pytest.raises(ScenarioError, match="'compose' must be true or false"):
        apply_overrides(named("bump-preview-hil"), ["compose=maybe"])
    assert apply_overrides(named("bump-preview-hil"), ["compose=true"]).compose
    assert not named("bump-preview-hil").compose
