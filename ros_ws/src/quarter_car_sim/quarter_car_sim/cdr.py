"""The graph's loop topics and their serialized form, without rclpy.

Shared by the recorder (sim_clock) and the bag tools: which topics the loop has, the
airspring_msgs definitions for a rosbags typestore, and where the tick and the fields sit in a
CDR-serialized loop message (all start ``std_msgs/Header header; uint64 tick``).
"""
from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

#: (topic, type) of every loop topic, in the order of the loop.
LOOP_TOPICS: tuple[tuple[str, str], ...] = (
    ("road/preview", "airspring_msgs/msg/RoadPreview"),
    ("quarter_car/state", "airspring_msgs/msg/QuarterCarState"),
    ("actuator/command", "airspring_msgs/msg/ActuatorCommand"),
    ("actuator/state", "airspring_msgs/msg/ActuatorState"),
    ("rig/command", "airspring_msgs/msg/RigCommand"),
    ("rig/feedback", "airspring_msgs/msg/RigFeedback"),
)


def tick_offset(buf: bytes | memoryview) -> tuple[str, int]:
    """``(byte order, offset of the uint64 tick)`` in a serialized loop message.

    Layout after the 4-byte encapsulation header: stamp (int32 sec, uint32 nanosec), frame_id
    (uint32 length including the NUL, then the bytes), padding to 8-byte alignment (relative
    to the payload start, XCDR1), then the uint64 tick.
    """
    if len(buf) < 24:
        raise ValueError(f"serialized message too short ({len(buf)} bytes) for a header and tick")
    order = "<" if buf[1] == 1 else ">"
    (n,) = struct.unpack_from(order + "I", buf, 12)
    return order, 4 + (((8 + 4 + n) + 7) & ~7)


def header_tick(buf: bytes | memoryview) -> int:
    """``tick`` of a CDR-serialized loop message, without deserializing it."""
    order, off = tick_offset(buf)
    (tick,) = struct.unpack_from(order + "Q", buf, off)
    return int(tick)


def msg_dir() -> Path:
    """The airspring_msgs .msg files: the installed share/ directory."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("airspring_msgs")) / "msg"


def airspring_types() -> dict[str, Any]:
    """The airspring_msgs definitions for a rosbags typestore, from the installed .msg files."""
    from rosbags.typesys import get_types_from_msg

    types: dict[str, Any] = {}
    for f in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(encoding="utf-8"),
                                        f"airspring_msgs/msg/{f.stem}"))
    return types
