"""road_preview: publishes z_R, dz_R, ddz_R (and optionally the samples ahead) every 1 ms."""

from __future__ import annotations

from airspring_msgs.msg import RoadPreview

from ..cores import RoadStream
from ..graph_node import GraphNode, run_node
from ..models.road import ROAD_TYPES, BumpSpec, SweepSpec, make_road


class RoadPreviewNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("road_preview")
        road = self.declare_str("road", "stochastic", "road excitation", choices=ROAD_TYPES)
        seed = self.declare_int(
            "seed", 0, "seed of the white noise of stochastic roads", "", 0, 2**31 - 1
        )
        speed = self.declare_float(
            "speed_mps", 100 / 3.6, "driving speed (iso8608)", "m/s", 0.1, 100.0
        )
        iso_class = self.declare_str(
            "iso_class", "B", "ISO 8608 road class", choices=tuple("ABCDEFGH")
        )
        bump = BumpSpec(
            length_m=self.declare_float("bump_length_m", 1.0, "bump length", "m", 0.01, 100.0),
            height_m=self.declare_float("bump_height_m", 0.05, "bump height", "m", 0.0, 0.5),
            speed_mps=self.declare_float(
                "bump_speed_mps", 10 / 3.6, "speed over the bump", "m/s", 0.1, 100.0
            ),
            start_s=self.declare_float(
                "bump_start_s", 0.5, "time the wheel reaches the bump", "s", 0.0, 1e6
            ),
        )
        sweep = SweepSpec(
            amplitude_m=self.declare_float(
                "sweep_amplitude_m", 0.005, "sweep amplitude", "m", 1e-6, 0.5
            ),
            f_start_hz=self.declare_float(
                "sweep_f_start_hz", 0.5, "sweep start frequency", "Hz", 0.01, 400.0
            ),
            f_end_hz=self.declare_float(
                "sweep_f_end_hz", 20.0, "sweep end frequency", "Hz", 0.01, 400.0
            ),
            duration_s=self.declare_float(
                "sweep_duration_s", 40.0, "sweep duration", "s", 0.01, 1e6
            ),
        )
        csv_path = self.declare_str("csv_path", "", "road profile CSV (road: csv)")
        self.preview_ticks = self.declare_int(
            "preview_ticks", 0, "samples ahead sent in the *_ahead arrays", "samples", 0, 5000
        )
        self.stream = RoadStream(
            make_road(
                road,
                seed=seed,
                iso_class=iso_class,
                speed_mps=speed,
                bump=bump,
                sweep=sweep,
                csv_path=csv_path,
            )
        )
        self.pub = self.create_loop_publisher(RoadPreview, "road/preview")

    def compute(self, k: int) -> None:
        rows = self.stream.samples(k, 1 + self.preview_ticks)
        z_r, dz_r, ddz_r = (float(v) for v in rows[0])
        if self.preview_ticks:
            self.pub.publish(
                k,
                z_r=z_r,
                dz_r=dz_r,
                ddz_r=ddz_r,
                preview_dt=self.dt,
                z_r_ahead=rows[1:, 0].tolist(),
                dz_r_ahead=rows[1:, 1].tolist(),
                ddz_r_ahead=rows[1:, 2].tolist(),
            )
        else:
            self.pub.publish(k, z_r=z_r, dz_r=dz_r, ddz_r=ddz_r, preview_dt=0.0)


def main(args: list[str] | None = None) -> int:
    return run_node(RoadPreviewNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
