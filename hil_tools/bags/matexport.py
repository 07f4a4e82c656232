"""A run as a MATLAB file: ``run.mat`` (MATLAB 5 format, ``scipy.io.savemat``).

``scripts/analyze_bag RUN --mat`` (and the demo's report, for each of its runs) writes into the
run folder ``run.mat`` with these variables:

- one struct per loop topic, named after the topic with ``/`` as ``_`` (``quarter_car_state``
  for ``quarter_car/state``): ``t`` (s, the tick times ``tick * 1e-3``) and every field of the
  message as a column vector in tick order, each with the type it has in the bag (``double``;
  ``int64`` for ``tick``, ``status`` and other integers; ``logical`` for booleans);
- ``metrics``: ``metrics.json`` as a struct (``null`` is ``[]``, a list of text a cell array);
- ``scenario``: the run's ``scenario.yaml`` as a struct;
- ``info``: the run folder, the toolkit's version, the bag's note and ``topics``, a struct
  from each variable's name to the topic's name.

In MATLAB::

    r = load('run.mat');
    plot(r.quarter_car_state.t, r.quarter_car_state.ddz_b)
    r.metrics.body_acc_std_mps2

(Octave's ``load`` reads the file too.) The values are the bag's to the last bit:
tests/test_analysis.py reads the file back with ``scipy.io.loadmat`` and compares.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from quarter_car_sim.models import SAMPLE_TIME_S as DT  # a tick's time is tick * DT

#: MATLAB's longest variable and field name (``namelengthmax``)
NAME_MAX = 63


class MatExportError(ValueError):
    """A run that cannot be written as MATLAB names and values (said in one line)."""


def mat_name(name: str) -> str:
    """A MATLAB identifier for ``name``: letters, digits and ``_``, starting with a letter."""
    out = re.sub(r"[^0-9A-Za-z_]", "_", name.strip("/"))
    if not out or not out[0].isalpha():
        out = "x" + out
    if len(out) > NAME_MAX:
        raise MatExportError(f"{name!r}: longer than MATLAB's {NAME_MAX} characters as a name")
    return out


def _names(keys: list[str], what: str) -> dict[str, str]:
    """MATLAB names of ``keys``; two keys with one name are refused."""
    out: dict[str, str] = {}
    for key in keys:
        name = mat_name(str(key))
        if name in out:
            raise MatExportError(f"{what}: {out[name]!r} and {key!r} are both {name!r} in MATLAB")
        out[name] = str(key)
    return out


def _value(value: Any, where: str) -> Any:
    """A JSON / YAML value as what savemat writes: a struct, a double, text, a cell array."""
    if isinstance(value, Mapping):
        return {m: _value(value[k], f"{where}.{m}") for m, k in _names(list(value), where).items()}
    if value is None:
        return np.zeros((0, 0))
    if isinstance(value, bool | np.bool_):
        return np.bool_(value)
    if isinstance(value, int | float | np.integer | np.floating):
        # MATLAB computes in double; counts here are far below 2**53, so they stay exact
        return float(value)
    if isinstance(value, str):
        return value
    if isinstance(value, list | tuple):
        items = list(value)
        if items and all(isinstance(v, int | float) and not isinstance(v, bool) for v in items):
            return np.asarray(items, dtype=np.float64).reshape(-1, 1)
        cell = np.empty((len(items), 1), dtype=object)
        for i, v in enumerate(items):
            cell[i, 0] = _value(v, f"{where}{{{i + 1}}}")
        return cell
    raise MatExportError(f"{where}: a {type(value).__name__} has no MATLAB form here")


def topic_struct(cols: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A topic's columns in tick order, with ``t``, as column vectors of the bag's types."""
    order = np.argsort(cols["tick"], kind="stable")
    out = {"t": (np.asarray(cols["tick"])[order] * DT).astype(np.float64).reshape(-1, 1)}
    for name in _names(list(cols), "topic fields"):
        out[name] = np.asarray(cols[name])[order].reshape(-1, 1)
    return out


def write_mat(
    path: Path,
    topics: Mapping[str, Mapping[str, np.ndarray]],
    metrics: Mapping[str, Any],
    scenario: Mapping[str, Any],
    info: Mapping[str, Any],
) -> Path:
    """Write ``path`` (a ``.mat``); see the module's text for its variables."""
    from scipy.io import savemat

    names = _names(list(topics), "topics")
    reserved = {"metrics", "scenario", "info"} & set(names)
    if reserved:
        raise MatExportError(f"a topic is named like the variable {sorted(reserved)[0]!r}")
    data: dict[str, Any] = {m: topic_struct(topics[t]) for m, t in names.items()}
    data["metrics"] = _value(dict(metrics), "metrics")
    data["scenario"] = _value(dict(scenario), "scenario")
    data["info"] = _value({**info, "topics": names}, "info")
    tmp = path.with_name(path.name + ".part")
    savemat(tmp, data, format="5", oned_as="column", do_compression=True, long_field_names=True)
    tmp.replace(path)  # a reader never sees half a file
    return path
