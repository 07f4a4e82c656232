"""scripts/rt_check — the machine's real-time readiness on one page."""

from __future__ import annotations

import argparse
import json
import platform
from dataclasses import asdict
from pathlib import Path
from typing import Any

import hil_tools.machine.rtcheck as _lib
from hil_runtime.cpus import format_cpulist, online_cpus
from hil_tools.machine.rtcheck import (
    BUDGET,
    cpus_online_at,
    default_cpu,
    findings,
    header,
    measure,
    page,
    read,
    ready,
)


def _seconds(text: str) -> float:
    """``--seconds``: a positive duration, an hour at most."""
    value = float(text)
    if not 0 < value <= 3600:
        raise argparse.ArgumentTypeError(f"seconds must be above 0 and at most 3600, not {text}")
    return value


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        "scripts/rt_check", description=(_lib.__doc__ or "").split("\n")[0]
    )
    ap.add_argument("--seconds", type=_seconds, default=10.0, help="floor length (default 10)")
    ap.add_argument("--cpu", type=int, help="the loop's CPU (default: first isolated, or last)")
    ap.add_argument("--priority", type=int, default=20, help="SCHED_FIFO priority (default 20)")
    ap.add_argument("--load", action="store_true", help="the floor also beside the load")
    ap.add_argument("--json", type=Path, help="write everything to this JSON file")
    ap.add_argument("--root", type=Path, default=Path("/"), help="read /sys and /proc here")
    return ap


def main(argv: list[str] | None = None) -> int:
    """The page on stdout (and ``--json``); 0 whatever it finds, 2 on bad arguments."""
    ap = parser()
    a = ap.parse_args(argv)
    if not 1 <= a.priority <= 99:
        ap.error(f"--priority must be 1..99, not {a.priority}")
    online = online_cpus()
    if a.cpu is not None and a.cpu not in online:
        ap.error(f"--cpu {a.cpu} is not online (online: {format_cpulist(online)})")
    cpu = a.cpu if a.cpu is not None else default_cpu(a.root)
    found = findings(a.root, priority=a.priority)
    report: dict[str, Any] = {
        "machine": {
            "header": header(a.root),
            "cpus_online": format_cpulist(cpus_online_at(a.root)),
            "kernel": read(a.root, "proc/sys/kernel/osrelease") or platform.release(),
            "loop_cpu": cpu,
        },
        "findings": [asdict(f) for f in found],
        "warnings": sum(f.verdict == "warn" for f in found),
        "budget_share_1ms": BUDGET,
    }
    measure(a, cpu, report)
    report["ready"] = ready(report)
    print("\n".join(page(report)))
    if a.json is not None:
        a.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
