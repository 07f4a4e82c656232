"""scripts/run_scenario SCENARIO --out DIR [--set key=value ...]"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil_tools.run.orchestrator import DomainLease, Run, RunError
from hil_tools.run.scenario import ScenarioError, all_named, apply_overrides, apply_params, load


def parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/run_scenario``."""
    ap = argparse.ArgumentParser(
        prog="run_scenario",
        description="Run one HiL scenario through the real node graph and record it.",
    )
    ap.add_argument(
        "scenario",
        nargs="?",
        help="a named scenario ROAD-CONTROLLER-MODE (see --list) or a YAML file",
    )
    ap.add_argument("--out", type=Path, help="run folder to create (must not exist or be empty)")
    ap.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a field (duration_s=10) or a node parameter "
        "(controller.k_dz_b=-2000); repeatable",
    )
    ap.add_argument(
        "--params",
        dest="params_files",
        action="append",
        default=[],
        type=Path,
        metavar="FILE",
        help="a ROS params file over the scenario's parameters (as design_controller "
        "optimize|free --export writes it); repeatable, later files win, --set over all",
    )
    _machine_options(ap)
    ap.add_argument("--list", action="store_true", help="list the named scenarios")
    return ap


def _machine_options(ap: argparse.ArgumentParser) -> None:
    """How the run uses this machine: priority, idle CPUs, the ROS domain, the live view, the
    wiring."""
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=20,
        help="SCHED_FIFO priority of the processes where permitted (0: off)",
    )
    ap.add_argument(
        "--cpu-idle",
        action="store_true",
        help="let idle CPUs halt (no 0 us /dev/cpu_dma_latency request during the "
        "run): slower, but the machine's idle CPU time stays idle",
    )
    ap.add_argument(
        "--domain",
        type=int,
        metavar="N",
        help="ROS_DOMAIN_ID of the run (default: a free one); refused when another run holds it",
    )
    ap.add_argument(
        "--live",
        nargs="?",
        type=int,
        const=8765,
        metavar="PORT",
        help="serve the run to Foxglove (WebSocket, localhost, default port 8765; 0: any)",
    )
    ap.add_argument(
        "--live-rate",
        type=float,
        default=100.0,
        metavar="HZ",
        help="rate of the loop topics in the live view, by message stamp (default 100)",
    )
    ap.add_argument(
        "--compose",
        action="store_true",
        help="run the graph composed: the five nodes and the recorder in one process, one "
        "loop (the scenario field compose: true); default: one process per node",
    )


def main(argv: list[str] | None = None) -> int:
    ap = parser()
    args = ap.parse_args(argv)
    if args.list:
        print("\n".join(all_named()))
        return 0
    if not args.scenario or not args.out:
        ap.error("SCENARIO and --out are required")
    lease = None
    try:
        sc = apply_overrides(
            apply_params(load(args.scenario), args.params_files),
            args.overrides + (["compose=true"] if args.compose else []),
        )
        if args.domain is not None:
            lease = DomainLease(preferred=args.domain)
        if not 0 < args.live_rate <= 1000:
            raise RunError(f"--live-rate must be in (0, 1000] Hz, got {args.live_rate}")
        result = Run(
            sc,
            args.out,
            rt_priority=args.rt_priority,
            cpu_latency=not args.cpu_idle,
            lease=lease,
            live=None if args.live is None else (args.live, args.live_rate),
        ).execute()
    except (ScenarioError, RunError) as exc:
        print(f"run_scenario: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if lease is not None:
            lease.release()
    if not result.ok:
        print(f"run_scenario: run FAILED ({args.out}): {result.reason}", file=sys.stderr)
        return 1
    print(f"run_scenario: {sc.name} completed in {result.wall_s:.1f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
