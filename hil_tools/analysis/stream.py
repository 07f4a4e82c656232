"""Metrics of long bags in one streaming pass with bounded memory.

A one-hour run is 21.6 million loop messages; :func:`read_topics` would hold them all. Here
every message is decoded straight from its CDR bytes (the :class:`~hil_runtime.cdr.LoopCodec`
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
from hil_runtime.cdr import LOOP_TOPICS
from hil_tools.analysis.signals import wk_response
from hil_tools.bags.bagio import decode_columns, loop_codecs
from hil_tools.bags.bagscan import BagError, BagReport, Block, scan_bag_blocks
from quarter_car_sim.models import SAMPLE_TIME_S

DT = SAMPLE_TIME_S
SEGMENT = 65_536
#: the loop topics, in the order of the loop
TOPICS = tuple(t for t, _ in LOOP_TOPICS)


class Running:
    """Mean, variance (merged chunk by chunk) and the peak of abs(x)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0
        self.peak = 0.0

    def add_many(self, x: np.ndarray) -> None:
        """Every value of ``x`` at once (Chan's merge of the two partial moments)."""
        nb = int(x.size)
        if not nb:
            return
        mb = float(x.mean())
        m2b = float(np.sum((x - mb) ** 2))
        n = self.n + nb
        d = mb - self.mean
        self.m2 += m2b + d * d * self.n * nb / n
        self.mean += d * nb / n
        self.n = n
        self.peak = max(self.peak, float(np.max(np.abs(x))))

    @property
    def std(self) -> float | None:
        return math.sqrt(self.m2 / self.n) if self.n > 1 else None


class WelchPSD:
    """One-sided PSD by Welch averaging, fed in blocks of samples."""

    def __init__(self, nseg: int = SEGMENT) -> None:
        self.nseg = nseg
        self.win = np.hanning(nseg)
        self.scale = 1.0 / (np.sum(self.win**2) / DT)
        self.seg = np.zeros(nseg)
        self.fill = 0
        self.acc = np.zeros(nseg // 2 + 1)
        self.count = 0

    def add_many(self, x: np.ndarray) -> None:
        """Samples in order; every full segment (50 % overlap) is transformed and averaged."""
        half = self.nseg // 2
        i = 0
        while i < x.size:
            k = min(x.size - i, self.nseg - self.fill)
            self.seg[self.fill : self.fill + k] = x[i : i + k]
            self.fill += k
            i += k
            if self.fill == self.nseg:
                seg = self.seg
                spec = np.fft.rfft((seg - seg.mean()) * self.win)
                p = np.abs(spec) ** 2 * self.scale
                p[1:-1] *= 2.0
                self.acc += p
                self.count += 1
                self.seg[:half] = self.seg[half:].copy()
                self.fill = half

    def psd(self) -> tuple[np.ndarray, np.ndarray] | None:
        if not self.count:
            return None
        return np.fft.rfftfreq(self.nseg, DT), self.acc / self.count


class _Accumulators:
    """The running statistics of the window: what :func:`stream_metrics` reports."""

    def __init__(self) -> None:
        self.acc, self.fw, self.z, self.dfa = Running(), Running(), Running(), Running()
        self.sat = 0
        self.psd = WelchPSD()
        # the spectra of the other sigmas, for their intervals only
        self.psd_fw, self.psd_z, self.psd_dfa = WelchPSD(), WelchPSD(), WelchPSD()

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

    def intervals(self, f_w0: float, band: float | None) -> dict[str, Any]:
        """The 95 % interval of every sigma (``<name>_ci95``), as in the in-memory analysis:
        chi-square with Satterthwaite's degrees of freedom, here from the Welch spectrum
        (each of its bins stands for ``n / nseg`` bins of the whole record's periodogram)."""
        out: dict[str, Any] = {}
        for metric, run, psd, scale, sel in (
            (metrics.BODY_ACC_STD, self.acc, self.psd, 1.0, None),
            (metrics.BODY_ACC_STD_0P1_1HZ, self.acc, self.psd, 1.0, (0.1, 1.0)),
            (metrics.WHEEL_LOAD_STD_REL, self.fw, self.psd_fw, f_w0, None),
            (metrics.COMPRESSION_STD, self.z, self.psd_z, 1.0, None),
            (metrics.ACTUATOR_FORCE_STD, self.dfa, self.psd_dfa, 1.0, None),
        ):
            sigma = band if sel else run.std
            out[metrics.CI95[metric.name].name] = _interval(psd, run.n, sigma, sel, scale)
        return out

    def result(self, f_w0: float) -> dict[str, Any]:
        band, wk = self.spectral()
        acc, fw, z, dfa = self.acc, self.fw, self.z, self.dfa
        return {
            **self.intervals(f_w0, band),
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


def _interval(
    psd: WelchPSD,
    n: int,
    sigma: float | None,
    band: tuple[float, float] | None,
    scale: float,
) -> list[float] | None:
    """[low, high] of ``sigma`` / ``scale`` at :data:`metrics.CI_LEVEL` (None without a full
    Welch segment)."""
    from scipy import stats

    spec = psd.psd()
    if spec is None or sigma is None or not sigma > 0:
        return None
    f, p = spec
    sel = f > 0
    if band is not None:
        sel &= (f >= band[0]) & (f <= band[1])
    p = p[sel]
    if not np.any(p > 0):
        return None
    nu = float(2 * p.sum() ** 2 / np.sum(p**2)) * n / psd.nseg
    a = (1 - metrics.CI_LEVEL) / 2
    lo = sigma * math.sqrt(nu / stats.chi2.ppf(1 - a, nu))
    hi = sigma * math.sqrt(nu / stats.chi2.ppf(a, nu))
    return [lo / scale, hi / scale]


#: the fields the metrics read, per topic (the others give only their ticks)
FIELDS = {
    "quarter_car/state": ("ddz_b", "f_w", "z"),
    "actuator/state": ("delta_f_act", "saturated"),
    "rig/feedback": ("status", "fault_code"),
}


def stream_metrics(bag: str | Path, n_ticks: int, k0: int, f_w0: float) -> dict[str, Any]:
    """The metrics of :func:`hil_tools.analysis.runs.metrics` in one pass (see module doc). The bag
    is read chunk by chunk (:func:`~hil_tools.bags.bagscan.scan_blocks`: CRCs checked, a cut file or
    a damaged chunk read as far as it can be) and each chunk's messages of a topic decoded at
    once with numpy; a bag read only in part is marked truncated or damaged."""
    bag = Path(bag)
    rep = BagReport(bag)
    m, newest = _pass(scan_bag_blocks(bag, rep), n_ticks, k0, f_w0)
    meta = (bag / "metadata.yaml").is_file()
    why = "" if meta else "no metadata.yaml (the recorder did not close the bag); "
    if not rep.messages:
        raise BagError(f"{rep.path}: no message could be read ({why}{rep.summary()})")
    out = {
        **m,
        metrics.BAG_TRUNCATED.name: rep.ended != "footer",
        metrics.BAG_DAMAGED.name: bool(rep.damaged),
    }
    if not (meta and rep.complete):
        note = f"{why}read record by record: {rep.summary()}"
        out["bag_note"] = note + (
            f"; newest loop sample read: tick {newest}" if newest >= 0 else ""
        )
    return out


def _accumulate(
    st: _Accumulators, topic: str, vals: dict[str, np.ndarray], win: np.ndarray
) -> None:
    """A block's samples of the analysis window into the running sigmas and spectra."""
    if topic == "quarter_car/state":
        acc = vals["ddz_b"][win].astype(float)
        st.acc.add_many(acc)
        st.psd.add_many(acc)
        fw, z = vals["f_w"][win].astype(float), vals["z"][win].astype(float)
        st.fw.add_many(fw)
        st.psd_fw.add_many(fw)
        st.z.add_many(z)
        st.psd_z.add_many(z)
    elif topic == "actuator/state":
        dfa = vals["delta_f_act"][win].astype(float)
        st.dfa.add_many(dfa)
        st.psd_dfa.add_many(dfa)
        st.sat += int(np.count_nonzero(vals["saturated"][win]))


def _rig_not_running(
    ticks: np.ndarray, vals: dict[str, np.ndarray], ok: np.ndarray
) -> tuple[int, tuple[int, int, int]]:
    """A block's rig/feedback samples with the rig not RUNNING or with a fault: how many, and
    the first ``(tick, status, fault)`` (tick -1: none)."""
    status, fault = vals["status"][ok], vals["fault_code"][ok]
    bad = (status != 0) | (fault != 0)
    if not bad.any():
        return 0, (-1, 0, 0)
    i = int(np.argmin(np.where(bad, ticks, np.iinfo(np.int64).max)))
    return int(np.count_nonzero(bad)), (int(ticks[i]), int(status[i]), int(fault[i]))


def _pass(
    blocks: Iterator[Block], n_ticks: int, k0: int, f_w0: float
) -> tuple[dict[str, Any], int]:
    seen = {t: np.zeros(n_ticks + 1, dtype=np.uint16) for t in TOPICS}
    beyond = dict.fromkeys(TOPICS, 0)
    st = _Accumulators()
    codecs = loop_codecs()
    newest = -1
    #: issue 34's rule: the samples whose rig was not RUNNING or had a fault, and the first
    rig_bad, rig_first = 0, (-1, 0, 0)
    for blk in blocks:
        cids = np.asarray(blk.cids)
        starts, ends = np.asarray(blk.starts), np.asarray(blk.ends)
        for cid, (name, _msgtype) in blk.channels.items():
            topic = name.lstrip("/")
            if topic not in seen:
                continue
            sel = cids == cid
            if not sel.any():
                continue
            ticks, vals = decode_columns(
                blk.raw, starts[sel], ends[sel], codecs[topic], FIELDS.get(topic, ())
            )
            ok = (ticks >= 0) & (ticks <= n_ticks)
            beyond[topic] += int(ticks.size - np.count_nonzero(ok))
            np.add.at(seen[topic], ticks[ok], 1)
            if ok.any():
                newest = max(newest, int(ticks[ok].max()))
            if topic == "rig/feedback":
                n_bad, first = _rig_not_running(ticks[ok], vals, ok)
                rig_bad += n_bad
                if first[0] >= 0 and (rig_first[0] < 0 or first[0] < rig_first[0]):
                    rig_first = first
            else:
                _accumulate(st, topic, vals, ok & (ticks >= k0))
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
        "_rig": (rig_bad, rig_first),
        **m,
    }, newest
