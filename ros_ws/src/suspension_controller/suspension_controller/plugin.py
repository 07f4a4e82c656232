"""A lab's own controller in the loop (issue 36): the controller plugin API, pure Python.

A plugin is a class named by the controller's parameter ``plugin``:

* ``MODULE:CLASS``: ``MODULE`` importable from the folder the command runs in or from the
  environment (``my_lab.laws:Groundhook``);
* ``PATH.py:CLASS``: a Python file anywhere (``~/designs/lqr.py:Lqr``);
* ``NAME``: an entry point of group :data:`ENTRY_POINT_GROUP` of an installed package.

The class is built once per run as ``Class(params)``, ``params`` the mapping of the
controller's ``params.NAME`` parameters (``--set controller.params.NAME=VALUE``), and its

* ``step(k, m) -> float`` is called once per sample k with the measurements of sample k-1
  (:class:`Measurements`: the nine the built-in laws see, SI units, as attributes) and
  returns the actuator force demand u [N] before the limit: the node applies ``u_max`` and
  the saturation flag as for the built-ins, which run through this same path;
* optional: ``reset()`` (called once before the first sample), ``retune(name, value)`` (a
  ``params.NAME`` changed by ``ros2 param set`` or the schedule; without it the mapping the
  plugin was given is updated in place), ``state_space()`` (its linear form, a
  :class:`~suspension_controller.control.StateSpaceController` over named measurements, for
  ``design_controller evaluate``), and ``PARAMS``: a tuple of
  :class:`~hil_runtime.params.Param` (name, unit, range, description, tunable) that the
  node validates and declares as it does its own.

A step that raises, or returns NaN or inf, fails the run cleanly: u = 0 from then on, one event
``controller_fault`` names the plugin, the sample and the message, and the recorder starts the
rig's safe stop with it as the run's cause.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Mapping
from dataclasses import dataclass, replace
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, NamedTuple, Protocol

from hil_runtime.params import Param, Value
from quarter_car_sim.models import ParameterError

#: The entry point group where installed packages offer controllers.
ENTRY_POINT_GROUP = "airspring_hil.controllers"
#: The controller's parameters that are the plugin's: ``params.NAME``.
PREFIX = "params."


class Measurements(NamedTuple):
    """The measurements of sample k-1 a controller sees (m, m/s, m/s^2)."""

    z_b: float
    dz_b: float
    z_w: float
    dz_w: float
    z: float
    dz: float
    z_r: float
    dz_r: float
    ddz_r: float


class ControllerPlugin(Protocol):
    """What the loop calls on a plugin each sample."""

    def step(self, k: int, m: Measurements) -> float: ...


def _from_file(path: Path, name: str) -> Any:
    if not path.is_file():
        raise ParameterError(f"controller plugin {name!r}: no file {path}")
    mod_name = f"_airspring_plugin_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ParameterError(f"controller plugin {name!r}: {path} is not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)
    return module


def _from_module(mod: str, name: str) -> Any:
    cwd = str(Path.cwd())
    if cwd not in sys.path:  # "importable from the folder the command runs in"
        sys.path.append(cwd)
    try:
        return importlib.import_module(mod)
    except ImportError as exc:
        raise ParameterError(
            f"controller plugin {name!r}: cannot import {mod} ({exc}); it must be importable "
            f"from {cwd} or from the environment"
        ) from None


def _from_entry_point(name: str) -> Any:
    found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        known = sorted(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))
        raise ParameterError(
            f"controller plugin {name!r}: not MODULE:CLASS, PATH.py:CLASS, nor an entry point "
            f"of group {ENTRY_POINT_GROUP} (installed: {known or 'none'})"
        )
    return found[0].load()


def plugin_file(spec: str) -> tuple[Path, str] | None:
    """A plugin named ``PATH.py:CLASS``: its file and its class; None for ``MODULE:CLASS`` or
    an entry point's name."""
    mod, sep, cls = spec.strip().rpartition(":")
    return (Path(mod).expanduser(), cls) if sep and mod.endswith(".py") else None


def load_class(name: str) -> Any:
    """The plugin class named by the ``plugin`` parameter (see the module docstring).

    Raises
    ------
    ParameterError
        Naming what could not be found or imported; an error in the plugin's own module is
        named with its type and message.
    """
    text = name.strip()
    if ":" not in text:
        cls = _from_entry_point(text)
    else:
        mod, _, cls_name = text.rpartition(":")
        file = plugin_file(text)
        try:
            module = _from_file(file[0], text) if file else _from_module(mod, text)
        except ParameterError:
            raise
        except Exception as exc:  # the plugin's module itself failed
            raise ParameterError(
                f"controller plugin {text!r}: its module failed to load: "
                f"{type(exc).__name__}: {exc}"
            ) from None
        cls = getattr(module, cls_name, None)
        if cls is None:
            raise ParameterError(f"controller plugin {text!r}: {mod} has no {cls_name}")
    if not callable(getattr(cls, "step", None)):
        raise ParameterError(f"controller plugin {text!r}: the class has no step(k, m)")
    return cls


def plugin_params(cls: Any, given: Mapping[str, Value]) -> tuple[Param, ...]:
    """The controller's ``params.NAME`` parameters for plugin ``cls``: its ``PARAMS`` table
    when it has one (a given name it does not declare is refused), else one free parameter
    per given value (tunable; numbers as floats)."""
    names = {n[len(PREFIX) :]: v for n, v in given.items() if n.startswith(PREFIX)}
    table = getattr(cls, "PARAMS", None)
    if table is not None:
        own = tuple(replace(p, name=PREFIX + p.name) for p in table)
        unknown = sorted(set(names) - {p.name for p in table})
        if unknown:
            raise ParameterError(
                f"controller plugin: unknown parameter(s) {unknown}; it declares "
                f"{sorted(p.name for p in table)}"
            )
        return own
    return tuple(_free(PREFIX + n, v) for n, v in sorted(names.items()))


def _free(name: str, value: Value) -> Param:
    if isinstance(value, bool):
        return Param(name, bool, value, "a parameter of the plugin", tunable=True)
    if isinstance(value, int | float):
        return Param(name, float, float(value), "a parameter of the plugin", tunable=True)
    return Param(name, str, str(value), "a parameter of the plugin", tunable=True)


@dataclass(frozen=True)
class PluginSpec:
    """A plugin as configured: its name, class and parameters (without the prefix). A spec,
    not an instance: each run (node, offline reference) builds its own."""

    name: str
    cls: Any
    params: tuple[tuple[str, Value], ...] = ()

    def make(self) -> tuple[Any, dict[str, Value]]:
        """``Class(params)``, then ``reset()`` if it has one; returns the plugin and the very
        mapping it was given (a retune without a ``retune`` method updates it in place). A
        constructor that refuses its parameters (any exception) is a ParameterError naming
        the plugin."""
        given = dict(self.params)
        try:
            obj = self.cls(given)
            reset = getattr(obj, "reset", None)
            if callable(reset):
                reset()
        except Exception as exc:
            raise ParameterError(
                f"controller plugin {self.name} refused its parameters: {type(exc).__name__}: {exc}"
            ) from None
        return obj, given


def plugin_spec(name: str, values: Mapping[str, Value]) -> PluginSpec:
    """The spec of plugin ``name`` with the ``params.NAME`` values of ``values``."""
    cls = load_class(name)
    params = tuple((n[len(PREFIX) :], v) for n, v in sorted(values.items()) if n.startswith(PREFIX))
    return PluginSpec(name.strip(), cls, params)


def retune_plugin(obj: Any, given: dict[str, Value], name: str, value: Value) -> None:
    """A ``params.NAME`` change, into the plugin: the mapping it was given updated in place,
    then its ``retune(NAME, value)`` when it has one."""
    short = name[len(PREFIX) :]
    given[short] = value
    hook = getattr(obj, "retune", None)
    if callable(hook):
        hook(short, value)
