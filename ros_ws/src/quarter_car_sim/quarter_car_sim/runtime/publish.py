"""A loop topic's publisher, and the handler that turns a loop message into an input sample."""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from ..cdr import LoopCodec
from ..loopcore import Event, Level
from .pacing import PacedInput


class LoopPublisher:
    """Publishes one loop topic as CDR bytes (:class:`~quarter_car_sim.cdr.LoopCodec`)."""

    def __init__(self, publisher: Any, codec: LoopCodec, dt_ns: int) -> None:
        self.publisher = publisher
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
        self.publisher.publish(self.codec.encode_fields(tick, tick * self.dt_ns, fields))

    def publish_fields(self, tick: int, fields: dict[str, Any]) -> None:
        """:meth:`publish` with the fields as a mapping."""
        if self.hold:
            self.dropped += 1
            return
        self.publisher.publish(self.codec.encode_fields(tick, tick * self.dt_ns, fields))


def input_handler(
    paced: PacedInput,
    decode: Callable[[bytes], Any],
    convert: Callable[[Any], Any],
    hook: Callable[[Any], None] | None,
    emit: Callable[[Event], None],
) -> Callable[[bytes], None]:
    """The handler of one loop input's messages: decode the bytes, run ``hook`` on the fields,
    convert them to the input's value and keep it by tick. A message that does not decode (a
    foreign publisher) is dropped and reported once through ``emit``."""
    name = paced.tick_input.name

    def handle(data: bytes) -> None:
        try:
            fields = decode(data)
        except (ValueError, struct.error) as exc:
            emit(
                Event(
                    f"undecodable:{name}",
                    Level.ERROR,
                    f"dropped an undecodable message on '{name}': {exc}",
                )
            )
            return
        if hook is not None:
            hook(fields)
        paced.tick_input.add(fields.tick, convert(fields))
        paced.missing = False

    return handle
