"""Helpers of the graph tests: the processes below our own ``ros2 run``, runs in a thread."""

from __future__ import annotations

import threading
import time
from typing import Any

from hil_tools.procs import children

__all__ = ["children", "run_in_thread", "wait_progress"]


def run_in_thread(run: Any) -> tuple[threading.Thread, dict[str, Any]]:
    box: dict[str, Any] = {}
    th = threading.Thread(target=lambda: box.setdefault("result", run.execute()))
    th.start()
    return th, box


def wait_progress(run: Any, timeout: float = 60.0) -> None:
    """Until the sim_clock reports its first progress line (the run is under way)."""
    log = run.out / "logs" / "sim_clock.log"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if log.exists() and "progress tick=" in log.read_text():
            return
        time.sleep(0.05)
    raise AssertionError("the run did not start")
