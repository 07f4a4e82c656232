"""The offline reference of a scenario: the same discrete system, without ROS."""

from __future__ import annotations

from airspring_graph.reference import GraphConfig
from hil_runtime.wiring import NODE_NAMES
from hil_tools.run.scenario import Scenario


def graph_config(sc: Scenario) -> GraphConfig:
    """GraphConfig equal to what the nodes build from the scenario's parameters (the same
    parameter tables resolve both)."""
    return GraphConfig(nodes={n: sc.node_parameters(n) for n in NODE_NAMES})
