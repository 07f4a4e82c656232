"""Identification of the strut's components from the bags of their component tests (pure:
numpy and scipy; docs, "Characterize before HiL"). ``scripts/identify`` is the command.

Actuator (``actuator-prbs-hil``): G_Act from u_Act to dF_Act, the rig's measured force minus
its value at the held compression (the mean before the excitation starts), with the paper's
structure of eq. (8) by default (one zero, three poles), in continuous time:

1. the frequency response (Welch, H1 = S_uy / S_uu) and its coherence;
2. a start by Levy's linear least squares with Sanathanan-Koerner iterations on that response,
   with the rig's known force filter (its 2nd-order Butterworth, from the run's parameters)
   and the candidate pure delay divided out;
3. the output-error fit in the time domain: the model (zero-order hold at the sample time,
   the pure delay, the rig's force filter) simulated on the recorded u_Act, its parameters
   adjusted by least squares to the measured force of the first ``1 - holdout`` of the record;
   every pure delay of 0..``max_delay`` samples is tried and the best kept;
4. its quality: the fit (``100 (1 - ||y - y_hat|| / ||y - mean y||)`` %) on the held-out rest
   of the record, simulated free from its start; 95 % confidence intervals of the parameters
   from the fit's Jacobian (``s^2 (J^T J)^-1``; the filtered sensor noise is not white, so they
   are somewhat too narrow), and of the DC gain and the -3 dB frequency by the delta method.

Air spring (``spring-sine-grid-hil``): per dwell (amplitude x frequency) the first harmonic of
the measured compression and force over the measured cycles (least squares on sin, cos and a
constant), the force's divided by the force filter's response at that frequency: the dynamic
stiffness ``K* = F_1 / z_1``, its magnitude and loss angle, and the hysteresis loop. Fitted:

* the linear model: storage stiffness ``c`` (the mean of Re K*) and an equivalent viscous
  damping ``d_eq`` (least squares ``Im K* = d_eq omega``);
* the thermodynamic model of section 3 (``quarter_car_sim.models.air_spring``) by least
  squares on K* over the grid: the gas linearized about the operating point with heat exchange
  of time constant ``tau`` (``K_gas = (c / gamma)(1 + j omega gamma tau) / (1 + j omega tau)``,
  ``c`` its adiabatic stiffness), plus the bellows' friction element (spring ``k_fric`` in
  series with Coulomb friction ``f_fric``) by its describing function at the dwell's amplitude
  ``A``: ``k_fric`` for ``A <= x_y = f_fric / k_fric``, else ``Re = k_fric / pi (t - sin 2t / 2)``
  with ``cos t = 1 - 2 x_y / A`` and ``Im = 4 f_fric (A - x_y) / (pi A^2)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, signal

from quarter_car_sim.excitation import Dwell
from quarter_car_sim.models.air_spring import GAMMA_AIR

#: a fitted air spring's stiffness is searched in these bounds [N/m] (a strut, not a bridge)
_K_BOUNDS = (1.0, 1e8)


class IdentificationError(ValueError):
    """The data cannot give the fit asked for (the message says why)."""


# ------------------------------------------------------------------------- common helpers
def filter_response(ba: tuple[np.ndarray, np.ndarray], f_hz: np.ndarray, dt: float) -> np.ndarray:
    """The discrete filter ``ba``'s response at ``f_hz``."""
    _, h = signal.freqz(ba[0], ba[1], worN=np.asarray(f_hz, float), fs=1.0 / dt)
    return np.asarray(h)


def tf_response(num: np.ndarray, den: np.ndarray, f_hz: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * np.asarray(f_hz, float)
    return np.polyval(num, s) / np.polyval(den, s)


def f_3db(num: np.ndarray, den: np.ndarray) -> float:
    """The lowest frequency [Hz] where abs(G) falls to abs(G(0)) / sqrt 2."""
    g0 = abs(np.polyval(num, 0.0) / np.polyval(den, 0.0))
    f = np.logspace(-3, 3, 2000)
    mag = np.abs(tf_response(num, den, f))
    below = np.nonzero(mag < g0 / math.sqrt(2))[0]
    if not below.size or below[0] == 0:
        raise IdentificationError("the fitted model has no -3 dB frequency below 1 kHz")
    i = below[0]

    def gap(x: float) -> float:
        return float(abs(tf_response(num, den, np.asarray([x]))[0]) - g0 / math.sqrt(2))

    return float(optimize.brentq(gap, f[i - 1], f[i]))


def fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """``100 (1 - NRMSE)``, NRMSE = ||y - y_hat|| / ||y - mean y|| (100: perfect)."""
    den = float(np.linalg.norm(y - np.mean(y)))
    return 100.0 * (1.0 - float(np.linalg.norm(y - y_hat)) / den) if den > 0 else float("nan")


# ------------------------------------------------------------------------------ actuator
@dataclass
class ActuatorFit:
    """A fitted G_Act(s) = num(s) / den(s) (descending powers of s, den monic)."""

    num: list[float]
    den: list[float]
    delay_ticks: int
    dc_gain: float
    f_3db_hz: float
    fit_percent_holdout: float
    fit_percent_estimation: float
    ci95: dict[str, list[float]]
    noise_std_n: float
    samples: int
    frf: dict[str, Any] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if k != "frf"}


def _scaled(theta: np.ndarray, nz: int, np_: int, w0: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameters (normalized by powers of ``w0``) -> num, den in s."""
    b, a = theta[: nz + 1], theta[nz + 1 :]
    # G(s) = sum b_i (s/w0)^i / ((s/w0)^n + sum a_i (s/w0)^i): coefficients of s^i scaled
    num = np.asarray([b[i] / w0**i for i in range(nz, -1, -1)])
    den = np.asarray([1.0 / w0**np_] + [a[i] / w0**i for i in range(np_ - 1, -1, -1)])
    return num / den[0], den / den[0]


def _unscaled(num: np.ndarray, den: np.ndarray, nz: int, np_: int, w0: float) -> np.ndarray:
    num, den = np.asarray(num, float) / den[0], np.asarray(den, float) / den[0]
    # in x = s / w0: den(x) = w0^n x^n + ...; normalize its leading coefficient to 1
    lead = w0**np_
    b = [num[nz - i] * w0**i / lead for i in range(nz + 1)]
    a = [den[np_ - i] * w0**i / lead for i in range(np_)]
    return np.asarray(b + a)


def _levy(f: np.ndarray, h: np.ndarray, w: np.ndarray, nz: int, np_: int, w0: float) -> np.ndarray:
    """Sanathanan-Koerner iterated Levy fit of h(f) ~ N(x)/D(x), x = j 2 pi f / w0, D monic;
    returns the scaled parameters (b_0..b_nz, a_0..a_{np-1})."""
    x = 2j * np.pi * f / w0
    wk = w.astype(float)
    theta = np.zeros(nz + 1 + np_)
    for _ in range(8):
        cols = [x**i for i in range(nz + 1)] + [-h * x**i for i in range(np_)]
        a_mat = np.stack(cols, axis=1) * wk[:, None]
        rhs = h * x**np_ * wk
        a_ri = np.concatenate([a_mat.real, a_mat.imag])
        r_ri = np.concatenate([rhs.real, rhs.imag])
        theta = np.linalg.lstsq(a_ri, r_ri, rcond=None)[0]
        d = x**np_ + sum(theta[nz + 1 + i] * x**i for i in range(np_))
        wk = w / np.maximum(np.abs(d), 1e-12)
    return theta


def _stabilize(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """Poles reflected into the left half plane."""
    p = np.roots(den)
    p = np.where(p.real > 0, -p.real + 1j * p.imag, p)
    return np.real(np.poly(p))


def _simulate(
    num: np.ndarray,
    den: np.ndarray,
    u: np.ndarray,
    delay: int,
    dt: float,
    filt: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    bd, ad, _ = signal.cont2discrete((num, den), dt, method="zoh")
    y = signal.lfilter(np.ravel(bd), ad, u)
    if delay:
        y = np.concatenate([np.zeros(delay), y[:-delay]])
    return np.asarray(signal.lfilter(filt[0], filt[1], y))


@dataclass
class _Frf:
    f: np.ndarray
    h1: np.ndarray
    coh: np.ndarray
    band: np.ndarray


def _frf(u: np.ndarray, y: np.ndarray, dt: float, f_max_hz: float, n_par: int) -> _Frf:
    """H1 = S_uy / S_uu and the coherence (Welch); ``band``: where the fit looks."""
    nper = min(4096, u.size // 4)
    fs = 1.0 / dt
    f, s_uy = signal.csd(u, y, fs=fs, nperseg=nper)
    _, s_uu = signal.welch(u, fs=fs, nperseg=nper)
    _, coh = signal.coherence(u, y, fs=fs, nperseg=nper)
    band = (f > 0) & (f <= f_max_hz) & (coh > 0.5)
    if np.count_nonzero(band) < 3 * n_par:
        raise IdentificationError(
            f"too few frequencies with coherence > 0.5 below {f_max_hz:g} Hz for {n_par} parameters"
        )
    return _Frf(f, s_uy / np.maximum(s_uu, 1e-300), coh, band)


def _starts(
    fr: _Frf,
    dt: float,
    filt: tuple[np.ndarray, np.ndarray],
    order: tuple[int, int],
    w0: float,
    max_delay: int,
) -> list[tuple[float, int, np.ndarray]]:
    """A Levy start for every candidate delay, with its weighted misfit of the response."""
    nz, np_ = order
    f, band = fr.f[fr.band], fr.coh[fr.band]
    hf = filter_response(filt, f, dt)
    out = []
    for d in range(max_delay + 1):
        hg = fr.h1[fr.band] / (hf * np.exp(-2j * np.pi * f * d * dt))
        num0, den0 = _scaled(_levy(f, hg, band, nz, np_, w0), nz, np_, w0)
        den0 = _stabilize(num0, den0)
        miss = band * np.abs(tf_response(num0, den0, f) - hg) / np.abs(hg)
        out.append((float(np.sum(miss**2)), d, _unscaled(num0, den0, nz, np_, w0)))
    return out


def _intervals(sol: Any, s2: float, order: tuple[int, int], w0: float) -> dict[str, list[float]]:
    """95 % intervals of the coefficients (in s), the DC gain and the -3 dB frequency."""
    nz, np_ = order
    try:
        cov = s2 * np.linalg.inv(sol.jac.T @ sol.jac)
    except np.linalg.LinAlgError as exc:
        raise IdentificationError("the fit's parameters are not identifiable") from exc

    def derived(th: np.ndarray) -> np.ndarray:
        nu, de = _scaled(th, nz, np_, w0)
        return np.asarray([nu[-1] / de[-1], f_3db(nu, de)])

    d0 = derived(sol.x)
    grad = np.empty((2, sol.x.size))
    for i in range(sol.x.size):
        step = 1e-6 * max(abs(sol.x[i]), 1e-6)
        th = sol.x.copy()
        th[i] += step
        grad[:, i] = (derived(th) - d0) / step
    dhalf = 1.96 * np.sqrt(np.maximum(np.diag(grad @ cov @ grad.T), 0.0))
    half = 1.96 * np.sqrt(np.maximum(np.diag(cov), 0.0))
    names = [f"num_s{i}" for i in range(nz + 1)] + [f"den_s{i}" for i in range(np_)]
    powers = list(range(nz + 1)) + list(range(np_))
    ci = {
        n: [(sol.x[i] + sg * half[i]) * w0 ** (np_ - p) for sg in (-1, 1)]
        for i, (n, p) in enumerate(zip(names, powers, strict=True))
    }
    ci["dc_gain"] = [d0[0] - dhalf[0], d0[0] + dhalf[0]]
    ci["f_3db_hz"] = [d0[1] - dhalf[1], d0[1] + dhalf[1]]
    return ci


def _actuator_data(
    u: np.ndarray, force: np.ndarray, start: int, n_zeros: int, n_poles: int, holdout: float
) -> tuple[np.ndarray, np.ndarray]:
    """The excitation and the force about its offset, from ``start`` on; refuses what cannot
    be fitted, naming why."""
    if n_zeros < 0 or n_poles < 1 or n_zeros >= n_poles:
        raise IdentificationError("need 0 <= zeros < poles (a strictly proper G_Act)")
    if not 0.05 <= holdout <= 0.8:
        raise IdentificationError("holdout must be in 0.05 .. 0.8")
    u, force = np.asarray(u, float), np.asarray(force, float)
    if u.shape != force.shape or start < 10 or force.size - start < 2000:
        raise IdentificationError(
            "need the same ticks for u and the force, at least 10 samples before the "
            "excitation and 2 s of it"
        )
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(force))):
        raise IdentificationError("u_Act or the force has non-finite samples")
    uu, yy = u[start:], force[start:] - float(np.mean(force[start // 2 : start]))
    if np.std(uu) == 0:
        raise IdentificationError("u_Act is constant: no excitation in this run")
    return uu, yy


def _model_response(
    num: np.ndarray,
    den: np.ndarray,
    f: np.ndarray,
    dt: float,
    filt: tuple[np.ndarray, np.ndarray],
    delay: int,
) -> np.ndarray:
    """The fitted model's response as simulated: zero-order hold, the pure delay, the force
    filter."""
    bd, ad, _ = signal.cont2discrete((num, den), dt, method="zoh")
    out: np.ndarray = (
        filter_response((np.ravel(bd), np.ravel(ad)), f, dt)
        * filter_response(filt, f, dt)
        * np.exp(-2j * np.pi * f * delay * dt)
    )
    return out


def fit_actuator(
    u: np.ndarray,
    force: np.ndarray,
    dt: float,
    filt: tuple[np.ndarray, np.ndarray],
    start: int,
    n_zeros: int = 1,
    n_poles: int = 3,
    holdout: float = 0.3,
    max_delay: int = 8,
    f_max_hz: float = 100.0,
) -> ActuatorFit:
    """G_Act from the force demand ``u`` and the rig's measured force ``force`` (one value per
    sample, the same ticks), the excitation starting at sample ``start`` (the force before it
    is the offset at the held compression). See the module docstring."""
    uu, yy = _actuator_data(u, force, start, n_zeros, n_poles, holdout)
    n_est = round(yy.size * (1 - holdout))
    order = (n_zeros, n_poles)
    fr = _frf(uu[:n_est], yy[:n_est], dt, f_max_hz, n_zeros + n_poles)
    w0 = 2 * np.pi * max(1.0, float(np.median(fr.f[fr.band])))
    starts = _starts(fr, dt, filt, order, w0, max_delay)
    d_best = min(starts)[1]
    best: tuple[float, int, Any] | None = None
    for _, d, theta0 in starts:
        if abs(d - d_best) > 1:  # the output-error fit only near the best start
            continue

        def resid(th: np.ndarray, d: int = d) -> np.ndarray:
            num, den = _scaled(th, n_zeros, n_poles, w0)
            if not np.all(np.isfinite(den)) or np.any(np.roots(den).real >= 0):
                return np.full(n_est, 1e6)
            r: np.ndarray = _simulate(num, den, uu[:n_est], d, dt, filt) - yy[:n_est]
            return r

        sol = optimize.least_squares(resid, theta0, x_scale="jac", max_nfev=400)
        if best is None or sol.cost < best[0]:
            best = (float(sol.cost), d, sol)
    assert best is not None
    _, delay, sol = best
    num, den = _scaled(sol.x, n_zeros, n_poles, w0)
    y_hat = _simulate(num, den, uu, delay, dt, filt)
    s2 = 2 * sol.cost / max(1, n_est - sol.x.size)
    ci = _intervals(sol, s2, order, w0)
    f = fr.f
    h_model = _model_response(num, den, f, dt, filt, delay)
    return ActuatorFit(
        num=[float(v) for v in num],
        den=[float(v) for v in den],
        delay_ticks=delay,
        dc_gain=float(num[-1] / den[-1]),
        f_3db_hz=f_3db(num, den),
        fit_percent_holdout=fit_percent(yy[n_est:], y_hat[n_est:]),
        fit_percent_estimation=fit_percent(yy[:n_est], y_hat[:n_est]),
        ci95=ci,
        noise_std_n=float(math.sqrt(s2)),
        samples=int(yy.size),
        frf=_fit_record(fr, h_model, yy, y_hat, dt, n_est),
    )


def _fit_record(
    fr: Any, h_model: np.ndarray, yy: np.ndarray, y_hat: np.ndarray, dt: float, n_est: int
) -> dict[str, Any]:
    """The fit's record for its figure: measured and model responses, and the time series
    (every tenth sample) with the start of the holdout."""
    return {
        "f_hz": fr.f.tolist(),
        "measured_re": fr.h1.real.tolist(),
        "measured_im": fr.h1.imag.tolist(),
        "model_re": h_model.real.tolist(),
        "model_im": h_model.imag.tolist(),
        "coherence": fr.coh.tolist(),
        "t_s": (np.arange(yy.size) * dt).tolist()[::10],
        "y": yy.tolist()[::10],
        "y_hat": y_hat.tolist()[::10],
        "holdout_from_s": n_est * dt,
    }


# ---------------------------------------------------------------------------- air spring
@dataclass
class DwellStiffness:
    """The dynamic stiffness of one dwell."""

    amplitude_m: float  # commanded
    frequency_hz: float
    amplitude_meas_m: float  # |z_1| measured
    k_abs: float  # |K*| [N/m]
    loss_deg: float  # arg K* [deg]
    k_storage: float  # Re K*
    k_loss: float  # Im K*
    loop_z: list[float] = field(default_factory=list, repr=False)
    loop_f: list[float] = field(default_factory=list, repr=False)

    @property
    def kstar(self) -> complex:
        return complex(self.k_storage, self.k_loss)


def _harmonic(x: np.ndarray, w: float, dt: float) -> complex:
    """The first harmonic of ``x`` at ``w`` [rad/s], as the phasor X with x ~ Re(X e^{jwt})
    (least squares on cos, sin, a constant and a linear drift: the force drifts slowly while
    the air's mean temperature settles)."""
    t = np.arange(x.size) * dt
    m = np.stack([np.cos(w * t), np.sin(w * t), np.ones_like(t), t - t.mean()], axis=1)
    (a, b, _c, _d), *_ = np.linalg.lstsq(m, x, rcond=None)
    return complex(a, -b)


def lag_ticks(z_set: np.ndarray, z_meas: np.ndarray, max_lag: int = 200) -> int:
    """The delay of the measured compression behind the commanded one (cross-correlation)."""
    best, arg = -np.inf, 0
    n = z_set.size
    for k in range(max_lag + 1):
        c = float(np.dot(z_set[: n - k], z_meas[k:]))
        if c > best:
            best, arg = c, k
    return arg


def dwell_stiffness(
    z_meas: np.ndarray,
    f_meas: np.ndarray,
    dwells: list[Dwell],
    dt: float,
    filt: tuple[np.ndarray, np.ndarray],
    lag: int,
    loop_points: int = 400,
) -> list[DwellStiffness]:
    """K* of every dwell, from its measured cycles shifted by ``lag`` samples."""
    out = []
    for d in dwells:
        a, b = d.measure_start + lag, d.measure_end + lag
        if b > z_meas.size:
            raise IdentificationError(
                f"the record ends before the dwell {d.amplitude_m * 1e3:g} mm at "
                f"{d.frequency_hz:g} Hz was measured"
            )
        w = 2 * np.pi * d.frequency_hz
        z1 = _harmonic(z_meas[a:b], w, dt)
        f1 = _harmonic(f_meas[a:b], w, dt) / complex(
            filter_response(filt, np.asarray([d.frequency_hz]), dt)[0]
        )
        if abs(z1) < 1e-9:
            raise IdentificationError(
                f"no motion in the dwell {d.amplitude_m * 1e3:g} mm at {d.frequency_hz:g} Hz "
                "(the rig did not follow)"
            )
        k = f1 / z1
        step = max(1, (b - a) // loop_points)
        out.append(
            DwellStiffness(
                amplitude_m=d.amplitude_m,
                frequency_hz=d.frequency_hz,
                amplitude_meas_m=abs(z1),
                k_abs=abs(k),
                loss_deg=math.degrees(math.atan2(k.imag, k.real)),
                k_storage=k.real,
                k_loss=k.imag,
                loop_z=z_meas[a:b:step].tolist(),
                loop_f=(f_meas[a:b:step] - np.mean(f_meas[a:b])).tolist(),
            )
        )
    return out


def friction_describing(amplitude: np.ndarray, k_fric: float, f_fric: float) -> np.ndarray:
    """The describing function (complex stiffness) of a spring ``k_fric`` in series with
    Coulomb friction ``f_fric`` at amplitude ``amplitude`` (see the module docstring)."""
    a = np.asarray(amplitude, float)
    if k_fric <= 0 or f_fric <= 0:
        return np.zeros(a.shape, complex)
    xy = f_fric / k_fric
    out = np.full(a.shape, complex(k_fric, 0.0))
    big = a > xy
    t = np.arccos(np.clip(1 - 2 * xy / a[big], -1.0, 1.0))
    out[big] = k_fric / np.pi * (t - 0.5 * np.sin(2 * t)) + 1j * 4 * f_fric * (a[big] - xy) / (
        np.pi * a[big] ** 2
    )
    return out


def thermo_kstar(
    f_hz: np.ndarray, amplitude: np.ndarray, c: float, tau: float, k_fric: float, f_fric: float
) -> np.ndarray:
    """K* of the thermodynamic air spring with friction (module docstring)."""
    jw = 2j * np.pi * np.asarray(f_hz, float)
    gas = (c / GAMMA_AIR) * (1 + jw * GAMMA_AIR * tau) / (1 + jw * tau)
    out: np.ndarray = gas + friction_describing(amplitude, k_fric, f_fric)
    return out


@dataclass
class SpringFit:
    """The air spring's models fitted to a grid of dwells."""

    linear: dict[str, Any]
    thermo: dict[str, float]
    thermo_ci95: dict[str, list[float]]
    thermo_rms_rel_error: float
    dwells: list[DwellStiffness] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "linear": self.linear,
            "thermo": self.thermo,
            "thermo_ci95": self.thermo_ci95,
            "thermo_rms_rel_error": self.thermo_rms_rel_error,
            "dwells": [
                {
                    "amplitude_mm": d.amplitude_m * 1e3,
                    "frequency_hz": d.frequency_hz,
                    "amplitude_measured_mm": d.amplitude_meas_m * 1e3,
                    "k_abs_n_per_m": d.k_abs,
                    "loss_angle_deg": d.loss_deg,
                }
                for d in self.dwells
            ],
        }


def _half_widths(sol: Any, dof: int) -> np.ndarray:
    """The 95 % half-widths of a least-squares fit's parameters (its Jacobian's covariance);
    infinite where it is singular."""
    s2 = 2 * sol.cost / dof
    try:
        cov = s2 * np.linalg.inv(sol.jac.T @ sol.jac)
        half: np.ndarray = 1.96 * np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        half = np.full(4, np.inf)
    return half


def _storage_by_amplitude(dwells: list[DwellStiffness]) -> dict[float, float]:
    """The mean storage stiffness of the dwells of each amplitude, by amplitude in mm."""
    return {
        round(a * 1e3, 6): float(np.mean([d.k_storage for d in dwells if d.amplitude_m == a]))
        for a in sorted({d.amplitude_m for d in dwells})
    }


def fit_spring(dwells: list[DwellStiffness]) -> SpringFit:
    """The linear and the thermodynamic model fitted to the dwells' K* (module docstring)."""
    if len(dwells) < 4:
        raise IdentificationError("need at least 4 dwells to fit the air spring")
    f = np.asarray([d.frequency_hz for d in dwells])
    amp = np.asarray([d.amplitude_meas_m for d in dwells])
    k = np.asarray([d.kstar for d in dwells])
    w = 2 * np.pi * f
    c_lin = float(np.mean(k.real))
    d_eq = float(np.sum(k.imag * w) / np.sum(w * w))

    def resid(p: np.ndarray) -> np.ndarray:
        c, log_tau, k_fric, f_fric = p
        m = thermo_kstar(f, amp, c, 10.0**log_tau, k_fric, f_fric)
        r = (m - k) / np.abs(k)
        return np.concatenate([r.real, r.imag])

    # starts: the gas from the largest amplitudes' storage stiffness, the friction from the
    # small amplitudes' excess stiffness and the large ones' loss
    big = amp >= np.max(amp) * 0.99
    small = amp <= np.min(amp) * 1.01
    k_fric0 = max(1.0, float(np.mean(k.real[small]) - np.mean(k.real[big])))
    f_fric0 = max(0.1, float(np.mean(k.imag[big]) * np.pi * np.max(amp) / 4))
    best = None
    for log_tau0 in (-1.0, 0.0, 1.0):
        sol = optimize.least_squares(
            resid,
            [max(c_lin - k_fric0 / 2, 1.0), log_tau0, k_fric0, f_fric0],
            bounds=([_K_BOUNDS[0], -3.0, 0.0, 0.0], [_K_BOUNDS[1], 4.0, 1e8, 1e5]),
            x_scale=[c_lin, 1.0, k_fric0, f_fric0],
        )
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    half = _half_widths(best, max(1, 2 * len(dwells) - 4))
    c, log_tau, k_fric, f_fric = (float(v) for v in best.x)
    tau = 10.0**log_tau
    by_amp = _storage_by_amplitude(dwells)
    return SpringFit(
        linear={
            "stiffness_n_per_m": c_lin,
            "damping_ns_per_m": d_eq,
            "stiffness_by_amplitude_mm": by_amp,
        },
        thermo={
            "stiffness_n_per_m": c,
            "tau_th_s": tau,
            "k_fric_n_per_m": k_fric,
            "f_fric_n": f_fric,
        },
        thermo_ci95={
            "stiffness_n_per_m": [c - half[0], c + half[0]],
            "tau_th_s": [10.0 ** (log_tau - half[1]), 10.0 ** (log_tau + half[1])],
            "k_fric_n_per_m": [k_fric - half[2], k_fric + half[2]],
            "f_fric_n": [f_fric - half[3], f_fric + half[3]],
        },
        thermo_rms_rel_error=float(math.sqrt(np.mean(resid(best.x) ** 2))),
        dwells=dwells,
    )
