"""Campaigns of many runs: parameter sweeps (local, Dask) and the rig link's fault campaign."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil_tools import exports

if TYPE_CHECKING:
    from .fault_checks import Row as Row
    from .faults import ROWS as ROWS
    from .sweep import combinations as combinations
    from .sweep import run_all as run_all
    from .sweep import run_serial as run_serial

#: name -> the module that defines it (imported when first asked for: a process that
#: needs one module does not pay for the others)
_WHERE = {
    "run_all": "sweep",
    "run_serial": "sweep",
    "combinations": "sweep",
    "Row": "fault_checks",
    "ROWS": "faults",
}
__all__ = sorted(_WHERE)


__getattr__ = exports(__name__, _WHERE)
