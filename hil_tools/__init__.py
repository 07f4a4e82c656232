"""Orchestration and bag analysis of the active air spring HiL graph (scripts/ use these)."""
