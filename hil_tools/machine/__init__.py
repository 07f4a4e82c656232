"""The lab PC: its real-time readiness (``scripts/rt_check``), the isolation of the loop's CPUs
(``scripts/isolate``) and the load generator of the benches.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil_tools import exports

if TYPE_CHECKING:
    from .isolate import IsolateError as IsolateError
    from .isolate import Shield as Shield
    from .isolate import isolate as isolate
    from .isolate import shield as shield
    from .isolate import undo as undo
    from .loadgen import Load as Load
    from .loadgen import LoadError as LoadError
    from .loadgen import LoadStartError as LoadStartError
    from .realtime import CpuLatencyRequest as CpuLatencyRequest
    from .realtime import realtime_allowed as realtime_allowed
    from .rtcheck import Finding as Finding
    from .rtcheck import findings as findings
    from .rtcheck import floor as floor

#: name -> the module that defines it (imported when first asked for: a process that
#: needs one module does not pay for the others)
_WHERE = {
    "IsolateError": "isolate",
    "Shield": "isolate",
    "isolate": "isolate",
    "undo": "isolate",
    "shield": "isolate",
    "Load": "loadgen",
    "LoadError": "loadgen",
    "LoadStartError": "loadgen",
    "Finding": "rtcheck",
    "findings": "rtcheck",
    "floor": "rtcheck",
    "CpuLatencyRequest": "realtime",
    "realtime_allowed": "realtime",
}
__all__ = sorted(_WHERE)


__getattr__ = exports(__name__, _WHERE)
