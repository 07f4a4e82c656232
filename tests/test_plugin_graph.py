"""A lab's own controller in the real node graph (issue 36): a plugin in a file outside the
repository runs in lockstep equal to the offline reference with the same plugin, in real time
composed and retuned by ``ros2 param set``; a plugin that fails ends the run cleanly, named in
one line, the rig's safe stop recorded; and the docs' design -> HiL commands run as written."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from graphutil import run_in_thread, wait_progress
from test_graph import _assert_equals_reference
from test_plugin import FAULTY, SKYHOOK
from test_tuning import _ros2

from hil_tools.analysis import analyze
from hil_tools.bagio import read_topics
from hil_tools.orchestrator import Run, ros_env
from hil_tools.scenario import apply_overrides, named

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]


def test_a_plugin_from_a_file_outside_the_repository_runs_in_lockstep_as_the_reference(
    tmp_path: Path,
) -> None:
    law = tmp_path / "lab" / "my_skyhook.py"
    law.parent.mkdir()
    law.write_text(SKYHOOK, encoding="utf-8")
    sc = apply_overrides(
        named("bump-passive-hil"),
        ["duration_s=2.0", f"controller.plugin={law}:Skyhook", "controller.params.k=-1750"],
    )
    res = Run(sc, tmp_path / "r", progress=False).execute()
    assert res.ok, res.reason
    _assert_equals_reference(read_topics(tmp_path / "r"), sc)
    params = (tmp_path / "r" / "params" / "controller.yaml").read_text()
    assert "params:" in params and "k: -1750" in params  # the plugin's, as ROS reads them


def test_a_plugin_that_raises_fails_the_run_in_one_line_and_stops_the_rig(
    tmp_path: Path,
) -> None:
    law = tmp_path / "faulty.py"
    law.write_text(FAULTY, encoding="utf-8")
    sc = apply_overrides(
        named("bump-passive-hil"),
        ["duration_s=3.0", f"controller.plugin={law}:Faulty", "controller.params.at=800"],
    )
    res = Run(sc, tmp_path / "r", progress=False).execute()
    assert res.status == "failed", res.reason
    first = res.reason.splitlines()[0]
    want = f"controller plugin {law}:Faulty failed at sample 800: ZeroDivisionError: division"
    assert first.startswith(want), res.reason
    status = json.loads((tmp_path / "r" / "status.json").read_text())
    assert status["status"] == "failed" and status["reason"].startswith(want), status
    fb = read_topics(tmp_path / "r").topics["rig/feedback"]
    order = np.argsort(fb["tick"])
    assert fb["status"][order][-1] == 3  # the safe stop recorded to STOPPED
    log = (tmp_path / "r" / "logs" / "controller.log").read_text()
    assert "Traceback" in log and "ZeroDivisionError" in log  # the traceback in the node's log
    (m,) = analyze([tmp_path / "r"], None, plots=False)
    assert not m["complete"]


def test_a_plugin_in_real_time_composed_retuned_by_ros2_param_set(tmp_path: Path) -> None:
    """The example package's groundhook (its entry point), composed in real time: complete,
    and ``params.k_ground`` set by ``ros2 param set`` is applied and recorded."""
    sc = apply_overrides(
        named("stochastic-passive-hil"),
        ["duration_s=6", "transient_s=0", "clock_mode=realtime", "controller.plugin=groundhook"],
    )
    run = Run(sc, tmp_path / "r", progress=False)
    th, box = run_in_thread(run)
    wait_progress(run)
    env = ros_env(int(json.loads((run.out / "manifest.json").read_text())["ros_domain_id"]))
    try:
        bad = _ros2(env, "param", "set", "/controller", "params.k_ground", "5.0")
        assert bad.returncode == 1, bad.stdout  # out of its table's range
        ok = _ros2(env, "param", "set", "/controller", "params.k_ground", "-800.0")
        assert ok.returncode == 0 and "Set parameter successful" in ok.stdout, ok.stderr
    finally:
        th.join(timeout=120)
    assert box["result"].ok, box["result"].reason
    bag = read_topics(run.out)
    assert [e for e in bag.events if str(e["key"]).startswith("param_set:params.k_ground@")]
    (m,) = analyze([run.out], None, plots=False)
    assert m["controller"] == "plugin groundhook"
    hour = ("fidelity", "real time not held")
    assert all(w.startswith(hour) for w in m["incomplete_because"]), m["incomplete_because"]


def test_the_docs_design_to_hil_commands_run_as_written(tmp_path: Path) -> None:
    """docs/guides/controllers.md, "From design to HiL in two commands", as written (in a
    folder of the test's own)."""
    page = (ROOT / "docs" / "guides" / "controllers.md").read_text()
    block = page.split("## 7. From design to HiL in two commands", 1)[1]
    lines = block.split("```bash", 1)[1].split("```", 1)[0].strip().splitlines()
    assert lines[0].startswith("scripts/design_controller optimize")
    for line in lines:
        out = subprocess.run(
            ["bash", "-c", f"{ROOT}/{line}"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert out.returncode == 0, (line, out.stdout[-2000:], out.stderr[-2000:])
    run = tmp_path / "runs" / "designed"
    c = yaml.safe_load((run / "scenario.yaml").read_text())
    assert c["nodes"]["controller"]["controller"] == "static"
    assert c["nodes"]["controller"]["k_dz_b"] < -1000


@pytest.mark.parametrize("package", ["lab_skyhook_c"])
def test_a_labs_own_controller_node_takes_the_controllers_place(
    tmp_path: Path, package: str
) -> None:
    """``nodes.controller.executable``: a lab's node of its own package in the workspace, in C
    on rcl (lab_skyhook_c) or in plain rclpy (lab_skyhook), none of the toolkit's code, runs in
    the toolkit controller's place; its lockstep record equals the built-in skyhook's offline
    reference to 1e-9. Its gain from the params file as any node's (here -2000: not the
    default). The rclpy example (lab_skyhook) runs in the contract test below, and records the
    same (add it here to see: 7 s more of the suite)."""
    sc = apply_overrides(
        named("bump-skyhook-hil"),
        [
            "duration_s=2.0",
            "compose=false",
            f"controller.executable={package}/skyhook_node",
            "controller.k_dz_b=-2000",
        ],
    )
    assert sc.executable("controller") == (package, "skyhook_node")
    res = Run(sc, tmp_path / "r", progress=False).execute()
    assert res.ok, res.reason
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["commands"]["controller"][2:4] == [package, "skyhook_node"]
    _assert_equals_reference(read_topics(tmp_path / "r"), sc)


def test_a_node_that_breaks_the_topic_contract_is_named_and_the_run_refused(
    tmp_path: Path,
) -> None:
    """A replacement that does not publish what the controller must: the recorder's start-up
    check names the topic without its writer, and the run does not start."""
    sc = apply_overrides(
        named("bump-skyhook-hil"),
        ["duration_s=2.0", "compose=false", "controller.executable=lab_skyhook/silent_node"],
    )
    res = Run(sc, tmp_path / "r", progress=False, wait_timeout_s=3.0).execute()
    assert res.status == "failed", res.reason
    assert "actuator/command" in res.reason, res.reason


def test_a_node_that_breaks_the_qos_and_topic_contract_is_refused_before_the_start(
    tmp_path: Path,
) -> None:
    """Before the run: the recorder reads every loop node's topics, types and QoS from
    discovery; a replacement that publishes its output best effort and does not subscribe one
    of its inputs is named on both counts, and no sample is run."""
    sc = apply_overrides(
        named("bump-skyhook-hil"),
        ["duration_s=2.0", "compose=false", "controller.executable=lab_skyhook/breaking_node"],
    )
    res = Run(sc, tmp_path / "r", progress=False, wait_timeout_s=3.0).execute()
    assert res.status == "failed", res.reason
    for breach in (
        "controller publishes actuator/command as best effort and volatile (the loop's QoS: "
        "reliable, transient local)",
        "controller has no subscription to quarter_car/state (airspring_msgs/msg/QuarterCarState)",
    ):
        assert breach in res.reason, res.reason
    timing = json.loads((tmp_path / "r" / "timing.json").read_text())
    assert timing["status"].startswith("graph_not_ready"), timing["status"]
