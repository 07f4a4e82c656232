"""The rig side in C (rig_link_c/) speaks the same protocol as the reference implementation.

- The page's test vectors and RFC 4231's HMAC-SHA256 vectors, for each crypto back end
  (``test_vectors_openssl``, ``test_vectors_mbedtls``).
- A differential test: the same 10^5 datagrams (valid ones, replays, duplicates, reorders,
  every corruption the fault proxy makes, frames of other kinds and other sessions, random
  bytes), with the same offers, withdrawals and resets, fed to the C receiver (``rl_replay``)
  and to :class:`test_rig_bridge.rig_link.Receiver`: the same accept or reject reason, the same
  session and last seq after every one, and the same counters at the end; again under
  AddressSanitizer and UndefinedBehaviorSanitizer (``rig_link_c/build-asan``).

scripts/setup builds rig_link_c (rig_link_c/build, rig_link_c/build-asan).
"""

from __future__ import annotations

import random
import struct
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from test_rig_bridge import rig_link as rl
from test_rig_bridge.rig import RigFault, RigStatus

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "rig_link_c" / "build"
ASAN = ROOT / "rig_link_c" / "build-asan"
N_DATAGRAMS = 100_000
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
    return frame[:-32] + rl._mac(key, frame[:-32])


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
