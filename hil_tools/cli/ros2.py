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
import sys

from hil_tools.cli.ros2_bag import add_bag_interface_verbs
from hil_tools.cli.ros2_graph import (
    FAIL,
    Sub,
    VerbError,
)
from hil_tools.cli.ros2_param import add_node_verbs, add_param_verbs
from hil_tools.cli.ros2_topic import add_topic_verbs


def add_verbs(sub: Sub[argparse.ArgumentParser]) -> None:
    """The verbs' parsers, under ros2's sub-command parser ``sub``."""
    add_topic_verbs(sub)
    add_node_verbs(sub)
    add_param_verbs(sub)
    add_bag_interface_verbs(sub)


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
