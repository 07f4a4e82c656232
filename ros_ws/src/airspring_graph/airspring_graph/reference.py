"""Offline reference simulation of the node graph, in one process and without ROS.

It runs the nodes' own loop cores (:mod:`hil_runtime.loopcore`, built from the same
parameter tables as the nodes by :mod:`airspring_graph.spec`) along the wiring
(:mod:`hil_runtime.wiring`), each input kept in a :class:`~hil_runtime.ticks.TickInput`
as in the nodes: every node computes sample k from its inputs' samples k-1, the values of
sample -1 being the inputs' initial ones. With no late sample, the node graph must reproduce
these arrays exactly (the tests require 1e-9).

Usage::

    cfg = GraphConfig(road="bump", controller="preview", mode="hil")
    ref = simulate(cfg, n_ticks=2000)
    ref["quarter_car/state"]["ddz_b"]      # body acceleration, shape (2001,)
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Mapping
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_runtime import wiring
from hil_runtime.loopcore import LoopCore
from hil_runtime.params import Value, parse_schedule
from hil_runtime.ticks import Selected
from quarter_car_sim.models import ParameterError
from quarter_car_sim.models.actuator import AirSpringGeometry
from quarter_car_sim.models.air_spring import ThermoParams
from quarter_car_sim.models.quarter_car import QuarterCarParams
from quarter_car_sim.models.road import BumpSpec, SweepSpec
from quarter_car_sim.params import actuator_config, bump_config, plant_config, sweep_config
from suspension_controller.control import ControllerLoop, ControllerParams
from suspension_controller.params import controller_config
from test_rig_bridge.params import rig_config
from test_rig_bridge.rig import RigParams

from . import spec

#: The simulated samples of one topic: ``tick`` and every scalar field, shape (n,).
TopicArrays = dict[str, npt.NDArray[Any]]


class GraphConfig:
    """What a run of the graph is made of: every node's parameters, resolved by the tables.

    Parameters
    ----------
    road, controller, mode, seed, ideal_actuator : optional
        Shortcuts for ``road_preview.road``, ``controller.controller``, ``plant.mode``,
        ``road_preview.seed`` and ``actuator_valve.ideal``.
    controller_params : ControllerParams, optional
        A controller given as an object (a design's gains, a state-space controller) instead of
        the controller node's parameters; it is what the controller node would run.
    nodes : mapping, optional
        Any other node parameters, ``{node: {parameter: value}}`` as in a scenario file.
    """

    def __init__(
        self,
        road: str | None = None,
        controller: str | None = None,
        mode: str | None = None,
        seed: int | None = None,
        ideal_actuator: bool | None = None,
        controller_params: ControllerParams | None = None,
        nodes: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> None:
        given: dict[str, dict[str, Any]] = {n: dict(p) for n, p in (nodes or {}).items()}
        for node, name, value in (
            ("road_preview", "road", road),
            ("controller", "controller", controller),
            ("plant", "mode", mode),
            ("road_preview", "seed", seed),
            ("actuator_valve", "ideal", ideal_actuator),
        ):
            if value is not None:
                given.setdefault(node, {})[name] = value
        self.params: dict[str, dict[str, Value]] = spec.resolve_graph(given)
        self.controller_params = controller_params

    # --- the model objects, built as the nodes build them ----------------------------------
    def _v(self, node: str, name: str) -> Value:
        return self.params[node][name]

    @property
    def mode(self) -> str:
        return str(self._v("plant", "mode"))

    @property
    def road(self) -> str:
        return str(self._v("road_preview", "road"))

    @property
    def seed(self) -> int:
        return int(self._v("road_preview", "seed"))

    @property
    def speed_mps(self) -> float:
        return float(self._v("road_preview", "speed_mps"))

    @property
    def iso_class(self) -> str:
        return str(self._v("road_preview", "iso_class"))

    @property
    def csv_path(self) -> str:
        return str(self._v("road_preview", "csv_path"))

    @property
    def bump(self) -> BumpSpec:
        return bump_config(self.params["road_preview"])

    @property
    def sweep(self) -> SweepSpec:
        return sweep_config(self.params["road_preview"])

    @property
    def quarter_car(self) -> QuarterCarParams:
        return plant_config(self.params["plant"])[0]

    @property
    def ideal_actuator(self) -> bool:
        return actuator_config(self.params["actuator_valve"]).ideal

    @property
    def g_act(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        return actuator_config(self.params["actuator_valve"]).g_act

    @property
    def linear_geometry(self) -> bool:
        return actuator_config(self.params["actuator_valve"]).linear_geometry

    @property
    def geometry(self) -> AirSpringGeometry:
        return actuator_config(self.params["actuator_valve"]).geometry

    @cached_property
    def _rig(self) -> Any:
        v = self.params["bridge"]
        return rig_config(v, int(v["watchdog_ticks"]))

    @property
    def rig(self) -> RigParams:
        return self._rig.rig  # type: ignore[no-any-return]

    @property
    def link_latency_ticks(self) -> int:
        """The rig link's latency budget [samples] (0: the virtual rig, no link)."""
        return int(self._rig.latency_ticks)

    @property
    def thermo(self) -> ThermoParams:
        return self._rig.thermo  # type: ignore[no-any-return]

    def control(self) -> ControllerParams:
        """The controller the controller node runs."""
        if self.controller_params is not None:
            return self.controller_params
        return controller_config(self.params["controller"])

    def loops(self) -> dict[str, LoopCore]:
        """A fresh loop core of every node, as the nodes build them."""
        out = {
            n: spec.build_loop(n, self.params[n]) for n in wiring.NODE_NAMES if n != "controller"
        }
        watchdog = int(self.params["controller"]["watchdog_ticks"])
        out["controller"] = ControllerLoop(self.control(), watchdog)
        return out


def simulate(cfg: GraphConfig, n_ticks: int) -> dict[str, TopicArrays]:
    """Samples 0 .. n_ticks of every loop topic, as the graph would publish them.

    Returns ``{topic: {"tick": ..., field: ...}}`` with every scalar field of the topic's
    message (sequences, the road's preview arrays, are left out).

    In the reference no sample is ever late, so what a node selects for sample k-1 is the
    value its input published for k-1, with age 0 (``TickInput.select`` in the node gives the
    same when nothing is late; the tests compare the two).
    """
    if n_ticks < 0:
        raise ParameterError("n_ticks must be >= 0")
    loops = cfg.loops()
    # each reader's current input, and who reads each topic with which conversion
    held: dict[str, dict[str, Selected[Any]]] = {}
    readers: dict[str, list[tuple[dict[str, Selected[Any]], Any]]] = {
        lk.topic: [] for lk in wiring.LOOP
    }
    for node, core in loops.items():
        held[node] = {i.topic: Selected(i.initial, -1, 0) for i in core.inputs}
        for inp in core.inputs:
            readers[inp.topic].append((held[node], inp.convert))
    rows: dict[str, list[dict[str, Any]]] = {lk.topic: [] for lk in wiring.LOOP}
    views: dict[str, Any] = {}
    schedules = {
        node: parse_schedule(
            str(cfg.params[node]["schedule"]), spec.table(node, cfg.params[node]), node
        )
        for node in loops
    }
    retunes = {node: sched for node, sched in schedules.items() if sched}
    steps = [(held[node], core.compute) for node, core in loops.items()]
    for k in range(n_ticks + 1):
        if retunes:  # a node's scheduled changes apply before it computes k, as in the node
            _retune(loops, retunes, k)
        # every node computes k from the samples k-1 (in the graph: in parallel)
        published = [compute(k, inputs) for inputs, compute in steps]
        for out in published:
            for topic, fields in out.items():
                rows[topic].append(fields)
                view = views.get(topic)
                if view is None:  # the message's fields as a named tuple, as in a node
                    make: Any = namedtuple  # fields known at run time only (mypy: a literal)
                    view = views[topic] = make("Msg", ["tick", *fields])._make
                msg = view((k, *fields.values()))
                for inputs, convert in readers[topic]:
                    inputs[topic] = Selected(convert(msg), k, 0)
        for core in loops.values():
            if core.pending_events:
                core.take_events()
    return {topic: _arrays(r) for topic, r in rows.items()}


def _retune(loops: dict[str, LoopCore], schedules: dict[str, Any], k: int) -> None:
    for node, sched in schedules.items():
        for name, value in sched.get(k, ()):
            loops[node].retune(name, value)


def _arrays(rows: list[dict[str, Any]]) -> TopicArrays:
    out: TopicArrays = {"tick": np.arange(len(rows))}
    if rows:
        for name, value in rows[0].items():
            if not isinstance(value, (list, tuple)):
                out[name] = np.array([r[name] for r in rows])
    return out
