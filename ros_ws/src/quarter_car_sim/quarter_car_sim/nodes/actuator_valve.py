"""actuator_valve: the hydraulic actuator of the active air spring (G_Act, eq. 8, and Fig. 5)."""

from __future__ import annotations

from hil_runtime.graph_node import GraphNode
from hil_runtime.lifecycle import run_node
from hil_runtime.params import LOOP

from ..cores import ActuatorLoop
from ..params import ACTUATOR, actuator_config


class ActuatorValveNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("actuator_valve", LOOP + ACTUATOR)
        a = actuator_config(self.values)
        self.attach(
            ActuatorLoop(a.geometry, a.ideal, a.linear_geometry, int(self.values["watchdog_ticks"]))
        )


def main(args: list[str] | None = None) -> int:
    return run_node(ActuatorValveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
