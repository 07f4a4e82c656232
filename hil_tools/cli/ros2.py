"""The ros2 verbs an operator types, for a ROS 2 Jazzy installed from the PyPI wheels (which has
no ros2cli): ``topic``, ``node``, ``param``, ``bag info`` and ``interface show``, written on
rclpy and rosbags with ros2cli's names, options, output format and exit codes.

``tools/ros2cli/ros2`` (on PATH through env.sh where the real ros2cli is absent) keeps ``run``
to itself and hands every other verb to :func:`main`. Without ros2cli's daemon each command
discovers the graph itself: it waits until the graph has been stable for a moment
(``--spin-time``, default 1 s at most).

Fidelity notes: the output lines are ros2cli Jazzy's; ``topic hz`` measures the receive times
stamped by the middleware (``received_timestamp``) of raw (serialized) messages, so it keeps up
with a 1 kHz topic; ``topic echo`` prints YAML from the message's own field list.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from hil_tools.run.ros_values import param_value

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
def _node(name: str = "_ros2cli") -> Iterator[Any]:
    import rclpy

    rclpy.init(args=[])
    node = rclpy.create_node(f"{name}_{int(time.time() * 1000) % 1_000_000}")
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _settle(node: Any, spin_time: float, until: Callable[[], bool] | None = None) -> None:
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


def _fq(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def _own(node: Any) -> set[str]:
    return {f"/{node.get_name()}"}


def _topic_type(node: Any, topic: str, spin_time: float) -> str:
    topic = _fq(topic)
    found: dict[str, list[str]] = {}

    def seen() -> bool:
        found.update(dict(node.get_topic_names_and_types()))
        return topic in found

    _settle(node, spin_time, seen)
    if topic not in found:
        raise VerbError(f"Unknown topic '{topic}'")
    return str(found[topic][0])


def _message_class(msg_type: str) -> Any:
    import importlib

    pkg, kind, name = msg_type.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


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
    with _node() as node:
        _settle(node, a.spin_time)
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
    with _node() as node:
        t = _topic_type(node, a.topic_name, a.spin_time)
        topic = _fq(a.topic_name)
        # every endpoint of the topic, not only the first seen: a writer if there is one, then
        # until the graph is stable
        _settle(node, a.spin_time, lambda: node.count_publishers(topic) > 0)
        _settle(node, a.spin_time)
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

    sub = node.create_subscription(_message_class(msg_type), topic, lambda _m: None, qos, raw=raw)
    loop = WaitLoop(node, [Watched(sub, on, raw)])
    while loop.ok() and not stop["v"]:
        loop.wait(100_000_000)


def topic_echo(a: argparse.Namespace) -> int:
    from rclpy.serialization import deserialize_message

    with _node() as node:
        topic = _fq(a.topic_name)
        t = a.message_type or _topic_type(node, topic, a.spin_time)
        cls = _message_class(t)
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
    with _node() as node:
        topic = _fq(a.topic_name)
        t = _topic_type(node, topic, a.spin_time)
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
    with _node() as node:
        topic = _fq(a.topic_name)
        t = _topic_type(node, topic, a.spin_time)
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

    with _node() as node:
        cls = _message_class(a.message_type)
        msg = cls()
        values = yaml.safe_load(a.values) if a.values else {}
        if not isinstance(values, dict):
            raise VerbError("The passed value needs to be a dictionary in YAML format")
        _set_fields(msg, values)
        from hil_runtime.qos import EVENT_QOS

        pub = node.create_publisher(cls, _fq(a.topic_name), EVENT_QOS)
        print("publisher: beginning loop")
        n = 0
        period = 1.0 / a.rate
        _settle(node, a.spin_time, lambda: pub.get_subscription_count() > 0)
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


# -------------------------------------------------------------------------------------- node
#: how long a list waits for the nodes a joined run's manifest names, at the least [s]
EXPECTED_WAIT_S = 15.0


def _expected_nodes() -> tuple[str, set[str]]:
    """The run this shell joined (``AIRSPRING_RUN``, set by ``env.sh RUN_DIR`` and
    ``scripts/attach``) and the ROS nodes its manifest names (empty when none)."""
    run = os.environ.get("AIRSPRING_RUN", "")
    if not run:
        return "", set()
    try:
        manifest = json.loads((Path(run) / "manifest.json").read_text(encoding="utf-8"))
        return run, {str(n) for n in manifest.get("ros_nodes", [])}
    except (OSError, ValueError, AttributeError):
        return run, set()


def node_list(a: argparse.Namespace) -> int:
    run, expected = _expected_nodes()
    wait = a.spin_time if a.spin_time is not None else EXPECTED_WAIT_S if expected else 3.0
    with _node() as node:

        def names() -> list[str]:
            return sorted(
                (ns.rstrip("/") + "/" + n) for n, ns in node.get_node_names_and_namespaces()
            )

        if expected:  # every node of the joined run, or the time runs out
            _settle(node, wait, lambda: expected <= set(names()))
        else:
            _settle(node, wait)
        own = _own(node)
        seen = names()
        for n in seen:
            if n not in own:
                print(n)
    missing = sorted(expected - set(seen))
    if missing:
        raise VerbError(
            f"not seen within {wait:g} s: {', '.join(missing)} "
            f"(the nodes of run {run}, as its manifest names them)"
        )
    return 0


def _split(fq: str) -> tuple[str, str]:
    fq = _fq(fq)
    ns, _, name = fq.rpartition("/")
    return name, ns or "/"


def node_info(a: argparse.Namespace) -> int:
    with _node() as node:
        name, ns = _split(a.node_name)
        _settle(node, a.spin_time, lambda: (name, ns) in node.get_node_names_and_namespaces())
        if (name, ns) not in node.get_node_names_and_namespaces():
            raise VerbError(f"Unable to find node '{_fq(a.node_name)}'")
        _settle(node, a.spin_time)  # all of the node's endpoints
        print(_fq(a.node_name))
        groups: tuple[tuple[str, list[tuple[str, list[str]]]], ...] = (
            ("Subscribers", node.get_subscriber_names_and_types_by_node(name, ns)),
            ("Publishers", node.get_publisher_names_and_types_by_node(name, ns)),
            ("Service Servers", node.get_service_names_and_types_by_node(name, ns)),
            ("Service Clients", node.get_client_names_and_types_by_node(name, ns)),
            ("Action Servers", []),
            ("Action Clients", []),
        )
        for label, items in groups:
            print(f"  {label}:")
            for t, types in sorted(items):
                print(f"    {t}: {', '.join(types)}")
    return 0


# ------------------------------------------------------------------------------------- param
_TYPE_NAMES = {
    1: "boolean",
    2: "integer",
    3: "double",
    4: "string",
    5: "byte array",
    6: "boolean array",
    7: "integer array",
    8: "double array",
    9: "string array",
}
_VALUE_LABEL = {
    1: "Boolean",
    2: "Integer",
    3: "Double",
    4: "String",
    5: "Byte array",
    6: "Boolean values",
    7: "Integer values",
    8: "Double values",
    9: "String values",
}


@contextmanager
def _param_client(a: argparse.Namespace) -> Iterator[tuple[Any, Any]]:
    from rclpy.parameter_client import AsyncParameterClient

    with _node() as node:
        target = _fq(a.node_name)
        name, ns = _split(target)
        _settle(node, a.spin_time, lambda: (name, ns) in node.get_node_names_and_namespaces())
        if (name, ns) not in node.get_node_names_and_namespaces():
            raise VerbError("Node not found")
        client = AsyncParameterClient(node, target)
        if not client.wait_for_services(timeout_sec=max(a.spin_time, 2.0)):
            raise VerbError(
                f"Wait for service timed out waiting for parameter services for node {target}"
            )
        yield node, client


def _call(node: Any, future: Any, what: str) -> Any:
    import rclpy

    rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
    if not future.done() or future.result() is None:
        raise VerbError(f"Exception while calling service of node '{what}'")
    return future.result()


def _names(node: Any, client: Any, a: argparse.Namespace) -> list[str]:
    res = _call(node, client.list_parameters(), a.node_name)
    return sorted(res.result.names)


def param_list(a: argparse.Namespace) -> int:
    if a.node_name is None:
        with _node() as node:
            _settle(node, a.spin_time)
            targets = sorted(
                ns.rstrip("/") + "/" + n
                for n, ns in node.get_node_names_and_namespaces()
                if ns.rstrip("/") + "/" + n not in _own(node)
            )
    else:
        targets = [_fq(a.node_name)]
    for t in targets:
        a.node_name = t
        try:
            with _param_client(a) as (node, client):
                names = _names(node, client, a)
        except VerbError:
            if len(targets) == 1:
                raise
            continue
        print(f"{t}:")
        for n in names:
            print(f"  {n}")
    return 0


def param_get(a: argparse.Namespace) -> int:
    with _param_client(a) as (node, client):
        res = _call(node, client.get_parameters([a.parameter_name]), a.node_name)
        if not res.values or res.values[0].type == 0:
            print("Parameter not set.")
            return FAIL
        v = res.values[0]
        val = param_value(v)
        print(f"{_VALUE_LABEL[v.type]} value is: {val}")
    return 0


def _parse_value(text: str) -> Any:
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def param_set(a: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    with _param_client(a) as (node, client):
        value = _parse_value(a.value)
        res = _call(
            node, client.set_parameters([Parameter(a.parameter_name, value=value)]), a.node_name
        )
        r = res.results[0]
        if r.successful:
            print("Set parameter successful" + (f": {r.reason}" if r.reason else ""))
            return 0
        print(f"Setting parameter failed: {r.reason}" if r.reason else "Setting parameter failed")
        return FAIL


def param_describe(a: argparse.Namespace) -> int:
    with _param_client(a) as (node, client):
        res = _call(node, client.describe_parameters(list(a.parameter_names)), a.node_name)
        for d in res.descriptors:
            print(f"Parameter name: {d.name}")
            print(f"  Type: {_TYPE_NAMES.get(d.type, 'not set')}")
            if d.description:
                print(f"  Description: {d.description}")
            print("  Constraints:")
            if d.read_only:
                print("    Read only: true")
            if d.dynamic_typing:
                print("    Dynamic typing: true")
            for r in d.floating_point_range:
                print(f"    Min value: {r.from_value}\n    Max value: {r.to_value}")
                if r.step:
                    print(f"    Step: {r.step}")
            for r in d.integer_range:
                print(f"    Min value: {r.from_value}\n    Max value: {r.to_value}")
                if r.step:
                    print(f"    Step: {r.step}")
            if d.additional_constraints:
                print(f"    Additional constraints: {d.additional_constraints}")
    return 0


def param_dump(a: argparse.Namespace) -> int:
    import yaml

    with _param_client(a) as (node, client):
        names = _names(node, client, a)
        res = _call(node, client.get_parameters(names), a.node_name)
        params = {n: param_value(v) for n, v in zip(names, res.values, strict=True)}
        print(
            yaml.safe_dump(
                {_fq(a.node_name): {"ros__parameters": params}},
                default_flow_style=False,
                sort_keys=True,
            ),
            end="",
        )
    return 0


# ----------------------------------------------------------------------------- bag, interface
def _human(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.1f} {unit}"
        size /= 1024
    return f"{n} B"


def _stamp(ns: int) -> str:
    t = time.gmtime(ns // 1_000_000_000)
    return (
        f"{time.strftime('%b %e %Y %H:%M:%S', t)}.{(ns // 1_000_000) % 1000:03d} ({ns / 1e9:.9f})"
    )


def bag_info(a: argparse.Namespace) -> int:
    import yaml

    bag = Path(a.bag_path)
    meta_file = bag / "metadata.yaml"
    if not meta_file.is_file():
        raise VerbError(
            f"[ERROR] [rosbag2_storage]: No storage could be initialized from the "
            f"inputs (no metadata.yaml in {bag})"
        )
    meta = yaml.safe_load(meta_file.read_text())["rosbag2_bagfile_information"]
    files = [f["path"] if isinstance(f, dict) else f for f in meta.get("files", [])] or meta.get(
        "relative_file_paths", []
    )
    size = sum((bag / f).stat().st_size for f in files if (bag / f).exists())
    start = int(meta["starting_time"]["nanoseconds_since_epoch"])
    dur = int(meta["duration"]["nanoseconds"])
    topics = meta.get("topics_with_message_count", [])
    pad = " " * 19
    print("")
    print(f"Files:             {files[0] if files else ''}")
    for f in files[1:]:
        print(f"{pad}{f}")
    print(f"Bag size:          {_human(size)}")
    print(f"Storage id:        {meta.get('storage_identifier', '')}")
    print(f"ROS Distro:        {meta.get('ros_distro', 'jazzy')}")
    print(f"Duration:          {dur / 1e9:.9f}s")
    print(f"Start:             {_stamp(start)}")
    print(f"End:               {_stamp(start + dur)}")
    print(f"Messages:          {meta.get('message_count', 0)}")
    for i, t in enumerate(topics):
        md = t["topic_metadata"]
        line = (
            f"Topic: {md['name']} | Type: {md['type']} | Count: {t['message_count']} | "
            f"Serialization Format: {md.get('serialization_format', 'cdr')}"
        )
        print(("Topic information: " if i == 0 else pad) + line)
    print("Service:           0")
    print("Service information: ")
    return 0


def _interface_file(name: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    parts = name.split("/")
    if len(parts) != 3:
        raise VerbError(f"Invalid name '{name}': expected <package>/<msg|srv|action>/<Type>")
    pkg, kind, typ = parts
    try:
        share = Path(get_package_share_directory(pkg))
    except PackageNotFoundError:
        raise VerbError(f"Unknown package '{pkg}'") from None
    f = share / kind / f"{typ}.{kind}"
    if not f.is_file():
        raise VerbError(f"Could not find the interface '{f}'")
    return f


_BUILTIN = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}


def _expand(name: str, depth: int) -> list[str]:
    out = []
    pkg = name.split("/")[0]
    for line in _interface_file(name).read_text().splitlines():
        out.append("\t" * depth + line)
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        typ = body.split()[0].split("[")[0].split("<")[0]
        if typ in _BUILTIN or "=" in body:
            continue
        full = typ if "/" in typ else f"{pkg}/{typ}"
        if full.count("/") == 1:
            full = full.replace("/", "/msg/")
        if full == "Header" or typ == "Header":
            full = "std_msgs/msg/Header"
        out += _expand(full, depth + 1)
    return out


def interface_show(a: argparse.Namespace) -> int:
    print("\n".join(_expand(a.type, 0)))
    return 0


# ------------------------------------------------------------------------------------ parser
def _spin(p: argparse.ArgumentParser, default: float | None = 5.0) -> None:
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


def add_verbs(sub: Sub[argparse.ArgumentParser]) -> None:
    """The verbs' parsers, under ros2's sub-command parser ``sub``."""
    _add_topic(sub)
    _add_node(sub)
    _add_param(sub)
    _add_bag_interface(sub)


def _add_topic(sub: Sub[argparse.ArgumentParser]) -> None:
    topic = sub.add_parser("topic", help="Various topic related sub-commands")
    ts = topic.add_subparsers(dest="verb", metavar="Call `ros2 topic <command> -h`")
    p = ts.add_parser("list", help="Output a list of available topics")
    p.add_argument("-t", "--show-types", action="store_true")
    _spin(p, 3.0)
    p.set_defaults(func=topic_list)
    p = ts.add_parser("info", help="Print information about a topic")
    p.add_argument("topic_name")
    p.add_argument("-v", "--verbose", action="store_true")
    _spin(p)
    p.set_defaults(func=topic_info)
    p = ts.add_parser("echo", help="Output messages from a topic")
    p.add_argument("topic_name")
    p.add_argument("message_type", nargs="?")
    p.add_argument("--once", action="store_true")
    p.add_argument("--times", type=int, help="exit after N messages (ros2cli's --times)")
    p.add_argument("--field")
    p.add_argument("--csv", action="store_true")
    _spin(p)
    p.set_defaults(func=topic_echo)
    for verb, func, text in (
        ("hz", topic_hz, "Print the average publishing rate to screen"),
        ("bw", topic_bw, "Display bandwidth used by topic"),
    ):
        p = ts.add_parser(verb, help=text)
        p.add_argument("topic_name")
        p.add_argument("--window", "-w", type=int, default=10_000)
        p.add_argument("--reports", type=int, help="exit after N reports (one a second)")
        _spin(p)
        p.set_defaults(func=func)
    p = ts.add_parser("pub", help="Publish a message to a topic")
    p.add_argument("topic_name")
    p.add_argument("message_type")
    p.add_argument("values", nargs="?", default="{}")
    p.add_argument("-r", "--rate", type=float, default=1.0)
    g = p.add_mutually_exclusive_group()
    g.add_argument("-1", "--once", action="store_true")
    g.add_argument("-t", "--times", type=int)
    _spin(p)
    p.set_defaults(func=topic_pub)


def _add_node(sub: Sub[argparse.ArgumentParser]) -> None:
    node = sub.add_parser("node", help="Various node related sub-commands")
    ns = node.add_subparsers(dest="verb", metavar="Call `ros2 node <command> -h`")
    p = ns.add_parser(
        "list",
        help="Output a list of available nodes (in a shell that joined a run: waits up to "
        f"{EXPECTED_WAIT_S:.0f} s, or --spin-time, for every node of its manifest)",
    )
    _spin(p, None)
    p.set_defaults(func=node_list)
    p = ns.add_parser("info", help="Output information about a node")
    p.add_argument("node_name")
    _spin(p)
    p.set_defaults(func=node_info)


def _add_param(sub: Sub[argparse.ArgumentParser]) -> None:
    param = sub.add_parser("param", help="Various param related sub-commands")
    ps = param.add_subparsers(dest="verb", metavar="Call `ros2 param <command> -h`")
    p = ps.add_parser("list", help="Output a list of available parameters")
    p.add_argument("node_name", nargs="?")
    _spin(p)
    p.set_defaults(func=param_list)
    p = ps.add_parser("get", help="Get parameter")
    p.add_argument("node_name")
    p.add_argument("parameter_name")
    _spin(p)
    p.set_defaults(func=param_get)
    p = ps.add_parser("set", help="Set parameter")
    p.add_argument("node_name")
    p.add_argument("parameter_name")
    p.add_argument("value")
    _spin(p)
    p.set_defaults(func=param_set)
    p = ps.add_parser("describe", help="Show descriptive information about declared parameters")
    p.add_argument("node_name")
    p.add_argument("parameter_names", nargs="+")
    _spin(p)
    p.set_defaults(func=param_describe)
    p = ps.add_parser("dump", help="Show all of the parameters of a node in a YAML file format")
    p.add_argument("node_name")
    _spin(p)
    p.set_defaults(func=param_dump)


def _add_bag_interface(sub: Sub[argparse.ArgumentParser]) -> None:
    bag = sub.add_parser("bag", help="Various rosbag related sub-commands")
    bs = bag.add_subparsers(dest="verb", metavar="Call `ros2 bag <command> -h`")
    p = bs.add_parser("info", help="Print information about a bag to the screen")
    p.add_argument("bag_path")
    p.set_defaults(func=bag_info)

    itf = sub.add_parser("interface", help="Show information about ROS interfaces")
    its = itf.add_subparsers(dest="verb", metavar="Call `ros2 interface <command> -h`")
    p = its.add_parser("show", help="Output the interface definition")
    p.add_argument("type")
    p.set_defaults(func=interface_show)


def run_verb(args: argparse.Namespace) -> int:
    """Run the verb ``args`` selected; errors go to stderr with exit code 1."""
    func = getattr(args, "func", None)
    if func is None:
        print(f"ros2 {args.command}: a sub-command is required (-h for the list)", file=sys.stderr)
        return 2
    try:
        return int(func(args))
    except VerbError as exc:
        print(str(exc), file=sys.stderr)
        return FAIL
    except KeyboardInterrupt:
        return 0
