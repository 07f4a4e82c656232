"""The recorder's copy of what it records, to the live view (:mod:`hil_tools.run.live`)."""

from __future__ import annotations

import socket

from .cdr import LOOP_TOPICS

#: What the recorder forwards to the live view, by index (the datagram's first byte): the loop
#: topics, then diagnostics and events (hil_tools.run.live decodes the same list).
LIVE_TOPICS: tuple[str, ...] = (*(t for t, _ in LOOP_TOPICS), "diagnostics", "events")


class LiveForward:
    """The recorder's copy of what it records to the live view: one UDP datagram on localhost
    per message (index byte + the serialized message), non-blocking. The live view adds no
    reader to the graph's topics, so the loop's publishers do not pay for it; a datagram the
    socket cannot take is dropped and counted, never waited for."""

    def __init__(self, port: int, every: int) -> None:
        self.on = port > 0
        self.every = every
        self.sent = 0
        self.dropped = 0
        self._addr = ("127.0.0.1", port)
        self._sock: socket.socket | None = None
        if self.on:
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sock.setblocking(False)

    def send(self, index: int, data: bytes) -> None:
        assert self._sock is not None
        try:
            self._sock.sendto(bytes((index,)) + data, self._addr)
            self.sent += 1
        except OSError:
            self.dropped += 1
