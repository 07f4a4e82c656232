"""Cost of taking and publishing one loop message as an rclpy message object against as CDR
bytes through hil_runtime.cdr.LoopCodec (one process, a publisher and a subscription of
its own, QuarterCarState). Appends a section to bench/HISTORY.md.

    python bench/codec_bench.py [--no-write]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
N = 5000
REPEATS = 5
#: the field values of the benchmarked QuarterCarState
VALS = dict(z_b=0.1, dz_b=0.2, ddz_b=0.3, z_w=0.4, dz_w=0.5, z=0.6, dz=0.7, f_w=8.0, f_strut=9.0)


def bag_write_us(data: bytes) -> float:
    """Microseconds per ``BagRecorder.write`` of ``data`` (the recorder's bag writer)."""
    import tempfile

    from hil_runtime.cdr import LOOP_TOPICS
    from hil_runtime.sim_clock import BagRecorder

    times = []
    for _rep in range(REPEATS):
        with tempfile.TemporaryDirectory() as tmp:
            rec = BagRecorder(Path(tmp) / "bag", list(LOOP_TOPICS))
            topics = [t for t, _ in LOOP_TOPICS]
            t0 = time.perf_counter()
            for k in range(N):
                rec.write(topics[k % len(topics)], k * 1_000_000, data)
            times.append((time.perf_counter() - t0) / N * 1e6)
            rec.close()
    return statistics.median(times)


def drain(sub: Any, msg_type: Any, raw: bool) -> int:
    """Take what has arrived; return how many messages."""
    c = 0
    while sub.handle.take_message(msg_type, raw) is not None:
        c += 1
    return c


def measure(pub: Any, sub: Any, codec: Any, label: str, make: Any) -> tuple[float, float, int]:
    """Build + publish [us] of ``N`` samples, then take (+ decode) [us] of up to 1000."""
    msg_type = sub.msg_type
    drain(sub, msg_type, True)
    t0 = time.perf_counter()
    for k in range(N):
        pub.publish(make(k))
    build_pub = (time.perf_counter() - t0) / N
    time.sleep(0.5)
    raw = label.startswith("CDR")
    t0 = time.perf_counter()
    taken = 0
    while taken < 1000:  # take (and for bytes: decode) what arrived, up to 1000
        info = sub.handle.take_message(msg_type, raw)
        if info is None:
            break
        if raw:
            codec.decode(info[0])
        taken += 1
    take = (time.perf_counter() - t0) / max(taken, 1)
    return build_pub * 1e6, take * 1e6, taken


def report(rows: dict[str, tuple[float, ...]], bag_us: float) -> str:
    """The bench/HISTORY.md section."""
    lines = [
        "",
        "## Message codec (bench/codec_bench.py)",
        "",
        f"One process, QuarterCarState, {N} publishes to a local subscription; then up "
        f"to 1000 takes; the median of {REPEATS} alternating repetitions.",
        "",
        "form | build + publish [us] | take (+ decode) [us] | taken",
        "---|---|---|---",
    ]
    lines += [f"{k} | {a:.1f} | {b:.1f} | {n:.0f}" for k, (a, b, n) in rows.items()]
    lines += [
        "",
        f"Writing one such sample into a bag as the recorder does (rosbags MCAP, "
        f"serialized bytes, {N} samples over the 6 loop topics, the median of {REPEATS}): "
        f"{bag_us:.1f} us",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    import rclpy
    from airspring_msgs.msg import QuarterCarState
    from rclpy.node import Node

    from hil_runtime.cdr import LoopCodec
    from hil_runtime.qos import LOOP_QOS

    rclpy.init()
    node = Node("codec_bench")
    pub = node.create_publisher(QuarterCarState, "codec_bench", LOOP_QOS)
    sub = node.create_subscription(
        QuarterCarState, "codec_bench", lambda _m: None, LOOP_QOS, raw=True
    )
    time.sleep(1.0)
    codec = LoopCodec(QuarterCarState)
    vals = VALS

    def as_message(k: int) -> QuarterCarState:
        m = QuarterCarState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        m.tick = k
        for name, v in vals.items():
            setattr(m, name, v)
        return m

    forms = (
        ("rclpy message object", as_message),
        ("CDR bytes (LoopCodec)", lambda k: codec.encode(k, k * 1_000_000, **vals)),
    )
    runs: dict[str, list[tuple[float, float, int]]] = {label: [] for label, _ in forms}
    for _rep in range(REPEATS):  # alternating, the median of each (a noisy VM)
        for label, make in forms:
            runs[label].append(measure(pub, sub, codec, label, make))
    rows = {
        label: tuple(statistics.median(r[i] for r in rs) for i in range(3))
        for label, rs in runs.items()
    }
    rclpy.shutdown()
    text = report(rows, bag_write_us(codec.encode(1, 1_000_000, **vals)))
    print(text)
    if not args.no_write:
        with open(HERE / "HISTORY.md", "a") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
