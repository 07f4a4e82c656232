"""The ros2 verbs an operator types, against a running graph (real DDS, the run's domain):
each output checked against the node's declared parameters, the wiring or the bag."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
from pathlib import Path

import pytest
import yaml
from graphutil import run_in_thread, wait_progress

from airspring_graph import spec
from hil_runtime import wiring
from hil_tools.bags.bagio import read_topics
from hil_tools.run.orchestrator import Run, ros_env
from hil_tools.run.scenario import apply_overrides, named

pytestmark = pytest.mark.graph  # every test here talks to a running graph

ROOT = Path(__file__).resolve().parents[1]
ROS2 = str(ROOT / "tools" / "ros2cli" / "ros2")


def _ros2(env: dict[str, str], *args: str, timeout: float = 40.0) -> subprocess.CompletedProcess:
    return subprocess.run([ROS2, *args], capture_output=True, text=True, timeout=timeout, env=env)


Verb = tuple[dict[str, str], tuple[str, ...]]


def _ros2_all(*verbs: Verb, timeout: float = 60.0) -> list[subprocess.CompletedProcess]:
    """Several verbs at once, each ``(env, args)``: without a daemon each one discovers the
    graph by itself for a second or two, so one after the other they took 13 s of the suite.
    Every process started is waited for, or killed at the timeout."""
    procs = [
        subprocess.Popen(
            [ROS2, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        for env, args in verbs
    ]
    out = []
    for p in procs:
        try:
            stdout, stderr = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            stdout, stderr = p.communicate()
        out.append(subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr))
    return out


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """A real-time run (long enough for every verb; the last test stops it), its environment,
    the run and its thread. Composed, the wiring a real-time scenario runs by default: one
    process per node on this 2-core machine falls behind now and then (its writers then skip
    samples and a rate of 860-900 Hz is the truth of the topic, not a fault of the verb)."""
    out = tmp_path_factory.mktemp("verbs") / "r"
    sc = apply_overrides(
        named("stochastic-skyhook-sim"),
        ["duration_s=300", "transient_s=0", "clock_mode=realtime"],
    )
    assert sc.compose
    run = Run(sc, out, progress=False)
    th, _box = run_in_thread(run)
    wait_progress(run)
    env = ros_env(int(json.loads((out / "manifest.json").read_text())["ros_domain_id"]))
    env["AIRSPRING_RUN"] = str(out)  # as `. ./env.sh RUN_DIR` and scripts/attach set it
    yield env, run, th
    run._on_signal(signal.SIGINT, None)  # as Ctrl-C on run_scenario: the run stops safely
    th.join(timeout=180)  # type: ignore[attr-defined]


def test_topic_list_info_and_node_verbs(live) -> None:  # type: ignore[no-untyped-def]
    env, _, _ = live
    fake = Path(env["AIRSPRING_RUN"]).parent / "fake"
    fake.mkdir(exist_ok=True)
    (fake / "manifest.json").write_text(json.dumps({"ros_nodes": ["/controller", "/no_such"]}))
    res, info, unknown, listed, missing, ni = _ros2_all(
        (env, ("topic", "list", "-t")),
        (env, ("topic", "info", "-v", "quarter_car/state")),
        (env, ("topic", "info", "/no/such/topic", "--spin-time", "0.5")),
        # the list waits for every node the joined run's manifest names (the flake: five of
        # seven listed 12 s into a run), or says which it did not see
        (env, ("node", "list")),
        ({**env, "AIRSPRING_RUN": str(fake)}, ("node", "list", "--spin-time", "1")),
        (env, ("node", "info", "/controller")),
    )
    assert res.returncode == 0, res.stderr
    listed_t = dict(re.findall(r"^(\S+) \[(.+)\]$", res.stdout, re.M))
    for lk in wiring.LOOP:
        assert listed_t[f"/{lk.topic}"] == lk.msg_type
    # composed: the nodes' and the recorder's inputs are handed over inside the process, so
    # the middleware has no reader of a loop topic (tests/test_compose.py has the rest)
    readers = 0
    # without a daemon each command discovers the graph anew; on a loaded machine a writer's
    # announcement may come late, so the command is asked again (at most three times in all)
    for _ in range(2):
        assert info.returncode == 0, info.stderr
        if f"Subscription count: {readers}" in info.stdout and "Node name: plant" in info.stdout:
            break
        info = _ros2(env, "topic", "info", "-v", "quarter_car/state")
    assert "Type: airspring_msgs/msg/QuarterCarState" in info.stdout
    assert "Publisher count: 1" in info.stdout and "Node name: plant" in info.stdout
    assert f"Subscription count: {readers}" in info.stdout
    assert "Reliability: RELIABLE" in info.stdout
    assert unknown.returncode == 1 and "Unknown topic '/no/such/topic'" in unknown.stderr
    assert listed.returncode == 0, listed.stderr
    assert {f"/{n}" for n in (*wiring.NODE_NAMES, "sim_clock")} <= set(listed.stdout.split())
    assert missing.returncode == 1, missing.stdout + missing.stderr
    assert "not seen within 1 s: /no_such (the nodes of run" in missing.stderr, missing.stderr
    assert ni.returncode == 0, ni.stderr
    subs = ni.stdout.split("Publishers:")[0]
    pubs = ni.stdout.split("Publishers:")[1].split("Service Servers:")[0]
    for lk in wiring.inputs_of("controller", "sim"):  # composed: handed over, no DDS reader
        assert f"/{lk.topic}:" not in subs, subs
    assert "/actuator/command: airspring_msgs/msg/ActuatorCommand" in pubs
    assert "/controller/get_parameters: rcl_interfaces/srv/GetParameters" in ni.stdout


def test_echo_hz_and_bw_keep_up_with_1_khz(live) -> None:  # type: ignore[no-untyped-def]
    env, _, _ = live
    echo, field, csv = _ros2_all(
        (env, ("topic", "echo", "--once", "actuator/command")),
        (env, ("topic", "echo", "--times", "3", "--field", "tick", "road/preview")),
        (env, ("topic", "echo", "--once", "--csv", "rig/command")),
    )
    assert echo.returncode == 0, echo.stderr
    msg = yaml.safe_load(echo.stdout.split("---")[0])
    assert set(msg) >= {"header", "tick", "u_act", "u_unsat", "saturated", "status"}
    ticks = [int(x) for x in field.stdout.split("---") if x.strip()]
    assert len(ticks) == 3 and ticks == sorted(ticks)
    assert len(csv.stdout.strip().split(",")) >= 5  # stamp (2), frame, tick, z_set, dz_set
    # the rate alone: no other verb starting beside it
    hz = _ros2(env, "topic", "hz", "--reports", "3", "quarter_car/state")
    assert hz.returncode == 0, hz.stderr
    rates = [float(r) for r in re.findall(r"average rate: ([\d.]+)", hz.stdout)]
    assert len(rates) == 3
    gaps = [float(g) for g in re.findall(r"max: ([\d.]+)s", hz.stdout)]
    if max(gaps) < 0.5:
        assert 900.0 < rates[-1] < 1100.0, hz.stdout  # real time: about 1 000 Hz
    else:
        # the reader itself was stalled (seen on a loaded CI runner: 1.4 s without a sample,
        # then the backlog at once): a rate by arrival times says nothing about the graph then
        assert rates[-1] > 500.0, hz.stdout
    bw = _ros2(env, "topic", "bw", "--reports", "1", "quarter_car/state")
    assert re.search(r"KB/s from \d+ messages", bw.stdout), bw.stdout


def test_param_verbs_show_the_declared_parameters(live) -> None:  # type: ignore[no-untyped-def]
    env, _, _ = live
    lst = _ros2(env, "param", "list", "/controller")
    assert lst.returncode == 0, lst.stderr
    names = {ln.strip() for ln in lst.stdout.splitlines()[1:]}
    assert set(spec.table("controller").names) <= names
    got = _ros2(env, "param", "get", "/controller", "k_dz_b")
    assert got.stdout.strip() == "Double value is: -1750.0"
    d = _ros2(env, "param", "describe", "/controller", "u_max", "controller")
    assert "Parameter name: u_max" in d.stdout and "Type: double" in d.stdout
    assert "Min value: 1.0" in d.stdout and "Max value: 1000000.0" in d.stdout
    assert d.stdout.split("Parameter name: controller")[1].count("Read only: true") == 1
    dump = yaml.safe_load(_ros2(env, "param", "dump", "/controller").stdout)
    params = dump["/controller"]["ros__parameters"]
    assert params["k_dz_b"] == -1750.0 and params["controller"] == "skyhook"
    # composed: every node of the process serves its own parameters (one services thread)
    plant = _ros2(env, "param", "get", "/plant", "m_b")
    assert plant.returncode == 0 and "Double value is:" in plant.stdout, plant.stdout + plant.stderr
    missing = _ros2(env, "param", "get", "/no_such_node", "x", "--spin-time", "0.5")
    assert missing.returncode == 1 and "Node not found" in missing.stderr


def test_pub_presses_the_estop_and_bag_info_reads_the_bag(live) -> None:  # type: ignore[no-untyped-def]
    env, run, th = live
    pub = _ros2(env, "topic", "pub", "--once", "rig/estop", "std_msgs/msg/Bool", "{data: true}")
    assert pub.returncode == 0 and "publishing #1" in pub.stdout, pub.stderr
    # the operator stops the run (Ctrl-C); the bag is closed and bag info reads it
    run._on_signal(signal.SIGINT, None)
    th.join(timeout=180)
    keys = {str(e["key"]) for e in read_topics(run.out).events}
    assert any(k.startswith("rig_status:") for k in keys), keys  # the e-stop reached the rig
    info = _ros2(env, "bag", "info", str(run.out / "bag"))
    assert info.returncode == 0, info.stderr
    assert "Storage id:        mcap" in info.stdout
    counts = dict(re.findall(r"Topic: (\S+) \| Type: \S+ \| Count: (\d+)", info.stdout))
    meta = yaml.safe_load((run.out / "bag" / "metadata.yaml").read_text())
    for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        assert int(counts[t["topic_metadata"]["name"]]) == t["message_count"]


def test_interface_show_expands_nested_types() -> None:
    env = dict(os.environ)
    res = _ros2(env, "interface", "show", "airspring_msgs/msg/RigFeedback")
    assert res.returncode == 0, res.stderr
    assert "std_msgs/Header header" in res.stdout
    assert "\tbuiltin_interfaces/Time stamp" in res.stdout and "\t\tint32 sec" in res.stdout
    assert "float64 f_meas" in res.stdout
    bad = _ros2(env, "interface", "show", "airspring_msgs/msg/Nope")
    assert bad.returncode == 1
