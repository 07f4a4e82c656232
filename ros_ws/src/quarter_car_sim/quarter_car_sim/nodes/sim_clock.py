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
import math
import time
from pathlib import Path
from typing import Any

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerGuardCondition
from rosgraph_msgs.msg import Clock

from ..cdr import LOOP_TOPICS, airspring_types, encode_clock, header_tick
from ..graph_node import (
    CLOCK_QOS,
    DIAG_QOS,
    EVENT_QOS,
    LOOP_QOS,
    DeclareMixin,
    apply_realtime,
    quiet_gc,
    run_node,
)
from ..models import SAMPLE_TIME_S
from ..ticks import RunningStats

#: Other topics of the graph, recorded with the time of arrival mapped to the last tick.
AUX_TOPICS: tuple[tuple[str, str, Any], ...] = (
    ("diagnostics", "diagnostic_msgs/msg/DiagnosticArray", DIAG_QOS),
    ("events", "diagnostic_msgs/msg/DiagnosticStatus", EVENT_QOS),
    ("rig/estop", "std_msgs/msg/Bool", EVENT_QOS),
)


def expected_subscribers(mode: str, clock_mode: str) -> dict[str, int]:
    """Subscribers each topic must have matched before the run starts (recorder included)."""
    return {
        "road/preview": 3,
        "quarter_car/state": 2,
        "actuator/command": 2,
        "actuator/state": 3 if mode == "sim" else 2,
        "rig/command": 2,
        "rig/feedback": 2 if mode == "hil" else 1,
        "/clock": 5,
    }


def _import_type(name: str) -> Any:
    pkg, _, cls = name.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[cls])
    return getattr(module, cls)


class BagRecorder:
    """rosbag2 MCAP writer fed with serialized messages (rosbags library)."""

    def __init__(self, path: Path, topics: list[tuple[str, str]]) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.typestore.register(airspring_types())
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.conns = {}
        for topic, msgtype in topics:
            name = topic if topic.startswith("/") else "/" + topic
            self.conns[topic] = self.writer.add_connection(name, msgtype, typestore=self.typestore)
        self.count = 0

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        self.writer.write(self.conns[topic], t_ns, data)
        self.count += 1

    def flush(self) -> None:
        """Close the open MCAP chunk and push it to disk (crash safety)."""
        storage = self.writer.storage
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
            storage.bio.flush()

    def close(self) -> None:
        self.writer.close()


class SimClockNode(DeclareMixin, Node):
    def __init__(self) -> None:
        super().__init__("sim_clock")
        self.dt = SAMPLE_TIME_S
        self.dt_ns = round(self.dt * 1e9)
        self.clock_mode = self.declare_str(
            "clock_mode", "lockstep", "lockstep or realtime", choices=("lockstep", "realtime")
        )
        self.mode = self.declare_str(
            "mode", "sim", "graph mode (sets the expected subscribers)", choices=("sim", "hil")
        )
        duration = self.declare_float("duration_s", 2.0, "sim time to run", "s", 0.001, 1e6)
        self.n_ticks = round(duration / self.dt)
        self.bag_path = self.declare_str("bag_path", "", "rosbag2 folder to write ('' = none)")
        self.timing_path = self.declare_str(
            "timing_path", "", "JSON file for the timing summary ('' = none)"
        )
        self.flush_period_s = self.declare_float(
            "flush_period_s", 0.25, "sim time between bag flushes", "s", 0.01, 10.0
        )
        self.wait_timeout_s = self.declare_float(
            "wait_timeout_s", 30.0, "time allowed for the graph to match", "s", 0.1, 600.0
        )
        self.topic_timeout_s = self.declare_float(
            "topic_timeout_s",
            3.0,
            "lockstep: wall time a loop topic may lag behind the others "
            "before /clock advances without it (a dead node; counted as missing)",
            "s",
            0.01,
            600.0,
        )
        self.stall_timeout_s = self.declare_float(
            "stall_timeout_s",
            5.0,
            "lockstep: wall time without progress before giving up",
            "s",
            0.1,
            600.0,
        )
        self.rt_priority = self.declare_rt_priority()
        self.clock_stride = self.declare_int(
            "clock_stride_ticks",
            1,
            "/clock advances in steps of this many samples (fewer "
            "deliveries per sample); lockstep: must not exceed the nodes' lookahead_ticks "
            "(the orchestrator passes half of it)",
            "samples",
            1,
            50,
        )
        self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.subs = []
        for topic, msgtype in LOOP_TOPICS:
            self.subs.append(
                (
                    topic,
                    True,
                    self.create_subscription(
                        _import_type(msgtype), topic, lambda _m: None, LOOP_QOS, raw=True
                    ),
                )
            )
        for topic, msgtype, qos in AUX_TOPICS:
            self.subs.append(
                (
                    topic,
                    False,
                    self.create_subscription(
                        _import_type(msgtype), topic, lambda _m: None, qos, raw=True
                    ),
                )
            )
        self.recorder: BagRecorder | None = None
        if self.bag_path:
            topics = [(t, m) for t, m in LOOP_TOPICS] + [(t, m) for t, m, _ in AUX_TOPICS]
            topics.append(("/clock", "rosgraph_msgs/msg/Clock"))
            self.recorder = BagRecorder(Path(self.bag_path), topics)
        self.last_tick = {t: -1 for t, _ in LOOP_TOPICS}
        self.last_rx = {t: time.monotonic() for t, _ in LOOP_TOPICS}
        self.missing: set[str] = set()
        self.gaps = {t: 0 for t, _ in LOOP_TOPICS}
        self.counts = {t: 0 for t, _ in LOOP_TOPICS}
        self.clock = -1
        self.period = RunningStats(keep=200_000)
        self.overruns = 0
        self.missing_events = 0
        self.status = "starting"

    # -------------------------------------------------------------------------------- helpers
    def _publish_clock(self, k: int) -> None:
        data = encode_clock(k * self.dt_ns)
        self.pub_clock.publish(data)
        self.clock = k
        if self.recorder is not None:
            self.recorder.write("/clock", k * self.dt_ns, data)

    def _missing_matches(self) -> list[str]:
        missing = []
        exp = expected_subscribers(self.mode, self.clock_mode)
        for topic, _ in LOOP_TOPICS:
            if self.count_publishers(topic) < 1:
                missing.append(f"publisher of {topic}")
            n = self.count_subscribers(topic)
            if n < exp[topic]:
                missing.append(f"subscribers of {topic} ({n}/{exp[topic]})")
        n = self.count_subscribers("/clock")
        if n < exp["/clock"]:
            missing.append(f"subscribers of /clock ({n}/{exp['/clock']})")
        # matched at the DDS level too: each loop publisher must see our reader
        for topic, _, sub in self.subs[: len(LOOP_TOPICS)]:
            if sub.get_publisher_count() < 1:
                missing.append(f"recorder matched to {topic}")
        return missing

    def wait_for_graph(self, guard: Any) -> bool:
        deadline = time.monotonic() + self.wait_timeout_s
        while rclpy.ok(context=self.context):
            missing = self._missing_matches()
            if not missing:
                time.sleep(0.2)  # let the last discovery messages settle on every side
                if not self._missing_matches():
                    return True
            if time.monotonic() > deadline:
                self.get_logger().error(
                    f"graph not ready after {self.wait_timeout_s} s; missing: {', '.join(missing)}"
                )
                self.status = "graph_not_ready: " + "; ".join(missing)
                return False
            time.sleep(0.05)
        return False

    # -------------------------------------------------------------------------------- the loop
    def run(self) -> int:
        guard = SignalHandlerGuardCondition(self.context)
        try:
            if not self.wait_for_graph(guard):
                return 2
            self.get_logger().info(
                f"graph ready; running {self.n_ticks} samples ({self.clock_mode})"
            )
            self.status = "running"
            return self._loop(guard)
        finally:
            if self.recorder is not None:
                self.recorder.close()
            self._write_timing()
            guard.destroy()

    def _take_all(self, ready: list[Any] | None, ptrs: list[Any]) -> None:
        """Take (and record) every message of the subscriptions in ``ready`` (None: all)."""
        rec = self.recorder
        for (topic, is_loop, sub), ptr in zip(self.subs, ptrs):
            if ready is not None and ptr not in ready:
                continue
            while True:
                info = sub.handle.take_message(sub.msg_type, True)
                if info is None:
                    break
                data = info[0]
                if is_loop:
                    tick = header_tick(data)
                    last = self.last_tick[topic]
                    if tick != last + 1:
                        self.gaps[topic] += 1
                    self.last_tick[topic] = max(last, tick)
                    self.last_rx[topic] = time.monotonic()
                    self.counts[topic] += 1
                    if topic in self.missing:
                        self.missing.discard(topic)
                        self.get_logger().warning(f"loop topic {topic} is back at sample {tick}")
                    t_ns = tick * self.dt_ns
                else:
                    t_ns = max(self.clock, 0) * self.dt_ns
                if rec is not None:
                    rec.write(topic, t_ns, data)

    def _loop(self, guard: Any) -> int:
        subs = [s for _, _, s in self.subs]
        ptrs = [s.handle.pointer for s in subs]
        ws = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, self.context.handle)
        quiet_gc()
        apply_realtime(self.rt_priority, self.get_logger())
        flush_every = max(1, round(self.flush_period_s / self.dt))
        next_flush = flush_every
        realtime = self.clock_mode == "realtime"
        t_start = time.perf_counter()
        start = time.monotonic()
        # start-up grace: the first samples may take a while (imports, first matches)
        self.last_rx = {t: start + 10.0 for t in self.last_rx}
        self._publish_clock(0)
        last_pub = t_start
        last_progress = time.monotonic()
        progress = -1
        drain_k = 1  # realtime: the next sample time at which the recorder takes its inputs
        next_report = last_progress + 1.0
        while rclpy.ok(context=self.context):
            done = self._done()
            if time.monotonic() >= next_report:
                next_report += 1.0
                el = time.perf_counter() - t_start
                self.get_logger().info(
                    f"progress tick={max(done, 0)} of {self.n_ticks} rtf={done * self.dt / el:.2f} "
                    f"overruns={self.overruns} gaps={sum(self.gaps.values())}"
                )
            if done >= self.n_ticks:
                break
            if realtime:
                # the next stride, the last one cut at the end (after it, nothing more)
                k_next = min(self.clock + self.clock_stride, self.n_ticks)
                if k_next <= self.clock:
                    k_next = self.n_ticks + 1
                deadline = t_start + k_next * self.dt
                now = time.perf_counter()
                if k_next <= self.n_ticks and now >= deadline:
                    self._publish_clock(k_next)
                    t = time.perf_counter()
                    self.period.add(t - last_pub)
                    if t - deadline > self.dt:
                        self.overruns += 1
                    last_pub = t
                    continue
                drain_at = t_start + drain_k * self.dt
                if now >= drain_at:
                    self._take_all(None, ptrs)
                    drain_k = int((time.perf_counter() - t_start) / self.dt) + 1
                    continue
                wake = min(deadline, drain_at) if k_next <= self.n_ticks else drain_at
                timeout = max(0.0, wake - now)
            else:
                nxt = min(done + 1, self.n_ticks)
                if nxt > self.clock and (
                    nxt - self.clock >= self.clock_stride or nxt == self.n_ticks
                ):
                    self._publish_clock(nxt)
                timeout = 0.1
            if done != progress:
                progress = done
                last_progress = time.monotonic()
            elif time.monotonic() - last_progress > self.stall_timeout_s:
                lag = {t: v for t, v in self.last_tick.items() if v == done}
                self.get_logger().error(
                    f"no progress for {self.stall_timeout_s} s at sample "
                    f"{done}; waiting for {sorted(lag)}"
                )
                self.status = f"stalled at {done}: " + ", ".join(sorted(lag))
                return 3
            if self.recorder is not None and done >= next_flush:
                self.recorder.flush()
                next_flush = done + flush_every
            ws.clear_entities()
            if not realtime:
                for s in subs:
                    ws.add_subscription(s.handle)
            ws.add_guard_condition(guard.handle)
            ws.wait(int(timeout * 1e9))
            if not realtime:
                self._take_all(ws.get_ready_entities("subscription"), ptrs)
        else:
            self.status = "interrupted"
            return 130
        self.wall_s = time.perf_counter() - t_start
        self.status = "completed"
        return 0

    def _done(self) -> int:
        """Newest sample that every live loop topic has delivered; a topic lagging for more
        than topic_timeout_s of wall time is declared missing (once) and not waited for."""
        now = time.monotonic()
        lead = max(self.last_tick.values())
        for t, v in self.last_tick.items():
            if t not in self.missing and v < lead and now - self.last_rx[t] > self.topic_timeout_s:
                self.missing.add(t)
                self.missing_events += 1
                self.get_logger().error(
                    f"loop topic {t} silent for {self.topic_timeout_s} s at "
                    f"sample {v}; /clock continues without it"
                )
        live = [v for t, v in self.last_tick.items() if t not in self.missing]
        return min(live) if live else lead

    def _write_timing(self) -> None:
        if not self.timing_path:
            return
        wall = getattr(self, "wall_s", float("nan"))
        sim = self.n_ticks * self.dt
        data = {
            "status": self.status,
            "clock_mode": self.clock_mode,
            "ticks": self.n_ticks,
            "sim_time_s": sim,
            "wall_time_s": wall,
            "real_time_factor": sim / wall if wall and math.isfinite(wall) else None,
            "received": self.counts,
            "gaps": self.gaps,
            "last_tick": self.last_tick,
            "clock_overruns": self.overruns,
            "clock_stride": self.clock_stride,
            "missing_topics": sorted(self.missing),
            "missing_topic_events": self.missing_events,
        }
        us = 1e6
        if self.period.n:
            data["period_us"] = {
                "p50": self.period.percentile(50) * us,
                "p99": self.period.percentile(99) * us,
                "max": self.period.max * us,
            }
            # the nominal period: one stride of samples in real time, as paced
            nominal = self.dt * (self.clock_stride if self.clock_mode == "realtime" else 1)
            jit = [abs(p - nominal) for p in self.period._recent]
            jit.sort()
            data["jitter_us"] = {
                "p50": jit[len(jit) // 2] * us,
                "p99": jit[int(0.99 * (len(jit) - 1))] * us,
                "max": jit[-1] * us,
            }
        Path(self.timing_path).write_text(json.dumps(data, indent=2), encoding="utf-8")


def main(args: list[str] | None = None) -> int:
    return run_node(SimClockNode, args, interrupted_rc=130)


if __name__ == "__main__":
    raise SystemExit(main())
