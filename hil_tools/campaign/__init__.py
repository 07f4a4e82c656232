"""Campaigns of many runs: parameter sweeps (local, Dask) and the rig link's fault campaign."""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .faults import ROWS as ROWS
    from .faults import Row as Row
    from .sweep import combinations as combinations
    from .sweep import run_all as run_all
    from .sweep import run_serial as run_serial

#: name -> the module that defines it (imported when first asked for: a process that
#: needs one module does not pay for the others)
_WHERE = {
    "run_all": "sweep",
    "run_serial": "sweep",
    "combinations": "sweep",
    "Row": "faults",
    "ROWS": "faults",
}
__all__ = ["ROWS", "Row", "combinations", "run_all", "run_serial"]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f".{_WHERE[name]}", __name__), name)
