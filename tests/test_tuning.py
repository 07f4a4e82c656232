"""Gains tuned while the rig runs: tunable parameters only, validated, applied at a sample the
node names, recorded; in lockstep from the scenario's schedule, equal to the reference."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from airspring_graph import spec
from airspring_graph.reference import GraphConfig, simulate
from hil_runtime.params import parse_schedule
from hil_tools.analysis.runs import parameter_changes
from hil_tools.run.scenario import ScenarioError, apply_overrides, from_dict, named
from quarter_car_sim.models import ParameterError

ROOT = Path(__file__).resolve().parents[1]


def test_only_tunable_parameters_may_be_scheduled() -> None:
    tab = spec.table("controller")
    sched = parse_schedule('[[100, "k_dz_b", -2500], [100, "u_max", 900]]', tab, "controller")
    assert sched == {100: [("k_dz_b", -2500.0), ("u_max", 900.0)]}
    with pytest.raises(ParameterError, match="not tunable"):
        parse_schedule('[[1, "controller", "preview"]]', tab, "controller")
    with pytest.raises(ParameterError, match="u_max"):
        parse_schedule('[[1, "u_max", -5]]', tab, "controller")
    with pytest.raises(ParameterError, match="tick"):
        parse_schedule('[[-1, "k_dz_b", 1.0]]', tab, "controller")
    with pytest.raises(ParameterError, match="JSON"):
        parse_schedule("[[1, k_dz_b", tab, "controller")
    # the rig's limits are never tunable
    assert not any(p.tunable for p in spec.table("bridge").params)


def test_scenario_schedule_is_checked_and_reaches_the_node() -> None:
    base = named("bump-skyhook-sim").to_dict()
    sc = from_dict({**base, "schedule": [{"t": 0.5, "set": {"controller.k_dz_b": -2500}}]})
    params = sc.node_parameters("controller")
    assert json.loads(params["schedule"]) == [[500, "k_dz_b", -2500]]
    assert "schedule" not in sc.node_parameters("plant")
    bad = [
        ({"t": 0.5, "set": {"bridge.travel_limit_m": 0.01}}, "cannot change"),
        ({"t": 99.0, "set": {"controller.k_dz_b": 1.0}}, "within the run"),
        ({"t": 0.5, "set": {"controller.k_nope": 1.0}}, "no parameter"),
        ({"t": 0.5, "set": {"controller.u_max": 0.0}}, "u_max"),
    ]
    for entry, match in bad:
        with pytest.raises(ScenarioError, match=match):
            from_dict({**base, "schedule": [entry]})
    with pytest.raises(ScenarioError, match="set by the scenario"):
        apply_overrides(named("bump-skyhook-sim"), ['controller.schedule=[[1,"k_dz_b",1]]'])


def test_reference_applies_the_schedule_at_its_sample() -> None:
    """u_Act = k_dz_b dz_B(k-1): the ratio changes exactly at the scheduled sample."""
    n, k_change = 1500, 700
    cfg = GraphConfig(
        road="bump",
        controller="skyhook",
        mode="sim",
        nodes={"controller": {"schedule": json.dumps([[k_change, "k_dz_b", -3000.0]])}},
    )
    ref = simulate(cfg, n)
    u = ref["actuator/command"]["u_act"]
    dz_b = ref["quarter_car/state"]["dz_b"]
    ratio = u[1:] / np.where(dz_b[:-1] == 0, np.nan, dz_b[:-1])  # u_k from dz_B of k-1
    ok = np.isfinite(ratio) & (np.abs(dz_b[:-1]) > 1e-6)
    ticks = np.arange(1, n + 1)
    assert np.allclose(ratio[ok & (ticks < k_change)], -1750.0, rtol=1e-9)
    assert np.allclose(ratio[ok & (ticks >= k_change)], -3000.0, rtol=1e-9)


@pytest.mark.graph
def test_lockstep_run_with_a_schedule_equals_the_reference(tmp_path: Path) -> None:
    from hil_tools.bags.bagio import read_topics
    from hil_tools.run.orchestrator import Run
    from hil_tools.run.reference_config import graph_config

    base = named("bump-skyhook-sim").to_dict()
    sc = from_dict(
        {
            **base,
            "duration_s": 1.5,
            "compose": True,  # the nodes' own schedule code, in one process
            "schedule": [
                {"t": 0.3, "set": {"controller.k_dz_b": -3000.0}},
                {"t": 0.65, "set": {"controller.u_max": 300.0}},
            ],
        }
    )
    res = Run(sc, tmp_path / "run", progress=False).execute()
    assert res.ok, res.reason
    bag = read_topics(tmp_path / "run")
    ref = simulate(graph_config(sc), sc.n_ticks)
    got = bag.topics["actuator/command"]
    order = np.argsort(got["tick"])
    for field in ("u_act", "u_unsat"):
        np.testing.assert_allclose(
            got[field][order], ref["actuator/command"][field], rtol=0, atol=1e-9
        )
    late = got["tick"][order] >= 650
    u_late, unsat_late = got["u_act"][order][late], got["u_unsat"][order][late]
    assert np.max(np.abs(u_late)) <= 300.0 < np.max(np.abs(unsat_late))  # the new limit acted
    assert np.max(np.abs(got["u_act"][order][~late])) > 300.0
    sets = {e["key"]: e for e in bag.events if str(e["key"]).startswith("param_set:")}
    assert set(sets) == {"param_set:k_dz_b@300", "param_set:u_max@650"}
    # metrics.json's parameter_changes name the node and the parameter apart (issue 24, 9)
    changes = [(c["node"], c["name"], c["tick"]) for c in parameter_changes(bag.events)]
    assert changes == [("controller", "k_dz_b", 300), ("controller", "u_max", 650)]


def _ros2(env: dict[str, str], *args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "tools" / "ros2cli" / "ros2"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


@pytest.mark.graph
def test_realtime_run_retuned_by_ros2_param_set(tmp_path: Path) -> None:
    """``ros2 param set`` during a real-time run: validated (a read-only parameter and a value
    out of range are refused), applied at the sample the event names, and the bag shows the
    new gain from that sample on."""
    from graphutil import run_in_thread, wait_progress

    from hil_tools.bags.bagio import read_topics
    from hil_tools.run.orchestrator import Run, ros_env

    sc = apply_overrides(
        named("stochastic-skyhook-sim"),
        # composed, the default; 12 s: the four verbs take about 1 s each (the graph's
        # participants announce every 250 ms, config/fastdds_profile.xml), and each side of the
        # retune needs more than 100 samples
        ["duration_s=12", "transient_s=0", "clock_mode=realtime"],
    )
    run = Run(sc, tmp_path / "r", progress=False)
    th, box = run_in_thread(run)
    wait_progress(run)
    env = ros_env(int(json.loads((run.out / "manifest.json").read_text())["ros_domain_id"]))
    try:
        refused = _ros2(env, "param", "set", "/controller", "controller", "preview")
        assert refused.returncode == 1 and "Setting parameter failed" in refused.stdout, (
            refused.stdout + refused.stderr
        )
        out_of_range = _ros2(env, "param", "set", "/controller", "u_max", "-3")
        assert out_of_range.returncode == 1, out_of_range.stdout
        ok = _ros2(env, "param", "set", "/controller", "k_dz_b", "-3000.0")
        assert ok.returncode == 0 and "Set parameter successful" in ok.stdout, ok.stderr
        got = _ros2(env, "param", "get", "/controller", "k_dz_b")
        assert got.stdout.strip() == "Double value is: -3000.0", got.stderr
    finally:
        th.join(timeout=120)  # type: ignore[attr-defined]
    assert box["result"].ok, box["result"].reason  # type: ignore[attr-defined]
    bag = read_topics(run.out)
    ev = [e for e in bag.events if str(e["key"]).startswith("param_set:k_dz_b@")]
    assert len(ev) == 1
    k = int(str(ev[0]["key"]).rsplit("@", 1)[1])
    assert 0 < k < sc.n_ticks
    st, cmd = bag.topics["quarter_car/state"], bag.topics["actuator/command"]
    dz = dict(zip(st["tick"].tolist(), st["dz_b"].tolist(), strict=True))

    def gain_of(t: int, u: float) -> float | None:
        """The gain that gave u_Act(t): in real time an input may be late, so the controller
        may have used dz_B of t-1 ... t-8 (the most recent one it had)."""
        for lag in range(1, 9):
            d = dz.get(t - lag)
            if d is not None and abs(d) > 1e-4:
                for g in (-1750.0, -3000.0):
                    if math.isclose(u, g * d, rel_tol=1e-9):
                        return g
        return None

    gains = {
        int(t): gain_of(int(t), float(u)) for t, u in zip(cmd["tick"], cmd["u_act"], strict=True)
    }
    before = [g for t, g in gains.items() if t < k and g is not None]
    after = [g for t, g in gains.items() if t >= k and g is not None]
    assert len(before) > 100 and len(after) > 100
    assert set(before) == {-1750.0} and set(after) == {-3000.0}  # exactly at the named tick
