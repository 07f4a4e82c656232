"""rig_emulator: a stand-in for the rig controller PC, speaking the rig side of the rig link.

Not a ROS node (a real rig is not one): a UDP server (:mod:`test_rig_bridge.rig_link`, the
protocol in docs/rig_link.md) whose physics is the virtual rig (:class:`~test_rig_bridge.rig.
TestRig`: position loop as a delay, linear or thermodynamic spring, dF_Act, 170 Hz filter,
sensor noise) and whose interlocks are its own, as a real machine's are:

* no accepted COMMAND for ``command_timeout_ms``: the session ends, the rig enters its safe
  state (hold, then ramp to zero compression) and steps on its own 1 kHz clock until STOPPED;
* travel and force limits (the rig's), an e-stop latched until re-armed (REARM, only once
  STOPPED), one authenticated session at a time (a HELLO while a session is live is ignored).
* a HELLO only gets an *offer* (a WELCOME); the session opens with its first valid COMMAND
  (protocol 1.1). A HELLO replayed by a stranger therefore opens nothing: it neither locks
  the client out nor touches the rig's state, and a safe-state sequence, once started, runs to
  STOPPED on the rig's own clock whatever arrives; only a REARM once STOPPED ends it.

``lockstep``: one step per accepted COMMAND of the next tick (a retransmitted COMMAND of a tick
already stepped gets that tick's feedback again, nothing is stepped twice), so a lockstep run
equals the in-process rig to the last bit. ``realtime``: the rig steps on its own 1 kHz clock
with the newest command and answers every step. Every status change and interlock goes to the
log (JSON lines, CLOCK_MONOTONIC ns), which is what a test of the safe stop reads.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import selectors
import signal
import socket
import sys
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hil_runtime.vocabulary import ClockMode, values

from .params import BRIDGE, RigConfig, rig_config
from .rig import RigFault, RigInputs, RigOutput, RigStatus, TestRig
from .rig_link import (
    Bye,
    Command,
    CommandFlag,
    Datagram,
    Feedback,
    Hello,
    Interlock,
    Receiver,
    Role,
    Sender,
    load_key,
    new_session,
)

_MS = 1_000_000
Address = tuple[str, int]
Reply = tuple[bytes, Address]


#: A new session may wait this long for its first COMMAND (a graph's start-up) [ns].
FIRST_COMMAND_GRACE_NS = 120 * 1_000_000_000


@dataclass
class _Session:
    peer: Address
    receiver_id: int
    last_valid_ns: int
    commanded: bool = True  # a session exists only from its first valid COMMAND on
    stepped: OrderedDict[int, Feedback] = field(default_factory=OrderedDict)


@dataclass
class _Offer:
    """A session offered in a WELCOME: where it goes, and when (it expires unused)."""

    peer: Address
    t_ns: int


class RigEmulator:
    """The rig controller's logic, without sockets: datagrams and clock ticks in, replies out.

    Parameters
    ----------
    key : bytes
        The pre-shared key.
    cfg : RigConfig
        The virtual rig (the bridge's parameter table, resolved).
    realtime : bool
        Step on the own 1 kHz clock (True) or once per accepted command (False).
    command_timeout_ms : float
        No accepted COMMAND for this long ends the session and starts the safe stop.
    log : callable
        Receives one dict per event (``t_ns``, ``event``, rig ``status``, ``fault``, ...).
    """

    def __init__(
        self,
        key: bytes,
        cfg: RigConfig,
        realtime: bool,
        command_timeout_ms: float,
        log: Callable[[dict[str, Any]], None],
    ) -> None:
        self.key = key
        self.cfg = cfg
        self.rig = TestRig(cfg.rig, cfg.thermo)
        self.realtime = realtime
        self.timeout_ns = round(command_timeout_ms * _MS)
        self.log = log
        self.receiver = Receiver(key, Role.RIG)
        self.sender = Sender(key)
        self.session: _Session | None = None
        self.offers: dict[int, _Offer] = {}
        self.last_feedback: Feedback | None = None
        self.tick = -1  # the newest tick stepped
        self.newest: Command | None = None
        self.newest_seq = 0
        self.newest_t_send = 0
        self.self_stepping = False
        self.interlock = Interlock.NONE
        self.hello_refused = 0
        self._last_status = RigStatus.RUNNING
        self._next_step_ns = 0
        self._since_cmd = 0  # real time: own steps since the newest command arrived
        self.overruns = 0  # own clock: cycles missed (late by more than a period)

    # ------------------------------------------------------------------ datagrams
    def on_datagram(self, data: bytes, peer: Address, now_ns: int) -> list[Reply]:
        d = self.receiver.accept(data)
        if d is None:
            return []
        if isinstance(d.body, Hello):
            return self._hello(d.body, peer, now_ns)
        if self.session is None or self.session.receiver_id != self.receiver.session_id:
            self._open(d.session_id, now_ns)  # the first COMMAND of an offered session
        s = self.session
        if s is None or peer != s.peer:
            return []
        if isinstance(d.body, Bye):
            self._end_session(now_ns, "bye")
            return []
        assert isinstance(d.body, Command)
        s.last_valid_ns = now_ns
        s.commanded = True
        return self._command(d, d.body, now_ns)

    def _live(self, now_ns: int) -> bool:
        s = self.session
        return s is not None and now_ns - s.last_valid_ns <= self.timeout_ns

    def _hello(self, body: Hello, peer: Address, now_ns: int) -> list[Reply]:
        """An offer (WELCOME, seq 1 of the offered session), unless a session is live. It
        changes nothing else: not the rig, not the safe-state sequence, not the session."""
        if self._live(now_ns):
            self.hello_refused += 1
            return []
        welcome, sid = new_session(self.key, body.client_nonce)
        # one offer per address: the next HELLO from there replaces it, so a stranger who
        # replays HELLOs from its address, however often, holds one offer and never pushes
        # out the client's (the client's first COMMAND may come seconds after its WELCOME)
        for old in [k for k, o in self.offers.items() if o.peer == peer]:
            del self.offers[old]
            self.receiver.withdraw(old)
        withdrawn = self.receiver.offer(sid)
        if withdrawn is not None:
            self.offers.pop(withdrawn, None)
        self.offers[sid] = _Offer(peer, now_ns)
        self.log({"t_ns": now_ns, "event": "offer", "peer": f"{peer[0]}:{peer[1]}"})
        return [(Sender(self.key, sid).pack(welcome, now_ns), peer)]

    def _open(self, sid: int, now_ns: int) -> None:
        """The receiver opened offered session ``sid`` on its first valid COMMAND."""
        offer = self.offers.pop(sid, None)
        self.offers.clear()
        if offer is None or self.receiver.session_id != sid:
            return
        if self.session is not None:  # a session that was no longer live is replaced
            self._end_session(now_ns, "replaced", reset_receiver=False)
        self.session = _Session(offer.peer, sid, now_ns)
        self.sender.resume(sid, 2)  # the WELCOME was seq 1
        self.log({"t_ns": now_ns, "event": "session", "peer": f"{offer.peer[0]}:{offer.peer[1]}"})

    def _command(self, d: Datagram, cmd: Command, now_ns: int) -> list[Reply]:
        assert self.session is not None
        rearm = cmd.flags & CommandFlag.REARM and not cmd.flags & CommandFlag.ESTOP
        if rearm and self.rig.status is RigStatus.STOPPED:
            self.rig = TestRig(self.cfg.rig, self.cfg.thermo)
            self.interlock = Interlock.NONE
            self.self_stepping = False  # the safe-state sequence ends here, and only here
            self.log({"t_ns": now_ns, "event": "rearmed"})
        self.newest, self.newest_seq, self.newest_t_send = cmd, d.seq, d.t_sender_ns
        if self.realtime:
            self._since_cmd = 0
            return []
        if self.self_stepping:
            # the safe-state sequence steps on the rig's own clock; a COMMAND steps nothing
            # and is answered with the rig's state (SAFE_HOLD, SAFE_RAMP or STOPPED)
            fb = self.last_feedback
            return [] if fb is None else [(self.sender.pack(fb, now_ns), self.session.peer)]
        cached = self.session.stepped.get(cmd.tick)
        if cached is not None:  # a retransmission: the same answer again, nothing stepped
            return [(self.sender.pack(cached, now_ns), self.session.peer)]
        if cmd.tick <= self.tick:
            return []  # older than the newest stepped and no longer cached
        self.tick = cmd.tick
        fb = self._step(cmd, cmd.command_age_ticks, now_ns)
        return [(self.sender.pack(fb, now_ns), self.session.peer)]

    # ------------------------------------------------------------------ stepping
    def _step(self, cmd: Command | None, age: int, now_ns: int) -> Feedback:
        if cmd is None or self.self_stepping:
            z, dz_f, a_l, fault, estop = 0.0, 0.0, self.cfg.thermo.geometry.a_l0, False, False
            age = 2**31
            if cmd is not None:
                z, dz_f, a_l = cmd.z_set_m, cmd.delta_f_act_n, cmd.a_l_m2
        else:
            z, dz_f, a_l = cmd.z_set_m, cmd.delta_f_act_n, cmd.a_l_m2
            fault = bool(cmd.flags & CommandFlag.ACTUATOR_FAULT)
            estop = bool(cmd.flags & CommandFlag.ESTOP)
        out = self.rig.step(RigInputs(z, age, dz_f, a_l, fault, estop))
        self._note(out, now_ns)
        fb = Feedback(
            tick=max(self.tick, 0),
            echo_seq=self.newest_seq,
            echo_t_send_ns=self.newest_t_send,
            z_meas_m=out.z_meas,
            f_meas_n=out.f_meas if math.isfinite(out.f_meas) else 0.0,
            f_static_n=out.f_static,
            status=out.status,
            fault=out.fault,
            interlock=self.interlock,
        )
        self.last_feedback = fb
        if self.session is not None and not self.self_stepping:
            self.session.stepped[fb.tick] = fb
            while len(self.session.stepped) > 64:
                self.session.stepped.popitem(last=False)
        return fb

    def _note(self, out: RigOutput, now_ns: int) -> None:
        flags = {
            RigFault.TRAVEL_LIMIT: Interlock.TRAVEL_LIMIT,
            RigFault.FORCE_LIMIT: Interlock.FORCE_LIMIT,
            RigFault.EMERGENCY_STOP: Interlock.ESTOP_LATCHED,
        }
        self.interlock |= flags.get(out.fault, Interlock.NONE)
        if out.status is not self._last_status:
            self._last_status = out.status
            self.log(
                {
                    "t_ns": now_ns,
                    "event": "status",
                    "status": out.status.name,
                    "fault": out.fault.name,
                    "tick": self.tick,
                }
            )

    def _end_session(self, now_ns: int, why: str, reset_receiver: bool = True) -> None:
        last = self.session.last_valid_ns if self.session is not None else now_ns
        self.session = None
        if reset_receiver:
            self.receiver.reset()
        self.sender.session_id = None
        self.rig.trip(RigFault.STALE_COMMAND)
        self.self_stepping = True
        if not self.realtime or self._next_step_ns == 0:
            self._next_step_ns = now_ns  # real time: the own clock's grid runs on
        self.log(
            {"t_ns": now_ns, "event": why, "status": self.rig.status.name, "last_command_ns": last}
        )

    def on_clock(self, now_ns: int) -> list[Reply]:
        """Called at least every millisecond: the command timeout, and the own 1 kHz clock
        (real time, or the safe stop after a timeout) with the steps that are due."""
        s = self.session
        if s is not None and not self._live(now_ns):
            self.interlock |= Interlock.COMMAND_TIMEOUT
            self._end_session(now_ns, "command_timeout")
        for sid in [k for k, o in self.offers.items() if now_ns - o.t_ns > FIRST_COMMAND_GRACE_NS]:
            del self.offers[sid]  # an offer nobody took
            self.receiver.withdraw(sid)
        own = self.self_stepping or (self.realtime and self.newest is not None)
        if not own or (self.rig.status is RigStatus.STOPPED and self.self_stepping):
            return []
        replies: list[Reply] = []
        while now_ns >= self._next_step_ns:
            if self._next_step_ns == 0:
                self._next_step_ns = now_ns  # the first step: the clock's grid starts here
            elif now_ns - self._next_step_ns > _MS:
                # late by more than a period (a stall): the missed cycles are missed, as on a
                # rig's controller, no burst of catch-up steps, and the steps stay on the
                # clock's grid, as a timer interrupt's do (the bridge holds its phase to it)
                self.overruns += 1
                self._next_step_ns += (now_ns - self._next_step_ns) // _MS * _MS
            self._next_step_ns += _MS
            if not self.self_stepping and self.newest is not None:
                self.tick = self.newest.tick  # the sample the newest command is for
            fb = self._step(self.newest, self._age(), now_ns)
            self._since_cmd += 1
            if self.session is not None and (self.realtime or not self.self_stepping):
                # real time: a session opened during the safe-state sequence sees it too
                replies.append((self.sender.pack(fb, now_ns), self.session.peer))
        return replies

    def _age(self) -> int:
        """Real time: how stale the set-point is, on the rig's own clock: the client's age of
        it plus the rig's steps since the newest command arrived."""
        cmd = self.newest
        return 0 if cmd is None else cmd.command_age_ticks + self._since_cmd

    def next_wake_ns(self, now_ns: int) -> int:
        """When :meth:`on_clock` must run next (at most a millisecond away: the timeout)."""
        stepping = self.self_stepping and self.rig.status is not RigStatus.STOPPED
        if stepping or (self.realtime and self.newest is not None and not self.self_stepping):
            return min(max(self._next_step_ns, now_ns), now_ns + _MS)
        return now_ns + _MS


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="rig_emulator", description=__doc__.split("\n\n")[0])
    ap.add_argument("--bind", default="127.0.0.1", help="address to listen on")
    ap.add_argument("--port", type=int, required=True, help="UDP port (0: any; see --ready)")
    ap.add_argument("--key-file", required=True, help="the pre-shared key (mode 0600)")
    ap.add_argument("--params", help="YAML of the bridge's rig parameters (its table)")
    ap.add_argument("--clock", choices=values(ClockMode), default=ClockMode.LOCKSTEP.value)
    ap.add_argument("--command-timeout-ms", type=float, default=50.0)
    ap.add_argument("--log", help="JSON-lines log of the rig's events (default: stderr)")
    ap.add_argument("--ready", help="file to write the bound port into once listening")
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority (0: off), as a rig controller's real-time target",
    )
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    try:
        key = load_key(args.key_file)
    except PermissionError as exc:
        print(f"rig_emulator: {exc}", file=sys.stderr)
        return 2
    given = yaml.safe_load(Path(args.params).read_text()) if args.params else {}
    v = BRIDGE.resolve({k: x for k, x in (given or {}).items() if k in BRIDGE.names})
    cfg = rig_config(v, int((given or {}).get("watchdog_ticks", 20)))
    out = open(args.log, "a", buffering=1) if args.log else sys.stderr  # noqa: SIM115

    def log(entry: dict[str, Any]) -> None:
        out.write(json.dumps(entry) + "\n")

    emu = RigEmulator(key, cfg, args.clock == ClockMode.REALTIME, args.command_timeout_ms, log)
    if args.rt_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except (PermissionError, OSError) as exc:
            log({"t_ns": time.monotonic_ns(), "event": "rt_priority_not_applied", "why": str(exc)})
    return _serve(emu, args, log)


def _serve_realtime(emu: RigEmulator, sock: socket.socket, stop: list[bool]) -> None:
    """Real time: the rig controller's 1 kHz loop, as rig_link_c's example server runs it.
    Sleep to the period's due time (``clock_nanosleep``: a selector's timeout would be rounded
    up to a millisecond, and the rig would step when the client's datagrams wake it, not on
    its own clock), take what arrived, step on the period's due time, answer. A period missed
    is missed; the loop stays on its grid."""
    next_ns = time.monotonic_ns()
    while not stop[0]:
        next_ns += _MS
        delay = next_ns - time.monotonic_ns()
        if delay > 0:
            time.sleep(delay * 1e-9)
        now = time.monotonic_ns()
        if now - next_ns > _MS:
            next_ns += (now - next_ns) // _MS * _MS
        replies: list[Reply] = []
        while True:
            try:
                data, peer = sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            replies += emu.on_datagram(data, peer, time.monotonic_ns())
        replies += emu.on_clock(next_ns)
        for data, peer in replies:
            with contextlib.suppress(OSError):  # the client is gone; its timeout handles it
                sock.sendto(data, peer)


def _serve(
    emu: RigEmulator, args: argparse.Namespace, log: Callable[[dict[str, Any]], None]
) -> int:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((args.bind, args.port))
    sock.setblocking(False)
    if args.ready:
        Path(args.ready).write_text(str(sock.getsockname()[1]))
    stop = [False]
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.__setitem__(0, True))
    sel = selectors.DefaultSelector()
    sel.register(sock, selectors.EVENT_READ)
    log({"t_ns": time.monotonic_ns(), "event": "listening", "port": sock.getsockname()[1]})
    if emu.realtime:
        _serve_realtime(emu, sock, stop)
    while not stop[0] and not emu.realtime:
        now = time.monotonic_ns()
        timeout = max(0, emu.next_wake_ns(now) - now) * 1e-9
        replies: list[Reply] = []
        if sel.select(timeout):
            while True:
                try:
                    data, peer = sock.recvfrom(65536)
                except BlockingIOError:
                    break
                replies += emu.on_datagram(data, peer, time.monotonic_ns())
        replies += emu.on_clock(time.monotonic_ns())
        for data, peer in replies:
            with contextlib.suppress(OSError):  # the client is gone; its timeout handles it
                sock.sendto(data, peer)
    counts = {r.name: n for r, n in emu.receiver.counts.items() if n}
    log(
        {
            "t_ns": time.monotonic_ns(),
            "event": "exit",
            "status": emu.rig.status.name,
            "rejected": counts,
            "accepted": emu.receiver.accepted,
            "hello_refused": emu.hello_refused,
            "overruns": emu.overruns,
        }
    )
    sock.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
