"""Scenarios: what a run is made of, read from YAML or built by name (``ROAD-CONTROLLER-MODE``).

A scenario file::

    name: bump-preview-hil
    description: ...
    duration_s: 3.0          # sim time [s]
    clock_mode: lockstep     # or realtime
    mode: hil                # sim: strut force in the plant; hil: measured rig force
    seed: 0                  # white noise of stochastic roads
    transient_s: 0.0         # start of the analysis window [s]
    nodes:                   # ROS parameters per node (see docs/reference/nodes.md)
      road_preview: {road: bump}
      controller: {controller: preview}
      plant: {}
      actuator_valve: {}
      bridge: {}
    schedule:                # changes of tunable parameters (gains, u_max) during the run
      - {t: 1.5, set: {controller.k_dz_b: -2500}}

A schedule entry takes effect at the sample ``round(t / 1 ms)``, in lockstep and in real time
alike, so a tuned lockstep run stays deterministic and equal to the offline reference.

Every key is checked; an unknown or mistyped key is an error that names it.
"""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from airspring_graph import spec as graph_spec
from hil_runtime import wiring
from hil_runtime.bagwriter import COMPRESSIONS, INDEXES
from hil_runtime.cpus import CpuListError, format_cpulist, parse_cpulist
from hil_runtime.vocabulary import ClockMode, ControllerKind, RigBackend, RigServer, values
from hil_tools.run.checks import ScenarioError as ScenarioError
from hil_tools.run.checks import check_executable, validate
from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError
from quarter_car_sim.params import test_program
from suspension_controller.plugin import plugin_file

#: node name -> (package, executable), from the wiring
NODES: dict[str, tuple[str, str]] = {n.name: (n.package, n.executable) for n in wiring.NODES}
ROADS = ("stochastic", "bump")
#: the rig servers the orchestrator can start behind the rig link
RIG_SERVERS = values(RigServer)
#: the laws of the paper's named scenarios
CONTROLLERS = tuple(
    k.value for k in (ControllerKind.PASSIVE, ControllerKind.SKYHOOK, ControllerKind.PREVIEW)
)
MODES = wiring.MODES
TOP_KEYS = {
    "bag_compression",
    "bag_index",
    "bag_split_mb",
    "bag_split_s",
    "compose",
    "min_fidelity",
    "max_late_share",
    "loop_cpus",
    "rig_server",
    "name",
    "description",
    "duration_s",
    "clock_mode",
    "mode",
    "seed",
    "transient_s",
    "nodes",
    "params_files",
    "schedule",
}


@dataclass
class Scenario:
    name: str
    duration_s: float
    clock_mode: str = ClockMode.LOCKSTEP.value
    mode: str = "hil"
    seed: int = 0
    transient_s: float = 0.0
    description: str = ""
    nodes: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: ``[{"t": s, "set": {"node.param": value}}]``, checked by :func:`from_dict`
    schedule: list[dict[str, Any]] = field(default_factory=list)
    #: the recorder's MCAP chunk compression (sim_clock ``bag_compression``)
    bag_compression: str = "zstd"
    #: "full" or "none" (sim_clock ``bag_index``; "none": lockstep only)
    bag_index: str = "full"
    #: a new bag file after this many MB or seconds of sim time (0: one file)
    bag_split_mb: float = 0.0
    bag_split_s: float = 0.0
    #: a run whose worst node computed fewer of its samples from fresh inputs is flagged
    #: (``fidelity_ok`` false) and never ``complete``
    min_fidelity: float = 0.99
    #: run the graph composed: the five nodes and the recorder in one process, one loop
    #: (``ros2 run airspring_compose compose``) instead of one ``ros2 run`` per node. The
    #: default is the clock's (:func:`default_compose`): composed in real time (the wiring that
    #: keeps every input fresh at 1 kHz here: bench/RESULTS.md, issue 22), one process per node
    #: in lockstep
    compose: bool = False
    #: which rig server the orchestrator starts for ``bridge.rig_backend: udp`` without a
    #: ``rig_port``: ``python`` (test_rig_bridge.emulator) or ``c`` (rig_link_c's example
    #: rig_server: the linear spring, no sensor noise)
    rig_server: str = RigServer.PYTHON.value
    #: real time: a run with a larger share of its samples released 1 ms or more late did not
    #: hold real time and is never complete (issue 35); the worst node's share counts
    max_late_share: float = 0.01
    #: the CPUs the loop's processes and threads run on, a CPU list (``"1"``, ``"2-3"``); the
    #: run's other work goes to the remaining CPUs. None: the kernel's isolated CPUs (or those
    #: of ``scripts/isolate``) where there are any, else not placed; ``""``: not placed
    loop_cpus: str | None = None

    @property
    def n_ticks(self) -> int:
        return round(self.duration_s / SAMPLE_TIME_S)

    def node_parameters(self, node: str) -> dict[str, Any]:
        """The node's parameters with what the orchestrator sets for every node."""
        params = dict(self.nodes.get(node, {}))
        params.pop("executable", None)  # which program runs the node, not a parameter of it
        params["clock_mode"] = self.clock_mode
        params["end_tick"] = self.n_ticks
        if node == "plant":
            params["mode"] = self.mode
        if node == "controller" and params.get("plugin"):
            # a lab's own law replaces the scenario's (a named scenario names a built-in)
            params["controller"] = "plugin"
        if node == "road_preview":
            params.setdefault("seed", self.seed)
        if self.clock_mode == ClockMode.REALTIME and self.compose:
            # no page fault in the loop (issue 35: mlockall, with SCHED_FIFO). Composed only:
            # one process per node, each node's mlockall at its start delayed it past the rig's
            # watchdog (fresh clones, 2026-12-22: "STALE_COMMAND at tick 21")
            params.setdefault("lock_memory", True)
        if self.clock_mode == ClockMode.REALTIME:
            # staggered within the period: one process per node, so that a sample k-1 has
            # crossed to its readers before they compute k; composed too, where every node
            # at the period's start (one wake-up per period) cost less CPU but made the last
            # node of the chain start 300 us late and 0.28 % of the samples 1 ms late, against
            # 40 us and 0.05 % staggered (bench/RESULTS.md, issue 22)
            params.setdefault("release_offset_us", wiring.node(node).release_offset_us)
        changes = [
            [round(e["t"] / SAMPLE_TIME_S), key.split(".", 1)[1], value]
            for e in self.schedule
            for key, value in e["set"].items()
            if key.split(".", 1)[0] == node
        ]
        if changes:
            params["schedule"] = json.dumps(changes)
        return params

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "duration_s": self.duration_s,
            "clock_mode": self.clock_mode,
            "mode": self.mode,
            "seed": self.seed,
            "transient_s": self.transient_s,
            "nodes": copy.deepcopy(self.nodes),
            **({"schedule": copy.deepcopy(self.schedule)} if self.schedule else {}),
            **({"bag_compression": self.bag_compression} if self.bag_compression != "zstd" else {}),
            **({"bag_index": self.bag_index} if self.bag_index != "full" else {}),
            **({"bag_split_mb": self.bag_split_mb} if self.bag_split_mb else {}),
            **({"bag_split_s": self.bag_split_s} if self.bag_split_s else {}),
            **({"min_fidelity": self.min_fidelity} if self.min_fidelity != 0.99 else {}),
            **(
                {"compose": self.compose}
                if self.compose != default_compose(self.clock_mode)
                else {}
            ),
            **({"rig_server": self.rig_server} if self.rig_server != RigServer.PYTHON else {}),
            **({"max_late_share": self.max_late_share} if self.max_late_share != 0.01 else {}),
            **({"loop_cpus": self.loop_cpus} if self.loop_cpus is not None else {}),
        }

    def executable(self, node: str) -> tuple[str, str]:
        """The ``(package, executable)`` that runs ``node``: the toolkit's, or the lab's own
        (``nodes.<node>.executable: PACKAGE/EXECUTABLE``, issue 36)."""
        own = self.nodes.get(node, {}).get("executable")
        if own:
            pkg, _, exe = str(own).partition("/")
            return pkg, exe
        return NODES[node]

    @property
    def road(self) -> str:
        return str(self.nodes.get("road_preview", {}).get("road", "stochastic"))

    @property
    def controller(self) -> str:
        """The law: a built-in's name, or the plugin's (``plugin NAME``)."""
        c = self.nodes.get("controller", {})
        if c.get("plugin"):  # a file by its name (the scenario holds its absolute path)
            file = plugin_file(str(c["plugin"]))
            return f"plugin {f'{file[0].name}:{file[1]}' if file else c['plugin']}"
        return str(c.get("controller", "skyhook"))


def named(name: str) -> Scenario:
    """The paper's scenarios: ``stochastic|bump`` - ``passive|skyhook|preview`` - ``sim|hil``,
    and ``...-hil-udp``: the same with the rig behind the rig link (the rig emulator)."""
    if name.removesuffix("-udp") in COMPONENT_TESTS:
        return component_test(name)
    parts = name.split("-")
    udp = len(parts) == 4 and parts[3] == RigBackend.UDP and parts[2] == "hil"
    if (
        len(parts) != (4 if udp else 3)
        or parts[0] not in ROADS
        or parts[1] not in CONTROLLERS
        or parts[2] not in MODES
    ):
        msg = (
            f"unknown scenario {name!r}: a named scenario is ROAD-CONTROLLER-MODE with ROAD in "
            f"{ROADS}, CONTROLLER in {CONTROLLERS}, MODE in {MODES} (and ROAD-CONTROLLER-hil-udp"
            " for the rig over the rig link), or give a YAML file"
        )
        raise ScenarioError(msg)
    road, ctrl, mode = parts[:3]
    if road == "stochastic":
        desc = (
            "eq. (9): 'Bundesstrasse' at 100 km/h; 25 s, the first 5 s (transient) are "
            "left out of the analysis, leaving the paper's 20 s"
        )
        nodes: dict[str, dict[str, Any]] = {"road_preview": {"road": "stochastic"}}
        duration, transient = 25.0, 5.0
    else:
        desc = "cosine speed bump 1 m long, 50 mm high, at 10 km/h, reached at t = 0.5 s"
        nodes = {"road_preview": {"road": "bump"}}  # the bump of the road table's defaults
        duration, transient = 3.0, 0.0
    nodes["controller"] = {"controller": ctrl}
    nodes.update({"plant": {}, "actuator_valve": {}, "bridge": {}})
    if udp:
        nodes["bridge"] = {"rig_backend": RigBackend.UDP.value}
        desc += "; the rig over the rig link (rig emulator)"
    return Scenario(
        name=name,
        duration_s=duration,
        mode=mode,
        seed=0,
        transient_s=transient,
        description=f"{desc}; {ctrl} control; {mode} mode",
        nodes=nodes,
    )


def all_named() -> list[str]:
    out = [f"{r}-{c}-{m}" for r in ROADS for c in CONTROLLERS for m in MODES]
    out += [f"{r}-{c}-hil-udp" for r in ROADS for c in CONTROLLERS]
    return out + [n + sfx for n in COMPONENT_TESTS for sfx in ("", "-udp")]


#: The component tests (docs, "Characterize before HiL"): the virtual rig's thermodynamic air spring
#: with its bellows friction and 5 N of force-sensor noise, driven from the plant's slot.
COMPONENT_TESTS = ("spring-sine-grid-hil", "actuator-prbs-hil")
#: the rig of the component tests
TEST_RIG: dict[str, Any] = {"spring": "thermo", "noise_std_n": 5.0}


def component_test(name: str) -> Scenario:
    """``spring-sine-grid-hil``: sine dwells of 1, 3 and 10 mm at 0.5 to 20 Hz (3 settle
    and 5 measured cycles each), u_Act = 0. ``actuator-prbs-hil``: the compression held at 0,
    u_Act a PRBS of +-500 N (a bit every 5 ms, 1023 bits: 5.1 s a period) after 1 s at 0,
    four periods. ``-udp``: the rig over the rig link."""
    udp = name.endswith("-udp")
    base = name.removesuffix("-udp")
    bridge = {**TEST_RIG, **({"rig_backend": RigBackend.UDP.value} if udp else {})}
    if base == "spring-sine-grid-hil":
        plant: dict[str, Any] = {"test_signal": "sine_grid"}
        ctrl: dict[str, Any] = {"controller": "passive"}
        program = test_program(graph_spec.resolve("plant", {**plant, "mode": "hil"}))
        duration = round(getattr(program, "n_ticks", 0) * SAMPLE_TIME_S + 0.5, 1)
        desc = "air spring: sine dwells 1, 3, 10 mm x 0.5, 1, 2, 5, 10, 20 Hz"
    else:
        plant = {"test_signal": "hold"}
        ctrl = {"controller": "excitation", "excitation": "prbs"}
        duration = 1.0 + 4 * 1023 * 5 * SAMPLE_TIME_S + 0.5
        desc = "actuator: compression held at 0, u_Act a PRBS of +-500 N"
    return Scenario(
        name=name,
        duration_s=duration,
        mode="hil",
        description=f"component test, {desc}; thermodynamic rig, 5 N sensor noise"
        + ("; the rig over the rig link" if udp else ""),
        nodes={
            "road_preview": {"road": "bump"},
            "controller": ctrl,
            "plant": plant,
            "actuator_valve": {},
            "bridge": bridge,
        },
    )


class ScenarioLoader(yaml.SafeLoader):
    """YAML's safe loader that also reads ``1e12`` and ``5E-3`` as numbers (YAML 1.1 reads
    an exponent without a dot as a string, so ``--set duration_s=1e12`` was refused as "not a
    number": issue 24)."""


ScenarioLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _num(
    data: dict[str, Any], source: str, key: str, default: float, strict: bool = False
) -> float:
    """Field ``key``: a finite number >= 0 (> 0 when ``strict``)."""
    v = data.get(key, default)
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or v < 0 or (strict and v <= 0):
        raise ScenarioError(
            f"{source}: field '{key}' must be a number {'>' if strict else '>='} 0.0, got {v!r}"
        )
    return float(v)


def _choice(
    data: dict[str, Any], source: str, key: str, default: str, options: tuple[str, ...]
) -> str:
    v = data.get(key, default)
    if v not in options:
        raise ScenarioError(f"{source}: field '{key}' must be one of {options}, got {v!r}")
    return str(v)


def _check_top(data: Any, source: str) -> None:
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a mapping, got {type(data).__name__}")
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise ScenarioError(
            f"{source}: unknown field(s) {sorted(unknown)}; allowed: {sorted(TOP_KEYS)}"
        )
    for key in ("name", "duration_s"):
        if key not in data:
            raise ScenarioError(f"{source}: missing field '{key}'")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{source}: field 'seed' must be an integer >= 0, got {seed!r}")
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{source}: field 'name' must be a non-empty string")


def _check_nodes(data: dict[str, Any], source: str) -> dict[str, dict[str, Any]]:
    """The ``nodes`` section: known nodes, plain values, nothing the top level sets."""
    nodes = data.get("nodes", {}) or {}
    if not isinstance(nodes, dict):
        raise ScenarioError(f"{source}: field 'nodes' must be a mapping of node -> parameters")
    out: dict[str, dict[str, Any]] = {}
    for node, params in nodes.items():
        if node not in NODES:
            raise ScenarioError(f"{source}: unknown node 'nodes.{node}'; nodes are {sorted(NODES)}")
        if params is not None and not isinstance(params, dict):
            raise ScenarioError(
                f"{source}: field 'nodes.{node}' must be a mapping of parameter -> value"
            )
        check_executable(dict(params or {}), node, source)
        for pname, value in _flat_params(dict(params or {})).items():
            if not isinstance(value, (bool, int, float, str, list)):
                raise ScenarioError(
                    f"{source}: field 'nodes.{node}.{pname}' has an unsupported value {value!r}"
                )
            if pname in graph_spec.ORCHESTRATED[node]:
                raise ScenarioError(
                    f"{source}: field 'nodes.{node}.{pname}' is set by the "
                    "scenario's top-level fields; set it there"
                )
        out[node] = _flat_params(dict(params or {}))
    if isinstance(plugin := out.get("controller", {}).get("plugin"), str):
        out["controller"]["plugin"] = _plugin_file_absolute(plugin)
    return out


def _plugin_file_absolute(spec: str) -> str:
    """A plugin file given relative (``my_law.py:Lqr``, to the folder the command runs in) as
    an absolute path: the run's ``scenario.yaml`` then names the same file wherever it is read
    (``analyze_bag`` from another folder builds the same law for its reference)."""
    file = plugin_file(spec)
    return spec if file is None else f"{file[0].resolve()}:{file[1]}"


def _flat_params(params: dict[str, Any]) -> dict[str, Any]:
    """A plugin's parameters given as a mapping (``params: {k: -1750}``) as the controller
    declares them, ``params.k``."""
    nested = params.pop("params", None)
    if isinstance(nested, dict):
        params.update({f"params.{k}": v for k, v in nested.items()})
    elif nested is not None:
        params["params"] = nested
    return params


def _check_schedule(
    data: dict[str, Any], source: str, duration: float, nodes: dict[str, dict[str, Any]]
) -> list[dict[str, Any]]:
    """The ``schedule`` section: times within the run, tunable parameters of known nodes."""
    items = data.get("schedule", []) or []
    if not isinstance(items, list):
        raise ScenarioError(f"{source}: field 'schedule' must be a list of {{t, set}} entries")
    out = []
    for i, e in enumerate(items):
        where = f"{source}: schedule[{i}]"
        if not isinstance(e, dict) or set(e) != {"t", "set"} or not isinstance(e["set"], dict):
            raise ScenarioError(f"{where} must be {{t: seconds, set: {{node.param: value}}}}")
        t = e["t"]
        if isinstance(t, bool) or not isinstance(t, int | float) or not 0 <= t <= duration:
            raise ScenarioError(f"{where}: t must be a time within the run (0 ... {duration} s)")
        for key in e["set"]:
            node, _, pname = str(key).partition(".")
            if node not in NODES or not pname:
                raise ScenarioError(f"{where}: {key!r} is not node.parameter of a loop node")
            tab = graph_spec.table(node, nodes.get(node, {}))
            if pname not in tab.names:
                raise ScenarioError(f"{where}: node {node} has no parameter {pname!r}")
            if not tab[pname].tunable:
                raise ScenarioError(
                    f"{where}: {key} cannot change during a run (tunable: "
                    f"{[p.name for p in tab.params if p.tunable]})"
                )
            try:
                tab[pname].check(e["set"][key], node)
            except ParameterError as exc:
                raise ScenarioError(f"{where}: {exc}") from None
        out.append({"t": float(t), "set": dict(e["set"])})
    return sorted(out, key=lambda e: e["t"])


def from_dict(data: Any, source: str = "<scenario>") -> Scenario:
    """A scenario from its YAML mapping; every field checked, the node parameters against the
    nodes' tables."""
    _check_top(data, source)
    if data.get("params_files"):
        data = {**data, "nodes": _with_params_files(data, source)}
    nodes = _check_nodes(data, source)
    duration = _num(data, source, "duration_s", 0.0, strict=True)
    transient = _num(data, source, "transient_s", 0.0)
    if transient >= duration:
        raise ScenarioError(
            f"{source}: field 'transient_s' ({transient}) must be shorter "
            f"than 'duration_s' ({duration})"
        )
    clock_mode = _choice(data, source, "clock_mode", ClockMode.LOCKSTEP.value, wiring.CLOCK_MODES)
    sc = Scenario(
        name=data["name"],
        duration_s=duration,
        clock_mode=clock_mode,
        mode=_choice(data, source, "mode", "hil", MODES),
        seed=data.get("seed", 0),
        transient_s=transient,
        description=str(data.get("description", "")),
        nodes=nodes,
        schedule=_check_schedule(data, source, duration, nodes),
        bag_compression=_choice(data, source, "bag_compression", "zstd", COMPRESSIONS),
        bag_index=_choice(data, source, "bag_index", "full", INDEXES),
        bag_split_mb=_num(data, source, "bag_split_mb", 0.0),
        bag_split_s=_num(data, source, "bag_split_s", 0.0),
        min_fidelity=_fraction(data, source, "min_fidelity", 0.99),
        compose=_flag(data, source, "compose", default_compose(clock_mode)),
        rig_server=_choice(data, source, "rig_server", RigServer.PYTHON.value, RIG_SERVERS),
        max_late_share=_fraction(data, source, "max_late_share", 0.01),
        loop_cpus=_cpus(data, source),
    )
    validate(sc, source)
    return sc


def _with_params_files(data: dict[str, Any], source: str) -> dict[str, Any]:
    """The scenario's ``nodes`` with its ``params_files`` over them (paths relative to the
    scenario file's folder). The values are then the scenario's own: its saved copy in a run
    folder has them in ``nodes``, and no ``params_files``."""
    from hil_tools.run.params_files import ParamsFileError, merge

    files = data["params_files"]
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise ScenarioError(f"{source}: field 'params_files' must be a list of file paths")
    base = Path(source).parent if Path(source).is_file() else Path.cwd()
    try:
        return merge(data.get("nodes") or {}, [base / f for f in files])
    except ParamsFileError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def apply_params(sc: Scenario, files: list[Path]) -> Scenario:
    """``--params FILE ...``: the ROS params files' parameters over the scenario's (the
    exports of ``design_controller optimize|free --export``; hil_tools.run.params_files)."""
    from hil_tools.run.params_files import ParamsFileError, merge

    if not files:
        return sc
    data = sc.to_dict()
    try:
        data["nodes"] = merge(data["nodes"], files)
    except ParamsFileError as exc:
        raise ScenarioError(f"--params: {exc}") from None
    return from_dict(data, "--params")


def default_compose(clock_mode: str) -> bool:
    """Which wiring a scenario that does not say uses: composed in real time, where one
    process per node computed 13-50 % of its samples from a stale input on this 2-core machine
    and the composed graph none (bench/RESULTS.md, issue 22), so that a HiL run measures what
    lockstep measures; one process per node in lockstep, where both give the same record."""
    return clock_mode == ClockMode.REALTIME


def _flag(data: dict[str, Any], source: str, key: str, default: bool) -> bool:
    v = data.get(key, default)
    if not isinstance(v, bool):
        raise ScenarioError(f"{source}: field {key!r} must be true or false, got {v!r}")
    return v


def _cpus(data: dict[str, Any], source: str) -> str | None:
    """Field ``loop_cpus``: a CPU list (``1``, ``"0-1,3"``, ``[1, 2]``) in the kernel's form, ""
    for none; absent or null: None (the default, decided on the machine that runs)."""
    v = data.get("loop_cpus")
    if v is None:
        return None
    if isinstance(v, list) and all(isinstance(c, int) and not isinstance(c, bool) for c in v):
        text = ",".join(str(c) for c in v)
    elif isinstance(v, int) and not isinstance(v, bool):
        text = str(v)
    elif isinstance(v, str):
        text = v
    else:
        raise ScenarioError(
            f"{source}: field 'loop_cpus' must be a CPU list such as 1, '0-1,3' or [1, 2], "
            f"got {v!r}"
        )
    try:
        cpus = parse_cpulist(text)
    except CpuListError as exc:
        raise ScenarioError(f"{source}: field 'loop_cpus': {exc}") from None
    return format_cpulist(cpus)


def _fraction(data: dict[str, Any], source: str, key: str, default: float) -> float:
    v = data.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= float(v) <= 1.0:
        raise ScenarioError(f"{source}: field {key!r} must be a number in 0 .. 1, got {v!r}")
    return float(v)


def load(spec: str) -> Scenario:
    """A named scenario, or a YAML file."""
    p = Path(spec)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file {spec} does not exist")
        try:
            data = yaml.load(p.read_text(encoding="utf-8"), Loader=ScenarioLoader)
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{spec}: not valid YAML: {exc}") from None
        return from_dict(data, str(p))
    return named(spec)


def apply_overrides(sc: Scenario, overrides: list[str]) -> Scenario:
    """``--set key=value``: a top-level field (``duration_s=10``) or ``node.param=value``."""
    data = sc.to_dict()
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item!r}: expected key=value")
        key, raw = item.split("=", 1)
        try:
            value = yaml.load(raw, Loader=ScenarioLoader)
        except yaml.YAMLError:
            value = raw
        if "." in key:
            node, pname = key.split(".", 1)
            if node not in NODES:
                raise ScenarioError(
                    f"--set {item!r}: unknown node '{node}'; nodes are {sorted(NODES)}"
                )
            data["nodes"].setdefault(node, {})[pname] = value
        else:
            if key not in TOP_KEYS - {"nodes", "params_files"}:
                raise ScenarioError(f"--set {item!r}: unknown field '{key}'")
            data[key] = value
    return from_dict(data, "--set")
