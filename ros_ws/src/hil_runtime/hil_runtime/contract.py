"""The topic contract of a loop node, checked before a run starts (pure, no rclpy).

A node of the graph, the toolkit's or a lab's own (``nodes.<name>.executable``), must publish
its loop topics and subscribe its inputs and ``/clock`` with the wiring's message types and
the loop's QoS (reliable, transient local). The recorder lists the graph's endpoints
(``Endpoint``, from rclpy's ``get_publishers_info_by_topic`` and
``get_subscriptions_info_by_topic``) and, until every node keeps its contract, does not start
the run; when the start-up window ends it names each breach (``breaches``), e.g.
``controller publishes actuator/command as best effort (the loop's QoS: reliable, transient
local)``.

History and depth are not checked: DDS discovery does not carry them (they are not requested
-offered policies), so a remote endpoint's are unknown to the recorder.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from . import wiring

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
PUBLISHER = "publisher"
SUBSCRIPTION = "subscription"


@dataclass(frozen=True)
class Endpoint:
    """One publisher or subscription of the graph, as discovery shows it.

    Attributes
    ----------
    node : str
        Node name, without its namespace.
    topic : str
        Topic name as the wiring writes it (``road/preview``, ``/clock``).
    msg_type : str
        ``package/msg/Type``.
    kind : str
        ``publisher`` or ``subscription``.
    reliable, transient_local : bool
        Its reliability and durability.
    """

    node: str
    topic: str
    msg_type: str
    kind: str
    reliable: bool
    transient_local: bool


def topic_key(name: str) -> str:
    """The wiring's spelling of a fully qualified topic name (``/road/preview`` ->
    ``road/preview``; ``/clock`` stays)."""
    bare = name.lstrip("/")
    return CLOCK_TOPIC if bare == CLOCK_TOPIC[1:] else bare


def owed(node: str, mode: str) -> list[tuple[str, str, str]]:
    """What ``node`` owes the graph in graph mode ``mode``: ``(kind, topic, msg_type)``."""
    out = [(PUBLISHER, lk.topic, lk.msg_type) for lk in wiring.outputs_of(node)]
    out += [(SUBSCRIPTION, lk.topic, lk.msg_type) for lk in wiring.inputs_of(node, mode)]
    out.append((SUBSCRIPTION, CLOCK_TOPIC, CLOCK_TYPE))
    return out


def _verb(kind: str) -> str:
    return "publishes" if kind == PUBLISHER else "subscribes to"


def _qos_breach(ep: Endpoint) -> str | None:
    wrong = [
        w for ok, w in ((ep.reliable, "best effort"), (ep.transient_local, "volatile")) if not ok
    ]
    if not wrong:
        return None
    return (
        f"{ep.node} {_verb(ep.kind)} {ep.topic} as {' and '.join(wrong)} "
        "(the loop's QoS: reliable, transient local)"
    )


def node_breaches(node: str, mode: str, endpoints: Sequence[Endpoint]) -> list[str]:
    """Each way ``node`` breaks its contract, one line each (none: it keeps it)."""
    out: list[str] = []
    for kind, topic, msg_type in owed(node, mode):
        mine = [e for e in endpoints if e.node == node and e.kind == kind and e.topic == topic]
        if not mine:
            what = "publisher of" if kind == PUBLISHER else "subscription to"
            out.append(f"{node} has no {what} {topic} ({msg_type})")
            continue
        for ep in mine:
            if ep.msg_type != msg_type:
                out.append(
                    f"{node} {_verb(kind)} {topic} as {ep.msg_type} (the loop's type: {msg_type})"
                )
            elif (q := _qos_breach(ep)) is not None:
                out.append(q)
    return out


def breaches(nodes: Iterable[str], mode: str, endpoints: Sequence[Endpoint]) -> list[str]:
    """Every breach of the contract by the given nodes, in their order."""
    if mode not in wiring.MODES:
        raise wiring.WiringError(f"unknown graph mode {mode!r}; modes: {wiring.MODES}")
    return [b for n in nodes for b in node_breaches(n, mode, endpoints)]
