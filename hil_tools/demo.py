"""scripts/demo: the paper's six HiL scenarios through the real node graph, then the report."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .analysis import analyze
from .orchestrator import Run, RunError
from .scenario import CONTROLLERS, ROADS, ScenarioError, apply_overrides, named


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__)
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder for the six run folders and the report (default: runs/demo "
        "in the repository, or runs/demo-<time> when that is taken)",
    )
    ap.add_argument(
        "--spring",
        choices=("thermo", "linear"),
        default="thermo",
        help="air spring of the virtual rig: 'thermo' (physical model with heat "
        "exchange and bellows friction, standing in for the real spring) or "
        "'linear' (eq. 7, the model's own)",
    )
    ap.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override for every scenario (see run_scenario)",
    )
    return ap


def _default_out() -> Path:
    """runs/demo in the repository, or runs/demo-<time> when an earlier demo is there."""
    root = Path(__file__).resolve().parents[1] / "runs"
    out = root / "demo"
    if out.exists() and any(out.iterdir()):  # an earlier demo: keep it, use a new one
        out = root / time.strftime("demo-%Y%m%d-%H%M%S")
    return out


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    out: Path = _default_out() if args.out is None else args.out
    if out.exists() and any(out.iterdir()):
        print(
            f"demo: error: {out} exists and is not empty; choose another --out "
            "(nothing was overwritten)",
            file=sys.stderr,
        )
        return 2
    t0 = time.monotonic()
    runs = []
    failed = []
    for road in ROADS:
        for ctrl in CONTROLLERS:
            name = f"{road}-{ctrl}-hil"
            try:
                sc = apply_overrides(named(name), [f"bridge.spring={args.spring}", *args.overrides])
                result = Run(sc, out / name).execute()
            except (ScenarioError, RunError) as exc:
                print(f"demo: error: {exc}", file=sys.stderr)
                return 2
            status = "ok" if result.ok else f"FAILED: {result.reason}"
            print(f"demo: {name}: {status} ({result.wall_s:.1f} s)", flush=True)
            runs.append(out / name)
            if not result.ok:
                failed.append(name)
    analyze(runs, out / "report")
    print(f"demo: report {out / 'report' / 'report.md'} ({time.monotonic() - t0:.0f} s in all)")
    if failed:
        print(f"demo: {len(failed)} run(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
