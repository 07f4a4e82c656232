"""The ``ros2 node`` and ``ros2 param`` verbs: node list and info; param list, get, set,
describe, dump (:mod:`hil_tools.cli.ros2`)."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hil_tools.cli.ros2_graph import (
    FAIL,
    Sub,
    VerbError,
    full_name,
    graph_node,
    own_names,
    settle,
    spin_option,
)
from hil_tools.run.ros_values import param_value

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
    with graph_node() as node:

        def names() -> list[str]:
            return sorted(
                (ns.rstrip("/") + "/" + n) for n, ns in node.get_node_names_and_namespaces()
            )

        if expected:  # every node of the joined run, or the time runs out
            settle(node, wait, lambda: expected <= set(names()))
        else:
            settle(node, wait)
        own = own_names(node)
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
    fq = full_name(fq)
    ns, _, name = fq.rpartition("/")
    return name, ns or "/"


def node_info(a: argparse.Namespace) -> int:
    with graph_node() as node:
        name, ns = _split(a.node_name)
        settle(node, a.spin_time, lambda: (name, ns) in node.get_node_names_and_namespaces())
        if (name, ns) not in node.get_node_names_and_namespaces():
            raise VerbError(f"Unable to find node '{full_name(a.node_name)}'")
        settle(node, a.spin_time)  # all of the node's endpoints
        print(full_name(a.node_name))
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

    with graph_node() as node:
        target = full_name(a.node_name)
        name, ns = _split(target)
        settle(node, a.spin_time, lambda: (name, ns) in node.get_node_names_and_namespaces())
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
        with graph_node() as node:
            settle(node, a.spin_time)
            targets = sorted(
                ns.rstrip("/") + "/" + n
                for n, ns in node.get_node_names_and_namespaces()
                if ns.rstrip("/") + "/" + n not in own_names(node)
            )
    else:
        targets = [full_name(a.node_name)]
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
                {full_name(a.node_name): {"ros__parameters": params}},
                default_flow_style=False,
                sort_keys=True,
            ),
            end="",
        )
    return 0


def add_node_verbs(sub: Sub[argparse.ArgumentParser]) -> None:
    node = sub.add_parser("node", help="Various node related sub-commands")
    ns = node.add_subparsers(dest="verb", metavar="Call `ros2 node <command> -h`")
    p = ns.add_parser(
        "list",
        help="Output a list of available nodes (in a shell that joined a run: waits up to "
        f"{EXPECTED_WAIT_S:.0f} s, or --spin-time, for every node of its manifest)",
    )
    spin_option(p, None)
    p.set_defaults(func=node_list)
    p = ns.add_parser("info", help="Output information about a node")
    p.add_argument("node_name")
    spin_option(p)
    p.set_defaults(func=node_info)


def add_param_verbs(sub: Sub[argparse.ArgumentParser]) -> None:
    param = sub.add_parser("param", help="Various param related sub-commands")
    ps = param.add_subparsers(dest="verb", metavar="Call `ros2 param <command> -h`")
    p = ps.add_parser("list", help="Output a list of available parameters")
    p.add_argument("node_name", nargs="?")
    spin_option(p)
    p.set_defaults(func=param_list)
    p = ps.add_parser("get", help="Get parameter")
    p.add_argument("node_name")
    p.add_argument("parameter_name")
    spin_option(p)
    p.set_defaults(func=param_get)
    p = ps.add_parser("set", help="Set parameter")
    p.add_argument("node_name")
    p.add_argument("parameter_name")
    p.add_argument("value")
    spin_option(p)
    p.set_defaults(func=param_set)
    p = ps.add_parser("describe", help="Show descriptive information about declared parameters")
    p.add_argument("node_name")
    p.add_argument("parameter_names", nargs="+")
    spin_option(p)
    p.set_defaults(func=param_describe)
    p = ps.add_parser("dump", help="Show all of the parameters of a node in a YAML file format")
    p.add_argument("node_name")
    spin_option(p)
    p.set_defaults(func=param_dump)
