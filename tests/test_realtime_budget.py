"""Issue 35 without a graph: CPU lists, the scenario's loop_cpus and max_late_share, the
placement of a run's processes, the late stretch of a node, and the verdict on real time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from test_analysis import make_run

from airspring_graph import metrics
from hil_runtime.cpus import CpuListError, format_cpulist, parse_cpulist
from hil_runtime.diagnostics import STEADY_TICK, LoopTiming
from hil_tools.analysis.report import _runs_table, _with_ci
from hil_tools.analysis.rundata import load_run
from hil_tools.analysis.runs import main
from hil_tools.analysis.runs import metrics as run_metrics
from hil_tools.analysis.verdict import INCOMPLETE_BECAUSE
from hil_tools.run import placement
from hil_tools.run.scenario import ScenarioError, apply_overrides, from_dict, named


@pytest.mark.parametrize(
    ("text", "cpus"),
    [("", set()), ("1", {1}), ("0-2,5", {0, 1, 2, 5}), (" 3 , 1-2\n", {1, 2, 3})],
)
def test_cpu_lists_read_and_write_as_the_kernel_does(text: str, cpus: set[int]) -> None:
    assert parse_cpulist(text) == cpus
    assert parse_cpulist(format_cpulist(frozenset(cpus))) == cpus
    assert format_cpulist(frozenset({0, 1, 2, 5, 7, 8})) == "0-2,5,7-8"


@pytest.mark.parametrize("bad", ["a", "2-1", "-1", "1-x", "1;2"])
def test_a_cpu_list_that_is_not_one_is_refused_by_name(bad: str) -> None:
    with pytest.raises(CpuListError, match="not a CPU list"):
        parse_cpulist(bad)


def test_the_scenario_takes_loop_cpus_and_the_late_budget() -> None:
    sc = named("stochastic-preview-hil-udp")
    assert sc.loop_cpus is None and sc.max_late_share == 0.01
    sc = apply_overrides(sc, ["loop_cpus=1", "max_late_share=0.002", "clock_mode=realtime"])
    assert sc.loop_cpus == "1" and sc.max_late_share == 0.002
    assert from_dict(sc.to_dict()).loop_cpus == "1"  # saved in the run's scenario.yaml
    assert apply_overrides(sc, ["loop_cpus=[0, 1]"]).loop_cpus == "0-1"
    assert apply_overrides(sc, ["loop_cpus=''"]).loop_cpus == ""
    for bad, why in (("loop_cpus=x", "loop_cpus"), ("max_late_share=2", "max_late_share")):
        with pytest.raises(ScenarioError, match=why):
            apply_overrides(sc, [bad])
    # real time locks the loop's memory (mlockall)
    assert sc.node_parameters("plant")["lock_memory"] is True
    assert "lock_memory" not in named("stochastic-preview-hil").node_parameters("plant")
    multi = apply_overrides(sc, ["compose=false"])  # each node's own lock delayed its start
    assert "lock_memory" not in multi.node_parameters("plant")


def _machine(monkeypatch: pytest.MonkeyPatch, online: str, isolated: str) -> None:
    monkeypatch.setattr(placement, "online_cpus", lambda: parse_cpulist(online))
    monkeypatch.setattr(placement, "isolated_cpus", lambda: parse_cpulist(isolated))
    monkeypatch.setattr(placement, "_shield", lambda: (frozenset(), None))


def test_the_loop_goes_to_the_isolated_cpus_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    _machine(monkeypatch, "0-3", "2-3")
    p = placement.plan(None)
    assert (p.loop, p.others, p.isolation) == ({2, 3}, {0, 1}, "isolcpus")
    assert "isolated by the kernel" in p.describe()
    assert not placement.plan("").placed  # "" : not placed, even with isolated CPUs
    p = placement.plan("1")
    assert (p.loop, p.others, p.isolation) == ({1}, {0, 2, 3}, "none")
    assert "not isolated" in p.describe()
    _machine(monkeypatch, "0-1", "")
    assert not placement.plan(None).placed  # no isolated CPUs: not placed


def test_loop_cpus_the_machine_cannot_honour_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    _machine(monkeypatch, "0-1", "")
    with pytest.raises(placement.PlacementError, match="CPU 4 not online"):
        placement.plan("1,4")
    with pytest.raises(placement.PlacementError, match="leaves no CPU"):
        placement.plan("0-1")


def test_scripts_isolate_counts_as_isolation(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    _machine(monkeypatch, "0-1", "")
    procs = tmp_path / "cgroup.procs"
    monkeypatch.setattr(placement, "_shield", lambda: (frozenset({1}), procs))
    p = placement.plan(None)
    assert (p.loop, p.isolation, p.procs) == ({1}, "isolate", procs)


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs")
def test_a_process_is_placed_with_all_its_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    """The real call on a child of the test's own: it and the threads it starts afterwards
    run on the loop's CPU; the orchestrator's thread on the other and back afterwards."""
    cpus = sorted(os.sched_getaffinity(0))
    p = placement.Placement(frozenset({cpus[-1]}), frozenset({cpus[0]}), "none")
    code = (
        "import os, sys, threading; sys.stdin.readline(); box = []\n"
        "t = threading.Thread(target=lambda: box.append(os.sched_getaffinity(0))); t.start()\n"
        "t.join(); print(sorted(os.sched_getaffinity(0)), sorted(box[0]))"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        p.place_loop(child.pid)
        out, _ = child.communicate("go\n", timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
    assert out.split() == [f"[{cpus[-1]}]", f"[{cpus[-1]}]"]
    before = os.sched_getaffinity(0)
    with p.orchestrator():
        assert os.sched_getaffinity(0) == {cpus[0]}
    assert os.sched_getaffinity(0) == before


def test_a_node_counts_its_longest_late_stretch_and_its_page_faults() -> None:
    t = LoopTiming()
    dt = 1_000_000
    for late in [0, 2e6, 1.5e6, 1e6, 0, 3e6, 0]:
        t.released(int(late), dt)
    assert t.overruns == 4 and t.late_run_max == 3
    values = t.values(10, "realtime", [], 0, True)
    assert values["late_stretch_max"] == 3 and values["release_n"] == 7
    assert "page_faults_per_sample" not in values  # not yet in the steady state
    t.values(STEADY_TICK, "realtime", [], 0, True)
    later = t.values(STEADY_TICK + 1000, "realtime", [], 0, True)
    assert later["page_faults_per_sample"] >= 0.0
    assert parse_cpulist(later["cpus"]) == os.sched_getaffinity(0)


def _late_run(path: Path, clock: str, late: dict[str, int], budget: float | None = None) -> Path:
    run = make_run(path, 2_001, {})
    sc = yaml.safe_load((run / "scenario.yaml").read_text())
    sc["clock_mode"] = clock
    if budget is not None:
        sc["max_late_share"] = budget
    (run / "scenario.yaml").write_text(yaml.safe_dump(sc))
    nodes = {
        f"/{name}": {
            "release_n": "2001",
            "overruns": str(n),
            "late_stretch_max": str(min(n, 40)),
            "fresh_fraction": "1.0",
        }
        for name, n in late.items()
    }
    loop = {"cpus": "1", "isolation": "none", "isolated": False}
    (run / "timing.json").write_text(json.dumps({"nodes": nodes, "loop": loop}))
    return run


def test_a_realtime_run_late_beyond_its_budget_is_never_complete(tmp_path: Path) -> None:
    """The virtual rig steps with the loop: a run 45 % late had complete true and fidelity 1.
    Now the worst node's late share against max_late_share (1 %) decides."""
    run = _late_run(tmp_path / "late", "realtime", {"plant": 10, "controller": 900})
    m = run_metrics(load_run(run))
    assert m[metrics.LATE_SHARE.name] == pytest.approx(900 / 2001, abs=1e-6)
    assert m[metrics.LATE_STRETCH_MAX.name] == 40
    assert m[metrics.REALTIME_HELD.name] is False and m[metrics.COMPLETE.name] is False
    assert m[metrics.LOOP_CPUS.name] == "1" and m[metrics.LOOP_ISOLATED.name] is False
    (why,) = [w for w in m[INCOMPLETE_BECAUSE] if "real time" in w]
    assert why == (
        "real time not held: 44.98 % of samples 1 ms or more late (budget 1.00 %, longest "
        "stretch 40 samples)"
    )
    assert "real time not held" in _with_ci(m, metrics.BODY_ACC_STD.name)
    assert "**INCOMPLETE**" in _runs_table([m])[-1]
    assert main([str(run), "--no-plots"]) == 1


def test_within_the_budget_or_in_lockstep_real_time_is_no_reason(tmp_path: Path) -> None:
    ok = run_metrics(load_run(_late_run(tmp_path / "ok", "realtime", {"plant": 20})))
    assert ok[metrics.REALTIME_HELD.name] is True and ok[metrics.COMPLETE.name] is True
    assert "real time" not in _with_ci(ok, metrics.BODY_ACC_STD.name)
    # the budget is the scenario's: 20 of 2001 late is over a budget of 0.5 %
    strict = run_metrics(load_run(_late_run(tmp_path / "s", "realtime", {"plant": 20}, 0.005)))
    assert strict[metrics.REALTIME_HELD.name] is False
    lock = run_metrics(load_run(_late_run(tmp_path / "l", "lockstep", {"plant": 900})))
    assert lock[metrics.REALTIME_HELD.name] is None and lock[metrics.LATE_SHARE.name] is None
    assert lock[metrics.COMPLETE.name] is True


def test_the_streamed_metrics_apply_the_same_rule(tmp_path: Path) -> None:
    from hil_tools.analysis.runs import analyze_streaming

    run = _late_run(tmp_path / "late", "realtime", {"plant": 900})
    s = analyze_streaming(run)
    assert s[metrics.REALTIME_HELD.name] is False
    assert any(w.startswith("real time not held") for w in s[INCOMPLETE_BECAUSE])
