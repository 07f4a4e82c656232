"""The fault campaign's HELLO rows (protocol 1.1): a stranger's HELLO replayed at the rig
before, during and after a run; the rig's offers lock nobody out and a replay opens no session."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hil_runtime.vocabulary import RigServer
from hil_tools.bags.bagio import read_topics
from hil_tools.campaign.fault_checks import (
    Row,
    check,
    record_error,
    rig_log,
    scenario,
)
from hil_tools.run.fault_proxy import Faults
from hil_tools.run.orchestrator import Run


class _HelloReplayer:
    """A stranger on the link who captured the bridge's HELLO (as the proxy forwards it) and
    sends it again to the rig from its own address: ``before`` (at once, ahead of the
    original), ``during`` (every 100 ms of the run), ``after`` (1, 10 and 50 ms after the
    session's BYE) or ``flood`` (every millisecond from the HELLO on, past the BYE)."""

    def __init__(self, mode: str, run: Run) -> None:
        import socket
        import threading

        self.mode = mode
        self.run = run  # its proxy forwards to the rig: the address the stranger sends to
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.hello: bytes | None = None
        self.sent = 0
        self.bye = threading.Event()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def see(self, data: bytes) -> bytes:
        """The proxy's mutate hook (client -> rig): watch, change nothing."""
        kind = data[5] if len(data) > 5 else 0
        if kind == 1 and self.hello is None:  # HELLO
            self.hello = bytes(data)
            if self.mode == "before":
                self._send()
            self.thread.start()
        elif kind == 5:  # BYE
            self.bye.set()
        return data

    def _send(self) -> None:
        if self.hello is None or self.run.proxy is None:
            return
        try:
            target = self.run.proxy.target
        except OSError:  # the run is over and its proxy closed: the stranger has no one to send to
            self.stop.set()
            return
        self.sock.sendto(self.hello, target)
        self.sent += 1

    def _run(self) -> None:
        if self.mode == "during":
            while not self.stop.wait(0.1) and not self.bye.is_set():
                self._send()
        elif self.mode == "after":
            self.bye.wait()
            for delay in (0.001, 0.009, 0.040):
                time.sleep(delay)
                self._send()
        elif self.mode == "flood":
            while not self.stop.wait(0.001):
                self._send()


def hello_replay(mode: str) -> Callable[[Path], Row]:
    """A row for a replayed HELLO (``mode``: before, during, after a session; a flood)."""

    said = {
        "before": "sent to the rig from a stranger's address just ahead of the bridge's own",
        "during": "sent to the rig from a stranger's address every 100 ms of the session",
        "after": "sent to the rig from a stranger's address 1, 10 and 50 ms after the BYE",
        "flood": "sent to the rig from a stranger's address every 1 ms, through the BYE",
    }

    def run(out: Path, server: str = RigServer.PYTHON.value) -> Row:
        row = Row(
            f"hello_{mode}",
            f"the bridge's HELLO, captured on the link, {said[mode]}",
            "record = reference (1e-9); rig RUNNING; after the BYE the safe stop runs to "
            "STOPPED; the stranger opened no session",
        )
        sc = scenario(server)
        run = Run(sc, out, progress=False)
        stranger = _HelloReplayer(mode, run)
        run.rig_faults = Faults(direction="to_rig", mutate=stranger.see, mutate_p=1.0)
        try:
            res = run.execute()
        finally:
            stranger.stop.set()
        err = record_error(out, sc)
        status = np.asarray(read_topics(out).topics["rig/feedback"]["status"])
        log = rig_log(out)
        bye = next((e for e in log if e.get("event") == "bye"), None)
        stopped = [e for e in log if e.get("status") == "STOPPED"]
        sessions = [e for e in log if e.get("event") == "session"]
        end = next((e for e in log if e.get("event") == "exit"), {})
        row.rig = (
            f"{'RUNNING throughout' if not status.any() else 'left RUNNING'}; "
            f"after the BYE: {'STOPPED' if bye and stopped else 'not STOPPED'}"
            + (
                f" {(stopped[-1]['t_ns'] - bye['t_ns']) * 1e-9:.3f} s after it"
                if bye and stopped
                else ""
            )
            + f"; sessions {len(sessions)}, HELLOs refused {end.get('hello_refused')}"
        )
        row.run = f"{res.status}; the stranger sent {stranger.sent} HELLO(s)"
        row.bag = f"max |record - reference| = {err:.2g}"
        check(row, stranger.sent > 0, "the stranger sent nothing")
        check(row, res.ok, "the run did not complete")
        check(row, err <= 1e-9, f"record differs from the reference by {err:.3g}")
        check(row, not status.any(), "the rig left RUNNING")
        check(row, bye is not None and bool(stopped), "no STOPPED after the BYE")
        check(row, len(sessions) == 1, f"{len(sessions)} sessions opened (the bridge's: 1)")
        return row

    return run
