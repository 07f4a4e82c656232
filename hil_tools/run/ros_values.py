"""Values of ROS 2 parameters as Python values (the operator's verbs and the live view)."""

from __future__ import annotations

from typing import Any


def param_value(v: Any) -> Any:
    """The Python value of an rcl_interfaces ParameterValue."""
    field = {
        1: "bool_value",
        2: "integer_value",
        3: "double_value",
        4: "string_value",
        5: "byte_array_value",
        6: "bool_array_value",
        7: "integer_array_value",
        8: "double_array_value",
        9: "string_array_value",
    }.get(v.type)
    if field is None:
        return None
    val = getattr(v, field)
    return list(val) if v.type >= 5 else val
