"""The bridge's side of the rig link: a rig controller reached over UDP (docs/rig_link.md).

:class:`RemoteRig` opens a session (HELLO / WELCOME), then sends one COMMAND per sample and
takes the FEEDBACK that answers it:

* lockstep: it waits for the feedback of that very sample, resending the command (a new seq,
  the same tick) every ``reply_timeout_s``, up to ``retries`` times; the rig steps once per
  tick, so a retransmission is answered from its cache;
* real time: the rig runs on its own clock; the bridge sends and takes the newest feedback it
  has, never waits.

No answer within the retries (lockstep) or for ``watchdog`` samples (real time) is a lost link:
the caller puts the loop in its safe state and reports it; the rig's own command timeout
brings the machine to its safe state on its side. The link's round-trip time and its lost,
late, rejected and duplicate datagrams are counted (:class:`LinkStats`).
"""

from __future__ import annotations

import contextlib
import select
import socket
import time
from dataclasses import dataclass, field

from quarter_car_sim.ticks import Histogram

from .rig_link import (
    Bye,
    Command,
    CommandFlag,
    Datagram,
    Feedback,
    Hello,
    Receiver,
    Role,
    Sender,
    Welcome,
    new_nonce,
)


class RigLinkError(ConnectionError):
    """The rig controller could not be reached or stopped answering."""


@dataclass
class LinkStats:
    """What the link did: round-trip times [s] and datagrams lost, late, duplicate."""

    rtt: Histogram = field(default_factory=lambda: Histogram(bin_s=5e-6, limit_s=0.5))
    sent: int = 0
    retransmitted: int = 0
    lost: int = 0  # samples with no feedback (lockstep: after every retry)
    late: int = 0  # real time: the newest feedback answers an older sample
    duplicates: int = 0  # feedback of a sample already answered

    def values(self, receiver: Receiver) -> dict[str, float | int]:
        """The counters for ``diagnostics`` (``link_*``)."""
        rejected = sum(receiver.counts.values())
        out: dict[str, float | int] = {
            "link_sent": self.sent,
            "link_retransmitted": self.retransmitted,
            "link_lost": self.lost,
            "link_late": self.late,
            "link_duplicates": self.duplicates,
            "link_rejected": rejected,
        }
        for reason, n in receiver.counts.items():
            if n:
                out[f"link_rejected_{reason.name.lower()}"] = n
        if self.rtt.n:
            out["link_rtt_p50_us"] = round(self.rtt.percentile(50) * 1e6, 1)
            out["link_rtt_p99_us"] = round(self.rtt.percentile(99) * 1e6, 1)
            out["link_rtt_max_us"] = round(self.rtt.max * 1e6, 1)
        return out


class RemoteRig:
    """A session with a rig controller at ``address`` (host, port)."""

    def __init__(
        self,
        key: bytes,
        address: tuple[str, int],
        realtime: bool,
        reply_timeout_s: float = 0.05,
        retries: int = 20,
    ) -> None:
        self.address = address
        self.realtime = realtime
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.receiver = Receiver(key, Role.CLIENT)
        self.sender = Sender(key)
        self.stats = LinkStats()
        self.newest: Feedback | None = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)

    # ------------------------------------------------------------------ session
    def connect(self, timeout_s: float = 5.0, every_s: float = 0.2) -> None:
        """HELLO until a valid WELCOME (a new nonce each try), or :class:`RigLinkError`."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            nonce = new_nonce()
            self.receiver.expect_welcome(nonce)
            self.sender.session_id = None
            self._send(self.sender.pack(Hello(nonce), time.monotonic_ns()))
            for d in self._receive(every_s):
                if isinstance(d.body, Welcome):
                    self.sender.session_id = d.session_id
                    return
        raise RigLinkError(
            f"no WELCOME from the rig at {self.address[0]}:{self.address[1]} within {timeout_s} s"
        )

    def close(self) -> None:
        """End the session (BYE: the rig goes to its safe state) and the socket."""
        if self.sender.session_id is not None:
            self._send(self.sender.pack(Bye(), time.monotonic_ns()))
        self.sock.close()

    # ------------------------------------------------------------------ one sample
    def exchange(self, cmd: Command) -> Feedback | None:
        """Send the command of one sample; the feedback that answers it (lockstep), or the
        newest there is (real time); None when the link gave nothing."""
        if self.realtime:
            self.send(cmd)
            for _ in self._receive(0.0):
                pass
            fb = self.newest
            if fb is not None and fb.tick < cmd.tick:
                self.stats.late += 1
            return fb
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retransmitted += 1
            self.send(cmd)
            deadline = time.monotonic() + self.reply_timeout_s
            while (left := deadline - time.monotonic()) > 0:
                for _ in self._receive(left):
                    pass
                if self.newest is not None and self.newest.tick == cmd.tick:
                    return self.newest
        self.stats.lost += 1
        return None

    def send(self, cmd: Command) -> None:
        """Send one COMMAND without waiting for its answer."""
        self.stats.sent += 1
        self._send(self.sender.pack(cmd, time.monotonic_ns()))

    def _send(self, data: bytes) -> None:
        with contextlib.suppress(OSError):  # refused / no route: lost if no answer comes
            self.sock.sendto(data, self.address)

    def _receive(self, timeout_s: float) -> list[Datagram]:
        """Every accepted datagram that arrives within ``timeout_s`` (0: only those queued)."""
        out: list[Datagram] = []
        ready, _, _ = select.select([self.sock], [], [], max(timeout_s, 0.0))
        while ready:
            try:
                data, _peer = self.sock.recvfrom(65536)
            except (BlockingIOError, ConnectionRefusedError):
                break
            now = time.monotonic_ns()
            d = self.receiver.accept(data)
            if d is None:
                continue
            if isinstance(d.body, Feedback):
                self._on_feedback(d.body, now)
            out.append(d)
        return out

    def _on_feedback(self, fb: Feedback, now_ns: int) -> None:
        if self.newest is not None and fb.tick <= self.newest.tick:
            if fb.tick == self.newest.tick:
                self.stats.duplicates += 1
            return
        self.newest = fb
        if fb.echo_t_send_ns:
            self.stats.rtt.add((now_ns - fb.echo_t_send_ns) * 1e-9)


def command_flags(estop: bool, actuator_fault: bool, rearm: bool = False) -> CommandFlag:
    """The flags of a COMMAND."""
    f = CommandFlag.ENABLE
    if estop:
        f |= CommandFlag.ESTOP
    if actuator_fault:
        f |= CommandFlag.ACTUATOR_FAULT
    if rearm:
        f |= CommandFlag.REARM
    return f
