"""The kernel's real-time budget in a run (issue 34): the throttle read, reported and named,
and the bag writer's thread kept out of the loop's SCHED_FIFO."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hil_tools.analysis.verdict import RT_THROTTLED, incomplete_because
from hil_tools.machine import rtbudget

#: a cut of /sys/kernel/debug/sched/debug as this kernel (6.18) writes it: CPU 1 throttled
SCHED_DEBUG = """\
cpu#0, 2445.406 MHz
  .nr_running                    : 1
cfs_rq[0]:/
  .throttled                     : 0
  .throttle_count                : 0

rt_rq[0]:/
  .rt_nr_running                 : 1
  .rt_throttled                  : 0
  .rt_time                       : 412.250000
  .rt_runtime                    : 950.000000

dl_rq[0]:
  .dl_nr_running                 : 0
cpu#1, 2445.406 MHz
rt_rq[1]:/
  .rt_nr_running                 : 2
  .rt_throttled                  : 1
  .rt_time                       : 950.100000
  .rt_runtime                    : 950.000000
"""


def test_parse_reads_each_cpus_flag_and_time() -> None:
    assert rtbudget.parse(SCHED_DEBUG) == {0: (False, 412.25), 1: (True, 950.1)}
    assert rtbudget.parse("no scheduler here") == {}


def test_a_watch_reports_the_highest_time_and_the_first_throttles() -> None:
    w = rtbudget.RtBudgetWatch(path=Path("/nonexistent/sched/debug"))
    quiet = SCHED_DEBUG.replace(".rt_throttled                  : 1", ".rt_throttled : 0")
    w.look(quiet, 0.5)
    assert w.throttled == []
    for i in range(rtbudget.KEEP + 3):
        w.look(SCHED_DEBUG, 1.0 + i)
    r = w.report()
    assert r["samples"] == rtbudget.KEEP + 4
    assert r["max_rt_time_ms"] == {"0": 412.2, "1": 950.1}
    assert r["throttled_samples"] == rtbudget.KEEP + 3
    assert len(r["throttled"]) == rtbudget.KEEP  # the report stays small
    assert r["throttled"][0] == {"t_s": 1.0, "cpu": 1}
    assert r["readable"] is False  # the path did not exist: nothing was read by the thread
    assert r["throttle"] == rtbudget.phrase(r) and "CPU 1" in r["throttle"]


def test_an_unreadable_scheduler_leaves_the_run_alone() -> None:
    with rtbudget.RtBudgetWatch(every_s=0.01, path=Path("/nonexistent/sched/debug")) as w:
        pass
    r = w.report()
    assert not r["readable"] and r["samples"] == 0 and r["throttled"] == []
    assert rtbudget.phrase(r) is None and rtbudget.phrase(None) is None


def test_the_phrase_names_the_cpus_the_budget_and_the_time() -> None:
    r = {
        "rt_runtime_us": 950_000,
        "throttled": [{"t_s": 4.23, "cpu": 1}, {"t_s": 4.23, "cpu": 0}],
    }
    text = rtbudget.phrase(r)
    assert text is not None
    assert "CPU 0, 1" in text and "950 ms per second" in text and "4.23 s" in text


def test_a_throttle_explains_an_incomplete_run_and_is_no_reason_of_its_own() -> None:
    """incomplete_because lists the throttle after the reasons, only when there are some."""
    base = {"run_status": "completed", "ticks": 10, "expected_ticks": 10}
    throttle = "the kernel throttled the loop's real-time threads: ..."
    assert incomplete_because({**base, RT_THROTTLED: throttle}) == []
    why = incomplete_because({**base, "run_status": "failed", RT_THROTTLED: throttle})
    assert why == ["run failed", throttle]


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root (CAP_SYS_NICE)")
def test_the_bag_writer_thread_stays_out_of_the_loops_sched_fifo() -> None:
    """A thread marked as background work (the bag writer's) keeps normal scheduling when
    the process turns real time after it started, and turns normal if it started under
    SCHED_FIFO; every other thread is made SCHED_FIFO. In a process of its own (the test's
    own must not run real time)."""
    code = """
import os, threading
from hil_runtime import cpus, lifecycle

class Log:
    def warning(self, msg): raise SystemExit(msg)

ready, done = threading.Event(), threading.Event()
tids = {}
def background():
    cpus.background_thread()
    tids["bg"] = threading.get_native_id()
    ready.set(); done.wait()
def other():
    tids["other"] = threading.get_native_id()
    ready2.set(); done.wait()
ready2 = threading.Event()
a = threading.Thread(target=background); a.start(); ready.wait()
b = threading.Thread(target=other); b.start(); ready2.wait()
assert lifecycle.apply_realtime(10, Log())
pol = {k: os.sched_getscheduler(t) for k, t in tids.items()}
main = os.sched_getscheduler(0)
late_tid = {}
def late():  # started by a SCHED_FIFO thread: it inherits SCHED_FIFO, then leaves it
    before = os.sched_getscheduler(0)
    cpus.background_thread()
    late_tid["v"] = (before, os.sched_getscheduler(0))
c = threading.Thread(target=late); c.start(); c.join()
done.set(); a.join(); b.join()
lifecycle.drop_realtime()
assert pol == {"bg": os.SCHED_OTHER, "other": os.SCHED_FIFO}, pol
assert main == os.SCHED_FIFO
assert late_tid["v"] == (os.SCHED_FIFO, os.SCHED_OTHER), late_tid
assert cpus.is_background(tids["bg"]) and not cpus.is_background(tids["other"])
print("ok")
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
