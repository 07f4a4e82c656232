"""The fault-injecting UDP proxy: the pure FaultPlan, and the proxy on loopback sockets only."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from hil_tools.run.fault_proxy import ACTIONS, FaultPlan, Faults, UdpFaultProxy, build_plans

ROOT = Path(__file__).resolve().parents[1]


def payloads(n: int) -> list[bytes]:
    """``n`` distinct 32-byte datagrams."""
    return [i.to_bytes(4, "big") + bytes(28) for i in range(n)]


def run(plan: FaultPlan, data: list[bytes], dt: float = 0.001) -> list[list[tuple[float, bytes]]]:
    return [plan.decide(d, i * dt) for i, d in enumerate(data)]


# --- configuration ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"loss": 1.5},
        {"duplicate": -0.1},
        {"direction": "up"},
        {"delay_spike_s": -1.0},
        {"replay_age": 0},
        {"replay_age": 20, "replay_history": 10},
        {"mutate_p": 0.5},
    ],
)
def test_faults_reject_bad_values(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        Faults(**kwargs)  # type: ignore[arg-type]


def test_build_plans_per_direction() -> None:
    plans = build_plans([Faults(direction="to_rig", loss=0.3), Faults(direction="to_client")])
    assert plans["to_rig"].faults.loss == 0.3
    assert plans["to_client"].faults.loss == 0.0
    both = build_plans(Faults(loss=0.2))
    assert both["to_rig"].faults.loss == both["to_client"].faults.loss == 0.2
    with pytest.raises(ValueError):
        build_plans([Faults(loss=0.1), Faults(direction="to_client")])
    with pytest.raises(ValueError):
        FaultPlan(Faults(direction="to_rig"), "to_client")


# --- FaultPlan -------------------------------------------------------------------------------


def test_no_faults_forwards_unchanged() -> None:
    plan = FaultPlan(Faults(), "to_rig")
    data = payloads(100)
    assert run(plan, data) == [[(0.0, d)] for d in data]
    assert plan.counts == {**dict.fromkeys(ACTIONS, 0), "received": 100, "forwarded": 100}


def test_loss_rate_is_binomial() -> None:
    n, p = 10_000, 0.1
    plan = FaultPlan(Faults(loss=p, seed=3), "to_rig")
    out = run(plan, payloads(n))
    lost = sum(1 for o in out if not o)
    sd = math.sqrt(n * p * (1 - p))
    assert abs(lost - n * p) < 5 * sd  # 5 sigma: [850, 1150]
    assert plan.counts["lost"] == lost
    assert plan.counts["forwarded"] == n - lost
    assert all(o == [(0.0, d)] for o, d in zip(out, payloads(n), strict=True) if o)


def test_same_seed_same_decisions() -> None:
    def faults(seed: int) -> Faults:
        return Faults(
            loss=0.1, duplicate=0.1, reorder=0.1, delay_spike=0.1, bit_flip=0.1, truncate=0.1,
            oversize=0.1, replay=0.1, replay_age=3, seed=seed,
        )  # fmt: skip

    data = payloads(2000)
    a = run(FaultPlan(faults(7), "to_rig"), data)
    b = run(FaultPlan(faults(7), "to_rig"), data)
    c = run(FaultPlan(faults(8), "to_rig"), data)
    other_direction = run(FaultPlan(faults(7), "to_client"), data)
    assert a == b
    assert a != c
    assert a != other_direction


def test_burst_drops_exactly_the_window() -> None:
    # first datagram at t = 0 (the origin); window [0.1005, 0.1505) -> datagrams 101..150
    plan = FaultPlan(Faults(burst_start_s=0.1005, burst_s=0.05), "to_rig")
    data = payloads(300)
    out = run(plan, data)
    dropped = [i for i, o in enumerate(out) if not o]
    assert dropped == list(range(101, 151))
    assert plan.counts["burst_lost"] == 50
    assert plan.counts["forwarded"] == 250


def test_burst_origin_is_the_first_datagram() -> None:
    plan = FaultPlan(Faults(burst_start_s=0.0, burst_s=0.010), "to_rig")
    assert plan.decide(b"a", 100.0) == []
    assert plan.decide(b"b", 100.009) == []
    assert plan.decide(b"c", 100.011) == [(0.0, b"c")]


def test_duplicate() -> None:
    plan = FaultPlan(Faults(duplicate=1.0), "to_rig")
    assert plan.decide(b"abc", 0.0) == [(0.0, b"abc"), (0.0, b"abc")]
    assert plan.counts["duplicated"] == 1


def test_duplicate_rate() -> None:
    plan = FaultPlan(Faults(duplicate=0.25, seed=1), "to_rig")
    out = run(plan, payloads(4000))
    twice = sum(1 for o in out if len(o) == 2)
    assert abs(twice - 1000) < 5 * math.sqrt(4000 * 0.25 * 0.75)
    assert plan.counts["duplicated"] == twice


def test_reorder_swaps_with_next_and_flush_releases() -> None:
    plan = FaultPlan(Faults(reorder=1.0, reorder_timeout_s=0.05), "to_rig")
    assert plan.decide(b"a", 0.0) == []
    assert plan.holding
    assert plan.next_deadline() == pytest.approx(0.05)
    assert plan.decide(b"b", 0.001) == [(0.0, b"b"), (0.0, b"a")]
    assert not plan.holding
    assert plan.decide(b"c", 0.002) == []  # held again
    assert plan.flush(0.03) == []  # not yet
    assert plan.flush(0.0525) == [(0.0, b"c")]
    assert plan.flush(1.0) == []
    assert plan.next_deadline() is None
    assert plan.counts["reordered"] == 2


def test_reorder_released_by_a_lost_datagram() -> None:
    plan = FaultPlan(Faults(reorder=1.0, burst_start_s=0.0015, burst_s=1.0), "to_rig")
    assert plan.decide(b"a", 0.0) == []
    assert plan.decide(b"b", 0.002) == [(0.0, b"a")]  # b lost in the burst, a goes out


def test_reorder_keeps_every_datagram_once() -> None:
    plan = FaultPlan(Faults(reorder=0.3, seed=5), "to_rig")
    data = payloads(3000)
    sent = [d for o in run(plan, data) for _, d in o]
    sent += [d for _, d in plan.flush(10.0, force=True)]
    assert sorted(sent) == sorted(data)
    assert sent != data
    # a held datagram comes out right after its successor: displaced by exactly one
    pos = {d: i for i, d in enumerate(sent)}
    assert {abs(pos[d] - i) for i, d in enumerate(data)} <= {0, 1}


def test_delay_spike() -> None:
    plan = FaultPlan(Faults(delay_spike=1.0, delay_spike_s=0.020), "to_rig")
    assert plan.decide(b"x", 0.0) == [(0.020, b"x")]
    assert plan.counts["delayed"] == 1


def test_bit_flip_changes_exactly_one_bit() -> None:
    plan = FaultPlan(Faults(bit_flip=1.0, seed=2), "to_rig")
    positions = set()
    for d in payloads(500):
        [(delay, out)] = plan.decide(d, 0.0)
        assert delay == 0.0
        assert len(out) == len(d)
        diff = int.from_bytes(out, "big") ^ int.from_bytes(d, "big")
        assert diff.bit_count() == 1
        positions.add(diff.bit_length())
    assert len(positions) > 100  # random positions over the 256 bits
    assert plan.counts["flipped"] == 500
    assert plan.decide(b"", 0.0) == [(0.0, b"")]  # nothing to flip


def test_truncate_cuts_to_a_shorter_prefix() -> None:
    plan = FaultPlan(Faults(truncate=1.0, seed=2), "to_rig")
    lengths = set()
    for d in payloads(500):
        [(_, out)] = plan.decide(d, 0.0)
        assert 1 <= len(out) < len(d)
        assert d.startswith(out)
        lengths.add(len(out))
    assert min(lengths) == 1
    assert max(lengths) == 31
    assert plan.counts["truncated"] == 500
    assert plan.decide(b"z", 0.0) == [(0.0, b"z")]  # cannot get shorter
    assert plan.counts["truncated"] == 500


def test_oversize_appends_1_to_64_bytes() -> None:
    plan = FaultPlan(Faults(oversize=1.0, seed=2), "to_rig")
    extra = set()
    for d in payloads(2000):
        [(_, out)] = plan.decide(d, 0.0)
        assert out.startswith(d)
        extra.add(len(out) - len(d))
    assert extra == set(range(1, 65))
    assert plan.counts["oversized"] == 2000


def test_replay_sends_an_old_datagram_too() -> None:
    age = 5
    plan = FaultPlan(Faults(replay=1.0, replay_age=age, seed=4), "to_rig")
    data = payloads(200)
    ages = set()
    for i, d in enumerate(data):
        out = plan.decide(d, i * 0.001)
        assert out[0] == (0.0, d)
        if i < age:
            assert out == [(0.0, d)]  # nothing old enough yet
            continue
        assert len(out) == 2
        old = data.index(out[1][1])
        assert old <= i - age
        ages.add(i - old)
    assert min(ages) == age
    assert max(ages) > 100
    assert plan.counts["replayed"] == 200 - age


def test_replay_history_is_bounded() -> None:
    plan = FaultPlan(Faults(replay=0.5, replay_age=10, replay_history=100, seed=1), "to_rig")
    data = payloads(10_000)
    for i, d in enumerate(data):
        out = plan.decide(d, i * 0.001)
        assert plan.history_size <= 100
        for _, r in out[1:]:
            assert i - 100 <= data.index(r, max(0, i - 200)) <= i - 10
    assert plan.history_size == 100
    assert plan.counts["replayed"] > 4000


def test_mutate_and_a_failing_mutate() -> None:
    plan = FaultPlan(Faults(mutate=lambda b: b[::-1] + b"!", mutate_p=1.0), "to_rig")
    assert plan.decide(b"abc", 0.0) == [(0.0, b"cba!")]
    assert plan.counts["mutated"] == 1

    def boom(b: bytes) -> bytes:
        raise RuntimeError("bad key")

    plan = FaultPlan(Faults(mutate=boom, mutate_p=1.0), "to_rig")
    assert plan.decide(b"abc", 0.0) == [(0.0, b"abc")]
    assert plan.counts["mutate_errors"] == 1
    assert plan.counts["mutated"] == 0


def test_any_input_with_every_fault() -> None:
    plan = FaultPlan(
        Faults(
            loss=0.2, duplicate=0.5, reorder=0.5, delay_spike=0.5, bit_flip=0.5, truncate=0.5,
            oversize=0.5, replay=0.5, replay_age=1, mutate=lambda b: b[:3], mutate_p=0.3, seed=9,
        ),
        "to_client",
    )  # fmt: skip
    for i, d in enumerate([b"", b"\x00", bytes(65507), b"ab"] * 50):
        for delay, out in plan.decide(d, i * 0.001):
            assert delay in (0.0, 0.020)
            assert isinstance(out, bytes)
            assert len(out) <= 65507 + 64
    assert plan.counts["received"] == 200


# --- the proxy on loopback -------------------------------------------------------------------


class EchoServer:
    """A tiny UDP echo server on loopback in a thread."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.address = self.sock.getsockname()
        self.received = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            self.received += 1
            self.sock.sendto(data, addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()


@pytest.fixture
def echo() -> Iterator[EchoServer]:
    server = EchoServer()
    yield server
    server.close()


def client_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.3)
    return s


def exchange(sock: socket.socket, addr: tuple[str, int], data: list[bytes]) -> list[bytes]:
    """Send in bursts of 20, collect the replies until 0.3 s of silence (or all arrived)."""
    got: list[bytes] = []
    for k in range(0, len(data), 20):
        for d in data[k : k + 20]:
            sock.sendto(d, addr)
        time.sleep(0.002)
    while len(got) < len(data):
        try:
            got.append(sock.recv(65536))
        except TimeoutError:
            break
    return got


def test_proxy_no_faults_in_order_and_follows_client(echo: EchoServer) -> None:
    proxy = UdpFaultProxy(("127.0.0.1", 0), echo.address)
    assert proxy.address[1] != 0
    with proxy:
        assert proxy.running
        a = client_socket()
        data = payloads(200)
        assert exchange(a, proxy.address, data) == data
        b = client_socket()  # a restarted client: the proxy follows it
        b.sendto(b"hello", proxy.address)
        assert b.recv(100) == b"hello"
        stats = proxy.stats()
        a.close()
        b.close()
    assert not proxy.running
    assert stats["to_rig"]["forwarded"] == stats["to_rig"]["sent"] == 201
    assert stats["to_client"]["forwarded"] == stats["to_client"]["sent"] == 201
    assert stats["proxy"] == {"client_changes": 1, "internal_errors": 0, "pending": 0}
    assert echo.received == 201


def test_proxy_loss_and_stats(echo: EchoServer) -> None:
    with UdpFaultProxy(("127.0.0.1", 0), echo.address, Faults(loss=0.5, seed=11)) as proxy:
        c = client_socket()
        data = payloads(200)
        got = exchange(c, proxy.address, data)
        c.close()
        stats = proxy.stats()
    assert not proxy.running
    up, down = stats["to_rig"], stats["to_client"]
    assert 0 < len(got) < 150  # ~50 expected (0.5 each way)
    assert got == [d for d in data if d in set(got)]  # what arrives is in order
    assert up["received"] == 200
    assert up["lost"] + up["forwarded"] == 200
    assert 60 < up["lost"] < 140
    assert echo.received == up["sent"] == up["forwarded"]
    assert down["received"] == echo.received
    assert down["lost"] + down["forwarded"] == down["received"]
    assert down["sent"] == down["forwarded"] == len(got)


def test_proxy_delays_and_reorders(echo: EchoServer) -> None:
    faults = Faults(direction="to_rig", reorder=1.0, reorder_timeout_s=0.05)
    with UdpFaultProxy(("127.0.0.1", 0), echo.address, faults) as proxy:
        c = client_socket()
        c.sendto(b"a", proxy.address)
        c.sendto(b"b", proxy.address)
        assert [c.recv(10), c.recv(10)] == [b"b", b"a"]
        t0 = time.monotonic()
        c.sendto(b"c", proxy.address)  # held, no successor: released by the timeout
        assert c.recv(10) == b"c"
        assert time.monotonic() - t0 >= 0.05
        c.close()
    faults = Faults(direction="to_rig", delay_spike=1.0, delay_spike_s=0.03)
    with UdpFaultProxy(("127.0.0.1", 0), echo.address, faults) as proxy:
        c = client_socket()
        t0 = time.monotonic()
        c.sendto(b"d", proxy.address)
        assert c.recv(10) == b"d"
        assert time.monotonic() - t0 >= 0.03
        c.close()
        assert proxy.stats()["to_rig"]["delayed"] == 1


def test_proxy_pending_is_bounded_and_stop_is_prompt(echo: EchoServer) -> None:
    faults = Faults(direction="to_rig", delay_spike=1.0, delay_spike_s=0.1)
    proxy = UdpFaultProxy(("127.0.0.1", 0), echo.address, faults, max_pending=5).start()
    c = client_socket()
    for d in payloads(20):  # all arrive well within the 0.1 s delay
        c.sendto(d, proxy.address)
    got = [c.recv(100) for _ in range(5)]
    assert got == payloads(5)
    stats = proxy.stats()
    time.sleep(0.01)  # the proxy thread is idle in select() now
    t0 = time.monotonic()
    proxy.stop()
    assert time.monotonic() - t0 < 0.2  # woken up, not waiting for its select() timeout
    c.close()
    assert stats["to_rig"]["queue_overflow"] == 15
    assert stats["to_rig"]["sent"] == 5


def dead_address() -> tuple[str, int]:
    """A loopback port nobody listens on (ICMP port unreachable -> ECONNREFUSED)."""
    dead = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dead.bind(("127.0.0.1", 0))
    address = dead.getsockname()
    dead.close()
    return address


def send_paced(proxy: UdpFaultProxy, data: list[bytes]) -> dict[str, dict[str, int]]:
    c = client_socket()
    for d in data:
        c.sendto(d, proxy.address)
        time.sleep(0.002)
    time.sleep(0.05)
    c.close()
    return proxy.stats()


def test_proxy_survives_a_dead_server() -> None:
    proxy = UdpFaultProxy(("127.0.0.1", 0), dead_address()).start()
    stats = send_paced(proxy, payloads(10))
    assert proxy.running
    proxy.stop()
    proxy.stop()  # idempotent
    assert not proxy.running
    up = stats["to_rig"]
    assert up["received"] == up["forwarded"] == 10
    assert up["refused"] >= 1
    assert up["sent"] + up["send_errors"] == 10
    assert stats["proxy"]["internal_errors"] == 0


def test_proxy_survives_odd_datagrams(echo: EchoServer) -> None:
    faults = Faults(oversize=1.0, delay_spike=0.5, delay_spike_s=0.005, seed=1)
    with UdpFaultProxy(("127.0.0.1", 0), echo.address, faults) as proxy:
        stats = send_paced(proxy, [b"", bytes(65507), *payloads(20)])
        assert proxy.running
    up = stats["to_rig"]
    assert up["received"] == up["forwarded"] == up["oversized"] == 22
    assert up["send_errors"] == 1  # 65507 bytes + oversize: EMSGSIZE
    assert up["sent"] == echo.received == 21
    assert stats["to_client"]["received"] == 21
    assert stats["proxy"]["internal_errors"] == 0


def test_cli_prints_stats_on_sigterm(echo: EchoServer) -> None:
    env = dict(os.environ)
    host, port = echo.address
    cmd = [sys.executable, "-m", "hil_tools.cli.fault_proxy", "--listen", "127.0.0.1:0",
           "--target", f"{host}:{port}", "--loss", "0.0", "--seed", "1"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    try:
        assert proc.stderr is not None
        listen = json.loads(proc.stderr.readline())["listen"]
        lhost, lport = listen.rsplit(":", 1)
        c = client_socket()
        c.sendto(b"ping", (lhost, int(lport)))
        assert c.recv(100) == b"ping"
        c.close()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    stats = json.loads(out)
    assert stats["to_rig"]["forwarded"] == 1
    assert stats["to_client"]["sent"] == 1


def test_proxy_burst_is_timed_from_the_nth_datagram(echo: EchoServer) -> None:
    """``burst_after``: the window opens only once that many datagrams went through, however
    long the link was idle before (a run's handshake, then its start-up)."""
    faults = Faults(direction="to_rig", burst_start_s=0.0, burst_s=30.0, burst_after=40)
    with UdpFaultProxy(("127.0.0.1", 0), echo.address, faults) as proxy:
        c = client_socket()
        first = exchange(c, proxy.address, payloads(20))
        time.sleep(0.3)  # an idle link: with the origin at the first datagram, lost now
        later = exchange(c, proxy.address, payloads(40))
        c.close()
        stats = proxy.stats()
    assert len(first) == 20
    # 20 requests + 20 echoes before the gap count toward 40; every datagram after is lost
    assert stats["to_rig"]["burst_lost"] == 40 and later == []
    with pytest.raises(ValueError, match="burst_after"):
        Faults(burst_after=-1)
