"""The orchestrator: scenarios, failure handling, crash safety, isolation of parallel runs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from graphutil import children as _children
from graphutil import run_in_thread as _run_in_thread
from graphutil import wait_progress as _wait_progress

from airspring_graph.reference import simulate
from hil_tools.analysis.rundata import load_run
from hil_tools.analysis.runs import metrics
from hil_tools.bags.bagio import read_topics, tick_report
from hil_tools.run.orchestrator import Run
from hil_tools.run.reference_config import graph_config
from hil_tools.run.scenario import apply_overrides, named

ROOT = Path(__file__).resolve().parents[1]
#: every test here starts a graph or a DDS process
pytestmark = pytest.mark.graph


def _fastdds_output(profile: Path) -> str:
    """What a process that builds a publisher prints with ``profile`` as its Fast DDS
    default profile."""
    from hil_tools.run.orchestrator import DomainLease, ros_env

    lease = DomainLease()
    try:
        env = ros_env(lease.domain_id)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
        code = (
            "import rclpy; from std_msgs.msg import String; rclpy.init(); "
            "n = rclpy.create_node('profile_check'); n.create_publisher(String, 't', 10); "
            "print('built'); n.destroy_node(); rclpy.shutdown()"
        )
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
        )
    finally:
        lease.release()
    return out.stdout + out.stderr


def test_the_runs_fastdds_profile_is_given_to_every_node_and_parses(tmp_path: Path) -> None:
    """The orchestrator's Fast DDS profile (config/fastdds_profile.xml) reaches the nodes'
    environment, Fast DDS reads it without an error, and the check would see one: a copy
    with a misspelt element is reported by Fast DDS's XML parser."""
    from hil_tools.run.orchestrator import FASTDDS_PROFILE, ros_env

    assert FASTDDS_PROFILE.is_file()
    env_before = os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    try:
        assert ros_env(0)["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(FASTDDS_PROFILE)
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = "/somewhere/mine.xml"  # the user's wins
        assert ros_env(0)["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/somewhere/mine.xml"
    finally:
        os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
        if env_before is not None:
            os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = env_before
    good = _fastdds_output(FASTDDS_PROFILE)
    assert "built" in good and "XMLPARSER" not in good and "Error" not in good, good
    bad = tmp_path / "bad.xml"
    bad.write_text(
        FASTDDS_PROFILE.read_text().replace(
            "<disable_heartbeat_piggyback>", "<disable_heartbeat_pigyback>", 1
        )
    )
    assert "XMLPARSER" in _fastdds_output(bad)


def test_run_folder_is_never_overwritten(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("data")
    out = subprocess.run(
        [str(ROOT / "scripts" / "run_scenario"), "bump-passive-sim", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "not empty" in out.stderr
    assert (tmp_path / "keep.txt").read_text() == "data"


def test_scenario_end_to_end_records_every_topic_at_1khz(tmp_path: Path) -> None:
    # 3 s: at least one report a second of wall time falls inside the run (1.5 s ran in less
    # than a second and held none in two fresh clones on 2026-12-22)
    sc = apply_overrides(named("bump-skyhook-hil"), ["duration_s=3.0"])
    res = Run(sc, tmp_path / "r", progress=False).execute()
    assert res.ok, res.reason
    for name in (
        "scenario.yaml",
        "manifest.json",
        "timing.json",
        "status.json",
        "params/controller.yaml",
        "logs/plant.log",
    ):
        assert (tmp_path / "r" / name).is_file(), name
    bag = read_topics(tmp_path / "r")
    rep = tick_report(bag, sc.n_ticks)
    assert set(rep) == {
        "road/preview",
        "quarter_car/state",
        "actuator/command",
        "actuator/state",
        "rig/command",
        "rig/feedback",
    }
    for topic, r in rep.items():
        assert r["samples"] == sc.n_ticks + 1 and r["missing"] == 0, (topic, r)
    # 1 kHz: stamps are tick x 1 ms of sim time, and the bag holds /clock and diagnostics too
    # (each node reports once a second of wall time)
    assert bag.counts.get("clock", 0) > 100 and bag.counts.get("diagnostics", 0) >= 1
    # the mcap library reads the bag too (with its embedded schemas)
    from mcap.reader import make_reader

    mcap_file = next((tmp_path / "r" / "bag").glob("*.mcap"))
    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    names = {s.name for s in summary.schemas.values()}
    assert "airspring_msgs/msg/RigFeedback" in names
    assert all(s.data for s in summary.schemas.values())  # definitions embedded


def test_a_node_killed_mid_run_fails_the_run_and_keeps_the_bag(tmp_path: Path) -> None:
    # long enough that the run is still going when a test process starved by the FIFO graph
    # (about 2.4x real time) gets to the kill; the kill ends it early
    sc = apply_overrides(named("stochastic-passive-sim"), ["duration_s=60", "transient_s=0"])
    run = Run(sc, tmp_path / "r", progress=False)
    th, box = _run_in_thread(run)
    _wait_progress(run)
    assert th.is_alive(), "the run ended before the kill"
    plant = next(p for p in run.procs if p.name == "plant")
    for c in _children(plant.popen.pid):
        os.kill(c, signal.SIGKILL)
    th.join(timeout=120)
    res = box["result"]
    assert res.status == "failed" and "plant" in res.reason
    assert all(p.popen.poll() is not None for p in run.procs)  # everything stopped
    assert json.loads((tmp_path / "r" / "status.json").read_text())["status"] == "failed"
    bag = read_topics(tmp_path / "r")
    assert not bag.truncated  # closed by the recorder
    assert 0 < bag.topics["quarter_car/state"]["tick"].size < sc.n_ticks
    m = metrics(load_run(tmp_path / "r"))
    assert m["complete"] is False and m["missing_ticks"] > 0


def test_a_recorder_killed_with_sigkill_leaves_a_readable_bag(tmp_path: Path) -> None:
    sc = apply_overrides(named("stochastic-skyhook-sim"), ["duration_s=60", "transient_s=0"])
    run = Run(sc, tmp_path / "r", progress=False)
    th, box = _run_in_thread(run)
    _wait_progress(run)
    time.sleep(1.5)
    assert th.is_alive(), "the run ended before the kill"
    log = (tmp_path / "r" / "logs" / "sim_clock.log").read_text()
    # every loop topic had delivered this sample before the kill (the recorder's own report)
    reported = int(log.rsplit("progress tick=", 1)[1].split()[0])
    clock = next(p for p in run.procs if p.name == "sim_clock")
    for c in _children(clock.popen.pid):
        os.kill(c, signal.SIGKILL)
    th.join(timeout=120)
    assert box["result"].status == "failed"
    bag_dir = tmp_path / "r" / "bag"
    assert not (bag_dir / "metadata.yaml").exists()
    bag = read_topics(bag_dir)
    assert bag.truncated
    ticks = bag.topics["quarter_car/state"]["tick"]
    assert ticks.size > 500
    # what is there is contiguous from 0, and only the open chunk is lost: at most
    # flush_period_s (0.25 s = 250 samples) before what the recorder had already reported
    assert np.array_equal(np.sort(ticks), np.arange(ticks.size))
    assert ticks.max() >= reported - 250
    m = metrics(load_run(tmp_path / "r"))
    assert m["bag_truncated"] and not m["complete"]


def test_two_runs_in_parallel_do_not_see_each_other(tmp_path: Path) -> None:
    a = Run(
        apply_overrides(named("bump-passive-sim"), ["duration_s=2"]), tmp_path / "a", progress=False
    )
    b = Run(
        apply_overrides(named("bump-preview-sim"), ["duration_s=2"]), tmp_path / "b", progress=False
    )
    (ta, ra), (tb, rb) = _run_in_thread(a), _run_in_thread(b)
    ta.join(timeout=180)
    tb.join(timeout=180)
    assert ra["result"].ok and rb["result"].ok
    ma = json.loads((tmp_path / "a" / "manifest.json").read_text())
    mb = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert ma["ros_domain_id"] != mb["ros_domain_id"]
    for run in (a, b):
        bag = read_topics(run.out)
        ref = simulate(graph_config(run.sc), run.sc.n_ticks)
        got = bag.topics["actuator/command"]
        assert got["tick"].size == run.sc.n_ticks + 1  # no sample of the other run
        np.testing.assert_allclose(
            got["u_act"][np.argsort(got["tick"])], ref["actuator/command"]["u_act"], atol=1e-9
        )


def test_sweep_runs_a_grid_and_writes_one_table(tmp_path: Path) -> None:
    spec = tmp_path / "sweep.yaml"
    spec.write_text(
        # composed and serial: the grid's table is tested here (tests/test_sweep.py has Dask)
        "base: bump-skyhook-sim\nset: [duration_s=1.0, compose=true]\n"
        "grid:\n  controller.k_dz_b: [-1000, -2500]\n"
    )
    out = subprocess.run(
        [
            str(ROOT / "scripts" / "run_sweep"),
            str(spec),
            "--out",
            str(tmp_path / "out"),
            "--jobs",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    import csv

    with open(tmp_path / "out" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["overrides"] for r in rows] == ["controller.k_dz_b=-1000", "controller.k_dz_b=-2500"]
    assert all(r["status"] == "completed" and r["complete"] == "True" for r in rows)
    # more skyhook gain, less body motion over the bump's tail: the runs really differ
    assert rows[0]["body_acc_std_mps2"] != rows[1]["body_acc_std_mps2"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("base: bump-skyhook-sim\ngrid: {}\n")
    out = subprocess.run(
        [str(ROOT / "scripts" / "run_sweep"), str(bad), "--out", str(tmp_path / "o2")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "grid" in out.stderr


def test_a_process_that_did_not_start_is_named_in_status_json(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A process of the run that fails at its start (here the rig server): the error goes to
    the caller and into status.json's reason, not only to the terminal."""
    from hil_tools.run import orchestrator

    def refuse(*_a: object, **_k: object) -> None:
        raise orchestrator.RunError("the rig emulator did not start:\nno port")

    monkeypatch.setattr(orchestrator.Run, "_start_emulator", refuse)
    sc = apply_overrides(named("bump-passive-hil-udp"), ["duration_s=1"])
    with pytest.raises(orchestrator.RunError, match="did not start"):
        orchestrator.Run(sc, tmp_path / "r", progress=False).execute()
    status = json.loads((tmp_path / "r" / "status.json").read_text())
    assert status["status"] == "failed"
    assert status["reason"].startswith("not started: the rig emulator did not start"), status
