"""Events (once per key) and the periodic timing report of a node."""

from __future__ import annotations

import resource
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .cpus import affinity
from .loopcore import Event, Level
from .ticks import Histogram, RunningStats, TickInput

_LEVELS = {
    Level.OK: DiagnosticStatus.OK,
    Level.WARN: DiagnosticStatus.WARN,
    Level.ERROR: DiagnosticStatus.ERROR,
}


def stamp_of(tick: int, dt_ns: int) -> TimeMsg:
    """Header stamp of a tick: ``tick * dt`` of sim time, exact in nanoseconds."""
    ns = tick * dt_ns
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class EventSink:
    """Publishes and logs each event once per key (not once per tick) on ``events``."""

    def __init__(self, node: Any, publisher: Any) -> None:
        self.node = node
        self.publisher = publisher
        self.sent: set[str] = set()

    def emit(self, event: Event, tick: int) -> None:
        if event.key in self.sent:
            return
        self.sent.add(event.key)
        st = DiagnosticStatus(
            level=_LEVELS[event.level],
            name=self.node.get_fully_qualified_name(),
            message=event.message,
            hardware_id=event.key,
        )
        st.values = [KeyValue(key="tick", value=str(tick))] + [
            KeyValue(key=k, value=str(v)) for k, v in event.values.items()
        ]
        self.publisher.publish(st)
        # (rclpy binds a severity to each call site, so one call per severity)
        if event.level is Level.ERROR:
            self.node.get_logger().error(f"[tick {tick}] {event.message}")
        elif event.level is Level.OK:
            self.node.get_logger().info(f"[tick {tick}] {event.message}")
        else:
            self.node.get_logger().warning(f"[tick {tick}] {event.message}")


def publish_timing(
    node: Any, publisher: Any, tick: int, dt_ns: int, values: dict[str, Any]
) -> None:
    """One ``diagnostics`` message with the node's timing ``values`` (as strings)."""
    st = DiagnosticStatus(
        level=DiagnosticStatus.OK,
        name=node.get_fully_qualified_name(),
        message="timing",
        hardware_id="timing",
    )
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray(status=[st])
    arr.header.stamp = stamp_of(max(tick, 0), dt_ns)
    publisher.publish(arr)


def histogram_values(prefix: str, h: Histogram, n_key: bool = True) -> dict[str, Any]:
    """p50, p99 and max of ``h`` in microseconds, keys ``<prefix>_p50_us`` etc."""
    out: dict[str, Any] = {
        f"{prefix}_p50_us": round(h.percentile(50) * 1e6, 1),
        f"{prefix}_p99_us": round(h.percentile(99) * 1e6, 1),
        f"{prefix}_max_us": round(h.max * 1e6, 1),
    }
    if n_key:
        out[f"{prefix}_n"] = h.n
    return out


#: The sample from which a node's page faults count as the steady state's (start-up, the
#: first bag chunk and the first diagnostics are behind it).
STEADY_TICK = 2000


def page_faults() -> int:
    """This process's page faults so far (minor and major: with ``mlockall`` a minor fault is
    still a stall of the faulting thread)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return int(r.ru_minflt + r.ru_majflt)


class LoopTiming:
    """The timing of a loop node: compute time, period, release delay (real time), overruns,
    the longest stretch of overruns in a row, and the page faults per sample (issue 35)."""

    def __init__(self) -> None:
        self.compute_time = RunningStats()
        #: a histogram, not a reservoir to sort: the report is made in the loop's thread
        self.period = Histogram()
        self.release_delay = Histogram()
        self.overruns = 0
        #: samples released a period or more late in a row: now, and the longest
        self.late_run = 0
        self.late_run_max = 0
        self._last: float | None = None
        #: (tick, page faults) when the steady state began; None before STEADY_TICK
        self._faults_mark: tuple[int, int] | None = None

    def released(self, late_ns: int, dt_ns: int) -> None:
        """Real time: a sample started ``late_ns`` after it was due."""
        self.release_delay.add(late_ns * 1e-9)
        if late_ns >= dt_ns:
            self.overruns += 1
            self.late_run += 1
            if self.late_run > self.late_run_max:
                self.late_run_max = self.late_run
        else:
            self.late_run = 0

    def faults_per_sample(self, tick: int) -> float | None:
        """Page faults per sample since the steady state began (None before it has)."""
        if self._faults_mark is None:
            if tick >= STEADY_TICK:
                self._faults_mark = (tick, page_faults())
            return None
        t0, f0 = self._faults_mark
        return round((page_faults() - f0) / (tick - t0), 4) if tick > t0 else None

    def computed(self, t0: float, t1: float) -> None:
        """A sample was computed from ``t0`` to ``t1`` (perf_counter, s)."""
        self.compute_time.add(t1 - t0)
        if self._last is not None:
            self.period.add(t1 - self._last)
        self._last = t1

    def values(
        self,
        tick: int,
        clock_mode: str,
        inputs: list[TickInput[Any]],
        dropped: int,
        realtime: bool,
    ) -> dict[str, Any]:
        """The node's timing report (``diagnostics``)."""
        us = 1e6
        out: dict[str, Any] = {
            "tick": tick,
            "clock_mode": clock_mode,
            "compute_mean_us": round(self.compute_time.mean * us, 1),
            "compute_max_us": round(self.compute_time.max * us, 1),
            "period_p50_us": round(self.period.percentile(50) * us, 1),
            "period_p99_us": round(self.period.percentile(99) * us, 1),
            "period_max_us": round(self.period.max * us, 1),
            "overruns": self.overruns,
            "dropped_outputs": dropped,
            "late_inputs": sum(t.late for t in inputs),
            "out_of_order_inputs": sum(t.out_of_order for t in inputs),
            **{f"late_{t.name.replace('/', '_')}": t.late for t in inputs},
            # where the loop's thread ran (issue 35: loop_cpus)
            "cpus": affinity(),
        }
        faults = self.faults_per_sample(tick)
        if faults is not None:
            out["page_faults_per_sample"] = faults
        if realtime and self.release_delay.n:
            out.update(histogram_values("release", self.release_delay, n_key=False))
            # the jitter bound, and a whole period (an overrun)
            out["release_200us_or_more"] = self.release_delay.count_at_least(200e-6)
            out["release_n"] = self.release_delay.n
            out["late_stretch_max"] = self.late_run_max
        return out
