"""Tick bookkeeping shared by every node of the graph, pure Python (no rclpy).

The graph's semantics (docs, "Timing"): the output of every node for sample k is computed
from the outputs of its inputs for sample k-1. :class:`TickInput` keeps the newest few
samples of one input by tick and answers "the value for k-1", with its age and whether it was
late (the k-1 sample had not arrived and an older one was used).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Generic, NamedTuple, TypeVar

T = TypeVar("T")


class Selected(NamedTuple, Generic[T]):
    """The sample an input gives for a tick (a named tuple: one per input per sample)."""

    value: T
    tick: int  # tick of the sample used (-1: the initial value)
    age: int  # wanted tick minus used tick (0: fresh)


class TickInput(Generic[T]):
    """The newest samples of one input, keyed by tick.

    ``initial`` stands for tick -1, so sample 0 of every node is computed from defined values.
    """

    def __init__(self, name: str, initial: T, depth: int = 64) -> None:
        self.name = name
        self._ticks: deque[int] = deque(maxlen=depth)
        self._values: deque[T] = deque(maxlen=depth)
        self._initial = initial
        self.newest_tick = -1
        self.received = 0
        self.out_of_order = 0
        self.late = 0

    def add(self, tick: int, value: T) -> None:
        if tick <= self.newest_tick and self._ticks:
            self.out_of_order += 1
            return
        self._ticks.append(tick)
        self._values.append(value)
        self.newest_tick = tick
        self.received += 1

    def has(self, tick: int) -> bool:
        """True when the sample for ``tick`` (or a newer one) is there."""
        return self.newest_tick >= tick

    def select(self, tick: int) -> Selected[T]:
        """The sample for ``tick``, else the newest older one (counted as late)."""
        if self.newest_tick == tick and self._ticks:  # the usual case: the newest is wanted
            return Selected(self._values[-1], tick, 0)
        for i in range(len(self._ticks) - 1, -1, -1):
            t = self._ticks[i]
            if t <= tick:
                if t < tick:
                    self.late += 1
                return Selected(self._values[i], t, tick - t)
        if tick >= 0:
            self.late += 1
        return Selected(self._initial, -1, tick + 1)


class RunningStats:
    """Count, mean, max and a bounded reservoir for percentiles of a timing series [s]."""

    def __init__(self, keep: int = 4096) -> None:
        self.n = 0
        self.total = 0.0
        self.max = 0.0
        self._recent: deque[float] = deque(maxlen=keep)

    def add(self, x: float) -> None:
        self.n += 1
        self.total += x
        if x > self.max:
            self.max = x
        self._recent.append(x)

    def percentile(self, q: float) -> float:
        if not self._recent:
            return 0.0
        s = sorted(self._recent)
        i = min(len(s) - 1, max(0, round(q / 100.0 * (len(s) - 1))))
        return s[i]

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else 0.0

    def recent(self) -> list[float]:
        """The values the reservoir keeps (the newest ``keep``), oldest first."""
        return list(self._recent)


class Histogram:
    """Whole-run distribution of a timing series [s] in fixed bins (``bin_s`` wide up to
    ``limit_s``, one overflow bin): O(1) to add, O(bins) for a percentile, so it can be read in
    the 1 ms loop without sorting anything. Percentiles are bin upper edges (resolution
    ``bin_s``); the maximum is exact."""

    def __init__(self, bin_s: float = 5e-6, limit_s: float = 0.05) -> None:
        self.bin_s = bin_s
        self.n_bins = round(limit_s / bin_s)
        self.counts = [0] * (self.n_bins + 1)
        self.n = 0
        self.max = 0.0
        self.min = math.inf

    def add(self, x: float) -> None:
        i = int(x / self.bin_s) if x > 0 else 0
        self.counts[i if i < self.n_bins else self.n_bins] += 1
        self.n += 1
        if x > self.max:
            self.max = x
        if x < self.min:
            self.min = x

    def count_at_least(self, x: float) -> int:
        """Samples of ``x`` or more, ``x`` rounded down to a bin edge (exact at bin edges);
        ``x`` at most the histogram's limit (above it the bins cannot tell)."""
        i = int(x / self.bin_s + 1e-9) if x > 0 else 0
        if i > self.n_bins:
            raise ValueError(
                f"count_at_least({x}): above the histogram's limit {self.n_bins * self.bin_s}"
            )
        return sum(self.counts[i:])

    def percentile(self, q: float) -> float:
        if not self.n:
            return 0.0
        target = q / 100.0 * self.n
        acc = 0
        for i, c in enumerate(self.counts):
            acc += c
            if acc >= target and c:
                return self.max if i == self.n_bins else min((i + 1) * self.bin_s, self.max)
        return self.max
