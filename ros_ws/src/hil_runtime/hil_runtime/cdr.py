"""The graph's loop topics and their serialized form, without rclpy.

Shared by the recorder (sim_clock) and the bag tools: which topics the loop has, the
airspring_msgs definitions for a rosbags typestore, and where the tick and the fields sit in a
CDR-serialized loop message (all start ``std_msgs/Header header; uint64 tick``).
"""

from __future__ import annotations

import functools
import importlib
import operator
import struct
from pathlib import Path
from typing import Any

from .wiring import LOOP

#: encapsulation header of CDR little endian (XCDR1), options 0
_CDR_LE = b"\x00\x01\x00\x00"

#: (topic, type) of every loop topic, in the order of the loop (from the wiring).
LOOP_TOPICS: tuple[tuple[str, str], ...] = tuple((lk.topic, lk.msg_type) for lk in LOOP)


def message_class(msg_type: str) -> Any:
    """The generated Python class of ``pkg/msg/Name`` (imported on first use)."""
    pkg, _, cls = msg_type.split("/")
    module = importlib.import_module(f"{pkg}.msg")
    return getattr(module, cls)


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


#: the head of a loop message with an empty frame_id (as every node writes it): the byte order
#: byte, frame_id's length, the tick
_OWN_TICK = struct.Struct("<xB10xI4xQ")


def header_tick(buf: bytes | memoryview) -> int:
    """``tick`` of a CDR-serialized loop message, without deserializing it."""
    if len(buf) >= 28:
        little, n, tick = _OWN_TICK.unpack_from(buf)
        if little == 1 and n == 1:  # the common case, in one unpack
            return int(tick)
    order, off = tick_offset(buf)
    (tick,) = struct.unpack_from(order + "Q", buf, off)
    return int(tick)


def msg_dir() -> Path:
    """The airspring_msgs .msg files: the installed share/ directory."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("airspring_msgs")) / "msg"


def airspring_types() -> dict[str, Any]:
    """The airspring_msgs definitions for a rosbags typestore, from the installed .msg files
    (parsed once per process: 40-60 ms each time, and every bag reader and writer asks)."""
    return dict(_airspring_types(msg_dir()))


@functools.cache
def jazzy_typestore() -> Any:
    """A rosbags Jazzy typestore with the airspring_msgs definitions registered, built once per
    process (9 ms each time; the damage fuzz writes and reads a bag 250 times) and shared by
    the bag writers and readers, which only look types up in it."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(airspring_types())
    return ts


@functools.cache
def _airspring_types(folder: Path) -> dict[str, Any]:
    from rosbags.typesys import get_types_from_msg

    types: dict[str, Any] = {}
    for f in sorted(folder.glob("*.msg")):
        types.update(
            get_types_from_msg(f.read_text(encoding="utf-8"), f"airspring_msgs/msg/{f.stem}")
        )
    return types


#: rosgraph_msgs/Clock after the encapsulation: builtin_interfaces/Time (int32 sec, uint32 ns)
_CLOCK = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}


def encode_clock(stamp_ns: int) -> bytes:
    """A serialized ``rosgraph_msgs/Clock`` (little endian) for ``stamp_ns`` of sim time."""
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return _CDR_LE + _CLOCK["<"].pack(sec, nsec)


def clock_stamp_ns(buf: bytes) -> int:
    """The time of a serialized ``rosgraph_msgs/Clock`` [ns], without deserializing it."""
    if len(buf) < 12:
        raise ValueError(f"serialized Clock too short ({len(buf)} bytes)")
    sec, nsec = _CLOCK["<" if buf[1] == 1 else ">"].unpack_from(buf, 4)
    return int(sec) * 1_000_000_000 + int(nsec)


#: rosidl field types of the loop messages -> (struct code, size = CDR alignment)
_PRIMITIVES: dict[str, tuple[str, int]] = {
    "double": ("d", 8),
    "float": ("f", 4),
    "uint64": ("Q", 8),
    "int64": ("q", 8),
    "uint32": ("I", 4),
    "int32": ("i", 4),
    "uint16": ("H", 2),
    "int16": ("h", 2),
    "uint8": ("B", 1),
    "octet": ("B", 1),
    "int8": ("b", 1),
    "boolean": ("?", 1),
}
#: encapsulation (CDR little endian), stamp sec / nanosec, frame_id "" (length 1, the NUL),
#: padding to the 8-aligned tick: 20 bytes in all, the tick at payload offset 16
_HEAD = struct.Struct("<4siIIB3x")


class LoopCodec:
    """CDR encoding and decoding of one loop message type without rclpy's message objects.

    Taking a message as a Python object costs several times as much as taking it as bytes and
    decoding it here (``python bench/codec_bench.py``, bench/RESULTS.md), and the loop takes and
    publishes about 20 messages per sample. The layout (XCDR1, what rmw_fastrtps writes
    and reads) is derived from the message class's field list, so it follows the .msg files; the
    tests check both directions against rclpy's own (de)serialization for every loop type. The
    bytes equal ``serialize_message``'s except that padding is zero here (Fast CDR leaves
    whatever was in its buffer).

    Supported: ``std_msgs/Header header`` and ``uint64 tick`` first, then primitive fields, then
    ``float64[]`` sequences (as in all airspring_msgs loop types). ``decode`` returns a named
    tuple with the fields after the header (tick first); the header stamp is not decoded (every
    loop message's stamp is its tick times the sample time).
    """

    def __init__(self, msg_type: Any) -> None:
        from collections import namedtuple

        fields = list(msg_type.get_fields_and_field_types().items())
        if [f for f, _ in fields[:2]] != ["header", "tick"] or fields[1][1] != "uint64":
            raise ValueError(f"{msg_type.__name__}: a loop message starts with header and tick")
        fmt, pos = "Q", 8
        #: each scalar's (offset from the tick, struct code): for vectorized decoding
        self.layout: dict[str, tuple[int, str]] = {}
        self.scalars: list[str] = []
        self.sequences: list[str] = []
        for name, typ in fields[2:]:
            if typ.startswith("sequence<"):
                if typ != "sequence<double>":
                    raise ValueError(f"{msg_type.__name__}.{name}: {typ} is not supported")
                self.sequences.append(name)
                continue
            if self.sequences:
                raise ValueError(f"{msg_type.__name__}.{name}: scalar after a sequence")
            if typ not in _PRIMITIVES:
                raise ValueError(f"{msg_type.__name__}.{name}: {typ} is not supported")
            code, size = _PRIMITIVES[typ]
            pad = (-pos) % size
            fmt += "x" * pad + code
            self.layout[name] = (pos + pad, code)
            pos += pad + size
            self.scalars.append(name)
        self.name = msg_type.__name__
        self._fixed = {"<": struct.Struct("<" + fmt), ">": struct.Struct(">" + fmt)}
        #: the whole fixed part of a message as this codec writes it (little endian, empty
        #: frame_id): the encapsulation, the stamp, frame_id (length 1, the NUL), the
        #: padding, the tick and the scalars, in one pack / unpack
        self._own = struct.Struct(_HEAD.format + fmt)
        self._own_in = struct.Struct("<xB10xI4x" + fmt)
        self._get = operator.itemgetter(*self.scalars) if self.scalars else None
        self._fixed_len = pos
        names = ["tick", *self.scalars, *self.sequences]
        # a named tuple built at run time from the message's fields (mypy cannot type it)
        self.tuple_type: Any = namedtuple(self.name + "Fields", names)  # type: ignore[misc]

    def decode(self, buf: bytes) -> Any:
        if not self.sequences and len(buf) >= self._own_in.size:
            # the common case, a message as encode writes it, in one unpack
            vals = self._own_in.unpack_from(buf)
            if vals[0] == 1 and vals[1] == 1:
                return self.tuple_type._make(vals[2:])
        order, off = tick_offset(buf)
        vals = self._fixed[order].unpack_from(buf, off)
        if self.sequences:
            pos = self._fixed_len  # relative to the tick, which is 8-aligned
            seqs = []
            for _ in self.sequences:
                pos += (-pos) % 4
                (n,) = struct.unpack_from(order + "I", buf, off + pos)
                pos += 4
                if n:
                    pos += (-pos) % 8
                    seqs.append(struct.unpack_from(f"{order}{n}d", buf, off + pos))
                    pos += 8 * n
                else:
                    seqs.append(())
            vals = (*vals, *seqs)
        return self.tuple_type._make(vals)

    def view(self, tick: int, fields: dict[str, Any]) -> Any:
        """What :meth:`decode` returns for the bytes :meth:`encode_fields` makes of
        ``fields``, without the bytes: the named tuple of the tick, the scalars and the
        sequences (as tuples). A reader in the publisher's process gets this (the doubles are
        the same numbers, the integers and booleans the same values: tests/test_stream.py)."""
        get = self._get
        got = get(fields) if get is not None else ()
        vals = (got,) if len(self.scalars) == 1 else got
        if self.sequences:
            vals = (*vals, *(tuple(fields.get(n, ())) for n in self.sequences))
        return self.tuple_type._make((tick, *vals))

    def encode(self, tick: int, stamp_ns: int, **fields: Any) -> bytes:
        """The serialized message (little endian, empty frame_id); every scalar field must be
        given, sequences default to empty."""
        return self.encode_fields(tick, stamp_ns, fields)

    def encode_fields(self, tick: int, stamp_ns: int, fields: dict[str, Any]) -> bytes:
        """:meth:`encode` with the fields as a mapping (not changed)."""
        get = self._get
        try:
            got = get(fields) if get is not None else ()
        except KeyError as exc:
            raise ValueError(f"{self.name}: field {exc.args[0]} not given") from None
        vals = (got,) if len(self.scalars) == 1 else got
        if len(fields) > len(self.scalars):
            extra = set(fields) - set(self.scalars) - set(self.sequences)
            if extra:
                raise ValueError(f"{self.name}: unknown field(s) {sorted(extra)}")
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        out = self._own.pack(_CDR_LE, sec, nsec, 1, 0, tick, *vals)
        if not self.sequences:
            return out
        seqs = [fields.get(n, ()) for n in self.sequences]
        parts = [out]
        pos = self._fixed_len
        for s in seqs:
            n = len(s)
            pad = (-pos) % 4
            parts.append(b"\x00" * pad + struct.pack("<I", n))
            pos += pad + 4
            if n:
                pad = (-pos) % 8
                parts.append(b"\x00" * pad + struct.pack(f"<{n}d", *s))
                pos += pad + 8 * n
        return b"".join(parts)
