"""The recorder's bag: rosbag2 in MCAP storage (rosbags library), chunks compressed and
checksummed, flushed on demand for crash safety. No rclpy: tested without ROS.

Every chunk is closed by :func:`close_chunk` (in place of rosbags' own): the same records in
the same order, plus

* chunk compression (the MCAP format's own: ``zstd`` or ``lz4``, as ``ros2 bag record
  --storage-preset-profile zstd_fast`` writes it), readable by rosbags, the ``mcap`` library
  and Foxglove;
* the CRC-32 of the uncompressed chunk, which rosbags leaves 0 (no check): a reader that
  finds a damaged chunk says so instead of decoding garbage numbers.

Crash safety is unchanged: :meth:`BagRecorder.flush` closes the open chunk and pushes it to
disk, so a SIGKILLed recorder loses at most the samples since the last flush.

Two options for long bags (scenario fields ``bag_index`` and ``bag_split_mb`` /
``bag_split_s``):

* ``index="none"``: no message index and no chunk index. The MCAP format does not compress
  its message index (16 bytes per message), and for the loop's small messages it is about a
  third of a zstd bag; without it the bag is about 1/3.3 of an uncompressed one instead of
  1/2.25. The file is still valid MCAP: rosbags and the ``mcap`` library read it by scanning
  (whole-bag reads, as every analysis of ours does, lose nothing), Foxglove opens it as an
  unindexed file. rosbags' scan wants the messages in time order, so the recorder keeps the
  messages of the open chunk and writes them sorted at each flush, holding back those newer
  than the flush's ``upto`` (a lockstep node runs up to its lookahead ahead of ``/clock``).
  ``scripts/reindex_bag`` adds the index later, for seeking in Foxglove.
* splitting, as ``ros2 bag record --max-bag-size / --max-bag-duration`` does: at the first
  flush after a part reached ``split_bytes`` or ``split_ns`` of log time, the part is closed
  (a complete MCAP file with its own summary) and the next one opened; the parts are
  ``bag_0.mcap``, ``bag_1.mcap``, ... and the one ``metadata.yaml`` lists them all.
"""

from __future__ import annotations

import queue
import struct
import threading
import zlib
from collections import defaultdict
from collections.abc import Callable
from io import BytesIO
from itertools import chain
from pathlib import Path
from typing import Any

import yaml

from .cdr import jazzy_typestore
from .cpus import affinity, background_thread, pin_thread

#: ``bag_compression``: name -> (MCAP compression string, compressor)
COMPRESSIONS = ("zstd", "zstd_small", "lz4", "none")
#: ``bag_index``: "full" (message and chunk indexes, as ros2 bag writes), "none" (see above)
INDEXES = ("full", "none")
#: an MCAP Message record's head: opcode, record length, channel id, sequence, log time,
#: publish time (the data follows)
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
#: a chunk is closed when it holds more than this (rosbags' McapWriter's limit)
_CHUNK_BYTES = 2**20
#: an MCAP Message Index record's head: opcode, record length, channel id, length of the pairs
_INDEX_HEAD = struct.Struct("<BQHI")


def compressor(name: str) -> tuple[str, Callable[[bytes], bytes]]:
    """The MCAP compression string and the function for ``bag_compression`` ``name``."""
    if name in ("zstd", "zstd_small"):
        from backports import zstd  # rosbags' own dependency (Python < 3.14)

        level = 3 if name == "zstd" else 9

        def zstd_compress(data: bytes) -> bytes:
            return bytes(zstd.compress(data, level))

        return "zstd", zstd_compress
    if name == "lz4":
        import lz4.frame  # type: ignore[import-untyped]  # pinned in requirements.lock

        def lz4_compress(data: bytes) -> bytes:
            return bytes(lz4.frame.compress(data))

        return "lz4", lz4_compress
    if name == "none":
        return "", bytes
    raise ValueError(f"bag_compression must be one of {', '.join(COMPRESSIONS)}, got {name!r}")


def take_chunk(storage: Any) -> Any:
    """The open chunk of a rosbags ``McapWriter``, replaced by an empty one."""
    from rosbags.rosbag2.storage_mcap import PendingChunk

    chunk = storage.chunk
    storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
    return chunk


def close_chunk(
    storage: Any,
    compression: str,
    compress: Callable[[bytes], bytes],
    index: bool = True,
    chunk: Any = None,
) -> None:
    """Close the open chunk of a rosbags ``McapWriter`` (or ``chunk``, one taken from it by
    :func:`take_chunk`): rosbags' ``close_chunk`` with the chunk's CRC-32 and
    ``compression`` (the records and the summary it keeps are the same). ``index`` False: no
    message index records and no chunk index (the file's chunk count is kept in
    ``storage.chunks``, a :class:`_ChunkCount`)."""
    from rosbags.rosbag2.storage_mcap import (
        write_record,
        write_string,
        write_uint32,
        write_uint64,
    )

    if chunk is None:
        chunk = take_chunk(storage)
    raw = chunk.bio.getvalue()
    rec = BytesIO()
    write_uint64(rec, chunk.message_start_time)
    write_uint64(rec, chunk.message_end_time)
    write_uint64(rec, len(raw))
    write_uint32(rec, zlib.crc32(raw))
    compressed = compress(raw)
    write_string(rec, compression)
    write_uint64(rec, len(compressed))
    rec.write(compressed)

    chunk_start = storage.bio.tell()
    write_record(storage.bio, 0x06, rec)
    chunk_end = storage.bio.tell()
    if not index:
        storage.chunks.append(None)
        return

    _index_chunk(storage, chunk, (chunk_start, chunk_end), compression, (len(compressed), len(raw)))


def _index_chunk(
    storage: Any,
    chunk: Any,
    span: tuple[int, int],
    compression: str,
    sizes: tuple[int, int],
) -> None:
    """The closed chunk's Message Index records (after it in the file) and its chunk index
    (kept for the summary): ``span`` is the chunk record's (start, end) offset, ``sizes`` its
    (compressed, uncompressed) length."""
    from rosbags.rosbag2.storage_mcap import write_string, write_uint16, write_uint32, write_uint64

    chunk_start, chunk_end = span
    compressed_size, raw_size = sizes
    offsets: list[tuple[int, int]] = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, storage.bio.tell()))
        # the Message Index record (opcode 0x07: channel id, then (log time, offset) pairs),
        # packed in one call (the same bytes as write_uint64 per value, a fifth of the time)
        n = len(msgs)
        storage.bio.write(_INDEX_HEAD.pack(0x07, 2 + 4 + 16 * n, cid, 16 * n))
        storage.bio.write(struct.pack(f"<{2 * n}Q", *chain.from_iterable(msgs)))

    rec = BytesIO()  # the chunk index, written into the summary at close
    write_uint64(rec, chunk.message_start_time)
    write_uint64(rec, chunk.message_end_time)
    write_uint64(rec, chunk_start)
    write_uint64(rec, chunk_end - chunk_start)
    write_uint32(rec, len(offsets) * 10)
    for cid, offset in offsets:
        write_uint16(rec, cid)
        write_uint64(rec, offset)
    write_uint64(rec, storage.bio.tell() - chunk_end)
    write_string(rec, compression)
    write_uint64(rec, compressed_size)
    write_uint64(rec, raw_size)
    storage.chunks.append(rec)


class _ChunkCount(list[Any]):
    """``McapWriter.chunks`` of an unindexed file: rosbags writes one chunk index record per
    item into the summary and their number into its statistics; here the number is right and
    there is no record."""

    def __iter__(self) -> Any:
        return iter(())


def part_name(i: int) -> str:
    """The file name of part ``i`` of a split bag (ros2 bag's ``<name>_<i>.mcap``)."""
    return f"bag_{i}.mcap"


class BagRecorder:
    """A rosbag2 MCAP writer fed with serialized messages.

    Parameters
    ----------
    path : Path
        The bag folder (must not exist).
    topics : list of (topic, msgtype)
        The connections, in order.
    compression : str
        One of :data:`COMPRESSIONS`.
    index : str
        One of :data:`INDEXES`.
    split_bytes, split_ns : int
        Start a new part at the first flush after the open part reached this many bytes on
        disk, or this much log time (0: never).
    background : bool
        Compress and write each closed chunk in a thread of its own instead of in the
        caller's: a flush then costs the loop a swap of the open chunk, not the milliseconds
        of compressing, indexing and writing it (as realtime_tools' publisher hands its
        message to another thread). For a real-time loop only, which sleeps most of its
        period (a lockstep loop never sleeps: a thread below its SCHED_FIFO threads starved
        and nothing reached the disk). The thread runs at normal priority
        (:func:`~hil_runtime.cpus.background_thread`), so every loop thread preempts its
        compression of a chunk (14-17 ms for 1 MiB of random doubles here, which at the
        loop's priority held a core against the loop's threads); ``writer_realtime`` True keeps
        it at the loop's.
        The chunks reach the file in order; :meth:`close` waits for them. A recorder killed
        with SIGKILL may lose the chunk being written as well as the open one.
    writer_cpus : frozenset of int
        The background writer's CPUs (none: where the process runs).
    writer_realtime : bool
        The background writer at the loop's real-time priority (see ``background``).
    """

    def __init__(
        self,
        path: Path,
        topics: list[tuple[str, str]],
        compression: str = "zstd",
        *,
        index: str = "full",
        split_bytes: int = 0,
        split_ns: int = 0,
        background: bool = False,
        writer_cpus: frozenset[int] = frozenset(),
        writer_realtime: bool = False,
    ):
        from rosbags.rosbag2 import StoragePlugin, Writer

        if index not in INDEXES:
            raise ValueError(f"bag_index must be one of {', '.join(INDEXES)}, got {index!r}")
        if split_bytes < 0 or split_ns < 0:
            raise ValueError("a bag split size or duration must be >= 0")
        self._mcap, self._compress = compressor(compression)
        self.compression = compression
        self.index = index
        self.split_bytes, self.split_ns = split_bytes, split_ns
        self.typestore = jazzy_typestore()
        self.path = Path(path)
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        from rosbags.rosbag2.writer import CompressionMode

        # _put writes the records itself: rosbags' per-message compression is not used
        if self.writer.compression_mode is CompressionMode.MESSAGE:  # pragma: no cover
            raise RuntimeError("BagRecorder: rosbags' per-message compression is not supported")
        #: (connection, its QoS as rosbags dumped it): to open the next part with
        self._registered: list[tuple[Any, str]] = []
        #: the closed parts: name, first and last log time, messages
        self.parts: list[dict[str, Any]] = []
        self._part = {"start": 2**63 - 1, "end": 0, "count": 0}
        #: background: the chunks to compress and write, and what went wrong doing it
        self._jobs: queue.Queue[tuple[Any, Any] | None] | None = None
        self._writer_error: BaseException | None = None
        #: the background writer's CPUs (issue 35: off the loop's), as its thread saw them
        self._writer_pin, self._writer_realtime = writer_cpus, writer_realtime
        self.writer_cpus: str | None = None
        if background:
            self._jobs = queue.Queue()
            self._thread = threading.Thread(target=self._write_jobs, name="bag-writer", daemon=True)
            self._thread.start()
        self._adopt(self.writer.storage)
        if self.splitting:
            self._rename(part_name(0))
        self.conns: dict[str, Any] = {}
        for topic, msgtype in topics:
            self.add_topic(topic, msgtype)
        self.count = 0
        #: unindexed: the messages not yet written, (log time, arrival, topic, data)
        self._pending: list[tuple[int, int, str, bytes]] = []
        self._written_to = 0
        #: unindexed: messages that had to be written after a newer one (rosbags' scan will
        #: refuse the file; ``scripts/reindex_bag`` mends it)
        self.out_of_order = 0

    @property
    def splitting(self) -> bool:
        return bool(self.split_bytes or self.split_ns)

    @property
    def files(self) -> list[str]:
        """The bag's file names, in order (the open part last)."""
        storage: Any = self.writer.storage
        if storage is None:  # closed
            return [p["path"] for p in self.parts]
        return [p["path"] for p in self.parts] + [Path(storage.path).name]

    def _adopt(self, storage: Any) -> None:
        """Make rosbags' storage ``storage`` ours: our chunk close, connections kept."""
        index = self.index == "full"
        if not index:
            storage.chunks = _ChunkCount()

        def close_open_chunk() -> None:
            if self._jobs is None:
                close_chunk(storage, self._mcap, self._compress, index)
            else:
                self._jobs.put((storage, take_chunk(storage)))

        storage.close_chunk = close_open_chunk
        add = storage.add_connection

        def add_connection(conn: Any, dumped: str) -> None:
            self._registered.append((conn, dumped))
            add(conn, dumped)

        storage.add_connection = add_connection

    def _write_jobs(self) -> None:
        """The background writer: each chunk closed, compressed and written, in order."""
        assert self._jobs is not None
        if not self._writer_realtime:
            background_thread()  # never at the loop's real-time priority
        pin_thread(self._writer_pin)
        self.writer_cpus = affinity()
        index = self.index == "full"
        while True:
            job = self._jobs.get()
            try:
                if job is None:
                    return
                storage, chunk = job
                if self._writer_error is None:
                    close_chunk(storage, self._mcap, self._compress, index, chunk=chunk)
                    storage.bio.flush()
            except BaseException as exc:
                self._writer_error = exc
            finally:
                self._jobs.task_done()

    def _drain(self) -> None:
        """Background: wait until every closed chunk is written; raise what went wrong."""
        if self._jobs is not None:
            self._jobs.join()
        if self._writer_error is not None:
            err, self._writer_error = self._writer_error, None
            raise OSError(f"the bag writer failed: {err}") from err

    def _stop_background(self) -> None:
        if self._jobs is not None:
            self._drain()
            self._jobs.put(None)
            self._thread.join(timeout=10.0)
            self._jobs = None

    def _rename(self, name: str) -> None:
        storage: Any = self.writer.storage
        new = Path(storage.path).with_name(name)
        Path(storage.path).rename(new)
        storage.path = new

    def add_topic(self, topic: str, msgtype: str) -> None:
        """A connection for ``topic`` (a leading "/" added), written under the name ``topic``."""
        t = topic if topic.startswith("/") else "/" + topic
        self.conns[topic] = self.writer.add_connection(t, msgtype, typestore=self.typestore)

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        self.count += 1
        if self.index == "none":
            self._pending.append((t_ns, self.count, topic, data))
        else:
            self._put(topic, t_ns, data)

    def _put(self, topic: str, t_ns: int, data: bytes) -> None:
        """One message into the open chunk: what rosbags' ``Writer.write`` and
        ``McapWriter.write`` do, the same record (MCAP Message, opcode 0x05: channel id,
        sequence 0, log time, publish time = log time, data) and the same bookkeeping, with the
        record packed by one ``struct`` call instead of six writes into a fresh BytesIO
        (about a microsecond instead of four or five per message; tests/test_bags.py checks
        the file against one rosbags writes)."""
        conn = self.conns[topic]
        cid = conn.id
        w = self.writer
        st: Any = w.storage
        chunk = st.chunk
        if t_ns < st.message_start_time:
            st.message_start_time = t_ns
        if t_ns > st.message_end_time:
            st.message_end_time = t_ns
        st.channel_stats[cid] += 1
        if t_ns < chunk.message_start_time:
            chunk.message_start_time = t_ns
        if t_ns > chunk.message_end_time:
            chunk.message_end_time = t_ns
        bio = chunk.bio
        chunk.msgs[cid].append((t_ns, bio.tell()))
        bio.write(_MESSAGE_HEAD.pack(0x05, 22 + len(data), cid, 0, t_ns, t_ns))
        bio.write(data)
        if bio.tell() > _CHUNK_BYTES:
            st.close_chunk()
        w.counts[cid] += 1
        if t_ns < w.min_timestamp:
            w.min_timestamp = t_ns
        if t_ns > w.max_timestamp:
            w.max_timestamp = t_ns
        part = self._part
        part["count"] += 1
        if t_ns < part["start"]:
            part["start"] = t_ns
        if t_ns > part["end"]:
            part["end"] = t_ns

    def _write_pending(self, upto: int | None) -> None:
        """Unindexed: write the pending messages up to log time ``upto`` (all: None), in time
        order (arrival order among equal times)."""
        if not self._pending:
            return
        self._pending.sort()
        n = len(self._pending)
        if upto is not None:
            n = next((i for i, m in enumerate(self._pending) if m[0] > upto), n)
        for t_ns, _, topic, data in self._pending[:n]:
            if t_ns < self._written_to:
                self.out_of_order += 1
            self._written_to = max(self._written_to, t_ns)
            self._put(topic, t_ns, data)
        del self._pending[:n]

    def flush(self, upto_ns: int | None = None) -> None:
        """Close the open MCAP chunk and push it to disk (crash safety). Unindexed, only the
        messages up to log time ``upto_ns`` are written (None: all); the newer ones wait for
        the next flush. Splitting: the part is closed here when it is full."""
        self._write_pending(upto_ns)
        storage: Any = self.writer.storage  # rosbags has no public chunk flush
        if storage is None:
            return
        if self._writer_error is not None:
            self._drain()
        if storage.chunk.bio.tell():
            storage.close_chunk()
            if self._jobs is None:
                storage.bio.flush()
        if self.splitting and self._part["count"] and self._full(storage):
            self._drain()
            self._next_part()

    def _full(self, storage: Any) -> bool:
        part = self._part
        return bool(
            (self.split_bytes and storage.bio.tell() >= self.split_bytes)
            or (self.split_ns and part["end"] - part["start"] >= self.split_ns)
        )

    def _next_part(self) -> None:
        from rosbags.rosbag2.storage_mcap import McapWriter

        storage: Any = self.writer.storage
        name = Path(storage.path).name
        part = {"path": name, **self._part}
        storage.close(self.writer.version, yaml.safe_dump(_file_entry(part), sort_keys=False))
        self.parts.append(part)
        new: Any = McapWriter(self.path, self.writer.compression_mode)
        registered, self._registered = self._registered, []
        self.writer.storage = new
        self._adopt(new)
        self._rename(part_name(len(self.parts)))
        types: set[str] = set()
        for conn, dumped in registered:
            if conn.msgtype not in types:
                new.add_msgtype(conn)
                types.add(conn.msgtype)
            new.add_connection(conn, dumped)
        self._part = {"start": 2**63 - 1, "end": 0, "count": 0}

    def close(self) -> None:
        self._write_pending(None)
        self._stop_background()
        if self.writer.storage is None:
            return
        last = {"path": self.files[-1], **self._part}
        self.writer.close()
        self.parts.append(last)
        if len(self.parts) > 1:
            self._list_parts(self.parts)

    def _list_parts(self, parts: list[dict[str, Any]]) -> None:
        """rosbags wrote ``metadata.yaml`` for the last part: list every part in it."""
        meta_path = self.path / "metadata.yaml"
        meta = yaml.safe_load(meta_path.read_text("utf8"))
        info = meta["rosbag2_bagfile_information"]
        info["relative_file_paths"] = [p["path"] for p in parts]
        info["files"] = [_file_entry(p) for p in parts if p["count"]]
        tmp = meta_path.with_suffix(".yaml.tmp")
        tmp.write_text(yaml.safe_dump(meta, sort_keys=False), "utf8")
        tmp.replace(meta_path)


def _file_entry(part: dict[str, Any]) -> dict[str, Any]:
    start = part["start"] if part["count"] else 0
    return {
        "path": part["path"],
        "starting_time": {"nanoseconds_since_epoch": start},
        "duration": {"nanoseconds": max(0, part["end"] - start)},
        "message_count": part["count"],
    }
