"""The rig link's datagrams (pure): the header, the bodies, ``encode`` and ``decode`` with
the stateless checks (LENGTH, MAGIC, VERSION, KIND, HMAC, FIELD), and the checks every layer
shares (:func:`check_key`, :func:`check_uint`, :func:`check_nonce`, :func:`mac`)."""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Collection
from dataclasses import dataclass
from enum import Enum, IntEnum, IntFlag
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


def check_uint(name: str, value: int, bits: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < (1 << bits):
        raise ValueError(f"{name} must be an integer in [0, 2**{bits}), got {value!r}")


def check_nonce(name: str, value: bytes) -> None:
    if not isinstance(value, bytes) or len(value) != NONCE_SIZE:
        raise ValueError(f"{name} must be {NONCE_SIZE} bytes")


def check_key(key: bytes) -> None:
    if not isinstance(key, bytes) or len(key) != KEY_SIZE:
        raise ValueError(f"the rig link key must be {KEY_SIZE} bytes")


# --- bodies ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Hello:
    """Client -> rig: start a handshake with a fresh nonce (header session_id is 0)."""

    KIND: ClassVar[Kind] = Kind.HELLO
    client_nonce: bytes

    def __post_init__(self) -> None:
        check_nonce("client_nonce", self.client_nonce)


@dataclass(frozen=True)
class Welcome:
    """Rig -> client: echo of the client's nonce and the rig's nonce; opens the session."""

    KIND: ClassVar[Kind] = Kind.WELCOME
    client_nonce: bytes
    rig_nonce: bytes

    def __post_init__(self) -> None:
        check_nonce("client_nonce", self.client_nonce)
        check_nonce("rig_nonce", self.rig_nonce)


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
        check_uint("tick", self.tick, 64)
        check_uint("command_age_ticks", self.command_age_ticks, 32)
        check_uint("flags", int(self.flags), 32)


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
        check_uint("tick", self.tick, 64)
        check_uint("echo_seq", self.echo_seq, 64)
        check_uint("echo_t_send_ns", self.echo_t_send_ns, 64)
        if not isinstance(self.status, RigStatus):
            raise ValueError(f"status must be a RigStatus, got {self.status!r}")
        if not isinstance(self.fault, RigFault):
            raise ValueError(f"fault must be a RigFault, got {self.fault!r}")
        check_uint("interlock", int(self.interlock), 16)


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
STATUS_VALUES = frozenset(int(s) for s in RigStatus)
FAULT_VALUES = frozenset(int(f) for f in RigFault)

#: The per-sample datagrams in one struct each, header and body (the real-time fast paths:
#: :meth:`Sender.pack_command`, :meth:`Receiver.accept_feedback`; the same bytes as
#: :func:`encode` / :func:`decode`, tests/test_rig_link.py)
COMMAND_FRAME = struct.Struct("<4sBBHQQQ" + _BODY[Kind.COMMAND].format[1:])
FEEDBACK_FRAME = struct.Struct("<4sBBHQQQ" + _BODY[Kind.FEEDBACK].format[1:])
FEEDBACK_PREFIX = MAGIC + bytes((VERSION, int(Kind.FEEDBACK)))
FEEDBACK_SIZE = FRAME_SIZES[Kind.FEEDBACK]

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
        if status not in STATUS_VALUES:
            raise RejectedDatagram(Reject.FIELD, f"undefined status {status}")
        if fault not in FAULT_VALUES:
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


def mac(key: bytes, data: bytes) -> bytes:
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
    check_key(key)
    check_uint("session_id", session_id, 64)
    check_uint("seq", seq, 64)
    check_uint("t_sender_ns", t_sender_ns, 64)
    if seq == 0:
        raise ValueError("seq starts at 1")
    if (session_id == 0) != isinstance(body, Hello):
        raise ValueError("session_id must be 0 in HELLO and only in HELLO")
    head = HEADER.pack(MAGIC, VERSION, int(body.KIND), 0, session_id, seq, t_sender_ns)
    msg = head + _pack_body(body)
    return msg + mac(key, msg)


def decode(key: bytes, data: bytes, kinds: Collection[Kind] | None = None) -> Datagram:
    """Check and decode one datagram; the stateless checks, in order.

    LENGTH, MAGIC, VERSION, KIND (unknown, or not in ``kinds`` when given), HMAC, FIELD. The
    session checks (SESSION, SEQUENCE) need state: ``Receiver``.

    Raises
    ------
    RejectedDatagram
        With ``reason`` the first check that failed.
    """
    check_key(key)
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
    if not hmac.compare_digest(mac(key, data[:-MAC_SIZE]), data[-MAC_SIZE:]):
        raise RejectedDatagram(Reject.HMAC, f"{kind.name}: bad HMAC")
    body = _unpack_body(kind, data[HEADER_SIZE:-MAC_SIZE])
    return Datagram(kind, flags, session_id, seq, t_sender_ns, body)
