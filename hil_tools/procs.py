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
