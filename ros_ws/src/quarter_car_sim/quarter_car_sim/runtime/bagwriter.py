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
"""

from __future__ import annotations

import zlib
from collections import defaultdict
from collections.abc import Callable
from io import BytesIO
from pathlib import Path
from typing import Any

from ..cdr import airspring_types

#: ``bag_compression``: name -> (MCAP compression string, compressor)
COMPRESSIONS = ("zstd", "zstd_small", "lz4", "none")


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


def close_chunk(storage: Any, compression: str, compress: Callable[[bytes], bytes]) -> None:
    """Close the open chunk of a rosbags ``McapWriter``: rosbags' ``close_chunk`` with the
    chunk's CRC-32 and ``compression`` (the records and the summary it keeps are the same)."""
    from rosbags.rosbag2.storage_mcap import (
        PendingChunk,
        write_record,
        write_string,
        write_uint16,
        write_uint32,
        write_uint64,
    )

    chunk = storage.chunk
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

    offsets: list[tuple[int, int]] = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, storage.bio.tell()))
        rec = BytesIO()
        write_uint16(rec, cid)
        write_uint32(rec, len(msgs) * 16)
        for ts, offset in msgs:
            write_uint64(rec, ts)
            write_uint64(rec, offset)
        write_record(storage.bio, 0x07, rec)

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
    write_uint64(rec, len(compressed))
    write_uint64(rec, len(raw))
    storage.chunks.append(rec)
    storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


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
    """

    def __init__(self, path: Path, topics: list[tuple[str, str]], compression: str = "zstd"):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        name, compress = compressor(compression)
        self.compression = compression
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.typestore.register(airspring_types())
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        storage: Any = self.writer.storage
        # rosbags closes a chunk (at 1 MiB, and at close) through this attribute
        storage.close_chunk = lambda: close_chunk(storage, name, compress)
        self.conns = {}
        for topic, msgtype in topics:
            t = topic if topic.startswith("/") else "/" + topic
            self.conns[topic] = self.writer.add_connection(t, msgtype, typestore=self.typestore)
        self.count = 0

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        self.writer.write(self.conns[topic], t_ns, data)
        self.count += 1

    def flush(self) -> None:
        """Close the open MCAP chunk and push it to disk (crash safety)."""
        storage: Any = self.writer.storage  # rosbags has no public chunk flush
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
            storage.bio.flush()

    def close(self) -> None:
        self.writer.close()
