"""controller: passive / skyhook / preview (eq. 12) / static / state-space, every 1 ms."""

from __future__ import annotations

from quarter_car_sim.graph_node import GraphNode
from quarter_car_sim.params import LOOP
from quarter_car_sim.runtime.lifecycle import run_node

from .control import ControllerLoop
from .params import CONTROLLER, controller_config, load_state_space

__all__ = ["ControllerNode", "load_state_space", "main"]


class ControllerNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("controller", LOOP + CONTROLLER)
        params = controller_config(self.values)
        self.attach(ControllerLoop(params, int(self.values["watchdog_ticks"])))


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
