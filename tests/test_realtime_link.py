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

from hil_tools.analysis import analyze
from hil_tools.bagio import read_topics
from hil_tools.orchestrator import Run
from hil_tools.scenario import Scenario, apply_overrides, named
from hil_tools.signals import std_ci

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
    from hil_tools.reference import graph_config

    lock = apply_overrides(sc, ["clock_mode=lockstep"])
    ref = simulate(graph_config(lock), lock.n_ticks)["quarter_car/state"]
    acc = ref["ddz_b"][ref["tick"] >= round(sc.transient_s / DT)].astype(float)
    lo, hi, _ = std_ci(acc, DT, None, None, level=0.95)
    return float(np.std(acc)), lo, hi


@pytest.mark.parametrize(
    ("server", "compose"),
    [("python", True), ("c", True), ("python", False), ("c", False)],
    ids=["python-composed", "c-composed", "python-multi-process", "c-multi-process"],
)
def test_real_time_over_the_link_holds_and_measures_what_lockstep_measures(
    tmp_path: Path, server: str, compose: bool
) -> None:
    """20 s in real time against each rig server, in each wiring: the rig RUNNING with no
    fault in every sample, the run complete (fidelity, no lost link), the phase of the rig's
    step measured and held, and sigma ddz_B inside the lockstep run's 95 % interval."""
    sc = _scenario(server, compose, 20.0)
    res = Run(sc, tmp_path / "r", progress=False).execute()
    assert res.ok, res.reason
    bag = read_topics(tmp_path / "r")
    fb = bag.topics["rig/feedback"]
    assert fb["tick"].size == sc.n_ticks + 1
    assert not np.any(fb["status"]) and not np.any(fb["fault_code"])
    (m,) = analyze([tmp_path / "r"], None, plots=False)
    assert m["complete"], m["incomplete_because"]
    assert m["rig_not_running"] == 0 and m["rig_log_stops"] == []
    timing = json.loads((tmp_path / "r" / "timing.json").read_text())
    bridge = timing["nodes"]["/bridge"]
    assert bridge["link_stamped"] == "1" and bridge["link_latency_ticks"] == "1"
    # the rig's step held in the middle of the bridge's period: the median round trip
    assert 250.0 <= float(bridge["link_rtt_window_median_us"]) <= 750.0, bridge
    sigma, lo, hi = _lockstep_interval(sc)
    got = m["body_acc_std_mps2"]
    assert lo <= got <= hi, f"sigma {got:.4f} outside lockstep's [{lo:.4f}, {hi:.4f}] ({sigma:.4f})"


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
