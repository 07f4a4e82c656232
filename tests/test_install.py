"""The toolkit is an installed distribution: ``hil_tools`` imports from any folder without a
``PYTHONPATH`` set by hand, its version is the ROS packages' one, and its console entry points
work."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import hil_tools

ROOT = Path(__file__).resolve().parents[1]


def _env_without_root() -> dict[str, str]:
    """The environment, with the repository taken off PYTHONPATH (env.sh's colcon paths stay)."""
    env = dict(os.environ)
    parts = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    keep = [p for p in parts if Path(p).resolve() != ROOT]
    env["PYTHONPATH"] = os.pathsep.join(keep)
    return env


def test_the_version_is_the_packages_one() -> None:
    assert hil_tools.__version__ == metadata.version("airspring-hil")
    versions = {
        xml.parent.name: re.search(r"<version>([^<]+)</version>", xml.read_text()).group(1)  # type: ignore[union-attr]
        for xml in sorted((ROOT / "ros_ws" / "src").glob("*/package.xml"))
    }
    assert versions and set(versions.values()) == {hil_tools.__version__}, versions


def test_hil_tools_imports_from_any_folder(tmp_path: Path) -> None:
    code = (
        "import hil_tools, hil_tools.analysis.runs, hil_tools.campaign.sweep; "
        "print(hil_tools.__file__)"
    )
    res = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=_env_without_root(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert Path(res.stdout.strip()).resolve() == ROOT / "hil_tools" / "__init__.py"


def test_no_script_sets_pythonpath_by_hand() -> None:
    files = [*(ROOT / "scripts").iterdir(), *(ROOT / "bench").glob("*"), ROOT / "env.sh"]
    setters = [
        f.relative_to(ROOT).as_posix()
        for f in files
        if f.is_file() and re.search(r"PYTHONPATH=|sys\.path\.insert\(0, str\(ROOT", f.read_text())
    ]
    assert setters == []


@pytest.mark.parametrize(
    "entry", ["airspring-analyze-bag", "airspring-run-sweep", "airspring-run-scenario"]
)
def test_console_entry_points_answer_help(entry: str, tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name(entry)
    assert exe.exists(), f"{exe}: not installed (scripts/setup installs pyproject.toml)"
    res = subprocess.run(
        [str(exe), "--help"], cwd=tmp_path, env=_env_without_root(), capture_output=True,
        text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0 and "usage" in res.stdout.lower(), res.stdout + res.stderr


def test_setups_side_by_side_leave_the_environment_whole() -> None:
    """scripts/test runs scripts/lint and scripts/docs side by side, each running scripts/setup:
    setups at once take turns (a lock) and an up-to-date environment is left as it is. Before,
    each rewrote the venv's mode file; one read it half-written and removed the venv under the
    other (a fresh clone, 2026-12-22)."""
    mode = ROOT / ".venv" / "airspring-mode"
    before = (mode.read_text(), mode.stat().st_mtime_ns)
    procs = [
        subprocess.Popen(
            [str(ROOT / "scripts" / "setup")],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=120)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], outs
    assert not any("recreating" in o or "creating virtual" in o for o in outs), outs
    assert (ROOT / ".venv" / "bin" / "python").exists()
    assert (mode.read_text(), mode.stat().st_mtime_ns) == before
