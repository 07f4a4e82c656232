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
