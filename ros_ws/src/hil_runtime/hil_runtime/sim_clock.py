"""sim_clock: the graph's clock and recorder.

* ``lockstep``: publishes ``/clock`` = k dt as soon as every loop topic has delivered its sample
  k-1 (so /clock is never ahead of any node's output), and stops after ``duration_s``. With
  ``clock_stride_ticks`` s > 1 it publishes only when /clock can advance by s samples (and at
  the end): the nodes run up to their lookahead ahead of /clock anyway, so this changes no
  value, only the number of /clock deliveries (5 per sample with s = 1).
* ``realtime``: publishes ``/clock`` = k dt at wall time ``start + k dt``, whatever the nodes
  do, every ``clock_stride_ticks`` samples; the nodes pace themselves by the wall clock from
  the epoch these messages give them (graph_node). It wakes once per sample, at
  ``start + k dt``, and records whatever has arrived (not once per message: the nodes are
  staggered after it within the period), and measures its own pacing jitter. The loop latency
  is measured by the plant, on its own clock.

It records every topic of the graph (serialized, as received, no deserialization) into one
rosbag2 bag in MCAP storage with the message definitions embedded, log time = sim time of the
sample. A chunk is closed and flushed to disk every ``flush_period_s`` of sim time, so a
recorder killed with SIGKILL loses at most that much. Before starting it waits until every
loop topic has its publisher and all its subscribers matched (``wait_timeout_s``, with a
message naming what is missing), so that no sample is lost at the start.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool

from . import contract, wiring
from .bagwriter import BagRecorder
from .basics import SAMPLE_TIME_S
from .cdr import (
    LOOP_TOPICS,
    LoopCodec,
    encode_clock,
    header_tick,
    message_class,
)
from .cpus import parse_cpulist
from .declare import declare_table
from .lifecycle import apply_realtime, ignore_stop_signals, quiet_gc, run_node
from .live_forward import LIVE_TOPICS, LiveForward
from .pacing import STARTUP_TICKS, AwakeTimer
from .params import SIM_CLOCK, Value
from .qos import CLOCK_QOS, DIAG_QOS, EVENT_QOS, LOOP_QOS
from .recorder_clocks import LockstepClock, Progress, RealtimeClock
from .rig_stop import BRIDGE_INPUT, FAILING_FAULTS, SafeStop, rig_stop_cause
from .startup_check import wait_for_graph
from .ticks import RunningStats
from .timing_report import SteadyCost, finite, period_report
from .vocabulary import ClockMode
from .waitloop import WaitLoop, Watched, raw_publisher
from .writers import ForeignWriters

#: Other topics of the graph, recorded with the time of arrival mapped to the last tick.
AUX_TOPICS: tuple[tuple[str, str, Any], ...] = (
    ("diagnostics", "diagnostic_msgs/msg/DiagnosticArray", DIAG_QOS),
    ("events", "diagnostic_msgs/msg/DiagnosticStatus", EVENT_QOS),
    ("rig/estop", "std_msgs/msg/Bool", EVENT_QOS),
)
#: A loop sample this many ticks ahead of the recorder's clock is a stranger's (lockstep
#: lookahead is at most 50; in real time the nodes follow the same wall clock).
MAX_AHEAD_TICKS = 10_000
#: Wall time between the recorder's checks for a second writer on a loop topic [s].
WRITER_CHECK_S = 0.1
#: Exit codes: the run stopped safely after a failure; after a foreign writer.
SAFE_STOP_RC = 5
FOREIGN_RC = 4


#: Lockstep start-up grace: the first samples may take a while (imports, first matches).
STARTUP_GRACE_S = 10.0


class SimClockNode(Node):
    #: the loop topics are recorded from the publishers in the process (record_locally)
    local_loop = False
    #: the silence checks' clock at the recorder's last step (quiet_now)
    _step_now = 0.0
    #: the first sample whose rig/feedback was not RUNNING without a fault: (tick, status,
    #: fault), or None (issue 34)
    rig_left_running: tuple[int, int, int] | None = None

    def __init__(self) -> None:
        super().__init__("sim_clock")
        self.dt = SAMPLE_TIME_S
        self.dt_ns = round(self.dt * 1e9)
        v = declare_table(self, SIM_CLOCK)
        self.clock_mode = str(v["clock_mode"])
        self.mode = str(v["mode"])
        self.n_ticks = round(float(v["duration_s"]) / self.dt)
        self.bag_path = str(v["bag_path"])
        self.timing_path = str(v["timing_path"])
        self.flush_period_s = float(v["flush_period_s"])
        self.live = LiveForward(int(v["live_port"]), int(v["live_every"]))
        self.wait_timeout_s = float(v["wait_timeout_s"])
        self.topic_timeout_s = float(v["topic_timeout_s"])
        self.stall_timeout_s = float(v["stall_timeout_s"])
        self.rt_priority = int(v["rt_priority"])
        self.clock_stride = int(v["clock_stride_ticks"])
        self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self._publish_raw_clock = raw_publisher(self.pub_clock)
        self.loop_subs = {
            t: self._watch(t, m, LOOP_QOS, self._recorder_of_loop(t)) for t, m in LOOP_TOPICS
        }
        self.aux_subs = [self._watch(t, m, q, self._recorder_of_aux(t)) for t, m, q in AUX_TOPICS]
        self.recorder = self._bag_recorder(v) if self.bag_path else None
        self.last_tick = {t: -1 for t, _ in LOOP_TOPICS}
        self._awake = AwakeTimer()
        self._awake_origin_s = time.monotonic()
        self._awake.reset(time.monotonic_ns())
        self.last_rx = {t: time.monotonic() for t, _ in LOOP_TOPICS}
        self.missing: set[str] = set()
        self.gaps = {t: 0 for t, _ in LOOP_TOPICS}
        self.counts = {t: 0 for t, _ in LOOP_TOPICS}
        self.clock = -1
        self.period = RunningStats(keep=200_000)
        self._steady = SteadyCost(self.n_ticks)
        self.overruns = 0
        self.missing_events = 0
        self.duplicates = {t: 0 for t, _ in LOOP_TOPICS}
        self.writers = ForeignWriters(self)
        self.last_seq = {t: 0 for t, _ in LOOP_TOPICS}
        self.node_timing: dict[str, dict[str, str]] = {}
        #: the newest diagnostics messages, serialized (every node reports once a period)
        self._diag_raw: deque[bytes] = deque(maxlen=256)
        self.status = "starting"
        self._rig_codec = LoopCodec(message_class(wiring.link("rig/feedback").msg_type))
        self.pub_estop = self.create_publisher(Bool, "rig/estop", EVENT_QOS)
        self.safe = SafeStop(
            lambda: self.pub_estop.publish(Bool(data=True)),
            self.get_logger().error,
            self.dt,
            float(v["safe_stop_timeout_s"]),
        )
        self._stop_signal = False
        signal.signal(signal.SIGUSR1, self._on_usr1)
        #: set when the graph runs composed (airspring_compose): its loop's rounds and waits
        self.composed: dict[str, Any] = {}

    def _bag_recorder(self, v: Mapping[str, Value]) -> BagRecorder:
        """The run's bag: every topic of the graph, as the parameters say."""
        topics = [*LOOP_TOPICS, *((t, m) for t, m, _ in AUX_TOPICS)]
        topics.append((contract.CLOCK_TOPIC, contract.CLOCK_TYPE))
        return BagRecorder(
            Path(self.bag_path),
            topics,
            str(v["bag_compression"]),
            index=str(v["bag_index"]),
            split_bytes=round(float(v["bag_split_mb"]) * 1e6),
            split_ns=round(float(v["bag_split_s"]) * 1e9),
            # real time: a flush costs the loop a swap, not a compression (lockstep
            # loops never sleep: the flush stays in the loop, which then waits for it)
            background=self.clock_mode == ClockMode.REALTIME,
            writer_cpus=parse_cpulist(str(v["writer_cpus"])),
            writer_realtime=bool(v["writer_realtime"]),
        )

    def _on_usr1(self, _signum: int, _frame: Any) -> None:
        self._stop_signal = True

    def _note_diagnostics(self, data: bytes) -> None:
        """Keep a node's timing report for timing.json: the bytes now (deserializing one
        costs the loop about a millisecond), decoded at the end (:meth:`_decode_timing`)."""
        self._diag_raw.append(data)

    def _decode_timing(self) -> None:
        """The newest timing report of every node, from the reports kept (newest first)."""
        from rclpy.serialization import deserialize_message

        for data in reversed(self._diag_raw):
            arr = deserialize_message(data, DiagnosticArray)
            for st in arr.status:
                if st.hardware_id == "timing" and st.name not in self.node_timing:
                    self.node_timing[st.name] = {kv.key: kv.value for kv in st.values}
        self._diag_raw.clear()

    def _on_rig_feedback(self, data: bytes, tick: int) -> None:
        """The rig's status, sample by sample (issue 34's rule): a rig that leaves RUNNING, or
        reports any fault, fails the run at once and starts the safe stop, which is recorded
        to STOPPED. A fault of the bridge's own (the rig link lost, a foreign writer seen by
        the bridge) is named as such; any other is the rig's: "rig stopped itself"."""
        fb = self._rig_codec.decode(data)
        if (fb.status or fb.fault_code) and not self.safe.cause:
            if fb.fault_code in FAILING_FAULTS:
                cause = FAILING_FAULTS[fb.fault_code]
                if fb.fault_code == 8:
                    inputs = " or ".join(lk.topic for lk in wiring.inputs_of("bridge", self.mode))
                    cause = f"{cause} ({inputs})"
                    self.writers.seen[BRIDGE_INPUT] = f"seen by the bridge on {inputs}"
            else:
                cause = rig_stop_cause(fb.status, fb.fault_code, tick)
            self.rig_left_running = (tick, int(fb.status), int(fb.fault_code))
            self.safe.request(cause, tick)
            if fb.fault_code == 8:
                self.writers.check()  # names the topic if this participant sees the writer too
        if self.safe.cause:
            self.safe.on_feedback(fb.status, tick)

    def _law_failed(self, data: bytes) -> None:
        """The controller's law failed (a plugin raised, or returned NaN or inf: issue 36):
        the run fails with the event's one line as its cause, and the rig is stopped. The
        law's u = 0 and its INVALID_INPUT status reach the rig as an actuator fault, whose
        stop may be seen first: the law's failure is then named first, as the cause."""
        from rclpy.serialization import deserialize_message

        st = deserialize_message(data, DiagnosticStatus)
        if st.hardware_id != "controller_fault":
            return
        if self.safe.cause.startswith("rig stopped"):
            self.safe.cause = f"{st.message}; before it was seen: {self.safe.cause}"
        else:
            self.safe.request(str(st.message), self.clock)

    def _watch(self, topic: str, msg_type: str, qos: Any, handler: Any) -> Watched:
        sub = self.create_subscription(
            message_class(msg_type), topic, lambda _m: None, qos, raw=True
        )
        return Watched(sub, handler)

    # -------------------------------------------------------------------------------- recording
    def _recorder_of_loop(self, topic: str) -> Any:
        """The handler of ``topic``'s samples as the recorder's subscription takes them: the
        writer checks, then :meth:`_sample_recorder`'s bookkeeping and bag write."""
        keep = self._sample_recorder(topic)

        def record(data: bytes, info: dict[str, Any]) -> None:
            seq = info.get("publication_sequence_number") or 0
            last_seq = self.last_seq[topic]
            # a sample arrives only from a matched writer: a second one shows in the count at
            # once, whatever the sequence number of its first sample (not recorded, see below).
            # The genuine writer's numbers come in steps of one: the count (a call into the
            # middleware) is asked for any other number, not per sample (and every
            # WRITER_CHECK_S by step())
            if topic not in self.writers.seen and seq != last_seq + 1:
                n = self.loop_subs[topic].subscription.get_publisher_count()
                if n > 1:
                    self.writers.second(topic, n)
            # a second writer's numbers may overtake the genuine one's; once one is known,
            # only the genuine writer's next number is recorded
            if seq and (seq <= last_seq or (topic in self.writers.seen and seq != last_seq + 1)):
                self.writers.sample(topic, seq)
                return
            tick = header_tick(data)
            if tick > self.clock + MAX_AHEAD_TICKS:
                self.writers.far_ahead(topic, seq)
                return
            self.last_seq[topic] = seq
            keep(tick, data)

        return record

    def _sample_recorder(self, topic: str) -> Any:
        """``keep(tick, data)``: a genuine sample of ``topic``: the gap and duplicate counts,
        the rig's status, the silence check's time, the bag and the live view."""
        watch_rig = topic == "rig/feedback"
        index = LIVE_TOPICS.index(topic)
        live = self.live
        dt_ns = self.dt_ns

        def keep(tick: int, data: bytes) -> None:
            last = self.last_tick[topic]
            if tick <= last:
                self.duplicates[topic] += 1
            elif tick != last + 1:
                self.gaps[topic] += 1
            if watch_rig:
                self._on_rig_feedback(data, tick)
            self.last_tick[topic] = max(last, tick)
            # recording in the process, the time of the recorder's last step (a round of the
            # composed loop, microseconds ago); from the middleware, the time now
            self.last_rx[topic] = self._step_now if self.local_loop else self.quiet_now()
            self.counts[topic] += 1
            if topic in self.missing:
                self.missing.discard(topic)
                self.get_logger().warning(f"loop topic {topic} is back at sample {tick}")
            if self.recorder is not None:
                self.recorder.write(topic, tick * dt_ns, data)
            if live.on and tick % live.every == 0:
                live.send(index, data)

        return keep

    def record_locally(self) -> dict[str, Any]:
        """The loop topics handed over in the process instead of subscribed to (the composed
        graph: :mod:`airspring_compose`): the recorder's loop subscriptions are destroyed, and
        the returned ``{topic: tap(tick, data)}`` records each sample its publisher sends (the
        publisher calls it with the bytes it publishes). Each sample then reaches one reader
        less: no delivery, no take, no writer check per sample. A second writer on a loop topic
        is still found: by the readers of the topic (their InputGuard) and by the recorder's
        count of the topic's publishers in the ROS graph every ``WRITER_CHECK_S``."""
        for w in self.loop_subs.values():
            self.destroy_subscription(w.subscription)
        self.loop_subs = {}
        self.local_loop = True
        return {t: self._sample_recorder(t) for t, _ in LOOP_TOPICS}

    def _recorder_of_aux(self, topic: str) -> Any:
        diagnostics = topic == "diagnostics"
        events_topic = topic == "events"

        def record(data: bytes, _info: dict[str, Any]) -> None:
            if diagnostics:
                self._note_diagnostics(data)
            elif events_topic and b"foreign_writer:" in data:
                self.writers.node_saw(data)
            elif events_topic and b"controller_fault" in data:
                self._law_failed(data)
            if self.recorder is not None:
                self.recorder.write(topic, max(self.clock, 0) * self.dt_ns, data)
            if live.on and index >= 0:
                live.send(index, data)

        index = LIVE_TOPICS.index(topic) if topic in LIVE_TOPICS else -1
        live = self.live
        return record

    def publish_clock(self, k: int) -> None:
        data = encode_clock(k * self.dt_ns)
        self._publish_raw_clock(data)
        self.clock = k
        if self.recorder is not None:
            self.recorder.write("/clock", k * self.dt_ns, data)

    # -------------------------------------------------------------------------------- the loop
    def run(self) -> int:
        try:
            if not self.ready():
                return 2
            return self._loop()
        finally:
            self.finish()

    def ready(self) -> bool:
        """Wait for the graph (every loop topic matched); False if it did not come."""
        if not wait_for_graph(self):
            return False
        self.get_logger().info(f"graph ready; running {self.n_ticks} samples ({self.clock_mode})")
        self.status = "running"
        return True

    def finish(self) -> None:
        """Close the bag and write timing.json (after the loop, whatever ended it); a stop
        request that comes now is ignored: it must not cut the bag's closing short."""
        ignore_stop_signals()
        if self.status == "running":  # the loop did not end by itself (an exception)
            self.status = _ended_by(sys.exc_info()[1])
            if getattr(self, "_pace", None) is not None and not hasattr(self, "wall_s"):
                self.wall_s = time.perf_counter() - self._pace.t_start
        if self.recorder is not None:
            self.recorder.close()
        self._write_timing()

    def _bag_summary(self) -> dict[str, Any]:
        rec = self.recorder
        assert rec is not None
        if rec.out_of_order:
            self.get_logger().warning(
                f"bag_index none: {rec.out_of_order} messages were written after newer ones "
                "(rosbags' scan refuses such a file; our analysis reads it: "
                "scripts/reindex_bag mends it)"
            )
        return {
            "bag_index": rec.index,
            "bag_files": rec.files,
            "bag_out_of_order": rec.out_of_order,
        }

    def watched(self) -> list[Watched]:
        """Every subscription of the recorder: the loop topics, then the others."""
        return [*self.loop_subs.values(), *self.aux_subs]

    def _loop(self) -> int:
        realtime = self.clock_mode == ClockMode.REALTIME
        # real time: the recorder wakes once per sample and takes whatever has arrived, so
        # its wait set holds no subscription; lockstep: it wakes for every message
        loop = WaitLoop(self, [] if realtime else self.watched())
        quiet_gc()
        apply_realtime(self.rt_priority, self.get_logger())
        self.begin()
        try:
            while loop.ok():
                rc, timeout_s = self.step()
                if rc is not None:
                    return rc
                loop.wait(round(timeout_s * 1e9))
            return self.interrupted()
        finally:
            loop.destroy()

    def interrupted(self) -> int:
        """The loop ended by SIGINT/SIGTERM: the status and exit code of that."""
        self.status = _ended_by(None)
        if getattr(self, "_pace", None) is not None:
            self.wall_s = time.perf_counter() - self._pace.t_start
        return 130

    def begin(self) -> None:
        """Start the clock: /clock 0 now, the pacing, progress and flush bookkeeping."""
        if self.clock_mode == ClockMode.REALTIME:
            # the bag writer's thread gives the GIL back within 0.5 ms, not 5 ms, when the
            # loop wants it (it holds it only between its compression and write calls)
            sys.setswitchinterval(0.0005)
        start = time.monotonic()
        self._awake.reset(time.monotonic_ns())
        self._awake_origin_s = start
        self.last_rx = {t: start + STARTUP_GRACE_S for t in self.last_rx}
        realtime = self.clock_mode == ClockMode.REALTIME
        self._pace = RealtimeClock(self, self.watched()) if realtime else LockstepClock(self)
        self.publish_clock(0)
        self.t_start = self._pace.t_start
        self._progress = Progress(self)
        self._step_now = self.quiet_now()
        self._flush_every = max(1, round(self.flush_period_s / self.dt))
        self._next_flush = self._flush_every
        self._next_check = time.monotonic()

    def step(self) -> tuple[int | None, float]:
        """One look of the recorder (after the messages that arrived were taken): /clock,
        the checks, the flush. Returns the exit code once the run is over (else None) and
        how long it may wait before the next look [s]."""
        self._step_now = self.quiet_now()
        done = self._done()
        self._progress.report(done)
        self._steady.look(done)
        now = time.monotonic()
        if now >= self._next_check:
            self._next_check = now + WRITER_CHECK_S
            self.writers.check()
            if self._stop_signal:
                self._stop_signal = False
                self.safe.request("safe stop requested by the orchestrator", done)
        if self.safe.cause and self.safe.finished(now):
            self.wall_s = time.perf_counter() - self._pace.t_start
            self.status = "failed: " + self.safe.cause
            return (FOREIGN_RC if self.writers.seen else SAFE_STOP_RC), 0.0
        if done >= self.n_ticks:
            self.wall_s = time.perf_counter() - self._pace.t_start
            self.status = "failed: " + self.safe.cause if self.safe.cause else "completed"
            rc = (FOREIGN_RC if self.writers.seen else SAFE_STOP_RC) if self.safe.cause else 0
            return rc, 0.0
        timeout_s = self._pace.step(done)
        if self._progress.stalled(done):
            return 3, 0.0
        if self.recorder is not None and done >= self._next_flush:
            # an unindexed bag holds back what is newer than the clock (lookahead)
            self.recorder.flush(max(self.clock, 0) * self.dt_ns)
            self._next_flush = done + self._flush_every
        return None, timeout_s

    def quiet_now(self) -> float:
        """The clock of the silence checks [s]: in real time the wall clock; in lockstep the
        time this node spent awake (a stall of the whole machine does not count as a silent
        topic: :class:`~hil_runtime.pacing.AwakeTimer`)."""
        if self.clock_mode == ClockMode.REALTIME:
            return time.monotonic()
        return self._awake_origin_s + self._awake.look(time.monotonic_ns()) * 1e-9

    def _done(self) -> int:
        """Newest sample that every live loop topic has delivered; a topic lagging for more
        than topic_timeout_s (:meth:`quiet_now`) is declared missing (once) and not waited
        for."""
        now = self._step_now
        lead = max(self.last_tick.values())
        for t, v in self.last_tick.items():
            limit = self.topic_timeout_s + (STARTUP_GRACE_S if v < STARTUP_TICKS else 0.0)
            if t not in self.missing and v < lead and now - self.last_rx[t] > limit:
                self.missing.add(t)
                self.missing_events += 1
                self.get_logger().error(
                    f"loop topic {t} silent for {self.topic_timeout_s} s at "
                    f"sample {v}; /clock continues without it"
                )
        live = [v for t, v in self.last_tick.items() if t not in self.missing]
        return min(live) if live else lead

    def _loop_placement(self) -> dict[str, Any]:
        """Where the loop ran (issue 35): the scenario's loop_cpus as placed, how they were
        kept free of other work, and each node's own CPUs as its thread saw them."""
        isolation = str(self.get_parameter("loop_isolation").value)
        return {
            "cpus": str(self.get_parameter("loop_cpus").value) or None,
            "isolation": isolation,
            "isolated": isolation != "none",
            "node_cpus": {k: v.get("cpus") for k, v in self.node_timing.items()},
            "writer_cpus": self.recorder.writer_cpus if self.recorder is not None else None,
        }

    def _counts(self) -> dict[str, Any]:
        """What the recorder received of each loop topic, and what it refused."""
        return {
            "received": self.counts,
            "gaps": self.gaps,
            "last_tick": self.last_tick,
            "clock_overruns": self.overruns,
            "clock_stride": self.clock_stride,
            "missing_topics": sorted(self.missing),
            "missing_topic_events": self.missing_events,
            "duplicates": self.duplicates,
            "foreign_writers": self.writers.seen,
            "foreign_samples_refused": self.writers.samples,
        }

    def _costs(self) -> dict[str, Any]:
        """This process's CPU time and page faults (composed: the whole graph's)."""
        cpu_s = time.process_time()
        last = max(self.last_tick.values(), default=-1)
        return {
            # the recorder's own CPU time (every thread of this process), and per sample
            "recorder_cpu_s": round(cpu_s, 3),
            "recorder_cpu_us_per_sample": round(cpu_s / max(self.n_ticks, 1) * 1e6, 1),
            # the same after start-up: from 10 % of the run (at least 1 s) to its last sample
            # (composed: the whole graph's steady CPU per sample)
            "cpu_us_per_sample_steady": self._steady.cpu_us_per_sample(last),
            # the same window's page faults (with lock_memory: mlockall), per sample
            "page_faults_per_sample_steady": self._steady.faults_per_sample(last),
        }

    def _write_timing(self) -> None:
        self._decode_timing()
        if not self.timing_path:
            return
        wall = getattr(self, "wall_s", None)
        # what was run, not what was planned: the last sample every live loop topic
        # delivered (a run stopped at sample 1 000 of 30 000 says 1 000)
        live = [v for t, v in self.last_tick.items() if t not in self.missing]
        ticks = min(self.n_ticks, max(min(live, default=0), 0))
        sim = ticks * self.dt
        data = {
            "status": self.status,
            "clock_mode": self.clock_mode,
            "ticks": ticks,
            "planned_ticks": self.n_ticks,
            "sim_time_s": sim,
            "wall_time_s": wall,
            "real_time_factor": sim / wall if wall else None,
            **self._counts(),
            "safe_stop": self.safe.summary(),
            "rig_left_running": (
                None
                if self.rig_left_running is None
                else dict(zip(("tick", "status", "fault"), self.rig_left_running, strict=True))
            ),
            "live_view": (
                {"sent": self.live.sent, "dropped": self.live.dropped} if self.live.on else {}
            ),
            "nodes": self.node_timing,
            # composed: the loop's rounds and waits; the CPU time below is then the graph's
            "composed": self.composed or None,
            **self._costs(),
            "loop": self._loop_placement(),
            "bag_compression": self.recorder.compression if self.recorder is not None else None,
            **(self._bag_summary() if self.recorder is not None else {}),
        }
        if self.period.n:
            # the nominal period: one stride of samples in real time, as paced
            nominal = self.dt * (self.clock_stride if self.clock_mode == ClockMode.REALTIME else 1)
            data.update(period_report(self.period, nominal))
        # strict JSON (a parser that follows RFC 8259 refuses NaN): a value that is not a
        # finite number is written as null
        text = json.dumps(finite(data), indent=2, allow_nan=False)
        Path(self.timing_path).write_text(text, encoding="utf-8")


def _ended_by(exc: BaseException | None) -> str:
    """The status of a run whose loop did not finish by itself: interrupted by a signal (the
    orchestrator's stop, Ctrl-C, SIGTERM: rclpy's handler shuts the context down) or failed
    on an error."""
    if exc is None or isinstance(exc, KeyboardInterrupt) or not rclpy.ok():
        return "interrupted: stopped by a signal before the last sample"
    return f"failed: {type(exc).__name__}: {exc}"


def main(args: list[str] | None = None) -> int:
    return run_node(SimClockNode, args, interrupted_rc=130)


if __name__ == "__main__":
    raise SystemExit(main())
