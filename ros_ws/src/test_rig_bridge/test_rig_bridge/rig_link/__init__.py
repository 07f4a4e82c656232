"""Rig link: the datagram protocol between the bridge (client) and a rig controller (server).

The rig controller is a real servo-hydraulic machine's real-time target or our emulator. Every
datagram has a fixed size per kind, is little endian and ends in an HMAC-SHA256 over all bytes
before it, keyed with a 32-byte pre-shared key. The specification for implementers of the rig
side (byte tables, handshake, checks, timing, key file) is ``docs/rig_link.md``.

Layers, all pure (no sockets, no clocks), each a module of this package; their public names are
given here:

- :mod:`.frames`: ``encode`` / ``decode``, one datagram to / from bytes. ``decode`` runs the
  stateless checks (LENGTH, MAGIC, VERSION, KIND, HMAC, FIELD) and raises ``RejectedDatagram``.
- :mod:`.session`: ``Receiver`` adds the session checks (SESSION, SEQUENCE), the handshake's
  WELCOME check and a counter per reject reason; a rejected datagram is counted and never
  returned. ``Sender`` numbers the datagrams of one session (seq 1, 2, ...).
- :mod:`.keyfile`: ``load_key`` / ``write_key``, the key file (64 hex characters, mode 0600).
"""

from __future__ import annotations

from .frames import (
    FRAME_SIZES,
    HEADER,
    HEADER_SIZE,
    KEY_SIZE,
    MAC_SIZE,
    MAGIC,
    MAX_FRAME_SIZE,
    NONCE_SIZE,
    RECEIVED_KINDS,
    VERSION,
    Body,
    Bye,
    Command,
    CommandFlag,
    Datagram,
    Feedback,
    FeedbackTuple,
    Hello,
    Interlock,
    Kind,
    Reject,
    RejectedDatagram,
    Role,
    Welcome,
    decode,
    encode,
    feedback_tuple,
)
from .keyfile import (
    KeyFileError,
    load_key,
    write_key,
)
from .session import (
    Receiver,
    Sender,
    new_nonce,
    new_session,
    session_id_of,
)

__all__ = [
    "FRAME_SIZES",
    "HEADER",
    "HEADER_SIZE",
    "KEY_SIZE",
    "MAC_SIZE",
    "MAGIC",
    "MAX_FRAME_SIZE",
    "NONCE_SIZE",
    "RECEIVED_KINDS",
    "VERSION",
    "Body",
    "Bye",
    "Command",
    "CommandFlag",
    "Datagram",
    "Feedback",
    "FeedbackTuple",
    "Hello",
    "Interlock",
    "KeyFileError",
    "Kind",
    "Receiver",
    "Reject",
    "RejectedDatagram",
    "Role",
    "Sender",
    "Welcome",
    "decode",
    "encode",
    "feedback_tuple",
    "load_key",
    "new_nonce",
    "new_session",
    "session_id_of",
    "write_key",
]
