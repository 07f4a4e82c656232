"""Confidence intervals of a run's sigma: they hold the true value as often as they say."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from hil_tools.analysis.signals import band_std, std_ci

DT = 1e-3


def _records(n: int, seed: int) -> tuple[list[np.ndarray], float, float]:
    """``n`` records of 20 s of band-pass noise (0.5-3 Hz, like a body acceleration) and the
    true total and 0.1-1 Hz sigma (from a record 100 times longer)."""
    rng = np.random.default_rng(seed)
    b, a = signal.butter(2, [0.5, 3.0], btype="band", fs=1 / DT)
    long = signal.lfilter(b, a, rng.standard_normal(2_000_000))[10_000:]
    recs = [signal.lfilter(b, a, rng.standard_normal(25_000))[5_000:] for _ in range(n)]
    return recs, float(np.std(long)), band_std(long, DT, 0.1, 1.0)


def test_95_percent_intervals_hold_the_true_sigma_about_95_percent_of_the_time() -> None:
    recs, true, true_band = _records(300, seed=7)
    hit = np.mean([lo <= true <= hi for lo, hi, _ in (std_ci(x, DT) for x in recs)])
    hit_band = np.mean(
        [lo <= true_band <= hi for lo, hi, _ in (std_ci(x, DT, 0.1, 1.0) for x in recs)]
    )
    # binomial spread of 300 trials at p = 0.95: sd 1.3 points
    assert 0.91 <= hit <= 0.99, hit
    assert 0.91 <= hit_band <= 0.99, hit_band


def test_interval_width_follows_the_degrees_of_freedom() -> None:
    """White noise: nu a little under 2 per bin (the smoothed spectrum's own scatter makes it
    conservative by about 1 / (2 SMOOTH_BINS + 1)); the 0.1-1 Hz band of 20 s has 19 bins."""
    x = np.random.default_rng(3).standard_normal(20_000)
    lo, hi, nu = std_ci(x, DT)
    assert 0.88 * x.size <= nu <= x.size
    assert lo < np.std(x) < hi and (hi - lo) / np.std(x) < 0.03
    _, _, nu_band = std_ci(x, DT, 0.1, 1.0)
    assert 25 <= nu_band <= 38


def test_a_constant_signal_has_no_interval() -> None:
    lo, hi, nu = std_ci(np.ones(100), DT)
    assert math.isnan(lo) and math.isnan(hi) and nu == 0.0
