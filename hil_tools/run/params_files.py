"""ROS params files into a scenario (issue 36: design -> HiL in two commands).

``run_scenario --params FILE`` (repeatable) and the scenario field ``params_files`` take

* a ROS 2 params file, as ``design_controller optimize --export`` writes it and as ``ros2 run
  ... --params-file`` reads it: top-level keys are node names (``controller``,
  ``/controller``, ``/**/controller``) or ``/**`` (every node), each with ``ros__parameters``;
  nested maps are dotted names (``params: {k: 1}`` is ``params.k``). A ``/**`` parameter goes
  to every loop node that declares it; one no loop node declares is an error;
* a state-space controller as ``design_controller free --export`` writes it (a top-level
  ``state_space``): the controller runs it (``controller: state_space``, ``state_space_file``).

Later files win over earlier ones and over the scenario's ``nodes``; ``--set`` wins over all.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from airspring_graph import spec as graph_spec
from hil_runtime import wiring


class ParamsFileError(ValueError):
    """A params file that cannot be read or applied; the message names the file and key."""


def _flatten(prefix: str, data: Mapping[str, Any], out: dict[str, Any], where: str) -> None:
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            _flatten(f"{name}.", value, out, where)
        elif isinstance(value, bool | int | float | str | list):
            out[name] = value
        else:
            raise ParamsFileError(f"{where}: parameter {name!r} has an unsupported value {value!r}")


def _node_of(key: str) -> str | None:
    """``controller``, ``/controller``, ``/**/controller`` -> ``controller``; ``/**`` -> None."""
    name = key.strip()
    if name in ("/**", "**"):
        return None
    return name.removeprefix("/**/").lstrip("/")


def _route(node: str | None, params: dict[str, Any], where: str) -> dict[str, dict[str, Any]]:
    """The parameters of one top-level key, by loop node."""
    out: dict[str, dict[str, Any]] = {}
    if node is not None:
        if node not in wiring.NODE_NAMES:
            raise ParamsFileError(
                f"{where}: {node!r} is not a loop node (nodes: {', '.join(wiring.NODE_NAMES)})"
            )
        return {node: params}
    for name, value in params.items():
        owners = [n for n in wiring.NODE_NAMES if name in graph_spec.table(n, params).names]
        if not owners:
            raise ParamsFileError(f"{where}: no loop node declares parameter {name!r}")
        for n in owners:
            out.setdefault(n, {})[name] = value
    return out


def read(path: Path) -> dict[str, dict[str, Any]]:
    """The parameters of one params file, by loop node (see the module docstring)."""
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParamsFileError(f"params file {where}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ParamsFileError(f"params file {where}: not valid YAML ({exc})") from None
    if not isinstance(data, Mapping) or not data:
        raise ParamsFileError(f"params file {where}: expected a mapping of node -> parameters")
    if "state_space" in data:
        return {
            "controller": {
                "controller": "state_space",
                "state_space_file": str(path.resolve()),
            }
        }
    out: dict[str, dict[str, Any]] = {}
    for key, body in data.items():
        inner = body.get("ros__parameters") if isinstance(body, Mapping) else None
        if not isinstance(inner, Mapping):
            raise ParamsFileError(f"params file {where}: {key!r} has no ros__parameters mapping")
        flat: dict[str, Any] = {}
        _flatten("", inner, flat, f"params file {where}")
        for node, params in _route(_node_of(str(key)), flat, f"params file {where}").items():
            out.setdefault(node, {}).update(params)
    return out


def merge(nodes: Mapping[str, Mapping[str, Any]], files: list[Path]) -> dict[str, dict[str, Any]]:
    """``nodes`` (a scenario's) with the parameters of ``files`` over them, in order."""
    out = {n: dict(p) for n, p in nodes.items()}
    for f in files:
        for node, params in read(f).items():
            out.setdefault(node, {}).update(params)
    return out
