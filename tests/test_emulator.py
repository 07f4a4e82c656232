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
