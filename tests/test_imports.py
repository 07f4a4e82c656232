"""What each package may import (docs/reference/layout.md), checked on the source."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "ros_ws" / "src"
OURS = {
    "hil_runtime",
    "quarter_car_sim",
    "test_rig_bridge",
    "suspension_controller",
    "airspring_graph",
    "airspring_compose",
    "hil_tools",
}
#: package -> the packages of ours it may import
ALLOWED = {
    "hil_runtime": set(),
    "quarter_car_sim": {"hil_runtime"},
    "test_rig_bridge": {"hil_runtime", "quarter_car_sim"},
    "suspension_controller": {"hil_runtime", "quarter_car_sim"},
    "airspring_graph": {
        "hil_runtime",
        "quarter_car_sim",
        "test_rig_bridge",
        "suspension_controller",
    },
    "airspring_compose": {
        "hil_runtime",
        "quarter_car_sim",
        "test_rig_bridge",
        "suspension_controller",
    },
}
#: modules that must not import ROS (rclpy or anything built on it)
ROS = {
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "diagnostic_msgs",
    "rosgraph_msgs",
    "std_msgs",
}
PURE = [
    "quarter_car_sim/models",
    "quarter_car_sim/params.py",
    "quarter_car_sim/cores.py",
    "hil_runtime/basics.py",
    "hil_runtime/wiring.py",
    "hil_runtime/vocabulary.py",
    "hil_runtime/contract.py",
    "hil_runtime/cdr.py",
    "hil_runtime/params.py",
    "hil_runtime/loopcore.py",
    "hil_runtime/ticks.py",
    "hil_runtime/pacing.py",
    "test_rig_bridge/rig.py",
    "test_rig_bridge/params.py",
    "test_rig_bridge/loop.py",
    "suspension_controller/control.py",
    "suspension_controller/params.py",
    "airspring_graph",
]


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def _files(rel: str) -> list[Path]:
    pkg = rel.split("/")[0]
    p = SRC / pkg / rel
    return sorted(p.rglob("*.py")) if p.is_dir() else [p]


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_a_package_imports_only_the_packages_below_it(package: str) -> None:
    for f in _files(package):
        bad = (_imports(f) & OURS) - ALLOWED[package] - {package}
        assert not bad, f"{f.relative_to(SRC)} imports {sorted(bad)}"


@pytest.mark.parametrize("rel", PURE)
def test_pure_modules_import_no_ros(rel: str) -> None:
    files = _files(rel)
    assert files
    for f in files:
        bad = _imports(f) & ROS
        assert not bad, f"{f.relative_to(SRC)} imports {sorted(bad)}"


#: every executable a run starts, by module; each starts in a fresh interpreter per run
NODE_MODULES = [
    "quarter_car_sim.nodes.road_preview",
    "quarter_car_sim.nodes.plant",
    "quarter_car_sim.nodes.actuator_valve",
    "hil_runtime.sim_clock",
    "suspension_controller.node",
    "test_rig_bridge.node",
    "test_rig_bridge.emulator",
    "airspring_compose.compose",
]
#: what a node must not import at start-up: scipy.signal and python-control cost about 1 s
#: and 2 s of CPU per process, scipy.linalg about 0.4 s, paid by every node of every run
#: (issue 23): the models' discretizations are in numpy (quarter_car_sim.models.matrix)
HEAVY = ("scipy", "control", "matplotlib", "pandas", "rosbags")
#: what the nodes build when they start: the quarter car, the actuator, every road, the rig
NODE_MODELS = (
    "from quarter_car_sim.cores import ActuatorLoop, PlantLoop, RoadLoop\n"
    "from quarter_car_sim.models.quarter_car import QuarterCarParams, StrutMode\n"
    "from quarter_car_sim.models.road import make_road\n"
    "from test_rig_bridge.rig import TestRig\n"
    "ActuatorLoop(); TestRig()\n"
    "for mode in StrutMode: PlantLoop(QuarterCarParams(), mode)\n"
    "for kind in ('stochastic', 'iso8608', 'bump', 'sweep', 'flat'):\n"
    "    RoadLoop(make_road(kind, seed=1), preview_ticks=100).compute(0, {})\n"
)


def test_node_executables_start_without_scipy_or_control() -> None:
    import subprocess
    import sys

    code = (
        "import importlib, sys\n"
        f"for m in {NODE_MODULES!r}: importlib.import_module(m)\n"
        f"{NODE_MODELS}"
        f"print(sorted({{k.split('.')[0] for k in sys.modules}} & set({HEAVY!r})))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
