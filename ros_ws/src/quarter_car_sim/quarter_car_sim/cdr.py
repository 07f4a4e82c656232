"""Reading the tick of a serialized airspring message without deserializing it (pure)."""
from __future__ import annotations

import struct


def header_tick(buf: bytes | memoryview) -> int:
    """``tick`` of a CDR-serialized message that starts ``std_msgs/Header header; uint64 tick``.

    Layout after the 4-byte encapsulation header: stamp (int32 sec, uint32 nanosec), frame_id
    (uint32 length including the NUL, then the bytes), padding to 8-byte alignment (relative
    to the payload start, XCDR1), then the uint64 tick.
    """
    if len(buf) < 24:
        raise ValueError(f"serialized message too short ({len(buf)} bytes) for a header and tick")
    little = buf[1] == 1
    order = "<" if little else ">"
    (n,) = struct.unpack_from(order + "I", buf, 12)
    off = 8 + 4 + n
    off = (off + 7) & ~7
    (tick,) = struct.unpack_from(order + "Q", buf, 4 + off)
    return int(tick)
