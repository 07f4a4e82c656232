"""python -m hil_tools.cli.fault_proxy — the fault-injecting UDP proxy between the bridge and the
rig server.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType

from hil_tools.run.fault_proxy import DIRECTIONS, Faults, UdpFaultProxy, parse_address


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m hil_tools.cli.fault_proxy",
        description="Fault-injecting UDP proxy; prints its stats as JSON on SIGINT/SIGTERM.",
    )
    ap.add_argument("--listen", type=parse_address, required=True, help="HOST:PORT (0: pick)")
    ap.add_argument("--target", type=parse_address, required=True, help="server HOST:PORT")
    ap.add_argument("--direction", choices=("both", *DIRECTIONS), default="both")
    floats = {
        "loss": 0.0,
        "burst_start_s": 0.0,
        "burst_s": 0.0,
        "duplicate": 0.0,
        "reorder": 0.0,
        "reorder_timeout_s": 0.050,
        "delay_spike": 0.0,
        "delay_spike_s": 0.020,
        "bit_flip": 0.0,
        "truncate": 0.0,
        "oversize": 0.0,
        "replay": 0.0,
    }
    for name, default in floats.items():
        ap.add_argument("--" + name.replace("_", "-"), dest=name, type=float, default=default)
    ap.add_argument("--replay-age", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point: run the proxy until SIGINT/SIGTERM, then print the stats, return 0."""
    args = vars(parser().parse_args(argv))
    listen, target = args.pop("listen"), args.pop("target")
    try:
        faults = Faults(**args)
    except ValueError as e:
        print(f"fault_proxy: {e}", file=sys.stderr)
        return 2
    done = threading.Event()

    def _on_signal(signum: int, frame: FrameType | None) -> None:
        done.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    proxy = UdpFaultProxy(listen, target, faults).start()
    host, port = proxy.address
    print(
        json.dumps({"listen": f"{host}:{port}", "target": f"{target[0]}:{target[1]}"}),
        file=sys.stderr,
        flush=True,
    )
    while not done.wait(0.5):
        pass
    proxy.stop()
    print(json.dumps(proxy.stats(), sort_keys=True), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
