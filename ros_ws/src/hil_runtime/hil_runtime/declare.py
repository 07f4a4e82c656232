"""ROS parameter declaration from a :class:`~hil_runtime.params.ParamTable`."""

from __future__ import annotations

import math
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from .basics import ParameterError
from .params import Param, ParamTable, Value


def descriptor(p: Param) -> ParameterDescriptor:
    """The descriptor of ``p``: its text with unit and choices, range, read-only."""
    d = ParameterDescriptor(description=p.text(), read_only=not p.tunable)
    if p.kind is float:
        # dynamic typing, so that "-p x:=10" (parsed as an integer) is accepted for a float
        d.dynamic_typing = True
        if math.isfinite(p.lo) and math.isfinite(p.hi):
            d.floating_point_range = [
                FloatingPointRange(from_value=float(p.lo), to_value=float(p.hi), step=0.0)
            ]
    elif p.kind is int and math.isfinite(p.lo) and math.isfinite(p.hi):
        d.integer_range = [IntegerRange(from_value=int(p.lo), to_value=int(p.hi), step=1)]
    return d


def declare_table(node: Any, table: ParamTable) -> dict[str, Value]:
    """Declare every parameter of ``table`` on ``node`` and return the checked values.

    A default that depends on earlier parameters is computed from their declared values.
    Raises :class:`~hil_runtime.basics.ParameterError` naming a bad value.
    """
    values: dict[str, Value] = {}
    for p in table.params:
        default = p.default_for(values)
        raw = node.declare_parameter(p.name, default, descriptor(p)).value
        values[p.name] = p.check(raw, node.get_name())
    return values


def reject_undeclared(node: Any) -> None:
    """A parameter given on the command line or in a params file that ``node`` does not
    declare is a typo: refuse to start rather than silently ignore it."""
    given = set(getattr(node, "_parameter_overrides", {}))
    declared = set(getattr(node, "_parameters", {}))
    unknown = sorted(given - declared)
    if unknown:
        raise ParameterError(
            f"{node.get_name()}: unknown parameter(s) {unknown}; declared: {sorted(declared)}"
        )
