"""The recorder's start-up check: the run starts only when every loop topic has its one
publisher and all its subscribers matched and every node keeps its topic contract, or fails
naming what is missing when ``wait_timeout_s`` ends (docs, "Troubleshooting")."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import rclpy
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from . import contract, wiring
from .cdr import LOOP_TOPICS

if TYPE_CHECKING:
    from .sim_clock import SimClockNode


# -------------------------------------------------------------------------------- start-up
def contract_breaches(node: SimClockNode) -> list[str]:
    """Each loop node's topics, types and QoS as discovery shows them, against the wiring
    (one process per node: a lab's own executable may stand for any node)."""
    if node.local_loop:  # composed: the toolkit's own nodes, in this process
        return []
    eps: list[contract.Endpoint] = []
    for topic in (*wiring.LINKS, contract.CLOCK_TOPIC):
        name = "/" + topic.lstrip("/")
        for kind, infos in (
            (contract.PUBLISHER, node.get_publishers_info_by_topic(name)),
            (contract.SUBSCRIPTION, node.get_subscriptions_info_by_topic(name)),
        ):
            eps += [
                contract.Endpoint(
                    i.node_name,
                    contract.topic_key(name),
                    i.topic_type,
                    kind,
                    i.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                    i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                )
                for i in infos
            ]
    return contract.breaches(wiring.NODE_NAMES, node.mode, eps)


def missing_matches(node: SimClockNode) -> list[str]:
    missing = contract_breaches(node)
    exp = wiring.expected_subscribers(node.mode)
    if node.local_loop:  # every reader is in the process: none through the middleware
        exp = dict.fromkeys(exp, 0)
    for topic, _ in LOOP_TOPICS:
        n = node.count_publishers(topic)
        if n < 1:
            missing.append(f"publisher of {topic}")
        elif n > 1:
            missing.append(f"one publisher of {topic} (there are {n})")
        n = node.count_subscribers(topic)
        if n < exp[topic]:
            missing.append(f"subscribers of {topic} ({n}/{exp[topic]})")
    n = node.count_subscribers("/clock")
    if n < exp["/clock"]:
        missing.append(f"subscribers of /clock ({n}/{exp['/clock']})")
    # matched at the DDS level too: each loop publisher must see our reader
    for topic, w in node.loop_subs.items():
        if w.subscription.get_publisher_count() < 1:
            missing.append(f"recorder matched to {topic}")
    return missing


def wait_for_graph(node: SimClockNode) -> bool:
    deadline = time.monotonic() + node.wait_timeout_s
    while rclpy.ok(context=node.context):
        missing = missing_matches(node)
        if not missing:
            time.sleep(0.2)  # let the last discovery messages settle on every side
            if not missing_matches(node):
                return True
        if time.monotonic() > deadline:
            node.get_logger().error(
                f"graph not ready after {node.wait_timeout_s} s, the run not started; "
                f"missing: {'; '.join(missing)}"
            )
            node.status = "graph_not_ready: " + "; ".join(missing)
            return False
        time.sleep(0.05)
    return False
