"""Sweeps on Dask: an embedded LocalCluster of two workers, a cluster started as separate
scheduler and worker processes, a run that fails, a resumed sweep; every table equals the
serial sweep's."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.graph

ROOT = Path(__file__).resolve().parents[1]
SWEEP = (
    "base: bump-skyhook-sim\nset: [duration_s=1.0, compose=true]\nlist:\n"
    "  - [controller.k_dz_b=-1000]\n"
    "  - [road_preview.road=csv, road_preview.csv_path=/nonexistent/road.csv]\n"
    "  - [controller.k_dz_b=-2500]\n"
)
#: what a run's result is; host and wall time differ from sweep to sweep
SAME = ("run", "overrides", "status", "body_acc_std_mps2", "wheel_load_std_rel", "complete")


def _sweep(tmp_path: Path, out: str, *extra: str) -> tuple[subprocess.CompletedProcess[str], list]:
    spec = tmp_path / "sweep.yaml"
    spec.write_text(SWEEP)
    res = subprocess.run(
        [str(ROOT / "scripts" / "run_sweep"), str(spec), "--out", str(tmp_path / out), *extra],
        capture_output=True,
        text=True,
        timeout=600,
    )
    table = tmp_path / out / "results.csv"
    if not table.exists():
        return res, []
    with open(table) as fh:
        return res, list(csv.DictReader(fh))


def _same(rows: list[dict[str, str]]) -> list[tuple[str, ...]]:
    return [tuple(r[k] for k in SAME) for r in rows]


Sweep = tuple[Path, subprocess.CompletedProcess[str], list[dict[str, str]]]


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    """The serial sweep, run once: the cluster test compares its tables with it, the resume
    test resumes a copy of it."""
    tmp_path = tmp_path_factory.mktemp("sweep")
    res, rows = _sweep(tmp_path, "serial", "--jobs", "1")
    return tmp_path, res, rows


def test_local_cluster_cluster_and_serial_sweeps_agree_and_a_failed_run_is_a_row(
    tmp_path: Path, serial_sweep: Sweep
) -> None:
    _, serial, rows1 = serial_sweep
    assert serial.returncode == 1, serial.stdout + serial.stderr  # one run failed
    assert [r["status"] for r in rows1] == ["completed", "failed", "completed"]
    assert "road" in rows1[1]["cause"] or "road_preview" in rows1[1]["cause"], rows1[1]
    assert rows1[0]["body_acc_std_mps2"] != rows1[2]["body_acc_std_mps2"]
    assert "3/3 done, 1 failed" in serial.stdout
    # nothing but the sweep's own lines: no traceback of Dask's at the end (its Event's wait,
    # cancelled when the cluster closed, was printed as an ERROR after every sweep)
    assert "Traceback" not in serial.stdout + serial.stderr, serial.stderr
    two, rows2 = _sweep(tmp_path, "two", "--jobs", "2")
    assert two.returncode == 1 and _same(rows2) == _same(rows1), two.stdout + two.stderr
    # A cluster as a lab starts it (docs/guides/sweeps.md): one scheduler, two
    # single-threaded workers, each from a shell that sourced env.sh, in a folder outside the
    # repository, with no variable of this test's environment (env -i): the workers import
    # hil_tools as the installed package, with no PYTHONPATH set by hand. It runs the same
    # sweep (its failed run included), whose table must equal the serial one. (The README's
    # example sweep ran here too, serially and on the cluster: the test took 53 s, now 22-34 s;
    # the example's expansion is tested in tests/test_scenario.py)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    sched_file = outside / "scheduler.json"
    procs = [_lab_shell(outside, f"dask scheduler --port 0 --scheduler-file {sched_file}")]
    try:
        end = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < end:
            assert procs[0].poll() is None, f"dask scheduler exited: {_log(outside, 0)}"
            time.sleep(0.2)
        assert sched_file.exists(), f"no scheduler file after 60 s: {_log(outside, 0)}"
        address = json.loads(sched_file.read_text())["address"]
        procs.append(_lab_shell(outside, f"dask worker {address} --nworkers 2 --nthreads 1"))
        cluster = subprocess.run(
            ["env", "-i", *_LAB_ENV, "bash", "-c",
             f"{ROOT}/scripts/run_sweep {tmp_path / 'sweep.yaml'} --out {tmp_path / 'cluster'}"
             f" --scheduler {address}"],
            cwd=outside, capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        table = tmp_path / "cluster" / "results.csv"
        assert table.exists(), cluster.stdout + cluster.stderr + _log(outside, 1)
        with open(table) as fh:
            rows3 = list(csv.DictReader(fh))
        assert cluster.returncode == 1 and _same(rows3) == _same(rows1), (
            cluster.stdout + cluster.stderr + _log(outside, 0) + _log(outside, 1)
        )
        assert "ModuleNotFoundError" not in _log(outside, 0) + _log(outside, 1)
    finally:
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


#: the whole environment of a lab's fresh login shell (env -i), nothing of this test's
_LAB_ENV = [f"HOME={os.environ.get('HOME', '/root')}", "PATH=/usr/local/bin:/usr/bin:/bin"]


def _lab_shell(cwd: Path, command: str) -> subprocess.Popen[bytes]:
    """``command`` in a fresh shell that sourced env.sh, in ``cwd``; its output in cwd/N.log."""
    n = len(list(cwd.glob("*.log")))
    with open(cwd / f"{n}.log", "wb") as log:
        return subprocess.Popen(
            ["env", "-i", *_LAB_ENV, "bash", "-c", f". {ROOT}/env.sh && exec {command}"],
            cwd=cwd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip


def _log(cwd: Path, n: int) -> str:
    path = cwd / f"{n}.log"
    return f"\n--- {path}:\n" + (path.read_text(errors="replace")[-3000:] if path.exists() else "")


def test_resume_keeps_complete_runs_and_redoes_the_rest(
    tmp_path: Path, serial_sweep: Sweep
) -> None:
    # serially: what is tested is the resume, not Dask (the cluster test has the workers); of a
    # copy of the serial sweep's folder
    done, first, rows1 = serial_sweep
    assert len(rows1) == 3, first.stdout + first.stderr
    shutil.copytree(done / "serial", tmp_path / "out", symlinks=True)
    # the first run lost its row (killed before the end): incomplete
    victim = tmp_path / "out" / rows1[0]["run"]
    (victim / "row.json").unlink()
    again, _ = _sweep(tmp_path, "out", "--jobs", "1")
    assert again.returncode == 2 and "--resume" in again.stderr  # never over a full folder
    resumed, rows2 = _sweep(tmp_path, "out", "--jobs", "1", "--resume")
    assert "1 complete run(s) kept, 2 to run" in resumed.stdout, resumed.stdout
    assert _same(rows2) == _same(rows1)
    assert (victim.parent / f"{victim.name}.incomplete-1" / "bag").is_dir()  # nothing deleted


def test_ctrl_c_stops_every_graph_and_leaves_the_table(tmp_path: Path) -> None:
    spec = tmp_path / "long.yaml"
    spec.write_text("base: bump-skyhook-sim\nset: [duration_s=60]\ngrid:\n  seed: [1, 2, 3]\n")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [str(ROOT / "scripts" / "run_sweep"), str(spec), "--out", str(out), "--jobs", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        end = time.monotonic() + 120
        manifests: list[Path] = []
        while not manifests and time.monotonic() < end:
            time.sleep(0.5)
            manifests = sorted(out.glob("*/manifest.json"))
        assert manifests, "no run started"
        time.sleep(2.0)  # the graph is running
        pids = list(json.loads(manifests[0].read_text())["pids"].values())
        os.kill(proc.pid, signal.SIGINT)
        text, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, text
    assert "interrupted: stopping every graph" in text
    for pid in pids:  # every process group the run started is gone
        with pytest.raises(ProcessLookupError):
            os.killpg(pid, 0)
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["failed", "not run", "not run"], rows
    assert "interrupted" in rows[0]["cause"] and "interrupted before" in rows[1]["cause"]
