"""Pure, typed models of the paper's active air spring HiL system (no rclpy import here)."""

from __future__ import annotations


class ParameterError(ValueError):
    """A model parameter is outside its physical range."""


SAMPLE_TIME_S: float = 1e-3
"""The HiL sampling time of the paper (section 5): 1 ms."""


def require_positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite number > 0 (or >= 0)."""
    import math

    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        msg = f"{name} must be finite and {bound}, got {value!r}"
        raise ParameterError(msg)


def zoh(a, b, dt: float):
    """Zero-order-hold discretization ``(Ad, Bd)`` of ``dx/dt = A x + B u``.

    Exact for inputs held constant over each step: ``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)``.
    """
    import numpy as np
    from scipy.linalg import expm

    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]
