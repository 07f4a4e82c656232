"""The command-line front ends of ``scripts/`` that have no library module of their own
(run_scenario, identify, demo) and the operator's ``ros2`` verbs. Each module has ``parser()``
and ``main(argv)``.
"""

from __future__ import annotations

__all__: list[str] = []
