"""timing.json's numbers (pure): strict JSON, and the recorder's own period and jitter."""

from __future__ import annotations

import math
import time
from typing import Any

from .diagnostics import page_faults
from .ticks import RunningStats


def finite(x: Any) -> Any:
    """``x`` with every float that is not finite replaced by None (for strict JSON)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    return x


def period_report(period: RunningStats, nominal: float) -> dict[str, dict[str, float]]:
    """The recorder's periods (its /clock publications; real time: one stride of samples each,
    ``nominal`` the stride's length [s]) as ``period_us`` and ``jitter_us`` (p50, p99, max; the
    jitter over the periods the reservoir keeps)."""
    us = 1e6
    jit = sorted(abs(p - nominal) for p in period.recent())
    return {
        "period_us": {
            "p50": period.percentile(50) * us,
            "p99": period.percentile(99) * us,
            "max": period.max * us,
        },
        "jitter_us": {
            "p50": jit[len(jit) // 2] * us,
            "p99": jit[int(0.99 * (len(jit) - 1))] * us,
            "max": jit[-1] * us,
        },
    }


class SteadyCost:
    """This process's CPU time and page faults per sample in the steady state: from the mark
    (the first 10 % of the run, at least 1 s of sim time, are start-up) to the last sample."""

    def __init__(self, n_ticks: int) -> None:
        self.mark_tick = max(1000, n_ticks // 10)
        #: (process CPU time [s], page faults, sample) at the mark
        self.mark: tuple[float, int, int] | None = None

    def look(self, done: int) -> None:
        """At every look of the recorder: set the mark once ``done`` reaches it."""
        if self.mark is None and done >= self.mark_tick:
            self.mark = (time.process_time(), page_faults(), done)

    def cpu_us_per_sample(self, last: int) -> float | None:
        if self.mark is None or last <= self.mark[2]:
            return None
        return round((time.process_time() - self.mark[0]) / (last - self.mark[2]) * 1e6, 1)

    def faults_per_sample(self, last: int) -> float | None:
        if self.mark is None or last <= self.mark[2]:
            return None
        return round((page_faults() - self.mark[1]) / (last - self.mark[2]), 4)
