"""scripts/isolate — the loop's CPUs kept free of other work (a cpuset cgroup), and its undo."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import hil_tools.machine.isolate as _lib
from hil_runtime.cpus import (
    CpuListError,
    parse_cpulist,
)
from hil_tools.machine.isolate import (
    DEFAULT_STATE,
    STATE_ENV,
    ApplyError,
    IsolateError,
    default_state,
    isolate,
    isolate_lines,
    refuse,
    status,
    undo,
    undo_lines,
)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="isolate", description=(_lib.__doc__ or "").split("\n\n")[0])
    ap.add_argument("cpus", nargs="?", help="the CPUs to isolate, e.g. 1 or 2-3")
    ap.add_argument("--undo", action="store_true", help="restore the state before isolate")
    ap.add_argument("--status", action="store_true", help="say what is isolated now")
    ap.add_argument("--state", type=Path, help=f"default ${STATE_ENV} or {DEFAULT_STATE}")
    ap.add_argument("--cgroup-root", type=Path, help="cpuset cgroup to work in (default: found)")
    ap.add_argument("--no-irqs", action="store_true", help="leave the IRQ affinities alone")
    return ap


def main(argv: list[str] | None = None) -> int:
    """``scripts/isolate CPUS | --undo | --status``. Why root is checked here and not in
    :func:`isolate`: the functions also work on a test's own cgroup tree."""
    ap = parser()
    args = ap.parse_args(argv)
    if (args.cpus is not None) + args.undo + args.status != 1:
        ap.error("give CPUS, --undo or --status (one of them)")
    state_file: Path = args.state or default_state()
    try:
        if args.status:
            return status(state_file)
        cpus = parse_cpulist(args.cpus) if args.cpus is not None else frozenset()
        if os.geteuid() != 0:
            return refuse("needs root (sudo scripts/isolate ...): it changes cgroups and IRQs")
        if args.undo:
            u = undo(state_file)
            print("\n".join(undo_lines(u, state_file)))
            return 1 if u.get("left") else 0
        irqs = not args.no_irqs and args.cgroup_root is None
        s = isolate(cpus, state_file, args.cgroup_root, irqs)
    except (IsolateError, CpuListError, OSError) as exc:
        return refuse(str(exc))
    except ApplyError as exc:
        print(f"isolate: {exc}", file=sys.stderr)
        return 1
    print("\n".join(isolate_lines(s, state_file)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
