"""Scenarios: parsing, named scenarios, overrides, validation against the parameter tables."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_runtime import wiring
from hil_runtime.wiring import MODES
from hil_tools.run.scenario import NODES, ScenarioError, apply_overrides, load, named


@pytest.mark.parametrize(
    "text, match",
    [
        ("name: x\nduration_s: -1\n", "duration_s"),
        ("name: x\ndurration_s: 2\n", "durration_s"),
        ("name: x\nduration_s: 2\nnodes:\n  plnat: {}\n", "nodes.plnat"),
        ("name: x\nduration_s: 2\nmode: simulation\n", "'mode'"),
        ("name: x\nduration_s: 2\nnodes:\n  plant: {mode: hil}\n", "nodes.plant.mode"),
        ("duration_s: 2\n", "'name'"),
        ("name: x\nduration_s: 2\ntransient_s: 5\n", "transient_s"),
        ("[1, 2\n", "not valid YAML"),
    ],
)
def test_malformed_scenario_files_name_the_field(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        load(str(p))


def test_named_scenarios_and_overrides() -> None:
    sc = apply_overrides(
        named("stochastic-preview-sim"), ["duration_s=10", "controller.k_dz_b=-2000"]
    )
    assert sc.duration_s == 10.0 and sc.mode == "sim" and sc.transient_s == 5.0
    assert sc.nodes["controller"] == {"controller": "preview", "k_dz_b": -2000}
    with pytest.raises(ScenarioError, match="unknown node 'contoller'"):
        apply_overrides(sc, ["contoller.k_i=1"])
    with pytest.raises(ScenarioError, match="unknown scenario"):
        named("gravel-preview-hil")


def test_realtime_scenarios_stagger_the_nodes_within_the_period() -> None:
    """Real time: each node gets its own release offset, after the recorder's (0) and inside
    the period, and every hop of the graph keeps at least half a period between the release
    of a sample and the release of the sample that uses it; lockstep passes no offsets."""
    rt = apply_overrides(named("stochastic-preview-hil"), ["clock_mode=realtime", "compose=false"])
    offsets = {n: rt.node_parameters(n)["release_offset_us"] for n in NODES}
    assert len(set(offsets.values())) == len(NODES)
    assert all(0.0 < o < 1000.0 for o in offsets.values())
    # producer -> consumer of every loop hop, both modes (from the wiring)
    hops = {(p, r) for mode in MODES for p, _, r in wiring.hops(mode)}
    slack = {h: 1000.0 + offsets[h[1]] - offsets[h[0]] for h in hops}
    assert min(slack.values()) >= 500.0, slack
    ls = named("stochastic-preview-hil")
    assert all("release_offset_us" not in ls.node_parameters(n) for n in NODES)
    pinned = apply_overrides(
        named("bump-passive-sim"),
        ["clock_mode=realtime", "compose=false", "plant.release_offset_us=0"],
    )
    assert pinned.node_parameters("plant")["release_offset_us"] == 0
    # real time is composed unless a scenario says otherwise, staggered as well
    comp = apply_overrides(named("stochastic-preview-hil"), ["clock_mode=realtime"])
    assert comp.compose
    assert {n: comp.node_parameters(n)["release_offset_us"] for n in NODES} == offsets
    # the default follows the clock, and a scenario's own choice is kept through --set
    assert not named("stochastic-preview-hil").compose
    back = apply_overrides(comp, ["clock_mode=lockstep"])
    assert not back.compose
    multi = apply_overrides(comp, ["compose=false", "duration_s=30"])
    assert not multi.compose and multi.clock_mode == "realtime"


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("bridge.delay_tick=3", r"unknown parameter\(s\) \['delay_tick'\]"),
        ("plant.m_b=-3", r"m_b=-3.0 must be a finite number >= 1"),
        ("road_preview.road=gravel", r"road='gravel' must be one of"),
        ("controller.watchdog_ticks=1.5", r"watchdog_ticks=1.5 must be an integer"),
        ("actuator_valve.ideal=3", r"ideal=3 must be a bool"),
    ],
)
def test_node_parameters_are_checked_against_the_tables_before_a_run(
    override: str, match: str
) -> None:
    with pytest.raises(ScenarioError, match=match):
        apply_overrides(named("bump-skyhook-hil"), [override])


def test_named_bump_is_the_road_tables_bump() -> None:
    """The paper's bump (1 m, 50 mm, 10 km/h, at 0.5 s) comes from the defaults, once."""
    from hil_tools.run.reference_config import graph_config

    bump = graph_config(named("bump-passive-sim")).bump
    assert (bump.length_m, bump.height_m, bump.start_s) == (1.0, 0.05, 0.5)
    assert bump.speed_mps == pytest.approx(10 / 3.6)


def test_values_the_graph_would_refuse_are_refused_before_it_starts(tmp_path: Path) -> None:
    """Issue 24, 10: ``1e12`` is a number (YAML 1.1 reads it as a string); a duration past the
    recorder's range and a road CSV with a NaN row are refused by the scenario check, with the
    table's or the road's own message, not seconds after the graph has started."""
    sc = apply_overrides(named("bump-skyhook-sim"), ["duration_s=2.5e0"])
    assert sc.duration_s == 2.5
    for value in ("1e12", "5000000"):
        with pytest.raises(ScenarioError, match=r"sim_clock: parameter duration_s=.* <= 1e\+06"):
            apply_overrides(named("bump-skyhook-sim"), [f"duration_s={value}"])
    p = tmp_path / "s.yaml"
    p.write_text("name: x\nduration_s: 1e12\n")
    with pytest.raises(ScenarioError, match="duration_s"):
        load(str(p))
    road = tmp_path / "road.csv"
    road.write_text("t,z_r\n0,0\n0.001,nan\n0.002,0\n")
    with pytest.raises(ScenarioError, match=r"road.csv:3: NaN or infinite value"):
        apply_overrides(
            named("bump-skyhook-sim"),
            ["road_preview.road=csv", f"road_preview.csv_path={road}"],
        )
    road.write_text("t,z_r\n0,0\n0.001,0.001\n0.002,0\n")
    ok = apply_overrides(
        named("bump-skyhook-sim"), ["road_preview.road=csv", f"road_preview.csv_path={road}"]
    )
    assert ok.nodes["road_preview"]["road"] == "csv"


def test_the_readmes_example_sweep_expands_to_its_three_gains(
    tmp_path: Path,
) -> None:
    """scenarios/sweep_skyhook_gain.yaml (the README's example) expands to its three skyhook
    gains on the bump, each a valid scenario (no graph: the cluster test runs a sweep)."""
    from hil_tools.campaign.sweep import _scenarios

    got = _scenarios(
        Path(__file__).resolve().parents[1] / "scenarios" / "sweep_skyhook_gain.yaml",
        tmp_path / "out",
    )
    assert [combo for _, combo in got] == [
        [f"controller.k_dz_b={k}"] for k in (-1000, -1750, -2500)
    ]
    assert [sc.node_parameters("controller")["k_dz_b"] for sc, _ in got] == [-1000, -1750, -2500]
    assert all(sc.mode == "hil" and "bump" in sc.name for sc, _ in got)


def test_a_labs_rig_needs_its_key_file_before_the_start(tmp_path: Path) -> None:
    """``bridge.rig_port`` names a lab's rig: without its key file (or with one that is not a
    file) the run is refused before anything starts, not by a bridge that dies at its start."""
    base = ["bridge.rig_port=47000"]
    with pytest.raises(ScenarioError, match=r"needs nodes\.bridge\.rig_key_file"):
        apply_overrides(named("bump-passive-hil-udp"), base)
    with pytest.raises(ScenarioError, match="is not a file"):
        apply_overrides(named("bump-passive-hil-udp"), [*base, f"bridge.rig_key_file={tmp_path}"])
    key = tmp_path / "rig.key"
    key.write_bytes(b"k" * 32)
    sc = apply_overrides(named("bump-passive-hil-udp"), [*base, f"bridge.rig_key_file={key}"])
    assert sc.node_parameters("bridge")["rig_port"] == 47000


def test_one_process_per_node_in_real_time_on_two_cpus_is_warned_of() -> None:
    from hil_tools.run.checks import headroom_warning

    udp = named("stochastic-preview-hil-udp")
    multi = apply_overrides(udp, ["clock_mode=realtime", "compose=false"])
    warning = headroom_warning(multi, 2)
    assert warning is not None
    assert "2 CPUs" in warning and "STALE_COMMAND" in warning and "compose: true" in warning
    assert "1 CPU:" in str(headroom_warning(multi, 1))
    # the virtual rig: the loop stalls, no rig to stop
    virtual = apply_overrides(
        named("stochastic-preview-hil"), ["clock_mode=realtime", "compose=false"]
    )
    plain = headroom_warning(virtual, 2)
    assert plain is not None and "STALE_COMMAND" not in plain
    # more CPUs, the composed graph (the real-time default), lockstep: no warning
    assert headroom_warning(multi, 3) is None
    assert headroom_warning(apply_overrides(udp, ["clock_mode=realtime"]), 2) is None
    assert headroom_warning(apply_overrides(udp, ["compose=false"]), 2) is None


def test_a_run_counts_the_loops_cpus_for_the_warning(monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from hil_tools.run.checks import run_warnings
    from hil_tools.run.placement import Placement

    sc = apply_overrides(
        named("stochastic-preview-hil-udp"), ["clock_mode=realtime", "compose=false"]
    )
    free = Placement(frozenset(), frozenset(), "none")
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {0, 1, 2, 3})
    assert run_warnings(sc, free) == []  # not placed: the CPUs this process may use
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {0, 1})
    (warning,) = run_warnings(sc, free)
    assert "on 2 CPUs" in warning
    # placed: the loop's CPUs count, not the machine's
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {0, 1, 2, 3})
    (warning,) = run_warnings(sc, Placement(frozenset({1}), frozenset({0}), "none"))
    assert "on 1 CPU:" in warning
    assert run_warnings(sc, Placement(frozenset({1, 2, 3}), frozenset({0}), "none")) == []
