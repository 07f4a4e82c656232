"""The thin ROS layer shared by the five loop nodes.

A :class:`GraphNode` declares its parameter table (:mod:`quarter_car_sim.params`), subscribes
to the inputs of its loop core and publishes its outputs as the wiring says
(:mod:`hil_runtime.wiring`), and every sample hands the inputs' samples k-1 to the core
(:mod:`hil_runtime.loopcore`) and publishes what it returns. When it may compute is the
pacing's business (:mod:`.runtime.pacing`: lockstep or real time); waiting and taking messages
is the wait-set loop's (:mod:`.runtime.waitloop`); events and timing go out through
:mod:`.runtime.diagnostics`. docs, "Timing", describes the semantics.
"""

from __future__ import annotations

import functools
import struct
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from . import events, wiring
from .basics import SAMPLE_TIME_S, ParameterError
from .cdr import LoopCodec, clock_stamp_ns, message_class
from .declare import declare_table
from .diagnostics import EventSink, LoopTiming, publish_timing
from .lifecycle import OrphanCheck, apply_realtime, lock_memory, quiet_gc
from .loopcore import Event, LoopCore
from .pacing import Decision, PacedInput, Realtime, make_pacing
from .params import STARTUP_GRACE_S, ParamTable, Value, parse_schedule
from .publish import InputGuard, LoopPublisher, input_handler, local_input_handler
from .qos import CLOCK_QOS, DIAG_QOS, EVENT_QOS, LOOP_QOS
from .ticks import TickInput
from .waitloop import WaitLoop, Watched, serve_services, take_all


@dataclass
class _Input:
    paced: PacedInput
    watched: Watched
    eager: bool
    guard: InputGuard
    #: the handler of a sample handed over in the process (composed)
    local: Callable[[int, Any], None]


#: Exit code of a node that found its graph gone (OrphanCheck).
ORPHAN_RC = 3
#: Every this many samples a node checks that each input has one writer.
WRITER_CHECK_TICKS = 10


class GraphNode(Node):
    """A loop node: its table declared, its core run once per sample."""

    def __init__(self, name: str, table: ParamTable) -> None:
        super().__init__(name)
        self.dt_ns = round(SAMPLE_TIME_S * 1e9)
        table = self.extend_table(table)
        self.table = table
        self.values: dict[str, Value] = declare_table(self, table)
        v = self.values
        self.schedule = parse_schedule(str(v["schedule"]), table, name)
        #: accepted changes of tunable parameters, applied at the start of the next sample
        self._retunes: deque[tuple[str, Value, str]] = deque()
        self._from_schedule = False
        self.add_pre_set_parameters_callback(self._as_declared_types)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.clock_mode = str(v["clock_mode"])
        self.end_tick = int(v["end_tick"])
        self.rt_priority = int(v["rt_priority"])
        self.diagnostics_period_s = float(v["diagnostics_period_s"])
        self.pacing = make_pacing(self.clock_mode, self.dt_ns, v, STARTUP_GRACE_S)
        self.core: LoopCore | None = None
        self._inputs: dict[str, _Input] = {}
        self._paced: list[PacedInput] = []
        self._ticks: list[tuple[str, TickInput[Any]]] = []
        #: samples computed, and those of them computed from at least one stale input (the
        #: run's fidelity: fresh_fraction in diagnostics)
        self.samples_computed = 0
        self.stale_samples = 0
        self._pubs: dict[str, LoopPublisher] = {}
        #: the inputs are handed over in the process (local_inputs: composed)
        self._local = False
        self._aux: list[Watched] = []
        self.next_tick = 0
        self._next_diag = 0.0
        self._orphan = OrphanCheck(float(v["orphan_timeout_s"]))
        self.timing = LoopTiming()
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DIAG_QOS)
        self.events = EventSink(self, self.create_publisher(DiagnosticStatus, "events", EVENT_QOS))
        clock_sub = self.create_subscription(Clock, "/clock", lambda _m: None, CLOCK_QOS, raw=True)
        self._clock_watch: Watched | None = Watched(clock_sub, self._on_clock)
        # /clock is trusted as the loop inputs are: one writer (the run's sim_clock); a
        # stranger's /clock is refused and reported, and the recorder fails the run (issue 24)
        self._clock_guard = InputGuard(
            "/clock",
            self._refuse_clock,
            clock_sub.get_publisher_count,
            functools.partial(events.writer_names, self, "/clock"),
        )

    def extend_table(self, table: ParamTable) -> ParamTable:
        """The node's table with parameters that depend on what it was given (the
        controller's plugin parameters); the overrides are :meth:`given_overrides`."""
        return table

    def given_overrides(self) -> dict[str, Value]:
        """The parameters given on the command line or in params files, by name."""
        return {n: p.value for n, p in getattr(self, "_parameter_overrides", {}).items()}

    # ------------------------------------------------------------------ wiring
    def attach(
        self,
        core: LoopCore,
        on_message: dict[str, Callable[[Any], None]] | None = None,
    ) -> None:
        """Subscribe to ``core``'s inputs and publish its outputs, as the wiring says.

        ``on_message[topic](fields)`` runs on every message of ``topic`` as it is taken (the
        plant times its rig feedback that way).
        """
        mode = str(self.values.get("mode", wiring.MODES[0]))
        wired = {lk.topic for lk in wiring.inputs_of(self.get_name(), mode)}
        if {i.topic for i in core.inputs} != wired:
            raise ValueError(f"{self.get_name()}: core inputs do not match the wiring {wired}")
        self.core = core
        for spec in core.inputs:
            link = wiring.link(spec.topic)
            eager = any(r.eager for r in link.readers if r.node == self.get_name())
            msg_type = message_class(link.msg_type)
            sub = self.create_subscription(
                msg_type, link.topic, lambda _m: None, LOOP_QOS, raw=True
            )
            ti: TickInput[Any] = TickInput(link.topic, spec.initial, depth=LOOP_QOS.depth)
            paced = PacedInput(ti)
            hook = (on_message or {}).get(link.topic)
            decode = LoopCodec(msg_type).decode
            guard = InputGuard(
                link.topic,
                self._refuse,
                sub.get_publisher_count,
                functools.partial(events.writer_names, self, link.topic),
            )
            handler = input_handler(paced, decode, spec.convert, hook, self.emit, guard)
            local = local_input_handler(paced, spec.convert, hook)
            self._inputs[link.topic] = _Input(paced, Watched(sub, handler), eager, guard, local)
            self._paced.append(paced)
            self._ticks.append((link.topic, ti))
        for link in wiring.outputs_of(self.get_name()):
            msg_type = message_class(link.msg_type)
            pub = self.create_publisher(msg_type, link.topic, LOOP_QOS)
            self._pubs[link.topic] = LoopPublisher(pub, LoopCodec(msg_type), self.dt_ns)

    def add_aux_subscription(
        self, msg_type: Any, topic: str, callback: Callable[[Any], None]
    ) -> None:
        """A subscription outside the tick semantics (e.g. the emergency stop)."""
        sub = self.create_subscription(msg_type, topic, lambda _m: None, EVENT_QOS)
        self._aux.append(Watched(sub, lambda msg, _info: callback(msg), raw=False))

    def local_inputs(self) -> dict[str, Callable[[int, Any], None]]:
        """The composed graph: this node's inputs are handed over in the process by their
        publishers instead of taken from the middleware. The input subscriptions are
        destroyed, and ``{topic: handle(tick, data)}`` returned for the publishers'
        :meth:`LoopPublisher.hand_over` (a stranger's samples then reach no node at all; the
        recorder's count of each topic's publishers finds the stranger and stops the run)."""
        out = {}
        for topic, inp in self._inputs.items():
            self.destroy_subscription(inp.watched.subscription)
            out[topic] = inp.local
        self._local = True
        return out

    def in_process(
        self,
        sinks: dict[str, list[Callable[[int, bytes], None]]],
        readers: dict[str, list[Callable[[int, Any], None]]],
    ) -> None:
        """Run inside one process with every reader of its outputs (the composed graph): each
        output's bytes go to ``sinks[topic]`` (the recorder's :meth:`record_locally`), its
        decoded message to ``readers[topic]`` (the consumers' :meth:`local_inputs`), and the
        bytes to the middleware only for a reader outside the
        process; /clock comes from the process's loop (:meth:`on_clock_tick`) instead of a
        subscription, so a stranger's /clock on the domain reaches none of the nodes."""
        for topic, pub in self._pubs.items():
            pub.hand_over(sinks[topic], readers[topic])
        if self._clock_watch is not None:
            self.destroy_subscription(self._clock_watch.subscription)
            self._clock_watch = None

    def on_clock_tick(self, tick: int, now_ns: int) -> None:
        """The run's clock reached ``tick`` at ``now_ns`` (CLOCK_MONOTONIC)."""
        self.pacing.on_clock(tick, now_ns)

    def _refuse(self, topic: str, why: str) -> None:
        """A loop input had a foreign writer: refused, reported, the core told."""
        self.emit(events.foreign_writer(topic, why))
        assert self.core is not None
        self.core.refuse(topic)

    def _refuse_clock(self, topic: str, why: str) -> None:
        """A second writer of /clock: its ticks are taken no more (the run fails)."""
        self.emit(events.foreign_writer(topic, why))

    def _check_writers(self) -> None:
        for topic, inp in self._inputs.items():
            n = inp.watched.subscription.get_publisher_count()
            if n > 1:
                inp.guard.check(n, functools.partial(events.writer_names, self, topic))
        if self._clock_watch is not None:
            n = self._clock_watch.subscription.get_publisher_count()
            if n > 1:
                self._clock_guard.check(n, functools.partial(events.writer_names, self, "/clock"))

    def _on_clock(self, data: bytes, info: dict[str, Any]) -> None:
        if not self._clock_guard.admit(info):
            return
        try:
            tick = round(clock_stamp_ns(data) / self.dt_ns)
        except (ValueError, struct.error) as exc:
            self.emit(events.undecodable("/clock", exc))
            return
        self.pacing.on_clock(tick, time.monotonic_ns())

    # ------------------------------------------------------------------ tuning
    def _as_declared_types(self, params: list[Parameter]) -> list[Parameter]:
        """An integer for a float parameter (``ros2 param set ... -2500``) is set as a float:
        the float parameters accept integers (dynamic typing) but keep their type."""
        out = []
        for p in params:
            if (
                p.name in self.table.names
                and self.table[p.name].kind is float
                and p.type_ == Parameter.Type.INTEGER
            ):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """``ros2 param set`` (the parameter service's thread) or the schedule: a tunable
        parameter with a valid value is accepted and applied at the next sample."""
        checked = []
        for p in params:
            if p.name not in self.table.names:
                return SetParametersResult(successful=False, reason=f"unknown parameter {p.name}")
            spec = self.table[p.name]
            if not spec.tunable:
                return SetParametersResult(
                    successful=False, reason=f"{p.name} cannot change while the node runs"
                )
            try:
                checked.append((p.name, spec.check(p.value, self.get_name())))
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        source = "schedule" if self._from_schedule else "parameter service"
        for name, value in checked:
            self._retunes.append((name, value, source))
        return SetParametersResult(
            successful=True, reason="applied at the next sample (events: param_set:NAME@TICK)"
        )

    def _apply_retunes(self, k: int) -> None:
        """Scheduled changes of sample ``k``, then every accepted change, into the core."""
        scheduled = self.schedule.pop(k, None)
        if scheduled:
            self._from_schedule = True
            try:
                self.set_parameters([Parameter(n, value=v) for n, v in scheduled])
            finally:
                self._from_schedule = False
        assert self.core is not None
        while self._retunes:
            name, value, source = self._retunes.popleft()
            self.core.retune(name, value)
            self.values[name] = value
            self.emit(events.param_set(name, value, k, source))

    def emit(self, event: Event) -> None:
        """Publish ``event`` (once per key) at the current sample."""
        self.events.emit(event, self.next_tick)

    # ------------------------------------------------------------------ the loop
    def _finished(self, k: int) -> bool:
        return 0 <= self.end_tick < k

    def compute_ready(self, limit: int = -1) -> int:
        """Compute every sample the pacing allows now (at most ``limit`` of them, if
        ``limit`` >= 0); the number computed."""
        paced, decide = self._paced, self.pacing.decide
        n = 0
        while n != limit and not self._finished(self.next_tick):
            d = decide(self.next_tick, time.monotonic_ns(), paced)
            if not d.compute:
                break
            for p in d.newly_missing:
                self.emit(events.missing(p.tick_input.name, self.values["input_timeout_s"]))
            self._compute(d)
            n += 1
        return n

    def _compute(self, d: Decision) -> None:
        k = self.next_tick
        assert self.core is not None
        if self.pacing.lazy_inputs:
            self._release(d)
        if self._retunes or self.schedule:
            self._apply_retunes(k)
        t0 = time.perf_counter()
        prev, sel, stale = k - 1, {}, 0
        for t, ti in self._ticks:
            x = sel[t] = ti.select(prev)
            stale |= x.age  # an older sample than k-1 was used: computed from a stale input
        self.samples_computed += 1
        out = self.core.compute(k, sel)
        if stale or self.core.output_stale:
            self.stale_samples += 1
        pubs = self._pubs
        for topic, fields in out.items():
            pub = pubs[topic]
            pub.hold = d.hold
            pub.publish_fields(k, fields)
        if self.core.pending_events:
            for event in self.core.take_events():
                self.emit(event)
        self.on_published(k, d.hold)
        self.timing.computed(t0, time.perf_counter())
        self.next_tick = k + 1
        self.pacing.computed(time.monotonic_ns())
        if k % WRITER_CHECK_TICKS == 0:
            self._periodic_checks()

    def _release(self, d: Decision) -> None:
        """Real time, a sample due: the inputs that do not wake the loop taken (whatever has
        arrived by now), the release delay timed, a catch-up reported."""
        if not self._local:
            for inp in self._inputs.values():
                if not inp.eager:
                    take_all(inp.watched)
        self.timing.released(d.late_ns, self.dt_ns)
        if d.hold:
            self.emit(events.catching_up(d.late_ns))

    def _periodic_checks(self) -> None:
        """Every WRITER_CHECK_TICKS samples: one writer per input (through the middleware),
        or (in the process) whether an output has a reader outside it."""
        if self._local:
            for pub in self._pubs.values():
                pub.refresh()
        else:
            self._check_writers()

    def on_published(self, k: int, held: bool) -> None:
        """Called after sample ``k`` was published (or held); for node-specific timing."""

    def timeout_ns(self) -> int:
        """How long the loop may wait before this node must look again [ns]."""
        timeout = round((self._next_diag - time.monotonic()) * 1e9)
        if not self._finished(self.next_tick):
            own = self.pacing.timeout_ns(self.next_tick, time.monotonic_ns(), self._paced)
            if own is not None:
                timeout = min(timeout, own)
        return max(timeout, 0)

    def watched(self) -> list[Watched]:
        """What the node's wait set holds: the inputs taken on arrival (all of them in
        lockstep; in real time only the eager ones, the rest are taken when a sample is
        due), the auxiliary subscriptions and /clock."""
        clock = [] if self._clock_watch is None else [self._clock_watch]
        return [*self.eager_watched(), *self._aux, *clock]

    def eager_watched(self) -> list[Watched]:
        """The inputs taken on arrival (in real time: only those the node times)."""
        if self._local:
            return []
        return [i.watched for i in self._inputs.values() if i.eager or not self.pacing.lazy_inputs]

    def next_due_ns(self) -> int | None:
        """Real time: when the node's next sample is due (CLOCK_MONOTONIC ns); None when it
        has none (finished, the epoch not yet known, or lockstep)."""
        pacing = self.pacing
        if not isinstance(pacing, Realtime) or pacing.epoch_ns is None:
            return None
        return None if self._finished(self.next_tick) else pacing.due_ns(self.next_tick)

    def begin(self, phase: float = 0.0) -> None:
        """Start the loop's bookkeeping: the first diagnostics after ``(1 + phase)`` periods
        (``phase`` in [0, 1): the composed graph staggers its nodes' reports so that no round
        makes all of them at once)."""
        self._next_diag = time.monotonic() + (1.0 + phase) * self.diagnostics_period_s

    @property
    def next_housekeeping_s(self) -> float:
        """When :meth:`housekeeping` has something to do next (CLOCK_MONOTONIC s)."""
        return self._next_diag

    def housekeeping(self, last_ready: float) -> int | None:
        """Diagnostics when due; :data:`ORPHAN_RC` once the graph is gone (``last_ready``:
        when a message last arrived), else None."""
        if time.monotonic() < self._next_diag:
            return None
        self.publish_diagnostics()
        self._next_diag = time.monotonic() + self.diagnostics_period_s
        why = self._orphan.gone(self.pacing.started, last_ready)
        if why:
            self.get_logger().error(f"{why}: exiting")
            return ORPHAN_RC
        return None

    def run(self) -> int | None:
        """Serve the node until shutdown (SIGINT/SIGTERM), or until its graph is gone."""
        loop = WaitLoop(self, self.watched())
        quiet_gc()
        apply_realtime(self.rt_priority, self.get_logger())
        if self.values["lock_memory"]:
            lock_memory(self.get_logger())
        self.begin()
        try:
            with serve_services([self], loop.guard):
                while loop.ok():
                    self.compute_ready()
                    rc = self.housekeeping(loop.last_ready)
                    if rc is not None:
                        return rc
                    loop.wait(self.timeout_ns())
        finally:
            if loop.ok():
                self.publish_diagnostics()
            loop.destroy()
        return None

    # ------------------------------------------------------------------ diagnostics
    def extra_timing(self) -> dict[str, Any]:
        """More timing values of a node (published with its diagnostics)."""
        return {}

    def publish_diagnostics(self) -> None:
        ins = [i.paced.tick_input for i in self._inputs.values()]
        values = self.timing.values(
            self.next_tick - 1,
            self.clock_mode,
            ins,
            sum(p.dropped for p in self._pubs.values()),
            self.pacing.lazy_inputs,
        )
        if self._ticks:
            n = self.samples_computed
            values["samples_computed"] = n
            values["stale_samples"] = self.stale_samples
            values["fresh_fraction"] = round(1.0 - self.stale_samples / n, 6) if n else 1.0
        values.update(self.extra_timing())
        publish_timing(self, self.pub_diag, self.next_tick - 1, self.dt_ns, values)
