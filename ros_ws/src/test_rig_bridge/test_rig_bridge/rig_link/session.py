"""The rig link's sessions (pure): the handshake's nonces and session id, the ``Receiver``
(the session checks SESSION and SEQUENCE, the WELCOME check, a counter per reject reason) and
the ``Sender`` (the datagrams of one session numbered 1, 2, ...)."""

from __future__ import annotations

import hmac
import secrets
import struct

from .frames import (
    COMMAND_FRAME,
    FAULT_VALUES,
    FEEDBACK_FRAME,
    FEEDBACK_PREFIX,
    FEEDBACK_SIZE,
    MAC_SIZE,
    MAGIC,
    NONCE_SIZE,
    RECEIVED_KINDS,
    STATUS_VALUES,
    VERSION,
    Body,
    Datagram,
    FeedbackTuple,
    Hello,
    Kind,
    Reject,
    RejectedDatagram,
    Role,
    Welcome,
    check_key,
    check_nonce,
    check_uint,
    decode,
    encode,
    mac,
)


def new_nonce() -> bytes:
    """A fresh random 16-byte handshake nonce (``secrets``)."""
    return secrets.token_bytes(NONCE_SIZE)


def session_id_of(key: bytes, client_nonce: bytes, rig_nonce: bytes) -> int:
    """First 8 bytes (little endian u64) of HMAC-SHA256(key, b"session" + client + rig nonce)."""
    check_key(key)
    check_nonce("client_nonce", client_nonce)
    check_nonce("rig_nonce", rig_nonce)
    return int.from_bytes(mac(key, b"session" + client_nonce + rig_nonce)[:8], "little")


def new_session(key: bytes, client_nonce: bytes) -> tuple[Welcome, int]:
    """Rig side of the handshake: a fresh rig nonce, the WELCOME body and the session id.

    A rig nonce whose session id would be 0 (the HELLO's id) is drawn again.
    """
    while True:
        rig_nonce = new_nonce()
        sid = session_id_of(key, client_nonce, rig_nonce)
        if sid != 0:
            return Welcome(client_nonce, rig_nonce), sid


def _session_id(value: int | None) -> int | None:
    """A session id to set: None (no session) or a 64-bit id other than 0 (HELLO's)."""
    if value is not None:
        check_uint("session_id", value, 64)
        if value == 0:
            raise ValueError("session id 0 is reserved for HELLO")
    return value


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
        check_key(key)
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
        self._session_id = _session_id(value)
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
        check_uint("session_id", session_id, 64)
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
        check_nonce("client_nonce", client_nonce)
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
            len(data) == FEEDBACK_SIZE
            and data[:6] == FEEDBACK_PREFIX
            and self._session_id is not None
            and hmac.compare_digest(mac(self._key, data[:-MAC_SIZE]), data[-MAC_SIZE:])
        ):
            f = FEEDBACK_FRAME.unpack_from(data)
            # f: magic, version, kind, flags, session, seq, t_sender, then the body's fields
            if (
                f[4] == self._session_id
                and f[5] > self._last_seq
                and f[13] in STATUS_VALUES
                and f[14] in FAULT_VALUES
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
        check_key(key)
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
        self._session_id = _session_id(value)
        self._next_seq = 1

    @property
    def next_seq(self) -> int:
        """The seq the next datagram gets."""
        return self._next_seq

    def resume(self, session_id: int, next_seq: int) -> None:
        """Continue ``session_id`` at ``next_seq`` (the rig: a session it offered in a WELCOME,
        seq 1, is opened by the client's first COMMAND, and its FEEDBACK goes on at 2)."""
        self.session_id = session_id
        check_uint("next_seq", next_seq, 64)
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
            msg = COMMAND_FRAME.pack(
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
        return msg + mac(self._key, msg)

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
