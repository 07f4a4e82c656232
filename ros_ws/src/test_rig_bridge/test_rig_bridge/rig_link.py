"""Rig link: the datagram protocol between the bridge (client) and a rig controller (server).

The rig controller is a real servo-hydraulic machine's real-time target or our emulator. Every
datagram has a fixed size per kind, is little endian and ends in an HMAC-SHA256 over all bytes
before it, keyed with a 32-byte pre-shared key. The specification for implementers of the rig
side (byte tables, handshake, checks, timing, key file) is ``docs/rig_link.md``.

Layers, all pure (no sockets, no clocks):

- ``encode`` / ``decode``: one datagram to / from bytes. ``decode`` runs the stateless checks
  (LENGTH, MAGIC, VERSION, KIND, HMAC, FIELD) and raises ``RejectedDatagram``.
- ``Receiver``: adds the session checks (SESSION, SEQUENCE), the handshake's WELCOME check and a
  counter per reject reason; a rejected datagram is counted and never returned.
- ``Sender``: numbers the datagrams of one session (seq 1, 2, ...).
- ``load_key`` / ``write_key``: the key file (64 hex characters, mode 0600).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import string
import struct
from collections.abc import Collection
from dataclasses import dataclass
from enum import Enum, IntEnum, IntFlag
from pathlib import Path
from typing import ClassVar, TypeAlias

from test_rig_bridge.rig import RigFault, RigStatus

MAGIC = b"ASRL"
VERSION = 1
KEY_SIZE = 32  # bytes of the pre-shared key
NONCE_SIZE = 16  # bytes of a handshake nonce
MAC_SIZE = 32  # bytes of the HMAC-SHA256 trailer

#: magic, version, kind, flags, session_id, seq, t_sender_ns
HEADER = struct.Struct("<4sBBHQQQ")
HEADER_SIZE = HEADER.size  # 32


class Kind(IntEnum):
    """Datagram kind (header byte 5)."""

    HELLO = 1  # client -> rig: start a handshake
    WELCOME = 2  # rig -> client: answer to HELLO, opens the session
    COMMAND = 3  # client -> rig: set-points of one sample
    FEEDBACK = 4  # rig -> client: measurements of one sample
    BYE = 5  # client -> rig: end of session, the rig goes to its safe state


class Role(Enum):
    """Which end of the link a ``Receiver`` sits on; decides the kinds it accepts."""

    CLIENT = "client"  # the bridge: receives WELCOME, FEEDBACK
    RIG = "rig"  # the rig controller: receives HELLO, COMMAND, BYE


#: The kinds each end receives; any other kind is rejected as KIND (e.g. a reflected datagram).
RECEIVED_KINDS: dict[Role, frozenset[Kind]] = {
    Role.CLIENT: frozenset({Kind.WELCOME, Kind.FEEDBACK}),
    Role.RIG: frozenset({Kind.HELLO, Kind.COMMAND, Kind.BYE}),
}


class Reject(Enum):
    """Why a received datagram was dropped, in the order the checks run."""

    LENGTH = "length"  # shorter than a header, longer than any frame, or not its kind's size
    MAGIC = "magic"  # bytes 0..3 are not b"ASRL"
    VERSION = "version"  # byte 4 is not 1
    KIND = "kind"  # unknown kind, or a kind that does not travel towards this end
    HMAC = "hmac"  # the trailer is not the HMAC-SHA256 of the bytes before it
    FIELD = "field"  # authentic, but an enumerated field has an undefined value
    SESSION = "session"  # not the current session (WELCOME: not the answer to our HELLO)
    SEQUENCE = "sequence"  # seq not greater than the last accepted one (replay, dup, reorder)


class CommandFlag(IntFlag):
    """Bits of ``Command.flags``; bits 4..31 are reserved (sent 0, ignored on receipt)."""

    NONE = 0
    ENABLE = 1 << 0  # the client wants the rig to follow the set-points
    ESTOP = 1 << 1  # emergency stop requested
    REARM = 1 << 2  # leave a latched safe state (the rig decides whether it may)
    ACTUATOR_FAULT = 1 << 3  # the (simulated) actuator reported a watchdog / invalid input


class Interlock(IntFlag):
    """Bits of ``Feedback.interlock``: the rig's own interlocks; bits 4..15 are reserved."""

    NONE = 0
    COMMAND_TIMEOUT = 1 << 0  # no accepted COMMAND within the rig's command timeout
    TRAVEL_LIMIT = 1 << 1
    FORCE_LIMIT = 1 << 2
    ESTOP_LATCHED = 1 << 3


_COMMAND_FLAG_MASK = 0xF
_INTERLOCK_MASK = 0xF


class RejectedDatagram(ValueError):  # noqa: N818 - the name says what was rejected
    """A received datagram failed a check; ``reason`` says which."""

    def __init__(self, reason: Reject, detail: str) -> None:
        super().__init__(f"{reason.name}: {detail}")
        self.reason = reason


class KeyFileError(PermissionError):
    """The key file is missing, malformed, too widely accessible, or (writing) already exists."""


def _check_uint(name: str, value: int, bits: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < (1 << bits):
        raise ValueError(f"{name} must be an integer in [0, 2**{bits}), got {value!r}")


def _check_nonce(name: str, value: bytes) -> None:
    if not isinstance(value, bytes) or len(value) != NONCE_SIZE:
        raise ValueError(f"{name} must be {NONCE_SIZE} bytes")


def _check_key(key: bytes) -> None:
    if not isinstance(key, bytes) or len(key) != KEY_SIZE:
        raise ValueError(f"the rig link key must be {KEY_SIZE} bytes")


# --- bodies ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Hello:
    """Client -> rig: start a handshake with a fresh nonce (header session_id is 0)."""

    KIND: ClassVar[Kind] = Kind.HELLO
    client_nonce: bytes

    def __post_init__(self) -> None:
        _check_nonce("client_nonce", self.client_nonce)


@dataclass(frozen=True)
class Welcome:
    """Rig -> client: echo of the client's nonce and the rig's nonce; opens the session."""

    KIND: ClassVar[Kind] = Kind.WELCOME
    client_nonce: bytes
    rig_nonce: bytes

    def __post_init__(self) -> None:
        _check_nonce("client_nonce", self.client_nonce)
        _check_nonce("rig_nonce", self.rig_nonce)


@dataclass(frozen=True)
class Command:
    """Client -> rig: the set-points for one sample.

    ``delta_f_act_n`` and ``a_l_m2`` are the simulated actuator's force and load-carrying area;
    an emulated rig uses them, a rig whose actuator is real hardware ignores them.
    """

    KIND: ClassVar[Kind] = Kind.COMMAND
    tick: int  # sample index of the set-point
    z_set_m: float  # compression set-point [m]
    dz_set_mps: float  # its rate [m/s]
    delta_f_act_n: float  # actuating force [N]
    a_l_m2: float  # load-carrying area [m^2]
    command_age_ticks: int  # how stale the client's set-point is [samples], 0 when fresh
    flags: CommandFlag

    def __post_init__(self) -> None:
        _check_uint("tick", self.tick, 64)
        _check_uint("command_age_ticks", self.command_age_ticks, 32)
        _check_uint("flags", int(self.flags), 32)


@dataclass(frozen=True)
class Feedback:
    """Rig -> client: the measurements of one sample and the command they answer."""

    KIND: ClassVar[Kind] = Kind.FEEDBACK
    tick: int  # the sample this answers: the tick of the COMMAND echoed by echo_seq
    echo_seq: int  # seq of the newest COMMAND the rig accepted
    echo_t_send_ns: int  # that COMMAND's t_sender_ns (the client's clock): round-trip time
    z_meas_m: float  # measured compression [m]
    f_meas_n: float  # measured axial force [N]
    f_static_n: float  # static force [N]
    status: RigStatus
    fault: RigFault
    interlock: Interlock

    def __post_init__(self) -> None:
        _check_uint("tick", self.tick, 64)
        _check_uint("echo_seq", self.echo_seq, 64)
        _check_uint("echo_t_send_ns", self.echo_t_send_ns, 64)
        if not isinstance(self.status, RigStatus):
            raise ValueError(f"status must be a RigStatus, got {self.status!r}")
        if not isinstance(self.fault, RigFault):
            raise ValueError(f"fault must be a RigFault, got {self.fault!r}")
        _check_uint("interlock", int(self.interlock), 16)


@dataclass(frozen=True)
class Bye:
    """Client -> rig: end of session (empty body); the rig goes to its safe state."""

    KIND: ClassVar[Kind] = Kind.BYE


Body: TypeAlias = Hello | Welcome | Command | Feedback | Bye

_BODY: dict[Kind, struct.Struct] = {
    Kind.HELLO: struct.Struct("<16s"),
    Kind.WELCOME: struct.Struct("<16s16s"),
    # tick, z_set_m, dz_set_mps, delta_f_act_n, a_l_m2, command_age_ticks, flags
    Kind.COMMAND: struct.Struct("<QddddII"),
    # tick, echo_seq, echo_t_send_ns, z_meas_m, f_meas_n, f_static_n, status, fault, interlock,
    # reserved u32 (0): keeps the body, and so the frame, a multiple of 8 bytes
    Kind.FEEDBACK: struct.Struct("<QQQdddBBHI"),
    Kind.BYE: struct.Struct("<"),
}

#: Size of a whole datagram (header + body + HMAC) per kind [bytes].
FRAME_SIZES: dict[Kind, int] = {k: HEADER_SIZE + s.size + MAC_SIZE for k, s in _BODY.items()}
MAX_FRAME_SIZE = max(FRAME_SIZES.values())
_FRAME_SIZE_OF_BYTE: dict[int, int] = {int(k): n for k, n in FRAME_SIZES.items()}
_STATUS_VALUES = frozenset(int(s) for s in RigStatus)
_FAULT_VALUES = frozenset(int(f) for f in RigFault)

#: The per-sample datagrams in one struct each, header and body (the real-time fast paths:
#: :meth:`Sender.pack_command`, :meth:`Receiver.accept_feedback`; the same bytes as
#: :func:`encode` / :func:`decode`, tests/test_rig_link.py)
_COMMAND_FRAME = struct.Struct("<4sBBHQQQ" + _BODY[Kind.COMMAND].format[1:])
_FEEDBACK_FRAME = struct.Struct("<4sBBHQQQ" + _BODY[Kind.FEEDBACK].format[1:])
_FEEDBACK_PREFIX = MAGIC + bytes((VERSION, int(Kind.FEEDBACK)))
_FEEDBACK_SIZE = FRAME_SIZES[Kind.FEEDBACK]

#: A FEEDBACK as the fast path gives it: tick, echo_seq, echo_t_send_ns, z_meas_m, f_meas_n,
#: f_static_n, status, fault, interlock (the plain values of :class:`Feedback`'s fields)
FeedbackTuple: TypeAlias = tuple[int, int, int, float, float, float, int, int, int]


def _pack_body(body: Body) -> bytes:
    s = _BODY[body.KIND]
    if isinstance(body, Hello):
        return s.pack(body.client_nonce)
    if isinstance(body, Welcome):
        return s.pack(body.client_nonce, body.rig_nonce)
    if isinstance(body, Command):
        return s.pack(
            body.tick,
            body.z_set_m,
            body.dz_set_mps,
            body.delta_f_act_n,
            body.a_l_m2,
            body.command_age_ticks,
            int(body.flags),
        )
    if isinstance(body, Feedback):
        return s.pack(
            body.tick,
            body.echo_seq,
            body.echo_t_send_ns,
            body.z_meas_m,
            body.f_meas_n,
            body.f_static_n,
            int(body.status),
            int(body.fault),
            int(body.interlock),
            0,
        )
    return b""


def _unpack_body(kind: Kind, raw: bytes) -> Body:
    s = _BODY[kind]
    if kind is Kind.HELLO:
        (cn,) = s.unpack(raw)
        return Hello(cn)
    if kind is Kind.WELCOME:
        cn, rn = s.unpack(raw)
        return Welcome(cn, rn)
    if kind is Kind.COMMAND:
        tick, z, dz, df, al, age, flags = s.unpack(raw)
        return Command(tick, z, dz, df, al, age, CommandFlag(flags & _COMMAND_FLAG_MASK))
    if kind is Kind.FEEDBACK:
        tick, eseq, et, z, f, fs, status, fault, interlock, _reserved = s.unpack(raw)
        if status not in _STATUS_VALUES:
            raise RejectedDatagram(Reject.FIELD, f"undefined status {status}")
        if fault not in _FAULT_VALUES:
            raise RejectedDatagram(Reject.FIELD, f"undefined fault {fault}")
        return Feedback(
            tick,
            eseq,
            et,
            z,
            f,
            fs,
            RigStatus(status),
            RigFault(fault),
            Interlock(interlock & _INTERLOCK_MASK),
        )
    return Bye()


def feedback_tuple(fb: Feedback) -> FeedbackTuple:
    """``fb``'s fields as the fast path gives them (:meth:`Receiver.accept_feedback`)."""
    return (
        fb.tick,
        fb.echo_seq,
        fb.echo_t_send_ns,
        fb.z_meas_m,
        fb.f_meas_n,
        fb.f_static_n,
        int(fb.status),
        int(fb.fault),
        int(fb.interlock),
    )


# --- datagrams ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Datagram:
    """A decoded, authentic datagram: the header fields and the body."""

    kind: Kind
    flags: int  # header flags (reserved, 0)
    session_id: int
    seq: int
    t_sender_ns: int  # the sender's monotonic clock [ns]
    body: Body


def _mac(key: bytes, data: bytes) -> bytes:
    return hmac.digest(key, data, hashlib.sha256)


def encode(key: bytes, session_id: int, seq: int, t_sender_ns: int, body: Body) -> bytes:
    """One datagram as bytes: header, body, HMAC-SHA256.

    Parameters
    ----------
    key
        The 32-byte pre-shared key.
    session_id
        0 for HELLO (and only for HELLO), else the session's id.
    seq
        The sender's sequence number in this session, >= 1.
    t_sender_ns
        The sender's monotonic clock [ns].
    body
        ``Hello``, ``Welcome``, ``Command``, ``Feedback`` or ``Bye``.

    Raises
    ------
    ValueError
        A field out of range, a wrong-sized key, or a session id that breaks the HELLO rule.
    """
    _check_key(key)
    _check_uint("session_id", session_id, 64)
    _check_uint("seq", seq, 64)
    _check_uint("t_sender_ns", t_sender_ns, 64)
    if seq == 0:
        raise ValueError("seq starts at 1")
    if (session_id == 0) != isinstance(body, Hello):
        raise ValueError("session_id must be 0 in HELLO and only in HELLO")
    head = HEADER.pack(MAGIC, VERSION, int(body.KIND), 0, session_id, seq, t_sender_ns)
    msg = head + _pack_body(body)
    return msg + _mac(key, msg)


def decode(key: bytes, data: bytes, kinds: Collection[Kind] | None = None) -> Datagram:
    """Check and decode one datagram; the stateless checks, in order.

    LENGTH, MAGIC, VERSION, KIND (unknown, or not in ``kinds`` when given), HMAC, FIELD. The
    session checks (SESSION, SEQUENCE) need state: ``Receiver``.

    Raises
    ------
    RejectedDatagram
        With ``reason`` the first check that failed.
    """
    _check_key(key)
    n = len(data)
    if n < HEADER_SIZE or n > MAX_FRAME_SIZE:
        raise RejectedDatagram(Reject.LENGTH, f"{n} bytes")
    expected = _FRAME_SIZE_OF_BYTE.get(data[5])
    if expected is not None and n != expected:
        raise RejectedDatagram(Reject.LENGTH, f"{n} bytes, kind {data[5]} is {expected}")
    magic, version, kind_raw, flags, session_id, seq, t_sender_ns = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise RejectedDatagram(Reject.MAGIC, f"magic {magic!r}")
    if version != VERSION:
        raise RejectedDatagram(Reject.VERSION, f"version {version}")
    if expected is None:
        raise RejectedDatagram(Reject.KIND, f"unknown kind {kind_raw}")
    kind = Kind(kind_raw)
    if kinds is not None and kind not in kinds:
        raise RejectedDatagram(Reject.KIND, f"{kind.name} does not travel in this direction")
    if not hmac.compare_digest(_mac(key, data[:-MAC_SIZE]), data[-MAC_SIZE:]):
        raise RejectedDatagram(Reject.HMAC, f"{kind.name}: bad HMAC")
    body = _unpack_body(kind, data[HEADER_SIZE:-MAC_SIZE])
    return Datagram(kind, flags, session_id, seq, t_sender_ns, body)


def new_nonce() -> bytes:
    """A fresh random 16-byte handshake nonce (``secrets``)."""
    return secrets.token_bytes(NONCE_SIZE)


def session_id_of(key: bytes, client_nonce: bytes, rig_nonce: bytes) -> int:
    """First 8 bytes (little endian u64) of HMAC-SHA256(key, b"session" + client + rig nonce)."""
    _check_key(key)
    _check_nonce("client_nonce", client_nonce)
    _check_nonce("rig_nonce", rig_nonce)
    return int.from_bytes(_mac(key, b"session" + client_nonce + rig_nonce)[:8], "little")


def new_session(key: bytes, client_nonce: bytes) -> tuple[Welcome, int]:
    """Rig side of the handshake: a fresh rig nonce, the WELCOME body and the session id.

    A rig nonce whose session id would be 0 (the HELLO's id) is drawn again.
    """
    while True:
        rig_nonce = new_nonce()
        sid = session_id_of(key, client_nonce, rig_nonce)
        if sid != 0:
            return Welcome(client_nonce, rig_nonce), sid


class Receiver:
    """The checks of one end of the link, with a counter per reject reason.

    Parameters
    ----------
    key
        The 32-byte pre-shared key.
    role
        ``Role.CLIENT`` (accepts WELCOME, FEEDBACK) or ``Role.RIG`` (HELLO, COMMAND, BYE).
    session_id
        The current session, or None (then only HELLO, and a WELCOME answering
        ``expect_welcome``, can be accepted).

    Notes
    -----
    After the stateless checks of ``decode``:

    - HELLO: exempt from the session and sequence checks; its session_id must be 0. Accepting
      one changes nothing: the rig decides whether to open a session (``new_session``, then set
      ``session_id``).
    - WELCOME: accepted only as the answer to the HELLO announced with ``expect_welcome``: it
      must echo that nonce and carry ``session_id_of(key, nonce, rig_nonce)``; it then opens
      the session, its seq becomes the last accepted one.
    - otherwise: session_id must be the current session, seq greater than the last accepted.
      An accepted BYE ends the session.
    - rig: a COMMAND of a session the rig offered in a WELCOME (``offer``) and that passes
      every check opens that session (it becomes the current one, its seq the last accepted,
      the other offers are withdrawn). An offer is not a session: a HELLO replayed by a
      stranger gets an offer that nobody can use, and it locks nobody out (protocol 1.1).
    """

    #: Offers kept at once (the oldest is withdrawn by a newer one). The rig keeps one offer
    #: per source address (a new HELLO from an address replaces its offer), so only HELLOs
    #: from more than this many addresses can push out the client's offer.
    MAX_OFFERS = 8

    def __init__(self, key: bytes, role: Role, session_id: int | None = None) -> None:
        _check_key(key)
        self._key = key
        self.role = role
        self._kinds = RECEIVED_KINDS[role]
        self.counts: dict[Reject, int] = dict.fromkeys(Reject, 0)
        self.accepted = 0
        self.last_reject: RejectedDatagram | None = None
        self._session_id: int | None = None
        self._last_seq = 0
        self._pending_nonce: bytes | None = None
        self._offers: dict[int, None] = {}
        self.session_id = session_id

    @property
    def session_id(self) -> int | None:
        """The current session (None: none). Setting it starts that session afresh."""
        return self._session_id

    @session_id.setter
    def session_id(self, value: int | None) -> None:
        if value is not None:
            _check_uint("session_id", value, 64)
            if value == 0:
                raise ValueError("session id 0 is reserved for HELLO")
        self._session_id = value
        self._last_seq = 0
        self._pending_nonce = None

    @property
    def last_seq(self) -> int:
        """The last accepted seq in the current session (0: none yet)."""
        return self._last_seq

    def reset(self) -> None:
        """End the session (and any pending handshake or offer); the counters are kept."""
        self.session_id = None
        self._offers.clear()

    @property
    def offers(self) -> tuple[int, ...]:
        """Rig: the sessions offered in a WELCOME and not yet opened, oldest first."""
        return tuple(self._offers)

    def offer(self, session_id: int) -> int | None:
        """Rig: a WELCOME offered ``session_id``; its first valid COMMAND will open it. Returns
        the offer withdrawn to make room (at most :data:`MAX_OFFERS` are kept), or None."""
        if self.role is not Role.RIG:
            raise ValueError("only the rig offers sessions")
        _check_uint("session_id", session_id, 64)
        if session_id == 0:
            raise ValueError("session id 0 is reserved for HELLO")
        self._offers.pop(session_id, None)
        self._offers[session_id] = None
        if len(self._offers) > self.MAX_OFFERS:
            oldest = next(iter(self._offers))
            del self._offers[oldest]
            return oldest
        return None

    def withdraw(self, session_id: int) -> None:
        """Rig: an offer expired unused."""
        self._offers.pop(session_id, None)

    def expect_welcome(self, client_nonce: bytes) -> None:
        """Client: a HELLO with ``client_nonce`` was sent; ends the current session."""
        if self.role is not Role.CLIENT:
            raise ValueError("only the client expects a WELCOME")
        _check_nonce("client_nonce", client_nonce)
        self.session_id = None
        self._pending_nonce = client_nonce

    def accept(self, data: bytes) -> Datagram | None:
        """The datagram if it passes every check, else None (and the reason is counted)."""
        try:
            d = decode(self._key, data, self._kinds)
            self._check_session(d)
        except RejectedDatagram as e:
            self.counts[e.reason] += 1
            self.last_reject = e
            return None
        self.accepted += 1
        return d

    def accept_feedback(self, data: bytes) -> FeedbackTuple | Datagram | None:
        """:meth:`accept` for the client's per-sample datagram, without the objects.

        A FEEDBACK of the current session that passes every check comes back as a
        :data:`FeedbackTuple` (one struct unpack, one HMAC); anything else (another kind, a
        datagram that fails a check) goes through :meth:`accept`, which counts the reason
        exactly as for any datagram, and comes back as its :class:`Datagram` or None. The
        checks and their outcome are :meth:`accept`'s (tests/test_rig_link.py compares both
        on every kind of bad datagram)."""
        if (
            len(data) == _FEEDBACK_SIZE
            and data[:6] == _FEEDBACK_PREFIX
            and self._session_id is not None
            and hmac.compare_digest(_mac(self._key, data[:-MAC_SIZE]), data[-MAC_SIZE:])
        ):
            f = _FEEDBACK_FRAME.unpack_from(data)
            # f: magic, version, kind, flags, session, seq, t_sender, then the body's fields
            if (
                f[4] == self._session_id
                and f[5] > self._last_seq
                and f[13] in _STATUS_VALUES
                and f[14] in _FAULT_VALUES
            ):
                self._last_seq = f[5]
                self.accepted += 1
                return (f[7], f[8], f[9], f[10], f[11], f[12], f[13], f[14], f[15] & 0xF)
        return self.accept(data)

    def _check_session(self, d: Datagram) -> None:
        if d.kind is Kind.HELLO:
            if d.session_id != 0:
                raise RejectedDatagram(Reject.SESSION, f"HELLO with session {d.session_id}")
            return
        if isinstance(d.body, Welcome):
            self._check_welcome(d, d.body)
            return
        if d.kind is Kind.COMMAND and d.session_id in self._offers:
            if d.seq <= 0:
                raise RejectedDatagram(Reject.SEQUENCE, f"seq {d.seq} <= 0")
            # every check passed: the offered session opens, the other offers are withdrawn
            self.session_id = d.session_id
            self._offers.clear()
            self._last_seq = d.seq
            return
        if self._session_id is None:
            raise RejectedDatagram(Reject.SESSION, f"{d.kind.name} while no session is open")
        if d.session_id != self._session_id:
            raise RejectedDatagram(Reject.SESSION, f"{d.kind.name} of session {d.session_id}")
        if d.seq <= self._last_seq:
            raise RejectedDatagram(Reject.SEQUENCE, f"seq {d.seq} <= {self._last_seq}")
        self._last_seq = d.seq
        if d.kind is Kind.BYE:
            self.reset()

    def _check_welcome(self, d: Datagram, body: Welcome) -> None:
        nonce = self._pending_nonce
        if nonce is None:
            raise RejectedDatagram(Reject.SESSION, "WELCOME while no HELLO is pending")
        if not hmac.compare_digest(body.client_nonce, nonce):
            raise RejectedDatagram(Reject.SESSION, "WELCOME does not echo our nonce (replayed?)")
        sid = session_id_of(self._key, nonce, body.rig_nonce)
        if d.session_id != sid or sid == 0:
            raise RejectedDatagram(Reject.SESSION, f"WELCOME with session {d.session_id}")
        self._session_id = sid
        self._last_seq = d.seq
        self._pending_nonce = None


class Sender:
    """Numbers one end's datagrams: seq 1, 2, ... per session; HELLO goes out in session 0."""

    def __init__(self, key: bytes, session_id: int | None = None) -> None:
        _check_key(key)
        self._key = key
        self._session_id: int | None = None
        self._next_seq = 1
        self.session_id = session_id

    @property
    def session_id(self) -> int | None:
        """The current session (None: only HELLO can be sent). Setting it restarts seq at 1."""
        return self._session_id

    @session_id.setter
    def session_id(self, value: int | None) -> None:
        if value is not None:
            _check_uint("session_id", value, 64)
            if value == 0:
                raise ValueError("session id 0 is reserved for HELLO")
        self._session_id = value
        self._next_seq = 1

    @property
    def next_seq(self) -> int:
        """The seq the next datagram gets."""
        return self._next_seq

    def resume(self, session_id: int, next_seq: int) -> None:
        """Continue ``session_id`` at ``next_seq`` (the rig: a session it offered in a WELCOME,
        seq 1, is opened by the client's first COMMAND, and its FEEDBACK goes on at 2)."""
        self.session_id = session_id
        _check_uint("next_seq", next_seq, 64)
        self._next_seq = next_seq

    def pack_command(
        self,
        tick: int,
        z_set_m: float,
        dz_set_mps: float,
        delta_f_act_n: float,
        a_l_m2: float,
        command_age_ticks: int,
        flags: int,
        t_sender_ns: int,
    ) -> bytes:
        """A COMMAND as :meth:`pack` encodes ``Command(...)``, without the objects (the
        bridge's real-time path; the same bytes, tests/test_rig_link.py).

        Raises
        ------
        ValueError
            No session open, or a field out of range.
        """
        sid = self._session_id
        if sid is None:
            raise ValueError("no session open: cannot send COMMAND")
        try:
            msg = _COMMAND_FRAME.pack(
                MAGIC,
                VERSION,
                3,  # Kind.COMMAND
                0,
                sid,
                self._next_seq,
                t_sender_ns,
                tick,
                z_set_m,
                dz_set_mps,
                delta_f_act_n,
                a_l_m2,
                command_age_ticks,
                flags,
            )
        except struct.error as e:
            raise ValueError(f"COMMAND field out of range: {e}") from None
        self._next_seq += 1
        return msg + _mac(self._key, msg)

    def pack(self, body: Body, t_sender_ns: int) -> bytes:
        """Encode ``body`` with the next seq (HELLO: session 0)."""
        if isinstance(body, Hello):
            sid = 0
        elif self._session_id is None:
            raise ValueError(f"no session open: cannot send {body.KIND.name}")
        else:
            sid = self._session_id
        frame = encode(self._key, sid, self._next_seq, t_sender_ns, body)
        self._next_seq += 1
        return frame


# --- key file -------------------------------------------------------------------------------

_KEY_HEX_CHARS = 2 * KEY_SIZE
_KEY_FILE_MAX_BYTES = 4096


def load_key(path: str | os.PathLike[str]) -> bytes:
    """Read the 32-byte key from a file of 64 hex characters (whitespace around allowed).

    Raises
    ------
    KeyFileError
        The file is missing or not a regular file, is readable or writable by group or others
        (``mode & 0o077``; the message names the mode), or does not hold exactly 64 hex
        characters.
    """
    name = os.fspath(path)
    try:
        # O_NONBLOCK: a FIFO in its place must not hang us (refused below as not a regular file)
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError as e:
        raise KeyFileError(f"rig link key file {name} does not exist") from e
    except OSError as e:
        raise KeyFileError(f"cannot open rig link key file {name}: {e.strerror}") from e
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f"rig link key file {name} is not a regular file")
        mode = stat.S_IMODE(st.st_mode)
        if mode & 0o077:
            raise KeyFileError(
                f"rig link key file {name} has mode {mode:04o}: it is readable or writable by "
                f"group or others; the key must be private (chmod 600 {name})"
            )
        chunks: list[bytes] = []
        size = 0
        while size <= _KEY_FILE_MAX_BYTES:
            chunk = os.read(fd, _KEY_FILE_MAX_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    return _parse_key(name, b"".join(chunks))


def _parse_key(name: str, raw: bytes) -> bytes:
    bad = f"rig link key file {name} must hold {_KEY_HEX_CHARS} hex characters"
    if len(raw) > _KEY_FILE_MAX_BYTES:
        raise KeyFileError(f"{bad}; it has more than {_KEY_FILE_MAX_BYTES} bytes")
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError as e:
        raise KeyFileError(f"{bad}; it is not ASCII text") from e
    if len(text) != _KEY_HEX_CHARS or any(c not in string.hexdigits for c in text):
        raise KeyFileError(f"{bad} (whitespace around allowed); found {len(text)} characters")
    return bytes.fromhex(text)


def write_key(path: str | os.PathLike[str]) -> bytes:
    """Create a new key file with a random key, mode 0600, and return the key.

    The file is created exclusively (``O_CREAT | O_EXCL``, mode 0600): an existing file, or a
    symbolic link in its place, is never touched.

    Raises
    ------
    KeyFileError
        The file exists (refusing to overwrite a key), or cannot be created.
    """
    name = os.fspath(path)
    key = secrets.token_bytes(KEY_SIZE)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(name, flags, 0o600)
    except FileExistsError as e:
        raise KeyFileError(f"rig link key file {name} exists; refusing to overwrite it") from e
    except OSError as e:
        raise KeyFileError(f"cannot create rig link key file {name}: {e.strerror}") from e
    try:
        os.fchmod(fd, 0o600)  # our new file: exactly 0600 whatever the umask
        data = (key.hex() + "\n").encode("ascii")
        while data:
            data = data[os.write(fd, data) :]
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        Path(name).unlink()
        raise
    os.close(fd)
    return key
