"""Reading the graph's bags into numpy arrays, without a ROS runtime (rosbags library).

:func:`read_topics` opens a rosbag2 folder (``metadata.yaml`` + MCAP) with the rosbags reader.
A bag that reader cannot read (a killed recorder's, one cut short, one with damaged chunks)
is read record by record as far as it can be (:mod:`hil_tools.bags.bagscan`) and reported as
``truncated`` or ``damaged``, with where reading stopped (:attr:`BagData.note`), never
silently as complete; a bag of which nothing can be read raises
:class:`~hil_tools.bags.bagscan.BagError`.
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil_runtime.cdr import (
    LOOP_TOPICS,
    LoopCodec,
    airspring_types,
    jazzy_typestore,
    tick_offset,
)
from hil_tools.bags.bagscan import BagError, BagReport, bag_files, scan_bag


@dataclass
class BagData:
    path: Path
    #: read only in part: the recorder was killed, or the file is cut short
    truncated: bool
    #: chunks that failed a check were skipped
    damaged: bool = False
    #: how the reading went, in one line ("" when the rosbags reader read it all)
    note: str = ""
    #: the newest loop tick read (-1: none), the byte offset where reading stopped (None: the
    #: whole file was read)
    last_tick: int = -1
    stopped_at_byte: int | None = None
    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    msgtypes: dict[str, str] = field(default_factory=dict)


#: ROS .msg base types that rosidl (and so :class:`~hil_runtime.cdr.LoopCodec`) spells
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
    """topic -> :class:`~hil_runtime.cdr.LoopCodec` of every loop topic, from the installed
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


def _gather(arr: np.ndarray, pos: np.ndarray, code: str, order: str) -> np.ndarray:
    """The values of struct ``code`` at byte offsets ``pos`` of ``arr`` (uint8)."""
    size = struct.calcsize(code)
    return arr[pos[:, None] + np.arange(size)].view(order + code).ravel()


def decode_columns(
    raw: memoryview, starts: np.ndarray, ends: np.ndarray, codec: Any, names: tuple[str, ...]
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Ticks and fields ``names`` of the messages at ``starts`` .. ``ends`` of ``raw``: all at
    once where they share one layout (byte order and frame_id length: always, for the graph's
    messages), else one by one."""
    arr = np.frombuffer(raw, np.uint8)
    first = bytes(raw[int(starts[0]) : int(ends[0])])
    order, off = tick_offset(first)
    need = off + max(
        (codec.layout[n][0] + struct.calcsize(codec.layout[n][1]) for n in names), default=8
    )
    uniform = (
        bool(np.all(ends - starts >= need))
        and bool(np.all(arr[starts + 1] == first[1]))
        and bool(
            np.all(
                _gather(arr, starts + 12, "I", order)
                == int.from_bytes(first[12:16], "little" if order == "<" else "big")
            )
        )
    )
    if uniform:
        base = starts + off
        ticks = _gather(arr, base, "Q", order).astype(np.int64)
        return ticks, {
            n: _gather(arr, base + codec.layout[n][0], codec.layout[n][1], order) for n in names
        }
    rows = [codec.decode(bytes(raw[int(a) : int(b)])) for a, b in zip(starts, ends, strict=True)]
    return (
        np.asarray([r.tick for r in rows], np.int64),
        {n: np.asarray([getattr(r, n) for r in rows]) for n in names},
    )


#: the column dtype of each struct code: what ``np.asarray`` makes of the values ``decode`` returns
_COLUMN_DTYPE = {"d": np.float64, "f": np.float64, "?": np.bool_}


def decode_messages(raws: list[bytes], codec: LoopCodec) -> dict[str, np.ndarray]:
    """The tick and every scalar field of serialized loop messages ``raws`` of one type, as
    columns: joined and decoded at once (:func:`decode_columns`), with the column types a
    message-by-message ``decode`` gives (float64, int64, bool)."""
    lens = np.fromiter(map(len, raws), np.int64, len(raws))
    ends = np.cumsum(lens)
    ticks, vals = decode_columns(
        memoryview(b"".join(raws)), ends - lens, ends, codec, tuple(codec.scalars)
    )
    out = {"tick": ticks}
    for name in codec.scalars:
        out[name] = np.asarray(vals[name], _COLUMN_DTYPE.get(codec.layout[name][1], np.int64))
    return out


def mcap_file(path: Path) -> Path:
    """The bag's (first) MCAP file."""
    return bag_files(path)[0][0]


def read_topics(path: str | Path) -> BagData:
    """All loop topics as column arrays keyed by field name (the tick and the scalar fields of
    the .msg file), plus events and diagnostics."""
    path = Path(path)
    if (path / "bag").is_dir():
        path = path / "bag"
    if path.is_dir() and (path / "metadata.yaml").is_file():
        try:
            return _read(path, None)
        except Exception as exc:  # the rosbags reader's many ways to fail on a damaged file
            why = f"{type(exc).__name__}: {exc}".splitlines()[0]
            return _read(path, f"the rosbags reader failed ({why})")
    return _read(path, "no metadata.yaml (the recorder did not close the bag)")


def _read(path: Path, fallback: str | None) -> BagData:
    """The bag with the rosbags reader (``fallback`` None), or scanned record by record
    (``fallback``: why)."""
    ts = jazzy_typestore()
    codecs = {msgtype: loop_codecs()[topic] for topic, msgtype in LOOP_TOPICS}
    raws: dict[str, list[bytes]] = {}  # the loop topics' messages, decoded at the end
    data = BagData(path=path, truncated=False)

    def handle(topic: str, msgtype: str, raw: bytes) -> None:
        data.counts[topic] = data.counts.get(topic, 0) + 1
        data.msgtypes[topic] = msgtype
        if msgtype in codecs:
            raws.setdefault(topic, []).append(raw)
        elif msgtype == "diagnostic_msgs/msg/DiagnosticStatus":
            data.events.append(_event(ts.deserialize_cdr(raw, msgtype)))
        elif msgtype == "diagnostic_msgs/msg/DiagnosticArray":
            msg = ts.deserialize_cdr(raw, msgtype)
            for st in msg.status:
                data.diagnostics.append({"name": st.name, **{kv.key: kv.value for kv in st.values}})

    if fallback is None:
        from rosbags.rosbag2 import Reader

        with Reader(path) as reader:
            for conn, _t, raw in reader.messages():
                handle(conn.topic.lstrip("/"), conn.msgtype, raw)
    else:
        rep = BagReport(path)
        for topic, msgtype, _t, raw in scan_bag(path, rep):
            handle(topic.lstrip("/"), msgtype, raw)
        if not rep.messages:
            raise BagError(f"{rep.path}: no message could be read ({fallback}; {rep.summary()})")
        data.truncated = rep.ended != "footer"
        data.damaged = bool(rep.damaged)
        data.stopped_at_byte = None if rep.ended == "footer" else rep.read_to
        data.note = f"{fallback}; read record by record: {rep.summary()}"
    for topic, r in raws.items():
        data.topics[topic] = decode_messages(r, codecs[data.msgtypes[topic]])
        data.last_tick = max(data.last_tick, int(data.topics[topic]["tick"].max()))
    if data.note and data.last_tick >= 0:
        data.note += f"; newest loop sample read: tick {data.last_tick}"
    return data


def _event(msg: Any) -> dict[str, Any]:
    """A ``diagnostic_msgs/DiagnosticStatus`` event as a dict (its key values included)."""
    # the status's own fields win over a key value of the same name (a parameter event once
    # carried the parameter's name as "name", which hid the node's: issue 24)
    return {
        **{kv.key: kv.value for kv in msg.values},
        "level": int.from_bytes(bytes(msg.level), "little")
        if isinstance(msg.level, (bytes, bytearray))
        else int(msg.level),
        "name": msg.name,
        "message": msg.message,
        "key": msg.hardware_id,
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
