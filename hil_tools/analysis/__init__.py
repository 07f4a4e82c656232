"""Analysis of runs: the paper's metrics, the verdict (complete, or why not), the report with Figs.
8-10, streaming metrics for long bags, signal statistics and the strut's identification.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil_tools import exports

if TYPE_CHECKING:
    from .identify import IdentificationError as IdentificationError
    from .identify import fit_actuator as fit_actuator
    from .identify import fit_spring as fit_spring
    from .report import write_report as write_report
    from .rundata import RunData as RunData
    from .rundata import RunFolderError as RunFolderError
    from .rundata import load_run as load_run
    from .runs import analyze as analyze
    from .runs import analyze_streaming as analyze_streaming
    from .runs import metrics as metrics
    from .runs import model_prediction as model_prediction
    from .signals import band_std as band_std
    from .signals import h1_estimate as h1_estimate
    from .signals import std_ci as std_ci
    from .signals import wk_rms as wk_rms
    from .stream import stream_metrics as stream_metrics
    from .verdict import incomplete_because as incomplete_because
    from .verdict import judge as judge

#: name -> the module that defines it (imported when first asked for: a process that
#: needs one module does not pay for the others)
_WHERE = {
    "analyze": "runs",
    "analyze_streaming": "runs",
    "metrics": "runs",
    "model_prediction": "runs",
    "write_report": "report",
    "load_run": "rundata",
    "RunData": "rundata",
    "RunFolderError": "rundata",
    "incomplete_because": "verdict",
    "judge": "verdict",
    "band_std": "signals",
    "std_ci": "signals",
    "wk_rms": "signals",
    "h1_estimate": "signals",
    "stream_metrics": "stream",
    "IdentificationError": "identify",
    "fit_actuator": "identify",
    "fit_spring": "identify",
}
__all__ = sorted(_WHERE)


__getattr__ = exports(__name__, _WHERE)
