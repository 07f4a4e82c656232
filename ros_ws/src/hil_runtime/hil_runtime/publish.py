"""A loop topic's publisher, and the handler that turns a loop message into an input sample."""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from .cdr import LoopCodec
from .events import undecodable
from .loopcore import Event
from .pacing import PacedInput
from .waitloop import raw_publisher


class LoopPublisher:
    """Publishes one loop topic as CDR bytes (:class:`~hil_runtime.cdr.LoopCodec`).

    In the composed graph the readers in the process get each sample from the publisher
    itself, as rclcpp's intra-process communication hands a message to the subscriptions of
    its process: ``sinks`` (each ``sink(tick, data)``: the recorder, the consumers' inputs)
    get the bytes, and the middleware gets them only while a reader outside the process is
    matched (:attr:`to_middleware`, refreshed by the node every few samples: an operator's
    ``ros2 topic echo`` starts receiving within a few milliseconds)."""

    def __init__(self, publisher: Any, codec: LoopCodec, dt_ns: int) -> None:
        self.publisher = publisher
        self._publish = raw_publisher(publisher)
        self.codec = codec
        self.dt_ns = dt_ns
        #: set by the node while it catches up in real time: samples computed, not sent
        self.hold = False
        self.dropped = 0
        self.sinks: tuple[Callable[[int, bytes], None], ...] = ()
        self.readers: tuple[Callable[[int, Any], None], ...] = ()
        #: publish through the middleware (always, unless the readers are in the process)
        self.to_middleware = True
        self.local = False

    def publish(self, tick: int, **fields: Any) -> None:
        """Sample ``tick`` (stamp ``tick * dt``) with every scalar field given by name."""
        self.publish_fields(tick, fields)

    def publish_fields(self, tick: int, fields: dict[str, Any]) -> None:
        """:meth:`publish` with the fields as a mapping."""
        if self.hold:
            self.dropped += 1
            return
        data = self.codec.encode_fields(tick, tick * self.dt_ns, fields)
        if self.to_middleware:
            self._publish(data)
        for sink in self.sinks:
            sink(tick, data)
        if self.readers:
            msg = self.codec.view(tick, fields)  # what decoding ``data`` would give
            for reader in self.readers:
                reader(tick, msg)

    def hand_over(
        self,
        sinks: list[Callable[[int, bytes], None]],
        readers: list[Callable[[int, Any], None]],
    ) -> None:
        """From now on the readers in the process are ``sinks`` (given the bytes: the
        recorder) and ``readers`` (given the decoded message, :meth:`LoopCodec.view`: the
        consumers' inputs); the middleware is used only for readers outside it
        (:meth:`refresh`)."""
        self.sinks = tuple(sinks)
        self.readers = tuple(readers)
        self.local = True
        self.refresh()

    def refresh(self) -> None:
        """In-process: whether a reader outside the process is matched (one call into the
        middleware; the node asks every few samples, not per sample)."""
        if self.local:
            self.to_middleware = self.publisher.get_subscription_count() > 0


class InputGuard:
    """Who may write a loop input: the one writer it had when the run started.

    Jazzy's rclpy gives no writer id with a message (its message info has the publication
    sequence number, not the publisher's GID), so a second writer is recognised in two ways:
    by the publication sequence number, which a DDS writer raises by one with every sample
    (a sample whose number is not above the last one's comes from another writer, or is a
    replay), and by the number of matched publishers (:meth:`check`): a DDS reader takes
    samples only from a writer it has matched, so a stranger's first sample arrives when the
    count already says 2, whatever its sequence number.

    The count is asked (``publishers``) for every sample whose number is not the last one's
    plus one: a gap (a sample lost, or a stranger's number above ours) or a first sample.
    The genuine writer's samples come in steps of one, so the count, a call into the
    middleware, is not asked per sample on the 1 ms path; a stranger whose number happens to
    be exactly the next one is refused by the genuine writer's next sample (then a repeat)
    and by the node's own count every :data:`~hil_runtime.graph_node.WRITER_CHECK_TICKS`
    samples. Once refused, the input takes nothing more: its samples age and the watchdogs act.
    """

    def __init__(
        self,
        topic: str,
        on_refuse: Callable[[str, str], None],
        publishers: Callable[[], int] | None = None,
        names: Callable[[], str] | None = None,
    ) -> None:
        self.topic = topic
        self.on_refuse = on_refuse
        self.publishers = publishers
        self.names = names or (lambda: "")
        self.last_seq = 0
        self.refused = False
        self.dropped = 0
        #: how often the count was asked (the bench's check that it is off the 1 ms path)
        self.count_checks = 0

    def admit(self, info: dict[str, Any]) -> bool:
        """True when the sample of ``info`` may be taken."""
        if self.refused:
            self.dropped += 1
            return False
        seq = info.get("publication_sequence_number")
        if (seq is None or seq != self.last_seq + 1) and self.publishers is not None:
            self.count_checks += 1
            self.check(self.publishers(), self.names)
            if self.refused:
                self.dropped += 1
                return False
        if seq is not None:
            if seq <= self.last_seq:
                self.refuse(
                    f"a sample with publication sequence number {seq} after "
                    f"{self.last_seq}: a second writer, or a replay"
                )
                self.dropped += 1
                return False
            self.last_seq = seq
        return True

    def check(self, publishers: int, names: Callable[[], str]) -> None:
        """The number of matched publishers: more than one refuses the input."""
        if publishers > 1 and not self.refused:
            self.refuse(f"{publishers} publishers matched ({names()})")

    def refuse(self, why: str) -> None:
        self.refused = True
        self.on_refuse(self.topic, why)


def input_handler(
    paced: PacedInput,
    decode: Callable[[bytes], Any],
    convert: Callable[[Any], Any],
    hook: Callable[[Any], None] | None,
    emit: Callable[[Event], None],
    guard: InputGuard,
) -> Callable[[bytes, dict[str, Any]], None]:
    """The handler of one loop input's messages: admit the writer (:class:`InputGuard`),
    decode the bytes, run ``hook`` on the fields, convert them to the input's value and keep it
    by tick. A message that does not decode (a foreign publisher of another type) is dropped
    and reported once through ``emit``."""
    name = paced.tick_input.name

    def handle(data: bytes, info: dict[str, Any]) -> None:
        if not guard.admit(info):
            return
        try:
            fields = decode(data)
        except (ValueError, struct.error) as exc:
            emit(undecodable(name, exc))
            return
        if hook is not None:
            hook(fields)
        paced.tick_input.add(fields.tick, convert(fields))
        paced.missing = False

    return handle


def local_input_handler(
    paced: PacedInput,
    convert: Callable[[Any], Any],
    hook: Callable[[Any], None] | None,
) -> Callable[[int, Any], None]:
    """``handle(tick, fields)``: a sample handed over in the process by its publisher (the
    composed graph, :meth:`LoopPublisher.publish_fields`'s readers), as the decoded message
    (:meth:`~hil_runtime.cdr.LoopCodec.view`), kept as :func:`input_handler` keeps one
    taken from the middleware. Only the process's own publisher calls it, so there is no
    writer to check and nothing foreign to decode."""
    add = paced.tick_input.add

    def handle(tick: int, fields: Any) -> None:
        if hook is not None:
            hook(fields)
        add(tick, convert(fields))
        paced.missing = False

    return handle
