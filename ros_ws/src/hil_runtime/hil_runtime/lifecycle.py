"""The process lifecycle of a node: start, real-time priority, bounded clean-up."""

from __future__ import annotations

import contextlib
import faulthandler
import gc
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from rclpy._rclpy_pybind11 import RCLError  # rclpy has no public name for it
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from .basics import ParameterError
from .cpus import SCHED_LOCK, is_background
from .declare import reject_undeclared


def _threads() -> list[int]:
    """The thread ids of this process."""
    return [int(t.name) for t in Path("/proc/self/task").iterdir()]


def apply_realtime(priority: int, logger: Any) -> bool:
    """Run every thread of this process (the node's and Fast DDS's) under SCHED_FIFO, but
    the background work's (:func:`hil_runtime.cpus.background_thread`: the bag writer).

    A woken node then no longer waits behind other runnable threads (the effect on the
    lockstep speed is measured in bench/RESULTS.md).
    Needs CAP_SYS_NICE (root); without it a warning is logged and the node runs as before.
    The loop never spins (it blocks in the wait set), so a FIFO node cannot starve the machine;
    the kernel's RT throttling (sched_rt_runtime_us) remains the backstop.
    """
    if priority <= 0:
        return False
    param = os.sched_param(priority)
    try:
        with SCHED_LOCK:  # the bag writer's thread stays at normal priority (cpus.py)
            for tid in _threads():
                if not is_background(tid):
                    os.sched_setscheduler(tid, os.SCHED_FIFO, param)
    except (PermissionError, OSError) as exc:
        logger.warning(f"rt_priority {priority} not applied ({exc}); running without SCHED_FIFO")
        return False
    return True


#: mlockall flags: the pages mapped now and every page mapped later (Linux)
MCL_CURRENT, MCL_FUTURE = 1, 2


def lock_memory(logger: Any) -> bool:
    """Lock every page of the process in RAM, now and later (``mlockall``): no page fault,
    and no page paged out, while the loop runs. Needs CAP_IPC_LOCK (root) or a large enough
    RLIMIT_MEMLOCK; without, a warning and nothing else."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))
    except (OSError, AttributeError) as exc:
        logger.warning(f"lock_memory not applied ({exc})")
        return False
    return True


def quiet_gc() -> None:
    """Keep Python's cyclic garbage collector out of the 1 ms loop.

    The loop creates no reference cycles (messages and floats are freed by reference counting),
    but a full collection walks every object of the process and stalls it for milliseconds.
    ``gc.freeze`` moves everything built at start-up out of the collector's reach and
    ``gc.disable`` stops automatic collections for the rest of the run.
    """
    gc.collect()
    gc.freeze()
    gc.disable()


def run_node(
    factory: Callable[[], Any], args: list[str] | None = None, interrupted_rc: int = 0
) -> int:
    """``main`` of every node: init, build, run, clean up.

    Returns what ``node.run()`` returns (None counts as 0), 1 on bad parameters, and
    ``interrupted_rc`` when the run is ended by SIGINT/SIGTERM (0 for the loop nodes, whose
    normal end that is).
    """
    die_with_parent()
    rclpy.init(args=args)
    try:
        node = factory()
        for each in getattr(node, "nodes", [node]):  # a composed graph: each of its nodes
            reject_undeclared(each)
    except (ParameterError, ParameterException) as exc:
        print(f"error: {exc}", flush=True)
        rclpy.try_shutdown()
        return 1
    rc = 1
    try:
        rc = node.run() or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = interrupted_rc
    except RCLError:
        # SIGTERM: rclpy's handler shuts the context down, and the loop's next publish or
        # take fails on it; that is the signal's end, not an error (issue 24)
        if rclpy.ok():
            raise
        rc = interrupted_rc
    finally:
        # the run is over: no real-time priority for the clean-up (a clean-up that waits on
        # another thread must not be able to starve a core), and a bounded one: seen once
        # here, rclpy's destroy_node spun in Fast DDS and never returned
        ignore_stop_signals()
        drop_realtime()
        watchdog = threading.Timer(SHUTDOWN_TIMEOUT_S, _exit_stuck, (rc,))
        watchdog.daemon = True
        watchdog.start()
        # and one that needs no GIL: a clean-up stuck in rclpy's C++ with the GIL held (seen:
        # a node that ignored SIGINT and SIGTERM until the orchestrator's SIGKILL, 5 s on)
        # exits a little later, with every thread's traceback in its log
        faulthandler.dump_traceback_later(SHUTDOWN_TIMEOUT_S + STUCK_GRACE_S, exit=True)
        node.destroy_node()
        rclpy.try_shutdown()
        ignore_stop_signals()  # rclpy's shutdown puts back the handlers it found at init
        watchdog.cancel()
        faulthandler.cancel_dump_traceback_later()
    return rc


#: The signals that ask a node to stop (SIGUSR1: the recorder's safe stop).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)


def ignore_stop_signals() -> None:
    """Once the node is stopping, a second stop request has nothing left to do: ignored, it can
    neither raise KeyboardInterrupt in the clean-up (a traceback) nor kill the process while
    Python exits (Python puts its handlers back to the default action then, not an ignored
    one): seen as exit codes -10 and 254 when SIGTERM and the orchestrator's stop crossed."""
    for sig in STOP_SIGNALS:
        with contextlib.suppress(ValueError, OSError):  # not the main thread: nothing to do
            signal.signal(sig, signal.SIG_IGN)


#: Wall time the node's clean-up (destroy_node, shutdown) may take before the process exits
#: (with the node's own exit code); a clean-up that holds the GIL gets STUCK_GRACE_S more,
#: still before the orchestrator's SIGKILL (its INT_WAIT_S 3 s plus KILL_AFTER_S 2 s).
SHUTDOWN_TIMEOUT_S = 3.0
STUCK_GRACE_S = 0.5


def _exit_stuck(rc: int) -> None:
    sys.stderr.write(f"clean-up took longer than {SHUTDOWN_TIMEOUT_S} s; exiting\n")
    sys.stderr.flush()
    os._exit(rc)


def drop_realtime() -> None:
    """Every thread of this process back to normal scheduling (SCHED_OTHER)."""
    for tid in _threads():
        try:
            if os.sched_getscheduler(tid) != os.SCHED_OTHER:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


class OrphanCheck:
    """A node's own check that its graph is still there (no process is left behind).

    Gone when the parent process (``ros2 run``, the orchestrator) has changed, or, once the
    run has started, when no message at all arrived for ``timeout_s`` of wall time.
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.parent = os.getppid()

    def gone(self, started: bool, last_message_s: float) -> str:
        """Why the node should exit ("" while its graph is there)."""
        if os.getppid() != self.parent:
            return f"parent process {self.parent} is gone"
        idle = time.monotonic() - last_message_s
        if started and idle > self.timeout_s:
            return f"no message for {idle:.1f} s (orphan_timeout_s {self.timeout_s})"
        return ""


def die_with_parent() -> None:
    """Ask the kernel for SIGTERM when the parent process dies (Linux ``PR_SET_PDEATHSIG``),
    so that a node whose ``ros2 run`` wrapper was killed does not live on. A no-op elsewhere."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        return
