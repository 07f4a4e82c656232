"""The metric schema: every number a run, the linear model or the design tools report.

One home for the names (the keys of ``metrics.json``, the columns of a sweep's table, the
rows of the report), their units and what they mean. Code refers to ``BODY_ACC_STD.name``
(or the module constants below), never to the string itself.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    """One reported number.

    Attributes
    ----------
    name : str
        Key in ``metrics.json`` and column of a sweep's table.
    unit : str
        SI unit ("" for a ratio or a count).
    description : str
        What it is, with the paper's symbol.
    """

    name: str
    unit: str
    description: str


# --- the paper's performance figures (section 4 and 6; Table 3, Figs. 8-10) ----------------------
BODY_ACC_STD = Metric("body_acc_std_mps2", "m/s^2", "sigma of the body acceleration ddz_B")
BODY_ACC_STD_0P1_1HZ = Metric(
    "body_acc_std_0p1_1hz_mps2", "m/s^2", "sigma of ddz_B within 0.1-1 Hz (the paper's band)"
)
BODY_ACC_WK_RMS = Metric(
    "body_acc_wk_rms_mps2", "m/s^2", "r.m.s. of ddz_B weighted by ISO 2631-1 W_k"
)
WHEEL_LOAD_STD_REL = Metric(
    "wheel_load_std_rel", "", "sigma of the dynamic wheel load over the static one, F_W/F_W0"
)
COMPRESSION_STD = Metric("compression_std_m", "m", "sigma of the suspension compression z")
ACTUATOR_FORCE_STD = Metric("actuator_force_std_n", "N", "sigma of the actuator force dF_Act")
BODY_ACC_PEAK = Metric("body_acc_peak_mps2", "m/s^2", "peak |ddz_B| (bump)")
WHEEL_LOAD_PEAK = Metric("wheel_load_peak_n", "N", "peak |F_W| (bump)")
COMPRESSION_PEAK = Metric("compression_peak_m", "m", "peak |z| (bump)")
ACTUATOR_SATURATED = Metric(
    "actuator_saturated_fraction", "", "share of samples with the actuator at its force limit"
)
STATIC_WHEEL_LOAD = Metric("static_wheel_load_n", "N", "static wheel load F_W0 = (m_B + m_W) g")

#: The sigma of the stochastic road, in the order of the paper's tables.
SIGMAS: tuple[Metric, ...] = (
    BODY_ACC_STD,
    BODY_ACC_STD_0P1_1HZ,
    WHEEL_LOAD_STD_REL,
    COMPRESSION_STD,
    ACTUATOR_FORCE_STD,
)
#: The peaks of the bump.
PEAKS: tuple[Metric, ...] = (BODY_ACC_PEAK, WHEEL_LOAD_PEAK, COMPRESSION_PEAK)

# --- the run's own quality --------------------------------------------------------------------
COMPLETE = Metric("complete", "", "every sample of the window recorded, the bag intact")
MISSING_TICKS = Metric("missing_ticks", "", "loop samples missing from the bag")
OVERRUNS = Metric("overruns", "", "samples computed a period or more after they were due")
WATCHDOG_EVENTS = Metric("watchdog_events", "", "watchdog events of any node")
REAL_TIME_FACTOR = Metric("real_time_factor", "", "sim time over wall time")

PERFORMANCE: tuple[Metric, ...] = (*SIGMAS, BODY_ACC_WK_RMS, *PEAKS, ACTUATOR_SATURATED)
ALL: tuple[Metric, ...] = (
    *PERFORMANCE,
    STATIC_WHEEL_LOAD,
    COMPLETE,
    MISSING_TICKS,
    OVERRUNS,
    WATCHDOG_EVENTS,
    REAL_TIME_FACTOR,
)
BY_NAME: dict[str, Metric] = {m.name: m for m in ALL}

# --- the bag's bookkeeping (appended to ALL and BY_NAME) ---------------------------------------
TICKS = Metric("ticks", "", "samples of quarter_car/state recorded in the analysis window")
EXPECTED_TICKS = Metric("expected_ticks", "", "samples the analysis window has")
EVENTS = Metric("events", "", "events (diagnostic_msgs/DiagnosticStatus) in the bag")
BAG_TRUNCATED = Metric(
    "bag_truncated",
    "",
    "the bag was read only in part: no metadata.yaml (recorder killed) or a file cut short; "
    "read to its last complete record (bag_note says where)",
)
BAG_DAMAGED = Metric(
    "bag_damaged", "", "chunks of the bag failed a check (CRC, decompression) and were skipped"
)
DUPLICATE_TICKS = Metric("duplicate_ticks", "", "loop samples recorded more than once (streamed)")
SAMPLES_BEYOND_END = Metric(
    "samples_beyond_end", "", "loop samples with a tick after the run's last one (streamed)"
)
PSD_SEGMENTS = Metric("psd_segments", "", "Welch segments of the spectral metrics (streamed)")
#: A sigma of the linear model only: the actuator's force demand (airspring_graph.paper).
ACTUATOR_DEMAND_STD = Metric(
    "actuator_demand_std_n", "N", "sigma of the actuator force demand u_Act (linear model)"
)

BOOKKEEPING: tuple[Metric, ...] = (
    TICKS,
    EXPECTED_TICKS,
    EVENTS,
    BAG_TRUNCATED,
    BAG_DAMAGED,
    DUPLICATE_TICKS,
    SAMPLES_BEYOND_END,
    PSD_SEGMENTS,
)
ALL = (*ALL, *BOOKKEEPING, ACTUATOR_DEMAND_STD)
BY_NAME = {m.name: m for m in ALL}

# --- the record's integrity and the rig link (issue: a loop no stranger can steer) ----------
RECORDER_GAPS = Metric("recorder_gaps", "", "loop samples the recorder saw skip a tick")
RECORDER_DUPLICATES = Metric(
    "recorder_duplicates", "", "loop samples the recorder saw twice, or out of order"
)
FOREIGN_WRITERS = Metric(
    "foreign_writers", "", "loop topics that had a second writer (the run is refused)"
)
OUT_OF_ORDER_INPUTS = Metric(
    "out_of_order_inputs", "", "samples the nodes dropped as out of order or duplicate"
)
LINK_RTT_P50 = Metric("link_rtt_p50_us", "us", "rig link round-trip time, median")
LINK_RTT_P99 = Metric("link_rtt_p99_us", "us", "rig link round-trip time, 99th percentile")
LINK_RTT_MAX = Metric("link_rtt_max_us", "us", "rig link round-trip time, maximum")
LINK_LOST = Metric("link_lost", "", "rig link: samples the rig never answered")
LINK_LATE = Metric("link_late", "", "rig link, real time: feedback of an older sample used")
LINK_REJECTED = Metric(
    "link_rejected", "", "rig link: datagrams dropped by a check (length ... sequence)"
)
LINK_DUPLICATES = Metric("link_duplicates", "", "rig link: feedback of a sample already answered")
INTEGRITY: tuple[Metric, ...] = (
    RECORDER_GAPS,
    RECORDER_DUPLICATES,
    FOREIGN_WRITERS,
    OUT_OF_ORDER_INPUTS,
)
LINK: tuple[Metric, ...] = (
    LINK_RTT_P50,
    LINK_RTT_P99,
    LINK_RTT_MAX,
    LINK_LOST,
    LINK_LATE,
    LINK_REJECTED,
    LINK_DUPLICATES,
)
ALL = (*ALL, *INTEGRITY, *LINK)

# --- real-time fidelity (issue: real time within reach of the machine's floor) ---------------
FIDELITY = Metric(
    "fidelity",
    "",
    "share of its samples the worst node computed from fresh inputs (every input at k-1), "
    "as of the nodes' last diagnostics; 1 in a clean lockstep run",
)
FIDELITY_OK = Metric(
    "fidelity_ok", "", "fidelity at least the scenario's min_fidelity (else never complete)"
)
ALL = (*ALL, FIDELITY, FIDELITY_OK)

# --- the rig's own state (issue 34: a run whose rig stopped is never complete) ----------------
RIG_NOT_RUNNING = Metric(
    "rig_not_running",
    "",
    "samples of rig/feedback (the whole run) whose rig was not RUNNING or reported a fault",
)
RIG_STOP = Metric(
    "rig_stop",
    "",
    "the first such sample: tick, status and fault names (from the bag), or null",
)
RIG_LOG_STOPS = Metric(
    "rig_log_stops",
    "",
    "status changes away from RUNNING, and command timeouts, in the rig server's own log "
    "during the run's session (before its BYE)",
)
RIG: tuple[Metric, ...] = (RIG_NOT_RUNNING, RIG_STOP, RIG_LOG_STOPS)
ALL = (*ALL, *RIG)

# --- real time held (issue 35: a run that lost real time says so) -----------------------------
LATE_SHARE = Metric(
    "late_share",
    "",
    "real time: share of its samples the worst node released 1 ms or more after they were "
    "due (null in lockstep)",
)
LATE_STRETCH_MAX = Metric(
    "late_stretch_max",
    "samples",
    "real time: the longest stretch of samples in a row released 1 ms or more late (worst node)",
)
REALTIME_HELD = Metric(
    "realtime_held",
    "",
    "real time: late_share within the scenario's max_late_share (else never complete; "
    "null in lockstep)",
)
LOOP_CPUS = Metric(
    "loop_cpus",
    "",
    "the CPUs the loop ran on (the scenario's loop_cpus as placed; null: not placed)",
)
LOOP_ISOLATED = Metric(
    "loop_isolated",
    "",
    "whether loop_cpus were kept free of other work (isolcpus or scripts/isolate)",
)
REALTIME: tuple[Metric, ...] = (
    LATE_SHARE,
    LATE_STRETCH_MAX,
    REALTIME_HELD,
    LOOP_CPUS,
    LOOP_ISOLATED,
)
ALL = (*ALL, *REALTIME)

# --- the uncertainty of a run's sigma (hil_tools.analysis.signals.std_ci) -----------------------
#: confidence level of the intervals
CI_LEVEL = 0.95


def _ci(m: Metric) -> Metric:
    return Metric(
        f"{m.name}_ci95", m.unit, f"95 % confidence interval [low, high] of the {m.description}"
    )


#: the interval of each sigma of a run, by the sigma's name
CI95: dict[str, Metric] = {m.name: _ci(m) for m in SIGMAS}
ALL = (*ALL, *CI95.values())
BY_NAME = {m.name: m for m in ALL}
