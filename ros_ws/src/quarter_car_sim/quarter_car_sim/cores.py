"""Sample-by-sample cores of the road, plant and actuator nodes (pure, no rclpy).

A core's ``step(k, ...)`` receives the inputs of sample k-1 and returns the node's output for
sample k. The nodes call exactly these functions, and so does the offline reference simulation
(:mod:`airspring_graph.reference`), which is why the graph and the reference agree to the
last bit when no sample is late.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .models import ParameterError
from .models.actuator import AirSpringGeometry, HydraulicActuator
from .models.quarter_car import QuarterCar, QuarterCarParams, StrutMode
from .models.road import Road

#: Index of the quarter-car outputs in the plant output vector (models.quarter_car.OUTPUT_NAMES)
Z_B, DZ_B, DDZ_B, Z_W, DZ_W, Z, DZ, F_W, F_STRUT = range(9)


class RoadStream:
    """Road samples by tick, generated in blocks so that any lookahead is cheap."""

    BLOCK = 1000

    def __init__(self, road: Road) -> None:
        self.road = road
        self._buf = np.zeros((0, 3))
        self._first = 0

    def samples(self, k: int, n: int = 1) -> np.ndarray:
        """Rows ``k .. k+n-1`` (shape (n, 3)); ``k`` must not go back before the last call."""
        if k < self._first:
            raise ParameterError(f"road sample {k} was already discarded")
        drop = k - self._first
        if drop > 0:
            self._buf = self._buf[min(drop, self._buf.shape[0]) :]
            self._first = k
        while self._buf.shape[0] < n:
            self._buf = np.vstack([self._buf, self.road.sample_block(self.BLOCK)])
        return self._buf[:n]


@dataclass(frozen=True)
class PlantOutput:
    y: np.ndarray  # quarter-car outputs at sample k (OUTPUT_NAMES)
    z_set: float  # rig set-point: compression [m]
    dz_set: float  # rig set-point: compression rate [m/s]


class PlantCore:
    """The virtual quarter car of the graph.

    ``x_k = Ad x_{k-1} + Bd u_{k-1}``, ``y_k = C x_k + D u_{k-1}`` with
    ``u_{k-1} = [z_R, dz_R, f]`` of sample k-1: held over the interval that ends at t_k.
    ``f`` is dF_Act of the actuator (mode ``sim``) or ``F_meas - F_0`` of the rig (``hil``).
    """

    def __init__(
        self, params: QuarterCarParams | None = None, mode: StrutMode = StrutMode.INTERNAL
    ) -> None:
        self.model = QuarterCar(params, mode)
        self.x = np.zeros(4)

    def step(self, z_r: float, dz_r: float, f: float) -> PlantOutput:
        u = np.array([z_r, dz_r, f])
        self.x = self.model.step(self.x, u)
        y = self.model.output(self.x, u)
        return PlantOutput(y=y, z_set=float(y[Z]), dz_set=float(y[DZ]))


class ActuatorCore:
    """The actuator valve node's core: command of sample k-1 in, actuator state of k out."""

    def __init__(
        self,
        geometry: AirSpringGeometry | None = None,
        ideal: bool = False,
        linear_geometry: bool = True,
    ) -> None:
        self.model = HydraulicActuator(geometry, ideal=ideal)
        self.linear_geometry = linear_geometry
        self.x = self.model.initial_state()

    def step(self, u_act: float) -> dict[str, float | bool]:
        self.x = self.model.step(self.x, u_act)
        out = self.model.output(self.x, linear_geometry=self.linear_geometry)
        return {
            "delta_f_act": out.delta_f_act,
            "y_act": out.y_act,
            "r_p1": out.r_p1,
            "r_p2": out.r_p2,
            "a_l": out.a_l,
            "saturated": out.saturated,
        }
