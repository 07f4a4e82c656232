"""Fault-injecting UDP proxy between the bridge (client) and the rig controller (server).

The kernel of the test machines has no netem, so the faults a real link (or an attacker) can
cause are injected here, in user space, reproducibly from a seed:

* :class:`Faults` - the frozen configuration of one fault set (for one direction or both),
* :class:`FaultPlan` - the pure decision logic (no sockets): what to send, when, for each
  datagram of one direction,
* :class:`UdpFaultProxy` - the sockets, one background thread, a heap for delayed sends,
* a CLI: ``python -m hil_tools.cli.fault_proxy --listen 127.0.0.1:PORT --target 127.0.0.1:PORT
  --loss 0.01 --seed 1`` prints its stats as JSON on SIGINT/SIGTERM and exits 0.

Directions: ``"to_rig"`` is client -> server (the commands), ``"to_client"`` server -> client
(the feedback).
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import random
import selectors
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any

#: the two directions of the link
DIRECTIONS = ("to_rig", "to_client")
#: every action a :class:`FaultPlan` counts (all present, zero at start)
ACTIONS = (
    "received",
    "forwarded",
    "lost",
    "burst_lost",
    "duplicated",
    "reordered",
    "delayed",
    "flipped",
    "truncated",
    "oversized",
    "replayed",
    "mutated",
    "mutate_errors",
)
#: socket-side counters of one direction (merged into :meth:`UdpFaultProxy.stats`)
#: ``refused``: ECONNREFUSED (peer down) on either call of the socket that sends that direction
IO_COUNTERS = ("sent", "send_errors", "refused", "recv_errors", "queue_overflow", "no_client")
#: largest datagram read (the UDP maximum is 65 507 bytes over IPv4)
RECV_SIZE = 65536

Address = tuple[str, int]
Decision = list[tuple[float, bytes]]


@dataclass(frozen=True)
class Faults:
    """One set of faults, applied to ``direction`` (``"both"``, ``"to_rig"``, ``"to_client"``).

    Probabilities are per datagram and drawn independently. Each direction draws from its own
    ``random.Random`` stream seeded from ``seed`` and the direction.

    Attributes
    ----------
    direction : str
        Where the faults apply: ``"both"``, ``"to_rig"`` (client -> server) or ``"to_client"``.
    loss : float
        Probability of dropping a datagram.
    burst_start_s, burst_s : float
        Drop every datagram arriving in ``[t0 + burst_start_s, t0 + burst_start_s + burst_s)``,
        ``t0`` the arrival of datagram number ``burst_after + 1`` through the proxy (either
        direction; proxy time); ``burst_s = 0`` disables.
    burst_after : int
        Datagrams to let through before the burst window's origin: a run's link carries its
        handshake, then nothing until the graph has started, so a window timed from the first
        datagram can fall where there is no traffic to lose.
    duplicate : float
        Probability of sending a datagram twice.
    reorder : float
        Probability of holding a datagram back and sending it after the next one (or after
        ``reorder_timeout_s`` if no next one comes).
    reorder_timeout_s : float
        Longest a held datagram waits for the next one.
    delay_spike, delay_spike_s : float
        Probability of delaying a datagram by ``delay_spike_s`` seconds.
    bit_flip : float
        Probability of flipping one random bit (non-empty datagrams).
    truncate : float
        Probability of cutting to a random shorter length ``>= 1`` (datagrams of >= 2 bytes).
    oversize : float
        Probability of appending 1-64 random bytes.
    replay : float
        Probability of also sending a datagram received earlier in the same direction, at least
        ``replay_age`` datagrams old (and at most ``replay_history``).
    replay_age, replay_history : int
        Minimum age of a replayed datagram; number of datagrams remembered (memory bound).
    mutate : callable or None
        ``bytes -> bytes`` applied with probability ``mutate_p`` (e.g. re-sign with a wrong key),
        before the bit flip, truncation and oversize. If it raises, the datagram goes unchanged.
    mutate_p : float
        Probability of applying ``mutate``.
    seed : int
        Seed of the random streams.
    """

    direction: str = "both"
    loss: float = 0.0
    burst_start_s: float = 0.0
    burst_s: float = 0.0
    burst_after: int = 0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_timeout_s: float = 0.050
    delay_spike: float = 0.0
    delay_spike_s: float = 0.020
    bit_flip: float = 0.0
    truncate: float = 0.0
    oversize: float = 0.0
    replay: float = 0.0
    replay_age: int = 10
    replay_history: int = 1000
    mutate: Callable[[bytes], bytes] | None = None
    mutate_p: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.direction not in ("both", *DIRECTIONS):
            raise ValueError(
                f"direction must be 'both', 'to_rig' or 'to_client': {self.direction!r}"
            )
        for name in (
            "loss",
            "duplicate",
            "reorder",
            "delay_spike",
            "bit_flip",
            "truncate",
            "oversize",
            "replay",
            "mutate_p",
        ):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} is a probability in [0, 1]: {p!r}")
        for name in ("burst_start_s", "burst_s", "reorder_timeout_s", "delay_spike_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0: {getattr(self, name)!r}")
        if isinstance(self.burst_after, bool) or not (
            isinstance(self.burst_after, int) and self.burst_after >= 0
        ):
            raise ValueError(f"burst_after must be an integer >= 0: {self.burst_after!r}")
        if not 1 <= self.replay_age <= self.replay_history:
            raise ValueError("need 1 <= replay_age <= replay_history")
        if self.mutate_p > 0.0 and self.mutate is None:
            raise ValueError("mutate_p > 0 needs a mutate callable")

    def applies_to(self, direction: str) -> bool:
        """Whether these faults act on ``direction`` (``"to_rig"`` or ``"to_client"``)."""
        return self.direction in ("both", direction)


class FaultPlan:
    """The fault decisions of one direction (pure: no sockets, time passed in).

    Parameters
    ----------
    faults : Faults
        The faults; they must apply to ``direction``.
    direction : str
        ``"to_rig"`` or ``"to_client"``.

    Attributes
    ----------
    counts : dict of str to int
        Every action taken (keys :data:`ACTIONS`). ``forwarded`` counts the datagrams that were
        not dropped (held ones included); duplicates and replays are counted on their own.
    origin_s : float or None
        Proxy time of the first datagram (the burst window's origin); set by the first
        :meth:`decide` unless set before (the proxy shares one origin between both directions).
    """

    def __init__(self, faults: Faults, direction: str) -> None:
        if direction not in DIRECTIONS:
            raise ValueError(f"direction must be 'to_rig' or 'to_client': {direction!r}")
        if not faults.applies_to(direction):
            raise ValueError(f"faults for {faults.direction!r} do not apply to {direction!r}")
        self.faults = faults
        self.direction = direction
        self.counts: dict[str, int] = dict.fromkeys(ACTIONS, 0)
        self.origin_s: float | None = None
        self._rng = random.Random(f"{faults.seed}:{direction}")
        self._history: deque[bytes] = deque(maxlen=faults.replay_history)
        self._held: Decision = []
        self._held_at = 0.0

    @property
    def history_size(self) -> int:
        """Number of datagrams remembered for replay (at most ``faults.replay_history``)."""
        return len(self._history)

    @property
    def holding(self) -> bool:
        """Whether a datagram is held back (reorder) for the next one."""
        return bool(self._held)

    def next_deadline(self) -> float | None:
        """Time at which :meth:`flush` releases the held datagram, ``None`` if none is held."""
        return self._held_at + self.faults.reorder_timeout_s if self._held else None

    def decide(self, data: bytes, now_s: float) -> Decision:
        """Decide the fate of one datagram arriving at ``now_s`` (seconds, proxy clock).

        Returns
        -------
        list of (float, bytes)
            What to send and after which delay from ``now_s``, in order; empty: dropped (or held
            back). A datagram held by an earlier call is released after this one's output.
        """
        data = bytes(data)
        f, c = self.faults, self.counts
        c["received"] += 1
        if self.origin_s is None and f.burst_after == 0:
            self.origin_s = now_s
        held, self._held = self._held, []
        if self._in_burst(now_s):
            c["burst_lost"] += 1
        elif self._hit(f.loss):
            c["lost"] += 1
        else:
            out = self._forward(data)
            if not held and self._hit(f.reorder):
                c["reordered"] += 1
                self._held, self._held_at = out, now_s
                out = []
            held = out + held
        self._history.append(data)
        return held

    def flush(self, now_s: float, force: bool = False) -> Decision:
        """Release the held datagram if it waited ``reorder_timeout_s`` (or ``force``)."""
        if self._held and (force or now_s - self._held_at >= self.faults.reorder_timeout_s):
            held, self._held = self._held, []
            return held
        return []

    def _hit(self, p: float) -> bool:
        return p > 0.0 and self._rng.random() < p

    def _in_burst(self, now_s: float) -> bool:
        f = self.faults
        if f.burst_s <= 0.0 or self.origin_s is None:
            return False
        t = now_s - self.origin_s
        return f.burst_start_s <= t < f.burst_start_s + f.burst_s

    def _forward(self, data: bytes) -> Decision:
        f, c = self.faults, self.counts
        c["forwarded"] += 1
        sent = self._corrupt(data)
        delay = 0.0
        if self._hit(f.delay_spike):
            c["delayed"] += 1
            delay = f.delay_spike_s
        out = [(delay, sent)]
        if self._hit(f.duplicate):
            c["duplicated"] += 1
            out.append((delay, sent))
        if self._hit(f.replay) and len(self._history) >= f.replay_age:
            c["replayed"] += 1
            age = self._rng.randint(f.replay_age, len(self._history))
            out.append((0.0, self._history[-age]))
        return out

    def _corrupt(self, data: bytes) -> bytes:
        f, c, rng = self.faults, self.counts, self._rng
        if f.mutate is not None and self._hit(f.mutate_p):
            try:
                data = bytes(f.mutate(data))
                c["mutated"] += 1
            except Exception:
                c["mutate_errors"] += 1
        if self._hit(f.bit_flip) and data:
            bit = rng.randrange(8 * len(data))
            flipped = bytearray(data)
            flipped[bit >> 3] ^= 1 << (bit & 7)
            data = bytes(flipped)
            c["flipped"] += 1
        if self._hit(f.truncate) and len(data) > 1:
            data = data[: rng.randint(1, len(data) - 1)]
            c["truncated"] += 1
        if self._hit(f.oversize):
            data += rng.randbytes(rng.randint(1, 64))
            c["oversized"] += 1
        return data


def build_plans(faults: Faults | Sequence[Faults] = ()) -> dict[str, FaultPlan]:
    """One :class:`FaultPlan` per direction from fault sets (none for a direction: no faults).

    Raises
    ------
    ValueError
        If more than one fault set applies to a direction.
    """
    sets = [faults] if isinstance(faults, Faults) else list(faults)
    plans = {}
    for d in DIRECTIONS:
        mine = [f for f in sets if f.applies_to(d)]
        if len(mine) > 1:
            raise ValueError(f"{len(mine)} fault sets apply to {d!r}; give at most one")
        plans[d] = FaultPlan(mine[0] if mine else Faults(direction=d), d)
    return plans


def _resolve(addr: Address, passive: bool = False) -> tuple[int, Any]:
    flags = socket.AI_PASSIVE if passive else 0
    host = addr[0] or None
    infos = socket.getaddrinfo(host, addr[1], type=socket.SOCK_DGRAM, flags=flags)
    return infos[0][0], infos[0][4]


class UdpFaultProxy:
    """UDP proxy injecting :class:`Faults` between a client and a server, in one thread.

    The client sends to ``address`` (the listening socket); the proxy forwards to ``target``
    from its own upstream socket and sends the server's replies back to the client from the
    listening socket. The client is the sender of the last datagram received on the listening
    socket (so a restarted client is followed). Socket errors (ECONNREFUSED when the server is
    down, EMSGSIZE, full buffers) are counted and ignored (``refused`` counts ECONNREFUSED under
    the direction whose send was refused, wherever the kernel reports it); pending delayed sends
    are bounded by ``max_pending``.

    Parameters
    ----------
    listen : (str, int)
        Host and port to listen on; port 0 picks a free one (see :attr:`address`).
    target : (str, int)
        The server.
    faults : Faults or sequence of Faults
        At most one fault set per direction (see :func:`build_plans`).
    max_pending : int
        Most datagrams waiting in the delay heap; more are dropped (``queue_overflow``).
    """

    def __init__(
        self,
        listen: Address,
        target: Address,
        faults: Faults | Sequence[Faults] = (),
        *,
        max_pending: int = 10000,
    ) -> None:
        self.plans = build_plans(faults)
        self._datagrams = 0
        #: datagrams through the proxy before the burst window's origin (Faults.burst_after)
        self._burst_after = max((p.faults.burst_after for p in self.plans.values()), default=0)
        self.max_pending = max_pending
        self._io: dict[str, dict[str, int]] = {d: dict.fromkeys(IO_COUNTERS, 0) for d in DIRECTIONS}
        self._proxy_counts = {"client_changes": 0, "internal_errors": 0}
        self._client: Any = None
        self._heap: list[tuple[float, int, str, bytes]] = []
        self._seq = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        lfam, laddr = _resolve(listen, passive=True)
        tfam, taddr = _resolve(target)
        self._lsock = socket.socket(lfam, socket.SOCK_DGRAM)
        self._usock = socket.socket(tfam, socket.SOCK_DGRAM)
        self._wake_r, self._wake_w = socket.socketpair()
        try:
            self._lsock.bind(laddr)
            self._usock.connect(taddr)  # connected: only the server's datagrams, errors reported
            for s in (self._lsock, self._usock):
                s.setblocking(False)
                with contextlib.suppress(OSError):
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self._wake_r.setblocking(False)
            self._wake_w.setblocking(False)
        except BaseException:
            self._close_sockets()
            raise
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._lsock, selectors.EVENT_READ, "to_rig")
        self._sel.register(self._usock, selectors.EVENT_READ, "to_client")
        self._sel.register(self._wake_r, selectors.EVENT_READ, "wake")

    @property
    def target(self) -> Address:
        """The (host, port) the proxy forwards to (the server)."""
        host, port = self._usock.getpeername()[:2]
        return host, port

    @property
    def address(self) -> Address:
        """The (host, port) the proxy listens on (clients send here)."""
        host, port = self._lsock.getsockname()[:2]
        return str(host), int(port)

    @property
    def running(self) -> bool:
        """Whether the background thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> UdpFaultProxy:
        """Start the background thread (once)."""
        if self._thread is not None or self._closed:
            raise RuntimeError("a UdpFaultProxy starts once")
        self._thread = threading.Thread(target=self._run, name="udp-fault-proxy", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop and join the thread, close the sockets (idempotent); pending sends are dropped."""
        self._stop.set()
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise RuntimeError("fault proxy thread did not stop")
        if not self._closed:
            self._closed = True
            self._sel.close()
            self._close_sockets()

    def __enter__(self) -> UdpFaultProxy:
        if self._thread is None:
            self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def stats(self) -> dict[str, dict[str, int]]:
        """Counters: per direction the plan's actions and the socket counters, and ``proxy``."""
        with self._lock:
            out = {d: {**self.plans[d].counts, **self._io[d]} for d in DIRECTIONS}
            out["proxy"] = {**self._proxy_counts, "pending": len(self._heap)}
        return out

    def _close_sockets(self) -> None:
        for s in (self._lsock, self._usock, self._wake_r, self._wake_w):
            s.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._step()
            except Exception:  # never let the thread die: count, back off a little, go on
                with self._lock:
                    self._proxy_counts["internal_errors"] += 1
                self._stop.wait(0.01)

    def _timeout(self, now: float) -> float:
        deadlines = [p.next_deadline() for p in self.plans.values()]
        due = [t for t in deadlines if t is not None]
        if self._heap:
            due.append(self._heap[0][0])
        return max(0.0, min([now + 0.25, *due]) - now)

    def _step(self) -> None:
        with self._lock:
            timeout = self._timeout(time.monotonic())
        events = self._sel.select(timeout)
        with self._lock:
            for key, _ in events:
                if key.data == "wake":
                    with contextlib.suppress(OSError):
                        self._wake_r.recv(64)
                else:
                    self._drain(key.data)
            now = time.monotonic()
            for d, plan in self.plans.items():
                self._schedule(d, now, plan.flush(now))
            self._send_due(now)

    def _drain(self, direction: str, limit: int = 256) -> None:
        sock = self._lsock if direction == "to_rig" else self._usock
        for _ in range(limit):
            try:
                data, addr = sock.recvfrom(RECV_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # ICMP port unreachable after a send of ours
                self._io["to_client" if direction == "to_rig" else "to_rig"]["refused"] += 1
                continue
            except OSError:
                self._io[direction]["recv_errors"] += 1
                continue
            now = time.monotonic()
            if direction == "to_rig" and addr != self._client:
                if self._client is not None:
                    self._proxy_counts["client_changes"] += 1
                self._client = addr
            self._datagrams += 1
            if self._datagrams > self._burst_after:
                for plan in self.plans.values():
                    if plan.origin_s is None:
                        plan.origin_s = now
            self._schedule(direction, now, self.plans[direction].decide(data, now))

    def _schedule(self, direction: str, now: float, decision: Decision) -> None:
        for delay, data in decision:
            if len(self._heap) >= self.max_pending:
                self._io[direction]["queue_overflow"] += 1
                continue
            self._seq += 1
            heapq.heappush(self._heap, (now + delay, self._seq, direction, data))

    def _send_due(self, now: float) -> None:
        while self._heap and self._heap[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._heap)
            io = self._io[direction]
            try:
                if direction == "to_rig":
                    self._usock.send(data)
                elif self._client is None:
                    io["no_client"] += 1
                    continue
                else:
                    self._lsock.sendto(data, self._client)
                io["sent"] += 1
            except ConnectionRefusedError:
                io["send_errors"] += 1
                io["refused"] += 1
            except OSError:  # ECONNREFUSED, EMSGSIZE, ENOBUFS, EAGAIN: the datagram is lost
                io["send_errors"] += 1


def parse_address(text: str) -> Address:
    """``"host:port"`` (or ``"[v6]:port"``) -> ``(host, port)``."""
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host.strip("[]"), int(port)
