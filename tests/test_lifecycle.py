"""A node's end (hil_runtime.lifecycle.run_node): a clean-up that hangs never keeps the process
alive past its bound, whether it hangs with Python's GIL free (the watchdog thread exits with
the node's own code) or held (faulthandler's thread, which needs no GIL, exits with the
tracebacks in the log), so the orchestrator's SIGKILL is never what ends it."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

CHILD = """
import ctypes, sys, time
from hil_runtime import lifecycle
lifecycle.SHUTDOWN_TIMEOUT_S, lifecycle.STUCK_GRACE_S = 0.5, 0.5
HELD = sys.argv[1] == "held"

class Stuck:
    def run(self):
        return 7
    def destroy_node(self):
        if HELD:  # libc's sleep through PyDLL: the GIL stays held, no Python thread runs
            ctypes.PyDLL(None).sleep(30)
        time.sleep(30)  # the GIL free: the watchdog thread runs

sys.exit(lifecycle.run_node(Stuck, []))
"""


@pytest.mark.parametrize("gil", ["free", "held"])
def test_a_stuck_clean_up_ends_the_process_within_its_bound(gil: str) -> None:
    t0 = time.monotonic()
    res = subprocess.run(
        [sys.executable, "-c", CHILD, gil], capture_output=True, text=True, timeout=20
    )
    took = time.monotonic() - t0
    if gil == "free":
        assert res.returncode == 7, res.stderr  # the node's own exit code
        assert "clean-up took longer than 0.5 s; exiting" in res.stderr
    else:
        assert res.returncode == 1, res.stderr  # faulthandler's exit
        assert "Timeout (0:00:01)!" in res.stderr and "destroy_node" in res.stderr, res.stderr
    assert took < 10.0, f"{took:.1f} s"
