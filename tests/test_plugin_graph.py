"""A lab's own controller in the real node graph (issue 36): a plugin that fails ends the run
cleanly, named in one line, the rig's safe stop recorded; a node that breaks the topic contract
is named and the run refused. (The plugin file in lockstep equal to the reference, in real time
retuned by ``ros2 param set``, the lab's C node and design -> HiL: tests/test_tutorial.py, the
tutorial's commands as written.)"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_plugin import FAULTY

from hil_tools.analysis.runs import analyze
from hil_tools.bags.bagio import read_topics
from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import apply_overrides, named

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]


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
