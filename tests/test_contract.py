"""A loop node's topic contract (issue 36), without a graph: what each node owes the graph,
and each breach named in one line: a missing endpoint, a wrong type, a wrong QoS."""

from __future__ import annotations

import pytest

from hil_runtime import contract, wiring
from hil_runtime.contract import PUBLISHER, SUBSCRIPTION, Endpoint


def _kept(node: str, mode: str) -> list[Endpoint]:
    return [Endpoint(node, t, m, k, True, True) for k, t, m in contract.owed(node, mode)]


@pytest.mark.parametrize("mode", wiring.MODES)
def test_the_graphs_own_endpoints_keep_the_contract(mode: str) -> None:
    eps = [e for n in wiring.NODE_NAMES for e in _kept(n, mode)]
    assert contract.breaches(wiring.NODE_NAMES, mode, eps) == []
    # what the controller owes: its output, its two inputs and the clock
    assert contract.owed("controller", mode) == [
        (PUBLISHER, "actuator/command", "airspring_msgs/msg/ActuatorCommand"),
        (SUBSCRIPTION, "road/preview", "airspring_msgs/msg/RoadPreview"),
        (SUBSCRIPTION, "quarter_car/state", "airspring_msgs/msg/QuarterCarState"),
        (SUBSCRIPTION, "/clock", "rosgraph_msgs/msg/Clock"),
    ]


def test_each_breach_is_named_with_the_node_the_topic_and_what_is_wrong() -> None:
    eps = [e for e in _kept("controller", "hil") if e.topic != "quarter_car/state"]
    eps = [
        Endpoint(e.node, e.topic, e.msg_type, e.kind, e.kind == SUBSCRIPTION, True)
        if e.topic == "actuator/command"
        else e
        for e in eps
    ]
    eps.append(Endpoint("controller", "/clock", "std_msgs/msg/Int64", SUBSCRIPTION, True, False))
    eps.append(Endpoint("plant", "quarter_car/state", "x/msg/Y", SUBSCRIPTION, True, True))
    assert contract.breaches(["controller"], "hil", eps) == [
        "controller publishes actuator/command as best effort "
        "(the loop's QoS: reliable, transient local)",
        "controller has no subscription to quarter_car/state (airspring_msgs/msg/QuarterCarState)",
        "controller subscribes to /clock as std_msgs/msg/Int64 "
        "(the loop's type: rosgraph_msgs/msg/Clock)",
    ]
    # the plant's stray endpoint is not the controller's
    assert not [b for b in contract.breaches(["controller"], "hil", eps) if "plant" in b]


def test_the_plant_reads_the_rigs_feedback_only_in_hil_and_a_bad_mode_is_refused() -> None:
    assert ("subscription", "rig/feedback") in {(k, t) for k, t, _ in contract.owed("plant", "hil")}
    assert ("subscription", "rig/feedback") not in {
        (k, t) for k, t, _ in contract.owed("plant", "sim")
    }
    assert contract.topic_key("/road/preview") == "road/preview"
    assert contract.topic_key("/clock") == "/clock"
    with pytest.raises(wiring.WiringError, match="unknown graph mode"):
        contract.breaches(["plant"], "bogus", [])
