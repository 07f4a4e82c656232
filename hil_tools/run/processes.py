"""The run's processes: how the orchestrator starts none of them twice, stops them in order
(SIGINT, then SIGTERM, then SIGKILL, only its own pids and process groups) and reads their
logs (the recorder's progress line, a log's tail, the rig's STOPPED)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

INT_WAIT_S = 3.0  # after SIGINT, before SIGTERM

KILL_AFTER_S = 2.0  # after SIGTERM, before SIGKILL


@dataclass
class Proc:
    name: str
    cmd: list[str]
    popen: subprocess.Popen[bytes]
    log: Path
    returncode: int | None = None
    signals_sent: list[str] = field(default_factory=list)


def signal_proc(proc: Proc, sig: signal.Signals) -> None:
    if proc.popen.poll() is None:
        proc.signals_sent.append(sig.name)
        try:
            if sig == signal.SIGKILL:
                # the whole process group we started (its id is our child's pid): a
                # SIGKILL cannot be forwarded by `ros2 run`, and a node killed only in
                # its wrapper would live on as an orphan (seen: a node stuck in
                # rclpy's destroy_node, ignoring SIGINT and SIGTERM)
                os.killpg(proc.popen.pid, sig)
            else:
                proc.popen.send_signal(sig)
        except ProcessLookupError:
            pass


def stop_procs(procs: list[Proc]) -> None:
    """SIGINT, then SIGTERM, then SIGKILL, with the stated waits; only our own pids."""
    for p in procs:
        signal_proc(p, signal.SIGINT)
    for sig, wait in ((signal.SIGTERM, INT_WAIT_S), (signal.SIGKILL, KILL_AFTER_S)):
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(p.popen.poll() is None for p in procs):
            time.sleep(0.02)
        for p in procs:
            signal_proc(p, sig)
    for p in procs:
        try:
            p.returncode = p.popen.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            p.returncode = None
    for p in procs:
        kill_group(p)


def kill_group(proc: Proc) -> None:
    """Whatever is left of the process group we started (the wrapper's pid is its id): a
    node whose ``ros2 run`` wrapper died before it gets SIGTERM, then SIGKILL."""
    pgid = proc.popen.pid
    for sig, wait in ((signal.SIGTERM, 1.0), (signal.SIGKILL, 0.0)):
        if not group_alive(pgid):
            return
        proc.signals_sent.append(f"group {sig.name}")
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pgid, sig)
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and group_alive(pgid):
            time.sleep(0.05)


def tail(path: Path, n: int = 12) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join(lines[-n:])


def last_progress(path: Path) -> str:
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 4096))
            chunk = fh.read().decode("utf-8", errors="replace")
    except OSError:
        return ""
    for line in reversed(chunk.splitlines()):
        if "progress tick=" in line:
            return line.split("progress ", 1)[1]
    return ""


class ProgressPrinter:
    """The recorder's progress line on stderr: in place on a terminal, every 5 s otherwise."""

    def __init__(self, name: str, log: Path) -> None:
        self.name, self.log = name, log
        self.tty = sys.stderr.isatty()
        self.last_line, self.last_print = "", 0.0

    def update(self) -> None:
        line = last_progress(self.log)
        now = time.monotonic()
        if not line or line == self.last_line or not (self.tty or now - self.last_print > 5.0):
            return
        self.last_line, self.last_print = line, now
        text = f"[{self.name}] {line}"
        sys.stderr.write("\r" + text[:120].ljust(120) if self.tty else text + "\n")
        sys.stderr.flush()


def group_alive(pgid: int) -> bool:
    """A process of group ``pgid`` is still there (signal 0 checks without signalling)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def wait_for_rig_stop(log: Path, timeout_s: float, rig: Proc | None = None) -> bool:
    """Wait until the rig emulator's log says STOPPED (its safe state reached); not for a
    rig process that has already exited (a dead emulator logs nothing more: issue 24)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError):
            if '"status": "STOPPED"' in log.read_text(encoding="utf-8"):
                return True
        if rig is not None and rig.popen.poll() is not None:
            return False
        time.sleep(0.1)
    return False
