"""The rig emulator's logic without sockets: session, lockstep stepping, its own interlocks."""

from __future__ import annotations

from typing import Any

import pytest

from airspring_graph import spec
from test_rig_bridge.emulator import RigEmulator
from test_rig_bridge.params import rig_config
from test_rig_bridge.rig import RigFault, RigStatus
from test_rig_bridge.rig_link import (
    Command,
    CommandFlag,
    Feedback,
    Hello,
    Receiver,
    Role,
    Sender,
    Welcome,
    new_nonce,
)

KEY = bytes(range(32))
MS = 1_000_000
PEER = ("127.0.0.1", 40000)


class Client:
    """The bridge's side, by hand."""

    def __init__(self, key: bytes = KEY) -> None:
        self.rx = Receiver(key, Role.CLIENT)
        self.tx = Sender(key)

    def hello(self) -> bytes:
        nonce = new_nonce()
        self.rx.expect_welcome(nonce)
        return self.tx.pack(Hello(nonce), 0)

    def take(self, replies: list[tuple[bytes, Any]]) -> list[Any]:
        out = []
        for data, _peer in replies:
            d = self.rx.accept(data)
            if d is not None:
                if isinstance(d.body, Welcome):
                    self.tx.session_id = d.session_id
                out.append(d.body)
        return out

    def command(self, tick: int, flags: CommandFlag = CommandFlag.ENABLE, z: float = 0.0) -> bytes:
        return self.tx.pack(Command(tick, z, 0.0, 0.0, 0.0022, 0, flags), tick * MS)


def emulator(realtime: bool = False, timeout_ms: float = 50.0) -> tuple[RigEmulator, list[Any]]:
    log: list[dict[str, Any]] = []
    v = spec.resolve("bridge", {"hold_ticks": 5, "ramp_speed_mps": 0.5})
    emu = RigEmulator(KEY, rig_config(v, 20), realtime, timeout_ms, log.append)
    return emu, log


def connected(realtime: bool = False) -> tuple[RigEmulator, Client, list[Any]]:
    emu, log = emulator(realtime)
    c = Client()
    (w,) = c.take(emu.on_datagram(c.hello(), PEER, 0))
    assert isinstance(w, Welcome)
    return emu, c, log


def test_one_step_per_command_and_a_retransmission_is_answered_from_the_cache() -> None:
    emu, c, _ = connected()
    (fb0,) = c.take(emu.on_datagram(c.command(0, z=0.01), PEER, 1 * MS))
    assert isinstance(fb0, Feedback) and fb0.tick == 0 and fb0.status is RigStatus.RUNNING
    steps: list[int] = []
    step = emu.rig.step
    emu.rig.step = lambda inp: (steps.append(1), step(inp))[1]  # type: ignore[method-assign]
    (again,) = c.take(emu.on_datagram(c.command(0, z=0.01), PEER, 2 * MS))  # new seq, same tick
    assert again.tick == 0 and again.f_meas_n == fb0.f_meas_n
    assert emu.tick == 0 and steps == []  # answered from the cache, not stepped again
    (fb1,) = c.take(emu.on_datagram(c.command(1, z=0.01), PEER, 3 * MS))
    assert fb1.tick == 1 and steps == [1]


def test_a_second_client_is_refused_while_a_session_is_live() -> None:
    emu, c, _ = connected()
    c.take(emu.on_datagram(c.command(0), PEER, 1 * MS))
    other = Client()
    assert other.take(emu.on_datagram(other.hello(), ("127.0.0.1", 40001), 2 * MS)) == []
    assert emu.hello_refused == 1
    # a command from the other address, even with the right session, is not acted on
    assert emu.on_datagram(c.command(1), ("127.0.0.1", 40001), 3 * MS) == []


def test_wrong_key_is_rejected_and_counted() -> None:
    emu, _ = emulator()
    bad = Client(bytes(32))
    assert emu.on_datagram(bad.hello(), PEER, 0) == []
    assert sum(emu.receiver.counts.values()) == 1 and emu.session is None


def test_command_timeout_brings_the_rig_to_stopped_on_its_own_clock() -> None:
    emu, c, log = connected()
    for k in range(30):  # past the 10-sample position delay: the machine is at 20 mm
        c.take(emu.on_datagram(c.command(k, z=0.02), PEER, k * MS // 10))
    t = 3 * MS
    while emu.rig.status is not RigStatus.STOPPED and t < 2_000 * MS:
        t += MS
        emu.on_clock(t)
    assert emu.rig.status is RigStatus.STOPPED and emu.rig.fault is RigFault.STALE_COMMAND
    assert emu.next_wake_ns(t) == t + MS  # stopped: no busy loop, only the timeout checks
    events = [e["event"] for e in log]
    assert "command_timeout" in events
    timeout_at = next(e["t_ns"] for e in log if e["event"] == "command_timeout")
    stopped_at = next(e["t_ns"] for e in log if e.get("status") == "STOPPED")
    assert 53 * MS <= timeout_at <= 55 * MS  # 50 ms after the last command
    # then hold 5 samples and ramp 20 mm at 0.5 m/s (40 ms), within a few samples
    assert stopped_at - timeout_at == pytest.approx(45 * MS, abs=5 * MS)


def test_estop_is_latched_until_rearmed_once_stopped() -> None:
    emu, c, _ = connected()
    c.take(emu.on_datagram(c.command(0, CommandFlag.ENABLE | CommandFlag.ESTOP), PEER, 0))
    assert emu.rig.status is RigStatus.SAFE_HOLD and emu.rig.fault is RigFault.EMERGENCY_STOP
    tick = 1
    while emu.rig.status is not RigStatus.STOPPED and tick < 500:
        c.take(emu.on_datagram(c.command(tick), PEER, tick * MS))
        tick += 1
    assert emu.rig.status is RigStatus.STOPPED  # a plain command does not re-arm
    c.take(emu.on_datagram(c.command(tick, CommandFlag.ENABLE | CommandFlag.REARM), PEER, tick))
    assert emu.rig.status is RigStatus.RUNNING


def test_realtime_steps_on_its_own_clock_with_the_newest_command() -> None:
    emu, c, _ = connected(realtime=True)
    assert emu.on_datagram(c.command(0, z=0.01), PEER, 0) == []  # no reply on receipt
    fbs = c.take(emu.on_clock(0)) + c.take(emu.on_clock(1 * MS)) + c.take(emu.on_clock(2 * MS))
    assert len(fbs) == 3 and all(isinstance(f, Feedback) for f in fbs)
    assert emu.next_wake_ns(2 * MS) == 3 * MS


def _until_stopped(emu: RigEmulator, t: int, limit_ms: int = 2_000) -> int:
    """Own clock steps until STOPPED; the time it was reached [ns] (or the limit)."""
    end = t + limit_ms * MS
    while emu.rig.status is not RigStatus.STOPPED and t < end:
        t += MS
        emu.on_clock(t)
    return t


STRANGER = ("10.0.0.66", 5555)


def test_a_hello_replayed_after_bye_neither_halts_the_safe_stop_nor_locks_the_client_out() -> None:
    """Issue 24, finding 1: a HELLO captured on the link and sent again after the session's BYE
    gets an offer nobody can use; the safe stop runs to STOPPED as without it, and the client's
    fresh HELLO opens a session at once."""
    from test_rig_bridge.rig_link import Bye

    stopped: dict[bool, int] = {}
    for replay in (False, True):
        emu, _log = emulator(timeout_ms=50.0)
        c = Client()
        captured = c.hello()
        c.take(emu.on_datagram(captured, PEER, 0))
        for k in range(30):
            c.take(emu.on_datagram(c.command(k, z=0.02), PEER, k * MS // 10))
        emu.on_datagram(c.tx.pack(Bye(), 4 * MS), PEER, 4 * MS)
        assert emu.session is None and emu.rig.status is RigStatus.SAFE_HOLD
        if replay:
            assert len(emu.on_datagram(captured, STRANGER, 5 * MS)) == 1  # a WELCOME: an offer
            assert emu.session is None  # ... and nothing else
        stopped[replay] = _until_stopped(emu, 5 * MS)
        assert emu.rig.status is RigStatus.STOPPED
        # the legitimate client comes back: a fresh HELLO is answered, its COMMAND opens it
        c2 = Client()
        (w,) = c2.take(emu.on_datagram(c2.hello(), PEER, stopped[replay] + MS))
        assert isinstance(w, Welcome) and emu.hello_refused == 0
        rearm = CommandFlag.ENABLE | CommandFlag.REARM
        (fb,) = c2.take(emu.on_datagram(c2.command(100, rearm), PEER, stopped[replay] + 2 * MS))
        assert emu.session is not None and emu.session.peer == PEER
        assert isinstance(fb, Feedback) and fb.status is RigStatus.RUNNING
    assert stopped[True] == stopped[False]  # the replay changed nothing of the safe stop


def test_a_replayed_hello_before_and_during_a_session_takes_nothing() -> None:
    emu, _ = emulator()
    c = Client()
    captured = c.hello()
    # before: the stranger replays the client's HELLO first; the client's own offer still opens
    assert len(emu.on_datagram(captured, STRANGER, 0)) == 1
    (w,) = c.take(emu.on_datagram(c.hello(), PEER, MS))
    assert isinstance(w, Welcome)
    (fb,) = c.take(emu.on_datagram(c.command(0), PEER, 2 * MS))
    assert isinstance(fb, Feedback) and emu.session is not None and emu.session.peer == PEER
    assert emu.receiver.offers == ()  # the stranger's offer was withdrawn
    # during: refused while the session is live, and the session goes on
    assert emu.on_datagram(captured, STRANGER, 3 * MS) == []
    assert emu.hello_refused == 1
    (fb1,) = c.take(emu.on_datagram(c.command(1), PEER, 4 * MS))
    assert fb1.tick == 1


def test_a_hello_flood_neither_opens_a_session_nor_stops_the_safe_sequence() -> None:
    emu, _ = emulator(timeout_ms=50.0)
    c = Client()
    c.take(emu.on_datagram(c.hello(), PEER, 0))
    for k in range(30):
        c.take(emu.on_datagram(c.command(k, z=0.02), PEER, k * MS // 10))
    flood = [Client().hello() for _ in range(200)]
    t = 3 * MS
    while emu.rig.status is not RigStatus.STOPPED and t < 2_000 * MS:
        t += MS
        emu.on_clock(t)  # the command timeout, then the safe stop
        for h in flood[(t // MS) % 200 : (t // MS) % 200 + 5]:
            emu.on_datagram(h, STRANGER, t)  # 5 HELLOs per millisecond
    assert emu.rig.status is RigStatus.STOPPED and emu.session is None
    assert len(emu.receiver.offers) <= emu.receiver.MAX_OFFERS
    # the client gets in, though its first COMMAND comes after 200 more HELLOs of the flood
    # (one offer per address: the stranger's replace each other, never the client's)
    c2 = Client()
    c2.take(emu.on_datagram(c2.hello(), PEER, t + MS))
    for h in flood:
        emu.on_datagram(h, STRANGER, t + MS)
    assert len(emu.receiver.offers) == 2
    (fb,) = c2.take(emu.on_datagram(c2.command(200), PEER, t + 2 * MS))
    assert isinstance(fb, Feedback) and emu.session is not None and emu.session.peer == PEER


def test_a_command_of_a_new_session_does_not_interrupt_the_safe_sequence() -> None:
    """The safe-state sequence runs to STOPPED whatever arrives: a new session's plain
    COMMANDs step nothing and are answered with the rig's state; only REARM once STOPPED
    ends it."""
    emu, c, _ = connected()
    for k in range(30):
        c.take(emu.on_datagram(c.command(k, z=0.02), PEER, k * MS // 10))
    emu.on_clock(60 * MS)  # 50 ms without a command: the safe stop starts
    assert emu.session is None and emu.self_stepping
    c2 = Client()
    c2.take(emu.on_datagram(c2.hello(), PEER, 61 * MS))
    answers = c2.take(emu.on_datagram(c2.command(30, z=0.02), PEER, 62 * MS))
    assert all(a.status is not RigStatus.RUNNING for a in answers)
    assert emu.self_stepping
    t = _until_stopped(emu, 62 * MS)
    assert emu.rig.status is RigStatus.STOPPED
    c2.take(emu.on_datagram(c2.command(31, CommandFlag.ENABLE | CommandFlag.REARM), PEER, t))
    assert emu.rig.status is RigStatus.RUNNING and not emu.self_stepping
