"""The thin ROS layer shared by the five nodes: parameters, QoS, the 1 ms tick loop, timing
diagnostics and events.

Why not ``rclpy.spin``: the stock executors cost several hundred microseconds per callback here
(measured: a 1-to-5 fan-out lockstep reached 294 ticks/s with ``SingleThreadedExecutor``), far
from a 1 kHz loop. :class:`GraphNode` waits on one ``WaitSet`` holding its subscriptions and
the SIGINT/SIGTERM guard condition (the parameter services are answered by a thread of their
own), takes every ready message directly, and computes a tick as soon as it may. No busy
polling: the only timeouts are the next diagnostics report, an input deadline and (real time)
the next sample's due time.

When a node may compute sample k (README, "Timing"):

* ``lockstep``: when ``/clock`` has reached ``k - lookahead_ticks`` (the sim_clock publishes
  /clock k once every loop topic has delivered sample k-1, so no node runs more than the
  lookahead ahead of the recorder) and every input holds its sample k-1, or an input has been
  silent for ``input_timeout_s`` of wall time (plus a start-up grace before its first sample):
  it is then marked missing and not waited for again until it speaks; the samples it misses
  are counted as late and age towards the watchdog.
* ``realtime``: when the wall clock reaches the time of sample k, ``epoch + k dt + offset``
  on CLOCK_MONOTONIC (time-triggered, as the boards of a dSPACE system share one clock;
  ``release_offset_us`` staggers the nodes within the period). The
  epoch is the wall time of ``/clock`` 0, estimated from every ``/clock`` received as
  ``t_received - tick dt`` (the smallest such value: the one with the least delivery delay),
  so /clock is needed only now and then (the sim_clock publishes it every
  ``clock_stride_ticks``), not once per sample per node. Inputs that have not brought sample
  k-1 by then are used at their newest older sample and counted late; computing k after k+1
  was due is an overrun; the delay from the due time to the start of the computation is
  reported as the release delay. The loop sleeps from one due time to the next: its inputs
  are taken when a sample is due, not when they arrive (one wake-up per sample instead of
  one per input message), except an ``eager`` input whose arrival time is measured.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerGuardCondition
from rosgraph_msgs.msg import Clock

from .cdr import LoopCodec, clock_stamp_ns
from .models import SAMPLE_TIME_S, ParameterError
from .ticks import Histogram, RunningStats, TickInput

#: The loop topics: reliable (a lost sample would break the lockstep and the bag), keep-last
#: 1000 (1 s): far above the lookahead, so that a reader a few ticks behind loses nothing,
#: and transient local: a reader whose DDS match completes a moment after the writer's first
#: samples (discovery is asynchronous; seen at start-up here) still receives them.
LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: /clock: the same, so that no tick is skipped by a node that is triggered by it.
CLOCK_QOS = LOOP_QOS
#: Events (watchdog, faults) and emergency stop: reliable and transient local, so that a
#: recorder or monitor that joins late still sees them.
EVENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: Diagnostics at 1 Hz: keep-last 10, reliable.
DIAG_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

CLOCK_MODES = ("lockstep", "realtime")
#: Lockstep: extra wall time an input that has not delivered any sample yet may take.
STARTUP_GRACE_S = 10.0


def stamp_of(tick: int, dt: float = SAMPLE_TIME_S) -> TimeMsg:
    """Header stamp of a tick: ``tick * dt`` of sim time, computed exactly in nanoseconds."""
    ns = tick * round(dt * 1e9)
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


@dataclass
class _Input:
    tick_input: TickInput[Any]
    subscription: Any
    convert: Callable[[Any], tuple[int, Any]]
    decode: Callable[[bytes], Any]
    missing: bool = False
    #: realtime: wake the loop when a message arrives (to time its arrival); otherwise the
    #: input is taken only when a sample is due
    eager: bool = False


class LoopPublisher:
    """Publishes one loop topic as CDR bytes (:class:`~quarter_car_sim.cdr.LoopCodec`)."""

    def __init__(self, publisher: Any, codec: LoopCodec, dt_ns: int) -> None:
        self.publisher = publisher
        self.codec = codec
        self.dt_ns = dt_ns
        #: set by the node while it catches up in real time: samples computed, not sent
        self.hold = False
        self.dropped = 0

    def publish(self, tick: int, **fields: Any) -> None:
        """Sample ``tick`` (stamp ``tick * dt``) with every scalar field given by name."""
        if self.hold:
            self.dropped += 1
            return
        self.publisher.publish(self.codec.encode(tick, tick * self.dt_ns, **fields))


class DeclareMixin:
    """Parameter declaration with a descriptor (description, unit, range) and validation.

    Mixed into an ``rclpy.node.Node``; every parameter is read-only: a change in the middle of
    a 1 ms loop makes no sense here, a run is configured before it starts.
    """

    def reject_undeclared_parameters(self) -> None:
        """A parameter given on the command line or in a params file that this node does not
        declare is a typo: refuse to start rather than silently ignore it."""
        given = set(getattr(self, "_parameter_overrides", {}))
        declared = set(getattr(self, "_parameters", {}))
        unknown = sorted(given - declared)
        if unknown:
            raise ParameterError(
                f"{self.get_name()}: unknown parameter(s) {unknown}; declared: {sorted(declared)}"
            )

    def _descriptor(
        self, description: str, unit: str, read_only: bool = True, **ranges: Any
    ) -> ParameterDescriptor:
        text = f"{description} [{unit}]" if unit else description
        return ParameterDescriptor(description=text, read_only=read_only, **ranges)

    def declare_float(
        self,
        name: str,
        default: float,
        description: str,
        unit: str,
        lo: float = -math.inf,
        hi: float = math.inf,
    ) -> float:
        rng = []
        if math.isfinite(lo) and math.isfinite(hi):
            rng = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        # dynamic typing, so that "-p x:=10" (parsed as an integer) is accepted for a float
        desc = self._descriptor(description, unit, floating_point_range=rng)
        desc.dynamic_typing = True
        value = self.declare_parameter(name, float(default), desc).value
        if isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, float) or not math.isfinite(value) or not lo <= value <= hi:
            raise ParameterError(
                f"{self.get_name()}: parameter {name}={value!r} must be a "
                f"finite number in [{lo}, {hi}] {unit}"
            )
        return value

    def declare_int(
        self, name: str, default: int, description: str, unit: str, lo: int, hi: int
    ) -> int:
        desc = self._descriptor(
            description, unit, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)]
        )
        value = self.declare_parameter(name, int(default), desc).value
        if not isinstance(value, int) or not lo <= value <= hi:
            raise ParameterError(
                f"{self.get_name()}: parameter {name}={value!r} must be an "
                f"integer in [{lo}, {hi}] {unit}"
            )
        return value

    def declare_str(
        self, name: str, default: str, description: str, choices: tuple[str, ...] | None = None
    ) -> str:
        text = description + (f" (one of: {', '.join(choices)})" if choices else "")
        value = self.declare_parameter(name, default, self._descriptor(text, "")).value
        if not isinstance(value, str) or (choices and value not in choices):
            raise ParameterError(
                f"{self.get_name()}: parameter {name}={value!r} must be one of {choices}"
            )
        return value

    def declare_rt_priority(self) -> int:
        """``rt_priority``: applied by :func:`apply_realtime` when the run starts."""
        return self.declare_int(
            "rt_priority",
            0,
            "SCHED_FIFO priority of the process during the run (0: off)",
            "",
            0,
            98,
        )

    def declare_bool(self, name: str, default: bool, description: str) -> bool:
        value = self.declare_parameter(name, default, self._descriptor(description, "")).value
        if not isinstance(value, bool):
            raise ParameterError(f"{self.get_name()}: parameter {name}={value!r} must be a bool")
        return value


class GraphNode(DeclareMixin, Node):
    """Base of the graph's nodes; subclasses declare inputs and implement :meth:`compute`."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.dt = SAMPLE_TIME_S
        self.clock_mode = self.declare_str(
            "clock_mode",
            "lockstep",
            "lockstep: advance as fast as the graph allows; "
            "realtime: follow /clock paced at 1 kHz by the wall clock",
            choices=CLOCK_MODES,
        )
        self.watchdog_ticks = self.declare_int(
            "watchdog_ticks",
            20,
            "an input older than this many samples trips the watchdog",
            "samples",
            1,
            100_000,
        )
        self.input_timeout_s = self.declare_float(
            "input_timeout_s",
            2.0,
            "lockstep: wall time an input may stay silent before it "
            "is treated as missing (long enough that a node starved by the scheduler on a "
            "loaded machine is not taken for dead)",
            "s",
            0.001,
            60.0,
        )
        self.lookahead_ticks = self.declare_int(
            "lookahead_ticks",
            10,
            "lockstep: samples a /clock-gated node may run ahead of /clock",
            "samples",
            1,
            50,
        )
        self.catchup_ticks = self.declare_int(
            "catchup_ticks",
            100_000,
            "realtime: a node this many samples or more behind its due "
            "time (after a stall) computes the missed samples without publishing them, so that "
            "its readers get the current one at once instead of a burst of stale ones; the "
            "samples not sent are counted (dropped_outputs) and are missing in the bag; "
            "100000 (default): never, every sample is sent",
            "samples",
            1,
            100_000,
        )
        self.diagnostics_period_s = self.declare_float(
            "diagnostics_period_s",
            1.0,
            "period of the timing report on 'diagnostics'",
            "s",
            0.05,
            60.0,
        )
        self.release_offset_us = self.declare_float(
            "release_offset_us",
            0.0,
            "realtime: sample k is due at epoch + k dt + this "
            "offset; the orchestrator staggers the nodes within the period so that they do not "
            "all queue for the two cores at the same instant (each hop still adds one sample: "
            "an input is due one period after the sample it answers)",
            "us",
            0.0,
            900.0,
        )
        self._offset_ns = round(self.release_offset_us * 1e3)
        self.rt_priority = self.declare_rt_priority()
        self.end_tick = self.declare_int(
            "end_tick",
            -1,
            "stop computing after this sample (-1: run until shut down)",
            "samples",
            -1,
            2**62,
        )
        self._inputs: list[_Input] = []
        self._lazy_inputs: list[_Input] = []
        self._loop_pubs: list[LoopPublisher] = []
        self._aux: list[tuple[Any, Callable[[Any], None]]] = []
        # Every node waits for the first /clock before computing sample 0, so that no output is
        # published before the sim_clock node has seen the whole graph matched.
        self._started = False
        self.clock_tick = -1
        self.next_tick = 0
        self.dt_ns = round(self.dt * 1e9)
        # realtime: the estimated CLOCK_MONOTONIC time of /clock 0 [ns]
        self._epoch_ns: int | None = None
        self.release_delay = Histogram()
        self._wait_started = time.monotonic()
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DIAG_QOS)
        self.pub_events = self.create_publisher(DiagnosticStatus, "events", EVENT_QOS)
        self._clock_sub = self.create_subscription(
            Clock, "/clock", lambda _m: None, CLOCK_QOS, raw=True
        )
        # timing
        self.compute_time = RunningStats()
        self.period = RunningStats()
        self.overruns = 0
        self._last_compute_wall: float | None = None
        self._next_diag = time.monotonic() + self.diagnostics_period_s
        self._events_sent: set[str] = set()

    # ------------------------------------------------------------------ inputs
    def add_input(
        self,
        msg_type: Any,
        topic: str,
        initial: Any,
        convert: Callable[[Any], tuple[int, Any]],
        qos: QoSProfile = LOOP_QOS,
        eager: bool = False,
    ) -> TickInput[Any]:
        """Subscribe to the loop topic ``topic``; ``convert(fields) -> (tick, value)`` runs on
        every message, with its fields as a named tuple (taken as bytes and decoded by
        :class:`~quarter_car_sim.cdr.LoopCodec`, not as an rclpy message object). In real
        time the input is taken when a sample is due, or, ``eager``, as soon as it arrives
        (for a node that times the arrival)."""
        ti: TickInput[Any] = TickInput(topic, initial, depth=qos.depth)
        sub = self.create_subscription(msg_type, topic, lambda _m: None, qos, raw=True)
        self._inputs.append(_Input(ti, sub, convert, LoopCodec(msg_type).decode, eager=eager))
        return ti

    def create_loop_publisher(
        self, msg_type: Any, topic: str, qos: QoSProfile = LOOP_QOS
    ) -> LoopPublisher:
        """A publisher of a loop topic that takes the fields by name."""
        pub = LoopPublisher(
            self.create_publisher(msg_type, topic, qos), LoopCodec(msg_type), self.dt_ns
        )
        self._loop_pubs.append(pub)
        return pub

    def add_aux_subscription(
        self,
        msg_type: Any,
        topic: str,
        callback: Callable[[Any], None],
        qos: QoSProfile = EVENT_QOS,
    ) -> None:
        """A subscription outside the tick semantics (e.g. the emergency stop)."""
        sub = self.create_subscription(msg_type, topic, lambda _m: None, qos)
        self._aux.append((sub, callback))

    def _on_clock(self, tick: int) -> None:
        self.clock_tick = max(self.clock_tick, tick)
        if self.clock_mode == "realtime":
            epoch = time.monotonic_ns() - tick * self.dt_ns
            if self._epoch_ns is None or epoch < self._epoch_ns:
                self._epoch_ns = epoch
        if not self._started:
            self._started = True
            self._wait_started = time.monotonic()

    # ------------------------------------------------------------------ events, diagnostics
    def event(self, key: str, level: bytes, message: str, tick: int, **values: Any) -> None:
        """Publish and log an event once per ``key`` (not once per tick)."""
        if key in self._events_sent:
            return
        self._events_sent.add(key)
        st = DiagnosticStatus(
            level=level, name=self.get_fully_qualified_name(), message=message, hardware_id=key
        )
        st.values = [KeyValue(key="tick", value=str(tick))] + [
            KeyValue(key=k, value=str(v)) for k, v in values.items()
        ]
        self.pub_events.publish(st)
        # (rclpy binds a severity to each call site, so one call per severity)
        if level >= DiagnosticStatus.ERROR:
            self.get_logger().error(f"[tick {tick}] {message}")
        else:
            self.get_logger().warning(f"[tick {tick}] {message}")

    def timing_values(self) -> dict[str, Any]:
        late = {
            f"late_{i.tick_input.name.replace('/', '_')}": i.tick_input.late for i in self._inputs
        }
        return {
            "tick": self.next_tick - 1,
            "clock_mode": self.clock_mode,
            "compute_mean_us": round(self.compute_time.mean * 1e6, 1),
            "compute_max_us": round(self.compute_time.max * 1e6, 1),
            "period_p50_us": round(self.period.percentile(50) * 1e6, 1),
            "period_p99_us": round(self.period.percentile(99) * 1e6, 1),
            "period_max_us": round(self.period.max * 1e6, 1),
            "overruns": self.overruns,
            "dropped_outputs": sum(p.dropped for p in self._loop_pubs),
            "late_inputs": sum(i.tick_input.late for i in self._inputs),
            **late,
            **self.release_values(),
            **self.extra_timing(),
        }

    def release_values(self) -> dict[str, Any]:
        if self.clock_mode != "realtime" or not self.release_delay.n:
            return {}
        return {
            "release_p50_us": round(self.release_delay.percentile(50) * 1e6, 1),
            "release_p99_us": round(self.release_delay.percentile(99) * 1e6, 1),
            "release_max_us": round(self.release_delay.max * 1e6, 1),
            # the jitter bound, and a whole period (an overrun)
            "release_200us_or_more": self.release_delay.count_at_least(200e-6),
            "release_n": self.release_delay.n,
        }

    def extra_timing(self) -> dict[str, Any]:
        """More timing values of a node (published with its diagnostics)."""
        return {}

    def _publish_diagnostics(self) -> None:
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name=self.get_fully_qualified_name(),
            message="timing",
            hardware_id="timing",
        )
        st.values = [KeyValue(key=k, value=str(v)) for k, v in self.timing_values().items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = stamp_of(max(self.next_tick - 1, 0), self.dt)
        self.pub_diag.publish(arr)

    # ------------------------------------------------------------------ the loop
    def compute(self, k: int) -> None:
        """Compute and publish sample ``k`` from the inputs' samples ``k-1``."""
        raise NotImplementedError

    def _due_ns(self, k: int) -> int:
        """realtime: CLOCK_MONOTONIC time at which sample ``k`` is due (epoch known)."""
        assert self._epoch_ns is not None
        return self._epoch_ns + k * self.dt_ns + self._offset_ns

    def _may_compute(self, k: int, now: float) -> bool:
        if not self._started or 0 <= self.end_tick < k:
            return False
        if self.clock_mode == "realtime":
            return self._epoch_ns is not None and time.monotonic_ns() >= self._due_ns(k)
        if self.clock_tick < k - self.lookahead_ticks:
            return False
        waiting = [i for i in self._inputs if not i.missing and not i.tick_input.has(k - 1)]
        if not waiting:
            return True
        # an input that has never spoken gets a start-up grace period on top
        never = any(i.tick_input.received == 0 for i in waiting)
        limit = self.input_timeout_s + (STARTUP_GRACE_S if never else 0.0)
        if now - self._wait_started > limit:
            for i in waiting:
                i.missing = True
                self.event(
                    f"missing:{i.tick_input.name}",
                    DiagnosticStatus.WARN,
                    f"input '{i.tick_input.name}' silent for {self.input_timeout_s} s "
                    f"of wall time; continuing without it",
                    k,
                )
            return True
        return False

    def _waiting_for_inputs(self) -> bool:
        """Lockstep, started, not finished, and some live input not yet at k-1."""
        k = self.next_tick
        if self.clock_mode != "lockstep" or not self._started or 0 <= self.end_tick < k:
            return False
        if self.clock_tick < k - self.lookahead_ticks:
            return False
        return any(not i.missing and not i.tick_input.has(k - 1) for i in self._inputs)

    def _take(self, inp: _Input) -> None:
        handle, msg_type, decode, convert = (
            inp.subscription.handle,
            inp.subscription.msg_type,
            inp.decode,
            inp.convert,
        )
        while True:
            info = handle.take_message(msg_type, True)
            if info is None:
                return
            try:
                fields = decode(info[0])
            except (ValueError, struct.error) as exc:
                # not a message of this type (a foreign publisher): dropped, reported once
                self.event(
                    f"undecodable:{inp.tick_input.name}",
                    DiagnosticStatus.ERROR,
                    f"dropped an undecodable message on '{inp.tick_input.name}': {exc}",
                    self.next_tick,
                )
                continue
            tick, value = convert(fields)
            inp.tick_input.add(tick, value)
            inp.missing = False

    def _serve(self, srv: Any) -> None:
        with srv.handle:
            request, header = srv.handle.service_take_request(srv.srv_type.Request)
        if header is None:
            return
        response = srv.callback(request, srv.srv_type.Response())
        srv.send_response(response, header)

    def run(self) -> None:
        """Serve the node until shutdown (SIGINT/SIGTERM) or ``end_tick`` is passed."""
        guard = SignalHandlerGuardCondition(self.context)
        quiet_gc()
        apply_realtime(self.rt_priority, self.get_logger())
        # real time: only eager inputs wake the loop; the others are taken when a sample is due
        inputs = [i for i in self._inputs if i.eager or self.clock_mode != "realtime"]
        self._lazy_inputs = [i for i in self._inputs if i not in inputs]
        subs = [i.subscription for i in inputs]
        aux = list(self._aux)
        subs += [a[0] for a in aux]
        clock_sub = self._clock_sub
        subs.append(clock_sub)
        ws = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, self.context.handle)
        sub_ptrs = [s.handle.pointer for s in subs]
        clock_msg_type = Clock
        # the parameter services are answered by a thread of their own (it waits with the GIL
        # released): kept out of the loop's wait set, they cost nothing per sample
        stop = self.create_guard_condition(lambda: None)
        server = threading.Thread(
            target=self._serve_services, args=(stop, guard), name="services", daemon=True
        )
        server.start()
        try:
            while rclpy.ok(context=self.context):
                now = time.monotonic()
                while self._may_compute(self.next_tick, now):
                    self._run_compute()
                    now = time.monotonic()
                if now >= self._next_diag:
                    self._publish_diagnostics()
                    self._next_diag = now + self.diagnostics_period_s
                timeout = self._next_diag - now
                if (
                    self._epoch_ns is not None
                    and self.clock_mode == "realtime"
                    and not 0 <= self.end_tick < self.next_tick
                ):
                    # the next sample's due time (the loop never waits past it)
                    due = self._due_ns(self.next_tick) - time.monotonic_ns()
                    timeout = min(timeout, max(due, 0) * 1e-9)
                if self._waiting_for_inputs():
                    # wake up when the input deadline passes (never a busy loop: after the
                    # deadline _may_compute marks the inputs missing and restarts the wait)
                    timeout = min(
                        timeout, max(0.0, self._wait_started + self.input_timeout_s - now) + 1e-3
                    )
                    timeout = max(timeout, 1e-3)
                ws.clear_entities()
                for s in subs:
                    ws.add_subscription(s.handle)
                ws.add_guard_condition(guard.handle)
                ws.wait(max(0, int(timeout * 1e9)))
                ready = ws.get_ready_entities("subscription")
                for inp, ptr in zip(inputs, sub_ptrs):
                    if ptr in ready:
                        self._take(inp)
                for (asub, acb), ptr in zip(aux, sub_ptrs[len(inputs) :]):
                    if ptr in ready:
                        while True:
                            info = asub.handle.take_message(asub.msg_type, asub.raw)
                            if info is None:
                                break
                            acb(info[0])
                if sub_ptrs[-1] in ready:
                    while True:
                        info = clock_sub.handle.take_message(clock_msg_type, True)
                        if info is None:
                            break
                        try:
                            self._on_clock(round(clock_stamp_ns(info[0]) / self.dt_ns))
                        except (ValueError, struct.error) as exc:
                            self.event(
                                "undecodable:/clock",
                                DiagnosticStatus.ERROR,
                                f"dropped an undecodable /clock message: {exc}",
                                self.next_tick,
                            )
        finally:
            stop.trigger()
            server.join(timeout=2.0)
            if rclpy.ok(context=self.context):
                self._publish_diagnostics()
            guard.destroy()

    def _serve_services(self, stop: Any, guard: Any) -> None:
        services = list(self.services)
        ptrs = [s.handle.pointer for s in services]
        ws = _rclpy.WaitSet(0, 2, 0, 0, len(services), 0, self.context.handle)
        stop_ptr = stop.handle.pointer
        while rclpy.ok(context=self.context):
            ws.clear_entities()
            for s in services:
                ws.add_service(s.handle)
            ws.add_guard_condition(stop.handle)
            ws.add_guard_condition(guard.handle)
            ws.wait(int(0.5e9))
            if stop_ptr in ws.get_ready_entities("guard_condition"):
                return
            ready = ws.get_ready_entities("service")
            for srv, ptr in zip(services, ptrs):
                if ptr in ready:
                    self._serve(srv)

    def _run_compute(self) -> None:
        k = self.next_tick
        hold = False
        if self.clock_mode == "realtime" and self._epoch_ns is not None:
            late_ns = time.monotonic_ns() - self._due_ns(k)
            # the inputs that do not wake the loop: whatever has arrived by now
            for inp in self._lazy_inputs:
                self._take(inp)
            self.release_delay.add(late_ns * 1e-9)
            if late_ns >= self.dt_ns:
                self.overruns += 1
            if late_ns >= self.catchup_ticks * self.dt_ns:
                hold = True
                self.event(
                    "catching_up",
                    DiagnosticStatus.WARN,
                    f"{late_ns * 1e-6:.1f} ms behind the wall clock: computing the "
                    "missed samples without publishing them (counted as "
                    "dropped_outputs)",
                    k,
                )
        for pub in self._loop_pubs:
            pub.hold = hold
        t0 = time.perf_counter()
        self.compute(k)
        t1 = time.perf_counter()
        self.compute_time.add(t1 - t0)
        if self._last_compute_wall is not None:
            self.period.add(t1 - self._last_compute_wall)
        self._last_compute_wall = t1
        self.next_tick = k + 1
        self._wait_started = time.monotonic()


def apply_realtime(priority: int, logger: Any) -> bool:
    """Run every thread of this process (the node's and Fast DDS's) under SCHED_FIFO.

    Measured here (bench/RESULTS.md, idle CPUs halting): lockstep about twice as fast as with
    normal scheduling, because a woken node no longer waits behind other runnable threads.
    Needs CAP_SYS_NICE (root); without it a warning is logged and the node runs as before.
    The loop never spins (it blocks in the wait set), so a FIFO node cannot starve the machine;
    the kernel's RT throttling (sched_rt_runtime_us) remains the backstop.
    """
    import os

    if priority <= 0:
        return False
    param = os.sched_param(priority)
    try:
        for tid in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
    except (PermissionError, OSError) as exc:
        logger.warning(f"rt_priority {priority} not applied ({exc}); running without SCHED_FIFO")
        return False
    return True


def quiet_gc() -> None:
    """Keep Python's cyclic garbage collector out of the 1 ms loop.

    The loop creates no reference cycles (messages and floats are freed by reference counting),
    but a full collection walks every object of the process and stalls it for milliseconds.
    ``gc.freeze`` moves everything built at start-up out of the collector's reach and
    ``gc.disable`` stops automatic collections for the rest of the run.
    """
    import gc

    gc.collect()
    gc.freeze()
    gc.disable()


def run_node(
    factory: Callable[[], Any], args: list[str] | None = None, interrupted_rc: int = 0
) -> int:
    """``main`` of every node: init, build, run, clean up.

    Returns what ``node.run()`` returns (None counts as 0), 1 on bad parameters, and
    ``interrupted_rc`` when the run is ended by SIGINT/SIGTERM (0 for the loop nodes, whose
    normal end that is).
    """
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    try:
        node = factory()
        node.reject_undeclared_parameters()
    except (ParameterError, ParameterException) as exc:
        print(f"error: {exc}", flush=True)
        rclpy.try_shutdown()
        return 1
    rc = 1
    try:
        rc = node.run() or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = interrupted_rc
    finally:
        # the run is over: no real-time priority for the clean-up (a clean-up that waits on
        # another thread must not be able to starve a core), and a bounded one: seen once
        # here, rclpy's destroy_node spun in Fast DDS and never returned
        drop_realtime()
        watchdog = threading.Timer(SHUTDOWN_TIMEOUT_S, _exit_stuck, (rc,))
        watchdog.daemon = True
        watchdog.start()
        node.destroy_node()
        rclpy.try_shutdown()
        watchdog.cancel()
    return rc


#: Wall time the node's clean-up (destroy_node, shutdown) may take before the process exits.
SHUTDOWN_TIMEOUT_S = 3.0


def _exit_stuck(rc: int) -> None:
    import os
    import sys

    sys.stderr.write(f"clean-up took longer than {SHUTDOWN_TIMEOUT_S} s; exiting\n")
    sys.stderr.flush()
    os._exit(rc)


def drop_realtime() -> None:
    """Every thread of this process back to normal scheduling (SCHED_OTHER)."""
    import os

    for tid in os.listdir("/proc/self/task"):
        try:
            if os.sched_getscheduler(int(tid)) != os.SCHED_OTHER:
                os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
