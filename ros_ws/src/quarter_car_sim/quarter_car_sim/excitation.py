"""Test signals of the component tests on the rig (pure, no ROS): what a lab runs on its strut
before any HiL run, to identify the air spring and the actuator (docs, "Characterize before HiL").

* :class:`SineGrid`: sine dwells of the compression over a grid of amplitudes and frequencies,
  as a single-axis testing machine runs them for a dynamic stiffness test. Each dwell is faded
  in over one cycle (raised-cosine envelope: the machine is never asked for a velocity step),
  then runs ``settle`` cycles at full amplitude (the thermal state and the friction settle into
  their periodic state), then ``measure`` cycles that are analysed, then fades out over one
  cycle to zero compression. Dwells run in the order amplitude-major, frequency-minor.
* :class:`Chirp`: a linear sweep of the compression (faded in and out over one start cycle).
* :class:`Hold`: the compression held (the actuator test).
* :class:`Excitation`: the force demand u_Act of the actuator test: a PRBS (maximum-length
  sequence, held ``clock_ticks`` samples per bit) or a Schroeder-phased multisine, after
  ``start_s`` of u = 0 (the window in which the spring's share of the force at the held
  compression is measured).

Every program is a function of the sample index only (``value(k)``), so a lockstep run, the
offline reference and the identification see the same signal. :func:`check_program` refuses a
program that would leave the rig's travel, velocity or force envelope, before any run starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .models import SAMPLE_TIME_S, ParameterError


@dataclass(frozen=True)
class Dwell:
    """One dwell of a :class:`SineGrid`: where it runs and where it is measured (ticks)."""

    amplitude_m: float
    frequency_hz: float
    start: int  # first sample of the fade-in
    measure_start: int  # first measured sample
    measure_end: int  # one past the last measured sample
    end: int  # one past the fade-out


def parse_list(text: str, name: str, scale: float = 1.0) -> tuple[float, ...]:
    """``"1, 2.5, 10"`` -> (1.0, 2.5, 10.0) * scale; every value finite and > 0."""
    try:
        vals = tuple(float(x) * scale for x in str(text).replace(";", ",").split(",") if x.strip())
    except ValueError:
        raise ParameterError(
            f"{name} must be a comma-separated list of numbers, got {text!r}"
        ) from None
    if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
        raise ParameterError(f"{name} must list numbers > 0, got {text!r}")
    return vals


def _fade(k: np.ndarray, n: int) -> np.ndarray:
    """Raised-cosine envelope 0 -> 1 over ``n`` samples."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(k / max(n, 1), 0.0, 1.0))


class SineGrid:
    """Sine dwells of the compression (see the module docstring)."""

    def __init__(
        self,
        amplitudes_m: tuple[float, ...],
        frequencies_hz: tuple[float, ...],
        settle_cycles: int = 3,
        measure_cycles: int = 5,
        offset_m: float = 0.0,
        lead_s: float = 0.5,
        dt: float = SAMPLE_TIME_S,
    ) -> None:
        if settle_cycles < 0 or measure_cycles < 1:
            raise ParameterError("settle_cycles must be >= 0 and measure_cycles >= 1")
        nyq = 0.5 / dt
        if max(frequencies_hz) >= nyq / 5:
            raise ParameterError(
                f"test frequencies must stay below {nyq / 5:g} Hz (10 samples per cycle)"
            )
        self.amplitudes_m, self.frequencies_hz = amplitudes_m, frequencies_hz
        self.settle, self.measure, self.offset_m, self.dt = (
            settle_cycles,
            measure_cycles,
            offset_m,
            dt,
        )
        self.dwells: list[Dwell] = []
        k = round(lead_s / dt)
        for a in amplitudes_m:
            for f in frequencies_hz:
                cyc = 1.0 / (f * dt)  # samples per cycle
                m0 = k + round((1 + settle_cycles) * cyc)
                m1 = k + round((1 + settle_cycles + measure_cycles) * cyc)
                end = k + round((2 + settle_cycles + measure_cycles) * cyc)
                self.dwells.append(Dwell(a, f, k, m0, m1, end))
                k = end
        self.n_ticks = k + round(lead_s / dt)
        # the whole program once: value(k) runs in the plant's slot every 1 ms
        self._z, self._dz = self.values(np.arange(self.n_ticks))

    def value(self, k: int) -> tuple[float, float]:
        """Compression set-point and its rate at sample ``k`` ([m], [m/s])."""
        if 0 <= k < self.n_ticks:
            return float(self._z[k]), float(self._dz[k])
        return self.offset_m, 0.0

    def values(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.full(k.shape, self.offset_m, dtype=float)
        dz = np.zeros(k.shape, dtype=float)
        for d in self.dwells:
            sel = (k >= d.start) & (k < d.end)
            if not sel.any():
                continue
            j = (k[sel] - d.start).astype(float)
            w = 2 * math.pi * d.frequency_hz
            t = j * self.dt
            n_cyc = round(1.0 / (d.frequency_hz * self.dt))
            n_all = d.end - d.start
            env = np.minimum(_fade(j, n_cyc), _fade(n_all - j, n_cyc))
            # d env / d t of each raised-cosine flank (0 on the plateau)
            denv = np.where(
                j < n_cyc,
                0.5 * math.pi / (n_cyc * self.dt) * np.sin(np.pi * j / n_cyc),
                np.where(
                    j > n_all - n_cyc,
                    -0.5 * math.pi / (n_cyc * self.dt) * np.sin(np.pi * (n_all - j) / n_cyc),
                    0.0,
                ),
            )
            z[sel] += d.amplitude_m * env * np.sin(w * t)
            dz[sel] = d.amplitude_m * (denv * np.sin(w * t) + env * w * np.cos(w * t))
        return z, dz

    def peak_velocity(self, d: Dwell) -> float:
        return d.amplitude_m * 2 * math.pi * d.frequency_hz


class Chirp:
    """A linear sweep ``f0 -> f1`` over ``duration_s`` of amplitude ``amplitude_m``."""

    def __init__(
        self,
        amplitude_m: float,
        f0_hz: float,
        f1_hz: float,
        duration_s: float,
        offset_m: float = 0.0,
        lead_s: float = 0.5,
        dt: float = SAMPLE_TIME_S,
    ) -> None:
        if not 0 < f0_hz < f1_hz < 0.1 / dt or duration_s <= 0:
            raise ParameterError("chirp: need 0 < f0 < f1 < fs/10 and a duration > 0")
        self.amplitude_m, self.f0, self.f1, self.offset_m, self.dt = (
            amplitude_m,
            f0_hz,
            f1_hz,
            offset_m,
            dt,
        )
        self.start = round(lead_s / dt)
        self.n = round(duration_s / dt)
        self.n_ticks = self.start + self.n + round(lead_s / dt)

    def value(self, k: int) -> tuple[float, float]:
        j = k - self.start
        if j < 0 or j >= self.n:
            return self.offset_m, 0.0
        t, dur = j * self.dt, self.n * self.dt
        rate = (self.f1 - self.f0) / dur
        phase = 2 * math.pi * (self.f0 * t + 0.5 * rate * t * t)
        w = 2 * math.pi * (self.f0 + rate * t)
        n_in = round(1.0 / (self.f0 * self.dt))
        env = float(min(_fade(np.asarray(j), n_in), _fade(np.asarray(self.n - j), n_in)))
        a = self.amplitude_m
        return self.offset_m + a * env * math.sin(phase), a * env * w * math.cos(phase)

    @property
    def peak_velocity(self) -> float:
        return self.amplitude_m * 2 * math.pi * self.f1


class Hold:
    """The compression held at ``offset_m``."""

    def __init__(self, offset_m: float = 0.0) -> None:
        self.offset_m = offset_m

    def value(self, k: int) -> tuple[float, float]:
        return self.offset_m, 0.0


def mls(n_bits: int, seed: int = 1) -> np.ndarray:
    """A maximum-length binary sequence (+-1) of period 2**n_bits - 1 (Fibonacci LFSR)."""
    taps = {5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7), 11: (11, 9)}
    if n_bits not in taps:
        raise ParameterError(f"PRBS register length must be one of {sorted(taps)}, got {n_bits}")
    state = (seed % (2**n_bits - 1)) + 1
    out = np.empty(2**n_bits - 1)
    for i in range(out.size):
        bit = 0
        for t in taps[n_bits]:  # x^t of the polynomial: bit n - t of a right-shifting register
            bit ^= (state >> (n_bits - t)) & 1
        out[i] = 1.0 if state & 1 else -1.0
        state = (state >> 1) | (bit << (n_bits - 1))
    return out


class Excitation:
    """The actuator test's force demand u_Act (see the module docstring).

    ``kind`` "prbs": +-``amplitude_n``, a bit every ``clock_ticks`` samples, register length
    ``n_bits`` (period ``(2**n_bits - 1) * clock_ticks`` samples; its spectrum is flat within
    3 dB up to about 0.44 / (clock_ticks dt)). "multisine": every harmonic of
    ``1 / period`` between ``f0_hz`` and ``f1_hz`` with Schroeder phases, scaled to a peak of
    ``amplitude_n``."""

    def __init__(
        self,
        kind: str,
        amplitude_n: float,
        start_s: float = 1.0,
        clock_ticks: int = 5,
        n_bits: int = 10,
        f0_hz: float = 0.5,
        f1_hz: float = 80.0,
        period_s: float = 2.0,
        seed: int = 1,
        dt: float = SAMPLE_TIME_S,
    ) -> None:
        if kind not in ("prbs", "multisine"):
            raise ParameterError(f"excitation must be prbs or multisine, got {kind!r}")
        if not amplitude_n > 0 or clock_ticks < 1 or start_s < 0:
            raise ParameterError("excitation: amplitude > 0, clock_ticks >= 1, start_s >= 0")
        self.kind, self.amplitude_n, self.dt = kind, amplitude_n, dt
        self.start = round(start_s / dt)
        if kind == "prbs":
            self.clock = clock_ticks
            self.seq = mls(n_bits, seed)
            self.period = self.seq.size * clock_ticks
        else:
            n = round(period_s / dt)
            df = 1.0 / (n * dt)
            h = np.arange(max(1, math.ceil(f0_hz / df)), math.floor(f1_hz / df) + 1)
            if h.size < 2 or f1_hz >= 0.5 / dt:
                raise ParameterError("multisine: need at least two harmonics below Nyquist")
            phases = -np.pi * h * (h - 1) / h.size  # Schroeder
            t = np.arange(n) * dt
            x = np.sum(np.cos(2 * np.pi * df * h[:, None] * t[None, :] + phases[:, None]), axis=0)
            self.wave = amplitude_n * x / np.max(np.abs(x))
            self.period = n

    def value(self, k: int) -> float:
        j = k - self.start
        if j < 0:
            return 0.0
        if self.kind == "prbs":
            return float(self.amplitude_n * self.seq[(j // self.clock) % self.seq.size])
        return float(self.wave[j % self.period])


@dataclass(frozen=True)
class Envelope:
    """The rig's limits a test program must stay within."""

    travel_m: float
    velocity_mps: float
    force_n: float  # |F - F_0|
    stiffness_n_per_m: float  # for the force estimate: (c + k_fric) z + f_fric
    friction_n: float = 0.0


def check_program(program: SineGrid | Chirp | Hold, env: Envelope) -> None:
    """Refuse a program that leaves the rig's envelope (the first offending point named)."""
    if isinstance(program, SineGrid):
        points = [
            (
                f"dwell {d.amplitude_m * 1e3:g} mm at {d.frequency_hz:g} Hz",
                abs(program.offset_m) + d.amplitude_m,
                program.peak_velocity(d),
            )
            for d in program.dwells
        ]
    elif isinstance(program, Chirp):
        points = [
            (
                f"chirp of {program.amplitude_m * 1e3:g} mm to {program.f1:g} Hz",
                abs(program.offset_m) + program.amplitude_m,
                program.peak_velocity,
            )
        ]
    else:
        points = [(f"hold at {program.offset_m * 1e3:g} mm", abs(program.offset_m), 0.0)]
    for what, z, v in points:
        if z > env.travel_m:
            raise ParameterError(
                f"{what}: compression {z * 1e3:g} mm beyond the rig's travel limit "
                f"{env.travel_m * 1e3:g} mm"
            )
        if v > env.velocity_mps:
            raise ParameterError(
                f"{what}: peak velocity {v:.3g} m/s beyond the rig's {env.velocity_mps:g} m/s"
            )
        force = env.stiffness_n_per_m * z + env.friction_n
        if force > env.force_n:
            raise ParameterError(
                f"{what}: expected force {force:.0f} N beyond the rig's force limit "
                f"{env.force_n:g} N"
            )
