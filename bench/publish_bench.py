"""Cost of one Fast DDS publish (reliable, transient local, keep-last 1000, as the loop topics)
from one rclpy process to N reader processes, at about 1 kHz with the publisher sleeping in
between, as a node does, with the run's Fast DDS profile (config/fastdds_profile.xml). Run with
and without a 0 us /dev/cpu_dma_latency request.

    python bench/publish_bench.py [--readers 0 1 3] [--cpu-latency] [--type clock]
prints one JSON line per reader count: median and mean publish time [us].

``--type clock`` publishes rosgraph_msgs/Clock instead of the loop's RigCommand: a bounded,
plain type (no string, no sequence), for which Fast DDS may use data sharing between the
processes (the loop's types carry std_msgs/Header, whose frame_id is an unbounded string, so
they cannot); the row says whether Fast DDS made data-sharing segments (/dev/shm).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SUB_S = 8.0


def _qos() -> Any:
    from hil_runtime.qos import LOOP_QOS

    return LOOP_QOS


def _msg_type(kind: str) -> Any:
    if kind == "clock":
        from rosgraph_msgs.msg import Clock

        return Clock
    from airspring_msgs.msg import RigCommand

    return RigCommand


def _payload(kind: str, k: int) -> bytes:
    from hil_runtime.cdr import LoopCodec, encode_clock

    if kind == "clock":
        return encode_clock(k * 1_000_000)
    return LoopCodec(_msg_type(kind)).encode(k, k * 1_000_000, z_set=0.0, dz_set=0.0)


def _datasharing_segments() -> int:
    return sum(1 for p in Path("/dev/shm").iterdir() if "datasharing" in p.name)


def reader(kind: str = "rig_command") -> None:
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.node import Node

    msg_type = _msg_type(kind)
    rclpy.init()
    node = Node(f"reader_{os.getpid()}")
    sub = node.create_subscription(msg_type, "bench", lambda _m: None, _qos(), raw=True)
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    end = time.monotonic() + SUB_S
    while time.monotonic() < end:
        ws.clear_entities()
        ws.add_subscription(sub.handle)
        ws.wait(int(0.1e9))
        while sub.handle.take_message(msg_type, True) is not None:
            pass


def publisher(n_readers: int, samples: int = 3000, kind: str = "rig_command") -> dict[str, Any]:
    import rclpy
    from rclpy.node import Node

    cmd = [sys.executable, __file__, "--reader", "--type", kind]
    procs = [subprocess.Popen(cmd) for _ in range(n_readers)]
    segments = 0
    try:
        rclpy.init()
        node = Node("bench_publisher")
        pub = node.create_publisher(_msg_type(kind), "bench", _qos())
        end = time.monotonic() + 5.0
        while pub.get_subscription_count() < n_readers and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.5)
        ts = []
        for k in range(samples):
            data = _payload(kind, k)
            t0 = time.perf_counter()
            pub.publish(data)
            ts.append(time.perf_counter() - t0)
            time.sleep(0.0008)
        segments = _datasharing_segments()
        rclpy.shutdown()
    finally:
        for p in procs:
            p.wait(timeout=SUB_S + 10)
    return {
        "type": kind,
        "datasharing_segments": segments,
        "readers": n_readers,
        "median_us": round(statistics.median(ts) * 1e6, 1),
        "mean_us": round(statistics.mean(ts) * 1e6, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reader", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--readers", type=int, nargs="+", default=[0, 1, 3])
    ap.add_argument(
        "--cpu-latency",
        action="store_true",
        help="hold a 0 us /dev/cpu_dma_latency request while measuring",
    )
    ap.add_argument("--type", choices=("rig_command", "clock"), default="rig_command")
    args = ap.parse_args()
    if args.reader:
        reader(args.type)
        return
    from hil_tools.machine.realtime import CpuLatencyRequest
    from hil_tools.run.orchestrator import FASTDDS_PROFILE

    # the Fast DDS profile the orchestrator gives a run (unless the user has one)
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILE))
    req = CpuLatencyRequest(args.cpu_latency)
    try:
        for n in args.readers:
            # each count in a fresh process (rclpy is initialised once per process)
            out = subprocess.run(
                [
                    sys.executable,
                    "-c",
                    f"import json, sys; sys.path.insert(0, {str(HERE)!r}); import publish_bench"
                    f" as b; print(json.dumps(b.publisher({n:d}, kind={args.type!r})))",
                ],
                capture_output=True,
                text=True,
                check=True,
            )
            row = json.loads(out.stdout.strip().splitlines()[-1])
            row["cpu_dma_latency"] = req.reason
            print(json.dumps(row), flush=True)
    finally:
        req.release()


if __name__ == "__main__":
    main()
