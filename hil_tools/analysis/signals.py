"""Signal processing for the bag analysis: band-limited sigma, ISO 2631-1 W_k weighting, and
the H1 frequency-response estimate with coherence (pure numpy/scipy)."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal


def band_std(x: np.ndarray, dt: float, f_lo: float, f_hi: float) -> float:
    """Standard deviation of ``x`` within ``[f_lo, f_hi]`` Hz (ideal FFT band pass, Parseval)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, dt)
    spec[(f < f_lo) | (f > f_hi)] = 0.0
    return float(np.std(np.fft.irfft(spec, n=x.size)))


#: half-width of the periodogram smoothing behind :func:`std_ci`'s degrees of freedom [bins]
SMOOTH_BINS = 5


def std_ci(
    x: np.ndarray,
    dt: float,
    f_lo: float | None = None,
    f_hi: float | None = None,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """Confidence interval of the standard deviation of ``x`` (within ``[f_lo, f_hi]`` Hz when
    given, as :func:`band_std`) for a stationary Gaussian signal.

    The variance is a sum of periodogram ordinates, each ``S_k chi^2_2 / 2`` and independent;
    the sum is taken as ``chi^2_nu`` scaled, with Satterthwaite's degrees of freedom
    ``nu = 2 (sum S_k)^2 / sum S_k^2``, ``S_k`` the periodogram smoothed over
    ``2 SMOOTH_BINS + 1`` bins. Checked by simulation (tests/test_signals.py): 95 % intervals
    of band-pass noise hold the true sigma in 94-95 % of 20 s records.
    A correlated signal has few degrees of freedom: a 20 s window has about 19 bins in
    0.1-1 Hz, ``nu`` at most 38, and the 95 % interval of its sigma is then -18 % ... +29 %.

    Returns ``(low, high, nu)``.
    """
    from scipy import stats

    x = np.asarray(x, dtype=float) - np.mean(x)
    p = np.abs(np.fft.rfft(x)) ** 2
    # S_k: the periodogram smoothed over 2 SMOOTH_BINS + 1 bins (a raw P_k^2 makes nu noisy)
    w = 2 * SMOOTH_BINS + 1
    spec = np.convolve(p, np.ones(w) / w, mode="same")
    f = np.fft.rfftfreq(x.size, dt)
    sel = f > 0
    if f_lo is not None:
        sel &= f >= f_lo
    if f_hi is not None:
        sel &= f <= f_hi
    spec = spec[sel]
    if spec.size == 0 or not np.any(spec > 0):
        return math.nan, math.nan, 0.0
    nu = float(2 * spec.sum() ** 2 / np.sum(spec**2))
    banded = f_lo is not None or f_hi is not None
    s = band_std(x, dt, f_lo or 0.0, math.inf if f_hi is None else f_hi) if banded else np.std(x)
    a = (1 - level) / 2
    s = float(s)
    lo = s * math.sqrt(nu / stats.chi2.ppf(1 - a, nu))
    hi = s * math.sqrt(nu / stats.chi2.ppf(a, nu))
    return lo, hi, nu


def wk_response(f_hz: np.ndarray) -> np.ndarray:
    """ISO 2631-1:1997 frequency weighting W_k (vertical, seated), complex, at ``f_hz``.

    Product of the band limitation (2nd-order Butterworth high pass at f1 = 0.4 Hz and low pass
    at f2 = 100 Hz), the acceleration-velocity transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and the
    upward step (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91), as in the standard's
    Annex A.
    """
    s = 2j * math.pi * np.asarray(f_hz, dtype=float)
    w1, w2 = 2 * math.pi * 0.4, 2 * math.pi * 100.0
    w3 = w4 = 2 * math.pi * 12.5
    w5, w6 = 2 * math.pi * 2.37, 2 * math.pi * 3.35
    q1 = q2 = 1 / math.sqrt(2)
    q4, q5, q6 = 0.63, 0.91, 0.91
    hh = s**2 / (s**2 + s * w1 / q1 + w1**2)
    hl = 1 / (1 + s / (q2 * w2) + (s / w2) ** 2)
    ht = (1 + s / w3) / (1 + s / (q4 * w4) + (s / w4) ** 2)
    hs = (1 + s / (q5 * w5) + (s / w5) ** 2) / (1 + s / (q6 * w6) + (s / w6) ** 2) * (w5 / w6) ** 2
    return hh * hl * ht * hs


def wk_rms(x: np.ndarray, dt: float) -> float:
    """r.m.s. of ``x`` weighted with W_k, applied in the frequency domain (zero phase error)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, dt)
    w = np.zeros(f.size, dtype=complex)
    w[1:] = wk_response(f[1:])
    return float(np.sqrt(np.mean(np.fft.irfft(spec * w, n=x.size) ** 2)))


def h1_estimate(
    u: np.ndarray, y: np.ndarray, dt: float, nperseg: int = 4096
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H1 estimator ``H = P_uy / P_uu`` with Welch averaging (Hann, 50 % overlap) and the
    coherence ``|P_uy|^2 / (P_uu P_yy)``. Returns ``(f, H, coherence)``."""
    fs = 1.0 / dt
    nperseg = min(nperseg, u.size)
    f, puu = signal.welch(u, fs=fs, nperseg=nperseg)
    _, pyy = signal.welch(y, fs=fs, nperseg=nperseg)
    _, puy = signal.csd(u, y, fs=fs, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = puy / puu
        coh = np.abs(puy) ** 2 / (puu * pyy)
    return f, h, coh
