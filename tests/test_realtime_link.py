"""Real time over the rig link (issue 34): the loop holds 1 kHz against a rig controller on its
own clock, measures what lockstep measures, and a run whose rig stopped is never complete.

The lockstep value each real-time run is held to is the offline reference of the same scenario
(equal to a lockstep run over the link to 1e-9: tests/test_udp_backend.py), with its 95 %
interval: the reference carries the link's latency budget as the real-time run does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from graphutil import children, run_in_thread, stall, wait_progress

from hil_tools.analysis.runs import analyze
from hil_tools.analysis.signals import std_ci
from hil_tools.bags.bagio import read_topics
from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import Scenario, apply_overrides, named

pytestmark = pytest.mark.graph

DT = 1e-3


def _scenario(server: str, compose: bool, seconds: float, *extra: str) -> Scenario:
    return apply_overrides(
        named("stochastic-preview-hil-udp"),
        [
            f"duration_s={seconds}",
            "transient_s=2.0",
            "clock_mode=realtime",
            "bridge.spring=linear",
            f"rig_server={server}",
            f"compose={'true' if compose else 'false'}",
            *extra,
        ],
    )


def _lockstep_interval(sc: Scenario) -> tuple[float, float, float]:
    """sigma ddz_B of the offline reference (lockstep) over the run's window, and its 95 %
    interval (the estimate's uncertainty over a record of this length)."""
    from airspring_graph.reference import simulate
    from hil_tools.run.reference_config import graph_config

    lock = apply_overrides(sc, ["clock_mode=lockstep"])
    ref = simulate(graph_config(lock), lock.n_ticks)["quarter_car/state"]
    acc = ref["ddz_b"][ref["tick"] >= round(sc.transient_s / DT)].astype(float)
    lo, hi, _ = std_ci(acc, DT, None, None, level=0.95)
    return float(np.std(acc)), lo, hi


@pytest.mark.parametrize("server", ["python", "c"])
def test_composed_real_time_over_the_link_holds_and_measures_what_lockstep_measures(
    tmp_path: Path, server: str
) -> None:
    """20 s in real time against each rig server, composed (the real-time default): the rig
    RUNNING with no fault in every sample and the run completed, the phase of the rig's step
    measured and held at the bridge's target, and sigma ddz_B inside the lockstep run's 95 %
    interval.

    Fidelity: a feedback that came late counts as a stale sample of the bridge's. Alone it
    was 0.989-0.999 (bench/RESULTS.md); inside the whole graph suite, after ten minutes of
    other graphs, 0.958 for both servers once. The test asks for 0.9 (before issue 34 a
    multi-process run over the link had 0.56), so that the hour does not decide it; the
    run's own verdict (``complete``) stays the scenario's ``min_fidelity``: the one rule."""
    sc = _scenario(server, True, 20.0)
    res = Run(sc, tmp_path / "r", progress=False).execute()
    assert res.ok, res.reason
    fb = read_topics(tmp_path / "r").topics["rig/feedback"]
    assert fb["tick"].size == sc.n_ticks + 1
    assert not np.any(fb["status"]) and not np.any(fb["fault_code"])
    (m,) = analyze([tmp_path / "r"], None, plots=False)
    assert m["rig_not_running"] == 0 and m["rig_log_stops"] == []
    timing = json.loads((tmp_path / "r" / "timing.json").read_text())
    bridge = timing["nodes"]["/bridge"]
    link = {k: v for k, v in bridge.items() if k.startswith("link_")}
    assert m["fidelity"] >= 0.9, (m["fidelity_by_node"], link)
    # the hour's reasons only: fidelity, or (issue 35) more samples late than the budget
    hour = ("fidelity", "real time not held")
    assert all(w.startswith(hour) for w in m["incomplete_because"]), m["incomplete_because"]
    assert m["complete"] is (m["fidelity"] >= m["min_fidelity"] and m["realtime_held"])
    assert bridge["link_stamped"] == "1" and bridge["link_latency_ticks"] == "1"
    assert int(bridge["link_lost"]) == 0 and int(bridge["link_rejected"]) == 0
    # the rig's step held where the bridge's phase target puts it: the median round trip
    # within twice the tolerance of the target (600 +- 100 us: bench/phase.json)
    assert 500.0 <= float(bridge["link_rtt_window_median_us"]) <= 900.0, bridge
    sigma, lo, hi = _lockstep_interval(sc)
    got = m["body_acc_std_mps2"]
    assert lo <= got <= hi, f"sigma {got:.4f} outside lockstep's [{lo:.4f}, {hi:.4f}] ({sigma:.4f})"


@pytest.mark.parametrize("server", ["python", "c"])
def test_multi_process_real_time_over_the_link_is_never_complete_with_a_stopped_rig(
    tmp_path: Path, server: str
) -> None:
    """One process per node, 20 s in real time over the link. On this 2-core VM the wiring's
    fidelity is the hour's (the inputs' crossings between six processes come late: 0.95-0.99
    for the controller here, bench/RESULTS.md), and a slow minute can stall the bridge long
    enough for the rig's watchdog. Whichever way the hour goes, the verdict is right: either
    the rig stayed RUNNING in every sample, the run completed and sigma is lockstep's, or the
    run failed at once naming the rig's stop (or the lost link), and its metrics are not
    complete."""
    sc = _scenario(server, False, 20.0)
    res = Run(sc, tmp_path / "r", progress=False).execute()
    fb = read_topics(tmp_path / "r").topics["rig/feedback"]
    stopped = bool(np.any(fb["status"]) or np.any(fb["fault_code"]))
    (m,) = analyze([tmp_path / "r"], None, plots=False)
    if res.ok:
        assert not stopped and m["rig_not_running"] == 0
        _, lo, hi = _lockstep_interval(sc)
        assert lo <= m["body_acc_std_mps2"] <= hi
    else:
        assert res.status == "failed", res.reason
        assert "rig stopped itself" in res.reason or "rig link lost" in res.reason, res.reason
        assert not m["complete"]
        assert any(w.startswith(("rig not RUNNING", "run failed")) for w in m["incomplete_because"])
    assert not (stopped and m["complete"])


def test_a_loop_stopped_for_half_a_second_fails_the_run_and_the_rig_stops_itself(
    tmp_path: Path,
) -> None:
    """The composed loop stopped for 0.5 s mid-run (SIGSTOP, then SIGCONT): the rig, on its
    own clock, sees its commands go stale and enters its safe state. The run fails at the first
    sample that shows it, naming the cause; metrics are incomplete, naming it; the rig's log
    holds the safe stop to STOPPED."""
    sc = _scenario("c", True, 8.0)
    run = Run(sc, tmp_path / "r", progress=False)
    th, box = run_in_thread(run)
    wait_progress(run, min_tick=2000)
    compose = next(p for p in run.procs if p.name == "compose")
    stall(children(compose.popen.pid), 0.5)
    th.join(timeout=120)
    res = box["result"]
    assert res.status == "failed", res.reason
    assert "rig stopped itself: STALE_COMMAND at tick" in res.reason, res.reason
    status = json.loads((tmp_path / "r" / "status.json").read_text())
    assert "rig stopped itself: STALE_COMMAND" in status["status"] + status.get("reason", "")
    timing = json.loads((tmp_path / "r" / "timing.json").read_text())
    left = timing["rig_left_running"]
    assert left is not None and left["fault"] == 3, left
    # the run failed at the sample whose feedback first showed the stop (within 0.5 s)
    assert 0 <= timing["safe_stop"]["requested_tick"] - left["tick"] <= 500, timing["safe_stop"]
    (m,) = analyze([tmp_path / "r"], None, plots=False)
    assert not m["complete"]
    assert any(w.startswith("rig not RUNNING") for w in m["incomplete_because"]), m
    log = [json.loads(x) for x in (tmp_path / "r" / "logs" / "rig_emulator.jsonl").open()]
    statuses = [e.get("status") for e in log if e.get("event") == "status"]
    assert "SAFE_HOLD" in statuses and statuses[-1] == "STOPPED", statuses
