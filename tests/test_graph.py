"""The five nodes as real processes over real DDS, through the orchestrator."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from graphutil import children as _children
from graphutil import run_in_thread, stall, wait_progress

from airspring_graph.reference import simulate
from hil_tools.bags.bagio import BagData, read_topics, tick_report
from hil_tools.run.orchestrator import Run
from hil_tools.run.reference_config import graph_config
from hil_tools.run.scenario import apply_overrides, named

#: every test here starts the graph
pytestmark = pytest.mark.graph


@pytest.mark.parametrize("mode", ["sim", "hil"])
def test_lockstep_graph_equals_offline_reference(tmp_path: Path, mode: str) -> None:
    sc = apply_overrides(named(f"bump-preview-{mode}"), ["duration_s=2.0"])
    result = Run(sc, tmp_path / "run", progress=False).execute()
    assert result.ok, result.reason
    bag = read_topics(tmp_path / "run")
    assert not bag.truncated
    report = tick_report(bag, sc.n_ticks)
    assert all(r["missing"] == 0 and r["duplicates"] == 0 for r in report.values()), report
    # lockstep: every node computed every sample from fresh inputs
    fresh = [float(d["fresh_fraction"]) for d in bag.diagnostics if "fresh_fraction" in d]
    assert fresh and set(fresh) == {1.0}
    _assert_equals_reference(bag, sc)


def _assert_equals_reference(bag: BagData, sc: Any) -> None:
    ref = simulate(graph_config(sc), sc.n_ticks)
    # every scalar field of every loop topic (the reference publishes what the nodes do)
    for topic, cols in ref.items():
        got = bag.topics[topic]
        order = np.argsort(got["tick"])
        np.testing.assert_array_equal(got["tick"][order], ref[topic]["tick"])
        for f in cols:
            np.testing.assert_allclose(
                got[f][order].astype(float),
                ref[topic][f].astype(float),
                rtol=0,
                atol=1e-9,
                err_msg=f"{topic}.{f}",
            )
    # the bump really moved the car, so the comparison is not one of zeros
    assert np.max(np.abs(ref["quarter_car/state"]["ddz_b"])) > 0.3


def test_an_unindexed_bag_in_parts_holds_the_same_record(tmp_path: Path) -> None:
    """bag_index none and bag_split_s: the recorder writes its held-back lookahead samples in
    time order, so rosbags reads the unindexed parts as it reads an indexed bag (no fallback
    to our own scan) and the record still equals the offline reference."""
    # composed: the recorder and its bag are the same in either wiring, and lockstep's record
    # does not depend on it (tests/test_compose.py); started and run in half the wall time
    sc = apply_overrides(
        named("bump-preview-hil"),
        ["duration_s=2.0", "bag_index=none", "bag_split_s=0.5", "compose=true"],
    )
    result = Run(sc, tmp_path / "run", progress=False).execute()
    assert result.ok, result.reason
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    assert timing["bag_index"] == "none" and timing["bag_out_of_order"] == 0
    assert timing["bag_files"] == [f"bag_{i}.mcap" for i in range(len(timing["bag_files"]))]
    assert len(timing["bag_files"]) >= 3
    bag = read_topics(tmp_path / "run")
    assert bag.note == "" and not bag.truncated and not bag.damaged
    report = tick_report(bag, sc.n_ticks)
    assert all(r["missing"] == 0 and r["duplicates"] == 0 for r in report.values()), report
    _assert_equals_reference(bag, sc)


def test_lockstep_outlives_a_stall_of_the_whole_machine(tmp_path: Path) -> None:
    """Every process of the graph stopped for 4 s at once (as when the host takes the vCPUs):
    longer than input_timeout_s (2 s) and the sim_clock's topic_timeout_s (3 s), but no node
    was awake and waiting meanwhile, so none goes on without an input and the record still
    equals the offline reference."""
    sc = apply_overrides(named("bump-preview-hil"), ["duration_s=3.0"])
    run = Run(sc, tmp_path / "run", progress=False)
    th, box = run_in_thread(run)
    wait_progress(run)
    pids = [c for p in run.procs for c in (p.popen.pid, *_children(p.popen.pid))]
    stall(pids, 4.0)
    th.join(timeout=120)
    result = box["result"]
    assert result.ok, result.reason
    bag = read_topics(tmp_path / "run")
    assert [e["key"] for e in bag.events if str(e["key"]).startswith("missing:")] == []
    ref = simulate(graph_config(sc), sc.n_ticks)
    for topic, cols in ref.items():
        got = bag.topics[topic]
        order = np.argsort(got["tick"])
        np.testing.assert_array_equal(got["tick"][order], cols["tick"])
        for f in cols:
            np.testing.assert_allclose(
                got[f][order].astype(float), cols[f].astype(float), rtol=0, atol=1e-9
            )


def test_two_runs_with_the_same_seed_are_identical(tmp_path: Path) -> None:
    sc = apply_overrides(
        named("stochastic-skyhook-hil"), ["duration_s=1.0", "transient_s=0.0", "seed=7"]
    )

    def clean_run(name: str) -> BagData:
        """A lockstep run; no node went on without an input (a stall of the loaded machine
        does not make one: test_lockstep_outlives_a_stall_of_the_whole_machine)."""
        bag = read_topics(Run(sc, tmp_path / name, progress=False).execute().out)
        missing = [e for e in bag.events if str(e["key"]).startswith("missing:")]
        assert not missing, json.dumps(missing, default=str)
        return bag

    a, b = clean_run("a"), clean_run("b")
    for topic, cols in a.topics.items():
        for f in cols:
            ia, ib = np.argsort(a.topics[topic]["tick"]), np.argsort(b.topics[topic]["tick"])
            np.testing.assert_array_equal(a.topics[topic][f][ia], b.topics[topic][f][ib])


def test_watchdog_brings_the_rig_to_its_safe_state_when_the_controller_dies(tmp_path: Path) -> None:
    # long enough that the kill lands mid-run even when this (normally scheduled) test process
    # gets little CPU beside the SCHED_FIFO graph, which runs at about 2x real time
    sc = apply_overrides(
        named("stochastic-skyhook-hil"),
        [
            "duration_s=8.0",
            "transient_s=0.0",
            "bridge.hold_ticks=100",
            "bridge.ramp_speed_mps=0.05",
        ],
    )
    run = Run(sc, tmp_path / "run", progress=False, stop_on_node_exit=False)
    th, box = run_in_thread(run)
    wait_progress(run)  # the run is well under way
    ctrl = next(p for p in run.procs if p.name == "controller")
    for child in _children(ctrl.popen.pid):  # the node itself, below our ros2 run
        os.kill(child, signal.SIGKILL)
    # once the bridge says STOPPED the record holds the whole sequence: the run is stopped
    # then (without the controller the lockstep graph crawls on at a few hundred samples a
    # second, its nodes waiting for the dead one's topic at every sample)
    bridge_log = run.out / "logs" / "bridge.log"
    deadline = time.monotonic() + 120
    while th.is_alive() and "rig STOPPED" not in bridge_log.read_text(errors="replace"):
        assert time.monotonic() < deadline, "no 'rig STOPPED' in bridge.log within 120 s"
        time.sleep(0.1)
    # the recorder takes the bridge's samples a little after the bridge's log says STOPPED:
    # a second for it to catch up on a loaded machine (a clean-clone CI run, 2026-12-22, had
    # the ramp's samples not yet recorded when the run was stopped at once)
    time.sleep(1.0)
    run.stop()
    th.join(timeout=120)
    result = box["result"]
    assert result.status == "failed" and run.dead_node == "controller", result.reason
    bag = read_topics(tmp_path / "run")
    cmd, act, fb = (bag.topics[t] for t in ("actuator/command", "actuator/state", "rig/feedback"))
    last_cmd = int(cmd["tick"].max())
    assert last_cmd < sc.n_ticks - 500  # it did die mid-run
    # the actuator's watchdog fires 20 samples after the last command, not later
    wd = act["tick"][act["status"] == 1]
    assert wd.size and last_cmd < wd.min() <= last_cmd + 25
    # the rig: safe hold, then ramp, then stopped at zero compression
    status = fb["status"][np.argsort(fb["tick"])]
    assert {1, 2, 3} <= set(status.tolist())
    first_safe = int(np.argmax(status != 0))
    assert first_safe <= wd.min() + 5
    assert fb["fault_code"][np.argsort(fb["tick"])][-1] == 6  # FAULT_ACTUATOR
    assert abs(fb["z_meas"][np.argsort(fb["tick"])][-1]) == 0.0
    # each event once, not once per sample
    keys = [e["key"] for e in bag.events]
    assert keys.count("watchdog") == 1
    assert any(k.startswith("rig_status:SAFE_HOLD") for k in keys)
    status_file = json.loads((tmp_path / "run" / "status.json").read_text())
    assert status_file["status"] == "failed"


ESTOP = """
import sys, time, rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
from std_msgs.msg import Bool
rclpy.init()
n = Node('estop_button')
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
p = n.create_publisher(Bool, 'rig/estop', qos)
print('up', flush=True)
end = time.monotonic() + 60
while p.get_subscription_count() < 1 and time.monotonic() < end:
    rclpy.spin_once(n, timeout_sec=0.05)
print('matched' if p.get_subscription_count() else 'unmatched', flush=True)
sys.stdin.readline()               # the test says when: the run is under way
p.publish(Bool(data=True))
print('pressed', flush=True)
time.sleep(2.0)
"""


def test_emergency_stop_topic_stops_the_rig(tmp_path: Path) -> None:
    import subprocess
    import sys

    from hil_tools.run.orchestrator import DomainLease, ros_env

    sc = apply_overrides(
        named("stochastic-passive-hil"),
        [
            "duration_s=6.0",  # pressed at about 1.5 s; hold 50 samples, ramp at most 1.4 s
            "transient_s=0.0",
            "bridge.hold_ticks=50",
            "bridge.ramp_speed_mps=0.05",
            # one process per node, lockstep's default: composed, the 6 s ran at about 6x real
            # time and were over before the recorder's first progress line (a second of wall
            # time), so the button came after the loop's end
        ],
    )
    # the button is up (and discovering) before the graph starts, so that pressing it once the
    # run is under way is a single matched publish, not a process start racing the run
    lease = DomainLease()
    domain = lease.domain_id
    run = Run(sc, tmp_path / "run", progress=False, lease=lease)
    button = subprocess.Popen(
        [sys.executable, "-c", ESTOP],
        env=ros_env(domain),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    th = None
    try:
        assert button.stdout is not None and button.stdin is not None
        assert button.stdout.readline().strip() == "up"
        th, box = run_in_thread(run)
        assert button.stdout.readline().strip() == "matched"
        wait_progress(run)
        button.stdin.write("go\n")
        button.stdin.flush()
        assert button.stdout.readline().strip() == "pressed"
        assert th.is_alive(), "the run ended before the button was pressed"
        assert button.wait(timeout=30) == 0
    finally:
        if button.poll() is None:
            button.kill()
            button.wait()
        if th is not None:
            th.join(timeout=120)
        lease.release()
    # the rig left RUNNING: the run fails at once, named, and records the safe stop to
    # STOPPED (issue 34: a run whose rig stopped is never complete)
    res = box["result"]
    assert res.status == "failed", res.reason
    assert "rig stopped by the e-stop: EMERGENCY_STOP at tick" in res.reason, res.reason
    fb = read_topics(tmp_path / "run").topics["rig/feedback"]
    order = np.argsort(fb["tick"])
    status, fault, z = fb["status"][order], fb["fault_code"][order], fb["z_meas"][order]
    first = int(np.argmax(status != 0))
    assert 0 < first < sc.n_ticks
    assert fault[first] == 5  # FAULT_EMERGENCY_STOP
    assert status[-1] == 3 and z[-1] == 0.0  # stopped at zero compression
    assert np.all(status[first:] != 0)  # latched


def test_realtime_mode_is_paced_by_the_wall_clock_and_records_every_sample(tmp_path: Path) -> None:
    """Real time: the nodes pace themselves by the wall clock (never faster than real time),
    every sample still reaches the bag, and every node reports its release delay, overruns and
    late inputs; the plant reports the set-point -> force loop latency on its own clock, which
    in real time cannot be shorter than the bridge's wait for its next due sample."""
    sc = apply_overrides(
        named("bump-preview-hil"),
        [
            "duration_s=2.0",
            "clock_mode=realtime",
            # composed, the real-time default: each node still paces itself and reports its
            # own release delays. One process per node in real time does not hold on a loaded
            # 2-core CI runner (2026-12-22: "STALE_COMMAND at tick 1277", then "ACTUATOR_FAULT
            # at tick 202"), and a stall rightly stops the rig and fails the run; that wiring
            # in real time is tested for what holds there (test_safety, test_realtime_link).
            # What is tested here is the pacing and the diagnostics, not the verdict on a slow
            # minute: the watchdogs and the late budget wait longer.
            "compose=true",
            "max_late_share=1",
            *(
                f"{n}.watchdog_ticks=200"
                for n in ("controller", "actuator_valve", "bridge", "plant")
            ),
        ],
    )
    result = Run(sc, tmp_path / "run", progress=False).execute()
    assert result.ok, result.reason
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    assert timing["clock_mode"] == "realtime"
    assert timing["wall_time_s"] >= 0.95 * timing["sim_time_s"]
    bag = read_topics(tmp_path / "run")
    report = tick_report(bag, sc.n_ticks)
    assert all(r["missing"] == 0 for r in report.values()), report
    last: dict = {}
    for d in bag.diagnostics:
        last[d["name"]] = d
    assert set(last) == {"/road_preview", "/plant", "/controller", "/actuator_valve", "/bridge"}
    for name, d in last.items():
        assert d["clock_mode"] == "realtime", name
        assert int(d["tick"]) > 0, name  # (the last report before the recorder stopped)
        for key in (
            "release_p50_us",
            "release_p99_us",
            "release_max_us",
            "overruns",
            "late_inputs",
            "release_200us_or_more",
            "release_n",
        ):
            assert key in d, (name, key)
        assert 0.0 <= float(d["release_p50_us"]) <= float(d["release_max_us"])
        # every sample computed so far has a release delay; overruns are among the late ones
        assert int(d["release_n"]) >= int(d["tick"])
        assert int(d["overruns"]) <= int(d["release_200us_or_more"]) <= int(d["release_n"])
    assert int(last["/road_preview"]["late_inputs"]) == 0  # it has no inputs
    # the loop latency: the plant's fullest report (a report made before the rig's first
    # answers came back has none; under a loaded CI runner the last one may be such a report)
    plant = max(
        (d for d in bag.diagnostics if d["name"] == "/plant"),
        key=lambda d: int(d.get("loop_latency_n", 0)),
    )
    assert int(plant["loop_latency_n"]) > 100
    assert 300.0 <= float(plant["loop_latency_p50_us"]) <= float(plant["loop_latency_max_us"])


def test_realtime_catch_up_after_a_stall_drops_and_counts_the_stale_samples(tmp_path: Path) -> None:
    """With ``catchup_ticks`` set, a node stopped for 300 ms (SIGSTOP, then SIGCONT) computes
    the samples it missed without publishing them: the event says so, the bag is missing them,
    and its readers count them as late inputs instead of receiving a burst of stale samples."""
    sc = apply_overrides(
        named("stochastic-passive-hil"),
        [
            "duration_s=4.0",
            "transient_s=0.0",
            "clock_mode=realtime",
            "compose=false",  # a node process of its own, stopped
            "controller.catchup_ticks=5",
            # the stall is 300 samples: watchdogs that wait longer, so that the rig stays
            # RUNNING and the run completes (a rig that stopped ends the run at once, issue 34,
            # and what is tested here is the catch-up, counted to the run's end)
            *(
                f"{n}.watchdog_ticks=1000"
                for n in ("controller", "actuator_valve", "bridge", "plant")
            ),
        ],
    )
    run = Run(sc, tmp_path / "run", progress=False)
    th, box = run_in_thread(run)
    wait_progress(run)
    ctrl = next(p for p in run.procs if p.name == "controller")
    (pid,) = _children(ctrl.popen.pid)
    stall([pid], 0.3)
    th.join(timeout=120)
    assert box["result"].ok, box["result"].reason
    bag = read_topics(tmp_path / "run")
    assert not np.any(bag.topics["rig/feedback"]["status"])  # the rig RUNNING throughout
    report = tick_report(bag, sc.n_ticks)
    assert report["actuator/command"]["missing"] >= 200, report["actuator/command"]
    assert any(
        e["key"] == "catching_up" and "controller" in e.get("name", "") for e in bag.events
    ), bag.events
    last: dict = {}
    for d in bag.diagnostics:
        last[d["name"]] = d
    assert int(last["/controller"]["dropped_outputs"]) >= 200
    assert int(last["/actuator_valve"]["late_inputs"]) >= 200
    # the actuator computed those samples from a stale command: its fidelity says so
    act = last["/actuator_valve"]
    assert int(act["stale_samples"]) >= 200
    assert float(act["fresh_fraction"]) == pytest.approx(
        1 - int(act["stale_samples"]) / int(act["samples_computed"]), abs=1e-6
    )
