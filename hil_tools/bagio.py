"""Reading the graph's bags into numpy arrays, without a ROS runtime (rosbags library).

:func:`read_topics` opens a rosbag2 folder (``metadata.yaml`` + MCAP). A bag whose recorder was
killed has no ``metadata.yaml`` and ends in the middle of a chunk; it is then read straight
from the MCAP records up to the last complete one (:func:`read_mcap_stream`) and reported as
``truncated``, never silently as complete.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quarter_car_sim.cdr import LOOP_TOPICS, LoopCodec, airspring_types


def typestore() -> Any:
    """A Jazzy typestore with the airspring_msgs definitions registered from the .msg files."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(airspring_types())
    return ts


@dataclass
class BagData:
    path: Path
    truncated: bool
    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    msgtypes: dict[str, str] = field(default_factory=dict)


#: ROS .msg base types that rosidl (and so :class:`~quarter_car_sim.cdr.LoopCodec`) spells
#: otherwise; the other base types have the same name in both
_ROSIDL_NAMES = {"float64": "double", "float32": "float", "bool": "boolean", "byte": "octet"}


def _rosidl_type(node: tuple[Any, Any]) -> str:
    """A rosbags field type (parsed .msg text) as ``get_fields_and_field_types`` spells it."""
    from rosbags.interfaces import Nodetype

    kind, arg = node
    if kind == Nodetype.BASE and not arg[1]:
        return _ROSIDL_NAMES.get(arg[0], str(arg[0]))
    if kind == Nodetype.NAME:
        return str(arg).replace("/msg/", "/")
    if kind == Nodetype.SEQUENCE and not arg[1]:
        return f"sequence<{_rosidl_type(arg[0])}>"
    return f"{kind.name.lower()} {arg}"  # arrays, bounded types: LoopCodec rejects them


@functools.cache
def loop_codecs() -> dict[str, LoopCodec]:
    """topic -> :class:`~quarter_car_sim.cdr.LoopCodec` of every loop topic, from the installed
    .msg files (no rclpy: the codec is given a stand-in for the message class)."""
    defs = airspring_types()
    codecs = {}
    for topic, msgtype in LOOP_TOPICS:
        fields = {name: _rosidl_type(node) for name, node in defs[msgtype][1]}
        stand_in = type(
            msgtype.rsplit("/", 1)[-1],
            (),
            {"get_fields_and_field_types": staticmethod(lambda f=fields: dict(f))},
        )
        codecs[topic] = LoopCodec(stand_in)
    return codecs


def _mcap_file(path: Path) -> Path:
    if path.is_file() and path.suffix == ".mcap":
        return path
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in {path}")
    return files[0]


def read_mcap_stream(path: Path) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, msgtype, log_time_ns, data)`` of every complete message of an MCAP file, in
    file order, tolerating a file cut off anywhere (a killed recorder)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    with open(path, "rb") as fh:
        reader = StreamReader(fh, skip_magic=False, emit_chunks=False)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""))
                elif isinstance(rec, Message):
                    topic, msgtype = channels[rec.channel_id]
                    yield topic, msgtype, rec.log_time, rec.data
        except (McapError, EOFError, struct.error, ValueError):
            return


def read_topics(path: str | Path) -> BagData:
    """All loop topics as column arrays keyed by field name (the tick and the scalar fields of
    the .msg file), plus events and diagnostics."""
    path = Path(path)
    if (path / "bag").is_dir():
        path = path / "bag"
    ts = typestore()
    truncated = not (path / "metadata.yaml").is_file() if path.is_dir() else False
    codecs = {msgtype: loop_codecs()[topic] for topic, msgtype in LOOP_TOPICS}
    rows: dict[str, list[tuple[Any, ...]]] = {}
    data = BagData(path=path, truncated=truncated)

    def handle(topic: str, msgtype: str, raw: bytes) -> None:
        data.counts[topic] = data.counts.get(topic, 0) + 1
        data.msgtypes[topic] = msgtype
        codec = codecs.get(msgtype)
        if codec is not None:
            rows.setdefault(topic, []).append(codec.decode(raw)[: 1 + len(codec.scalars)])
        elif msgtype == "diagnostic_msgs/msg/DiagnosticStatus":
            data.events.append(_event(ts.deserialize_cdr(raw, msgtype)))
        elif msgtype == "diagnostic_msgs/msg/DiagnosticArray":
            msg = ts.deserialize_cdr(raw, msgtype)
            for st in msg.status:
                data.diagnostics.append({"name": st.name, **{kv.key: kv.value for kv in st.values}})

    if truncated:
        for topic, msgtype, _t, raw in read_mcap_stream(_mcap_file(path)):
            handle(topic.lstrip("/"), msgtype, raw)
    else:
        from rosbags.rosbag2 import Reader

        with Reader(path) as reader:
            for conn, _t, raw in reader.messages():
                handle(conn.topic.lstrip("/"), conn.msgtype, raw)
    for topic, r in rows.items():
        fields = ("tick", *codecs[data.msgtypes[topic]].scalars)
        cols = list(zip(*r, strict=True))
        data.topics[topic] = {f: np.asarray(c) for f, c in zip(fields, cols, strict=True)}
    return data


def _event(msg: Any) -> dict[str, Any]:
    """A ``diagnostic_msgs/DiagnosticStatus`` event as a dict (its key values included)."""
    return {
        "level": int.from_bytes(bytes(msg.level), "little")
        if isinstance(msg.level, (bytes, bytearray))
        else int(msg.level),
        "name": msg.name,
        "message": msg.message,
        "key": msg.hardware_id,
        **{kv.key: kv.value for kv in msg.values},
    }


def tick_report(data: BagData, expected_ticks: int | None = None) -> dict[str, Any]:
    """Per loop topic: samples, first/last tick, missing and duplicated ticks."""
    out: dict[str, Any] = {}
    for topic, cols in data.topics.items():
        ticks = cols["tick"].astype(np.int64)
        if ticks.size == 0:
            continue
        last = int(ticks.max()) if expected_ticks is None else expected_ticks
        uniq = np.unique(ticks)
        expected = np.arange(0, last + 1)
        missing = np.setdiff1d(expected, uniq)
        out[topic] = {
            "samples": int(ticks.size),
            "first": int(ticks.min()),
            "last": int(ticks.max()),
            "missing": int(missing.size),
            "duplicates": int(ticks.size - uniq.size),
        }
    return out
