"""CPU sets as the kernel writes them (``0-1,3``), and where a thread may run (issue 35).

The loop's processes and threads run on the scenario's ``loop_cpus``; the run's other work
(the orchestrator, the rig server, the bag writer's thread, the live view) on the others.
Pure functions over strings, plus two thin readers of ``/sys`` and one of the affinity.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

#: The kernel's CPUs isolated from the scheduler (``isolcpus=``), and the CPUs online.
ISOLATED = Path("/sys/devices/system/cpu/isolated")
ONLINE = Path("/sys/devices/system/cpu/online")


class CpuListError(ValueError):
    """A CPU list that is not the kernel's ``N,N-M`` form; the message says what was read."""


def parse_cpulist(text: str) -> frozenset[int]:
    """``"0-2,5"`` -> {0, 1, 2, 5}; ``""`` -> the empty set.

    Raises
    ------
    CpuListError
        On anything but comma-separated numbers and ascending ranges.
    """
    out: set[int] = set()
    for part in text.strip().split(","):
        part = part.strip()
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise CpuListError(f"not a CPU list: {text!r} (expected e.g. '1' or '0-1,3')") from None
        if a < 0 or b < a:
            raise CpuListError(f"not a CPU list: {text!r} (range {part!r})")
        out.update(range(a, b + 1))
    return frozenset(out)


def format_cpulist(cpus: set[int] | frozenset[int]) -> str:
    """{0, 1, 2, 5} -> ``"0-2,5"`` (the kernel's form); the empty set -> ``""``."""
    parts: list[str] = []
    run: list[int] = []
    for c in sorted(cpus):
        if run and c == run[-1] + 1:
            run.append(c)
            continue
        if run:
            parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
        run = [c]
    if run:
        parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
    return ",".join(parts)


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="ascii")
    except OSError:
        return ""


def online_cpus() -> frozenset[int]:
    """The CPUs online (``/sys/devices/system/cpu/online``; this process's affinity where the
    file cannot be read)."""
    text = _read(ONLINE)
    return parse_cpulist(text) if text.strip() else frozenset(os.sched_getaffinity(0))


def isolated_cpus() -> frozenset[int]:
    """The kernel's isolated CPUs (``isolcpus=`` on the command line), often none."""
    return parse_cpulist(_read(ISOLATED))


def affinity() -> str:
    """This thread's CPUs as a CPU list (what a node reports as where it ran)."""
    return format_cpulist(frozenset(os.sched_getaffinity(0)))


def pin_thread(cpus: frozenset[int]) -> bool:
    """Move the calling thread to ``cpus`` (none: left where it is). False when the kernel
    refused (a cpuset that does not hold them); the thread then stays where it was."""
    if not cpus:
        return False
    try:
        os.sched_setaffinity(0, cpus)
    except OSError:
        return False
    return True


#: the threads of this process that do the run's background work (the bag writer): they
#: never run under the loop's SCHED_FIFO (:func:`background_thread`)
_BACKGROUND: set[int] = set()
#: held while a thread's scheduling is set (:func:`background_thread`, and the loop's
#: ``apply_realtime`` over every thread), so that neither undoes the other
SCHED_LOCK = threading.Lock()


def background_thread() -> None:
    """Mark the calling thread as background work and run it at normal priority
    (SCHED_OTHER), now and when the process later turns real time.

    Why: a thread created by a SCHED_FIFO thread inherits its class, and one that compresses a
    bag chunk (zstd, 14-17 ms for 1 MiB of random doubles here) at the loop's priority cannot be
    preempted by the loop's threads of the same priority on its core: on two cores with one
    process per node that stalled a node by many samples (bench/RESULTS.md). At normal
    priority every loop thread preempts it; it only has to keep up on average (its queue)."""
    with SCHED_LOCK:
        _BACKGROUND.add(threading.get_native_id())
        try:
            if os.sched_getscheduler(0) != os.SCHED_OTHER:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:  # not permitted, or not Linux: it keeps the class it has
            pass


def is_background(tid: int) -> bool:
    """``tid`` was marked by :func:`background_thread`."""
    return tid in _BACKGROUND
