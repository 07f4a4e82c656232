"""scripts/demo: the paper's six HiL scenarios through the real node graph, then the report.

``--characterize`` first runs the lab's first step on the virtual thermodynamic rig: the
component tests (``actuator-prbs-hil``, ``spring-sine-grid-hil``), identifies G_Act and the air
spring from their bags (``scripts/identify``), and then compares the six runs with the fitted
models' linear prediction as well as with the paper's (docs, "Characterize before HiL")."""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import shutil
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from hil_tools.analysis.runs import analyze
from hil_tools.run.domain import ROOT
from hil_tools.run.orchestrator import Run, RunError
from hil_tools.run.scenario import CONTROLLERS, ROADS, ScenarioError, apply_overrides, named

if TYPE_CHECKING:
    from quarter_car_sim.fitted import FittedModels


def parser() -> argparse.ArgumentParser:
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
        "--characterize",
        action="store_true",
        help="component tests and identification first; the report compares the runs with "
        "the fitted models too",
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
    root = ROOT / "runs"
    out = root / "demo"
    if out.exists() and any(out.iterdir()):  # an earlier demo: keep it, use a new one
        out = root / time.strftime("demo-%Y%m%d-%H%M%S")
    return out


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    out: Path = _default_out() if args.out is None else args.out
    if out.exists() and any(out.iterdir()):
        print(
            f"demo: error: {out} exists and is not empty; choose another --out "
            "(nothing was overwritten)",
            file=sys.stderr,
        )
        return 2
    t0 = time.monotonic()
    fitted: FittedModels | None = None
    notes: list[str] = []
    if args.characterize:
        try:
            fitted, notes = characterize(out / "characterize")
        except (ScenarioError, RunError, CharacterizeError) as exc:
            print(f"demo: error: {exc}", file=sys.stderr)
            return 2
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
    analyze(runs, out / "report", fitted=fitted, mat=True)
    if notes:
        _append_characterization(out / "report", out / "characterize" / "identified", notes)
    print(f"demo: report {out / 'report' / 'report.md'} ({time.monotonic() - t0:.0f} s in all)")
    if failed:
        print(f"demo: {len(failed)} run(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


class CharacterizeError(RuntimeError):
    """A component test failed or could not be identified."""


def characterize(out: Path) -> tuple[FittedModels, list[str]]:
    """The component tests, their identification, and the fitted models for the analysis:
    the spring's stiffness at the tested amplitude nearest to the HiL runs' compression
    (sqrt 2 sigma_z of the paper's model of the passive stochastic run)."""
    from hil_tools.analysis.runs import model_prediction
    from hil_tools.cli.identify import main as identify
    from hil_tools.run.scenario import COMPONENT_TESTS
    from quarter_car_sim import fitted as fitted_models

    for name in COMPONENT_TESTS:
        result = Run(named(name), out / name).execute()
        print(f"demo: {name}: {'ok' if result.ok else 'FAILED: ' + str(result.reason)}")
        if not result.ok:
            raise CharacterizeError(f"{name} failed: {result.reason}")
    ident = out / "identified"
    notes = []
    for what, run in (("actuator", "actuator-prbs-hil"), ("spring", "spring-sine-grid-hil")):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = identify([what, str(out / run), "--out", str(ident)])
        print(buf.getvalue(), end="")
        if rc:
            raise CharacterizeError(f"the {what} could not be identified from {out / run}")
        notes.append(buf.getvalue())
    sigma_z = model_prediction(named("stochastic-passive-hil")).get("compression_std_m", 0.005)
    amp_mm = math.sqrt(2) * float(sigma_z) * 1e3
    fitted = fitted_models.load(ident / "actuator.yaml", ident / "spring.yaml", amp_mm)
    notes.append(
        f"The spring's stiffness for the linear model: the tested amplitude nearest to "
        f"sqrt(2) sigma_z = {amp_mm:.1f} mm of the paper's model of stochastic-passive-hil."
    )
    return fitted, notes


def _append_characterization(report: Path, ident: Path, notes: list[str]) -> None:
    """The component tests' results and plots at the end of the report."""
    lines = ["", "## Characterization: component tests on the rig, identified", ""]
    for note in notes:
        lines += ["```", note.strip(), "```", ""]
    for png, title in (
        ("actuator_frf.png", "G_Act: frequency response, fit and coherence"),
        ("actuator_validation.png", "G_Act: validation on the held-out data"),
        ("spring_stiffness.png", "Air spring: |K*| and loss angle over frequency"),
        ("spring_loops.png", "Air spring: hysteresis loops"),
    ):
        shutil.copy(ident / png, report / png)
        lines += [f"### {title}", "", f"![{title}]({png})", ""]
    with open(report / "report.md", "a", encoding="utf-8") as fh:
        fh.write("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
