"""env.sh in a user's script: `set -euo pipefail` survives it (colcon's and ROS's setup files
read unset variables), and the options the script set are the ones it has afterwards."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _bash(script: str) -> subprocess.CompletedProcess[str]:
    """``script`` in a clean environment: what it has comes from env.sh."""
    env = {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": str(Path.home())}
    return subprocess.run(
        ["bash", "-c", script], capture_output=True, text=True, timeout=60, cwd=ROOT, env=env
    )


def test_env_sh_works_in_a_script_under_set_u() -> None:
    res = _bash(
        "set -euo pipefail\n"
        f". {ROOT}/env.sh\n"
        "case $- in *u*) echo nounset-on;; *) echo nounset-off;; esac\n"
        'echo "root=$AIRSPRING_ROOT"\n'
        "python -c 'import rclpy, quarter_car_sim; print(\"imports-ok\")'\n"
        "command -v ros2\n"
        'echo "$UNSET_BY_ANYONE"\n'  # nounset is back: this must fail the script
        "echo not-reached\n"
    )
    out = res.stdout
    assert "nounset-on" in out and f"root={ROOT}" in out and "imports-ok" in out, res.stderr
    assert "not-reached" not in out and res.returncode != 0
    assert "UNSET_BY_ANYONE: unbound variable" in res.stderr
    assert "COLCON_CURRENT_PREFIX" not in res.stderr


def test_env_sh_leaves_nounset_off_when_it_was_off() -> None:
    res = _bash(f". {ROOT}/env.sh\ncase $- in *u*) echo on;; *) echo off;; esac\n")
    assert res.returncode == 0 and res.stdout.strip().endswith("off"), res.stderr
