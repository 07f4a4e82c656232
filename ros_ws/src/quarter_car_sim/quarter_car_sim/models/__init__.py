"""Pure, typed models of the paper's active air spring HiL system (no rclpy import here)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported where zoh runs: importing the package stays light
    import numpy as np
    from numpy.typing import ArrayLike, NDArray


# the error of a bad parameter and the sample time are the runtime's, shared with every node
from hil_runtime.basics import SAMPLE_TIME_S as SAMPLE_TIME_S
from hil_runtime.basics import ParameterError as ParameterError


def require_positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite number > 0 (or >= 0)."""
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        msg = f"{name} must be finite and {bound}, got {value!r}"
        raise ParameterError(msg)


def zoh(a: ArrayLike, b: ArrayLike, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Zero-order-hold discretization ``(Ad, Bd)`` of ``dx/dt = A x + B u``.

    Exact for inputs held constant over each step:
    ``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)``.
    """
    import numpy as np

    from .matrix import expm

    a_m = np.atleast_2d(np.asarray(a, dtype=np.float64))
    b_m = np.asarray(b, dtype=np.float64).reshape(a_m.shape[0], -1)
    n, m = a_m.shape[0], b_m.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a_m
    big[:n, n:] = b_m
    e: NDArray[np.float64] = expm(big * dt)
    return e[:n, :n], e[:n, n:]
