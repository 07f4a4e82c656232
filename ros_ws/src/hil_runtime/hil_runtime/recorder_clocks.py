"""The recorder's clock, one per clock mode (docs, "Timing"), and its progress line with the
lockstep's stall check: parts of :class:`~hil_runtime.sim_clock.SimClockNode`."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from .waitloop import Watched, take_all

if TYPE_CHECKING:
    from .sim_clock import SimClockNode


class LockstepClock:
    """/clock k as soon as every live loop topic has delivered sample k-1 (in strides)."""

    def __init__(self, node: SimClockNode) -> None:
        self.node = node
        self.t_start = time.perf_counter()

    def step(self, done: int) -> float:
        n = self.node
        nxt = min(done + 1, n.n_ticks)
        if nxt > n.clock and (nxt - n.clock >= n.clock_stride or nxt == n.n_ticks):
            n.publish_clock(nxt)
        return 0.1


class RealtimeClock:
    """/clock every stride at ``start + k dt``; the inputs taken once per sample."""

    def __init__(self, node: SimClockNode, watched: list[Watched]) -> None:
        self.node = node
        self.watched = watched
        self.t_start = time.perf_counter()
        self.last_pub = self.t_start
        self.drain_k = 1  # the next sample time at which the recorder takes its inputs

    def step(self, done: int) -> float:
        n = self.node
        # the next stride, the last one cut at the end (after it, nothing more)
        k_next = min(n.clock + n.clock_stride, n.n_ticks)
        if k_next <= n.clock:
            k_next = n.n_ticks + 1
        deadline = self.t_start + k_next * n.dt
        now = time.perf_counter()
        if k_next <= n.n_ticks and now >= deadline:
            n.publish_clock(k_next)
            t = time.perf_counter()
            n.period.add(t - self.last_pub)
            if t - deadline > n.dt:
                n.overruns += 1
            self.last_pub = t
            return 0.0
        drain_at = self.t_start + self.drain_k * n.dt
        if now >= drain_at:
            for w in self.watched:
                take_all(w)
            self.drain_k = int((time.perf_counter() - self.t_start) / n.dt) + 1
            return 0.0
        wake = min(deadline, drain_at) if k_next <= n.n_ticks else drain_at
        return max(0.0, wake - now)


class Progress:
    """A progress line every second; the stall check of the lockstep."""

    def __init__(self, node: SimClockNode) -> None:
        self.node = node
        self.t_start = time.perf_counter()
        self.last_change = node.quiet_now()
        self.next_report = time.monotonic() + 1.0
        self.done = -1

    def report(self, done: int) -> None:
        if time.monotonic() < self.next_report:
            return
        n = self.node
        self.next_report += 1.0
        el = time.perf_counter() - self.t_start
        n.get_logger().info(
            f"progress tick={max(done, 0)} of {n.n_ticks} rtf={done * n.dt / el:.2f} "
            f"overruns={n.overruns} gaps={sum(n.gaps.values())}"
        )

    def stalled(self, done: int) -> bool:
        n = self.node
        if done != self.done:
            self.done = done
            self.last_change = n.quiet_now()
            return False
        if n.quiet_now() - self.last_change <= n.stall_timeout_s:
            return False
        lag = {t: v for t, v in n.last_tick.items() if v == done}
        n.get_logger().error(
            f"no progress for {n.stall_timeout_s} s at sample {done}; waiting for {sorted(lag)}"
        )
        n.status = f"stalled at {done}: " + ", ".join(sorted(lag))
        return True
