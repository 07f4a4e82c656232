"""plant: the virtual quarter car; publishes its state and the rig's compression set-point.

With ``test_signal`` set, the component test of :class:`~quarter_car_sim.cores.ComponentTestLoop`
runs in its place (same topics): ``ros2 run quarter_car_sim plant --ros-args -p
test_signal:=sine_grid -p mode:=hil``, or ``ros2 run quarter_car_sim component_test`` (the same
node, sine dwells by default)."""

from __future__ import annotations

import time
from typing import Any

from hil_runtime.diagnostics import histogram_values
from hil_runtime.graph_node import GraphNode
from hil_runtime.lifecycle import run_node
from hil_runtime.params import LOOP
from hil_runtime.ticks import Histogram

from ..cores import plant_loop
from ..models.quarter_car import StrutMode
from ..params import PLANT


class PlantNode(GraphNode):
    """In ``hil`` mode the plant also measures the loop latency: from its set-point k to the
    rig's force k+1 that answers it, both ends on this process's clock (the wall time of the
    publish and of the arrival; the rig feedback is taken on arrival for that)."""

    def __init__(self) -> None:
        super().__init__("plant", LOOP + PLANT)
        core = plant_loop(self.values)  # the quarter car, or a component test in its place
        self.hil = core.mode is not StrutMode.INTERNAL
        self._cmd_sent: dict[int, float] = {}
        self.loop_latency = Histogram()
        self.attach(core, {"rig/feedback": self._on_feedback} if self.hil else None)

    def _on_feedback(self, m: Any) -> None:
        sent = self._cmd_sent.pop(m.tick - 1, None)
        if sent is not None:
            self.loop_latency.add(time.monotonic() - sent)

    def on_published(self, k: int, held: bool) -> None:
        if self.hil and not held:
            self._cmd_sent[k] = time.monotonic()
            self._cmd_sent.pop(k - 1000, None)  # answers that never came

    def extra_timing(self) -> dict[str, Any]:
        if not self.hil or not self.loop_latency.n:
            return {}
        return histogram_values("loop_latency", self.loop_latency)


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, args)


def component_test_main(args: list[str] | None = None) -> int:
    """``component_test``: the plant's node with a component test as its default (its node
    name stays ``plant``: it takes the plant's place in the wiring)."""
    import sys

    argv = list(sys.argv[1:] if args is None else args)
    defaults = ["-p", "test_signal:=sine_grid", "-p", "mode:=hil"]
    if "--ros-args" in argv:
        i = argv.index("--ros-args") + 1
        argv[i:i] = defaults  # the caller's own -p after ours win
    else:
        argv += ["--ros-args", *defaults]
    return run_node(PlantNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
