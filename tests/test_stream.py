"""The streaming metrics agree with the in-memory ones on the same bag."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_analysis import make_run

from airspring_graph import metrics
from hil_tools.analysis.rundata import load_run
from hil_tools.analysis.runs import metrics as run_metrics
from hil_tools.analysis.stream import stream_metrics
from hil_tools.bags.bagio import loop_codecs


def test_streaming_metrics_equal_in_memory_metrics(tmp_path: Path) -> None:
    n = 100_001  # long enough for two PSD segments (65 536 samples each, 50 % overlap)
    rng = np.random.default_rng(2)
    t = np.arange(n) * 1e-3
    acc = 0.3 * np.sin(2 * math.pi * 0.5 * t) + 0.1 * rng.standard_normal(n)
    fw = 50 * rng.standard_normal(n)
    sat = (rng.random(n) < 0.1).astype(int)
    run = load_run(
        make_run(
            tmp_path / "r",
            n,
            {
                "quarter_car/state": {"ddz_b": acc, "f_w": fw},
                "actuator/state": {"delta_f_act": fw / 10, "saturated": sat},
            },
            drop={5, 6},
            # the two topics the metrics read (writing 140 s of all six takes long), by the
            # recorder (a chunk every 250 samples, as the graph's bags)
            topics=("quarter_car/state", "actuator/state"),
            compression="none",
        )
    )
    full = run_metrics(run)
    s = stream_metrics(run.path / "bag", run.n_ticks, 0, full[metrics.STATIC_WHEEL_LOAD.name])
    for metric in (
        metrics.BODY_ACC_STD,
        metrics.WHEEL_LOAD_STD_REL,
        metrics.COMPRESSION_STD,
        metrics.ACTUATOR_FORCE_STD,
        metrics.BODY_ACC_PEAK,
        metrics.WHEEL_LOAD_PEAK,
        metrics.COMPRESSION_PEAK,
        metrics.ACTUATOR_SATURATED,
        metrics.TICKS,
        metrics.EXPECTED_TICKS,
    ):
        key = metric.name
        assert s[key] == pytest.approx(full[key], rel=1e-9, abs=1e-12), key
    # two ticks dropped on the two topics written, the four others missing entirely
    expected_missing = 2 * 2 + 4 * n
    assert s[metrics.MISSING_TICKS.name] == full[metrics.MISSING_TICKS.name] == expected_missing
    # spectral estimates: Welch vs one FFT of the whole window
    band = metrics.BODY_ACC_STD_0P1_1HZ.name
    assert s[band] == pytest.approx(full[band], rel=0.05)
    wk = metrics.BODY_ACC_WK_RMS.name
    assert s[wk] == pytest.approx(full[wk], rel=0.03)
    # every sigma has its 95 % interval, and it holds the sigma
    for name, ci in metrics.CI95.items():
        if s[name] is not None and s[name] > 0:
            lo, hi = s[ci.name]
            assert lo < s[name] < hi, name


def test_streamed_intervals_equal_the_in_memory_ones_for_gaussian_noise(tmp_path: Path) -> None:
    """Low-pass noise (2 Hz): the intervals from the Welch spectrum (each of its bins standing
    for n / nseg bins of the record) and from the whole record's smoothed periodogram agree to
    a few per cent. (For a sine they differ: a deterministic line has no degrees of freedom to
    count, and the two spectra smear it differently.)"""
    from scipy import signal

    n = 100_001  # two PSD segments (65 536 samples, 50 % overlap)
    rng = np.random.default_rng(2)
    b, a = signal.butter(2, 2.0, fs=1000)
    acc = 10 * signal.lfilter(b, a, rng.standard_normal(n))
    fw = 500 * signal.lfilter(b, a, rng.standard_normal(n))
    run = load_run(
        make_run(
            tmp_path / "r",
            n,
            {"quarter_car/state": {"ddz_b": acc, "f_w": fw}, "actuator/state": {"delta_f_act": fw}},
            topics=("quarter_car/state", "actuator/state"),
            compression="none",
        )
    )
    full = run_metrics(run)
    s = stream_metrics(run.path / "bag", run.n_ticks, 0, full[metrics.STATIC_WHEEL_LOAD.name])
    checked = 0
    for ci in metrics.CI95.values():
        if full[ci.name] is None:
            continue  # a signal that is all zero (z here)
        checked += 1
        for got, want in zip(s[ci.name], full[ci.name], strict=True):
            assert got == pytest.approx(want, rel=0.05), ci.name
    assert checked == 4


def test_codecs_from_the_msg_files_decode_rclpy_serialization() -> None:
    """The bag tools' codecs come from the .msg text (no rclpy): the same layout as the
    message classes', and they read what rclpy writes (a frame id shifts the alignment)."""
    from airspring_msgs import msg as am
    from rclpy.serialization import serialize_message

    from hil_runtime.cdr import LOOP_TOPICS, LoopCodec

    codecs = loop_codecs()
    assert list(codecs) == [t for t, _ in LOOP_TOPICS]
    for topic, msgtype in LOOP_TOPICS:
        ref = LoopCodec(getattr(am, msgtype.rsplit("/", 1)[-1]))
        assert codecs[topic].tuple_type._fields == ref.tuple_type._fields, topic
    m = am.QuarterCarState()
    m.header.frame_id = "abc"
    m.tick = 123456789
    m.z_b, m.f_w, m.f_strut = 0.25, -12.5, 3.0
    dec = codecs["quarter_car/state"].decode(serialize_message(m))
    assert dec.tick == 123456789
    assert dec.z_b == 0.25 and dec.f_w == -12.5 and dec.f_strut == 3.0


def _random_fields(msg_type: type, rng: np.random.Generator, n_seq: int) -> dict:
    out: dict = {}
    for name, typ in msg_type.get_fields_and_field_types().items():  # type: ignore[attr-defined]
        if name in ("header", "tick"):
            continue
        if typ == "double":
            out[name] = float(rng.normal())
        elif typ == "boolean":
            out[name] = bool(rng.integers(2))
        elif typ in ("uint8", "octet"):
            out[name] = int(rng.integers(256))
        elif typ == "uint16":
            out[name] = int(rng.integers(65536))
        elif typ == "sequence<double>":
            out[name] = [float(v) for v in rng.normal(size=n_seq)]
        else:
            raise AssertionError(f"a field type the test does not know: {typ}")
    return out


@pytest.mark.parametrize("n_seq", [0, 1, 7])
def test_loop_codec_agrees_with_rclpy_both_ways(n_seq: int) -> None:
    """The nodes publish and take the loop topics as bytes: what they write must deserialize
    with rclpy to the same values, and what rclpy writes (also with a frame_id, which shifts
    the alignment) must decode to the same values."""
    from airspring_msgs import msg as am
    from rclpy.serialization import deserialize_message, serialize_message

    from hil_runtime.cdr import LoopCodec, header_tick

    rng = np.random.default_rng(n_seq)
    for msg_type in (
        am.RoadPreview,
        am.QuarterCarState,
        am.ActuatorCommand,
        am.ActuatorState,
        am.RigCommand,
        am.RigFeedback,
    ):
        codec = LoopCodec(msg_type)
        fields = _random_fields(msg_type, rng, n_seq)
        tick = int(rng.integers(2**40))
        data = codec.encode(tick, tick * 1_000_000, **dict(fields))
        back = deserialize_message(data, msg_type)
        assert back.tick == tick and back.header.frame_id == ""
        # what a reader in the publisher's process is given instead of the bytes
        assert codec.view(tick, fields) == codec.decode(data)
        assert back.header.stamp.sec * 10**9 + back.header.stamp.nanosec == tick * 1_000_000
        for name, v in fields.items():
            got = getattr(back, name)
            assert (list(got) == v) if isinstance(v, list) else got == v, (msg_type, name)
        m = msg_type()
        m.header.frame_id = "frame with 17 ch"[: 1 + n_seq]
        m.tick = tick
        for name, v in fields.items():
            setattr(m, name, v)
        dec = codec.decode(serialize_message(m))
        assert dec.tick == tick and header_tick(serialize_message(m)) == tick
        for name, v in fields.items():
            got = getattr(dec, name)
            assert (list(got) == v) if isinstance(v, list) else got == v, (msg_type, name)
        # an empty frame_id, as the nodes write: the decoders' one-unpack path
        m.header.frame_id = ""
        assert codec.decode(serialize_message(m)) == dec
        assert header_tick(serialize_message(m)) == tick == header_tick(data)
    with pytest.raises(ValueError, match="not given"):
        LoopCodec(am.RigCommand).encode(1, 1, z_set=0.0)
    with pytest.raises(ValueError, match="unknown field"):
        LoopCodec(am.RigCommand).encode(1, 1, z_set=0.0, dz_set=0.0, zset=1.0)
    with pytest.raises(ValueError, match="too short"):
        LoopCodec(am.RigCommand).decode(b"\x00\x01\x00\x00")


def test_clock_cdr_agrees_with_rclpy() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock

    from hil_runtime.cdr import clock_stamp_ns, encode_clock

    for ns in (0, 999_999, 1_000_000, 12_345_000_000, 3_600_000_000_000):
        back = deserialize_message(encode_clock(ns), Clock)
        assert back.clock.sec * 10**9 + back.clock.nanosec == ns
        m = Clock()
        m.clock.sec, m.clock.nanosec = divmod(ns, 10**9)
        assert clock_stamp_ns(serialize_message(m)) == ns
    with pytest.raises(ValueError, match="too short"):
        clock_stamp_ns(b"\x00\x01\x00\x00")
