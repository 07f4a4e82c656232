"""The ``ros2 topic`` verbs: list, info, echo, hz, bw, pub (:mod:`hil_tools.cli.ros2`)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from contextlib import suppress
from typing import Any

from hil_tools.cli.ros2_graph import (
    Sub,
    VerbError,
    full_name,
    graph_node,
    message_class,
    settle,
    spin_option,
    topic_type,
)


# ------------------------------------------------------------------------------ message text
def _value_yaml(v: Any, indent: int) -> list[str]:
    pad = "  " * indent
    if hasattr(v, "get_fields_and_field_types"):
        out = []
        for f in v.get_fields_and_field_types():
            fv = getattr(v, f)
            if hasattr(fv, "get_fields_and_field_types"):
                out.append(f"{pad}{f}:")
                out += _value_yaml(fv, indent + 1)
            elif _is_seq(fv):
                out.append(f"{pad}{f}:" + ("" if len(fv) else " []"))
                for item in fv:
                    if hasattr(item, "get_fields_and_field_types"):
                        sub = _value_yaml(item, indent + 2)
                        out.append(f"{pad}- " + sub[0].lstrip())
                        out += sub[1:]
                    else:
                        out.append(f"{pad}- {_scalar(item)}")
            else:
                out.append(f"{pad}{f}: {_scalar(fv)}")
        return out
    return [f"{pad}{_scalar(v)}"]


def _is_seq(v: Any) -> bool:
    return not isinstance(v, str | bytes) and hasattr(v, "__len__") and hasattr(v, "__iter__")


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            repr(v) if math.isfinite(v) else (".nan" if v != v else ("-.inf" if v < 0 else ".inf"))
        )
    if isinstance(v, str):
        return f"'{v}'"
    if hasattr(v, "item"):
        return _scalar(v.item())
    return str(v)


def message_yaml(msg: Any) -> str:
    """The message as ros2 topic echo prints it (YAML, fields in declaration order)."""
    return "\n".join(_value_yaml(msg, 0))


def _flat(msg: Any) -> list[str]:
    out: list[str] = []
    for f in msg.get_fields_and_field_types():
        v = getattr(msg, f)
        if hasattr(v, "get_fields_and_field_types"):
            out += _flat(v)
        elif _is_seq(v):
            for item in v:
                out += _flat(item) if hasattr(item, "get_fields_and_field_types") else [str(item)]
        else:
            out.append(str(v))
    return out


def _field(msg: Any, path: str) -> Any:
    v = msg
    for part in path.split("."):
        if not hasattr(v, "get_fields_and_field_types") or part not in (
            v.get_fields_and_field_types()
        ):
            raise VerbError(f"Invalid field '{path}': '{part}' is not a field of the message")
        v = getattr(v, part)
    return v


# ------------------------------------------------------------------------------------- topic
def topic_list(a: argparse.Namespace) -> int:
    with graph_node() as node:
        settle(node, a.spin_time)
        for name, types in sorted(node.get_topic_names_and_types()):
            print(f"{name} [{', '.join(types)}]" if a.show_types else name)
    return 0


def _qos_lines(q: Any) -> list[str]:
    def dur(d: Any) -> str:
        ns = d.nanoseconds
        return "Infinite" if ns >= 2**63 - 1 or ns == 0x7FFFFFFFFFFFFFFF else f"{ns} nanoseconds"

    return [
        "QoS profile:",
        f"  Reliability: {q.reliability.name}",
        f"  History (Depth): {q.history.name} ({q.depth})",
        f"  Durability: {q.durability.name}",
        f"  Lifespan: {dur(q.lifespan)}",
        f"  Deadline: {dur(q.deadline)}",
        f"  Liveliness: {q.liveliness.name}",
        f"  Liveliness lease duration: {dur(q.liveliness_lease_duration)}",
    ]


def topic_info(a: argparse.Namespace) -> int:
    with graph_node() as node:
        t = topic_type(node, a.topic_name, a.spin_time)
        topic = full_name(a.topic_name)
        # every endpoint of the topic, not only the first seen: a writer if there is one, then
        # until the graph is stable
        settle(node, a.spin_time, lambda: node.count_publishers(topic) > 0)
        settle(node, a.spin_time)
        pubs = node.get_publishers_info_by_topic(topic)
        subs = [s for s in node.get_subscriptions_info_by_topic(topic)]
        print(f"Type: {t}")
        for label, eps, kind in (
            ("Publisher", pubs, "PUBLISHER"),
            ("Subscription", subs, "SUBSCRIPTION"),
        ):
            if a.verbose:
                print("")
            print(f"{label} count: {len(eps)}")
            if not a.verbose:
                continue
            for ep in eps:
                gid = ".".join(f"{b:02x}" for b in ep.endpoint_gid)
                print("")
                print(f"Node name: {ep.node_name}")
                print(f"Node namespace: {ep.node_namespace}")
                print(f"Topic type: {ep.topic_type}")
                print(f"Endpoint type: {kind}")
                print(f"GID: {gid}")
                print("\n".join(_qos_lines(ep.qos_profile)))
    return 0


def _volatile_qos() -> Any:
    """The loop's QoS, but VOLATILE: a transient-local writer (the loop's) hands a late reader
    no history, so the first report is not a burst of old samples."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from hil_runtime.qos import LOOP_QOS

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=LOOP_QOS.depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def _subscribe_loop(
    node: Any, topic: str, msg_type: str, raw: bool, handle: Callable[[Any, dict[str, Any]], bool]
) -> None:
    """Take every message of ``topic`` into ``handle(msg, info)`` until it returns False."""
    from rclpy.qos import qos_profile_sensor_data

    from hil_runtime.waitloop import WaitLoop, Watched

    pubs = node.get_publishers_info_by_topic(topic)
    reliable = any(p.qos_profile.reliability.name == "RELIABLE" for p in pubs) or not pubs
    qos = _volatile_qos() if reliable else qos_profile_sensor_data
    stop = {"v": False}

    def on(m: Any, info: dict[str, Any]) -> None:
        if not stop["v"] and not handle(m, info):
            stop["v"] = True

    sub = node.create_subscription(message_class(msg_type), topic, lambda _m: None, qos, raw=raw)
    loop = WaitLoop(node, [Watched(sub, on, raw)])
    while loop.ok() and not stop["v"]:
        loop.wait(100_000_000)


def topic_echo(a: argparse.Namespace) -> int:
    from rclpy.serialization import deserialize_message

    with graph_node() as node:
        topic = full_name(a.topic_name)
        t = a.message_type or topic_type(node, topic, a.spin_time)
        cls = message_class(t)
        count = {"n": 0}

        def show(data: Any, _info: dict[str, Any]) -> bool:
            msg = deserialize_message(data, cls)
            val = _field(msg, a.field) if a.field else msg
            if a.csv:
                print(
                    ",".join(_flat(val)) if hasattr(val, "get_fields_and_field_types") else str(val)
                )
            else:
                print(
                    message_yaml(val)
                    if hasattr(val, "get_fields_and_field_types")
                    else _scalar(val)
                )
                print("---")
            sys.stdout.flush()
            count["n"] += 1
            return not a.once and (a.times is None or count["n"] < a.times)

        with suppress(KeyboardInterrupt):
            _subscribe_loop(node, topic, t, True, show)
    return 0


def topic_hz(a: argparse.Namespace) -> int:
    with graph_node() as node:
        topic = full_name(a.topic_name)
        t = topic_type(node, topic, a.spin_time)
        stamps: list[int] = []
        printed = {"n": 0, "next": 0.0}

        warm = Warmup()

        def tick(_data: Any, info: dict[str, Any]) -> bool:
            if warm.skip(int(info["received_timestamp"])):
                return True
            stamps.append(int(info["received_timestamp"]))
            if len(stamps) > a.window:
                del stamps[: len(stamps) - a.window]
            now = time.monotonic()
            if printed["next"] == 0.0:
                printed["next"] = now + 1.0
            if now >= printed["next"] and len(stamps) > 1:
                printed["next"] = now + 1.0
                print(hz_text(stamps))
                sys.stdout.flush()
                printed["n"] += 1
            return a.reports is None or printed["n"] < a.reports

        with suppress(KeyboardInterrupt):
            _subscribe_loop(node, topic, t, True, tick)
    return 0


class Warmup:
    """``hz`` and ``bw`` count from ``WARMUP_NS`` after the first sample on: a reliable
    transient-local writer (every loop topic) sometimes hands a new volatile reader part of
    its history at once (Fast DDS; seen here as 850 samples in the first instants), which is
    not the topic's rate."""

    WARMUP_NS = 300_000_000

    def __init__(self) -> None:
        self.first: int | None = None

    def skip(self, received_ns: int) -> bool:
        if self.first is None:
            self.first = received_ns
        return received_ns - self.first < self.WARMUP_NS


def hz_text(stamps_ns: list[int]) -> str:
    """ros2 topic hz's report of the receive times ``stamps_ns``.

    The rate is the reciprocal of the topic's period, the median of the intervals between
    arrivals that are not part of a burst (at least half the 75th percentile), not of the
    mean: a window that starts while a writer catches up after a stall holds the burst of its
    backlog (intervals of a few microseconds) without the stall itself, and its mean read
    1 340 Hz on a 1 kHz topic (issue 23). min, max and std dev are of every interval, as
    ros2 topic hz's."""
    import numpy as np

    d = np.diff(np.asarray(stamps_ns, dtype=np.float64)) * 1e-9
    steady = d[d >= 0.5 * float(np.percentile(d, 75))]
    med = float(np.median(steady)) if steady.size else 0.0
    rate = 1.0 / med if med > 0 else 0.0
    return (
        f"average rate: {rate:.3f}\n"
        f"\tmin: {d.min():.3f}s max: {d.max():.3f}s std dev: {d.std():.5f}s window: {d.size + 1}"
    )


def _size(n: float) -> str:
    for unit, div in (("MB", 1e6), ("KB", 1e3)):
        if n >= div:
            return f"{n / div:.2f} {unit}"
    return f"{n:.0f} B"


def topic_bw(a: argparse.Namespace) -> int:
    with graph_node() as node:
        topic = full_name(a.topic_name)
        t = topic_type(node, topic, a.spin_time)
        print(f"Subscribed to [{topic}]")
        rx: list[tuple[int, int]] = []
        state = {"next": 0.0, "n": 0}

        warm = Warmup()

        def on(data: Any, info: dict[str, Any]) -> bool:
            if warm.skip(int(info["received_timestamp"])):
                return True
            rx.append((int(info["received_timestamp"]), len(data)))
            if len(rx) > a.window:
                del rx[: len(rx) - a.window]
            now = time.monotonic()
            if state["next"] == 0.0:
                state["next"] = now + 1.0
            if now >= state["next"] and len(rx) > 1:
                state["next"] = now + 1.0
                span = (rx[-1][0] - rx[0][0]) * 1e-9
                sizes = [s for _, s in rx]
                bw = sum(sizes[1:]) / span if span > 0 else 0.0
                print(
                    f"{_size(bw)}/s from {len(rx)} messages\n\tMessage size mean: "
                    f"{_size(sum(sizes) / len(sizes))} min: {_size(min(sizes))} "
                    f"max: {_size(max(sizes))}"
                )
                sys.stdout.flush()
                state["n"] += 1
            return a.reports is None or state["n"] < a.reports

        with suppress(KeyboardInterrupt):
            _subscribe_loop(node, topic, t, True, on)
    return 0


def _set_fields(msg: Any, values: dict[str, Any]) -> None:
    fields = msg.get_fields_and_field_types()
    for k, v in values.items():
        if k not in fields:
            raise VerbError(f"Failed to populate field: '{type(msg).__name__}' has no field '{k}'")
        cur = getattr(msg, k)
        if isinstance(v, dict):
            _set_fields(cur, v)
        else:
            setattr(msg, k, type(cur)(v) if isinstance(cur, bool | int | float | str) else v)


def topic_pub(a: argparse.Namespace) -> int:
    import rclpy
    import yaml

    with graph_node() as node:
        cls = message_class(a.message_type)
        msg = cls()
        values = yaml.safe_load(a.values) if a.values else {}
        if not isinstance(values, dict):
            raise VerbError("The passed value needs to be a dictionary in YAML format")
        _set_fields(msg, values)
        from hil_runtime.qos import EVENT_QOS

        pub = node.create_publisher(cls, full_name(a.topic_name), EVENT_QOS)
        print("publisher: beginning loop")
        n = 0
        period = 1.0 / a.rate
        settle(node, a.spin_time, lambda: pub.get_subscription_count() > 0)
        try:
            while True:
                n += 1
                print(f"publishing #{n}: {msg}\n")
                sys.stdout.flush()
                pub.publish(msg)
                if a.once or (a.times is not None and n >= a.times):
                    break
                rclpy.spin_once(node, timeout_sec=period)
        except KeyboardInterrupt:
            pass
        # let the last sample reach its subscribers before the publisher goes
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    return 0


def add_topic_verbs(sub: Sub[argparse.ArgumentParser]) -> None:
    topic = sub.add_parser("topic", help="Various topic related sub-commands")
    ts = topic.add_subparsers(dest="verb", metavar="Call `ros2 topic <command> -h`")
    p = ts.add_parser("list", help="Output a list of available topics")
    p.add_argument("-t", "--show-types", action="store_true")
    spin_option(p, 3.0)
    p.set_defaults(func=topic_list)
    p = ts.add_parser("info", help="Print information about a topic")
    p.add_argument("topic_name")
    p.add_argument("-v", "--verbose", action="store_true")
    spin_option(p)
    p.set_defaults(func=topic_info)
    p = ts.add_parser("echo", help="Output messages from a topic")
    p.add_argument("topic_name")
    p.add_argument("message_type", nargs="?")
    p.add_argument("--once", action="store_true")
    p.add_argument("--times", type=int, help="exit after N messages (ros2cli's --times)")
    p.add_argument("--field")
    p.add_argument("--csv", action="store_true")
    spin_option(p)
    p.set_defaults(func=topic_echo)
    for verb, func, text in (
        ("hz", topic_hz, "Print the average publishing rate to screen"),
        ("bw", topic_bw, "Display bandwidth used by topic"),
    ):
        p = ts.add_parser(verb, help=text)
        p.add_argument("topic_name")
        p.add_argument("--window", "-w", type=int, default=10_000)
        p.add_argument("--reports", type=int, help="exit after N reports (one a second)")
        spin_option(p)
        p.set_defaults(func=func)
    p = ts.add_parser("pub", help="Publish a message to a topic")
    p.add_argument("topic_name")
    p.add_argument("message_type")
    p.add_argument("values", nargs="?", default="{}")
    p.add_argument("-r", "--rate", type=float, default=1.0)
    g = p.add_mutually_exclusive_group()
    g.add_argument("-1", "--once", action="store_true")
    g.add_argument("-t", "--times", type=int)
    spin_option(p)
    p.set_defaults(func=topic_pub)
