"""Helpers of the graph tests (they live in hil_tools.run.procs, shared with the fault campaign)."""

from __future__ import annotations

from hil_tools.run.procs import at_graph_priority, children, run_in_thread, stall, wait_progress

__all__ = ["at_graph_priority", "children", "run_in_thread", "stall", "wait_progress"]
