"""Controller design (paper section 4) with its command: the design model and the closed loop's
sigmas by Lyapunov (model), the structured and free H2 designs under eq. (10)'s limits and their
export (synthesis), the Pareto lines of Fig. 8 (pareto) and ``scripts/design_controller``
(command).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil_tools import exports

if TYPE_CHECKING:
    from .model import DesignModel as DesignModel
    from .model import Sigmas as Sigmas
    from .model import UnstableError as UnstableError
    from .model import cost as cost
    from .model import design_model as design_model
    from .model import evaluate as evaluate
    from .pareto import pareto_lines as pareto_lines
    from .synthesis import DesignError as DesignError
    from .synthesis import FreeDesign as FreeDesign
    from .synthesis import Limits as Limits
    from .synthesis import StaticDesign as StaticDesign
    from .synthesis import export_state_space as export_state_space
    from .synthesis import export_static as export_static
    from .synthesis import free_h2 as free_h2
    from .synthesis import optimize_static as optimize_static

#: name -> the module that defines it (imported when first asked for: a process that
#: needs one module does not pay for the others)
_WHERE = {
    "DesignModel": "model",
    "design_model": "model",
    "evaluate": "model",
    "Sigmas": "model",
    "cost": "model",
    "UnstableError": "model",
    "optimize_static": "synthesis",
    "free_h2": "synthesis",
    "export_static": "synthesis",
    "export_state_space": "synthesis",
    "DesignError": "synthesis",
    "Limits": "synthesis",
    "StaticDesign": "synthesis",
    "FreeDesign": "synthesis",
    "pareto_lines": "pareto",
}
__all__ = sorted(_WHERE)


__getattr__ = exports(__name__, _WHERE)
