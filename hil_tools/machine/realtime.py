"""The machine's real-time means, used by a run and by ``scripts/rt_check``: may this user
use SCHED_FIFO, and a PM QoS request that keeps idle CPUs from halting while a loop runs."""

from __future__ import annotations

import os
import struct
import subprocess
import sys


def realtime_allowed(priority: int) -> int:
    """``priority`` when this user may use SCHED_FIFO (tried in a child process), else 0."""
    if priority <= 0:
        return 0
    probe = f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({priority}))"
    ok = subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0
    return priority if ok else 0


class CpuLatencyRequest:
    """A PM QoS request for 0 us CPU wake-up latency (``/dev/cpu_dma_latency``), held while
    the graph runs: idle CPUs poll instead of halting.

    Why: on a virtual machine (cpuidle driver haltpoll) a halted vCPU that is woken pays a
    wake-up latency before the woken thread runs at speed, and the graph wakes threads many
    times per sample; the effect on a publish and on the graph is measured in bench/RESULTS.md.
    It is what cyclictest and other real-time test tools do. The kernel drops the request
    when the file is closed, also when the process dies. Needs root; without it the run goes
    on as before.
    """

    PATH = "/dev/cpu_dma_latency"

    def __init__(self, enabled: bool = True) -> None:
        self.fd: int | None = None
        self.reason = "not requested"
        if not enabled:
            return
        try:
            fd = os.open(self.PATH, os.O_WRONLY)
        except OSError as exc:
            self.reason = f"not available ({exc})"
            return
        try:
            os.write(fd, struct.pack("i", 0))
        except OSError as exc:
            os.close(fd)
            self.reason = f"not accepted ({exc})"
            return
        self.fd, self.reason = fd, "held: 0 us"

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
