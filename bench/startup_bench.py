"""What a run costs before and after its loop (issue 23): the CPU each node executable spends on
its imports, and the phases of a short lockstep run through the orchestrator.

1. For every executable a run starts (the module behind its entry point), a fresh interpreter
   imports it and reports ``time.process_time()``: the CPU of the interpreter's start-up and
   the module's imports, paid by every node of every run.
2. ``bump-preview-hil`` with ``duration_s=2`` in lockstep, one process per node and composed,
   in alternating rounds: from the processes' start to the recorder's "graph ready"
   (``manifest.json`` is written when every process has been started), the loop (the
   recorder's ``wall_time_s``), and the whole ``Run.execute``; and the CPU of the run: every
   process it started (``RUSAGE_CHILDREN``: each ``ros2 run`` wrapper waits for its node, the
   orchestrator for the wrappers) and the orchestrator's own (this process's).

Results: ``bench/startup.json`` (and printed, for bench/RESULTS.md).

    python bench/startup_bench.py [--rounds 3] [--out bench/startup.json] [--label TEXT]

For an A/B, run it alternately in two checkouts' environments with ``--out`` and ``--label``.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import apply_overrides, named

HERE = Path(__file__).resolve().parent
MODULES = {
    "road_preview": "quarter_car_sim.nodes.road_preview",
    "plant": "quarter_car_sim.nodes.plant",
    "actuator_valve": "quarter_car_sim.nodes.actuator_valve",
    "sim_clock": "hil_runtime.sim_clock",
    "controller": "suspension_controller.node",
    "bridge": "test_rig_bridge.node",
    "rig_emulator": "test_rig_bridge.emulator",
    "compose": "airspring_compose.compose",
}


def import_cpu(module: str, tries: int = 3) -> float:
    """The smallest CPU [s] of a fresh interpreter that imports ``module``."""
    code = f"import time, {module}; print(time.process_time())"
    out = []
    for _ in range(tries):
        res = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        out.append(float(res.stdout.strip()))
    return min(out)


def _ready_after(out: Path) -> float:
    """Seconds from manifest.json (every process started) to the recorder's "graph ready"."""
    started = (out / "manifest.json").stat().st_mtime
    for log in sorted((out / "logs").glob("*.log")):  # sim_clock.log, or compose.log
        for line in log.read_text().splitlines():
            if "graph ready" in line:
                return float(line.split("[")[2].split("]")[0]) - started
    raise RuntimeError(f"no 'graph ready' in {out}/logs")


def run_phases(compose: bool, work: Path) -> dict[str, float]:
    out = work / f"run-{compose}"
    shutil.rmtree(out, ignore_errors=True)
    sc = apply_overrides(named("bump-preview-hil"), ["duration_s=2.0", f"compose={compose}"])
    c0, s0 = resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.monotonic()
    res = Run(sc, out, progress=False).execute()
    total = time.monotonic() - t0
    c1, s1 = resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)
    if not res.ok:
        raise RuntimeError(res.reason)
    timing = json.loads((out / "timing.json").read_text())
    return {
        "ready_after_s": round(_ready_after(out), 3),
        "loop_s": round(float(timing["wall_time_s"]), 3),
        "total_s": round(total, 3),
        "graph_cpu_s": round(c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime, 3),
        "orchestrator_cpu_s": round(s1.ru_utime + s1.ru_stime - s0.ru_utime - s0.ru_stime, 3),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=HERE / "startup.json")
    ap.add_argument("--label", default="", help="what was measured (for an A/B)")
    args = ap.parse_args()
    imports = {name: round(import_cpu(mod), 3) for name, mod in MODULES.items()}
    rounds: dict[str, list[dict[str, float]]] = {"multi": [], "composed": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for compose in (False, True):
                rounds["composed" if compose else "multi"].append(run_phases(compose, Path(tmp)))
    summary = {
        wiring: {k: round(float(np.median([r[k] for r in rs])), 3) for k in rs[0]}
        for wiring, rs in rounds.items()
    }
    doc = {
        "label": args.label,
        "when": time.strftime("%Y-%m-%d %H:%M"),
        "import_cpu_s": imports,
        "runs": rounds,
        "median": summary,
    }
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print("import CPU [s]: " + ", ".join(f"{k} {v}" for k, v in imports.items()))
    for wiring, s in summary.items():
        print(f"{wiring}: median of {args.rounds}: " + ", ".join(f"{k} {v}" for k, v in s.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
