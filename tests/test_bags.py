"""The recorder's bags: compressed, checksummed chunks any MCAP reader can read, and bags that
were cut short or damaged read as far as they can be, and marked so."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from test_analysis import make_run

from airspring_graph import metrics
from hil_runtime.bagwriter import COMPRESSIONS, compressor
from hil_tools.analysis.rundata import load_run
from hil_tools.analysis.runs import analyze_streaming
from hil_tools.analysis.runs import metrics as run_metrics
from hil_tools.bags.bagio import mcap_file, read_topics
from hil_tools.bags.bagscan import BagError, ScanReport, scan

N = 2_001  # samples: 8 of the recorder's chunks (250 samples each)
N_ROSBAGS = 5_001  # rosbags' own writer makes chunks of 1 MiB: 3 of them
RNG = np.random.default_rng(11)
ACC_LONG = RNG.normal(0.0, 0.3, N_ROSBAGS)
ACC = ACC_LONG[:N]


def _run(tmp_path: Path, compression: str | None = "zstd", name: str = "r", n: int = N) -> Path:
    return make_run(
        tmp_path / name, n, {"quarter_car/state": {"ddz_b": ACC_LONG[:n]}}, compression=compression
    )


def _chunks(path: Path) -> list[tuple[int, int, str, int]]:
    """(offset, length, compression, crc) of every chunk, with the mcap library."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    out = []
    with open(path, "rb") as fh:
        for rec in StreamReader(fh, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                out.append((0, len(rec.data), rec.compression, rec.uncompressed_crc))
    return out


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_every_compression_is_read_alike_by_rosbags_mcap_and_the_scan(
    tmp_path: Path, compression: str
) -> None:
    run = _run(tmp_path, compression)
    bag = read_topics(run / "bag")
    assert not bag.truncated and not bag.damaged and bag.note == ""
    np.testing.assert_array_equal(bag.topics["quarter_car/state"]["ddz_b"], ACC)
    assert bag.topics["quarter_car/state"]["tick"].size == N
    # the chunks are compressed as asked and carry their CRC-32
    chunks = _chunks(mcap_file(run / "bag"))
    assert len(chunks) >= N // 250
    assert {c[2] for c in chunks} == {compressor(compression)[0]}
    assert all(c[3] != 0 for c in chunks)
    # the mcap library's indexed reader, with its CRC checks, reads every message
    from mcap.reader import make_reader

    with open(mcap_file(run / "bag"), "rb") as fh:
        n = sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages())
    assert n == 6 * N
    rep = ScanReport(mcap_file(run / "bag"))
    assert sum(1 for _ in scan(rep.path, rep)) == 6 * N and rep.complete


def test_zstd_bag_is_smaller(tmp_path: Path) -> None:
    plain = mcap_file(_run(tmp_path, "none", "a") / "bag").stat().st_size
    zstd = mcap_file(_run(tmp_path, "zstd", "b") / "bag").stat().st_size
    assert zstd < 0.6 * plain


def test_unknown_compression_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="bag_compression must be one of"):
        compressor("gzip")


def _cut(run: Path, fraction: float) -> int:
    f = mcap_file(run / "bag")
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * fraction)])
    return len(data)


@pytest.mark.parametrize("metadata", [True, False])
@pytest.mark.parametrize("compression", ["zstd", None])
def test_a_cut_file_is_read_to_its_last_complete_chunk(
    tmp_path: Path, metadata: bool, compression: str | None
) -> None:
    """Cut in the middle of a chunk, with its metadata.yaml present (rosbags: "File end magic
    is invalid") or not (a killed recorder)."""
    n = N if compression else N_ROSBAGS
    run = _run(tmp_path, compression, n=n)
    if not metadata:
        (run / "bag" / "metadata.yaml").unlink()
    _cut(run, 0.6)
    bag = read_topics(run / "bag")
    assert bag.truncated and not bag.damaged
    ticks = bag.topics["quarter_car/state"]["tick"]
    assert 0.2 * n < ticks.size < 0.7 * n
    np.testing.assert_array_equal(bag.topics["quarter_car/state"]["ddz_b"], ACC_LONG[: ticks.size])
    assert bag.stopped_at_byte is not None and f"tick {bag.last_tick}" in bag.note
    assert "cut at byte" in bag.note
    m = run_metrics(load_run(run))
    assert m[metrics.BAG_TRUNCATED.name] and not m[metrics.COMPLETE.name]
    assert m["bag_note"] == bag.note
    s = analyze_streaming(run)
    assert s[metrics.BAG_TRUNCATED.name] and not s[metrics.COMPLETE.name]
    assert s[metrics.TICKS.name] == ticks.size


def _corrupt_chunk(run: Path, index: int) -> None:
    """Overwrite bytes in the middle of chunk ``index``'s data."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    f = mcap_file(run / "bag")
    with open(f, "rb") as fh:
        reader = StreamReader(fh, emit_chunks=True)
        k = -1
        for rec in reader.records:
            if isinstance(rec, Chunk):
                k += 1
                if k == index:
                    end = fh.tell()
                    break
    data = bytearray(f.read_bytes())
    at = end - len(rec.data) // 2
    data[at : at + 16] = bytes(range(200, 216))
    f.write_bytes(bytes(data))


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_a_damaged_chunk_is_skipped_and_said(tmp_path: Path, compression: str) -> None:
    run = _run(tmp_path, compression)
    _corrupt_chunk(run, 3)
    bag = read_topics(run / "bag")
    assert bag.damaged and not bag.truncated
    ticks = bag.topics["quarter_car/state"]["tick"]
    # one chunk of 250 samples lost (its CRC or its compression says so), the rest read
    assert ticks.size == N - 250 and ticks.max() == N - 1
    assert "1 damaged chunk(s) skipped" in bag.note
    m = run_metrics(load_run(run))
    assert m[metrics.BAG_DAMAGED.name] and not m[metrics.COMPLETE.name]
    assert m[metrics.MISSING_TICKS.name] == 6 * 250
    s = analyze_streaming(run)
    assert s[metrics.BAG_DAMAGED.name] and not s[metrics.COMPLETE.name]


def test_nothing_readable_is_one_clear_error(tmp_path: Path) -> None:
    run = _run(tmp_path)
    f = mcap_file(run / "bag")
    f.write_bytes(b"this is not an MCAP file at all" * 10)
    with pytest.raises(BagError, match=r"no message could be read.*no MCAP magic"):
        read_topics(run / "bag")
    from hil_tools.analysis.runs import main

    assert main([str(run)]) == 2


def test_a_bag_without_any_file_is_one_clear_error(tmp_path: Path) -> None:
    run = _run(tmp_path)
    shutil.rmtree(run / "bag")
    (run / "bag").mkdir()
    with pytest.raises(FileNotFoundError, match=r"no \.mcap file"):
        read_topics(run / "bag")


def test_reindex_makes_a_killed_recorders_bag_complete_and_keeps_the_original(
    tmp_path: Path,
) -> None:
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    from hil_tools.bags.reindex import main

    run = _run(tmp_path)
    (run / "bag" / "metadata.yaml").unlink()
    _cut(run, 0.5)
    before = read_topics(run / "bag")
    assert before.truncated
    assert main([str(run)]) == 0
    after = read_topics(run / "bag")
    assert not after.truncated and after.note == ""  # read by rosbags, as a closed bag
    for f in ("tick", "ddz_b"):
        np.testing.assert_array_equal(
            after.topics["quarter_car/state"][f], before.topics["quarter_car/state"][f]
        )
    with Reader(run / "bag") as r:
        assert r.message_count == sum(before.counts.values())
    with open(mcap_file(run / "bag"), "rb") as fh:  # indexed: a summary the mcap library reads
        reader = make_reader(fh, validate_crcs=True)
        assert reader.get_summary() is not None
        assert sum(1 for _ in reader.iter_messages()) == sum(before.counts.values())
    assert (run / "bag.orig").is_dir() and read_topics(run / "bag.orig").truncated
    # a second time: the original's place is taken, nothing is changed
    assert main([str(run)]) == 2


def _with_frame_id(msg: bytes, frame_id: bytes) -> bytes:
    """A loop message re-serialized with another frame_id (the graph's is always "")."""
    import struct

    n = len(frame_id) + 1
    head = msg[:12] + struct.pack("<I", n) + frame_id + b"\x00"
    pad = (-(len(head) - 4)) % 8
    return head + b"\x00" * pad + msg[20:]


def test_streamed_decoding_of_mixed_layouts_falls_back_message_by_message() -> None:
    """Within one chunk, messages of a topic whose frame_ids differ in length have their tick
    elsewhere: decoded one by one, the same values."""
    from hil_tools.bags.bagio import decode_columns as _decode
    from hil_tools.bags.bagio import loop_codecs

    codec = loop_codecs()["quarter_car/state"]
    fields = dict.fromkeys(codec.scalars, 0.0)
    msgs = []
    for k in range(6):
        m = codec.encode(k, k * 1_000_000, **{**fields, "ddz_b": 0.5 * k, "z": -k})
        msgs.append(_with_frame_id(m, b"abcde") if k % 2 else m)
    raw = b"".join(msgs)
    starts = np.cumsum([0] + [len(m) for m in msgs[:-1]])
    ends = starts + np.asarray([len(m) for m in msgs])
    ticks, vals = _decode(memoryview(raw), starts, ends, codec, ("ddz_b", "z"))
    np.testing.assert_array_equal(ticks, np.arange(6))
    np.testing.assert_array_equal(vals["ddz_b"], 0.5 * np.arange(6))
    np.testing.assert_array_equal(vals["z"], -np.arange(6))
    uniform = [codec.encode(k, 0, **{**fields, "ddz_b": float(k)}) for k in range(4)]
    raw = b"".join(uniform)
    starts = np.arange(4) * len(uniform[0])
    ticks, vals = _decode(memoryview(raw), starts, starts + len(uniform[0]), codec, ("ddz_b",))
    np.testing.assert_array_equal(vals["ddz_b"], np.arange(4.0))


# ------------------------------------------------------------------ unindexed and split bags
def _size(bag: Path) -> int:
    return sum(f.stat().st_size for f in bag.glob("*.mcap"))


def _metrics(run: Path) -> dict[str, object]:
    return run_metrics(load_run(run))


def test_an_unindexed_bag_is_smaller_and_read_alike_by_rosbags_mcap_and_the_scan(
    tmp_path: Path,
) -> None:
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    full, lean = (
        _run(tmp_path, "zstd", "full"),
        make_run(
            tmp_path / "lean",
            N,
            {"quarter_car/state": {"ddz_b": ACC}},
            compression="zstd",
            index="none",
        ),
    )
    # the message index is about a third of a zstd bag of the loop's small messages
    assert _size(lean / "bag") < 0.8 * _size(full / "bag")
    bag = read_topics(lean / "bag")
    assert bag.note == "" and not bag.truncated  # rosbags read it (by scanning), no fallback
    np.testing.assert_array_equal(bag.topics["quarter_car/state"]["ddz_b"], ACC)
    with Reader(lean / "bag") as r:
        stamps = [t for _c, t, _d in r.messages()]
    assert len(stamps) == 6 * N and stamps == sorted(stamps)
    with open(mcap_file(lean / "bag"), "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        assert not reader.get_summary().chunk_indexes  # type: ignore[union-attr]
        assert sum(1 for _ in reader.iter_messages()) == 6 * N
    assert _metrics(lean) == _metrics(full)
    assert analyze_streaming(lean)[metrics.BODY_ACC_STD.name] == pytest.approx(
        analyze_streaming(full)[metrics.BODY_ACC_STD.name], rel=1e-12
    )


def test_an_unindexed_recorder_writes_in_time_order_and_counts_what_it_cannot(
    tmp_path: Path,
) -> None:
    from rosbags.rosbag2 import Reader

    from hil_runtime.bagwriter import BagRecorder
    from hil_tools.bags.reindex import reindex

    rec = BagRecorder(
        tmp_path / "bag", [("a", "std_msgs/msg/Empty"), ("b", "std_msgs/msg/Empty")], index="none"
    )
    empty = b"\x00\x01\x00\x00\x00"  # CDR of std_msgs/Empty (one byte of structure)
    for k in range(1000):  # "a" runs 3 samples ahead of "b", as a lockstep lookahead does
        rec.write("a", (k + 3) * 1_000_000, empty)
        rec.write("b", k * 1_000_000, empty)
        if k % 100 == 99:
            rec.flush(k * 1_000_000)  # the clock is at b's sample: a's newer ones are held
    assert rec.out_of_order == 0
    rec.write("b", 500 * 1_000_000, empty)  # far older than what was written: counted
    rec.flush(None)
    rec.close()
    assert rec.out_of_order == 1
    with pytest.raises(Exception, match="timestamp order"), Reader(tmp_path / "bag") as r:
        list(r.messages())
    reindex(tmp_path / "bag")  # mended: indexed, rosbags reads every message in time order
    with Reader(tmp_path / "bag") as r:
        stamps = [t for _c, t, _d in r.messages()]
    assert len(stamps) == 2001 and stamps == sorted(stamps)


def _split_run(tmp_path: Path, name: str = "split", **bag: object) -> Path:
    return make_run(
        tmp_path / name,
        N,
        {"quarter_car/state": {"ddz_b": ACC}},
        compression="zstd",
        split_ns=400_000_000,
        **bag,
    )


@pytest.mark.parametrize("index", ["full", "none"])
def test_a_split_bag_is_one_bag_to_every_reader(tmp_path: Path, index: str) -> None:
    import yaml
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    run = _split_run(tmp_path, index=index)
    parts = sorted((run / "bag").glob("*.mcap"))
    assert [p.name for p in parts] == [f"bag_{i}.mcap" for i in range(len(parts))]
    assert len(parts) >= 4  # 5 s of messages, a part per second of log time
    info = yaml.safe_load((run / "bag" / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == [p.name for p in parts]
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"] == 6 * N
    with Reader(run / "bag") as r:
        assert sum(1 for _ in r.messages()) == 6 * N
    n = 0
    for p in parts:  # each part is a complete MCAP file of its own
        with open(p, "rb") as fh:
            n += sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages())
    assert n == 6 * N
    bag = read_topics(run / "bag")
    assert bag.note == ""
    np.testing.assert_array_equal(bag.topics["quarter_car/state"]["ddz_b"], ACC)
    assert _metrics(run) == _metrics(_run(tmp_path, "zstd", "whole"))
    s = analyze_streaming(run)
    assert not s[metrics.BAG_TRUNCATED.name] and "bag_note" not in s


def test_a_killed_split_recorders_parts_are_read_in_order_as_far_as_they_go(
    tmp_path: Path,
) -> None:
    run = _split_run(tmp_path)
    (run / "bag" / "metadata.yaml").unlink()
    parts = sorted((run / "bag").glob("*.mcap"), key=lambda p: int(p.stem.split("_")[1]))
    last = parts[-1]
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])  # the open part, cut
    bag = read_topics(run / "bag")
    assert bag.truncated and not bag.damaged
    assert f"{last.name}: cut at byte" in bag.note
    ticks = np.sort(bag.topics["quarter_car/state"]["tick"])
    np.testing.assert_array_equal(ticks, np.arange(ticks.size))  # every earlier part, in full
    assert ticks.size > (len(parts) - 1) * 400  # parts of 0.4 s
    s = analyze_streaming(run)
    assert s[metrics.BAG_TRUNCATED.name] and last.name in s["bag_note"]


def test_a_missing_part_is_said_and_the_rest_is_read(tmp_path: Path) -> None:
    run = _split_run(tmp_path)
    (run / "bag" / "bag_1.mcap").unlink()
    bag = read_topics(run / "bag")
    assert bag.damaged and "listed but missing: bag_1.mcap" in bag.note
    ticks = bag.topics["quarter_car/state"]["tick"]
    assert 0 in ticks and N - 1 in ticks and 600 not in ticks  # bag_1: 0.4-0.8 s
    s = analyze_streaming(run)
    assert s[metrics.BAG_DAMAGED.name] and "bag_1.mcap" in s["bag_note"]


def test_reindex_joins_a_split_bag_into_one_indexed_file(tmp_path: Path) -> None:
    from hil_tools.bags.reindex import main

    run = _split_run(tmp_path, index="none")
    assert main([str(run)]) == 0
    assert [p.name for p in (run / "bag").glob("*.mcap")] == ["bag.mcap"]
    bag = read_topics(run / "bag")
    assert bag.note == ""
    np.testing.assert_array_equal(bag.topics["quarter_car/state"]["ddz_b"], ACC)
    assert len(list((run / "bag.orig").glob("*.mcap"))) >= 4


def test_bag_options_are_checked(tmp_path: Path) -> None:
    from hil_runtime.bagwriter import BagRecorder
    from hil_tools.run.scenario import ScenarioError, apply_overrides, named

    with pytest.raises(ScenarioError, match=r"bag_index.*needs clock_mode lockstep"):
        apply_overrides(named("bump-preview-hil"), ["clock_mode=realtime", "bag_index=none"])
    with pytest.raises(ScenarioError, match="bag_index"):
        apply_overrides(named("bump-preview-hil"), ["bag_index=some"])
    with pytest.raises(ScenarioError, match="bag_split_mb"):
        apply_overrides(named("bump-preview-hil"), ["bag_split_mb=-1"])
    sc = apply_overrides(named("bump-preview-hil"), ["bag_index=none", "bag_split_s=60"])
    assert sc.to_dict()["bag_index"] == "none" and sc.to_dict()["bag_split_s"] == 60
    with pytest.raises(ValueError, match="bag_index must be one of"):
        BagRecorder(tmp_path / "b", [], index="some")
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize(("background", "split_ns"), [(False, 0), (True, 0), (True, 10**10)])
def test_the_recorders_packed_message_records_are_the_bytes_rosbags_writes(
    tmp_path: Path, background: bool, split_ns: int
) -> None:
    """BagRecorder packs each MCAP Message record itself (the 1 ms path); the file, summary and
    metadata.yaml included, must be the one rosbags' own Writer.write makes from the same
    messages (with the same chunk close), byte for byte; also across a chunk boundary, and
    with the chunks compressed and written by the background writer."""
    from hil_runtime.bagwriter import BagRecorder

    topics = [("a/x", "std_msgs/msg/Float64"), ("b/y", "std_msgs/msg/Float64")]
    rng = np.random.default_rng(5)
    msgs = [
        (topics[int(i % 2)][0], 1_000_000 * i + int(i % 3), rng.bytes(8 + int(i % 40)))
        for i in range(40_000)
    ]

    class RosbagsPut(BagRecorder):
        def _put(self, topic: str, t_ns: int, data: bytes) -> None:
            self.writer.write(self.conns[topic], t_ns, data)
            part = self._part
            part["count"] += 1
            part["start"] = min(part["start"], t_ns)
            part["end"] = max(part["end"], t_ns)

    files = []
    for cls, name in ((BagRecorder, "ours"), (RosbagsPut, "rosbags")):
        (tmp_path / name).mkdir()
        bg = background and cls is BagRecorder
        rec = cls(tmp_path / name / "bag", topics, "zstd", split_ns=split_ns, background=bg)
        for i, (topic, t_ns, data) in enumerate(msgs):
            rec.write(topic, t_ns, data)
            if i % 25_000 == 24_999 or (split_ns and i % 1_000 == 999):
                rec.flush()
        rec.close()
        files.append(tmp_path / name / "bag")
    a, b = files
    parts = sorted(p.name for p in a.glob("*.mcap"))
    assert len(parts) == (4 if split_ns else 1)
    assert parts == sorted(p.name for p in b.glob("*.mcap"))
    if not split_ns:  # a chunk was closed by its size too (1 MiB), not only by a flush
        assert (a / "bag.mcap").stat().st_size > 1.2 * 2**20
    for name in parts:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert (a / "metadata.yaml").read_text() == (b / "metadata.yaml").read_text()


def test_the_message_index_records_point_at_every_message(tmp_path: Path) -> None:
    """The Message Index records the recorder packs (one per channel and chunk) hold, read by
    the mcap library, each message's log time and its offset in the chunk: decompressing the
    chunk and reading at that offset gives a Message record of that channel and time."""
    import struct

    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader

    from hil_runtime.bagwriter import BagRecorder, compressor

    rec = BagRecorder(tmp_path / "bag", [("a", "std_msgs/msg/Float64")], "lz4")
    for i in range(3000):
        rec.write("a", 1_000 * i, struct.pack("<4sd", b"\x00\x01\x00\x00", float(i)))
        if i % 1000 == 999:
            rec.flush()
    rec.close()
    import lz4.frame  # type: ignore[import-untyped]

    assert compressor("lz4")[0] == "lz4"
    chunks, indexes = [], []
    with open(mcap_file(tmp_path / "bag"), "rb") as fh:
        for r in StreamReader(fh, emit_chunks=True).records:
            if isinstance(r, Chunk):
                chunks.append(lz4.frame.decompress(r.data))
            elif isinstance(r, MessageIndex):
                indexes.append(r)
    assert len(chunks) == len(indexes) == 3
    seen = 0
    for raw, idx in zip(chunks, indexes, strict=True):
        for log_time, offset in idx.records:
            op, _length, cid, _seq, t_log, t_pub = struct.unpack_from("<BQHIQQ", raw, offset)
            assert (op, cid, t_log, t_pub) == (0x05, idx.channel_id, log_time, log_time)
            seen += 1
    assert seen == 3000
