"""Bag analysis on bags the tests make themselves from known signals."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from airspring_graph import metrics
from hil_runtime.bagwriter import BagRecorder
from hil_runtime.cdr import LOOP_TOPICS, jazzy_typestore
from hil_tools.analysis import runs as analysis
from hil_tools.analysis.plots import frf
from hil_tools.analysis.rundata import load_run
from hil_tools.analysis.runs import metrics as run_metrics
from hil_tools.analysis.signals import band_std, wk_response, wk_rms
from hil_tools.bags.bagio import loop_codecs, read_topics

DT = 1e-3


def _scenario_yaml(n: int, transient_s: float) -> str:
    return yaml.safe_dump(
        {
            "name": "synthetic",
            "duration_s": (n - 1) * DT,
            "transient_s": transient_s,
            "mode": "hil",
            "nodes": {
                "controller": {"controller": "passive"},
                "road_preview": {"road": "stochastic"},
            },
        }
    )


def make_run(
    path: Path,
    n: int,
    signals: dict[str, dict[str, np.ndarray]],
    drop: set[int] | None = None,
    transient_s: float = 0.0,
    topics: tuple[str, ...] | None = None,
    compression: str | None = None,
    **bag: Any,
) -> Path:
    """A run folder with a bag of the loop topics (``topics``, default all six); unspecified
    fields are 0.

    The messages are encoded by the loop codecs derived from the .msg files (the same CDR as
    the nodes publish; tests/test_stream.py checks the codecs against rclpy). The bag is
    written by rosbags' own writer (``compression`` None: uncompressed, no chunk CRC) or by
    the recorder's :class:`~hil_runtime.bagwriter.BagRecorder` with
    ``compression`` (and ``bag``: its other options), a chunk flushed every 250 samples as
    the recorder does."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    codecs = {t: c for t, c in loop_codecs().items() if topics is None or t in topics}
    path.mkdir(parents=True)
    (path / "scenario.yaml").write_text(_scenario_yaml(n, transient_s))
    # as the orchestrator leaves a run that ended by itself (a run without it is incomplete)
    (path / "status.json").write_text('{"status": "completed"}')
    wanted = [(t, m) for t, m in LOOP_TOPICS if t in codecs]
    if compression is not None:
        rec = BagRecorder(path / "bag", wanted, compression, **bag)
        conns = {t: t for t, _ in wanted}
        w: Any = _RecorderAsWriter(rec)
    else:
        w = Writer(path / "bag", version=9, storage_plugin=StoragePlugin.MCAP)
        w.open()
        conns = {t: w.add_connection("/" + t, m, typestore=jazzy_typestore()) for t, m in wanted}
    # every scalar field: the given signal (as the field's Python type), else 0
    columns = {}
    for topic, codec in codecs.items():
        given = signals.get(topic, {})
        columns[topic] = {
            f: (np.asarray(given[f]) if f in given else np.zeros(n)).tolist() for f in codec.scalars
        }
    kinds = {t: _field_kinds(t) for t in codecs}
    for k in range(n):
        if drop and k in drop:
            continue
        for topic, codec in codecs.items():
            fields = {f: kinds[topic][f](col[k]) for f, col in columns[topic].items()}
            w.write(conns[topic], k * 1_000_000, codec.encode(k, k * 1_000_000, **fields))
        if compression is not None and k % 250 == 249:
            w.rec.flush()
    w.close()
    return path


class _RecorderAsWriter:
    """The recorder's bag with rosbags' Writer's write/close (for :func:`make_run`)."""

    def __init__(self, rec: BagRecorder) -> None:
        self.rec = rec

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        self.rec.write(topic, t_ns, data)

    def close(self) -> None:
        self.rec.close()


def _field_kinds(topic: str) -> dict[str, type]:
    """Python type of every scalar field of a loop topic (bool, int or float)."""
    msgtype = dict(LOOP_TOPICS)[topic]
    cls = jazzy_typestore().types[msgtype]
    out: dict[str, type] = {}
    for name, ftype in cls.__dataclass_fields__.items():
        t = str(ftype.type)
        out[name] = bool if "bool" in t else int if "int" in t else float
    return out


def test_sine_gives_known_sigma_peak_and_band(tmp_path: Path) -> None:
    n = 20_001
    t = np.arange(n) * DT
    amp = 0.8
    acc = amp * np.sin(2 * math.pi * 0.5 * t)  # inside the 0.1-1 Hz band
    run = load_run(
        make_run(tmp_path / "r", n, {"quarter_car/state": {"ddz_b": acc}}, compression="none")
    )
    m = run_metrics(run)
    assert m[metrics.COMPLETE.name] and m[metrics.MISSING_TICKS.name] == 0
    assert m[metrics.TICKS.name] == n
    assert m[metrics.BODY_ACC_STD.name] == pytest.approx(amp / math.sqrt(2), rel=1e-3)
    assert m[metrics.BODY_ACC_PEAK.name] == pytest.approx(amp, rel=1e-6)
    assert m[metrics.BODY_ACC_STD_0P1_1HZ.name] == pytest.approx(amp / math.sqrt(2), rel=1e-2)
    # every number of metrics.json is a metric of the schema (the rest describes the run)
    described = {"scenario", "controller", "mode", "road", "seed", "clock_mode", "run_status"}
    described |= {"wiring"}  # composed or multi-process
    described |= {"rt_throttled"}  # a throttle of the loop by the kernel (None: none seen)
    described |= {"bag_note", "min_fidelity", "max_late_share"}
    structured = {"window_s", "parameter_changes", "segments", "fidelity_by_node"}
    structured |= {"late_share_by_node"}
    structured |= {"incomplete_because"}  # why not complete (empty: complete)
    assert set(m) - described - structured <= set(metrics.BY_NAME)


def test_every_sigma_of_a_run_carries_its_interval(tmp_path: Path) -> None:
    """Noise of a known sigma: each sigma's 95 % interval holds the value it was computed
    from, and is wider for the 0.1-1 Hz band (19 bins in 20 s) than for the whole signal."""
    n = 25_001
    rng = np.random.default_rng(5)
    acc = rng.standard_normal(n) * 0.3
    fw = rng.standard_normal(n) * 200.0
    run = load_run(
        make_run(
            tmp_path / "r",
            n,
            {"quarter_car/state": {"ddz_b": acc, "f_w": fw}},
            transient_s=5.0,
            compression="none",
        )
    )
    m = run_metrics(run)
    for sig in (metrics.BODY_ACC_STD, metrics.BODY_ACC_STD_0P1_1HZ, metrics.WHEEL_LOAD_STD_REL):
        lo, hi = m[metrics.CI95[sig.name].name]
        assert lo < m[sig.name] < hi, sig.name
    lo, hi = m[metrics.CI95[metrics.BODY_ACC_STD.name].name]
    blo, bhi = m[metrics.CI95[metrics.BODY_ACC_STD_0P1_1HZ.name].name]
    assert (bhi - blo) / m[metrics.BODY_ACC_STD_0P1_1HZ.name] > 10 * (hi - lo) / m[
        metrics.BODY_ACC_STD.name
    ]
    assert m[metrics.CI95[metrics.COMPRESSION_STD.name].name] is None  # z not recorded


def test_report_says_whether_a_difference_exceeds_the_runs_uncertainty() -> None:
    from hil_tools.analysis.report import _change_ci, _inside

    key = metrics.BODY_ACC_STD.name
    ci = metrics.CI95[key].name
    run = {key: 0.30, ci: [0.27, 0.33]}
    passive = {key: 0.40, ci: [0.36, 0.44]}
    change = _change_ci(run, passive, key)
    assert change is not None and change[0] < -0.25 < change[1]
    assert _inside(-0.23, change) == "yes" and _inside(-0.5, change) == "NO"
    assert _inside(0.31, run[ci]) == "yes" and _inside(0.35, run[ci]) == "NO"
    peak = metrics.BODY_ACC_PEAK.name
    assert _change_ci({peak: 2.0}, {peak: 2.5}, peak) is None  # a peak has no interval


def test_band_sigma_excludes_out_of_band_sine() -> None:
    t = np.arange(20_000) * DT
    x = np.sin(2 * math.pi * 5.0 * t)
    assert band_std(x, DT, 0.1, 1.0) < 1e-3
    assert band_std(x, DT, 4.0, 6.0) == pytest.approx(1 / math.sqrt(2), rel=1e-3)


@pytest.mark.parametrize(
    "f, weight",
    [
        (0.5, 0.418),
        (1.0, 0.482),
        (2.0, 0.531),
        (4.0, 0.967),
        (6.3, 1.054),
        (10.0, 0.988),
        (20.0, 0.636),
    ],
)
def test_wk_weighting_matches_the_standards_table(f: float, weight: float) -> None:
    # ISO 2631-1:1997, Table 3, W_k
    assert abs(wk_response(np.array([f]))[0]) == pytest.approx(weight, abs=0.002)


def test_wk_rms_of_a_sine() -> None:
    t = np.arange(40_000) * DT
    x = np.sin(2 * math.pi * 4.0 * t)
    assert wk_rms(x, DT) == pytest.approx(0.967 / math.sqrt(2), rel=0.01)


def test_frf_of_white_noise_through_a_known_filter(tmp_path: Path) -> None:
    """y_k = a u_{k-1} + b u_{k-2}: relative to u_{k-1}, H(f) = a + b exp(-j 2 pi f dt)."""
    n = 10_001
    rng = np.random.default_rng(5)
    u = rng.standard_normal(n) * 0.01
    a, b = 2.0, -1.5
    y = np.zeros(n)
    y[2:] = a * u[1:-1] + b * u[:-2]
    signals = {"road/preview": {"z_r": u}, "quarter_car/state": {"ddz_b": y}}
    run = load_run(make_run(tmp_path / "r", n, signals, compression="none"))
    est = frf(run)
    assert est is not None
    for f0 in (2.0, 50.0, 200.0):
        i = int(np.argmin(np.abs(est["f"] - f0)))
        expected = a + b * np.exp(-2j * math.pi * est["f"][i] * DT)
        assert abs(est["acc"][i]) == pytest.approx(abs(expected), rel=0.02)
        assert np.angle(est["acc"][i] / expected) == pytest.approx(0.0, abs=0.02)
        assert est["acc_coh"][i] > 0.99


def test_missing_ticks_are_reported_not_averaged(tmp_path: Path) -> None:
    n = 5001
    run = load_run(make_run(tmp_path / "r", n, {}, drop={100, 101, 2500}))
    m = run_metrics(run)
    assert m[metrics.MISSING_TICKS.name] == 3 * 6 and m[metrics.COMPLETE.name] is False
    assert m[metrics.TICKS.name] == n - 3


def test_truncated_bag_is_read_and_flagged(tmp_path: Path) -> None:
    n = 6_001  # 4 MB: several of rosbags' chunks, the cut falls inside one
    acc = np.sin(np.arange(n) * DT)
    path = make_run(tmp_path / "r", n, {"quarter_car/state": {"ddz_b": acc}})
    (path / "bag" / "metadata.yaml").unlink()
    mcap = next((path / "bag").glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.6)])  # cut in the middle of a chunk
    bag = read_topics(path / "bag")
    assert bag.truncated
    ticks = bag.topics["quarter_car/state"]["tick"]
    assert 0 < ticks.size < n
    m = run_metrics(load_run(path))
    assert m[metrics.BAG_TRUNCATED.name] and not m[metrics.COMPLETE.name]
    assert m[metrics.MISSING_TICKS.name] > 0


@pytest.mark.parametrize(
    ("clock", "fresh", "ok"),
    [("realtime", 0.995, True), ("realtime", 0.95, False), ("lockstep", 0.995, False)],
)
def test_a_run_below_its_minimum_fidelity_is_flagged_and_never_complete(
    tmp_path: Path, clock: str, fresh: float, ok: bool
) -> None:
    """Real time: at least min_fidelity (0.99); lockstep: every sample fresh."""
    import json

    run = make_run(tmp_path / "r", 2_001, {})
    sc = yaml.safe_load((run / "scenario.yaml").read_text())
    (run / "scenario.yaml").write_text(yaml.safe_dump({**sc, "clock_mode": clock}))
    nodes = {
        "/plant": {"fresh_fraction": "0.999"},
        "/controller": {"fresh_fraction": str(fresh)},
        "/road_preview": {},  # no inputs: no fidelity of its own
    }
    (run / "timing.json").write_text(json.dumps({"nodes": nodes}))
    m = run_metrics(load_run(run))
    assert m[metrics.FIDELITY.name] == pytest.approx(fresh)
    assert m["fidelity_by_node"] == {"plant": 0.999, "controller": fresh}
    assert m[metrics.FIDELITY_OK.name] is ok and m[metrics.COMPLETE.name] is ok


@pytest.mark.parametrize(
    ("status", "bridge", "events", "why"),
    [
        ("failed", {"link_lost": "1.0"}, 0, ["run failed", "link_lost 1"]),
        ("completed", {"link_lost": "3"}, 0, ["link_lost 3"]),
        ("completed", {}, 2, ["watchdog_events 2"]),
        ("completed", {}, 0, []),
    ],
)
def test_one_rule_for_complete(
    tmp_path: Path, status: str, bridge: dict[str, str], events: int, why: list[str]
) -> None:
    """Issue 24, finding 3: a run that lost its rig link was ``complete: true`` (with
    ``run_status: failed``, ``link_lost: 1.0``) and the report had no INCOMPLETE mark. Now one
    function decides for metrics.json, the report's runs table and analyze_bag's exit code."""
    import json

    from hil_tools.analysis.report import _runs_table
    from hil_tools.analysis.runs import main
    from hil_tools.analysis.verdict import INCOMPLETE_BECAUSE

    run = make_run(tmp_path / "r", 1_001, {})
    (run / "status.json").write_text(json.dumps({"status": status}))
    (run / "timing.json").write_text(json.dumps({"nodes": {"/bridge": bridge}}))
    m = run_metrics(load_run(run))
    m[metrics.WATCHDOG_EVENTS.name] = events  # as the nodes' watchdog events count
    from hil_tools.analysis.verdict import judge

    judge(m)
    assert m[metrics.COMPLETE.name] is (not why)
    assert all(any(w in got for got in m[INCOMPLETE_BECAUSE]) for w in why), m[INCOMPLETE_BECAUSE]
    row = _runs_table([m])[-1]
    assert ("**INCOMPLETE**" in row) is bool(why), row
    if not events:  # analyze_bag itself: exit 1 for a run that is not complete, 0 else
        assert main([str(run), "--no-plots"]) == (1 if why else 0)


def _same_as_json(mat: Any, value: Any, where: str) -> None:
    """A value loaded by loadmat (struct_as_record=False, squeeze_me=False) against its JSON."""
    if isinstance(value, dict):
        s = mat[0, 0]
        assert sorted(s._fieldnames) == sorted(value), where
        for k, v in value.items():
            _same_as_json(getattr(s, k), v, f"{where}.{k}")
    elif value is None:
        assert mat.size == 0, where
    elif isinstance(value, bool):
        assert mat.dtype == np.uint8 and int(mat[0, 0]) == int(value), where
    elif isinstance(value, int | float):
        assert mat.dtype == np.float64 and mat.shape == (1, 1), where
        assert mat[0, 0].tobytes() == np.float64(value).tobytes(), (where, mat, value)
    elif isinstance(value, str):
        assert (str(mat[0]) if mat.size else "") == value, where
    elif isinstance(value, list) and value and all(isinstance(v, int | float) for v in value):
        assert mat.shape == (len(value), 1), where
        assert mat.ravel().tobytes() == np.asarray(value, dtype=np.float64).tobytes(), where
    elif isinstance(value, list):
        assert mat.shape == (len(value), 1) or (not value and mat.size == 0), where
        for i, v in enumerate(value):
            _same_as_json(mat[i, 0], v, f"{where}{{{i + 1}}}")
    else:
        raise AssertionError(f"{where}: {type(value)}")


def test_run_mat_round_trips_the_bag_to_the_last_bit(tmp_path: Path) -> None:
    """`analyze_bag --mat`: every topic's columns in tick order, the metrics and the scenario,
    read back with scipy.io.loadmat, equal the bag's and metrics.json's bit for bit."""
    from scipy.io import loadmat

    n = 3_000
    rng = np.random.default_rng(7)
    odd = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
    odd[:4] = [-0.0, 5e-324, 1.7976931348623157e308, -2.2250738585072014e-308]
    signals = {
        "quarter_car/state": {"ddz_b": rng.standard_normal(n), "z_b": odd},
        "actuator/command": {"saturated": rng.random(n) < 0.3, "u_act": rng.random(n)},
        "rig/feedback": {
            "f_meas": 3000.0 + rng.standard_normal(n),
            "status": rng.integers(0, 4, n),
        },
    }
    run = make_run(tmp_path / "r", n, signals, drop={10, 11, 2999})
    # 1: analysed, and incomplete (three ticks are missing): run.mat is written all the same
    assert analysis.main([str(run), "--mat", "--no-plots"]) == 1
    got = loadmat(run / "run.mat", squeeze_me=False, struct_as_record=False)
    bag = analysis.load_run(run).bag
    topics = got["info"][0, 0].topics[0, 0]
    assert sorted(topics._fieldnames) == sorted(t.replace("/", "_") for t in bag.topics)
    for topic, cols in bag.topics.items():
        var = topic.replace("/", "_")
        assert str(getattr(topics, var)[0]) == topic
        s = got[var][0, 0]
        assert s._fieldnames == ["t", *cols], topic
        order = np.argsort(cols["tick"], kind="stable")
        assert s.tick.shape == (n - 3, 1) and (np.diff(s.tick.ravel()) > 0).all()
        assert s.t.ravel().tobytes() == (cols["tick"][order] * DT).tobytes()
        for f, col in cols.items():
            want = col[order].astype(np.uint8) if col.dtype == np.bool_ else col[order]
            m = getattr(s, f)
            assert m.shape == (n - 3, 1) and m.dtype == want.dtype, (topic, f, m.dtype)
            assert m.ravel().tobytes() == want.tobytes(), (topic, f)
    assert got["quarter_car_state"][0, 0].z_b.ravel()[0].tobytes() == np.float64(-0.0).tobytes()
    _same_as_json(got["metrics"], json.loads((run / "metrics.json").read_text()), "metrics")
    _same_as_json(got["scenario"], analysis.load_run(run).scenario.to_dict(), "scenario")


def test_run_mat_refuses_names_matlab_cannot_hold(tmp_path: Path) -> None:
    from hil_tools.bags.matexport import MatExportError, write_mat

    cols = {"tick": np.arange(3)}
    with pytest.raises(MatExportError, match="both 'a_b'"):
        write_mat(tmp_path / "x.mat", {"a/b": cols, "a_b": cols}, {}, {}, {})
    with pytest.raises(MatExportError, match="63"):
        write_mat(tmp_path / "x.mat", {"t" * 70: cols}, {}, {}, {})
    with pytest.raises(MatExportError, match="variable 'metrics'"):
        write_mat(tmp_path / "x.mat", {"metrics": cols}, {}, {}, {})
    assert not list(tmp_path.iterdir())  # nothing half-written is left


def test_a_run_cut_short_is_compared_with_the_model_over_the_samples_it_has(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An interrupted run of a long scenario: the offline reference runs to the run's newest
    tick, not to the planned end (a Ctrl-C'd hour-long run was simulated for the hour), and
    its peaks are those of the same samples."""
    from airspring_graph import reference

    n = 8_001  # 8 s planned
    path = make_run(tmp_path / "r", n, {}, compression="zstd")
    (path / "bag" / "metadata.yaml").unlink()
    mcap = next((path / "bag").glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 4])  # about the first 2 s
    asked: list[int] = []
    real = reference.simulate
    monkeypatch.setattr(reference, "simulate", lambda cfg, k: asked.append(k) or real(cfg, k))
    m = analysis.analyze([path], plots=False)[0]
    last = read_topics(path / "bag").last_tick
    assert 0 < last < n // 2 and asked == [last]
    assert m["model"] == {
        k: v
        for k, v in analysis.model_prediction(load_run(path).scenario, upto=last).items()
        if not k.startswith("_")
    }
    assert m["model"][metrics.BODY_ACC_PEAK.name] > 0


def _stopped_rig_run(path: Path, n: int = 3_001, stop: int = 1_200) -> Path:
    """A run whose rig left RUNNING at ``stop`` (STALE_COMMAND: hold, ramp, stopped), as a
    real-time run over the link recorded it before issue 34: ``status.json`` completed."""
    status = np.zeros(n, dtype=int)
    status[stop:] = 1
    status[stop + 200 :] = 2
    status[stop + 600 :] = 3
    fault = np.where(np.arange(n) >= stop, 3, 0)
    acc = np.sin(np.arange(n) * DT * 2 * math.pi)
    return make_run(
        path,
        n,
        {
            "rig/feedback": {"status": status, "fault_code": fault},
            "quarter_car/state": {"ddz_b": acc},
        },
        compression="zstd",
    )


def test_a_run_whose_rig_stopped_is_never_complete_in_memory_or_streamed(tmp_path: Path) -> None:
    """Issue 34, rule 1, on a recorded bag: the run said completed, yet its rig was STOPPED in
    most samples. Both paths (the run read into memory, the one-pass stream of a long run)
    count the samples and name the first; the report's runs table marks it INCOMPLETE."""
    from hil_tools.analysis.report import _runs_table
    from hil_tools.analysis.runs import analyze_streaming, main
    from hil_tools.analysis.verdict import INCOMPLETE_BECAUSE

    run = _stopped_rig_run(tmp_path / "r")
    m = run_metrics(load_run(run))
    assert m[metrics.RIG_NOT_RUNNING.name] == 3_001 - 1_200
    assert m[metrics.RIG_STOP.name] == {
        "tick": 1_200,
        "status": "SAFE_HOLD",
        "fault": "STALE_COMMAND",
    }
    assert m[metrics.COMPLETE.name] is False
    why = [w for w in m[INCOMPLETE_BECAUSE] if w.startswith("rig not RUNNING")]
    assert why == [
        "rig not RUNNING in 1801 samples (first: SAFE_HOLD, fault STALE_COMMAND at tick 1200)"
    ]
    assert "**INCOMPLETE**" in _runs_table([m])[-1] and "STALE_COMMAND" in _runs_table([m])[-1]
    s = analyze_streaming(run)
    assert s[metrics.RIG_NOT_RUNNING.name] == m[metrics.RIG_NOT_RUNNING.name]
    assert s[metrics.RIG_STOP.name] == m[metrics.RIG_STOP.name]
    assert s[INCOMPLETE_BECAUSE] == m[INCOMPLETE_BECAUSE][-len(s[INCOMPLETE_BECAUSE]) :]
    assert main([str(run), "--no-plots"]) == 1


def test_the_rig_servers_log_fails_a_run_whose_bag_shows_no_stop(tmp_path: Path) -> None:
    """The rig's own log is the other witness: a safe stop it logged during the session (before
    the BYE) fails the run even where the bag's feedback says RUNNING; the stop after the BYE
    (the run's end) does not."""
    from hil_tools.analysis.verdict import INCOMPLETE_BECAUSE

    run = make_run(tmp_path / "r", 1_001, {})
    (run / "logs").mkdir()
    log = run / "logs" / "rig_emulator.jsonl"
    after_bye = [
        {"t_ns": 5, "event": "bye", "status": "RUNNING"},
        {
            "t_ns": 6,
            "event": "status",
            "status": "SAFE_HOLD",
            "fault": "STALE_COMMAND",
            "tick": 1000,
        },
    ]
    log.write_text("".join(json.dumps(e) + "\n" for e in after_bye))
    m = run_metrics(load_run(run))
    assert m[metrics.COMPLETE.name] is True and m[metrics.RIG_LOG_STOPS.name] == []
    during = [
        {"t_ns": 1, "event": "session", "peer": "127.0.0.1:1"},
        {"t_ns": 2, "event": "command_timeout", "status": "SAFE_HOLD"},
        {
            "t_ns": 3,
            "event": "status",
            "status": "SAFE_HOLD",
            "fault": "STALE_COMMAND",
            "tick": 700,
        },
    ]
    log.write_text("".join(json.dumps(e) + "\n" for e in during) + "{not json\n")
    m = run_metrics(load_run(run))
    assert m[metrics.COMPLETE.name] is False
    assert len(m[metrics.RIG_LOG_STOPS.name]) == 2
    assert any(w.startswith("the rig's log: command_timeout") for w in m[INCOMPLETE_BECAUSE])


def test_the_recorders_rig_names_are_the_rigs_enums() -> None:
    """The recorder (quarter_car_sim, below test_rig_bridge) names the rig's status and fault
    from its own table; it must say what test_rig_bridge.rig's enums say."""
    from hil_runtime.rig_stop import RIG_FAULT_NAMES, RIG_STATUS_NAMES
    from test_rig_bridge.rig import RigFault, RigStatus

    assert tuple(s.name for s in RigStatus) == RIG_STATUS_NAMES
    assert tuple(f.name for f in RigFault) == RIG_FAULT_NAMES
