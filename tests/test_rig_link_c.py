"""The rig side in C (rig_link_c/) speaks the same protocol as the reference implementation.

- The page's test vectors and RFC 4231's HMAC-SHA256 vectors, for each crypto back end
  (``test_vectors_openssl``, ``test_vectors_mbedtls``).
- A differential test: the same 10^5 datagrams (valid ones, replays, duplicates, reorders,
  every corruption the fault proxy makes, frames of other kinds and other sessions, random
  bytes), with the same offers, withdrawals and resets, fed to the C receiver (``rl_replay``)
  and to :class:`test_rig_bridge.rig_link.Receiver`: the same accept or reject reason, the same
  session and last seq after every one, and the same counters at the end; again under
  AddressSanitizer and UndefinedBehaviorSanitizer (``rig_link_c/build-asan``).
- The rig controller (``rl_rig`` over the example's linear rig, ``rl_rig_replay``) against
  :class:`test_rig_bridge.emulator.RigEmulator`: the same datagrams at the same times, the same
  clock ticks and rig nonces; the same replies byte for byte, log events and state, in
  lockstep and in real time, with and without the sanitizers.

scripts/setup builds rig_link_c (rig_link_c/build, rig_link_c/build-asan).
"""

from __future__ import annotations

import hmac
import os
import random
import struct
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from test_rig_bridge import rig_link as rl
from test_rig_bridge.rig import RigFault, RigStatus

ROOT = Path(__file__).resolve().parents[1]
#: the builds under test; a port of the rig side points RIG_LINK_C_BUILD at its own build of the
#: drivers (rl_replay_openssl, rl_rig_replay_openssl, ...: docs/rig_link.md, "Porting")
BUILD = Path(os.environ.get("RIG_LINK_C_BUILD", ROOT / "rig_link_c" / "build"))
ASAN = Path(os.environ.get("RIG_LINK_C_BUILD_ASAN", ROOT / "rig_link_c" / "build-asan"))
N_DATAGRAMS = 100_000
#: every test of the module on one pytest-xdist worker (scripts/test: --dist loadgroup), so that
#: the differential test's script of 10^5 datagrams is made once, not once per worker
pytestmark = pytest.mark.xdist_group("rig_link_c")
REASONS = list(rl.Reject)


def _binary(build: Path, name: str) -> Path:
    exe = build / name
    assert exe.exists(), f"{exe}: not built (scripts/setup builds rig_link_c)"
    return exe


@pytest.mark.parametrize("backend", ["openssl", "mbedtls"])
def test_vectors_of_the_page_and_of_rfc_4231(backend: str) -> None:
    res = subprocess.run(
        [str(_binary(BUILD, f"test_vectors_{backend}"))],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{backend}: all vectors passed" in res.stdout


class Script:
    """Operations for rl_replay and the lines the Python Receiver says they give."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.key = self.rng.randbytes(32)
        self.ops: list[str] = [f"K {self.key.hex()}"]
        self.expected: list[str] = []
        self.what: list[str] = []  # what each output line was, for a readable failure
        self.n_datagrams = 0
        self.rx = rl.Receiver(self.key, rl.Role.RIG)

    def role(self, role: rl.Role) -> None:
        self.rx = rl.Receiver(self.key, role)
        self.ops.append("R rig" if role is rl.Role.RIG else "R client")

    def accept(self, data: bytes, what: str) -> None:
        got = self.rx.accept(data)
        reason = 0
        if got is None:
            assert self.rx.last_reject is not None
            reason = REASONS.index(self.rx.last_reject.reason) + 1
        sid = "-" if self.rx.session_id is None else str(self.rx.session_id)
        self.ops.append(f"A {data.hex()}")
        self.expected.append(f"A {reason} {sid} {self.rx.last_seq}")
        self.what.append(what)
        self.n_datagrams += 1

    def offer(self, sid: int) -> None:
        withdrawn = self.rx.offer(sid)
        self.ops.append(f"O {sid}")
        self.expected.append(f"O {withdrawn or 0}")
        self.what.append(f"offer {sid}")

    def withdraw(self, sid: int) -> None:
        self.rx.withdraw(sid)
        self.ops.append(f"W {sid}")

    def reset(self) -> None:
        self.rx.reset()
        self.ops.append("X")

    def expect_welcome(self, nonce: bytes) -> None:
        self.rx.expect_welcome(nonce)
        self.ops.append(f"E {nonce.hex()}")

    def counters(self) -> None:
        c = self.rx.counts
        self.ops.append("C")
        self.expected.append("C " + " ".join(str(v) for v in [self.rx.accepted, *c.values()]))
        self.what.append("counters")


def _command(rng: random.Random, tick: int) -> rl.Command:
    return rl.Command(
        tick=tick,
        z_set_m=rng.uniform(-0.08, 0.08),
        dz_set_mps=rng.uniform(-1, 1),
        delta_f_act_n=rng.uniform(-1500, 1500),
        a_l_m2=rng.choice([0.0022, float("nan"), float("inf"), -0.0]),
        command_age_ticks=rng.choice([0, 0, 0, 3, 2**32 - 1]),
        flags=rl.CommandFlag(rng.randrange(0, 2**4)),
    )


def _resign(key: bytes, frame: bytes) -> bytes:
    """``frame`` with its HMAC made anew over its (changed) bytes: authentic, so that a later
    check is the one that fails."""
    return frame[:-32] + hmac.digest(key, frame[:-32], "sha256")


def _corruptions(s: Script, frame: bytes) -> Iterator[tuple[bytes, str]]:
    """The fault proxy's corruptions and the other failures of each check."""
    rng, key = s.rng, s.key
    b = bytearray(frame)
    i = rng.randrange(len(b))
    b[i] ^= 1 << rng.randrange(8)
    yield bytes(b), "bit flip"
    yield frame[: rng.randrange(0, len(frame))], "truncated"
    yield frame + rng.randbytes(rng.randrange(1, 40)), "oversized"
    yield rl.encode(rng.randbytes(32), *_header(frame), _body_of(key, frame)), "wrong key"
    yield _resign(key, b"ASRX" + frame[4:]), "magic"
    yield _resign(key, frame[:4] + bytes([rng.choice([0, 2, 255])]) + frame[5:]), "version"
    other = rng.choice([0, 6, 7, 255, 1, 2, 3, 4, 5])
    yield _resign(key, frame[:5] + bytes([other]) + frame[6:]), f"kind {other}"
    yield rng.randbytes(rng.randrange(0, 130)), "random bytes"
    yield b"ASRL\x01" + bytes([frame[5]]) + rng.randbytes(len(frame) - 6), "random body"


def _header(frame: bytes) -> tuple[int, int, int]:
    _m, _v, _k, _f, sid, seq, t = rl.HEADER.unpack_from(frame)
    return sid, seq, t


def _body_of(key: bytes, frame: bytes) -> rl.Body:
    return rl.decode(key, frame).body


def _rig_episode(s: Script) -> None:
    rng, key = s.rng, s.key
    sids: list[int] = []
    for _ in range(rng.randrange(1, 11)):  # HELLOs, each an offer; more than 8 evict
        nonce = rng.randbytes(16)
        hello = rl.encode(key, 0, rng.randrange(1, 9), rng.randrange(2**63), rl.Hello(nonce))
        s.accept(hello, "hello")
        sid = rl.session_id_of(key, nonce, rng.randbytes(16))
        s.offer(sid)
        sids.append(sid)
    if rng.random() < 0.2:
        s.withdraw(rng.choice(sids))
    if rng.random() < 0.1:
        s.accept(rl.encode(key, 0, 1, 0, rl.Hello(rng.randbytes(16)))[:8] + b"x" * 72, "junk")
    sid = rng.choice(sids)
    seq, tick = _commands(s, sid)
    if rng.random() < 0.6:
        seq += 1
        s.accept(rl.encode(key, sid, seq, 0, rl.Bye()), "bye")
        s.accept(rl.encode(key, sid, seq + 1, 0, _command(rng, tick + 1)), "after bye")
    if rng.random() < 0.3:
        s.reset()


def _commands(s: Script, sid: int) -> tuple[int, int]:
    """COMMANDs of ``sid`` with loss, replays, duplicates, reorders and corruptions; the last
    seq and tick."""
    rng, key = s.rng, s.key
    seq, tick, sent = 0, 0, []
    for _ in range(rng.randrange(5, 60)):
        seq += rng.choice([1, 1, 1, 2, 5])  # gaps: loss
        tick += 1
        frame = rl.encode(key, sid, seq, rng.randrange(2**63), _command(rng, tick))
        sent.append(frame)
        roll = rng.random()
        if roll < 0.55:
            s.accept(frame, "command")
        elif roll < 0.65 and len(sent) > 2:
            s.accept(frame, "command")
            s.accept(rng.choice(sent[:-1]), "replay")
        elif roll < 0.72:
            s.accept(frame, "command")
            s.accept(frame, "duplicate")
        elif roll < 0.80 and len(sent) > 1:
            s.accept(frame, "command (reordered)")
            s.accept(sent[-2], "reordered")
        else:
            for bad, what in _corruptions(s, frame):
                s.accept(bad, what)
        if rng.random() < 0.05:  # a frame of another session, or a HELLO with a session id
            other = rng.randrange(1, 2**64)
            s.accept(rl.encode(key, other, seq + 1, 0, _command(rng, tick)), "other session")
            hello = rl.encode(key, 0, 1, 0, rl.Hello(rng.randbytes(16)))
            bad = _resign(key, hello[:8] + struct.pack("<Q", other) + hello[16:])
            s.accept(bad, "hello with a session id")
    return seq, tick


def _client_episode(s: Script) -> None:
    rng, key = s.rng, s.key
    nonce = rng.randbytes(16)
    rig_nonce = rng.randbytes(16)
    sid = rl.session_id_of(key, nonce, rig_nonce)
    welcome = rl.encode(key, sid, 1, 0, rl.Welcome(nonce, rig_nonce))
    s.accept(welcome, "welcome before the hello")
    s.expect_welcome(nonce)
    stale = rl.encode(key, sid, 1, 0, rl.Welcome(rng.randbytes(16), rig_nonce))
    s.accept(stale, "stale welcome")
    for bad, what in _corruptions(s, welcome):
        s.accept(bad, f"welcome: {what}")
    s.accept(welcome, "welcome")
    seq = 1
    for _ in range(rng.randrange(5, 40)):
        seq += rng.choice([1, 1, 2])
        fb = rl.Feedback(
            tick=rng.randrange(2**64),
            echo_seq=rng.randrange(2**64),
            echo_t_send_ns=rng.randrange(2**64),
            z_meas_m=rng.uniform(-1, 1),
            f_meas_n=rng.uniform(0, 5000),
            f_static_n=2843.9,
            status=rng.choice(list(RigStatus)),
            fault=rng.choice(list(RigFault)),
            interlock=rl.Interlock(rng.randrange(16)),
        )
        frame = rl.encode(key, sid, seq, 0, fb)
        if rng.random() < 0.7:
            s.accept(frame, "feedback")
        else:
            for bad, what in _corruptions(s, frame):
                s.accept(bad, f"feedback: {what}")
        if rng.random() < 0.1:  # an undefined status or fault, signed: FIELD
            raw = bytearray(frame)
            raw[80 + rng.randrange(2)] = rng.choice([4, 9, 200, 255])
            s.accept(_resign(key, bytes(raw)), "feedback with an undefined field")
        if rng.random() < 0.05:
            s.accept(frame, "duplicate feedback")


def _script(seed: int, n: int) -> Script:
    s = Script(seed)
    while s.n_datagrams < n:
        if s.rng.random() < 0.75:
            if s.rx.role is not rl.Role.RIG or s.rng.random() < 0.1:
                s.role(rl.Role.RIG)
            _rig_episode(s)
        else:
            if s.rx.role is not rl.Role.CLIENT or s.rng.random() < 0.1:
                s.role(rl.Role.CLIENT)
            _client_episode(s)
        if s.rng.random() < 0.05:
            s.counters()
    s.counters()
    return s


@pytest.fixture(scope="module")
def script() -> Script:
    s = _script(seed=20261217, n=N_DATAGRAMS)
    reasons = {line.split()[1] for line in s.expected if line.startswith("A ")}
    # every check is exercised, and acceptance too
    assert reasons == {str(i) for i in range(len(REASONS) + 1)}, reasons
    return s


def _replay(exe: Path, s: Script) -> list[str]:
    res = subprocess.run(
        [str(exe)],
        input="\n".join(s.ops) + "\n",
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout.splitlines()


def _disagreements(s: Script, got: list[str]) -> list[str]:
    out = [
        f"#{i} {what}: python {want!r}, C {have!r}"
        for i, (want, have, what) in enumerate(zip(s.expected, got, s.what, strict=False))
        if want != have
    ]
    if len(got) != len(s.expected):
        out.append(f"C said {len(got)} lines, python {len(s.expected)}")
    return out


@pytest.mark.parametrize(
    ("build", "backend"),
    [(BUILD, "openssl"), (BUILD, "mbedtls"), (ASAN, "openssl")],
    ids=["openssl", "mbedtls", "asan-ubsan"],
)
def test_the_c_receiver_agrees_with_the_reference_on_every_datagram(
    script: Script, build: Path, backend: str
) -> None:
    assert script.n_datagrams >= N_DATAGRAMS
    got = _replay(_binary(build, f"rl_replay_{backend}"), script)
    bad = _disagreements(script, got)
    assert bad == [], f"{len(bad)} disagreements, the first: " + "; ".join(bad[:5])


# --- the rig controller: rl_rig against test_rig_bridge.emulator.RigEmulator -------------------

_MS = 1_000_000


class RigScript:
    """Datagrams (each with its source and time) and clock ticks for ``rl_rig_replay``, fed at
    the same time to the Python emulator; the lines it says they give (replies, log events)."""

    def __init__(self, seed: int, realtime: bool, monkeypatch: pytest.MonkeyPatch) -> None:
        from test_rig_bridge.emulator import RigEmulator
        from test_rig_bridge.params import BRIDGE, rig_config
        from test_rig_bridge.rig import butterworth_coefficients

        self.rng = random.Random(seed)
        self.key = self.rng.randbytes(32)
        self.nonces: list[bytes] = []
        monkeypatch.setattr(rl.session, "new_nonce", lambda: self.nonces.pop(0))
        cfg = rig_config(BRIDGE.resolve({"hold_ticks": 50, "ramp_speed_mps": 0.05}), 20)
        r = cfg.rig
        b, a = butterworth_coefficients(r.filter_cutoff_hz, r.dt)
        self.timeout_ms = 30.0 if realtime else 200.0
        self.ops = [f"K {self.key.hex()}"]
        params = {
            "delay": r.delay_ticks, "stiffness": r.stiffness_n_per_m,
            "static_force": r.static_force_n, "travel": r.travel_limit_m,
            "force_limit": r.force_limit_n, "hold": r.hold_ticks, "ramp": r.ramp_speed_mps,
            "watchdog": r.watchdog_ticks, "a_l0": cfg.thermo.geometry.a_l0,
            **{f"b{i}": float(x) for i, x in enumerate(b)},
            **{f"a{i}": float(x) for i, x in enumerate(a)},
        }  # fmt: skip
        self.ops += [f"P {k} {float(v).hex()}" for k, v in params.items()]
        self.ops.append(f"I {int(realtime)} {round(self.timeout_ms * _MS)}")
        self.expected: list[str] = []
        self.emu = RigEmulator(self.key, cfg, realtime, self.timeout_ms, self._log)
        self.peers: dict[int, tuple[str, int]] = {}
        self.now = 10**12
        self.n_datagrams = 0

    def _log(self, e: dict[str, object]) -> None:
        emu = getattr(self, "emu", None)
        status = e.get("status") or (emu.rig.status.name if emu else "RUNNING")
        tick = emu.tick if emu else -1
        self.expected.append(f"E {e['event']} {status} {tick}")

    def _addr(self, peer: int) -> tuple[str, int]:
        return self.peers.setdefault(peer, (f"10.0.0.{peer}", 40000 + peer))

    def _replies(self, replies: list[tuple[bytes, tuple[str, int]]]) -> list[bytes]:
        ids = {v: k for k, v in self.peers.items()}
        for data, addr in replies:
            self.expected.append(f"R {ids[addr]} {data.hex()}")
        return [d for d, _ in replies]

    def datagram(self, peer: int, data: bytes) -> list[bytes]:
        """``data`` from ``peer`` now. A HELLO gets a fresh rig nonce in the queue of both;
        one the emulator did not draw (a refused HELLO) is taken out again, so that the two
        queues stay the same."""
        nonce = self.rng.randbytes(16)
        self.nonces.append(nonce)
        replies = self.emu.on_datagram(data, self._addr(peer), self.now)
        if self.nonces and self.nonces[-1] == nonce:
            self.nonces.pop()
        else:
            self.ops.append(f"N {nonce.hex()}")
        self.ops.append(f"D {peer} {self.now} {data.hex()}")
        self.n_datagrams += 1
        return self._replies(replies)

    def clock(self) -> list[bytes]:
        self.ops.append(f"T {self.now}")
        return self._replies(self.emu.on_clock(self.now))

    def state(self) -> None:
        e = self.emu
        self.ops.append("S")
        self.expected.append(
            f"S {e.rig.status.name} {e.rig.fault.name} {int(e.interlock)} {e.hello_refused} "
            f"{e.overruns} {e.tick} {int(e.self_stepping)} {int(e.session is not None)}"
        )


def _session(s: RigScript, peer: int = 1) -> tuple[rl.Sender, rl.Receiver] | None:
    """A client's handshake from ``peer``; its Sender and Receiver once a WELCOME came."""
    rx = rl.Receiver(s.key, rl.Role.CLIENT)
    nonce = s.rng.randbytes(16)
    rx.expect_welcome(nonce)
    for data in s.datagram(peer, rl.encode(s.key, 0, 1, s.now, rl.Hello(nonce))):
        rx.accept(data)
    if rx.session_id is None:
        return None
    return rl.Sender(s.key, rx.session_id), rx


def _flags(rng: random.Random, stopped: bool) -> rl.CommandFlag:
    f = rl.CommandFlag.ENABLE
    roll = rng.random()
    if roll < 0.004:
        f |= rl.CommandFlag.ESTOP
    elif roll < 0.006:
        f |= rl.CommandFlag.ACTUATOR_FAULT
    if stopped and rng.random() < 0.3:
        f |= rl.CommandFlag.REARM
    return f


def _rig_run(s: RigScript, realtime: bool) -> None:  # noqa: C901 - one client's life
    rng = s.rng
    link = _session(s)
    if link is None:  # refused (a session is live): let it time out
        for _ in range(round(s.timeout_ms) + 2):
            s.now += _MS
            s.clock()
        return
    tx, _rx = link
    tick = 0
    for _ in range(rng.randrange(200, 1500)):
        s.now += _MS if realtime else rng.randrange(50_000, 2 * _MS)
        z = 0.01 * ((tick % 97) / 97.0 - 0.5)
        roll = rng.random()
        if roll < 0.002:
            z = float("nan")
        elif roll < 0.004:
            z = rng.choice([0.5, -0.5])  # beyond the travel limit
        df = 1e5 if rng.random() < 0.002 else 100.0 * ((tick % 13) - 6)
        stopped = s.emu.rig.status is RigStatus.STOPPED
        cmd = rl.Command(tick, z, 0.0, df, 0.0022, rng.choice([0] * 20 + [25]),
                         _flags(rng, stopped))  # fmt: skip
        roll = rng.random()
        if roll < 0.02:  # a retransmission: the same tick, a new seq
            s.datagram(1, tx.pack(cmd, s.now))
            s.datagram(1, tx.pack(cmd, s.now))
        elif roll < 0.03 and tick > 3:  # an older tick
            s.datagram(1, tx.pack(rl.Command(tick - 3, *list(vars(cmd).values())[1:]), s.now))
        elif roll < 0.04:  # the client's own frame from another address
            s.datagram(2, tx.pack(cmd, s.now))
        elif roll < 0.05:  # a stranger's HELLO (one of several addresses), or a replayed one
            s.datagram(
                rng.randrange(2, 12), rl.encode(s.key, 0, 1, s.now, rl.Hello(rng.randbytes(16)))
            )
        elif roll < 0.055:  # silence long enough for the command timeout
            for _ in range(round(s.timeout_ms) + rng.randrange(1, 20)):
                s.now += _MS
                s.clock()
            if rng.random() < 0.5:
                link = _session(s)
                if link is None:
                    return
                tx, _rx = link
            continue
        elif roll < 0.057:
            s.datagram(1, tx.pack(rl.Bye(), s.now))
            for _ in range(rng.randrange(0, 400)):
                s.now += _MS
                s.clock()
            link = _session(s, peer=rng.choice([1, 1, 1, 3]))
            if link is None:
                return
            tx, _rx = link
            continue
        else:
            s.datagram(1, tx.pack(cmd, s.now))
        tick += 1
        s.clock()
        if rng.random() < 0.01:
            s.state()
    s.state()


@pytest.mark.parametrize("realtime", [False, True], ids=["lockstep", "realtime"])
def test_the_c_rig_controller_answers_as_the_python_emulator(
    monkeypatch: pytest.MonkeyPatch, realtime: bool
) -> None:
    """rl_rig over the example's linear rig and RigEmulator over the virtual rig, fed the same
    datagrams at the same times with the same rig nonces: the same replies byte for byte, the
    same log events, the same state. The script has handshakes, retransmissions, old ticks,
    frames from a wrong address, strangers' HELLOs, command timeouts, BYEs and new sessions,
    e-stops, actuator faults, NaN and out-of-range set-points, forces past the limit, REARMs."""
    s = RigScript(seed=7 + realtime, realtime=realtime, monkeypatch=monkeypatch)
    while s.n_datagrams < 10_000:
        _rig_run(s, realtime)
    kinds = {line.split()[1] for line in s.expected if line.startswith("E ")}
    assert {"offer", "session", "status", "bye", "command_timeout", "rearmed"} <= kinds, kinds
    for build, backend in ((BUILD, "openssl"), (ASAN, "openssl")):
        res = subprocess.run(
            [str(_binary(build, f"rl_rig_replay_{backend}"))],
            input="\n".join(s.ops) + "\n", capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr[-3000:]
        got = res.stdout.splitlines()
        bad = [
            f"line {i}: python {w!r}, C {g!r}"
            for i, (w, g) in enumerate(zip(s.expected, got, strict=False))
            if w != g
        ]
        assert len(got) == len(s.expected) and not bad, (
            f"{build.name}: {len(bad)} disagreements of {len(s.expected)} lines "
            f"({len(got)} from C): " + "; ".join(bad[:4])
        )
