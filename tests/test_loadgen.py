"""The load generator (issue 35): each kind works, where it was put, at normal priority, and
leaves nothing behind. Each load here runs for about 0.3 s on CPU 0."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_runtime.cpus import format_cpulist, online_cpus
from hil_tools.machine.loadgen import KINDS, Load, LoadError, LoadStartError, main
from hil_tools.run.procs import children

CPU0 = frozenset({0})


def _ticks(pid: int) -> int:
    """utime + stime of ``pid`` in clock ticks (/proc/PID/stat, fields 14 and 15)."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[11]) + int(fields[12])


def _written(pid: int) -> int:
    """Bytes ``pid`` has passed to write() so far (/proc/PID/io ``wchar``)."""
    io = dict(line.split(": ") for line in Path(f"/proc/{pid}/io").read_text().splitlines())
    return int(io["wchar"])


def _gone(pid: int) -> bool:
    """No such process, or only its zombie (dead, not yet reaped by whoever adopted it)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return stat[stat.rindex(")") + 2] in "ZX"


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_loads_cpu0_at_normal_priority_and_leaves_nothing(
    kind: str, tmp_path: Path
) -> None:
    load = Load((kind,), cpus=CPU0, workdir=tmp_path)
    with load:
        (pid,) = load.pids
        assert os.sched_getaffinity(pid) == {0}
        # idle: SCHED_IDLE, the CPU kept busy below every other thread
        policy = os.SCHED_IDLE if kind == "idle" else os.SCHED_OTHER
        assert os.sched_getscheduler(pid) == policy
        assert os.getpriority(os.PRIO_PROCESS, pid) == 0
        tmp = load.tmp
        assert tmp is not None and tmp.parent == tmp_path
        t0, w0 = _ticks(pid), _written(pid)
        time.sleep(0.3)
        # SCHED_IDLE runs only when nothing else wants CPU 0: beside the pure suite's two
        # workers it may get 2 ticks in 0.3 s (seen in a clean-clone run), so it is given up
        # to 3 s to show that it works
        end = time.monotonic() + (3.0 if kind == "idle" else 0.0)
        while kind == "idle" and _ticks(pid) - t0 < 3 and time.monotonic() < end:
            time.sleep(0.05)
        used, written = _ticks(pid) - t0, _written(pid) - w0
        files = [f.name for f in tmp.iterdir()]
    if kind == "disk":
        # its file (the size is no witness: each pass truncates it and may wait there for the
        # last pass's writeback), and at least a 1 MB chunk written in 0.3 s
        assert files == [f"disk-{pid}.bin"]
        assert written >= 1 << 20, f"the disk worker wrote {written} bytes in 0.3 s"
    else:
        # a working worker is on the CPU most of the 0.3 s (30 ticks); 3 allows a busy CPU 0
        assert used >= 3, f"the {kind} worker used {used} ticks of CPU (0.3 s; idle: up to 3.3 s)"
    assert load.pids == []
    assert _gone(pid)
    assert not tmp.exists()
    assert list(tmp_path.iterdir()) == []


def test_a_fifo_parents_worker_runs_sched_other(tmp_path: Path) -> None:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))  # root: the tests run as such
    try:
        load = Load(("cpu",), cpus=CPU0, workdir=tmp_path).start()
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        assert os.sched_getscheduler(load.pids[0]) == os.SCHED_OTHER
    finally:
        load.stop()


def test_workers_per_kind_and_free_placement(tmp_path: Path) -> None:
    with Load(("cpu", "net"), workers=2, workdir=tmp_path) as load:
        assert len(load.pids) == 4
        mine = set(os.sched_getaffinity(0))
        assert all(os.sched_getaffinity(p) == mine for p in load.pids)
    assert load.pids == []


def test_a_worker_dies_with_its_parent(tmp_path: Path) -> None:
    code = (
        "import sys, time; from pathlib import Path; from hil_tools.machine.loadgen import Load; "
        "load = Load(('cpu',), cpus=frozenset({0}), workdir=Path(sys.argv[1])).start(); "
        "print(load.pids[0], flush=True); time.sleep(30)"
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert parent.stdout is not None
        pid = int(parent.stdout.readline())
        assert not _gone(pid)
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 3.0
    while not _gone(pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert _gone(pid), "the worker outlived its parent"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kinds": ("cpu", "gpu")}, "unknown load kind.*'gpu'.*cpu, mem, disk, net"),
        ({"kinds": ()}, "unknown load kind"),
        ({"cpus": frozenset({0, 4096})}, "CPU.* 4096 not online"),
        ({"cpus": frozenset()}, "not online"),
        ({"workers": 0}, "workers must be 1 or more"),
    ],
)
def test_bad_input_is_refused_and_starts_nothing(kwargs: dict, match: str) -> None:
    before = set(children(os.getpid()))
    with pytest.raises(LoadError, match=match):
        Load(**kwargs).start()
    assert set(children(os.getpid())) == before


def test_a_worker_that_fails_to_start_stops_the_others(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = Load._command

    def command(self: Load, kind: str) -> list[str]:
        if kind == "net":
            return [sys.executable, "-c", "raise SystemExit('no network here')"]
        return real(self, kind)

    monkeypatch.setattr(Load, "_command", command)
    load = Load(("cpu", "net"), cpus=CPU0, workdir=tmp_path)
    with pytest.raises(LoadStartError, match="the net load worker did not start: no network"):
        load.start()
    assert load.pids == [] and children(os.getpid()) == []
    assert list(tmp_path.iterdir()) == []


def test_describe_says_what_and_where() -> None:
    assert Load(("cpu", "mem"), cpus=CPU0).describe() == "cpu+mem, confined to CPU 0"
    online = online_cpus()
    noun = "CPU" if len(online) == 1 else "CPUs"
    assert Load().describe() == f"cpu+mem+disk+net, free on {noun} {format_cpulist(online)}"
    assert Load(("disk",), workers=3).describe().startswith("disk (3 workers each), free on")


def test_cli_runs_and_refuses_bad_arguments(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--kinds", "cpu", "--cpus", "0", "--seconds", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "load: cpu, confined to CPU 0, pids " in out and "load: stopped" in out
    for bad in (["--kinds", "cpu,gpu"], ["--cpus", "0-x"], ["--cpus", "4096"]):
        with pytest.raises(SystemExit) as exc:
            main([*bad, "--seconds", "0.1"])
        assert exc.value.code == 2
