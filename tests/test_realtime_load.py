"""Real time beside other work (issue 35): on a lab PC that runs other programs, a run that
lost real time says so, and the e-stop and the rig's safe stop still work.

The load is the bench's (hil_tools.machine.loadgen: CPU, memory bandwidth, disk writes with fsync,
localhost UDP, ordinary processes at normal priority), started and stopped by each test.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from graphutil import children, run_in_thread, stall, wait_progress
from test_graph import ESTOP

from hil_tools.analysis.report import _with_ci
from hil_tools.analysis.runs import analyze
from hil_tools.bags.bagio import read_topics
from hil_tools.machine.loadgen import Load
from hil_tools.run.orchestrator import DomainLease, Run, ros_env
from hil_tools.run.scenario import apply_overrides, named

pytestmark = [
    pytest.mark.graph,
    pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs"),
]

#: the loop on the last CPU, the load and the run's other work elsewhere or everywhere
LOOP_CPU = max(os.sched_getaffinity(0))


def _link(seconds: float, *extra: str):  # type: ignore[no-untyped-def]
    return apply_overrides(
        named("stochastic-preview-hil-udp"),
        [
            f"duration_s={seconds}",
            "transient_s=1.0",
            "clock_mode=realtime",
            "bridge.spring=linear",
            "rig_server=c",
            f"loop_cpus={LOOP_CPU}",
            *extra,
        ],
    )


def test_under_free_load_a_run_holds_its_budget_or_says_real_time_not_held(
    tmp_path: Path,
) -> None:
    """The virtual rig steps with the loop, so lateness never shows in its physics: 45-50 %
    of the samples late and yet complete before issue 35. Beside free load (on every CPU,
    the loop's too) the run is measured, and it is complete only within its budget; the
    report says "real time not held" beside sigma when it is not."""
    sc = apply_overrides(
        named("stochastic-preview-hil"),
        ["duration_s=3.0", "transient_s=0.5", "clock_mode=realtime", f"loop_cpus={LOOP_CPU}"],
    )
    with Load(("cpu", "mem", "disk", "net")):
        Run(sc, tmp_path / "r", progress=False).execute()
    (m,) = analyze([tmp_path / "r"], None, plots=False)
    assert m["late_share"] is not None and m["late_stretch_max"] is not None
    assert m["loop_cpus"] == str(LOOP_CPU) and m["loop_isolated"] is False
    timing = json.loads((tmp_path / "r" / "timing.json").read_text())
    assert set(timing["loop"]["node_cpus"].values()) == {str(LOOP_CPU)}
    assert timing["loop"]["writer_cpus"] != str(LOOP_CPU)
    late = m["late_share"] > m["max_late_share"]
    assert m["realtime_held"] is (not late)
    reasons = [w for w in m["incomplete_because"] if w.startswith("real time not held")]
    assert bool(reasons) is late, (m["late_share"], m["incomplete_because"])
    if late:  # the report's sigma cell says so (its tables: tests/test_realtime_budget.py)
        assert not m["complete"]
        assert "real time not held" in _with_ci(m, "body_acc_std_mps2")


def _press_estop(run: Run, lease: DomainLease) -> dict:
    """The e-stop button (tests/test_graph.py's) pressed once the run is under way."""
    button = subprocess.Popen(
        [sys.executable, "-c", ESTOP],
        env=ros_env(lease.domain_id),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    th = None
    box: dict = {}
    try:
        assert button.stdout is not None and button.stdin is not None
        assert button.stdout.readline().strip() == "up"
        th, box = run_in_thread(run)
        assert button.stdout.readline().strip() == "matched"
        wait_progress(run, min_tick=1000)
        button.stdin.write("go\n")
        button.stdin.flush()
        assert button.stdout.readline().strip() == "pressed"
        button.wait(timeout=30)
    finally:
        if button.poll() is None:
            button.kill()
            button.wait()
        if th is not None:
            th.join(timeout=120)
    return box


def test_the_e_stop_and_the_rigs_safe_stop_work_beside_load(tmp_path: Path) -> None:
    """Beside free load on every CPU, over the rig link (the C rig server) in real time: the
    e-stop stops the rig, latched, recorded to STOPPED, and the run fails naming it; and a
    loop stopped for half a second makes the rig stop itself on its command timeout, the run
    failing at once naming that."""
    lease = DomainLease()
    try:
        with Load(("cpu", "mem", "disk", "net")):
            sc = _link(5.0, "bridge.hold_ticks=50")
            box = _press_estop(Run(sc, tmp_path / "e", progress=False, lease=lease), lease)
            run = Run(_link(5.0), tmp_path / "s", progress=False, lease=lease)
            th, sbox = run_in_thread(run)
            wait_progress(run, min_tick=1500)
            compose = next(p for p in run.procs if p.name == "compose")
            stall(children(compose.popen.pid), 0.5)
            th.join(timeout=120)
    finally:
        lease.release()
    res = box["result"]
    assert res.status == "failed", res.reason
    assert "rig stopped by the e-stop: EMERGENCY_STOP at tick" in res.reason, res.reason
    fb = read_topics(tmp_path / "e").topics["rig/feedback"]
    order = np.argsort(fb["tick"])
    status, fault = fb["status"][order], fb["fault_code"][order]
    first = int(np.argmax(status != 0))
    assert fault[first] == 5 and np.all(status[first:] != 0)  # EMERGENCY_STOP, latched
    safe = json.loads((tmp_path / "e" / "timing.json").read_text())["safe_stop"]
    assert "stopped_tick" in safe and status[-1] == 3, safe  # the safe stop, to STOPPED
    res = sbox["result"]
    assert res.status == "failed", res.reason
    assert "rig stopped itself: STALE_COMMAND at tick" in res.reason, res.reason
    log = [json.loads(x) for x in (tmp_path / "s" / "logs" / "rig_emulator.jsonl").open()]
    statuses = [e.get("status") for e in log if e.get("event") == "status"]
    assert "SAFE_HOLD" in statuses and statuses[-1] == "STOPPED", statuses
    for run_dir in ("e", "s"):
        (m,) = analyze([tmp_path / run_dir], None, plots=False)
        assert not m["complete"]
