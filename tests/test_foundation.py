"""ros2 run, the message package over real DDS, and clean signal handling."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_tools.run.orchestrator import DomainLease, ros_env

HERE = Path(__file__).resolve().parent
HELPER = HERE / "helpers" / "msg_roundtrip.py"


#: every test here starts ROS processes
pytestmark = pytest.mark.graph


@pytest.fixture
def domain():
    lease = DomainLease()
    yield lease.domain_id
    lease.release()


class Procs:
    """Processes a test started; all of them are stopped at the end, also on failure."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.procs: list[subprocess.Popen[str]] = []

    def start(self, cmd: list[str]) -> subprocess.Popen[str]:
        p = subprocess.Popen(
            cmd,
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.procs.append(p)
        return p

    def stop_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


@pytest.fixture
def procs(domain):
    pr = Procs(ros_env(domain))
    yield pr
    pr.stop_all()


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, **kw)


def test_ros2_help_names_the_verbs_this_stand_in_provides() -> None:
    out = run(["ros2", "--help"])
    if "airspring-hil" not in out.stdout:
        pytest.skip("the real ros2cli is installed")
    assert out.returncode == 0
    for verb in ("run", "topic", "node", "param", "bag", "interface"):
        assert f"\n    {verb} " in out.stdout, verb
    bad = run(["ros2", "launch", "x"])
    assert bad.returncode == 2 and "invalid choice: 'launch'" in bad.stderr


def test_ros2_run_unknown_package_and_executable() -> None:
    out = run(["ros2", "run", "no_such_package", "x"])
    assert out.returncode == 1 and "Package 'no_such_package' not found" in out.stderr
    out = run(["ros2", "run", "quarter_car_sim", "no_such_exe"])
    assert out.returncode == 1 and "No executable found" in out.stderr


def test_ros2_run_passes_arguments_prefix_and_exit_code(tmp_path: Path) -> None:
    marker = tmp_path / "prefix-ran"
    # --prefix runs before the executable; a bad parameter is passed through and rejected
    out = run(
        [
            "ros2",
            "run",
            "--prefix",
            f'sh -c \'touch {marker}; exec "$0" "$@"\'',
            "hil_runtime",
            "sim_clock",
            "--ros-args",
            "-p",
            "duration_s:=-5.0",
        ]
    )
    assert marker.exists()
    assert out.returncode == 1, out.stdout + out.stderr
    assert "duration_s" in out.stdout
    out = run(["ros2", "run", "test_rig_bridge", "bridge", "--ros-args", "-p", "typo_param:=1"])
    assert out.returncode == 1 and "unknown parameter(s) ['typo_param']" in out.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_nodes_stop_cleanly_within_a_second(procs: Procs, sig: signal.Signals) -> None:
    p = procs.start(["ros2", "run", "suspension_controller", "controller"])
    time.sleep(4.0)  # imported and spinning
    assert p.poll() is None
    t0 = time.monotonic()
    p.send_signal(sig)  # to our ros2 run, which forwards it to the node
    rc = p.wait(timeout=5)
    assert time.monotonic() - t0 < 1.0
    assert rc == 0, p.stdout.read() if p.stdout else ""


def test_two_nodes_started_by_ros2_run_deliver_over_dds(procs: Procs) -> None:
    procs.start(
        [
            "ros2",
            "run",
            "quarter_car_sim",
            "road_preview",
            "--ros-args",
            "-p",
            "road:=bump",
            "-p",
            "bump_start_s:=0.0",
            "-p",
            "preview_ticks:=3",
        ]
    )
    procs.start(["ros2", "run", "quarter_car_sim", "actuator_valve"])
    # actuator_valve, in lockstep with no command, publishes its first state only: one is
    # waited for (waiting for more ran into the helper's 30 s limit)
    rx = procs.start([sys.executable, str(HELPER), "receive", "road/preview,actuator/state:1", "5"])
    out, _ = rx.communicate(timeout=60)
    got = {
        json.loads(line)["topic"]: json.loads(line)["messages"]
        for line in out.splitlines()
        if line.startswith("{")
    }
    road = {m["tick"]: m for m in got["road/preview"]}
    assert {0, 1, 2} <= set(road)
    import math

    # bump from t = 0: z_R(t) = h/2 (1 - cos(2 pi v t / L)), at tick 2 (t = 2 ms)
    v, length, h = 10 / 3.6, 1.0, 0.05
    expect = h / 2 * (1 - math.cos(2 * math.pi * v * 0.002 / length))
    assert road[2]["z_r"] == pytest.approx(expect, rel=1e-12)
    assert len(road[2]["z_r_ahead"]) == 3 and road[2]["preview_dt"] == 1e-3
    assert road[2]["header"]["nanosec"] == 2_000_000
    act = got["actuator/state"][0]
    assert act["delta_f_act"] == 0.0 and act["status"] == 0
    assert act["a_l"] == pytest.approx(2196e-6, rel=1e-3)


def test_every_message_type_crosses_dds_intact(procs: Procs) -> None:
    procs.start([sys.executable, str(HELPER), "publish", "20"])
    topics = (
        "road/preview,quarter_car/state,actuator/command,actuator/state,rig/command,rig/feedback"
    )
    rx = procs.start([sys.executable, str(HELPER), "receive", topics])
    out, _ = rx.communicate(timeout=60)
    sys.path.insert(0, str(HERE / "helpers"))
    import msg_roundtrip as mr

    lines = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(lines) == 6
    for item in lines:
        msgs = item["messages"]
        assert msgs, item["topic"]
        first = msgs[0]
        i = first["header"]["sec"] - 1000
        assert first == mr.fields_of(mr.known(item["topic"], i))
