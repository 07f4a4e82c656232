"""A minimal WebSocket client of the Foxglove WebSocket protocol (RFC 6455 framing, the
protocol's JSON and binary messages), to test the live view without a browser."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time
from collections.abc import Callable
from typing import Any

SUBPROTOCOLS = "foxglove.sdk.v1, foxglove.websocket.v1"


class WsClient:
    def __init__(self, host: str, port: int, timeout: float = 10.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        req = (
            f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOLS}\r\n\r\n"
        )
        self.sock.sendall(req.encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise ConnectionError("closed during the handshake")
            head += chunk
        status, _, self.buf = head.partition(b"\r\n\r\n")
        if b" 101 " not in status.split(b"\r\n", 1)[0]:
            raise ConnectionError(f"handshake refused: {status!r}")
        self.channels: dict[int, dict[str, Any]] = {}
        self.server_info: dict[str, Any] = {}
        self.replies: list[dict[str, Any]] = []  # every other JSON message, in order

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self) -> tuple[int, bytes]:
        """The next frame's (opcode, payload); control frames answered or skipped."""
        while True:
            b0, b1 = self._read(2)
            op, n = b0 & 0x0F, b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack(">H", self._read(2))
            elif n == 127:
                (n,) = struct.unpack(">Q", self._read(8))
            payload = self._read(n)
            if op == 0x9:  # ping
                self._send(0xA, payload)
                continue
            if op in (0x1, 0x2, 0x8):
                return op, payload

    def _send(self, op: int, payload: bytes) -> None:
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x80 | op])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 65536:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(head + mask + masked)

    def send_json(self, obj: dict[str, Any]) -> None:
        self._send(0x1, json.dumps(obj).encode())

    def send_binary(self, payload: bytes) -> None:
        self._send(0x2, payload)

    def pump(
        self, seconds: float, want: int = 0, until: Callable[[], bool] | None = None
    ) -> list[tuple[int, int, bytes]]:
        """Read for ``seconds`` (or until ``want`` data messages, or until ``until()`` holds):
        the message data received, as (subscription id, log time, payload); JSON messages
        update channels/server info/replies."""
        out: list[tuple[int, int, bytes]] = []
        end = time.monotonic() + seconds
        while time.monotonic() < end and (want == 0 or len(out) < want):
            if until is not None and until():
                break
            self.sock.settimeout(max(0.05, end - time.monotonic()))
            try:
                op, payload = self.recv()
            except TimeoutError:
                break
            if op == 0x1:
                msg = json.loads(payload)
                if msg.get("op") == "serverInfo":
                    self.server_info = msg
                elif msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        self.channels[int(ch["id"])] = ch
                else:
                    self.replies.append(msg)
            elif op == 0x2 and payload[0] == 0x01:  # message data
                sub_id, log_time = struct.unpack_from("<IQ", payload, 1)
                out.append((sub_id, log_time, payload[13:]))
            elif op == 0x8:
                raise ConnectionError("closed by the server")
        return out

    def close(self) -> None:
        try:
            self._send(0x8, b"")
        finally:
            self.sock.close()
