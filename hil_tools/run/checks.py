"""The scenario's checks before a run: the error every refusal raises (ScenarioError), and each
node's parameters and the combinations the run cannot honour, refused by name before anything
starts.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from airspring_graph import spec as graph_spec
from hil_runtime import wiring
from hil_runtime.vocabulary import ClockMode, RigBackend, RigServer
from quarter_car_sim.excitation import Envelope, check_program
from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError
from quarter_car_sim.params import test_program

if TYPE_CHECKING:
    from hil_tools.run.placement import Placement
    from hil_tools.run.scenario import Scenario


class ScenarioError(ValueError):
    """A scenario file or override is malformed; the message names the field."""


def validate(sc: Scenario, source: str) -> None:
    """Every node's parameters checked against its table (name, type, range) before a run."""
    own = [n for n in wiring.NODE_NAMES if sc.nodes.get(n, {}).get("executable")]
    if own and sc.compose:
        raise ScenarioError(
            f"{source}: nodes.{own[0]}.executable runs that node as a program of its own: "
            "the graph cannot be composed (set compose: false)"
        )
    if sc.bag_index == "none" and sc.clock_mode != ClockMode.LOCKSTEP:
        raise ScenarioError(
            f"{source}: field 'bag_index' none needs clock_mode lockstep (an unindexed bag must "
            "be in time order, and a real-time recorder writes a late sample after newer ones)"
        )
    for node in wiring.NODE_NAMES:
        try:
            graph_spec.resolve(node, sc.node_parameters(node))
        except ParameterError as exc:
            raise ScenarioError(f"{source}: nodes.{exc}") from None
    _check_actuator(sc, source)
    _check_controller(sc, source)
    _check_component_test(sc, source)
    _check_recorder(sc, source)
    _check_road(sc, source)
    _check_rig_server(sc, source)
    _check_lab_rig(sc, source)


def _check_lab_rig(sc: Scenario, source: str) -> None:
    """A lab's own rig (``bridge.rig_port`` given): the pre-shared key it was given must be
    named and readable, or the bridge would die at its start on an empty path."""
    bridge = graph_spec.resolve("bridge", sc.node_parameters("bridge"))
    if bridge["rig_backend"] != RigBackend.UDP or not int(bridge["rig_port"]):
        return
    key = str(bridge["rig_key_file"])
    if not key:
        raise ScenarioError(
            f"{source}: a lab's rig (nodes.bridge.rig_port {bridge['rig_port']}) needs "
            "nodes.bridge.rig_key_file, the pre-shared key its rig controller has"
        )
    if not Path(key).expanduser().is_file():
        raise ScenarioError(f"{source}: nodes.bridge.rig_key_file {key} is not a file")


def _check_rig_server(sc: Scenario, source: str) -> None:
    """``rig_server: c`` is the C example server: a rig behind the rig link, the linear
    spring, no sensor noise (what its example I/O computes)."""
    if sc.rig_server == RigServer.PYTHON:
        return
    bridge = graph_spec.resolve("bridge", sc.node_parameters("bridge"))
    why = []
    if bridge["rig_backend"] != RigBackend.UDP:
        why.append("bridge.rig_backend udp (a ...-hil-udp scenario)")
    if bridge["spring"] != "linear":
        why.append("bridge.spring linear (its example I/O is the linear spring)")
    if float(bridge["noise_std_n"]) != 0.0:
        why.append("bridge.noise_std_n 0 (its example I/O has no sensor noise)")
    if why:
        raise ScenarioError(f"{source}: field 'rig_server' c needs " + ", ".join(why))


def _check_recorder(sc: Scenario, source: str) -> None:
    """The recorder's (sim_clock's) parameters that come from the scenario, against its table:
    a duration past its range is refused here, not by the node after the graph has started."""
    try:
        graph_spec.resolve(
            "sim_clock",
            {
                "duration_s": float(sc.duration_s),
                "bag_compression": sc.bag_compression,
                "bag_index": sc.bag_index,
                "bag_split_mb": float(sc.bag_split_mb),
                "bag_split_s": float(sc.bag_split_s),
            },
        )
    except ParameterError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _check_road(sc: Scenario, source: str) -> None:
    """A road read from a file (``road: csv``) read and checked before the run, with the
    road's own message (a NaN row, a gap in time, a missing column)."""
    from quarter_car_sim.params import road_config

    v = graph_spec.resolve("road_preview", sc.node_parameters("road_preview"))
    if v["road"] != "csv":
        return
    try:
        road_config(v)
    except ParameterError as exc:
        raise ScenarioError(f"{source}: nodes.road_preview: {exc}") from None


def _check_controller(sc: Scenario, source: str) -> None:
    """The controller's law built (a plugin that cannot be imported, or whose constructor
    refuses its parameters, is refused before the run, naming it: issue 36)."""
    from suspension_controller.params import controller_config

    try:
        params = controller_config(
            graph_spec.resolve("controller", sc.node_parameters("controller"))
        )
        if params.plugin is not None:
            params.plugin.make()
    except ParameterError as exc:
        raise ScenarioError(f"{source}: nodes.controller: {exc}") from None


def _check_actuator(sc: Scenario, source: str) -> None:
    """The actuator's model built (a fitted G_Act that is not strictly proper or not stable
    is refused before the run, not when the node starts)."""
    from quarter_car_sim.models.actuator import HydraulicActuator
    from quarter_car_sim.params import actuator_config

    try:
        a = actuator_config(
            graph_spec.resolve("actuator_valve", sc.node_parameters("actuator_valve"))
        )
        HydraulicActuator(a.geometry, ideal=a.ideal, g_act=a.g_act)
    except ParameterError as exc:
        raise ScenarioError(f"{source}: nodes.actuator_valve: {exc}") from None


def _check_component_test(sc: Scenario, source: str) -> None:
    """A component test (the plant's ``test_signal``): hil mode, long enough for its program,
    and within the rig's travel, velocity and force limits, before any run starts."""
    plant = graph_spec.resolve("plant", sc.node_parameters("plant"))
    try:
        program = test_program(plant)
    except ParameterError as exc:
        raise ScenarioError(f"{source}: nodes.plant: {exc}") from None
    if program is None:
        return
    if sc.mode != "hil":
        raise ScenarioError(f"{source}: a component test (test_signal) needs mode hil")
    need = getattr(program, "n_ticks", 0)
    if need > sc.n_ticks:
        raise ScenarioError(
            f"{source}: the test program takes {need * SAMPLE_TIME_S:g} s; "
            f"duration_s is {sc.duration_s:g}"
        )
    rig = graph_spec.resolve("bridge", sc.node_parameters("bridge"))
    thermo = rig["spring"] == "thermo"
    env = Envelope(
        travel_m=float(rig["travel_limit_m"]),
        velocity_mps=float(plant["test_velocity_limit_mps"]),
        force_n=float(rig["force_limit_n"]),
        stiffness_n_per_m=float(rig["stiffness_n_per_m"])
        + (float(rig["thermo_k_fric_n_per_m"]) if thermo else 0.0),
        friction_n=float(rig["thermo_f_fric_n"]) if thermo else 0.0,
    )
    try:
        check_program(program, env)
    except ParameterError as exc:
        raise ScenarioError(f"{source}: the rig cannot run the component test: {exc}") from None


def check_executable(params: dict[str, Any], node: str, source: str) -> None:
    """``nodes.<node>.executable``: ``PACKAGE/EXECUTABLE`` of a ROS 2 node that takes the
    node's place (its topics, types and QoS: the recorder checks them at start-up)."""
    own = params.get("executable")
    if own is None:
        return
    pkg, sep, exe = str(own).partition("/") if isinstance(own, str) else ("", "", "")
    if not (sep and pkg and exe and "/" not in exe):
        raise ScenarioError(
            f"{source}: field 'nodes.{node}.executable' must be PACKAGE/EXECUTABLE, got {own!r}"
        )


#: One process per node in real time, on this many CPUs for the loop or fewer, has too little
#: headroom: on two CPUs its threads took most of both, and a slow stretch of the VM or the
#: kernel's real-time budget stalled the loop until the rig stopped itself (docs: Performance,
#: "Real time over the rig link").
HEADROOM_CPUS = 2


def headroom_warning(sc: Scenario, loop_cpus: int) -> str | None:
    """The warning a real-time run with one process per node gets before it starts on
    ``loop_cpus`` CPUs (at most :data:`HEADROOM_CPUS`), else None. Not a refusal: a lab may
    measure its own machine, and the verdict names what happens (late samples, the kernel's
    throttle, a rig that stopped itself)."""
    if sc.clock_mode != ClockMode.REALTIME or sc.compose or loop_cpus > HEADROOM_CPUS:
        return None
    link = sc.node_parameters("bridge").get("rig_backend") == RigBackend.UDP
    cpus = "1 CPU" if loop_cpus == 1 else f"{loop_cpus} CPUs"
    return (
        f"one process per node in real time on {cpus}: the graph's threads take most of the "
        "loop's CPUs (docs: Performance, 'Real time over the rig link'), so a slow stretch of "
        "the machine or the kernel's real-time budget (under SCHED_FIFO) can stall the loop"
        + (", and the rig then stops itself (STALE_COMMAND)" if link else "")
        + "; composed (compose: true, the default in real time) runs the same nodes in one "
        "process, whose loop is one thread"
    )


def run_warnings(sc: Scenario, placement: Placement) -> list[str]:
    """What a run is warned of before it starts: the loop's CPUs are the placement's, else
    those this process may run on (a container's CPU quota is not seen)."""
    n = len(placement.loop) if placement.placed else len(os.sched_getaffinity(0))
    warning = headroom_warning(sc, n)
    return [warning] if warning else []
