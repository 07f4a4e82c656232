"""Metrics of long bags in one streaming pass with bounded memory.

A one-hour run is 21.6 million loop messages; :func:`read_topics` would hold them all. Here
every message is decoded from its CDR bytes at fixed offsets (the loop messages are flat:
header, tick, float64 fields), accumulated into running sums (Welford) and peaks, a tick
bitmap per topic (1 byte per sample) for missing and duplicated samples, and Welch-averaged
spectra (Hann, 65 536 samples, 50 % overlap) for the band-limited sigma and the W_k r.m.s.
Memory is the bitmaps plus a few segments, whatever the length of the bag.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from quarter_car_sim.cdr import tick_offset

from .signals import wk_response

DT = 1e-3
SEGMENT = 65_536

#: (topic) -> names of the float64 fields that follow the tick, in message order
FLOATS = {
    "road/preview": ("z_r", "dz_r", "ddz_r"),
    "quarter_car/state": ("z_b", "dz_b", "ddz_b", "z_w", "dz_w", "z", "dz", "f_w", "f_strut"),
    "actuator/command": ("u_act", "u_unsat"),
    "actuator/state": ("delta_f_act", "y_act", "r_p1", "r_p2", "a_l"),
    "rig/command": ("z_set", "dz_set"),
    "rig/feedback": ("z_meas", "f_meas", "f_static"),
}


def decode(buf: bytes | memoryview, n_floats: int) -> tuple[int, tuple[float, ...], int]:
    """``(tick, floats, offset_after)`` of a flat airspring message (XCDR1)."""
    order, off = tick_offset(buf)
    (tick,) = struct.unpack_from(order + "Q", buf, off)
    vals = struct.unpack_from(order + f"{n_floats}d", buf, off + 8)
    return int(tick), vals, off + 8 + 8 * n_floats


class Running:
    """Welford mean/variance and the peak of |x|."""

    def __init__(self) -> None:
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0
        self.peak = 0.0

    def add(self, x: float) -> None:
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self.m2 += d * (x - self.mean)
        ax = abs(x)
        if ax > self.peak:
            self.peak = ax

    @property
    def std(self) -> float | None:
        return math.sqrt(self.m2 / self.n) if self.n > 1 else None


class WelchPSD:
    """One-sided PSD by Welch averaging, fed sample by sample in blocks."""

    def __init__(self, nseg: int = SEGMENT) -> None:
        self.nseg = nseg
        self.win = np.hanning(nseg)
        self.scale = 1.0 / (np.sum(self.win**2) / DT)
        self.buf: list[float] = []
        self.acc = np.zeros(nseg // 2 + 1)
        self.count = 0

    def add(self, x: float) -> None:
        self.buf.append(x)
        if len(self.buf) == self.nseg:
            seg = np.asarray(self.buf)
            spec = np.fft.rfft((seg - seg.mean()) * self.win)
            p = np.abs(spec) ** 2 * self.scale
            p[1:-1] *= 2.0
            self.acc += p
            self.count += 1
            self.buf = self.buf[self.nseg // 2 :]

    def psd(self) -> tuple[np.ndarray, np.ndarray] | None:
        if not self.count:
            return None
        return np.fft.rfftfreq(self.nseg, DT), self.acc / self.count


def _messages(bag: Path) -> Iterator[tuple[str, bytes]]:
    from rosbags.rosbag2 import Reader

    from .bagio import _mcap_file, read_mcap_stream

    if (bag / "metadata.yaml").is_file():
        with Reader(bag) as reader:
            conns = [c for c in reader.connections if c.topic.lstrip("/") in FLOATS]
            for conn, _t, raw in reader.messages(connections=conns):
                yield conn.topic.lstrip("/"), raw
    else:
        for topic, _m, _t, raw in read_mcap_stream(_mcap_file(bag)):
            t = topic.lstrip("/")
            if t in FLOATS:
                yield t, raw


def stream_metrics(bag: str | Path, n_ticks: int, k0: int, f_w0: float) -> dict[str, Any]:
    """The metrics of :func:`hil_tools.analysis.metrics` in one pass (see module doc)."""
    bag = Path(bag)
    seen = {t: np.zeros(n_ticks + 1, dtype=np.uint8) for t in FLOATS}
    beyond = {t: 0 for t in FLOATS}
    acc, fw, z, dfa = Running(), Running(), Running(), Running()
    sat = 0
    n_act = 0
    psd = WelchPSD()
    qi = {n: i for i, n in enumerate(FLOATS["quarter_car/state"])}
    for topic, raw in _messages(bag):
        tick, vals, end = decode(raw, len(FLOATS[topic]))
        if tick > n_ticks:
            beyond[topic] += 1
            continue
        if seen[topic][tick] < 255:
            seen[topic][tick] += 1
        if tick < k0:
            continue
        if topic == "quarter_car/state":
            a = vals[qi["ddz_b"]]
            acc.add(a)
            psd.add(a)
            fw.add(vals[qi["f_w"]])
            z.add(vals[qi["z"]])
        elif topic == "actuator/state":
            dfa.add(vals[0])
            n_act += 1
            sat += raw[end] != 0
    missing = {t: int(np.sum(s[: n_ticks + 1] == 0)) for t, s in seen.items()}
    dups = {t: int(np.sum(np.clip(s.astype(int) - 1, 0, None))) for t, s in seen.items()}
    spec = psd.psd()
    band = wk = None
    if spec is not None:
        f, p = spec
        df = f[1] - f[0]
        sel = (f >= 0.1) & (f <= 1.0)
        band = float(math.sqrt(np.sum(p[sel]) * df))
        w = np.zeros_like(f)
        w[1:] = np.abs(wk_response(f[1:])) ** 2
        wk = float(math.sqrt(np.sum(p * w) * df))
    return {
        "ticks": acc.n,
        "expected_ticks": n_ticks - k0 + 1,
        "missing_ticks": sum(missing.values()),
        "missing_by_topic": missing,
        "duplicate_ticks": sum(dups.values()),
        "samples_beyond_end": sum(beyond.values()),
        "body_acc_std_mps2": acc.std,
        "body_acc_std_0p1_1hz_mps2": band,
        "body_acc_wk_rms_mps2": wk,
        "wheel_load_std_rel": fw.std / f_w0 if fw.std is not None else None,
        "compression_std_m": z.std,
        "actuator_force_std_n": dfa.std,
        "body_acc_peak_mps2": acc.peak if acc.n else None,
        "wheel_load_peak_n": fw.peak if fw.n else None,
        "compression_peak_m": z.peak if z.n else None,
        "actuator_saturated_fraction": sat / n_act if n_act else None,
        "psd_segments": psd.count,
    }
