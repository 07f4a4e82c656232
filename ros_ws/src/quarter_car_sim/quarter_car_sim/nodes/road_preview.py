"""road_preview: publishes z_R, dz_R, ddz_R (and optionally the samples ahead) every 1 ms."""

from __future__ import annotations

from hil_runtime.graph_node import GraphNode
from hil_runtime.lifecycle import run_node
from hil_runtime.params import LOOP

from ..cores import RoadLoop
from ..params import ROAD, road_config


class RoadPreviewNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("road_preview", LOOP + ROAD)
        self.attach(RoadLoop(road_config(self.values), int(self.values["preview_ticks"])))


def main(args: list[str] | None = None) -> int:
    return run_node(RoadPreviewNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
