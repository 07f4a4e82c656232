"""controller: passive / skyhook / preview (eq. 12) / static / state-space, every 1 ms."""

from __future__ import annotations

from hil_runtime.graph_node import GraphNode
from hil_runtime.lifecycle import run_node
from hil_runtime.params import LOOP, ParamTable
from hil_runtime.vocabulary import ClockMode

from .control import ControllerLoop
from .params import CONTROLLER, controller_config, controller_table, load_state_space

__all__ = ["ControllerNode", "load_state_space", "main"]


class ControllerNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("controller", LOOP + CONTROLLER)
        params = controller_config(self.values)
        self.loop = ControllerLoop(params, int(self.values["watchdog_ticks"]))
        if params.plugin is not None and self.clock_mode == ClockMode.REALTIME:
            self.loop.step_budget_s = self.dt_ns * 1e-9  # a plugin's step within the period
        self.attach(self.loop)
        self._fault_logged = False

    def extend_table(self, table: ParamTable) -> ParamTable:
        """With a plugin named, its ``params.NAME`` are declared as the node's own ROS
        parameters (``ros2 param get/set`` work on them; a change is recorded as any)."""
        return LOOP + controller_table(self.given_overrides())

    def on_published(self, k: int, held: bool) -> None:
        """A law that failed: its traceback into the node's log, once (the terminal and
        status.json get the one line of the event)."""
        if self.loop.fault is not None and not self._fault_logged:
            self._fault_logged = True
            self.get_logger().error(
                f"{self.loop.law_name} failed at sample {self.loop.fault[0]}:\n"
                f"{self.loop.fault_traceback or self.loop.fault[1]}"
            )


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
