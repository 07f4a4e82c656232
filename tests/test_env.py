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


def _run_dir(tmp_path: Path, domain: int = 77) -> Path:
    run = tmp_path / "run"
    (run / "params").mkdir(parents=True)
    (run / "manifest.json").write_text(f'{{"ros_domain_id": {domain}}}')
    return run


def test_env_sh_with_a_run_folder_joins_the_run(tmp_path: Path) -> None:
    run = _run_dir(tmp_path)
    res = _bash(
        f"set -euo pipefail\n. {ROOT}/env.sh {run}\n"
        'echo "domain=$ROS_DOMAIN_ID range=$ROS_AUTOMATIC_DISCOVERY_RANGE"\n'
        'echo "profile=$FASTRTPS_DEFAULT_PROFILES_FILE"\n'
    )
    assert res.returncode == 0, res.stderr
    assert "domain=77 range=LOCALHOST" in res.stdout
    assert f"profile={ROOT}/config/fastdds_profile.xml" in res.stdout
    assert f"joined run {run}" in res.stderr


def test_env_sh_ignores_a_callers_argument_that_is_no_run(tmp_path: Path) -> None:
    """A script run with its own arguments passes them to a bare ``. ./env.sh``: no join."""
    res = _bash(
        f". {ROOT}/env.sh\n"
        'echo "domain=${ROS_DOMAIN_ID:-none}"\n'
        f"set -- {tmp_path}\n. {ROOT}/env.sh\n"
        'echo "domain=${ROS_DOMAIN_ID:-none}"\n'
    )
    assert res.returncode == 0 and res.stdout.split() == ["domain=none", "domain=none"]
    assert "joined" not in res.stderr


def test_attach_runs_a_command_on_the_runs_domain(tmp_path: Path) -> None:
    run = _run_dir(tmp_path, 91)
    res = _bash(f"{ROOT}/scripts/attach {run} bash -c 'echo $ROS_DOMAIN_ID'")
    assert res.returncode == 0 and res.stdout.strip() == "91", res.stderr
    bad = _bash(f"{ROOT}/scripts/attach {tmp_path}")
    assert bad.returncode == 2 and "usage" in bad.stderr
