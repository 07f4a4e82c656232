"""Discovery and what the ros2 verbs share (:mod:`hil_tools.cli.ros2`): a node of our own
that waits for the graph to settle, names, a topic's type, a message class, the exit codes and
the ``--spin-time`` option."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

#: exit code of a command that found nothing to act on, as ros2cli's ``return 'message'``
FAIL = 1


#: a list command prints when the discovered graph has not changed for this long [s], and not
#: before MIN_DISCOVERY_S: other participants answer a newcomer's announcements one by one,
#: on a loaded machine over more than a second
STABLE_S = 1.0


MIN_DISCOVERY_S = 2.0


class VerbError(Exception):
    """A message for stderr and exit code 1, as ros2cli's commands return strings."""


# --------------------------------------------------------------------------------- discovery
@contextmanager
def graph_node(name: str = "_ros2cli") -> Iterator[Any]:
    import rclpy

    rclpy.init(args=[])
    node = rclpy.create_node(f"{name}_{int(time.time() * 1000) % 1_000_000}")
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def settle(node: Any, spin_time: float, until: Callable[[], bool] | None = None) -> None:
    """Let discovery run until the graph has been stable for :data:`STABLE_S` (or ``until``
    holds), at most ``spin_time`` seconds."""
    import rclpy

    start = time.monotonic()
    deadline = start + spin_time
    last: Any = None
    stable_since = time.monotonic()
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if until is not None and until():
            return
        topics = sorted(node.get_topic_names_and_types())
        now = (
            topics,
            sorted(node.get_node_names_and_namespaces()),
            # the endpoints come after the names: a topic is known before all its writers
            [(node.count_publishers(t), node.count_subscribers(t)) for t, _ in topics],
        )
        if now != last:
            last, stable_since = now, time.monotonic()
        elif (
            until is None
            and time.monotonic() - stable_since > STABLE_S
            and (time.monotonic() > start + MIN_DISCOVERY_S)
        ):
            return


def full_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def own_names(node: Any) -> set[str]:
    return {f"/{node.get_name()}"}


def topic_type(node: Any, topic: str, spin_time: float) -> str:
    topic = full_name(topic)
    found: dict[str, list[str]] = {}

    def seen() -> bool:
        found.update(dict(node.get_topic_names_and_types()))
        return topic in found

    settle(node, spin_time, seen)
    if topic not in found:
        raise VerbError(f"Unknown topic '{topic}'")
    return str(found[topic][0])


def message_class(msg_type: str) -> Any:
    import importlib

    pkg, kind, name = msg_type.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


# ------------------------------------------------------------------------------------ parser
def spin_option(p: argparse.ArgumentParser, default: float | None = 5.0) -> None:
    """``--spin-time``: how long discovery may take at most (a command that looks for one
    node or topic goes on as soon as it is found; a list waits until the graph is stable)."""
    p.add_argument(
        "--spin-time",
        type=float,
        default=default,
        help="Spin time in seconds to wait for discovery (no daemon here)",
    )
    p.add_argument("--no-daemon", action="store_true", help="accepted; there is no daemon")


Sub = argparse._SubParsersAction  # the type of a sub-command parser
