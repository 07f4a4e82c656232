"""One wait-set loop for the loop nodes and the recorder; the only place on private rclpy API.

Why not ``rclpy.spin``: the stock executors cost several hundred microseconds per callback
here, far from a 1 kHz loop (bench/RESULTS.md). A :class:`WaitLoop` waits on one ``WaitSet``
holding the chosen subscriptions and the SIGINT/SIGTERM guard condition, and takes every
ready message directly (as serialized bytes when the subscription is raw) into its handler.
The parameter services are answered by a thread of their own (:func:`serve_services`), which
waits with the GIL released: kept out of the loop's wait set, they cost nothing per sample.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerGuardCondition


@dataclass
class Watched:
    """A subscription and the handler of each of its messages.

    ``handler(message, info)`` gets the message (bytes when ``raw``) and rclpy's message info
    (``source_timestamp``, ``received_timestamp``, ``publication_sequence_number``, ...).
    """

    subscription: Any
    handler: Callable[[Any, dict[str, Any]], None]
    raw: bool = True

    def __post_init__(self) -> None:
        # rclpy's properties cost a Python call each; a take is made for every subscription
        # in every round of a loop (bench/RESULTS.md)
        self.take = functools.partial(
            self.subscription.handle.take_message, self.subscription.msg_type, self.raw
        )


def take_all(w: Watched) -> int:
    """Hand every message waiting on ``w`` to its handler; the number taken."""
    take, handler, n = w.take, w.handler, 0
    while True:
        info = take()
        if info is None:
            return n
        n += 1
        handler(info[0], info[1])


def raw_publisher(publisher: Any) -> Callable[[bytes], None]:
    """``publisher``'s publish of serialized bytes, without rclpy's wrapper (its type checks
    and handle guard, about 3 us per message here). The loop owns the publisher: it is not
    destroyed while the loop publishes."""
    publish: Callable[[bytes], None] = publisher.handle.publish_raw
    return publish


class WaitLoop:
    """Waits for any of ``watched`` (or a signal) and takes what is ready."""

    def __init__(self, node: Any, watched: list[Watched]) -> None:
        self.node = node
        self.watched = watched
        self.guard = SignalHandlerGuardCondition(node.context)
        self._ptrs = [w.subscription.handle.pointer for w in watched]
        self._ws = _rclpy.WaitSet(max(len(watched), 1), 1, 0, 0, 0, 0, node.context.handle)
        #: CLOCK_MONOTONIC time [s] a watched subscription last had a message
        self.last_ready = time.monotonic()

    def ok(self) -> bool:
        """The process has not been asked to shut down."""
        return bool(rclpy.ok(context=self.node.context))

    def wait(self, timeout_ns: int) -> None:
        """Wait up to ``timeout_ns`` for a message or a signal; take every ready message.

        With nothing to watch (real time: the loop wakes at its due times, not for messages)
        it sleeps instead (``clock_nanosleep``, a system call, against an rcl wait set's
        build, wait and scan), at most 10 ms at a time: a signal shuts the context down and
        the caller's next :meth:`ok` ends the loop."""
        if not self.watched:
            if timeout_ns > 0:
                time.sleep(min(timeout_ns, 10_000_000) * 1e-9)
            return
        ws = self._ws
        ws.clear_entities()
        for w in self.watched:
            ws.add_subscription(w.subscription.handle)
        ws.add_guard_condition(self.guard.handle)
        ws.wait(max(0, int(timeout_ns)))
        ready = ws.get_ready_entities("subscription")
        if not ready:
            return
        self.last_ready = time.monotonic()
        for w, ptr in zip(self.watched, self._ptrs, strict=True):
            if ptr in ready:
                take_all(w)

    def destroy(self) -> None:
        self.guard.destroy()


def _serve(srv: Any) -> None:
    with srv.handle:
        request, header = srv.handle.service_take_request(srv.srv_type.Request)
    if header is None:
        return
    response = srv.callback(request, srv.srv_type.Response())
    srv.send_response(response, header)


def _serve_loop(nodes: list[Any], stop: Any, guard: Any) -> None:
    context = nodes[0].context
    services = [s for node in nodes for s in node.services]
    ptrs = [s.handle.pointer for s in services]
    ws = _rclpy.WaitSet(0, 2, 0, 0, len(services), 0, context.handle)
    stop_ptr = stop.handle.pointer
    while rclpy.ok(context=context):
        ws.clear_entities()
        for s in services:
            ws.add_service(s.handle)
        ws.add_guard_condition(stop.handle)
        ws.add_guard_condition(guard.handle)
        ws.wait(int(0.5e9))
        if stop_ptr in ws.get_ready_entities("guard_condition"):
            return
        ready = ws.get_ready_entities("service")
        for srv, ptr in zip(services, ptrs, strict=True):
            if ptr in ready:
                _serve(srv)


@contextmanager
def serve_services(nodes: list[Any], guard: Any) -> Iterator[None]:
    """Answer the parameter services of ``nodes`` (one process, one context) in a thread of
    their own while the block runs; ``guard`` is the loop's signal guard condition."""
    stop = nodes[0].create_guard_condition(lambda: None)
    server = threading.Thread(
        target=_serve_loop, args=(nodes, stop, guard), name="services", daemon=True
    )
    server.start()
    try:
        yield
    finally:
        stop.trigger()
        server.join(timeout=2.0)
