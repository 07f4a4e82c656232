"""Where a run's processes run (issue 35): the loop on ``loop_cpus``, the rest elsewhere.

A lab's HiL PC does other work beside a run. Pinning the loop alone does not help (a normal
process beside it still takes its core); keeping the other work off the loop's CPUs does
(bench/RESULTS.md). So the loop's processes (the composed graph, or every node and the
recorder) and all their threads run on ``loop_cpus``; the run's other processes (the rig
server, the live view) and the orchestrator's own thread go to the remaining CPUs, and so
does the recorder's bag writer thread (the recorder's ``writer_cpus``). Other people's work is
kept off by the kernel (``isolcpus=``) or by ``scripts/isolate``, never by a run.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from hil_runtime.cpus import format_cpulist, isolated_cpus, online_cpus, parse_cpulist
from hil_runtime.params import SIM_CLOCK
from hil_tools.machine.isolate import shield

#: how loop_cpus are kept free of other work: the kernel's isolcpus, scripts/isolate, neither
#: (the recorder's parameter loop_isolation, which timing.json reports)
ISOLATIONS = SIM_CLOCK["loop_isolation"].choices


class PlacementError(ValueError):
    """loop_cpus that this machine cannot honour; the message says why and what to do."""


@dataclass(frozen=True)
class Placement:
    """The CPUs of a run's loop and of its other work."""

    #: the loop's CPUs; empty: not placed (everything runs where the scheduler puts it)
    loop: frozenset[int]
    #: the CPUs of the run's other work (empty when the loop is not placed)
    others: frozenset[int]
    #: one of :data:`ISOLATIONS`
    isolation: str
    #: scripts/isolate's cgroup for the run's loop processes (``cgroup.procs``), or None
    procs: Path | None = None

    @property
    def placed(self) -> bool:
        return bool(self.loop)

    def describe(self) -> str:
        """One line for the terminal and the manifest."""
        if not self.placed:
            return "loop not placed (no loop_cpus, no isolated CPUs)"
        how = {
            "isolcpus": "isolated by the kernel (isolcpus)",
            "isolate": "isolated by scripts/isolate",
            "none": "not isolated: other work may still run there",
        }[self.isolation]
        return (
            f"loop on CPU {format_cpulist(self.loop)} ({how}), the run's other work on CPU "
            f"{format_cpulist(self.others)}"
        )

    def place_loop(self, pid: int) -> None:
        """Put process ``pid`` (just started: one thread) and its threads on the loop's CPUs,
        first into scripts/isolate's cgroup where one holds them (outside it the isolated CPUs
        may not be allowed at all)."""
        if not self.placed:
            return
        if self.procs is not None:
            with contextlib.suppress(OSError):
                self.procs.write_text(str(pid), encoding="ascii")
        _set_affinity(pid, self.loop)

    def place_other(self, pid: int) -> None:
        """Put process ``pid`` and its threads on the run's other CPUs."""
        if self.placed:
            _set_affinity(pid, self.others)

    @contextlib.contextmanager
    def orchestrator(self) -> Iterator[None]:
        """The calling thread (the orchestrator's) on the other CPUs for the run, as it was
        afterwards; threads it starts meanwhile (the fault proxy) follow it."""
        if not self.placed:
            yield
            return
        old = os.sched_getaffinity(0)
        try:
            os.sched_setaffinity(0, self.others)
        except OSError:
            old = set()
        try:
            yield
        finally:
            if old:
                with contextlib.suppress(OSError):
                    os.sched_setaffinity(0, old)


def _set_affinity(pid: int, cpus: frozenset[int]) -> None:
    """Every thread of ``pid`` on ``cpus`` (a thread born later inherits its creator's)."""
    try:
        tids = [int(t.name) for t in Path(f"/proc/{pid}/task").iterdir()]
    except OSError:
        tids = [pid]
    for tid in tids:
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            os.sched_setaffinity(tid, cpus)


def _shield() -> tuple[frozenset[int], Path | None]:
    """scripts/isolate's isolated CPUs and cgroup, if it is active ((), None if not)."""
    s = shield()
    return (s.cpus, s.procs) if s is not None else (frozenset(), None)


def plan(loop_cpus: str | None) -> Placement:
    """The run's placement for the scenario's ``loop_cpus`` on this machine.

    None (the default): the kernel's isolated CPUs, else scripts/isolate's, else not placed.
    ``""``: not placed. Raises :class:`PlacementError` for CPUs this machine does not have
    online, or for a loop on every CPU (nothing left for the rig server and the recorder's
    writer: they would preempt the loop, or be starved by it).
    """
    online = online_cpus()
    kernel = isolated_cpus()
    shielded, procs = _shield()
    loop = (kernel or shielded) if loop_cpus is None else parse_cpulist(loop_cpus)
    if not loop:
        return Placement(frozenset(), frozenset(), "none")
    missing = loop - online
    if missing:
        raise PlacementError(
            f"loop_cpus {format_cpulist(loop)}: CPU {format_cpulist(missing)} not online "
            f"(online: {format_cpulist(online)})"
        )
    others = online - loop
    if not others:
        raise PlacementError(
            f"loop_cpus {format_cpulist(loop)} leaves no CPU for the run's other work (the "
            'orchestrator, the rig server, the bag writer); name fewer CPUs, or none ("")'
        )
    if loop <= kernel:
        isolation = "isolcpus"
    elif shielded and loop <= shielded:
        isolation = "isolate"
    else:
        isolation = "none"
    return Placement(loop, others, isolation, procs if isolation == "isolate" else None)
