"""The kernel's real-time budget during a run: was the loop throttled? (issue 34)

Linux lets the SCHED_FIFO threads of a CPU run ``sched_rt_runtime_us`` of every
``sched_rt_period_us`` (950 ms of 1 s by default). A CPU whose real-time threads reach it is
*throttled*: none of them runs again until the period ends, a stall of up to 50 ms. A 1 kHz
loop that sleeps every period seems far from it, but the graph's real-time load per CPU is
what counts: one process per node on two cores here ran up to 842-950 ms of a second under
SCHED_FIFO on a CPU, reached the budget in slower minutes, stopped for 49-83 samples, and the
rig's own watchdog (20 samples) stopped the rig (bench/writer_priority.json).

The kernel shows it per CPU in ``/sys/kernel/debug/sched/debug`` (``rt_rq[N]:/``:
``.rt_throttled``, and ``.rt_time``, the real-time threads' time in the current period). The
orchestrator samples it in a real-time run under SCHED_FIFO (:class:`RtBudgetWatch`, every
50 ms; a read costs about 0.75 ms of the orchestrator's CPU, at normal priority) where the
file is readable (root, debugfs mounted); ``status.json`` keeps the report, and a failed or
incomplete run names a throttle. Pure functions plus one reader thread.
"""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path
from typing import Any

SCHED_DEBUG = Path("/sys/kernel/debug/sched/debug")
RT_RUNTIME = Path("/proc/sys/kernel/sched_rt_runtime_us")
_RT_RQ = re.compile(
    r"^rt_rq\[(\d+)\]:/\n(?:\s+\..*\n)*?\s+\.rt_throttled\s+: (\d+)\n\s+\.rt_time\s+: ([\d.]+)",
    re.M,
)
#: samples kept of the throttles seen (the first ones: the report stays small)
KEEP = 10


def parse(text: str) -> dict[int, tuple[bool, float]]:
    """Per CPU of a ``sched/debug`` text: (throttled now, real-time time this period [ms])."""
    return {int(m.group(1)): (m.group(2) != "0", float(m.group(3))) for m in _RT_RQ.finditer(text)}


def rt_runtime_us(path: Path = RT_RUNTIME) -> int | None:
    """The kernel's real-time budget per period [us] (-1: no throttling; None: unreadable)."""
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


class RtBudgetWatch:
    """Samples every CPU's real-time time and throttled flag while a run goes on.

    Use as a context manager; :meth:`report` after. Unreadable (no debugfs, not root): the
    report says so and nothing else is done."""

    def __init__(self, every_s: float = 0.05, path: Path = SCHED_DEBUG) -> None:
        self.every_s = every_s
        self.path = path
        self.readable = path.exists()
        self.samples = 0
        self.max_rt_ms: dict[int, float] = {}
        self.throttled: list[dict[str, float]] = []
        self.throttled_samples = 0
        self._t0 = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rt-budget", daemon=True)

    def look(self, text: str, t_s: float) -> None:
        """One sample ``text`` taken ``t_s`` after the start."""
        self.samples += 1
        for cpu, (thr, rt_ms) in parse(text).items():
            self.max_rt_ms[cpu] = max(self.max_rt_ms.get(cpu, 0.0), rt_ms)
            if thr:
                self.throttled_samples += 1
                if len(self.throttled) < KEEP:
                    self.throttled.append({"t_s": round(t_s, 2), "cpu": cpu})

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            try:
                text = self.path.read_text()
            except OSError:
                self.readable = False
                return
            self.look(text, time.monotonic() - self._t0)

    def __enter__(self) -> RtBudgetWatch:
        self._t0 = time.monotonic()
        if self.readable:
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def report(self) -> dict[str, Any]:
        """For status.json: what was seen (``throttled`` holds the first throttles;
        ``throttle`` is the :func:`phrase` of it, None when none was seen)."""
        r: dict[str, Any] = {
            "readable": self.readable and self.samples > 0,
            "rt_runtime_us": rt_runtime_us(),
            "samples": self.samples,
            "every_s": self.every_s,
            "max_rt_time_ms": {str(k): round(v, 1) for k, v in sorted(self.max_rt_ms.items())},
            "throttled_samples": self.throttled_samples,
            "throttled": self.throttled,
        }
        r["throttle"] = phrase(r)
        return r


def phrase(report: dict[str, Any] | None) -> str | None:
    """What a report says of a throttle, for a run's reason (None: none seen)."""
    if not report or not report.get("throttled"):
        return None
    first = report["throttled"][0]
    cpus = sorted({int(t["cpu"]) for t in report["throttled"]})
    budget = report.get("rt_runtime_us")
    of = f"{budget / 1000:g} ms per second" if isinstance(budget, int) and budget > 0 else "?"
    return (
        f"the kernel throttled the loop's real-time threads: CPU "
        f"{', '.join(map(str, cpus))} reached its real-time budget (sched_rt_runtime_us, {of})"
        f", first {first['t_s']:g} s into the run; a throttled CPU runs no SCHED_FIFO thread "
        "until the second ends (up to 50 samples)"
    )
