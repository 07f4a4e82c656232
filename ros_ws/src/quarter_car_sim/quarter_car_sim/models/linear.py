"""Discrete linear maps in plain floats, for the 1 ms path (no numpy per sample).

numpy on 3- and 4-element vectors costs 5-8x plain float arithmetic here (bench/RESULTS.md,
issue 22): a ``4x4 @ 4`` product is a few microseconds of call overhead for 16 multiplications.
An :class:`AffineMap` takes its matrices once, as numpy arrays, and turns them into one Python
function of unrolled multiply-adds (generated source, compiled once), so a step of the quarter
car or of ``G_Act`` costs about as much as the arithmetic itself.

The floating-point operations are fixed and documented: row ``i`` of ``y = M v`` is
``((m_i0 v_0 + m_i1 v_1) + m_i2 v_2) + ...``, left to right over the columns, with the terms
whose coefficient is exactly 0.0 left out (``0.0 * v`` adds nothing to a finite sum); an all-zero
row is ``0.0``. The graph's nodes and the offline reference both step through these maps, so they
compute the same operations and agree to the last bit; against numpy's ``@`` (whose summation
order is its own) they agree to rounding (tests/test_models.py).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

#: A function of plain floats: ``f(*v) -> tuple`` of the map's outputs.
FloatMap = Callable[..., tuple[float, ...]]


def _row_expr(row: Sequence[float], names: Sequence[str], coef: str, i: int) -> str:
    terms = [f"{coef}{i}_{j} * {names[j]}" for j, c in enumerate(row) if c != 0.0]
    return " + ".join(terms) if terms else "0.0"


def compile_map(m: ArrayLike, name: str = "linear_map") -> FloatMap:
    """``y = M v`` as a plain-float function ``f(v_0, ..., v_{n-1}) -> (y_0, ..., y_{r-1})``.

    Parameters
    ----------
    m : array_like, shape (r, n)
        The matrix; must be finite.
    name : str
        The generated function's name (in tracebacks and profiles).
    """
    mat = np.atleast_2d(np.asarray(m, dtype=np.float64))
    if mat.ndim != 2:
        raise ValueError(f"{name}: a matrix is 2-D, got shape {mat.shape}")
    if not np.all(np.isfinite(mat)):
        raise ValueError(f"{name}: the matrix must be finite")
    rows, cols = mat.shape
    args = [f"v{j}" for j in range(cols)]
    env: dict[str, Any] = {}
    for i in range(rows):
        for j in range(cols):
            env[f"m{i}_{j}"] = float(mat[i, j])
    body = ", ".join(_row_expr(mat[i].tolist(), args, "m", i) for i in range(rows))
    src = f"def {name}({', '.join(args)}):\n    return ({body}{',' if rows == 1 else ''})\n"
    code = compile(src, f"<{name}>", "exec")
    exec(code, env)
    fn: FloatMap = env[name]
    return fn


class AffineMap:
    """``x_next = A x + B u`` and ``y = C x + D u`` of a discrete state space, in plain floats.

    Each map is the stacked matrix ``[A B]`` (or ``[C D]``) applied to ``(*x, *u)``
    (:func:`compile_map`): states first, then inputs.

    Parameters
    ----------
    a, b : array_like
        Shapes (n, n) and (n, m).
    c, d : array_like, optional
        Shapes (p, n) and (p, m); without them :meth:`output` is not available.
    """

    def __init__(
        self, a: ArrayLike, b: ArrayLike, c: ArrayLike | None = None, d: ArrayLike | None = None
    ) -> None:
        a_m = np.atleast_2d(np.asarray(a, dtype=np.float64))
        n = a_m.shape[0]
        b_m = np.asarray(b, dtype=np.float64).reshape(n, -1)
        if a_m.shape != (n, n):
            raise ValueError(f"A must be square, got shape {a_m.shape}")
        self.n_states: int = int(n)
        self.n_inputs: int = int(b_m.shape[1])
        self.step: FloatMap = compile_map(np.hstack([a_m, b_m]), "state_step")
        self.output: FloatMap
        if c is not None:
            c_m = np.atleast_2d(np.asarray(c, dtype=np.float64))
            d_m = (
                np.zeros((c_m.shape[0], self.n_inputs))
                if d is None
                else np.asarray(d, dtype=np.float64).reshape(c_m.shape[0], -1)
            )
            if c_m.shape[1] != n:
                raise ValueError(f"C must have {n} columns, got shape {c_m.shape}")
            self.n_outputs: int = int(c_m.shape[0])
            self.output = compile_map(np.hstack([c_m, d_m]), "output_map")
        else:
            self.n_outputs = 0
            self.output = _no_output

    def zero_state(self) -> tuple[float, ...]:
        return (0.0,) * self.n_states


def _no_output(*_v: float) -> tuple[float, ...]:
    raise ValueError("this AffineMap has no output matrices (C, D)")
