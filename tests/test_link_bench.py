"""The link bench's bookkeeping (bench/link_realtime_bench.py), without running a graph: what
counts as a measured CPU per sample, and the per-configuration summary of the Done-when."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.append(str(Path(__file__).resolve().parents[1] / "bench"))

import link_realtime_bench as lb


def _run(label: str, complete: bool, stop: Any, cpu: int | None, why: list[str]) -> dict:
    throttle = next((w for w in why if w.startswith("the kernel throttled")), None)
    return {
        "label": label,
        "complete": complete,
        "rig_stop": stop,
        "rt_throttled": throttle,  # as metrics.json names it; the verdict appends it to why
        "cpu_us_per_sample": cpu,
        "incomplete_because": why,
        "goals": {"rig RUNNING throughout": stop is None},
    }


def test_a_cpu_is_measured_only_where_the_profile_window_saw_the_graph() -> None:
    assert lb.res_cpu_measured({"profile": {}}, 512.0)
    assert not lb.res_cpu_measured({"profile": {"ended_early": True}}, 512.0)
    assert not lb.res_cpu_measured({"profile": None}, 0.0)  # no graph in the window
    assert not lb.res_cpu_ok({"profile": {}}, 0.0, 900.0)  # 0 us is no goal met
    assert lb.res_cpu_ok({"profile": {}}, 850.0, 900.0)
    assert not lb.res_cpu_ok({"profile": {}}, 950.0, 900.0)


def test_the_summary_counts_each_configuration() -> None:
    stop = {"tick": 1638, "status": "SAFE_HOLD", "fault": "STALE_COMMAND"}
    runs = [
        _run("composed, c", True, None, 511, []),
        _run("composed, c", False, None, 588, ["fidelity 0.990 < 0.99"]),
        _run("one process per node, c", False, stop, None, ["run failed", "the kernel throttled"]),
        _run("one process per node, c", False, stop, 1768, ["run failed"]),
    ]
    composed, multi = lb.summary(runs)
    assert composed == {
        "label": "composed, c",
        "runs": 2,
        "complete": 1,
        "rig_running": 2,
        "rig_stopped": 0,
        "throttled": 0,
        "cpu_measured": 2,
        "cpu_min_us": 511,
        "cpu_max_us": 588,
    }
    assert (multi["complete"], multi["rig_stopped"], multi["throttled"]) == (0, 2, 1)
    assert (multi["cpu_measured"], multi["cpu_min_us"], multi["cpu_max_us"]) == (1, 1768, 1768)
    none = lb.summary([_run("x", False, stop, None, [])])[0]
    assert none["cpu_min_us"] is None and none["cpu_measured"] == 0
    # the throttle is counted from the run's rt_throttled, not from the reasons' wording
    quiet = _run("y", False, stop, None, ["run failed", "rt time: the kernel throttled it"])
    assert lb.summary([quiet])[0]["throttled"] == 0
    loud = {**quiet, "incomplete_because": [], "rt_throttled": "the kernel throttled ..."}
    assert lb.summary([loud])[0]["throttled"] == 1
