"""The C rig server's own timing in real time, against the machine's floor in the same sitting.

Alternating rounds of (1) the floor: ``machine_latency.measure``, an empty SCHED_FIFO
``clock_nanosleep(TIMER_ABSTIME)`` loop at 1 kHz, and (2) rig_link_c's ``rig_server --clock
realtime --rt-priority P`` with a session open: a client (this script, the reference
implementation's Sender/Receiver) sends a COMMAND every millisecond and counts the FEEDBACKs.
The server measures its own loop's release delay (how late it wakes for each period) and logs
p50/p99/max and the periods 1 ms or more late in its exit line; the client measures the
round-trip time. Results: ``bench/rig_server.json`` (and the table printed, for
bench/RESULTS.md).

    python bench/rig_server_bench.py [--seconds 20] [--rounds 2] [--priority 20]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from machine_latency import measure  # noqa: E402

from hil_runtime.vocabulary import ClockMode  # noqa: E402
from test_rig_bridge import rig_link as rl  # noqa: E402

SERVER = HERE.parent / "rig_link_c" / "build" / "rig_server"


def _client(port: int, key: bytes, seconds: float) -> dict[str, float]:
    """Handshake, then a COMMAND every millisecond for ``seconds``; the FEEDBACKs counted."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.2)
    rx = rl.Receiver(key, rl.Role.CLIENT)
    nonce = rl.new_nonce()
    rx.expect_welcome(nonce)
    sock.sendto(rl.Sender(key).pack(rl.Hello(nonce), time.monotonic_ns()), ("127.0.0.1", port))
    while rx.session_id is None:
        rx.accept(sock.recv(256))
    tx = rl.Sender(key, rx.session_id)
    sock.setblocking(False)
    rtts: list[int] = []
    t0 = time.monotonic_ns()
    k = 0
    while time.monotonic_ns() - t0 < seconds * 1e9:
        due = t0 + k * 1_000_000
        while time.monotonic_ns() < due:
            pass
        cmd = rl.Command(k, 0.001 * np.sin(k * 1e-3), 0.0, 0.0, 0.0022, 0, rl.CommandFlag.ENABLE)
        sock.sendto(tx.pack(cmd, time.monotonic_ns()), ("127.0.0.1", port))
        k += 1
        while True:
            try:
                d = rx.accept(sock.recv(256))
            except BlockingIOError:
                break
            if d is not None and isinstance(d.body, rl.Feedback):
                rtts.append(time.monotonic_ns() - d.body.echo_t_send_ns)
    sock.sendto(tx.pack(rl.Bye(), time.monotonic_ns()), ("127.0.0.1", port))
    r = np.asarray(rtts, dtype=float) / 1e3
    return {
        "commands": k,
        "feedback": int(r.size),
        "rtt_p50_us": float(np.percentile(r, 50)) if r.size else float("nan"),
        "rtt_p99_us": float(np.percentile(r, 99)) if r.size else float("nan"),
    }


def server_round(seconds: float, priority: int) -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        key_file = Path(tmp) / "rig.key"
        key = rl.write_key(key_file)
        ready, log = Path(tmp) / "port", Path(tmp) / "rig.jsonl"
        proc = subprocess.Popen(
            [str(SERVER), "--port", "0", "--ready", str(ready), "--key-file", str(key_file),
             "--clock", ClockMode.REALTIME.value, "--command-timeout-ms", "250", "--log", str(log),
             "--rt-priority", str(priority)],
        )  # fmt: skip
        try:
            end = time.monotonic() + 10
            while not ready.exists() and time.monotonic() < end:
                time.sleep(0.01)
            client = _client(int(ready.read_text()), key, seconds)
            time.sleep(0.5)
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=10)
        events = [json.loads(x) for x in log.read_text().splitlines()]
    exit_ = events[-1]
    return {
        "release_delay_us": exit_["release_delay_us"],
        "not_applied": [e["event"] for e in events if e["event"].endswith("not_applied")],
        "rejected": exit_["rejected"],
        "client": client,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--priority", type=int, default=20)
    ap.add_argument("--out", default=str(HERE / "rig_server.json"))
    args = ap.parse_args()
    if not SERVER.exists():
        print(f"{SERVER}: not built (scripts/setup builds rig_link_c)", file=sys.stderr)
        return 2
    rounds = []
    for i in range(args.rounds):
        floor = measure(args.seconds, args.priority)
        server = server_round(args.seconds, args.priority)
        rounds.append({"round": i + 1, "floor": floor, "server": server})
        d = server["release_delay_us"]
        print(
            f"round {i + 1}: floor p50 {floor['p50_us']:.0f} us p99 {floor['p99_us']:.0f} us, "
            f"{floor['over_1ms']}/{floor['samples']} >= 1 ms; server p50 {d['p50']} us p99 "
            f"{d['p99']} us max {d['max']} us, {d['late_1ms']}/{d['periods']} >= 1 ms; "
            f"client {server['client']}",
            flush=True,
        )
    result = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "seconds": args.seconds,
        "priority": args.priority,
        "uid": os.getuid(),
        "rounds": rounds,
    }
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
