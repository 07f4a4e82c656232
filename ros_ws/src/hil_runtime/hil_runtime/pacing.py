"""When a node may compute its next sample: the two pacing policies, pure (no rclpy).

Both see time only through the ``now_ns`` (CLOCK_MONOTONIC) they are given, so they are
tested with a fake clock (tests/test_pacing.py).

* :class:`Lockstep`: sample k when ``/clock`` has reached ``k - lookahead_ticks`` (the
  sim_clock publishes /clock k once every loop topic has delivered sample k-1, so no node runs
  more than the lookahead ahead of the recorder) and every input holds its sample k-1, or an
  input has been silent for ``input_timeout_s`` (plus a start-up grace before its first
  sample, and for the first ``STARTUP_TICKS`` samples): it is then marked missing and not
  waited for again until it speaks; the samples it misses are counted as late and age towards
  the watchdog. That time is the node's own
  waiting time (:class:`AwakeTimer`): the node looks at least every ``POLL_NS``, and a longer
  gap between two looks (the node itself did not run: the host took the vCPUs, the machine is
  loaded) counts as ``MAX_GAP_NS`` only. A stall of the whole machine therefore never makes a
  lockstep node go on without an input, so a lockstep run stays equal to the offline
  reference; a node that is dead or hung while the others run is still given up on.
* :class:`Realtime`: sample k when the wall clock reaches ``epoch + k dt + offset``
  (time-triggered, as the boards of a dSPACE system share one clock; the offset staggers the
  nodes within the period). The epoch is the wall time of ``/clock`` 0, estimated from every
  ``/clock`` received as ``t_received - tick dt`` (the smallest such value: the one with the
  least delivery delay), so /clock is needed only now and then. Inputs are taken when a sample
  is due (not on arrival), whatever has arrived by then; the delay from the due time to the
  start of the computation is the release delay; a node ``catchup_ticks`` or more behind
  computes without publishing (``hold``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .ticks import TickInput
from .vocabulary import ClockMode

_NS = 1_000_000_000


@dataclass
class PacedInput:
    """The pacing's view of one loop input: its samples and whether it is given up on."""

    tick_input: TickInput[Any]
    missing: bool = False


@dataclass(frozen=True)
class Decision:
    """Whether to compute the next sample now, and what the pacing found on the way."""

    compute: bool
    #: lockstep: inputs given up on at this decision (the node reports each once)
    newly_missing: tuple[PacedInput, ...] = ()
    #: realtime: how late the computation starts [ns] (the release delay)
    late_ns: int = 0
    #: realtime: compute without publishing (catching up after a stall)
    hold: bool = False


#: Lockstep: waiting for one of the first samples (k - 1 below this), or for an input that
#: never spoke, the start-up grace is added to input_timeout_s (a chain of five nodes, each
#: a sample behind the one it reads, is held up by the slowest one to start)
STARTUP_TICKS = 20
#: Lockstep: a node waiting for an input looks at it at least this often [ns] ...
POLL_NS = 100_000_000
#: ... and a gap between two looks counts as at most this much waiting [ns]
MAX_GAP_NS = 2 * POLL_NS


class AwakeTimer:
    """Time spent waiting while awake: the wall time between looks, each gap capped at
    ``cap_ns``, so a stall of the process itself (or of the whole host) adds little."""

    def __init__(self, cap_ns: int = MAX_GAP_NS) -> None:
        self.cap_ns = cap_ns
        self.elapsed_ns = 0
        self._last_ns: int | None = None

    def reset(self, now_ns: int) -> None:
        """Start timing from ``now_ns``."""
        self.elapsed_ns = 0
        self._last_ns = now_ns

    def look(self, now_ns: int) -> int:
        """A look at ``now_ns``: the waiting time so far [ns]."""
        if self._last_ns is None:
            self._last_ns = now_ns
        self.elapsed_ns += min(max(now_ns - self._last_ns, 0), self.cap_ns)
        self._last_ns = now_ns
        return self.elapsed_ns


_WAIT = Decision(False)
_GO = Decision(True)


class Pacing(ABC):
    """A pacing policy; the node asks :meth:`decide` for its next sample ``k``."""

    #: inputs are taken only when a sample is due (realtime), not as they arrive
    lazy_inputs = False

    def __init__(self, dt_ns: int) -> None:
        self.dt_ns = dt_ns
        self.started = False
        self.clock_tick = -1

    def on_clock(self, tick: int, now_ns: int) -> None:
        """A ``/clock`` message of sample ``tick`` arrived at ``now_ns``."""
        self.clock_tick = max(self.clock_tick, tick)
        if not self.started:
            self.started = True
            self.computed(now_ns)

    def computed(self, now_ns: int) -> None:  # noqa: B027 - a hook, empty by default
        """A sample was computed at ``now_ns``."""

    @abstractmethod
    def decide(self, k: int, now_ns: int, inputs: Sequence[PacedInput]) -> Decision:
        """May sample ``k`` be computed at ``now_ns``?"""

    @abstractmethod
    def timeout_ns(self, k: int, now_ns: int, inputs: Sequence[PacedInput]) -> int | None:
        """How long the loop may wait for messages before asking again (None: no limit)."""


class Lockstep(Pacing):
    """Advance as fast as the inputs and /clock allow (see the module docstring)."""

    def __init__(
        self, dt_ns: int, lookahead_ticks: int, input_timeout_s: float, startup_grace_s: float
    ) -> None:
        super().__init__(dt_ns)
        self.lookahead_ticks = lookahead_ticks
        self.input_timeout_ns = round(input_timeout_s * _NS)
        self.startup_grace_ns = round(startup_grace_s * _NS)
        self.waited = AwakeTimer()

    def computed(self, now_ns: int) -> None:
        self.waited.reset(now_ns)

    def _waiting(self, k: int, inputs: Sequence[PacedInput]) -> list[PacedInput]:
        return [i for i in inputs if not i.missing and not i.tick_input.has(k - 1)]

    def _gated(self, k: int) -> bool:
        return not self.started or self.clock_tick < k - self.lookahead_ticks

    def decide(self, k: int, now_ns: int, inputs: Sequence[PacedInput]) -> Decision:
        if not self.started or self.clock_tick < k - self.lookahead_ticks:
            return _WAIT
        prev = k - 1
        for i in inputs:  # the usual case first: every input holds k-1, nothing to time
            if i.tick_input.newest_tick < prev and not i.missing:
                break
        else:
            return _GO
        waiting = [i for i in inputs if not i.missing and i.tick_input.newest_tick < prev]
        # the first samples get a start-up grace period on top: a node whose /clock or first
        # inputs come late (discovery on a loaded machine) holds up every node downstream of
        # it, whose inputs have spoken once (their sample 0 needs no input) but wait too
        early = k - 1 < STARTUP_TICKS or any(i.tick_input.received == 0 for i in waiting)
        limit = self.input_timeout_ns + (self.startup_grace_ns if early else 0)
        if self.waited.look(now_ns) > limit:
            for i in waiting:
                i.missing = True
            return Decision(True, newly_missing=tuple(waiting))
        return _WAIT

    def timeout_ns(self, k: int, now_ns: int, inputs: Sequence[PacedInput]) -> int | None:
        if self._gated(k) or not self._waiting(k, inputs):
            return None
        # look again within POLL_NS, or when the input deadline passes (never a busy loop:
        # after the deadline decide() marks the inputs missing and the wait starts again)
        left = self.input_timeout_ns - self.waited.look(now_ns)
        return min(max(left, 0) + 1_000_000, POLL_NS)


class Realtime(Pacing):
    """Time-triggered by the wall clock from the /clock epoch (see the module docstring)."""

    lazy_inputs = True

    def __init__(
        self, dt_ns: int, offset_ns: int, catchup_ticks: int, wake_ahead_ns: int = 0
    ) -> None:
        super().__init__(dt_ns)
        self.offset_ns = offset_ns
        self.catchup_ticks = catchup_ticks
        #: stop sleeping this long before the due time (then wait for it awake)
        self.wake_ahead_ns = wake_ahead_ns
        #: the estimated CLOCK_MONOTONIC time of /clock 0 [ns]
        self.epoch_ns: int | None = None

    def on_clock(self, tick: int, now_ns: int) -> None:
        epoch = now_ns - tick * self.dt_ns
        if self.epoch_ns is None or epoch < self.epoch_ns:
            self.epoch_ns = epoch
        super().on_clock(tick, now_ns)

    def due_ns(self, k: int) -> int:
        """CLOCK_MONOTONIC time at which sample ``k`` is due (the epoch must be known)."""
        if self.epoch_ns is None:
            raise RuntimeError("no /clock received yet: the epoch is unknown")
        return self.epoch_ns + k * self.dt_ns + self.offset_ns

    def decide(self, k: int, now_ns: int, inputs: Sequence[PacedInput]) -> Decision:
        if self.epoch_ns is None or now_ns < self.due_ns(k):
            return _WAIT
        late = now_ns - self.due_ns(k)
        return Decision(True, late_ns=late, hold=late >= self.catchup_ticks * self.dt_ns)

    def timeout_ns(self, k: int, now_ns: int, inputs: Sequence[PacedInput]) -> int | None:
        if self.epoch_ns is None:
            return None
        left = self.due_ns(k) - now_ns
        # within wake_ahead of the due time: look again at once (awake until it is due)
        return max(left - self.wake_ahead_ns, 0) if left > self.wake_ahead_ns else 0


def make_pacing(clock_mode: str, dt_ns: int, values: dict[str, Any], grace_s: float) -> Pacing:
    """The pacing of ``clock_mode`` from a node's loop parameters ``values``."""
    if clock_mode == ClockMode.REALTIME:
        return Realtime(
            dt_ns,
            round(float(values["release_offset_us"]) * 1e3),
            int(values["catchup_ticks"]),
            round(float(values.get("wake_ahead_us", 0.0)) * 1e3),
        )
    if clock_mode == ClockMode.LOCKSTEP:
        return Lockstep(
            dt_ns, int(values["lookahead_ticks"]), float(values["input_timeout_s"]), grace_s
        )
    raise ValueError(f"unknown clock_mode {clock_mode!r}")
