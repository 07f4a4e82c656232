"""A loop topic's publisher, and the handler that turns a loop message into an input sample."""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from ..cdr import LoopCodec
from ..loopcore import Event
from .events import undecodable
from .pacing import PacedInput
from .waitloop import raw_publisher


class LoopPublisher:
    """Publishes one loop topic as CDR bytes (:class:`~quarter_car_sim.cdr.LoopCodec`)."""

    def __init__(self, publisher: Any, codec: LoopCodec, dt_ns: int) -> None:
        self.publisher = publisher
        self._publish = raw_publisher(publisher)
        self.codec = codec
        self.dt_ns = dt_ns
        #: set by the node while it catches up in real time: samples computed, not sent
        self.hold = False
        self.dropped = 0

    def publish(self, tick: int, **fields: Any) -> None:
        """Sample ``tick`` (stamp ``tick * dt``) with every scalar field given by name."""
        if self.hold:
            self.dropped += 1
            return
        self._publish(self.codec.encode_fields(tick, tick * self.dt_ns, fields))

    def publish_fields(self, tick: int, fields: dict[str, Any]) -> None:
        """:meth:`publish` with the fields as a mapping."""
        if self.hold:
            self.dropped += 1
            return
        self._publish(self.codec.encode_fields(tick, tick * self.dt_ns, fields))


class InputGuard:
    """Who may write a loop input: the one writer it had when the run started.

    Jazzy's rclpy gives no writer id with a message (its message info has the publication
    sequence number, not the publisher's GID), so a second writer is recognised in two ways:
    by the publication sequence number, which a DDS writer raises by one with every sample
    (a sample whose number is not above the last one's comes from another writer, or is a
    replay), and by the number of matched publishers (:meth:`check`), asked with every sample
    when ``publishers`` is given: a DDS reader takes samples only from a writer it has matched,
    so a stranger's first sample arrives when the count already says 2, whatever its sequence
    number. Once refused, the input takes nothing more: its samples age and the watchdogs act.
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

    def admit(self, info: dict[str, Any]) -> bool:
        """True when the sample of ``info`` may be taken."""
        if not self.refused and self.publishers is not None:
            self.check(self.publishers(), self.names)
        if self.refused:
            self.dropped += 1
            return False
        seq = info.get("publication_sequence_number")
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
