"""scripts/run_sweep SWEEP.yaml --out DIR [--jobs N]: a grid of scenarios, several graphs at
once (each on its own ROS domain), one table of results.

A sweep file::

    base: stochastic-skyhook-hil        # a named scenario or a scenario file
    set: [duration_s=15]                # overrides for every run (optional)
    grid:                               # every combination of these overrides
      controller.k_dz_b: [-1000, -1750, -2500]
      seed: [0, 1]
    # or instead of grid:  list: [[controller.k_dz_b=-1000], [controller.k_dz_b=-2500]]

Writes DIR/<run name>/ for every combination (run folder + metrics.json) and
DIR/results.csv, DIR/results.md.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import yaml

from airspring_graph import metrics

from .analysis import analyze
from .orchestrator import Run, RunError
from .scenario import ScenarioError, apply_overrides, load

#: The metrics of the results table, after run, overrides and status.
COLUMNS = tuple(
    m.name
    for m in (
        metrics.BODY_ACC_STD,
        metrics.BODY_ACC_STD_0P1_1HZ,
        metrics.BODY_ACC_WK_RMS,
        metrics.WHEEL_LOAD_STD_REL,
        metrics.COMPRESSION_STD,
        metrics.ACTUATOR_FORCE_STD,
        metrics.BODY_ACC_PEAK,
        metrics.MISSING_TICKS,
        metrics.OVERRUNS,
        metrics.COMPLETE,
    )
)


def combinations(spec: dict[str, Any]) -> list[list[str]]:
    unknown = set(spec) - {"base", "set", "grid", "list"}
    if unknown:
        raise ScenarioError(f"sweep: unknown field(s) {sorted(unknown)}")
    if "base" not in spec:
        raise ScenarioError("sweep: missing field 'base'")
    if ("grid" in spec) == ("list" in spec):
        raise ScenarioError("sweep: give exactly one of 'grid' or 'list'")
    if "grid" in spec:
        grid = spec["grid"]
        if not isinstance(grid, dict) or not grid:
            raise ScenarioError("sweep: 'grid' must map override keys to lists of values")
        keys = list(grid)
        for k in keys:
            if not isinstance(grid[k], list) or not grid[k]:
                raise ScenarioError(f"sweep: grid.{k} must be a non-empty list")
        return [
            [f"{k}={v}" for k, v in zip(keys, vals, strict=True)]
            for vals in itertools.product(*(grid[k] for k in keys))
        ]
    items = spec["list"]
    if not isinstance(items, list) or not all(isinstance(i, list) for i in items):
        raise ScenarioError("sweep: 'list' must be a list of lists of key=value overrides")
    return [[str(x) for x in i] for i in items]


def _scenarios(sweep: Path, out: Path) -> list[tuple[Any, list[str]]]:
    """The sweep's scenarios with their overrides; checks that ``out`` is free."""
    spec = yaml.safe_load(sweep.read_text())
    if not isinstance(spec, dict):
        raise ScenarioError("sweep: the file must be a mapping")
    combos = combinations(spec)
    base = apply_overrides(load(str(spec["base"])), [str(s) for s in spec.get("set", [])])
    scenarios = []
    for i, combo in enumerate(combos):
        sc = apply_overrides(base, combo)
        sc.name = f"{base.name}--{i:03d}"
        scenarios.append((sc, combo))
    if out.exists() and any(out.iterdir()):
        raise RunError(f"{out} exists and is not empty (nothing was overwritten)")
    return scenarios


def _write_tables(out: Path, rows: list[dict[str, Any]]) -> None:
    """``out/results.csv`` and ``out/results.md``: one row per run."""
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    md = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    for r in rows:
        md.append(
            "| "
            + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values())
            + " |"
        )
    (out / "results.md").write_text("\n".join(md) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="run_sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--jobs",
        type=int,
        default=max(1, (os.cpu_count() or 2) // 2),
        help="graphs at once (default: one per two cores; each graph is six processes, "
        "their CPU load: bench/RESULTS.md)",
    )
    args = ap.parse_args(argv)
    try:
        scenarios = _scenarios(args.sweep, args.out)
    except (ScenarioError, RunError, OSError, yaml.YAMLError) as exc:
        print(f"run_sweep: error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)

    def one(item: tuple[Any, list[str]]) -> tuple[Any, list[str], Any]:
        sc, combo = item
        return sc, combo, Run(sc, args.out / sc.name, progress=False).execute()

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(one, scenarios))
    rows = []
    for sc, combo, res in results:
        m = analyze([res.out], plots=False)[0] if (res.out / "bag").exists() else {}
        rows.append(
            {
                "run": sc.name,
                "overrides": " ".join(combo),
                "status": res.status,
                **{c: m.get(c) for c in COLUMNS},
            }
        )
        print(f"run_sweep: {sc.name} [{' '.join(combo)}]: {res.status}")
    _write_tables(args.out, rows)
    print(f"run_sweep: {len(rows)} runs -> {args.out / 'results.md'}")
    return 0 if all(r["status"] == "completed" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
