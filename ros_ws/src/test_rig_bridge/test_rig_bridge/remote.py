"""The bridge's side of the rig link: a rig controller reached over UDP (docs/rig_link.md).

:class:`RemoteRig` opens a session (HELLO / WELCOME), then sends one COMMAND per sample and
takes the FEEDBACK that answers it:

* lockstep: it waits for the feedback of that very sample, resending the command (a new seq,
  the same tick) every ``reply_timeout_s``, up to ``retries`` times; the rig steps once per
  tick, so a retransmission is answered from its cache;
* real time: the rig runs on its own clock; the bridge sends and takes the feedback it is
  owed (that of the command ``latency`` samples back), never waits. Each FEEDBACK's arrival
  time (the kernel's receive stamp) against the send time of the command it answers is the
  true round trip, which says where the rig's step falls in the bridge's period;
  :class:`PhaseLock` moves the bridge's send time so that the feedback comes
  ``rig_phase_target_us`` after the command, and holds it there (docs/rig_link.md, Timing).
  The per-sample path packs and checks the datagrams without objects
  (:meth:`~test_rig_bridge.rig_link.Sender.pack_command`,
  :meth:`~test_rig_bridge.rig_link.Receiver.accept_feedback`).

No answer within the retries (lockstep) or for ``watchdog`` samples (real time) is a lost link:
the caller puts the loop in its safe state and reports it; the rig's own command timeout
brings the machine to its safe state on its side. The link's round-trip time and its lost,
late, rejected and duplicate datagrams are counted (:class:`LinkStats`).
"""

from __future__ import annotations

import contextlib
import select
import socket
import struct
import sys
import time
from dataclasses import dataclass, field

from hil_runtime.ticks import Histogram

from .rig_link import (
    Bye,
    Command,
    CommandFlag,
    Datagram,
    Feedback,
    FeedbackTuple,
    Hello,
    Receiver,
    Role,
    Sender,
    Welcome,
    feedback_tuple,
    new_nonce,
)


class RigLinkError(ConnectionError):
    """The rig controller could not be reached or stopped answering."""


#: Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS): the kernel's receive time of each datagram,
#: CLOCK_REALTIME, as a struct timespec in the ancillary data
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_TIMESPEC = struct.Struct("@qq")
#: Feedback kept by tick for the lookup of the one a sample is owed
_RECENT = 64
#: the sample time [ns]: a duplicate's round trip against it tells whose lateness it was
PERIOD_NS = 1_000_000


class PhaseLock:
    """Holds the rig's step where a late send costs least (real time).

    The rig controller steps on its own clock; the graph on its own. The feedback of a
    command arrives at the rig's first step after the command, so its true round trip
    ``rtt = t_arrival - t_send`` lies between two transits and a period plus two transits. At
    either end a little jitter moves the command to the other side of a step: the step then
    uses the previous command and the feedback comes a period later (late). The lock takes
    the median round trip of ``window`` feedbacks; when it is more than ``tolerance_ns`` from
    ``target_ns``, the bridge's send time moves by the difference (modulo the period), so the
    feedback comes ``target_ns`` after the send. Then it keeps watching, and moves again only
    if the rig's clock has drifted out of the tolerance (a rig on another host; on one host
    both clocks are CLOCK_MONOTONIC).

    Where in the period: a late *send* (the graph's release delay, whose tail is long in a
    Python loop) puts the command after the rig's step; a *late step of the rig* (its own
    wake-up) takes the next command early and steps again on it after (a duplicate, the
    command before never answered); a late answer misses the bridge's next release. The
    bridge tells the first two apart (``link_duplicates_command_late``,
    ``link_duplicates_rig_late``). The default target (``rig_phase_target_us``, 600 us) shares
    the period between them: against the C and the Python rig servers on this VM, 600 us had
    95-116 and 44-115 duplicates per 25 s run against 135-200 and 144-336 at 700 us (most of
    them the rig's, at 700 us), all runs complete against 3 and 0 of 3 (bench/phase.json);
    before, 500 us with 200 us of tolerance let the lock rest as low as 300 us.

    Parameters
    ----------
    dt_ns : int
        The period [ns].
    window : int
        Feedbacks per median.
    tolerance_ns : int
        How far the median may be from the target before the send time moves [ns].
    target_ns : int, optional
        The median round trip to hold [ns]; half a period by default (the bridge's
        ``rig_phase_target_us``).
    """

    def __init__(
        self,
        dt_ns: int,
        window: int = 200,
        tolerance_ns: int = 200_000,
        target_ns: int | None = None,
    ) -> None:
        self.dt_ns = dt_ns
        self.target_ns = dt_ns // 2 if target_ns is None else target_ns
        if not 0 < self.target_ns < dt_ns:
            raise ValueError(f"phase target {self.target_ns} ns not inside the period {dt_ns} ns")
        self.window = window
        self.tolerance_ns = tolerance_ns
        self._rtts: list[int] = []
        #: the send time's moves so far [ns] (each modulo the period), and the pending one
        self.shifts: list[int] = []
        self._pending = 0
        #: the newest median round trip [ns] (None: none yet)
        self.median_ns: int | None = None

    def add(self, rtt_ns: int) -> None:
        """The true round trip of one feedback [ns]."""
        rtts = self._rtts
        rtts.append(rtt_ns)
        if len(rtts) < self.window:
            return
        rtts.sort()
        med = rtts[len(rtts) // 2]
        self.median_ns = med
        rtts.clear()
        if abs(med - self.target_ns) > self.tolerance_ns:
            shift = (med - self.target_ns) % self.dt_ns
            self.shifts.append(shift)
            self._pending = (self._pending + shift) % self.dt_ns

    def take_shift(self) -> int:
        """The move of the send time not yet applied [ns, in [0, dt)]; 0 when none."""
        shift, self._pending = self._pending, 0
        return shift


@dataclass
class LinkStats:
    """What the link did: round-trip times [s] and datagrams lost, late, duplicate."""

    rtt: Histogram = field(default_factory=lambda: Histogram(bin_s=5e-6, limit_s=0.5))
    sent: int = 0
    retransmitted: int = 0
    lost: int = 0  # samples with no feedback (lockstep: after every retry)
    late: int = 0  # real time: the newest feedback answers an older sample
    duplicates: int = 0  # feedback of a sample already answered
    #: real time, of the duplicates, by the duplicate's own round trip: under a period, the
    #: rig's step before it had taken this command already (a step of the rig late enough to
    #: find the next command; the rig's side); a period or more, our next command reached the
    #: rig after its step (a late send, or the path)
    duplicates_rig_late: int = 0
    duplicates_command_late: int = 0

    def values(self, receiver: Receiver) -> dict[str, float | int]:
        """The counters for ``diagnostics`` (``link_*``)."""
        rejected = sum(receiver.counts.values())
        out: dict[str, float | int] = {
            "link_sent": self.sent,
            "link_retransmitted": self.retransmitted,
            "link_lost": self.lost,
            "link_late": self.late,
            "link_duplicates": self.duplicates,
            "link_duplicates_rig_late": self.duplicates_rig_late,
            "link_duplicates_command_late": self.duplicates_command_late,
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


def release_in_window(desired_ns: int, lo_ns: int, hi_ns: int, dt_ns: int) -> int:
    """The release offset in ``[lo_ns, hi_ns]`` nearest (on the period's circle) to
    ``desired_ns``, all in [0, dt). One process per node, the bridge's release is held in a
    window where its inputs of the previous sample have crossed from their processes and its
    output reaches the plant in time; the rig's step then falls at most a quarter period off the
    middle (two half-period arcs of the circle always meet)."""
    if lo_ns <= desired_ns <= hi_ns:
        return desired_ns

    def gap(a: int) -> int:
        d = abs(a - desired_ns) % dt_ns
        return min(d, dt_ns - d)

    return lo_ns if gap(lo_ns) <= gap(hi_ns) else hi_ns


class RemoteRig:
    """A session with a rig controller at ``address`` (host, port)."""

    def __init__(
        self,
        key: bytes,
        address: tuple[str, int],
        realtime: bool,
        reply_timeout_s: float = 0.05,
        retries: int = 20,
        phase: PhaseLock | None = None,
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
        #: real time: the feedback received, by tick (the newest ``_RECENT``), the newest tick
        self.recent: dict[int, FeedbackTuple] = {}
        self.newest_tick = -1
        self.phase = phase if phase is not None else PhaseLock(1_000_000)
        #: real time: HELLOs sent and sessions opened again after the link was lost (reopen)
        self.reopen_sent = 0
        self.reopened = 0
        #: real time: the kernel stamps each datagram's arrival (Linux); without them the
        #: round trip is timed when the bridge reads, and the phase is not locked
        self.stamped = False
        if realtime and sys.platform.startswith("linux"):
            with contextlib.suppress(OSError):
                self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
                self.stamped = True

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
        if self.sock.fileno() < 0:
            return  # closed already (the run's last sample)
        if self.sender.session_id is not None:
            self._send(self.sender.pack(Bye(), time.monotonic_ns()))
            self.sender.session_id = None
        self.sock.close()

    # ------------------------------------------------------------------ one sample
    def exchange(self, cmd: Command) -> Feedback | None:
        """Lockstep: send the command of one sample and wait for the feedback that answers it
        (resending it, see the module docstring); None when the link gave nothing. Real time
        goes by :meth:`send_command`, :meth:`poll` and :meth:`owed`."""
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

    # ------------------------------------------------------------------ real time, per sample
    def send_command(
        self,
        tick: int,
        z_set_m: float,
        dz_set_mps: float,
        delta_f_act_n: float,
        a_l_m2: float,
        command_age_ticks: int,
        flags: int,
    ) -> None:
        """Real time: send the COMMAND of sample ``tick`` (no objects on the way)."""
        self.stats.sent += 1
        data = self.sender.pack_command(
            tick,
            z_set_m,
            dz_set_mps,
            delta_f_act_n,
            a_l_m2,
            command_age_ticks,
            flags,
            time.monotonic_ns(),
        )
        with contextlib.suppress(OSError):
            self.sock.sendto(data, self.address)

    def poll(self) -> None:
        """Real time: take every datagram queued, without waiting; each accepted FEEDBACK is
        kept by its tick (:meth:`owed`), its round trip timed and given to the phase lock."""
        sock, receiver = self.sock, self.receiver
        offset = time.time_ns() - time.monotonic_ns()  # CLOCK_REALTIME stamps to monotonic
        while True:
            try:
                data, anc, _flags, _peer = sock.recvmsg(256, 64)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return
            t_arr = 0
            for level, kind, raw in anc:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(raw) >= 16:
                    sec, nsec = _TIMESPEC.unpack_from(raw)
                    t_arr = sec * 1_000_000_000 + nsec - offset
            got = receiver.accept_feedback(data)
            if got is None:
                continue
            if isinstance(got, Datagram):
                if isinstance(got.body, Welcome):
                    self.sender.session_id = got.session_id  # a session re-opened (reopen)
                    self.reopened += 1
                    continue
                if not isinstance(got.body, Feedback):
                    continue
                got = feedback_tuple(got.body)
            self._keep(got, t_arr or time.monotonic_ns())

    def reopen(self) -> None:
        """Real time, the link lost: offer a new session (a HELLO; its WELCOME is taken by
        :meth:`poll`, no wait), so that the rig's safe stop, which runs on its own clock to
        STOPPED, is seen and recorded (a rig whose command timeout ended the old session
        answers a new one, and a session opened during its safe-state sequence sees it)."""
        nonce = new_nonce()
        self.receiver.expect_welcome(nonce)
        self.sender.session_id = None
        self.reopen_sent += 1
        self._send(self.sender.pack(Hello(nonce), time.monotonic_ns()))

    def _keep(self, fb: FeedbackTuple, t_arr_ns: int) -> None:
        tick = fb[0]
        recent = self.recent
        if tick <= self.newest_tick:
            if tick == self.newest_tick:
                # the rig stepped again on the same command (ours came late, or stopped): its
                # newer state replaces the older one (a safe stop shows in its status)
                self.stats.duplicates += 1
                recent[tick] = fb
                if fb[2] and t_arr_ns - fb[2] < PERIOD_NS:
                    self.stats.duplicates_rig_late += 1  # its step before took this one early
                else:
                    self.stats.duplicates_command_late += 1  # our next one missed its step
            return
        self.newest_tick = tick
        recent[tick] = fb
        recent.pop(tick - _RECENT, None)
        if fb[2]:
            rtt = t_arr_ns - fb[2]
            self.stats.rtt.add(rtt * 1e-9)
            if self.stamped:
                self.phase.add(rtt)

    def owed(self, tick: int) -> FeedbackTuple | None:
        """Real time: the feedback of sample ``tick``, else the newest older one (counted
        late), else None (none yet)."""
        fb = self.recent.get(tick)
        if fb is not None:
            return fb
        self.stats.late += 1
        for t in range(min(tick, self.newest_tick), max(tick - _RECENT, -1), -1):
            fb = self.recent.get(t)
            if fb is not None:
                return fb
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
