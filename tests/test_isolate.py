"""scripts/isolate (issue 35): CPU isolation and its undo, on fake cgroup trees (v1, v2) with a
fake kernel's rules, and, as root on a v1 host, on a cpuset this test makes for itself."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from hil_runtime.cpus import format_cpulist, online_cpus, parse_cpulist
from hil_tools.cli import isolate as iso_cli
from hil_tools.machine import isolate as iso

FOUR = frozenset(range(4))
REAL_V1 = Path("/sys/fs/cgroup/cpuset")


class CrashError(Exception):
    """The process dying midway: not an OSError, so nothing in isolate handles it."""


def _ids(path: Path) -> list[int]:
    return sorted(int(w) for w in path.read_text().split()) if path.is_file() else []


class FakeKernel:
    """Plain files under ``root`` with the rules of the kernel that isolate relies on: a task
    written to ``tasks``/``cgroup.procs`` leaves every other group (some refuse: EINVAL); v1
    wants a cpuset's CPUs within its parent's and holding its children's (EBUSY) and CPUs and
    memory before a task (ENOSPC); ``+cpuset``/``-cpuset`` in v2's subtree_control makes or
    removes the children's cpuset.cpus; mkdir makes a group's files; rmdir refuses a group with
    tasks. ``crash_at`` = n: the change after the n-th raises :class:`CrashError`."""

    def __init__(self, root: Path, v1: bool, refuse: frozenset[int] = frozenset()) -> None:
        self.root, self.v1, self.refuse = root, v1, refuse
        self.fail: dict[Path, int] = {}
        self.crash_at: int | None = None
        self.ops = 0

    def install(self, monkeypatch: pytest.MonkeyPatch) -> FakeKernel:
        real_affinity = iso._set_affinity

        def affinity(tid: int, cpus: frozenset[int]) -> str:
            self._op()
            return real_affinity(tid, cpus)

        monkeypatch.setattr(iso, "_write", self.write)
        monkeypatch.setattr(iso, "_mkdir", self.mkdir)
        monkeypatch.setattr(iso, "_rmdir", self.rmdir)
        monkeypatch.setattr(iso, "_set_affinity", affinity)
        return self

    def _op(self) -> None:
        self.ops += 1
        if self.crash_at is not None and self.ops > self.crash_at:
            raise CrashError

    def write(self, path: Path, text: str) -> None:
        self._op()
        if not path.is_file():
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(path))
        if path in self.fail:
            raise OSError(self.fail[path], os.strerror(self.fail[path]), str(path))
        if path.name in ("tasks", "cgroup.procs"):
            self._attach(path, int(text))
        elif path.name == "cgroup.subtree_control":
            self._subtree(path, text)
        else:
            if path.name == "cpuset.cpus" and self.v1:
                self._check_v1(path.parent, parse_cpulist(text))
            path.write_text(text)

    def _attach(self, dst: Path, tid: int) -> None:
        group = dst.parent
        if tid in self.refuse:
            raise OSError(errno.EINVAL, "Invalid argument")
        cpus, mems = (group / "cpuset.cpus", group / "cpuset.mems")
        if self.v1 and not (cpus.read_text().strip() and mems.read_text().strip()):
            raise OSError(errno.ENOSPC, "No space left on device")
        for f in self.root.rglob(dst.name):
            f.write_text("".join(f"{t}\n" for t in _ids(f) if t != tid))
        dst.write_text(dst.read_text() + f"{tid}\n")

    def _check_v1(self, group: Path, new: frozenset[int]) -> None:
        parent = group.parent / "cpuset.cpus"
        if group != self.root and not new <= parse_cpulist(parent.read_text()):
            raise OSError(errno.EINVAL, "Invalid argument")
        for child in (p for p in group.iterdir() if p.is_dir()):
            if not parse_cpulist((child / "cpuset.cpus").read_text()) <= new:
                raise OSError(errno.EBUSY, "Device or resource busy")

    def _subtree(self, path: Path, text: str) -> None:
        op, controller = text[0], text[1:]
        tokens = set(path.read_text().split())
        tokens = tokens | {controller} if op == "+" else tokens - {controller}
        path.write_text(" ".join(sorted(tokens)))
        for child in (p for p in path.parent.iterdir() if p.is_dir()):
            f = child / "cpuset.cpus"
            if op == "+" and not f.exists():
                f.write_text("")
            elif op == "-" and f.exists():
                f.unlink()

    def mkdir(self, path: Path) -> None:
        self._op()
        path.mkdir()
        names = ["cpuset.cpus", "cpuset.mems", "tasks", "cgroup.procs"] if self.v1 else []
        if not self.v1:
            on = "cpuset" in (path.parent / "cgroup.subtree_control").read_text().split()
            names = ["cgroup.procs", "cgroup.controllers"] + (["cpuset.cpus"] if on else [])
        for name in names:
            (path / name).write_text("")

    def rmdir(self, path: Path) -> None:
        self._op()
        if not path.is_dir():
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(path))
        busy = _ids(path / "tasks") + _ids(path / "cgroup.procs")
        if busy or any(p.is_dir() for p in path.iterdir()):
            raise OSError(errno.EBUSY, "Device or resource busy", str(path))
        shutil.rmtree(path)


def _tree(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def _v1_tree(root: Path) -> Path:
    """A root cpuset with a kernel thread (2) that refuses to move and three tasks; below it
    user (0-3) > session (1-2) and pinned (3), and an empty cpuset."""
    files = {"cpuset.cpus": "0-3", "cpuset.mems": "0", "tasks": "2\n101\n102\n103\n"}
    for name, cpus, tasks in [
        ("user", "0-3", "201\n"),
        ("user/session", "1-2", "202\n"),
        ("user/pinned", "3", ""),
        ("empty", "", ""),
    ]:
        files.update({f"{name}/cpuset.cpus": cpus, f"{name}/cpuset.mems": "0"})
        files.update({f"{name}/tasks": tasks, f"{name}/cgroup.procs": ""})
    return _tree(root, {"cgroup.procs": "", **files})


def _v2_tree(root: Path, pids: list[int], enabled: bool) -> Path:
    """A v2 root whose own processes are ``pids``, with two slices (cpuset on or not yet)."""
    files = {
        "cgroup.controllers": "cpu cpuset io memory pids",
        "cgroup.subtree_control": "cpu cpuset memory" if enabled else "cpu memory",
        "cgroup.procs": "".join(f"{p}\n" for p in pids),
    }
    for name in ("system.slice", "user.slice"):
        files.update({f"{name}/cgroup.controllers": "cpu memory", f"{name}/cgroup.procs": ""})
        if enabled:
            files[f"{name}/cpuset.cpus"] = "0" if name == "user.slice" else ""
    return _tree(root, files)


def _irq_dir(root: Path) -> Path:
    """IRQ 0 on every CPU, 1 on CPU 0, 24 managed (EIO on write), 25 on CPU 2."""
    files = {f"{n}/smp_affinity_list": cpus for n, cpus in [(0, "0-3"), (1, "0"), (24, "1-2")]}
    return _tree(root, {**files, "25/smp_affinity_list": "2", "default_smp_affinity": "f"})


def _snapshot(root: Path) -> dict[str, object]:
    """Every directory and value under root (task files as sets: their order is the kernel's)."""
    out: dict[str, object] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir():
            out[rel] = "dir"
        else:
            tasks = p.name in ("tasks", "cgroup.procs")
            out[rel] = _ids(p) if tasks else p.read_text().strip()
    return out


@pytest.fixture
def four_cpus(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A machine with CPUs 0-3 online and its own boot id."""
    (tmp_path / "boot_id").write_text("boot-a\n")
    monkeypatch.setattr(iso, "online_cpus", lambda: FOUR)
    monkeypatch.setattr(iso, "BOOT_ID", tmp_path / "boot_id")
    monkeypatch.setattr(iso, "IRQ_DIR", tmp_path / "no-irqs")
    monkeypatch.setattr(os, "geteuid", lambda: 0)


@pytest.fixture
def sleeps() -> Iterator[list[int]]:
    """Two sleep processes allowed on every online CPU (the v2 root cgroup's own processes)."""
    procs = [subprocess.Popen(["sleep", "30"]) for _ in range(2)]
    try:
        for p in procs:
            os.sched_setaffinity(p.pid, online_cpus())
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.kill()
            p.wait()


@pytest.mark.usefixtures("four_cpus")
def test_v1_isolate_then_undo_restores_every_value(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _v1_tree(tmp_path / "cg")
    before = _snapshot(root)
    kernel = FakeKernel(root, v1=True, refuse=frozenset({2})).install(monkeypatch)
    state = tmp_path / "run" / "isolate.json"
    assert iso_cli.main(["1-2", "--cgroup-root", str(root), "--state", str(state)]) == 0
    assert capsys.readouterr().out.splitlines()[0] == (
        "isolated CPUs 1-2: 3 tasks and 2 cpusets moved to CPUs 0,3 (1 kernel thread stays), "
        f"IRQs left as they are; undo: scripts/isolate --undo --state {state}"
    )
    system, hil = root / "airspring-system", root / "airspring-hil"
    assert _ids(system / "tasks") == [101, 102, 103] and _ids(root / "tasks") == [2]
    assert (system / "cpuset.cpus").read_text() == "0,3" and (
        system / "cpuset.mems"
    ).read_text() == "0"
    assert (hil / "cpuset.cpus").read_text() == "0-3" and (hil / "cpuset.mems").read_text() == "0"
    cpus = {d: (root / d / "cpuset.cpus").read_text() for d in ("user", "user/session")}
    assert cpus == {"user": "0,3", "user/session": "0,3"}  # {1,2} & {0,3} is empty: all of 0,3
    assert (root / "user/pinned/cpuset.cpus").read_text() == "3"
    assert (root / "empty/cpuset.cpus").read_text() == ""
    assert state.stat().st_mode & 0o777 == 0o644  # a run as a normal user reads it
    kernel.write(hil / "tasks", "103")  # a run's loop process entered the loop group
    assert iso_cli.main(["--undo", "--state", str(state)]) == 0
    assert capsys.readouterr().out.startswith("undone: 3 tasks back in")
    assert _snapshot(root) == before and not state.exists()
    assert iso_cli.main(["--undo", "--state", str(state)]) == 0  # twice: nothing to undo
    assert "nothing to undo" in capsys.readouterr().out


@pytest.mark.parametrize("enabled", [False, True], ids=["cpuset-off", "cpuset-on"])
def test_v2_isolate_then_undo(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, sleeps: list[int], enabled: bool
) -> None:
    online = online_cpus()
    if len(online) < 2:
        pytest.skip("needs 2 online CPUs")
    cpus = frozenset({max(online)})
    hk = online - cpus
    root = _v2_tree(tmp_path / "cg", sleeps, enabled)
    before = _snapshot(root)
    FakeKernel(root, v1=False).install(monkeypatch)
    state = tmp_path / "isolate.json"
    summary = iso.isolate(cpus, state, cgroup_root=root, irqs=False)
    assert (summary["version"], summary["moved"], summary["skipped"]) == (2, 2, 0)
    assert "cpuset" in (root / "cgroup.subtree_control").read_text().split()
    for child in ("system.slice", "user.slice"):
        assert (root / child / "cpuset.cpus").read_text() == format_cpulist(hk)
    assert (root / "airspring-hil" / "cpuset.cpus").read_text() == format_cpulist(online)
    assert all(os.sched_getaffinity(pid) == hk for pid in sleeps)
    assert iso.undo(state)["left"] == []
    assert _snapshot(root) == before and not state.exists()
    assert all(os.sched_getaffinity(pid) == online for pid in sleeps)


def test_v2_undo_leaves_a_reused_pid_alone(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, sleeps: list[int]
) -> None:
    online = online_cpus()
    if len(online) < 2:
        pytest.skip("needs 2 online CPUs")
    hk = online - {max(online)}
    root = _v2_tree(tmp_path / "cg", sleeps, enabled=False)
    FakeKernel(root, v1=False).install(monkeypatch)
    state = tmp_path / "isolate.json"
    iso.isolate(online - hk, state, cgroup_root=root, irqs=False)
    saved = json.loads(state.read_text())
    for entry in saved["tasks"]:
        if entry[0] == sleeps[1]:
            entry[1] += 1  # as if the pid were now another task's, started later
    state.write_text(json.dumps(saved))
    assert iso.undo(state)["tasks"] == 1
    assert os.sched_getaffinity(sleeps[0]) == online
    assert os.sched_getaffinity(sleeps[1]) == hk


@pytest.mark.usefixtures("four_cpus")
def test_irqs_moved_skipped_and_restored(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root, irqs = _v1_tree(tmp_path / "cg"), _irq_dir(tmp_path / "irq")
    before = _snapshot(irqs)
    monkeypatch.setattr(iso, "IRQ_DIR", irqs)
    kernel = FakeKernel(root, v1=True).install(monkeypatch)
    kernel.fail[irqs / "24" / "smp_affinity_list"] = errno.EIO  # a managed IRQ
    state = tmp_path / "isolate.json"
    s = iso.isolate(frozenset({1, 2}), state, cgroup_root=root, irqs=True)
    assert (s["irqs_total"], s["irqs_moved"], s["irqs_skipped"]) == (4, 3, 1)
    now = {n: (irqs / n / "smp_affinity_list").read_text() for n in ("0", "1", "24", "25")}
    assert now == {"0": "0,3", "1": "0", "24": "1-2", "25": "0,3"}
    assert (irqs / "default_smp_affinity").read_text() == "9"  # CPUs 0 and 3: bits 0b1001
    iso.undo(state)
    assert _snapshot(irqs) == before


@pytest.mark.usefixtures("four_cpus")
@pytest.mark.parametrize("v1", [True, False], ids=["v1", "v2"])
def test_a_crash_at_any_point_is_undone_from_the_state_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, sleeps: list[int], v1: bool
) -> None:
    """Every change isolate makes is tried as the one the process dies at; undo (a new process
    that reads the state file) restores the tree, the IRQs and the affinities each time."""
    online = online_cpus() if not v1 else FOUR
    monkeypatch.setattr(iso, "online_cpus", lambda: online)
    if len(online) < 2:
        pytest.skip("needs 2 online CPUs")
    cpus = frozenset({1, 2}) if v1 else frozenset({max(online)})

    def setup(where: Path) -> tuple[Path, Path, FakeKernel]:
        root = _v1_tree(where / "cg") if v1 else _v2_tree(where / "cg", sleeps, enabled=False)
        monkeypatch.setattr(iso, "IRQ_DIR", _irq_dir(where / "irq"))
        kernel = FakeKernel(root, v1=v1, refuse=frozenset({2})).install(monkeypatch)
        kernel.fail[where / "irq" / "24" / "smp_affinity_list"] = errno.EIO
        return root, where / "isolate.json", kernel

    root, state, kernel = setup(tmp_path / "full")
    iso.isolate(cpus, state, cgroup_root=root, irqs=True)
    total = kernel.ops
    iso.undo(state)
    assert total >= (16 if v1 else 10)
    for n in range(total):
        root, state, kernel = setup(tmp_path / f"crash{n}")
        before = _snapshot(root), _snapshot(root.parent / "irq")
        kernel.crash_at = n
        with pytest.raises(CrashError):
            iso.isolate(cpus, state, cgroup_root=root, irqs=True)
        assert json.loads(state.read_text())["applied"] is False
        assert iso.shield(state) is None
        kernel.crash_at = None
        assert iso.undo(state)["left"] == []
        assert (_snapshot(root), _snapshot(root.parent / "irq")) == before, f"crash at {n}"
        assert all(os.sched_getaffinity(pid) == online_cpus() for pid in sleeps)


@pytest.mark.usefixtures("four_cpus")
def test_a_refused_change_stops_with_exit_1_and_undo_restores(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _v1_tree(tmp_path / "cg")
    before = _snapshot(root)
    kernel = FakeKernel(root, v1=True).install(monkeypatch)
    kernel.fail[root / "user" / "cpuset.cpus"] = errno.EBUSY
    args = ["--cgroup-root", str(root), "--state", str(tmp_path / "s.json")]
    assert iso_cli.main(["1", *args]) == 1
    err = capsys.readouterr().err
    assert "failed midway" in err and "--undo" in err
    assert iso_cli.main(["--undo", *args[2:]]) == 0
    assert _snapshot(root) == before


@pytest.mark.usefixtures("four_cpus")
@pytest.mark.parametrize(
    ("cpus", "message"),
    [
        ("1-x", "not a CPU list"),
        ("3-1", "not a CPU list"),
        ("", "no CPU given"),
        ("2,7", "CPU 7 not online"),
        ("0-3", "CPUs 0-3 leaves no CPU for the rest"),
    ],
)
def test_refusals_change_nothing(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    cpus: str,
    message: str,
) -> None:
    root = _v1_tree(tmp_path / "cg")
    before = _snapshot(root)
    FakeKernel(root, v1=True).install(monkeypatch)
    state = tmp_path / "isolate.json"
    assert iso_cli.main([cpus, "--cgroup-root", str(root), "--state", str(state)]) == 2
    assert message in capsys.readouterr().err
    assert _snapshot(root) == before and not state.exists()


@pytest.mark.usefixtures("four_cpus")
def test_no_hierarchy_no_root_and_a_second_isolate_are_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    state = tmp_path / "isolate.json"
    (tmp_path / "plain").mkdir()
    assert iso_cli.main(["1", "--cgroup-root", str(tmp_path / "plain"), "--state", str(state)]) == 2
    assert "is not a cpuset cgroup" in capsys.readouterr().err
    mounts = _tree(tmp_path / "proc", {"mounts": "cgroup /x cgroup rw,memory 0 0\n"})
    monkeypatch.setattr(iso, "MOUNTS", mounts / "mounts")
    assert iso_cli.main(["1", "--state", str(state)]) == 2
    assert "no cpuset cgroup hierarchy found" in capsys.readouterr().err
    root = _v1_tree(tmp_path / "cg")
    FakeKernel(root, v1=True).install(monkeypatch)
    args = ["--cgroup-root", str(root), "--state", str(state)]
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    assert iso_cli.main(["1", *args]) == 2 and iso_cli.main(["--undo", *args[2:]]) == 2
    assert "needs root" in capsys.readouterr().err and not state.exists()
    monkeypatch.setattr(os, "geteuid", lambda: 0)
    assert iso_cli.main(["1", *args]) == 0
    after, saved = _snapshot(root), state.read_text()
    assert iso_cli.main(["2", *args]) == 2
    assert "already isolated" in capsys.readouterr().err
    assert _snapshot(root) == after and state.read_text() == saved


@pytest.mark.usefixtures("four_cpus")
def test_shield_status_and_a_reboot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _v1_tree(tmp_path / "cg")
    kernel = FakeKernel(root, v1=True).install(monkeypatch)
    state = tmp_path / "isolate.json"
    monkeypatch.setenv(iso.STATE_ENV, str(state))
    assert iso.shield() is None and iso_cli.main(["--status"]) == 1
    assert capsys.readouterr().out.startswith("not isolated")
    iso.isolate(frozenset({1, 2}), state, cgroup_root=root, irqs=False)
    hil = root / "airspring-hil"
    assert iso.shield() == iso.Shield(cpus=frozenset({1, 2}), procs=hil / "cgroup.procs")
    assert iso_cli.main(["--status"]) == 0
    assert capsys.readouterr().out.startswith("isolated CPUs 1-2 since ")
    (tmp_path / "boot_id").write_text("boot-b\n")  # the machine rebooted
    assert iso.shield() is None and iso_cli.main(["--status"]) == 1
    assert "earlier boot" in capsys.readouterr().out
    assert iso_cli.main(["--undo"]) == 0
    assert "earlier boot" in capsys.readouterr().out and not state.exists()
    assert (root / "airspring-system").is_dir()  # left alone: a real reboot removed it
    (tmp_path / "boot_id").write_text("boot-a\n")
    for group in (root / "airspring-system", hil):
        for tid in _ids(group / "tasks"):
            kernel.write(root / "tasks", str(tid))
        kernel.rmdir(group)
    iso.isolate(frozenset({1, 2}), state, cgroup_root=root, irqs=False)
    kernel.rmdir(hil)  # the loop group gone: no isolation a run can use
    assert iso.shield() is None


def test_find_hierarchy_from_the_mounts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _tree(tmp_path, {"unified/cgroup.controllers": "", "v2/cgroup.controllers": "cpu cpuset"})
    hybrid = (
        f"tmpfs {tmp_path} tmpfs rw 0 0\ncgroup2 {tmp_path}/unified cgroup2 rw 0 0\n"
        f"cgroup {tmp_path}/cpu cgroup rw,relatime,cpu 0 0\n"
        f"cgroup {tmp_path}/cpuset cgroup rw,relatime,cpuset 0 0\n"
    )
    (tmp_path / "mounts").write_text(hybrid)
    monkeypatch.setattr(iso, "MOUNTS", tmp_path / "mounts")
    assert iso.find_hierarchy() == (1, tmp_path / "cpuset")
    (tmp_path / "mounts").write_text(f"cgroup2 {tmp_path}/v2 cgroup2 rw,nsdelegate 0 0\n")
    assert iso.find_hierarchy() == (2, tmp_path / "v2")


@pytest.mark.parametrize(
    ("cpus", "mask"),
    [({0, 3}, "9"), ({1}, "2"), ({32}, "1,00000000"), (set(range(40)), "ff,ffffffff")],
)
def test_hex_mask(cpus: set[int], mask: str) -> None:
    assert iso._hex_mask(frozenset(cpus)) == mask


def _allowed(pid: int) -> frozenset[int]:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("Cpus_allowed_list:"):
            return parse_cpulist(line.split(":", 1)[1])
    raise AssertionError(f"/proc/{pid}/status has no Cpus_allowed_list")


def _real_v1() -> bool:
    v1 = (REAL_V1 / "tasks").is_file() and (REAL_V1 / "cpuset.cpus").is_file()
    return os.geteuid() == 0 and v1 and len(online_cpus()) >= 2


@pytest.mark.skipif(not _real_v1(), reason="needs root, a v1 cpuset hierarchy, 2 CPUs")
def test_real_v1_cpuset_of_its_own(tmp_path: Path) -> None:
    """The kernel's own rules: the sleeps' allowed CPUs follow the groups, and back."""
    online = online_cpus()
    group = REAL_V1 / f"airspring-test-{os.getpid()}"
    state = tmp_path / "isolate.json"
    procs: list[subprocess.Popen[bytes]] = []
    try:
        group.mkdir()
        (group / "cpuset.cpus").write_text(format_cpulist(online))
        (group / "cpuset.mems").write_text((REAL_V1 / "cpuset.mems").read_text())
        procs = [subprocess.Popen(["sleep", "30"]) for _ in range(2)]
        for p in procs:
            (group / "tasks").write_text(str(p.pid))
        summary = iso.isolate(frozenset({1}), state, cgroup_root=group, irqs=False)
        assert (summary["version"], summary["moved"], summary["skipped"]) == (1, 2, 0)
        assert all(_allowed(p.pid) == online - {1} for p in procs)
        assert parse_cpulist((group / "airspring-hil" / "cpuset.cpus").read_text()) == online
        assert iso.undo(state)["left"] == []
        assert all(_allowed(p.pid) == online for p in procs)
        assert _ids(group / "tasks") == sorted(p.pid for p in procs)
        assert sorted(p.name for p in group.iterdir() if p.is_dir()) == []
    finally:
        for p in procs:
            p.kill()
            p.wait()
        for sub in (group / "airspring-system", group / "airspring-hil", group):
            if sub.is_dir():
                for tid in _ids(sub / "tasks"):
                    with contextlib.suppress(OSError):
                        (REAL_V1 / "tasks").write_text(str(tid))
                sub.rmdir()
