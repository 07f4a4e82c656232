"""The events a loop node reports (each once per key, on ``events``)."""

from __future__ import annotations

from typing import Any

from .loopcore import Event, Level


def missing(topic: str, timeout_s: Any) -> Event:
    return Event(
        f"missing:{topic}",
        Level.WARN,
        f"input '{topic}' silent for {timeout_s} s while this node waited (awake); continuing "
        "without it",
    )


def catching_up(late_ns: int) -> Event:
    return Event(
        "catching_up",
        Level.WARN,
        f"{late_ns * 1e-6:.1f} ms behind the wall clock: computing the missed samples "
        "without publishing them (counted as dropped_outputs)",
    )


def undecodable(topic: str, exc: Exception) -> Event:
    return Event(
        f"undecodable:{topic}", Level.ERROR, f"dropped an undecodable message on '{topic}': {exc}"
    )


def foreign_writer(topic: str, why: str) -> Event:
    return Event(
        f"foreign_writer:{topic}",
        Level.ERROR,
        f"input '{topic}' refused: {why}; the run cannot be trusted",
    )


def writer_names(node: Any, topic: str) -> str:
    """The nodes that publish ``topic`` (from the ROS graph), for a message."""
    infos = node.get_publishers_info_by_topic(node.resolve_topic_name(topic))
    return ", ".join(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)


def param_set(name: str, value: Any, tick: int, source: str) -> Event:
    """A tunable parameter took a new value from sample ``tick`` on."""
    return Event(
        f"param_set:{name}@{tick}",
        Level.OK,
        f"parameter {name} = {value!r} from sample {tick} on ({source})",
        {"parameter": name, "value": value, "source": source},
    )
