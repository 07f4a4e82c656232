"""bridge: the test rig. Takes the compression set-point, returns the measured axial force.

Here the rig is virtual (:mod:`test_rig_bridge.rig`, run by :class:`~test_rig_bridge.loop.
BridgeLoop`); a bridge to a real machine keeps this node's topics and replaces that core by
the machine's I/O.
"""

from __future__ import annotations

from typing import Any

from std_msgs.msg import Bool

from quarter_car_sim.graph_node import GraphNode
from quarter_car_sim.params import LOOP
from quarter_car_sim.runtime.lifecycle import run_node

from .loop import BridgeLoop, RigBackend, UdpRig
from .params import BRIDGE, RigConfig, rig_config
from .remote import RemoteRig
from .rig_link import load_key


class BridgeNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("bridge", LOOP + BRIDGE)
        v = self.values
        cfg = rig_config(v, int(v["watchdog_ticks"]))
        self.remote: RemoteRig | None = None
        backend = self._udp(cfg) if v["rig_backend"] == "udp" else None
        self.loop = BridgeLoop(cfg, backend)
        self.attach(self.loop)
        self.add_aux_subscription(Bool, "rig/estop", self._on_estop)

    def _udp(self, cfg: RigConfig) -> RigBackend:
        v = self.values
        key = load_key(str(v["rig_key_file"]))
        self.remote = RemoteRig(
            key,
            (str(v["rig_address"]), int(v["rig_port"])),
            self.clock_mode == "realtime",
            float(v["rig_reply_timeout_ms"]) * 1e-3,
            int(v["rig_retries"]),
        )
        self.remote.connect()
        self.get_logger().info(f"rig link open to {v['rig_address']}:{v['rig_port']}")
        return UdpRig(self.remote, cfg, round(float(v["rig_link_timeout_ms"])))

    def _on_estop(self, msg: Bool) -> None:
        if msg.data:
            self.loop.estop = True

    def extra_timing(self) -> dict[str, Any]:
        return self.loop.backend.values()

    def destroy_node(self) -> None:
        if self.remote is not None:
            self.remote.close()  # BYE: the rig goes to its safe state
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(BridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
