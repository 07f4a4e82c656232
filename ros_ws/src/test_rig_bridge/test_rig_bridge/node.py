"""bridge: the test rig. Takes the compression set-point, returns the measured axial force.

Here the rig is virtual (:mod:`test_rig_bridge.rig`, run by :class:`~test_rig_bridge.loop.
BridgeLoop`); a bridge to a real machine keeps this node's topics and replaces that core by
the machine's I/O.
"""

from __future__ import annotations

from std_msgs.msg import Bool

from quarter_car_sim.graph_node import GraphNode
from quarter_car_sim.params import LOOP
from quarter_car_sim.runtime.lifecycle import run_node

from .loop import BridgeLoop
from .params import BRIDGE, rig_config


class BridgeNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("bridge", LOOP + BRIDGE)
        self.loop = BridgeLoop(rig_config(self.values, int(self.values["watchdog_ticks"])))
        self.attach(self.loop)
        self.add_aux_subscription(Bool, "rig/estop", self._on_estop)

    def _on_estop(self, msg: Bool) -> None:
        if msg.data:
            self.loop.estop = True


def main(args: list[str] | None = None) -> int:
    return run_node(BridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
