"""Helper process for the DDS tests: ``publish`` every airspring_msgs type with known values,
or ``receive`` them (and optionally drive /clock) and print what arrived as JSON lines."""

from __future__ import annotations

import json
import sys
import time

import rclpy
from airspring_msgs import msg as am
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

TYPES = {
    "road/preview": am.RoadPreview,
    "quarter_car/state": am.QuarterCarState,
    "actuator/command": am.ActuatorCommand,
    "actuator/state": am.ActuatorState,
    "rig/command": am.RigCommand,
    "rig/feedback": am.RigFeedback,
}


def fields_of(msg: object) -> dict[str, object]:
    out: dict[str, object] = {}
    for name in msg.get_fields_and_field_types():  # type: ignore[attr-defined]
        v = getattr(msg, name)
        if name == "header":
            v = {"sec": v.stamp.sec, "nanosec": v.stamp.nanosec, "frame_id": v.frame_id}
        elif hasattr(v, "tolist"):
            v = v.tolist()
        elif isinstance(v, (list, tuple)):
            v = list(v)
        out[name] = v
    return out


def known(topic: str, i: int) -> object:
    """A message whose every field has a distinct, exactly representable value."""
    m = TYPES[topic]()
    m.header.stamp.sec = 1000 + i
    m.header.stamp.nanosec = 123_456_789
    m.header.frame_id = f"frame-{topic}"
    for j, (name, typ) in enumerate(m.get_fields_and_field_types().items()):
        if name == "header":
            continue
        if typ == "double":
            setattr(m, name, (j + 1) * 0.125 + i)
        elif typ == "uint64":
            setattr(m, name, 2**40 + j + i)
        elif typ == "boolean":
            setattr(m, name, True)
        elif typ in ("uint8", "uint16"):
            setattr(m, name, j + 1)
        elif typ == "sequence<double>":
            setattr(m, name, [0.5 * j, -1.25, 3.0])
    return m


def main() -> None:
    role = sys.argv[1]
    rclpy.init()
    node = Node(f"roundtrip_{role}")
    if role == "publish":
        pubs = {t: node.create_publisher(ty, t, QOS) for t, ty in TYPES.items()}
        end = time.monotonic() + float(sys.argv[2])
        i = 0
        while time.monotonic() < end:
            for t, p in pubs.items():
                p.publish(known(t, i))
            i += 1
            rclpy.spin_once(node, timeout_sec=0.05)
    else:
        # TOPIC or TOPIC:N, N the messages to wait for (default: 3, or the /clock ticks driven)
        n_clock = int(sys.argv[3]) if len(sys.argv) > 3 else 0
        want = {
            spec.partition(":")[0]: int(spec.partition(":")[2] or max(3, n_clock))
            for spec in sys.argv[2].split(",")
        }
        topics = list(want)
        got: dict[str, list[dict[str, object]]] = {t: [] for t in topics}
        for t in topics:
            node.create_subscription(TYPES[t], t, lambda m, t=t: got[t].append(fields_of(m)), QOS)
        clock = node.create_publisher(Clock, "/clock", QOS)
        end = time.monotonic() + 30.0
        k = 0
        while time.monotonic() < end and not all(len(got[t]) >= want[t] for t in topics):
            if n_clock and k < n_clock and clock.get_subscription_count() >= 2:
                c = Clock()
                c.clock.nanosec = k * 1_000_000
                clock.publish(c)
                k += 1
            rclpy.spin_once(node, timeout_sec=0.02)
        for t, v in got.items():
            print(json.dumps({"topic": t, "messages": v}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
