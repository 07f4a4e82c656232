"""Metrics of long bags in one streaming pass with bounded memory.

A one-hour run is 21.6 million loop messages; :func:`read_topics` would hold them all. Here
every message is decoded straight from its CDR bytes (the :class:`~quarter_car_sim.cdr.LoopCodec`
of its .msg file; only the tick of the topics no metric reads), accumulated into running sums
(Welford) and peaks, a tick bitmap per topic (1 byte per sample) for missing and duplicated
samples, and Welch-averaged spectra (Hann, :data:`SEGMENT` samples, 50 % overlap) for the
band-limited sigma and the W_k r.m.s. Memory is the bitmaps plus a few segments, whatever the
length of the bag.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from airspring_graph import metrics
from quarter_car_sim.cdr import LOOP_TOPICS, header_tick
from quarter_car_sim.models import SAMPLE_TIME_S

from .bagio import loop_codecs, mcap_file
from .bagscan import BagError, ScanReport, scan
from .signals import wk_response

DT = SAMPLE_TIME_S
SEGMENT = 65_536
#: the loop topics, in the order of the loop
TOPICS = tuple(t for t, _ in LOOP_TOPICS)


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


def _rosbags_messages(bag: Path) -> Iterator[tuple[str, bytes]]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic.lstrip("/") in TOPICS]
        for conn, _t, raw in reader.messages(connections=conns):
            yield conn.topic.lstrip("/"), raw


def _scanned_messages(rep: ScanReport) -> Iterator[tuple[str, bytes]]:
    for topic, _m, _t, raw in scan(rep.path, rep):
        t = topic.lstrip("/")
        if t in TOPICS:
            yield t, raw


class _Accumulators:
    """The running statistics of the window: what :func:`stream_metrics` reports."""

    def __init__(self) -> None:
        self.acc, self.fw, self.z, self.dfa = Running(), Running(), Running(), Running()
        self.sat = 0
        self.psd = WelchPSD()

    def spectral(self) -> tuple[float | None, float | None]:
        """(sigma of ddz_B within 0.1-1 Hz, W_k r.m.s.) from the Welch PSD."""
        spec = self.psd.psd()
        if spec is None:
            return None, None
        f, p = spec
        df = f[1] - f[0]
        sel = (f >= 0.1) & (f <= 1.0)
        w = np.zeros_like(f)
        w[1:] = np.abs(wk_response(f[1:])) ** 2
        return float(math.sqrt(np.sum(p[sel]) * df)), float(math.sqrt(np.sum(p * w) * df))

    def result(self, f_w0: float) -> dict[str, Any]:
        band, wk = self.spectral()
        acc, fw, z, dfa = self.acc, self.fw, self.z, self.dfa
        return {
            metrics.BODY_ACC_STD.name: acc.std,
            metrics.BODY_ACC_STD_0P1_1HZ.name: band,
            metrics.BODY_ACC_WK_RMS.name: wk,
            metrics.WHEEL_LOAD_STD_REL.name: fw.std / f_w0 if fw.std is not None else None,
            metrics.COMPRESSION_STD.name: z.std,
            metrics.ACTUATOR_FORCE_STD.name: dfa.std,
            metrics.BODY_ACC_PEAK.name: acc.peak if acc.n else None,
            metrics.WHEEL_LOAD_PEAK.name: fw.peak if fw.n else None,
            metrics.COMPRESSION_PEAK.name: z.peak if z.n else None,
            metrics.ACTUATOR_SATURATED.name: self.sat / dfa.n if dfa.n else None,
            metrics.PSD_SEGMENTS.name: self.psd.count,
        }


def stream_metrics(bag: str | Path, n_ticks: int, k0: int, f_w0: float) -> dict[str, Any]:
    """The metrics of :func:`hil_tools.analysis.metrics` in one pass (see module doc). A bag
    the rosbags reader cannot read is read record by record as far as it can be
    (:mod:`hil_tools.bagscan`, from the start again), and marked truncated or damaged."""
    bag = Path(bag)
    if (bag / "metadata.yaml").is_file():
        try:
            m = _one_pass(_rosbags_messages(bag), n_ticks, k0, f_w0)
            return {**m, metrics.BAG_TRUNCATED.name: False, metrics.BAG_DAMAGED.name: False}
        except Exception as exc:  # the rosbags reader's many ways to fail on a damaged file
            why = f"the rosbags reader failed ({type(exc).__name__}: {exc})".splitlines()[0]
    else:
        why = "no metadata.yaml (the recorder did not close the bag)"
    rep = ScanReport(mcap_file(bag))
    m = _one_pass(_scanned_messages(rep), n_ticks, k0, f_w0)
    if not rep.messages:
        raise BagError(f"{rep.path}: no message could be read ({why}; {rep.summary()})")
    return {
        **m,
        metrics.BAG_TRUNCATED.name: rep.ended != "footer",
        metrics.BAG_DAMAGED.name: bool(rep.damaged),
        "bag_note": f"{why}; read record by record: {rep.summary()}",
    }


def _one_pass(
    messages: Iterator[tuple[str, bytes]], n_ticks: int, k0: int, f_w0: float
) -> dict[str, Any]:
    seen = {t: np.zeros(n_ticks + 1, dtype=np.uint8) for t in TOPICS}
    beyond = dict.fromkeys(TOPICS, 0)
    st = _Accumulators()
    codecs = loop_codecs()
    decode_state = codecs["quarter_car/state"].decode
    decode_act = codecs["actuator/state"].decode
    for topic, raw in messages:
        if topic == "quarter_car/state":
            vals = decode_state(raw)
            tick = vals.tick
        elif topic == "actuator/state":
            vals = decode_act(raw)
            tick = vals.tick
        else:
            tick = header_tick(raw)
        if tick > n_ticks:
            beyond[topic] += 1
            continue
        if seen[topic][tick] < 255:
            seen[topic][tick] += 1
        if tick < k0:
            continue
        if topic == "quarter_car/state":
            st.acc.add(vals.ddz_b)
            st.psd.add(vals.ddz_b)
            st.fw.add(vals.f_w)
            st.z.add(vals.z)
        elif topic == "actuator/state":
            st.dfa.add(vals.delta_f_act)
            st.sat += vals.saturated
    missing = {t: int(np.sum(s[: n_ticks + 1] == 0)) for t, s in seen.items()}
    dups = {t: int(np.sum(np.clip(s.astype(int) - 1, 0, None))) for t, s in seen.items()}
    m = st.result(f_w0)
    return {
        metrics.TICKS.name: st.acc.n,
        metrics.EXPECTED_TICKS.name: n_ticks - k0 + 1,
        metrics.MISSING_TICKS.name: sum(missing.values()),
        "missing_by_topic": missing,
        metrics.DUPLICATE_TICKS.name: sum(dups.values()),
        metrics.SAMPLES_BEYOND_END.name: sum(beyond.values()),
        **m,
    }
