"""Parameter tables: every parameter of a node written down once, as data (pure, no rclpy).

A :class:`ParamTable` lists a node's parameters (name, type, default, description, unit, range
or choices, tunable or read-only). From it are derived: the ROS declarations with their
descriptors (:mod:`hil_runtime.declare`), the validation of a scenario's parameters before a
run (:mod:`airspring_graph.spec`), the model objects the node and the offline reference build
(the ``*_config`` functions beside each package's tables), and the reference's parameter
tables. Defaults of physical parameters are read from the model's dataclass, so a default has
one home.

This module holds the machinery, the parameters every loop node shares (:data:`LOOP`), the
recorder's table (:data:`SIM_CLOCK`) and the schedule of tunable changes; the nodes' own tables
are in their packages (:mod:`quarter_car_sim.params`, :mod:`suspension_controller.params`,
:mod:`test_rig_bridge.params`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .bagwriter import COMPRESSIONS, INDEXES
from .basics import ParameterError
from .vocabulary import ClockMode
from .wiring import CLOCK_MODES, MODES

#: A parameter value: what a ROS parameter and a scenario file can hold here.
Value = bool | int | float | str
#: A default: a value, or a function of the parameters before it in the table.
Default = Value | Callable[[Mapping[str, Value]], Value]

_KINDS: dict[type, str] = {bool: "bool", int: "int", float: "float", str: "str"}


def field_default(cls: type, name: str) -> Any:
    """The default of field ``name`` of the dataclass ``cls`` (the model's own value)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            if f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
    raise ParameterError(f"{cls.__name__} has no field {name!r} with a default")


@dataclass(frozen=True)
class Param:
    """One parameter of a node.

    Attributes
    ----------
    name : str
        The ROS parameter name.
    kind : type
        ``float``, ``int``, ``str`` or ``bool``; an integer is accepted for a float.
    default : value or callable
        The default, or a function of the values of the parameters listed before it.
    description, unit : str
        For the descriptor, the reference pages and error messages (unit "" for none).
    lo, hi : float
        Inclusive range of a number (infinite: open).
    choices : tuple of str
        The allowed values of a string ("" in choices or no choices: free text).
    tunable : bool
        May change while the node runs: by ``ros2 param set`` (real time) or a scenario's
        ``schedule`` (any clock); the node applies it at the start of a sample and reports
        that sample. False makes the ROS parameter read-only.
    """

    name: str
    kind: type
    default: Default
    description: str
    unit: str = ""
    lo: float = -math.inf
    hi: float = math.inf
    choices: tuple[str, ...] = ()
    tunable: bool = False

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ParameterError(f"parameter {self.name}: unsupported type {self.kind!r}")

    def default_for(self, before: Mapping[str, Value]) -> Value:
        """The default, given the values of the parameters before this one."""
        value = self.default(before) if callable(self.default) else self.default
        return self.check(value, "default")

    def check(self, value: Any, owner: str) -> Value:
        """``value`` converted to this parameter's type, or :class:`ParameterError`."""
        if self.kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        ok = isinstance(value, self.kind) and (self.kind is not int or not isinstance(value, bool))
        if ok and self.kind in (int, float):
            ok = math.isfinite(value) and self.lo <= value <= self.hi
        if ok and self.choices:
            ok = value in self.choices
        if not ok:
            raise ParameterError(f"{owner}: parameter {self.name}={value!r} must be {self.rule()}")
        return value  # type: ignore[no-any-return]

    def rule(self) -> str:
        """What a valid value is, in words."""
        if self.choices:
            return f"one of {list(self.choices)}"
        kind = {"float": "a finite number", "int": "an integer"}.get(_KINDS[self.kind])
        if kind is None:
            return f"a {_KINDS[self.kind]}"
        bounds = [f">= {self.lo:g}"] if math.isfinite(self.lo) else []
        bounds += [f"<= {self.hi:g}"] if math.isfinite(self.hi) else []
        unit = f" {self.unit}" if self.unit else ""
        return f"{kind}{' ' + ' and '.join(bounds) if bounds else ''}{unit}"

    def text(self) -> str:
        """The description with choices and unit, as the ROS descriptor shows it."""
        extra = f" (one of: {', '.join(self.choices)})" if self.choices else ""
        return f"{self.description}{extra}" + (f" [{self.unit}]" if self.unit else "")


@dataclass(frozen=True)
class ParamTable:
    """The parameters of one node, in declaration order."""

    node: str
    params: tuple[Param, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ParameterError(f"{self.node}: parameter(s) {dup} declared twice")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def resolve(self, given: Mapping[str, Any]) -> dict[str, Value]:
        """Every parameter's value: ``given`` checked, the rest from the defaults.

        Raises :class:`ParameterError` naming an unknown parameter or a bad value.
        """
        unknown = sorted(set(given) - set(self.names))
        if unknown:
            raise ParameterError(
                f"{self.node}: unknown parameter(s) {unknown}; declared: {sorted(self.names)}"
            )
        values: dict[str, Value] = {}
        for p in self.params:
            values[p.name] = (
                p.check(given[p.name], self.node) if p.name in given else p.default_for(values)
            )
        return values

    def __add__(self, other: ParamTable) -> ParamTable:
        return ParamTable(other.node, self.params + other.params)


def param_of(
    cls: type,
    name: str,
    description: str,
    unit: str = "",
    *,
    field: str | None = None,
    **rest: Any,
) -> Param:
    """A parameter whose default is field ``field`` (default: ``name``) of dataclass ``cls``."""
    default = field_default(cls, field or name)
    return Param(name, type(default), default, description, unit, **rest)


# --- every loop node ------------------------------------------------------------------------
#: Lockstep: extra wall time an input that has not delivered any sample yet may take.
STARTUP_GRACE_S = 10.0

LOOP = ParamTable(
    "loop",
    (
        Param(
            "schedule",
            str,
            "",
            "parameter changes at given samples, JSON [[tick, name, value], ...] (set by the "
            "orchestrator from the scenario's schedule; tunable parameters only)",
        ),
        Param(
            "clock_mode",
            str,
            ClockMode.LOCKSTEP.value,
            "lockstep: advance as fast as the graph allows; realtime: paced at 1 kHz by the "
            "wall clock from the /clock epoch",
            choices=CLOCK_MODES,
        ),
        Param(
            "watchdog_ticks",
            int,
            20,
            "an input older than this many samples trips the watchdog",
            "samples",
            1,
            100_000,
        ),
        Param(
            "input_timeout_s",
            float,
            2.0,
            "lockstep: time an input may stay silent while the node waits for it, awake, "
            "before it is treated as missing (a stall of the whole machine does not count; "
            "runtime.pacing.AwakeTimer)",
            "s",
            0.001,
            60.0,
        ),
        Param(
            "lookahead_ticks",
            int,
            10,
            "lockstep: samples a /clock-gated node may run ahead of /clock",
            "samples",
            1,
            50,
        ),
        Param(
            "catchup_ticks",
            int,
            100_000,
            "realtime: a node this many samples or more behind "
            "its due time (after a stall) computes the missed samples without publishing "
            "them, so that its readers get the current one at once instead of a burst of stale "
            "ones; the samples not sent are counted (dropped_outputs) and are missing in the "
            "bag; 100000 (default): never, every sample is sent",
            "samples",
            1,
            100_000,
        ),
        Param(
            "diagnostics_period_s",
            float,
            1.0,
            "period of the timing report on 'diagnostics'",
            "s",
            0.05,
            60.0,
        ),
        Param(
            "release_offset_us",
            float,
            0.0,
            "realtime: sample k is due at epoch + k dt + "
            "this offset; the orchestrator staggers the nodes within the period (each hop "
            "still adds one sample)",
            "us",
            0.0,
            900.0,
        ),
        Param(
            "wake_ahead_us",
            float,
            0.0,
            "realtime: the loop stops sleeping this long before a sample is due and waits "
            "for the due time awake (a busy wait: it trades CPU for the wake-up latency; "
            "bench/RESULTS.md)",
            "us",
            0.0,
            500.0,
        ),
        Param(
            "rt_priority",
            int,
            0,
            "SCHED_FIFO priority of the process during the run (0: off)",
            "",
            0,
            98,
        ),
        Param(
            "lock_memory",
            bool,
            False,
            "lock the process's memory (mlockall: current and future pages, so no page "
            "fault in the loop; with rt_priority)",
        ),
        Param(
            "end_tick",
            int,
            -1,
            "stop computing after this sample (-1: run until shut down)",
            "samples",
            -1,
            2**62,
        ),
        Param(
            "orphan_timeout_s",
            float,
            10.0,
            "after the first /clock: no message at all for this long of wall time means the "
            "graph is gone, and the node exits (as it does at once when its parent process is "
            "gone)",
            "s",
            1.0,
            3600.0,
        ),
    ),
)

# --- sim_clock (the recorder) ---------------------------------------------------------------
SIM_CLOCK = ParamTable(
    "sim_clock",
    (
        Param(
            "clock_mode", str, ClockMode.LOCKSTEP.value, "lockstep or realtime", choices=CLOCK_MODES
        ),
        Param("mode", str, "sim", "graph mode (sets the expected subscribers)", choices=MODES),
        Param("duration_s", float, 2.0, "sim time to run", "s", 0.001, 1e6),
        Param("bag_path", str, "", "rosbag2 folder to write ('' = none)"),
        Param("timing_path", str, "", "JSON file for the timing summary ('' = none)"),
        Param("flush_period_s", float, 0.25, "sim time between bag flushes", "s", 0.01, 10.0),
        Param(
            "bag_compression",
            str,
            "zstd",
            "MCAP chunk compression of the bag: zstd (level 3), zstd_small (level 9), lz4, none",
            choices=COMPRESSIONS,
        ),
        Param(
            "bag_index",
            str,
            "full",
            "full: message and chunk indexes (as ros2 bag writes); none: no index, about 2/3 "
            "of the size, read by scanning (lockstep only: messages must be in time order)",
            choices=INDEXES,
        ),
        Param(
            "bag_split_mb",
            float,
            0.0,
            "start a new bag file at the first flush after this size (0: one file)",
            "MB",
            0.0,
            1e6,
        ),
        Param(
            "bag_split_s",
            float,
            0.0,
            "start a new bag file at the first flush after this much sim time (0: one file)",
            "s",
            0.0,
            1e6,
        ),
        Param(
            "wait_timeout_s", float, 30.0, "time allowed for the graph to match", "s", 0.1, 600.0
        ),
        Param(
            "topic_timeout_s",
            float,
            3.0,
            "lockstep: time a loop topic may lag behind the others, sim_clock awake, "
            "before /clock advances without it (a dead node; counted as missing)",
            "s",
            0.01,
            600.0,
        ),
        Param(
            "stall_timeout_s",
            float,
            5.0,
            "lockstep: time without progress, sim_clock awake, before giving up",
            "s",
            0.1,
            600.0,
        ),
        LOOP["rt_priority"],
        Param(
            "safe_stop_timeout_s",
            float,
            15.0,
            "after a failure: wall time the recorder records on, waiting for the rig to report "
            "STOPPED",
            "s",
            0.1,
            600.0,
        ),
        Param(
            "clock_stride_ticks",
            int,
            1,
            "/clock advances in steps of this many samples "
            "(fewer deliveries per sample); lockstep: must not exceed the nodes' "
            "lookahead_ticks (the orchestrator passes half of it)",
            "samples",
            1,
            50,
        ),
        Param(
            "live_port",
            int,
            0,
            "UDP port on localhost of the live view (hil_tools.run.live): the recorder forwards "
            "what it records there, loop topics every live_every samples; 0: off",
            "",
            0,
            65535,
        ),
        Param(
            "live_every",
            int,
            10,
            "the live view gets a loop topic's sample when its tick is a multiple of this",
            "samples",
            1,
            1000,
        ),
        Param(
            "writer_cpus",
            str,
            "",
            "CPUs of the bag writer's thread (a CPU list, e.g. '0'): the run's other CPUs "
            "when the scenario has loop_cpus (issue 35); '': where the process runs",
        ),
        Param(
            "writer_realtime",
            bool,
            False,
            "real time: the bag writer's thread at the loop's SCHED_FIFO priority too; false: "
            "normal priority, so that every loop thread preempts its chunk compression "
            "(bench/RESULTS.md)",
        ),
        Param(
            "loop_cpus",
            str,
            "",
            "the scenario's loop_cpus as the orchestrator placed the loop (for timing.json; "
            "'': not placed)",
        ),
        Param(
            "loop_isolation",
            str,
            "none",
            "how loop_cpus are kept free of other work, for timing.json: isolcpus (the "
            "kernel's), isolate (scripts/isolate's cpuset), none",
            choices=("isolcpus", "isolate", "none"),
        ),
    ),
)


#: one scheduled change: at sample ``tick``, parameter ``name`` takes ``value``
Schedule = dict[int, list[tuple[str, Value]]]


def parse_schedule(text: str, table: ParamTable, owner: str) -> Schedule:
    """The ``schedule`` parameter's changes by sample, each checked against ``table``: the
    parameter must be tunable, the value valid. Raises :class:`ParameterError`."""
    import json

    if not text:
        return {}
    try:
        items = json.loads(text)
    except ValueError as exc:
        raise ParameterError(f"{owner}: schedule is not valid JSON: {exc}") from None
    if not isinstance(items, list):
        raise ParameterError(f"{owner}: schedule must be a list of [tick, name, value]")
    out: Schedule = {}
    for item in items:
        if not (isinstance(item, list) and len(item) == 3):
            raise ParameterError(f"{owner}: schedule entry {item!r} is not [tick, name, value]")
        tick, name, value = item
        if isinstance(tick, bool) or not isinstance(tick, int) or tick < 0:
            raise ParameterError(f"{owner}: schedule tick {tick!r} must be an integer >= 0")
        if name not in table.names:
            raise ParameterError(f"{owner}: schedule names unknown parameter {name!r}")
        p = table[name]
        if not p.tunable:
            raise ParameterError(f"{owner}: parameter {name} is not tunable while the node runs")
        out.setdefault(tick, []).append((name, p.check(value, owner)))
    return out
