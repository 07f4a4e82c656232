"""Sample-by-sample cores of the road, plant and actuator nodes (pure, no rclpy).

The model cores (:class:`RoadStream`, :class:`PlantCore`, :class:`ActuatorCore`) step one
model; the loop cores (:class:`RoadLoop`, :class:`PlantLoop`, :class:`ActuatorLoop`) are the
nodes' whole per-sample logic (:mod:`hil_runtime.loopcore`), run by the ROS nodes and by
the offline reference alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from operator import attrgetter
from typing import Any, NamedTuple

import numpy as np

from hil_runtime.loopcore import (
    Fields,
    InputSpec,
    Level,
    LoopCore,
    LoopStatus,
    all_finite,
    guard_status,
)
from hil_runtime.ticks import Selected

from .models import SAMPLE_TIME_S, ParameterError
from .models.actuator import (
    G_ACT_DEN,
    G_ACT_NUM,
    ActuatorOutput,
    AirSpringGeometry,
    HydraulicActuator,
)
from .models.linear import AffineMap
from .models.quarter_car import OUTPUT_NAMES, QuarterCar, QuarterCarParams, StrutMode
from .models.road import Road

#: The fields of quarter_car/state: the quarter car's outputs, by name and in order (a test
#: checks them against the message definition).
STATE_FIELDS: tuple[str, ...] = OUTPUT_NAMES
_Z, _DZ = OUTPUT_NAMES.index("z"), OUTPUT_NAMES.index("dz")


class RoadStream:
    """Road samples by tick, generated in blocks so that any lookahead is cheap.

    The samples are kept as three plain-float columns (z_R, dz_R, ddz_R): the 1 ms path
    indexes and slices lists, it does not convert numpy rows per sample."""

    BLOCK = 100  # small blocks: generating one is a stall of the real-time loop

    def __init__(self, road: Road) -> None:
        self.road = road
        self.z: list[float] = []
        self.dz: list[float] = []
        self.ddz: list[float] = []
        self._first = 0  # the tick of z[0]

    def at(self, k: int, n: int = 1) -> int:
        """Make ticks ``k .. k+n-1`` available; their index in the columns is the return
        value. ``k`` must not go back before the last call."""
        if k < self._first:
            raise ParameterError(f"road sample {k} was already discarded")
        i = k - self._first
        if i >= self.BLOCK:  # drop what is behind, a block at a time
            del self.z[:i], self.dz[:i], self.ddz[:i]
            self._first, i = k, 0
        while len(self.z) < i + n:
            block = self.road.sample_block(self.BLOCK)
            self.z += block[:, 0].tolist()
            self.dz += block[:, 1].tolist()
            self.ddz += block[:, 2].tolist()
        return i

    def samples(self, k: int, n: int = 1) -> np.ndarray:
        """Rows ``k .. k+n-1`` (shape (n, 3)); ``k`` must not go back before the last call."""
        i = self.at(k, n)
        return np.array([self.z[i : i + n], self.dz[i : i + n], self.ddz[i : i + n]]).T


class PlantOutput(NamedTuple):
    y: tuple[float, ...]  # quarter-car outputs at sample k (OUTPUT_NAMES)
    z_set: float  # rig set-point: compression [m]
    dz_set: float  # rig set-point: compression rate [m/s]


class PlantCore:
    """The virtual quarter car of the graph.

    ``x_k = Ad x_{k-1} + Bd [r_mid, f_{k-1}]``, ``y_k = C x_k + D [r_k, f_{k-1}]``: over the
    interval that ends at t_k the road is held at the mean ``r_mid`` of its values at t_{k-1}
    and t_k (a hold of z_R, dz_R at either end would shift the road by half a sample against
    the wheel), and the outputs, F_W among them, combine the state and the road of the same
    instant t_k. ``f`` is dF_Act of the actuator (mode ``sim``) or ``F_meas - F_0`` of the rig
    (``hil``), held over the interval. The maps are the model's ``(Ad, Bd)`` and ``(C, D)`` in
    plain floats (:class:`~quarter_car_sim.models.linear.AffineMap`); the state is a tuple.
    """

    def __init__(
        self, params: QuarterCarParams | None = None, mode: StrutMode = StrutMode.INTERNAL
    ) -> None:
        self.model = QuarterCar(params, mode)
        m = self.model
        self._map = AffineMap(m.ad, m.bd, m.c, m.d)
        self.x: tuple[float, ...] = self._map.zero_state()

    def step(
        self, road_prev: tuple[float, float], road_now: tuple[float, float], f: float
    ) -> PlantOutput:
        """One sample: ``road_prev`` = (z_R, dz_R) at t_{k-1}, ``road_now`` at t_k."""
        (z0, dz0), (z1, dz1) = road_prev, road_now
        x = self.x = self._map.step(*self.x, 0.5 * (z0 + z1), 0.5 * (dz0 + dz1), f)
        y = self._map.output(*x, z1, dz1, f)
        return PlantOutput(y, y[_Z], y[_DZ])


class ActuatorCore:
    """The actuator model stepped once per sample: command of sample k-1 in, state of k out.

    ``G_Act``'s ``(Ad, Bd)`` and ``Cd`` in plain floats
    (:class:`~quarter_car_sim.models.linear.AffineMap`); the state is a tuple."""

    def __init__(
        self,
        geometry: AirSpringGeometry | None = None,
        ideal: bool = False,
        linear_geometry: bool = True,
        g_act: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
    ) -> None:
        self.model = HydraulicActuator(geometry, ideal=ideal, g_act=g_act or (G_ACT_NUM, G_ACT_DEN))
        self.linear_geometry = linear_geometry
        m = self.model
        self._map = AffineMap(m.ad, m.bd, m.cd[:1])
        self.x: tuple[float, ...] = self._map.zero_state()

    def step(self, u_act: float) -> ActuatorOutput:
        x = self.x = self._map.step(*self.x, u_act)
        (force,) = self._map.output(*x, 0.0)
        return self.model.output_of_force(force, self.linear_geometry)


# --- the loop cores of this package's nodes (hil_runtime.loopcore) -------------------------
class RoadLoop(LoopCore):
    """road_preview: the road now and ``preview_ticks`` samples ahead; no inputs."""

    def __init__(self, road: Road, preview_ticks: int = 0, dt: float = SAMPLE_TIME_S) -> None:
        super().__init__()
        self.stream = RoadStream(road)
        self.preview_ticks = preview_ticks
        self.dt = dt

    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        s, p = self.stream, self.preview_ticks
        i = s.at(k, max(2, 1 + p))
        z, dz = s.z, s.dz
        fields: Fields = {
            "z_r": z[i],
            "dz_r": dz[i],
            "ddz_r": s.ddz[i],
            "z_r_next": z[i + 1],
            "dz_r_next": dz[i + 1],
            "preview_dt": 0.0,
        }
        if p:
            fields["preview_dt"] = self.dt
            fields["z_r_ahead"] = z[i + 1 : i + 1 + p]
            fields["dz_r_ahead"] = dz[i + 1 : i + 1 + p]
            fields["ddz_r_ahead"] = s.ddz[i + 1 : i + 1 + p]
        return {"road/preview": fields}


class PlantLoop(LoopCore):
    """plant: the quarter car, its state and the rig's compression set-point.

    The strut force input is dF_Act of the actuator (``sim``) or ``F_meas - F_0`` of the rig
    (``hil``). A non-finite input is replaced by 0 and reported.
    """

    def __init__(self, params: QuarterCarParams, mode: StrutMode) -> None:
        super().__init__()
        self.core = PlantCore(params, mode)
        self.mode = mode
        road = InputSpec(
            "road/preview",
            (0.0, 0.0, 0.0, 0.0),
            attrgetter("z_r", "dz_r", "z_r_next", "dz_r_next"),
        )
        if mode is StrutMode.INTERNAL:
            force = InputSpec("actuator/state", 0.0, lambda m: m.delta_f_act)
        else:
            force = InputSpec("rig/feedback", 0.0, lambda m: m.f_meas - m.f_static)
        self.force_topic = force.topic
        self.inputs = (road, force)

    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        road = inputs["road/preview"].value
        f = inputs[self.force_topic].value
        if not all_finite((*road, f)):
            self.report("invalid_input", Level.ERROR, "non-finite road or force input; using 0")
            road = tuple(v if math.isfinite(v) else 0.0 for v in road)
            f = f if math.isfinite(f) else 0.0
        z_r, dz_r, z_r_next, dz_r_next = road
        out = self.core.step((z_r, dz_r), (z_r_next, dz_r_next), f)
        state = dict(zip(STATE_FIELDS, out.y, strict=True))
        return {
            "quarter_car/state": state,
            "rig/command": {"z_set": out.z_set, "dz_set": out.dz_set},
        }


class ComponentTestLoop(LoopCore):
    """plant's slot in a component test: drives the rig with a test program
    (:mod:`quarter_car_sim.excitation`) instead of the quarter car.

    It reads and publishes what the plant does (same topics, so the wiring, the recorder and
    the controller's and the rig's safety are the loop's): ``rig/command`` is the program's
    compression and rate; ``quarter_car/state`` holds the same compression as the wheel's
    travel with the body still (``z = z_W``, as on a single-axis machine) and the rig's
    measured force ``F - F_0`` as ``f_strut``; every other field is 0. After the program ends
    the compression stays where the program left it (its offset)."""

    def __init__(self, program: Any) -> None:
        super().__init__()
        self.program = program
        self.mode = StrutMode.EXTERNAL
        road = InputSpec("road/preview", 0.0, lambda m: m.z_r)
        self.force_topic = "rig/feedback"
        self.inputs = (road, InputSpec(self.force_topic, 0.0, lambda m: m.f_meas - m.f_static))
        self._idx = {name: i for i, name in enumerate(STATE_FIELDS)}

    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        z, dz = self.program.value(k)
        f = inputs[self.force_topic].value
        state = dict.fromkeys(STATE_FIELDS, 0.0)
        state.update(z_w=z, dz_w=dz, z=z, dz=dz, f_strut=float(f) if math.isfinite(f) else 0.0)
        return {"quarter_car/state": state, "rig/command": {"z_set": z, "dz_set": dz}}


class ActuatorLoop(LoopCore):
    """actuator_valve: G_Act and the chain of Fig. 5, behind its own watchdog.

    The command is used only when it is at most ``watchdog_ticks`` samples old, finite and
    reported OK by the controller; otherwise the valve gets u = 0 and the status says why.
    """

    def __init__(
        self,
        geometry: AirSpringGeometry | None = None,
        ideal: bool = False,
        linear_geometry: bool = True,
        watchdog_ticks: int = 20,
        g_act: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
    ) -> None:
        super().__init__()
        self.core = ActuatorCore(
            geometry, ideal=ideal, linear_geometry=linear_geometry, g_act=g_act
        )
        self.watchdog_ticks = watchdog_ticks
        self.inputs = (
            InputSpec("actuator/command", (0.0, int(LoopStatus.OK)), attrgetter("u_act", "status")),
        )

    def compute(self, k: int, inputs: Mapping[str, Selected[Any]]) -> dict[str, Fields]:
        sel = inputs["actuator/command"]
        u, upstream = sel.value
        status = guard_status(sel.age, self.watchdog_ticks, math.isfinite(u))
        if status is LoopStatus.WATCHDOG:
            self.report(
                "watchdog",
                Level.ERROR,
                f"actuator command {sel.age} samples old (limit "
                f"{self.watchdog_ticks}): valve to u = 0",
                age=sel.age,
            )
        elif status is LoopStatus.INVALID_INPUT:
            self.report("invalid_input", Level.ERROR, "non-finite actuator command: valve to u = 0")
        elif upstream != LoopStatus.OK:
            status = LoopStatus(upstream)  # the controller's own watchdog / invalid input
        d_f, y, r1, r2, a_l, sat = self.core.step(u if status is LoopStatus.OK else 0.0)
        return {
            "actuator/state": {
                "delta_f_act": d_f,
                "y_act": y,
                "r_p1": r1,
                "r_p2": r2,
                "a_l": a_l,
                "saturated": sat,
                "status": int(status),
            }
        }


def plant_loop(v: Mapping[str, Any]) -> PlantLoop | ComponentTestLoop:
    """The core of the plant's slot for its resolved parameters ``v``: the quarter car, or a
    component test (``test_signal``; it needs the rig: ``mode`` hil)."""
    from .params import plant_config, test_program

    program = test_program(v)
    if program is None:
        return PlantLoop(*plant_config(v))
    if str(v["mode"]) != "hil":
        raise ParameterError("a component test (test_signal) drives the rig: it needs mode hil")
    return ComponentTestLoop(program)
