"""The controller node's parameters, written down once (pure; see hil_runtime.params)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from hil_runtime.params import Param, ParamTable, Value, field_default
from quarter_car_sim.excitation import Excitation
from quarter_car_sim.models import ParameterError

from .control import MEASUREMENTS, ControllerKind, ControllerParams, StateSpaceController
from .plugin import load_class, plugin_params, plugin_spec


def _unit(measurement: str) -> str:
    if measurement.startswith("ddz"):
        return "N s^2/m"
    return "N s/m" if measurement.startswith("dz") else "N/m"


def _kind_gain(measurement: str) -> Param:
    """``k_<measurement>``: by default the gain of the chosen law (0 where it has none)."""

    def default(before: Mapping[str, Value]) -> Value:
        kind = ControllerKind(str(before["controller"]))
        if kind in (
            ControllerKind.STATIC,
            ControllerKind.STATE_SPACE,
            ControllerKind.EXCITATION,
            ControllerKind.PLUGIN,
        ):
            return 0.0
        return ControllerParams.of_kind(kind).gains.get(measurement, 0.0)

    return Param(
        f"k_{measurement}",
        float,
        default,
        f"static gain on {measurement} (default: the chosen law's)",
        _unit(measurement),
        tunable=True,
    )


def _default_law(before: Mapping[str, Value]) -> Value:
    """``controller``'s default: the plugin's law when one is named, else skyhook."""
    return ControllerKind.PLUGIN.value if before.get("plugin") else ControllerKind.SKYHOOK.value


CONTROLLER = ParamTable(
    "controller",
    (
        Param(
            "plugin",
            str,
            "",
            "a lab's own law: MODULE:CLASS, PATH.py:CLASS or an entry point of group "
            "airspring_hil.controllers; its parameters are params.NAME ('': a built-in law)",
        ),
        Param(
            "controller",
            str,
            _default_law,
            "control law (plugin: the plugin's)",
            choices=tuple(k.value for k in ControllerKind),
        ),
        *(_kind_gain(m) for m in MEASUREMENTS),
        Param(
            "state_space_file",
            str,
            "",
            "YAML file of a discrete state-space controller (controller: state_space)",
        ),
        Param(
            "k_i",
            float,
            field_default(ControllerParams, "k_i"),
            "integral gain on the compression",
            "N/(m s)",
            -1e7,
            1e7,
            tunable=True,
        ),
        Param(
            "u_max",
            float,
            field_default(ControllerParams, "u_max"),
            "output limit",
            "N",
            1.0,
            1e6,
            tunable=True,
        ),
        # the actuator test (controller: excitation; quarter_car_sim.excitation)
        Param("excitation", str, "prbs", "test signal of u_Act", choices=("prbs", "multisine")),
        Param("excitation_amplitude_n", float, 500.0, "its amplitude (peak)", "N", 1.0, 1e5),
        Param(
            "excitation_start_s",
            float,
            1.0,
            "u = 0 before (the force offset measured)",
            "s",
            0.0,
            1e5,
        ),
        Param("excitation_clock_ticks", int, 5, "prbs: samples per bit", "samples", 1, 1000),
        Param("excitation_bits", int, 10, "prbs: register length", "", 5, 11),
        Param("excitation_f0_hz", float, 0.5, "multisine: lowest frequency", "Hz", 0.01, 499.0),
        Param("excitation_f1_hz", float, 80.0, "multisine: highest frequency", "Hz", 0.02, 499.0),
        Param("excitation_period_s", float, 2.0, "multisine: period", "s", 0.01, 1e4),
        Param("excitation_seed", int, 1, "prbs: register start state", "", 0, 2**31 - 1),
    ),
)


def load_state_space(path: str) -> StateSpaceController:
    """Read a discrete state-space controller from YAML (keys a, b, c, d, inputs, dt)."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"state-space controller file {path!r} does not exist")
    data = yaml.safe_load(p.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ParameterError(f"{path}: expected a mapping with keys a, b, c, d, inputs")
    ss = data.get("state_space", data)
    for key in ("a", "b", "c", "d", "inputs"):
        if key not in ss:
            raise ParameterError(f"{path}: missing key {key!r}")
    return StateSpaceController(
        a=np.array(ss["a"], dtype=float),
        b=np.array(ss["b"], dtype=float),
        c=np.array(ss["c"], dtype=float),
        d=np.array(ss["d"], dtype=float),
        inputs=tuple(ss["inputs"]),
        dt=float(ss.get("dt", field_default(StateSpaceController, "dt"))),
    )


def controller_config(v: Mapping[str, Value]) -> ControllerParams:
    """The controller of the node's parameters ``v`` (a state-space file is read here)."""
    kind = ControllerKind(str(v["controller"]))
    gains = {m: float(v[f"k_{m}"]) for m in MEASUREMENTS if float(v[f"k_{m}"]) != 0.0}
    if kind is ControllerKind.PASSIVE and gains:
        raise ParameterError("controller 'passive' takes no gains; use 'static'")
    if (kind is ControllerKind.PLUGIN) != bool(v.get("plugin")):
        raise ParameterError(
            "controller 'plugin' and the parameter plugin go together: name the plugin "
            "(plugin: MODULE:CLASS) and leave controller unset (or 'plugin')"
        )
    if kind is ControllerKind.PLUGIN:
        if gains or float(v["k_i"]):
            raise ParameterError("a controller plugin takes no built-in gains (k_*, k_i)")
        return ControllerParams(u_max=float(v["u_max"]), plugin=plugin_spec(str(v["plugin"]), v))
    ss = None
    if kind is ControllerKind.STATE_SPACE:
        ss = load_state_space(str(v["state_space_file"]))
    exc = None
    if kind is ControllerKind.EXCITATION:
        if gains or float(v["k_i"]):
            raise ParameterError("controller 'excitation' takes no gains")
        exc = Excitation(
            str(v["excitation"]),
            float(v["excitation_amplitude_n"]),
            float(v["excitation_start_s"]),
            int(v["excitation_clock_ticks"]),
            int(v["excitation_bits"]),
            float(v["excitation_f0_hz"]),
            float(v["excitation_f1_hz"]),
            float(v["excitation_period_s"]),
            int(v["excitation_seed"]),
        )
        if exc.amplitude_n > float(v["u_max"]):
            raise ParameterError(
                f"excitation_amplitude_n ({exc.amplitude_n:g} N) exceeds u_max ({v['u_max']} N)"
            )
    return ControllerParams(
        gains=gains, k_i=float(v["k_i"]), u_max=float(v["u_max"]), state_space=ss, excitation=exc
    )


def controller_table(given: Mapping[str, Value]) -> ParamTable:
    """The controller's own table for the parameters ``given``: :data:`CONTROLLER`, and with a
    ``plugin`` named its ``params.NAME`` parameters (its PARAMS table, or one per given value)."""
    name = given.get("plugin")
    if not name:
        return CONTROLLER
    return ParamTable("controller", CONTROLLER.params + plugin_params(load_class(str(name)), given))
