"""Process helpers of the orchestrator's tools and tests."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import threading
import time
from pathlib import Path
from typing import Any


def children(pid: int) -> list[int]:
    """Direct children of ``pid`` (the node process below a ``ros2 run`` we started)."""
    out: list[int] = []
    with contextlib.suppress(OSError):
        for task in Path(f"/proc/{pid}/task").iterdir():
            with contextlib.suppress(OSError):
                out += [int(c) for c in (task / "children").read_text().split()]
    return out


def run_in_thread(run: Any) -> tuple[threading.Thread, dict[str, Any]]:
    box: dict[str, Any] = {}
    th = threading.Thread(target=lambda: box.setdefault("result", run.execute()))
    th.start()
    return th, box


def wait_progress(run: Any, timeout: float = 60.0, min_tick: int = 100) -> None:
    """Until the sim_clock reports a progress line at sample ``min_tick`` or later: the run is
    under way and every loop topic has delivered (a first line at tick 0 says only that the
    clock started; a test that kills a node then finds a graph still starting up)."""
    log = run.recorder_log
    deadline = time.monotonic() + timeout
    newest = -1
    while time.monotonic() < deadline:
        if log.exists():
            ticks = re.findall(r"progress tick=(\d+)", log.read_text())
            newest = int(ticks[-1]) if ticks else -1
            if newest >= min_tick:
                return
        time.sleep(0.05)
    raise AssertionError(
        f"the run did not get under way within {timeout} s: waited for a progress line at "
        f"sample {min_tick} or later in {log}, the newest was "
        + (f"sample {newest}" if newest >= 0 else "none")
    )


def stall(pids: list[int], seconds: float) -> None:
    """Stop the processes ``pids`` (SIGSTOP) for ``seconds``, then let them go on (SIGCONT,
    whatever happened meanwhile): a stall of theirs, as when the host takes the vCPUs."""
    for pid in pids:
        os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        for pid in pids:
            os.kill(pid, signal.SIGCONT)


def at_graph_priority(run_dir: Path) -> Any:
    """A ``preexec_fn`` that puts a process started beside a running graph (a stranger's
    writer in a test) at the run's SCHED_FIFO priority (its manifest's
    ``rt_priority``); None when the run has none.

    Why: a lockstep graph runs as fast as it can at SCHED_FIFO on both cores, and a normally
    scheduled process beside it gets a small share: rclpy's start-up (0.4 s of CPU) took
    2.3-4.2 s of wall time beside such a graph here, 0.4-1.0 s beside the same graph run at
    normal priority (a probe process, four tries each, 2026-12-18). What such a process tests
    (a writer refused) does not depend on its priority; the wait for it does."""
    import json

    try:
        prio = int(json.loads((run_dir / "manifest.json").read_text()).get("rt_priority", 0))
    except (OSError, ValueError):
        return None
    if prio <= 0:
        return None

    def preexec() -> None:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))

    return preexec
