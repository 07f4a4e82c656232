"""A load generator: the other work of a busy machine, beside a 1 kHz loop (issue 35).

What issue 35 measured the loop beside, one ordinary process per kind: ``cpu`` spins in pure
Python (a core taken), ``mem`` copies 128 MB numpy arrays back and forth (the memory bus and
the shared cache), ``disk`` writes 64 MB and fsyncs it, over and over (the block layer, its
interrupts and the kernel's writeback), ``net`` floods localhost with 1 kB UDP datagrams (the
network stack's softirqs). Each worker runs at normal priority (SCHED_OTHER, nice 0, reset
even when the parent is SCHED_FIFO: a load that outranks the loop measures nothing), may be
confined to given CPUs, and dies with its parent.

    python bench/loadgen.py --kinds cpu,mem,disk,net [--cpus 0] [--workers 1] [--seconds 30]

From Python (tests, ``scripts/rt_check --load``)::

    with Load(("cpu", "disk"), cpus=frozenset({0})) as load:
        print(load.describe(), load.pids)
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType

from hil_runtime.cpus import CpuListError, format_cpulist, online_cpus, parse_cpulist

#: the kinds of load, in the order they are started and named
#: the load of a busy machine (the default), and ``idle``: a spinner at SCHED_IDLE, which takes
#: a CPU from nothing (any other thread preempts it) but keeps it busy, as a loop's CPU looks to
#: a VM's host (rt_check's and the bench's "busy" floor)
DEFAULT_KINDS = ("cpu", "mem", "disk", "net")
KINDS = (*DEFAULT_KINDS, "idle")
#: what a worker prints once it is placed (policy, nice, affinity) and about to work
READY = b"ready\n"
#: bytes of each of the mem worker's two arrays, and of each pass of the disk worker
MEM_BYTES = 128 << 20
DISK_BYTES = 64 << 20
#: bytes of a datagram of the net worker
DATAGRAM_BYTES = 1024


class LoadError(ValueError):
    """A load that cannot be started as asked (an unknown kind, a CPU not online, ...)."""


class LoadStartError(RuntimeError):
    """A worker that did not get ready; the message carries what it wrote to stderr."""


def _check(
    kinds: tuple[str, ...], cpus: frozenset[int] | None, workers: int
) -> tuple[tuple[str, ...], frozenset[int] | None]:
    """The kinds (duplicates dropped, order kept) and CPUs, or LoadError saying what is wrong:
    checked before anything starts, so that a bad request starts nothing."""
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise LoadError(
            f"unknown load kind(s) {', '.join(map(repr, unknown)) or '(none given)'}; "
            f"the kinds are {', '.join(KINDS)}"
        )
    if workers < 1:
        raise LoadError(f"workers must be 1 or more, not {workers}")
    if cpus is not None:
        online = online_cpus()
        if not cpus or not cpus <= online:
            bad = format_cpulist(cpus - online) or "(an empty set)"
            raise LoadError(f"CPU(s) {bad} not online; the CPUs online: {format_cpulist(online)}")
    return tuple(dict.fromkeys(kinds)), cpus


def _default_parent() -> Path | None:
    """``/var/tmp`` where it exists (conventionally on disk: on a tmpfs ``/tmp`` an fsync is
    free and the disk kind would load nothing but memory), else the system's temp dir."""
    var = Path("/var/tmp")
    return var if var.is_dir() and os.access(var, os.W_OK) else None


class Load:
    """Load workers as a context manager: ``start()`` on entry, ``stop()`` on exit.

    Parameters
    ----------
    kinds
        Which of :data:`KINDS` to run.
    cpus
        The CPUs the workers are confined to (``sched_setaffinity`` in each worker before it
        starts work); None: free on every CPU.
    workers
        Workers per kind.
    workdir
        Where the disk worker's temp folder goes (a fresh folder inside it, removed at stop);
        None: ``/var/tmp`` or the system's temp dir.
    """

    def __init__(
        self,
        kinds: tuple[str, ...] = DEFAULT_KINDS,
        cpus: frozenset[int] | None = None,
        workers: int = 1,
        workdir: Path | None = None,
    ) -> None:
        self.kinds, self.cpus = _check(tuple(kinds), cpus, workers)
        self.workers = workers
        self.workdir = workdir
        self.tmp: Path | None = None
        self._procs: list[tuple[str, subprocess.Popen[bytes]]] = []

    @property
    def pids(self) -> list[int]:
        """The pids of the workers this load started and has not stopped."""
        return [p.pid for _, p in self._procs]

    def describe(self) -> str:
        """One line for a report: ``cpu+mem+disk+net, free on CPUs 0-1``."""
        what = "+".join(self.kinds)
        if self.workers > 1:
            what += f" ({self.workers} workers each)"
        where = self.cpus if self.cpus is not None else online_cpus()
        noun = "CPU" if len(where) == 1 else "CPUs"
        how = "free on" if self.cpus is None else "confined to"
        return f"{what}, {how} {noun} {format_cpulist(where)}"

    def _command(self, kind: str) -> list[str]:
        cmd = [sys.executable, "-m", "hil_tools.machine.loadgen", "--worker", kind]
        cmd += ["--parent", str(os.getpid())]
        if self.cpus is not None:
            cmd += ["--cpus", format_cpulist(self.cpus)]
        if kind == "disk" and self.tmp is not None:
            cmd += ["--workdir", str(self.tmp)]
        return cmd

    def start(self) -> Load:
        """Start every worker and wait until each is placed and working (a worker that fails
        to start stops the others and raises LoadStartError)."""
        if self._procs:
            raise RuntimeError("this load is already started")
        parent = self.workdir if self.workdir is not None else _default_parent()
        self.tmp = Path(tempfile.mkdtemp(prefix="loadgen-", dir=parent))
        try:
            for kind in self.kinds:
                for _ in range(self.workers):
                    proc = subprocess.Popen(
                        self._command(kind),
                        stdin=subprocess.DEVNULL,
                        stdout=subprocess.PIPE,
                        stderr=subprocess.PIPE,
                    )
                    self._procs.append((kind, proc))
            deadline = time.monotonic() + 20.0
            for kind, proc in self._procs:
                _wait_ready(kind, proc, deadline)
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self, timeout_s: float = 3.0) -> None:
        """Stop the workers this load started (SIGTERM, a wait, then SIGKILL) and remove its
        temp folder. Safe to call twice."""
        for _, proc in self._procs:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for _, proc in self._procs:
            try:
                proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            for pipe in (proc.stdout, proc.stderr):
                if pipe is not None:
                    pipe.close()
        self._procs = []
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None

    def __enter__(self) -> Load:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


def _wait_ready(kind: str, proc: subprocess.Popen[bytes], deadline: float) -> None:
    """Until ``proc`` says READY; LoadStartError with its stderr if it exits or stays silent."""
    assert proc.stdout is not None and proc.stderr is not None
    ready, _, _ = select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))
    line = proc.stdout.readline() if ready else b""
    if line == READY:
        return
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    err = proc.stderr.read().decode(errors="replace").strip().splitlines()
    why = err[-1] if err else f"exit code {proc.returncode}"
    raise LoadStartError(f"the {kind} load worker did not start: {why}")


# --- the worker side: ``python -m hil_tools.machine.loadgen --worker KIND`` ----------------------


def _die_with_parent(parent: int) -> None:
    """SIGTERM when the parent dies (Linux ``PR_SET_PDEATHSIG``; strictly: when the parent's
    thread that started the worker ends), and an exit now if it has died already, before the
    request was made. As quarter_car_sim's ``die_with_parent``, which is not imported here:
    its module imports rclpy, 0.4 s of start-up per worker. SIGTERM ends a worker (even one
    whose parent ignores it: that is inherited), Ctrl-C does not: the parent stops its load."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent:
        raise SystemExit(0)


def _place(cpus: frozenset[int] | None, idle: bool = False) -> None:
    """Normal priority whatever the parent's (``idle``: SCHED_IDLE), then the CPUs asked for."""
    policy = os.SCHED_IDLE if idle else os.SCHED_OTHER
    os.sched_setscheduler(0, policy, os.sched_param(0))
    with contextlib.suppress(PermissionError):  # a niced parent: lowering needs CAP_SYS_NICE
        os.setpriority(os.PRIO_PROCESS, 0, 0)
    if cpus is not None:
        os.sched_setaffinity(0, cpus)


def _spin() -> None:
    """A core taken by pure Python (no system calls, no memory traffic to speak of)."""
    x = 1
    while True:
        x = (x * 1103515245 + 12345) & 0xFFFFFFFF


def _copy() -> None:
    """Two 128 MB arrays copied into each other: the memory bus, and caches evicted."""
    import numpy as np

    a = np.ones(MEM_BYTES // 8)
    b = np.empty_like(a)
    while True:
        np.copyto(b, a)
        np.copyto(a, b)


def _write(workdir: Path) -> None:
    """64 MB written and fsynced, over and over, into one file of ``workdir``."""
    chunk = os.urandom(1 << 20)  # random: a compressing file system still writes it all
    path = workdir / f"disk-{os.getpid()}.bin"
    while True:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            for _ in range(DISK_BYTES // len(chunk)):
                os.write(fd, chunk)
            os.fsync(fd)
        finally:
            os.close(fd)


def _flood() -> None:
    """1 kB UDP datagrams to localhost, sent and received by this one process."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dest, payload, buf = rx.getsockname(), b"x" * DATAGRAM_BYTES, bytearray(DATAGRAM_BYTES)
    while True:
        for _ in range(32):
            with contextlib.suppress(BlockingIOError):  # a full socket buffer: try again
                tx.sendto(payload, dest)
        with contextlib.suppress(BlockingIOError):
            while True:
                rx.recv_into(buf)


def worker(kind: str, parent: int, cpus: frozenset[int] | None, workdir: Path | None) -> int:
    """One worker: placed, READY on stdout, then the load until SIGTERM."""
    _die_with_parent(parent)
    _place(cpus, idle=kind == "idle")
    if kind == "disk":  # a folder it cannot write to fails the start, not the load later
        if workdir is None:
            raise SystemExit("the disk worker needs --workdir")
        (workdir / f"disk-{os.getpid()}.bin").touch()
    sys.stdout.buffer.write(READY)
    sys.stdout.flush()
    if kind in ("cpu", "idle"):
        _spin()
    elif kind == "mem":
        _copy()
    elif kind == "disk":
        assert workdir is not None
        _write(workdir)
    else:
        _flood()
    return 0


def _worker_main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil_tools.machine.loadgen --worker")
    ap.add_argument("--worker", choices=KINDS, required=True)
    ap.add_argument("--parent", type=int, required=True)
    ap.add_argument("--cpus", type=parse_cpulist)
    ap.add_argument("--workdir", type=Path)
    a = ap.parse_args(argv)
    return worker(a.worker, a.parent, a.cpus, a.workdir)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python bench/loadgen.py",
        description="Load a machine as issue 35 did: CPU, memory bandwidth, disk, network.",
    )
    ap.add_argument(
        "--kinds", default=",".join(DEFAULT_KINDS), help=f"comma-separated, of {','.join(KINDS)}"
    )
    ap.add_argument("--cpus", help="confine the load to these CPUs (a CPU list, e.g. 0 or 0-1)")
    ap.add_argument("--workers", type=int, default=1, help="workers per kind (default 1)")
    ap.add_argument(
        "--seconds", type=float, default=30.0, help="how long (default 30; 0: until Ctrl-C)"
    )
    ap.add_argument("--workdir", type=Path, help="where the disk worker writes (default /var/tmp)")
    return ap


def _run_for(seconds: float) -> None:
    """Sleep ``seconds`` (0: until a signal); SIGTERM ends it as Ctrl-C does."""

    def interrupt(_sig: int, _frame: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        with contextlib.suppress(KeyboardInterrupt):
            if seconds > 0:
                time.sleep(seconds)
            else:
                signal.pause()
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv: list[str] | None = None) -> int:
    """The CLI: start the load, hold it for ``--seconds``, stop it. Exit code 2 on bad
    arguments (nothing started)."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--worker"] or any(a.startswith("--worker=") for a in argv):
        return _worker_main(argv)
    ap = parser()
    a = ap.parse_args(argv)
    try:
        cpus = parse_cpulist(a.cpus) if a.cpus is not None else None
        kinds = tuple(k.strip() for k in a.kinds.split(",") if k.strip())
        load = Load(kinds, cpus=cpus, workers=a.workers, workdir=a.workdir)
    except (LoadError, CpuListError) as exc:
        ap.error(str(exc))
    with load:
        until = f"for {a.seconds:g} s" if a.seconds > 0 else "until Ctrl-C"
        print(f"load: {load.describe()}, pids {' '.join(map(str, load.pids))}, {until}")
        sys.stdout.flush()
        _run_for(a.seconds)
    print("load: stopped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
