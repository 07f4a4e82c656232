"""Running the graph: scenarios, params files, the orchestrator that starts the nodes and records
the bag, the loop's placement on the CPUs, the live view and the rig link's fault proxy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil_tools import exports

if TYPE_CHECKING:
    from .checks import ScenarioError as ScenarioError
    from .checks import validate as validate
    from .domain import DomainLease as DomainLease
    from .domain import RunError as RunError
    from .domain import ros_env as ros_env
    from .fault_proxy import Faults as Faults
    from .fault_proxy import UdpFaultProxy as UdpFaultProxy
    from .orchestrator import Run as Run
    from .orchestrator import RunResult as RunResult
    from .params_files import ParamsFileError as ParamsFileError
    from .placement import Placement as Placement
    from .placement import PlacementError as PlacementError
    from .placement import plan as plan
    from .procs import children as children
    from .procs import run_in_thread as run_in_thread
    from .procs import stall as stall
    from .procs import wait_progress as wait_progress
    from .reference_config import graph_config as graph_config
    from .scenario import Scenario as Scenario
    from .scenario import all_named as all_named
    from .scenario import apply_overrides as apply_overrides
    from .scenario import apply_params as apply_params
    from .scenario import from_dict as from_dict
    from .scenario import load as load
    from .scenario import named as named

#: name -> the module that defines it (imported when first asked for: a process that
#: needs one module does not pay for the others)
_WHERE = {
    "Scenario": "scenario",
    "named": "scenario",
    "all_named": "scenario",
    "load": "scenario",
    "apply_overrides": "scenario",
    "apply_params": "scenario",
    "from_dict": "scenario",
    "ScenarioError": "checks",
    "validate": "checks",
    "DomainLease": "domain",
    "RunError": "domain",
    "ros_env": "domain",
    "ParamsFileError": "params_files",
    "Run": "orchestrator",
    "RunResult": "orchestrator",
    "Placement": "placement",
    "PlacementError": "placement",
    "plan": "placement",
    "children": "procs",
    "run_in_thread": "procs",
    "wait_progress": "procs",
    "stall": "procs",
    "graph_config": "reference_config",
    "Faults": "fault_proxy",
    "UdpFaultProxy": "fault_proxy",
}
__all__ = sorted(_WHERE)


__getattr__ = exports(__name__, _WHERE)
