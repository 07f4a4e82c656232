"""What every loop node computes, as a pure object: inputs in, outputs and events out.

A :class:`LoopCore` is a node's whole per-sample logic without ROS: which loop topics it reads
(with the value of sample -1 and how a message becomes a value), and ``compute(k, inputs)``
that turns the inputs' samples k-1 (with their age, :class:`~hil_runtime.ticks.Selected`)
into the fields of every topic it publishes for sample k, including the watchdog and the
input validation. The ROS node feeds it from its subscriptions and publishes what it returns;
the offline reference (:mod:`airspring_graph.reference`) feeds the same objects from each
other along the wiring, which is why the graph and the reference agree to the last bit when
no sample is late.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

from .basics import ParameterError
from .ticks import Selected

#: The fields of one published sample, by name (scalars, or tuples for the sequences).
Fields = dict[str, Any]


class LoopStatus(IntEnum):
    """Status of a controller or actuator sample (``STATUS_*`` of ActuatorCommand/State)."""

    OK = 0  # computed from fresh, valid inputs
    WATCHDOG = 1  # an input was older than the watchdog allows: output forced to 0
    INVALID_INPUT = 2  # an input was NaN or infinite: output forced to 0


class Level(IntEnum):
    """Severity of an event (the levels of ``diagnostic_msgs/DiagnosticStatus``)."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class Event:
    """Something a node reports once per ``key`` (not once per sample) on ``events``."""

    key: str
    level: Level
    message: str
    values: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class InputSpec:
    """A loop topic a core reads: its sample -1 and how a message's fields become a value."""

    topic: str
    initial: Any
    convert: Callable[[Any], Any]


def all_finite(values: tuple[float, ...] | list[float]) -> bool:
    """True when every value is a finite number.

    One ``isfinite`` of the sum first (a NaN or an infinity makes any sum non-finite), the
    values one by one only when the sum is not finite (an overflow of finite values)."""
    if math.isfinite(sum(values)):
        return True
    return all(math.isfinite(v) for v in values)


def guard_status(age: int, watchdog_ticks: int, finite: bool) -> LoopStatus:
    """The watchdog and input check of a sample: too old first, then not finite."""
    if age > watchdog_ticks:
        return LoopStatus.WATCHDOG
    if not finite:
        return LoopStatus.INVALID_INPUT
    return LoopStatus.OK


class LoopCore(ABC):
    """Base of the per-sample logic of a loop node (see the module docstring)."""

    #: the loop topics read, in wiring order
    inputs: tuple[InputSpec, ...] = ()
    #: set by :meth:`compute` when the sample it computed is older than it is owed although
    #: every input was fresh (the bridge in real time: the rig's feedback came late); the
    #: node counts such a sample as computed from a stale input (its fidelity)
    output_stale = False

    def __init__(self) -> None:
        self._events: list[Event] = []

    def report(self, key: str, level: Level, message: str, **values: Any) -> None:
        """Queue an event; the node publishes it once per key."""
        self._events.append(Event(key, level, message, values))

    @property
    def pending_events(self) -> bool:
        """Events are queued (checked every sample before :meth:`take_events`)."""
        return bool(self._events)

    def take_events(self) -> list[Event]:
        """The events queued since the last call."""
        out, self._events = self._events, []
        return out

    def retune(self, name: str, value: Any) -> None:
        """Parameter ``name`` (tunable in the node's table) takes ``value`` from the next
        computed sample on. A core with tunable parameters overrides this."""
        raise ParameterError(f"{type(self).__name__}: parameter {name} cannot change while it runs")

    def refuse(self, topic: str) -> None:  # noqa: B027 - a hook, empty by default
        """Input ``topic`` had a foreign writer and is refused from now on (the node reports
        it; its samples then age, and the watchdogs act). A core may do more (the rig)."""

    @abstractmethod
    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        """Sample ``k`` of every published topic from the inputs' samples ``k-1``."""
