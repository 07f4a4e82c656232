"""Reading an MCAP file record by record, as far as it can be read: a killed recorder's file,
a file cut short, a file with damaged chunks.

The index at the end of an MCAP file (its summary) is not needed: the scan walks the data
section from the magic on. Each top-level record is framed by its opcode and length; each
chunk is decompressed (zstd, lz4 or none), its size and CRC-32 checked (where the writer set
one: our recorder does, rosbags leaves 0) and its records parsed before any of its messages is
given out, so a damaged chunk is skipped whole, never half-read:

* a chunk that fails a check is **damaged**: skipped, its offset and the reason kept, and the
  scan goes on with the next record (the framing is intact);
* a record that runs past the end of the file, or a frame that makes no sense, ends the scan:
  the file is **cut** there (or unreadable from there on);
* the footer ends the scan cleanly.

:class:`ScanReport` says which, with the byte offset. Used by :mod:`hil_tools.bags.bagio` (and so
every analysis) whenever the rosbags reader cannot read a bag, and by ``scripts/reindex_bag``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

MAGIC = b"\x89MCAP0\r\n"
_HEADER = struct.Struct("<BQ")
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
#: opcodes of the MCAP format (0x01 .. 0x10); anything else means the framing is lost
_KNOWN_OPS = frozenset(range(0x01, 0x11))


class BagError(RuntimeError):
    """Nothing of a bag could be read (the message says why, in one line)."""


@dataclass
class ScanReport:
    """What a scan of an MCAP file found.

    Attributes
    ----------
    path : Path
        The file.
    size : int
        Its size in bytes.
    read_to : int
        Offset just after the last top-level record that was read.
    ended : str
        "footer" (the file is complete), "cut" (a record runs past the end of the file, or
        the file ends without a footer) or "unreadable" (a frame that makes no sense).
    why : str
        One line on how the scan ended ("" at the footer).
    damaged : list of (offset, reason)
        The chunks skipped because they failed a check.
    messages : int
        Messages given out.
    """

    path: Path
    size: int = 0
    read_to: int = 0
    ended: str = ""
    why: str = ""
    damaged: list[tuple[int, str]] = field(default_factory=list)
    messages: int = 0

    @property
    def complete(self) -> bool:
        """Read to the footer, nothing skipped."""
        return self.ended == "footer" and not self.damaged

    def summary(self) -> str:
        """One line for a report."""
        parts = []
        if self.ended != "footer":
            parts.append(f"{self.ended} at byte {self.read_to} of {self.size}: {self.why}")
        if self.damaged:
            first = self.damaged[0]
            parts.append(
                f"{len(self.damaged)} damaged chunk(s) skipped (first at byte {first[0]}: "
                f"{first[1]})"
            )
        return "; ".join(parts) or "complete"


class _DamagedError(Exception):
    pass


def _string(b: memoryview, at: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", b, at)
    end = at + 4 + n
    if end > len(b):
        raise _DamagedError("a string runs past its record")
    return bytes(b[at + 4 : end]).decode("utf-8"), end


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    try:
        if compression == "zstd":
            import zstandard

            return bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=size))
        if compression == "lz4":
            import lz4.frame  # type: ignore[import-untyped]

            return bytes(lz4.frame.decompress(data))
    except Exception as exc:  # the libraries' own error types: any of them means damaged
        raise _DamagedError(f"{compression} decompression failed ({exc})") from exc
    raise _DamagedError(f"unknown chunk compression {compression!r}")


_MSG_HEAD = struct.Struct("<BQHIQ")  # opcode, length, channel, sequence, log time


@dataclass
class Block:
    """The message records of one sound chunk (or one message record outside a chunk): the
    record bytes, and per message its channel, log time and where its data lies in ``raw``.
    ``channels`` maps a channel id to (topic, msgtype) as of this block."""

    raw: memoryview
    channels: dict[int, tuple[str, str]]
    cids: list[int]
    logs: list[int]
    starts: list[int]
    ends: list[int]

    def messages(self) -> Iterator[tuple[str, str, int, bytes]]:
        ch, raw = self.channels, self.raw
        for cid, log, a, b in zip(self.cids, self.logs, self.starts, self.ends, strict=True):
            topic, msgtype = ch[cid]
            yield topic, msgtype, log, bytes(raw[a:b])


class _State:
    def __init__(self) -> None:
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, str]] = {}

    def schema(self, b: memoryview) -> None:
        (sid,) = struct.unpack_from("<H", b, 0)
        name, _ = _string(b, 2)
        self.schemas[sid] = name

    def channel(self, b: memoryview) -> None:
        cid, sid = struct.unpack_from("<HH", b, 0)
        topic, _ = _string(b, 4)
        self.channels[cid] = (topic, self.schemas.get(sid, ""))

    def block(self, raw: memoryview) -> Block:
        """The records of ``raw`` (schemas and channels kept on the way), checked whole."""
        blk = Block(raw, self.channels, [], [], [], [])
        cids, logs, starts, ends = blk.cids, blk.logs, blk.starts, blk.ends
        channels, size, at = self.channels, len(raw), 0
        head, unpack = _MSG_HEAD.size, _MSG_HEAD.unpack_from
        while at < size:
            if at + head <= size:
                op, n, cid, _seq, log = unpack(raw, at)
            elif at + 9 <= size:
                (op, n), cid, log = _HEADER.unpack_from(raw, at), -1, 0
            else:
                raise _DamagedError("a record header cut by the end of its chunk")
            end = at + 9 + n
            if op not in _KNOWN_OPS or end > size:
                raise _DamagedError(
                    f"a record (opcode {op}, {n} bytes) that does not fit its chunk"
                )
            if op == _OP_MESSAGE:
                if n < 22:
                    raise _DamagedError("a message record shorter than its header")
                if cid not in channels:
                    raise _DamagedError(
                        f"a message on channel {cid}, which no channel record defined"
                    )
                cids.append(cid)
                logs.append(log)
                starts.append(at + 31)
                ends.append(end)
            elif op == _OP_SCHEMA:
                self.schema(raw[at + 9 : end])
            elif op == _OP_CHANNEL:
                self.channel(raw[at + 9 : end])
                blk.channels = channels = dict(self.channels)
            at = end
        return blk


def _chunk(state: _State, body: memoryview) -> Block:
    _start, _end, size, crc = struct.unpack_from("<QQQI", body, 0)
    compression, at = _string(body, 28)
    (n,) = struct.unpack_from("<Q", body, at)
    data = bytes(body[at + 8 : at + 8 + n])
    if len(data) != n:
        raise _DamagedError("its records run past the chunk")
    raw = _decompress(compression, data, size)
    if len(raw) != size:
        raise _DamagedError(f"{len(raw)} bytes uncompressed, the chunk says {size}")
    if crc and zlib.crc32(raw) != crc:
        raise _DamagedError("CRC-32 mismatch")
    # the chunk's schemas and channels count only if the whole chunk is sound
    trial = _State()
    trial.schemas, trial.channels = dict(state.schemas), dict(state.channels)
    blk = trial.block(memoryview(raw))
    state.schemas, state.channels = trial.schemas, trial.channels
    return blk


def scan(
    path: str | Path, report: ScanReport | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, msgtype, log_time_ns, data)`` of every message that can be read, in file
    order; what was found goes into ``report``."""
    for blk in scan_blocks(path, report):
        yield from blk.messages()


def scan_blocks(path: str | Path, report: ScanReport | None = None) -> Iterator[Block]:
    """The sound chunks of the file as :class:`Block`, in file order (the fast way to its
    messages: no Python object per message); what was found goes into ``report``."""
    path = Path(path)
    rep = report if report is not None else ScanReport(path)
    rep.path = path
    with open(path, "rb") as fh:
        rep.size = fh.seek(0, 2)
        fh.seek(0)
        if fh.read(len(MAGIC)) != MAGIC:
            rep.ended, rep.why = "unreadable", "no MCAP magic at the start of the file"
            return
        rep.read_to = len(MAGIC)
        yield from _walk(fh, rep, _State())


def _top_level(state: _State, op: int, head: bytes, body: memoryview) -> Block | None:
    """One top-level record: a chunk or a message as a :class:`Block`, else None."""
    if op == _OP_CHUNK:
        return _chunk(state, body)
    if op == _OP_MESSAGE:
        return state.block(memoryview(head + bytes(body)))
    if op == _OP_SCHEMA:
        state.schema(body)
    elif op == _OP_CHANNEL:
        state.channel(body)
    return None


def _walk(fh: BinaryIO, rep: ScanReport, state: _State) -> Iterator[Block]:
    while True:
        at = fh.tell()
        head = fh.read(9)
        if not head:
            rep.ended, rep.why = "cut", "the file ends without a footer (a killed recorder)"
            return
        if len(head) < 9:
            rep.ended, rep.why = "cut", "a record header cut by the end of the file"
            return
        op, n = _HEADER.unpack(head)
        if op not in _KNOWN_OPS:
            rep.ended, rep.why = "unreadable", f"no MCAP record at byte {at} (opcode {op})"
            return
        if at + 9 + n > rep.size:
            rep.ended = "cut"
            rep.why = f"a record of {n} bytes at byte {at} runs past the end of the file"
            return
        body = memoryview(fh.read(n))
        if op == _OP_FOOTER:
            rep.read_to, rep.ended = fh.tell(), "footer"
            return
        try:
            blk = _top_level(state, op, head, body)
        except (_DamagedError, struct.error, UnicodeDecodeError) as exc:
            why = str(exc) if isinstance(exc, _DamagedError) else f"{type(exc).__name__}: {exc}"
            rep.damaged.append((at, why))
            rep.read_to = fh.tell()
            continue
        rep.read_to = fh.tell()
        if blk is not None and blk.cids:
            rep.messages += len(blk.cids)
            yield blk


# ------------------------------------------------------------------ bags split into parts
def bag_files(bag: str | Path, report: BagReport | None = None) -> tuple[list[Path], list[str]]:
    """The MCAP files of a rosbag2 folder, in order, and the ones its ``metadata.yaml`` lists
    that are not there. With ``metadata.yaml``: as it lists them; without (a killed
    recorder), or with one that cannot be read (garbled, empty: said in ``report.metadata``,
    the .mcap files are what counts): every ``*.mcap``, parts in the order of their number
    (``bag_2`` before ``bag_10``)."""
    bag = Path(bag)
    if bag.is_file():
        return [bag], []
    meta = bag / "metadata.yaml"
    names = _listed(meta, report) if meta.is_file() else None
    if names is not None:
        files = [bag / n for n in names]
        present = [f for f in files if f.is_file()]
        if present:
            return present, [f.name for f in files if not f.is_file()]

    def part(p: Path) -> tuple[int, str]:
        stem, _, num = p.stem.rpartition("_")
        return (int(num), stem) if stem and num.isdigit() else (-1, p.stem)

    files = sorted(bag.glob("*.mcap"), key=part)
    if not files:
        raise FileNotFoundError(f"no .mcap file in {bag}")
    return files, []


def bag_info(meta: Path) -> tuple[dict[str, Any] | None, str]:
    """A bag's ``metadata.yaml`` read: its ``rosbag2_bagfile_information`` with the file list
    and message count checked, or None and one line on why it cannot be read (garbled, empty,
    not a mapping, a field missing)."""
    import yaml

    try:
        # libyaml's safe loader where PyYAML has it: 10x faster than the pure-Python one
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        text = meta.read_bytes().decode("utf8")
        info = yaml.load(text, Loader=loader)["rosbag2_bagfile_information"]
        info["relative_file_paths"] = [Path(str(x)).name for x in info["relative_file_paths"]]
        info["message_count"] = int(info.get("message_count", 0))
        return info, ""
    except (yaml.YAMLError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        return None, f"metadata.yaml is not a rosbag2 metadata file ({why})"


def _listed(meta: Path, report: BagReport | None) -> list[str] | None:
    """The files ``metadata.yaml`` lists, or None when it cannot be read (said in ``report``)."""
    info, why = bag_info(meta)
    if info is None and report is not None:
        report.metadata = why
    return None if info is None else list(info["relative_file_paths"])


@dataclass
class BagReport:
    """What the scans of a bag's files found (one :class:`ScanReport` per file), with the
    same questions answered for the whole bag."""

    bag: Path
    parts: list[ScanReport] = field(default_factory=list)
    #: files the bag's metadata.yaml lists that are not there
    missing: list[str] = field(default_factory=list)
    #: what was wrong with metadata.yaml ("" when it was read, or when there is none)
    metadata: str = ""

    @property
    def path(self) -> Path:
        return self.parts[0].path if len(self.parts) == 1 else self.bag

    @property
    def messages(self) -> int:
        return sum(p.messages for p in self.parts)

    @property
    def damaged(self) -> list[tuple[int, str]]:
        """The damaged chunks of every part, and each missing part (offset 0)."""
        lost = [(0, f"{name}, listed in metadata.yaml, is missing") for name in self.missing]
        if self.metadata:
            lost.append((0, self.metadata))
        return [d for p in self.parts for d in p.damaged] + lost

    @property
    def _first_short(self) -> ScanReport | None:
        return next((p for p in self.parts if p.ended != "footer"), None)

    @property
    def ended(self) -> str:
        """ "footer" when every part was read to its footer, else the first other ending."""
        short = self._first_short
        return "footer" if short is None else short.ended

    @property
    def read_to(self) -> int:
        """Where reading stopped in the first part that was not read to its footer."""
        short = self._first_short
        return (short or self.parts[-1]).read_to

    @property
    def complete(self) -> bool:
        return not self.missing and not self.metadata and all(p.complete for p in self.parts)

    def summary(self) -> str:
        if len(self.parts) == 1 and not self.missing and not self.metadata:
            return self.parts[0].summary()
        said = [f"{p.path.name}: {p.summary()}" for p in self.parts if not p.complete]
        if self.missing:
            said.append(f"listed but missing: {', '.join(self.missing)}")
        if self.metadata:
            said.append(self.metadata + "; every .mcap of the folder read")
        return "; ".join(said) or f"complete ({len(self.parts)} parts)"


def scan_bag_blocks(bag: str | Path, report: BagReport | None = None) -> Iterator[Block]:
    """:func:`scan_blocks` over every file of the bag (see :func:`bag_files`), in order."""
    rep = report if report is not None else BagReport(Path(bag))
    files, rep.missing = bag_files(bag, rep)
    for f in files:
        part = ScanReport(f)
        rep.parts.append(part)
        yield from scan_blocks(f, part)


def scan_bag(
    bag: str | Path, report: BagReport | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """:func:`scan` over every file of the bag, in order."""
    for blk in scan_bag_blocks(bag, report):
        yield from blk.messages()
