"""The two matrix functions the nodes need at start-up, in numpy alone.

A node discretizes its model once when it starts: the quarter car's and the actuator's
zero-order hold (``expm``), the stochastic road's covariance-matched noise (``expm``) and its
stationary start (a continuous Lyapunov equation). With ``scipy.linalg`` for these, every such
node imported it, about 0.4 s of CPU per process here (scipy 1.17 builds its array-API
namespace and parses docstrings on import) and so per node and per run. The exponential is
scipy's algorithm; the Lyapunov equation, of 3 states here, is solved in its Kronecker form.
``tests/test_models.py`` checks both against scipy: the exponential to a few units of
round-off on the models' own matrices (and on random ones whose norms take every Pade degree
and the squaring), the Lyapunov solve to 1e-12 on the road's and the quarter car's.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Pade coefficients b_0 .. b_m of the degree-m approximant of exp (Higham 2005, eq. 2.4)
_PADE: dict[int, tuple[float, ...]] = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (
        17643225600.0,
        8821612800.0,
        2075673600.0,
        302702400.0,
        30270240.0,
        2162160.0,
        110880.0,
        3960.0,
        90.0,
        1.0,
    ),
    13: (
        64764752532480000.0,
        32382376266240000.0,
        7771770303897600.0,
        1187353796428800.0,
        129060195264000.0,
        10559470521600.0,
        670442572800.0,
        33522128640.0,
        1323241920.0,
        40840800.0,
        960960.0,
        16380.0,
        182.0,
        1.0,
    ),
}
#: the largest ``max(d_2j, d_2j+2)`` (``d_k = ||A^k||_1^(1/k)``) for which degree m is accurate
#: to double precision (Al-Mohy and Higham 2009, table 3.1; 4.25 for m = 13 with section 5's
#: correction ``ell``)
_THETA: dict[int, float] = {
    3: 1.495585217958292e-2,
    5: 2.539398330063230e-1,
    7: 9.504178996162932e-1,
    9: 2.097847961257068e0,
    13: 4.25,
}
#: 1 / |c_2m+1|, the leading coefficient of the degree-m approximant's backward error series
_C_RECIP: dict[int, float] = {
    3: 100800.0,
    5: 10059033600.0,
    7: 4487938430976000.0,
    9: 5914384781877411840000.0,
    13: 113250775606021113483283660800000000.0,
}
_UNIT_ROUNDOFF = 2.0**-53


def expm(matrix: ArrayLike) -> NDArray[np.float64]:
    """The matrix exponential of a real square matrix, by scaling and squaring with a Pade
    approximant: Al-Mohy and Higham 2009 ("A new scaling and squaring algorithm for the matrix
    exponential", algorithm 5.1), the algorithm of ``scipy.linalg.expm``, with the exact
    1-norms of the powers (the matrices here are small)."""
    a = np.asarray(matrix, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {a.shape}")
    n = a.shape[0]
    if n == 0:
        return np.empty((0, 0))
    if not np.all(np.isfinite(a)):
        raise ValueError("expm needs a finite matrix")
    eye = np.eye(n)
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a2 @ a4
    d4, d6 = _norm1(a4) ** 0.25, _norm1(a6) ** (1 / 6)
    eta = max(d4, d6)
    low: list[tuple[int, tuple[NDArray[np.float64], ...]]] = [(3, (a2,)), (5, (a2, a4))]
    for m, powers in low:
        if eta <= _THETA[m] and _ell(a, m) == 0:
            return _pade_ratio(*_pade_low(a, powers, _PADE[m], eye))
    a8 = a4 @ a4
    d8 = _norm1(a8) ** 0.125
    eta3 = max(d6, d8)
    low = [(7, (a2, a4, a6)), (9, (a2, a4, a6, a8))]
    for m, powers in low:
        if eta3 <= _THETA[m] and _ell(a, m) == 0:
            return _pade_ratio(*_pade_low(a, powers, _PADE[m], eye))
    d10 = _norm1(a4 @ a6) ** 0.1
    eta5 = min(eta3, max(d8, d10))
    s = max(0, math.ceil(math.log2(eta5 / _THETA[13]))) if eta5 > 0 else 0
    s += _ell(a / 2.0**s, 13)
    a, a2, a4, a6 = a / 2.0**s, a2 / 4.0**s, a4 / 16.0**s, a6 / 64.0**s
    b = _PADE[13]
    u = a @ (
        a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye
    )
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    r = _pade_ratio(u, v)
    for _ in range(s):
        r = r @ r
    return r


def _norm1(a: NDArray[np.float64]) -> float:
    return float(np.max(np.sum(np.abs(a), axis=0)))


def _ell(a: NDArray[np.float64], m: int) -> int:
    """The extra squarings that keep degree m's backward error below the unit roundoff for a
    non-normal ``a`` (Al-Mohy and Higham 2009, eq. 5.1)."""
    p = 2 * m + 1
    abs_a = np.abs(a)
    power = abs_a
    for _ in range(p - 1):
        power = power @ abs_a
    norm_p = _norm1(power)
    if norm_p == 0.0:
        return 0
    alpha = norm_p / (_norm1(a) * _C_RECIP[m])
    return max(0, math.ceil(math.log2(alpha / _UNIT_ROUNDOFF) / (2 * m)))


def _pade_low(
    a: NDArray[np.float64],
    powers: tuple[NDArray[np.float64], ...],
    b: tuple[float, ...],
    eye: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(U, V)`` of a degree-m approximant, m <= 9: U odd and V even in A (``powers`` are
    A^2, A^4, ...)."""
    u_sum = b[1] * eye
    v = b[0] * eye
    for j, power in enumerate(powers, start=1):
        v = v + b[2 * j] * power
        u_sum = u_sum + b[2 * j + 1] * power
    return a @ u_sum, v


def _pade_ratio(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(V - U)^-1 (V + U)``, the Pade approximant from its odd and even parts."""
    return np.linalg.solve(v - u, v + u).astype(np.float64, copy=False)


def solve_continuous_lyapunov(a_in: ArrayLike, q_in: ArrayLike) -> NDArray[np.float64]:
    """``X`` with ``A X + X A^T = Q`` (scipy.linalg's convention), for the small matrices of the
    models: the Kronecker form ``(I (x) A + A (x) I) vec(X) = vec(Q)``, solved by LU."""
    a = np.asarray(a_in, dtype=np.float64)
    q = np.asarray(q_in, dtype=np.float64)
    n = int(a.shape[0])
    if a.shape != (n, n) or q.shape != (n, n):
        raise ValueError(f"Lyapunov: A {a.shape} and Q {q.shape} must be square and alike")
    eye = np.eye(n)
    k = np.kron(eye, a) + np.kron(a, eye)
    # vec by columns (Fortran order): vec(A X) = (I (x) A) vec(X), vec(X A^T) = (A (x) I) vec(X)
    x = np.linalg.solve(k, q.reshape(-1, order="F")).reshape((n, n), order="F")
    return x.astype(np.float64, copy=False)
