"""The fault campaign of the rig link: every fault tried on a real graph, what it did, on record.

Each row runs ``bump-preview-hil-udp`` (lockstep, the rig emulator behind the rig link) with one
fault, injected by our own seeded UDP proxy (:mod:`hil_tools.run.fault_proxy`) between the bridge
and the emulator, or by killing or adding a process, and checks what a test engineer needs:

* a fault of the link itself (loss, burst, duplication, reordering, delay spikes, bit flips,
  truncated / oversized datagrams, a wrong key, replays): the lockstep's retransmission and the
  link's checks absorb it, so the record equals the offline reference to 1e-9, the link's
  counters show the fault, the rig never left RUNNING;
* a lost process (the emulator killed and restarted, the bridge killed) or a foreign ROS
  publisher: the run fails with a named cause, the rig reaches its safe state (the emulator's
  own interlock, or the recorder's e-stop) and the bag holds everything recorded until then;
* the link's faults in real time (rows ``rt_*``, issue 34; composed, 4 s): no retransmission,
  so a fault costs late feedback or, held long enough, the rig's own watchdog; either way the
  verdict is right (the rig RUNNING and the run completed, or the run failed naming the rig's
  stop, its safe stop logged to STOPPED, never complete) and nothing recorded is lost.

``scripts/fault_campaign [--out DIR] [--only NAME ...]`` writes ``bench/FAULTS.md``; each row is
also a test (tests/test_faults.py).
"""

from __future__ import annotations

import hmac
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from hashlib import sha256
from pathlib import Path

import numpy as np

from hil_runtime import wiring
from hil_runtime.vocabulary import ClockMode, RigServer
from hil_tools.bags.bagio import read_topics
from hil_tools.campaign.fault_checks import (
    EMULATOR_LATE_S,
    Row,
    bridge_diag,
    check,
    left_running,
    record_error,
    rig_log,
    scenario,
    start_and_wait,
)
from hil_tools.campaign.hello_rows import hello_replay
from hil_tools.run.fault_proxy import Faults
from hil_tools.run.orchestrator import RIG_STOP_WAIT_S, Run, ros_env
from hil_tools.run.procs import children
from hil_tools.run.scenario import apply_overrides

WRONG_KEY = bytes(range(100, 132))
#: the rig's command timeout in the link rows [ms] (their runs are 2 s of lockstep)
LINK_ROW_TIMEOUT_MS = 3000.0


def resign_with_wrong_key(data: bytes) -> bytes:
    """The datagram with its HMAC made with another key (a stranger who knows the protocol)."""
    return data[:-32] + hmac.new(WRONG_KEY, data[:-32], sha256).digest()


def link_fault(name: str, text: str, faults: Faults, counter: str) -> Callable[[Path], Row]:
    """A row for a fault of the link: the record must equal the reference, ``counter`` > 0."""

    def run(out: Path, server: str = RigServer.PYTHON.value) -> Row:
        row = Row(name, text, f"record = reference (1e-9); {counter} > 0; rig RUNNING")
        sc = scenario(server)
        # the rig's own command timeout at 3 s (the lockstep's is 10 s): the run is 2 s, and
        # where the proxy drops the bridge's BYE the rig ends the session by that timeout,
        # which the orchestrator waits for at the end (10 s of loss_10pct's 17 s before)
        res = Run(
            sc, out, progress=False, rig_faults=faults, rig_command_timeout_ms=LINK_ROW_TIMEOUT_MS
        ).execute()
        diag = bridge_diag(out)
        proxy = json.loads((out / "rig_proxy.json").read_text())
        err = record_error(out, sc)
        bag = read_topics(out)
        status = np.asarray(bag.topics["rig/feedback"]["status"])
        seen = int(float(diag.get(counter, 0)))
        row.rig = "RUNNING throughout" if not status.any() else left_running(bag, out)
        row.run = (
            f"{res.status}; link sent {diag.get('link_sent')}, retransmitted "
            f"{diag.get('link_retransmitted')}, rejected {diag.get('link_rejected')}, "
            f"duplicates {diag.get('link_duplicates')}, lost {diag.get('link_lost')}, "
            f"rtt p99 {diag.get('link_rtt_p99_us')} us"
        )
        acted = {
            k: v
            for d in ("to_rig", "to_client")
            for k, v in proxy[d].items()
            if v and k not in ("received", "forwarded", "sent")
        }
        row.bag = f"max |record - reference| = {err:.2g}; proxy: {acted}"
        check(row, res.ok, "the run did not complete")
        check(row, err <= 1e-9, f"record differs from the reference by {err:.3g}")
        check(row, seen > 0, f"{counter} is 0: the fault was not seen")
        check(row, not status.any(), "the rig left RUNNING")
        return row

    return run


#: the real-time rows' scenario (issue 34): the same road and rig, in real time, composed, 4 s
RT_BASE = ["duration_s=4.0", "transient_s=0.5", "clock_mode=realtime", "compose=true"]


def rt_link_fault(name: str, text: str, faults: Faults, counter: str) -> Callable[[Path], Row]:
    """A row for a fault of the link in real time (issue 34): there is no retransmission, so
    the fault costs late feedback or, held long enough, the rig's watchdog. Whichever way it
    goes, the verdict must be right and nothing recorded lost: the fault seen (``counter``
    > 0); no sample missing from the bag up to its newest; either the rig RUNNING in every
    sample and the run completed, or the run failed at once naming the rig's stop (or the lost
    link), the rig's safe stop in its log to STOPPED, and the metrics not complete."""
    from hil_tools.analysis.runs import analyze
    from hil_tools.bags.bagio import tick_report

    def run(out: Path, server: str = RigServer.PYTHON.value) -> Row:
        row = Row(
            name,
            f"real time: {text}",
            f"{counter} > 0; nothing lost; rig RUNNING and completed, or failed naming the "
            "rig's stop with its safe stop to STOPPED, never complete",
        )
        sc = apply_overrides(scenario(server), RT_BASE)
        res = Run(sc, out, progress=False, rig_faults=faults).execute()
        diag = bridge_diag(out)
        bag = read_topics(out)
        fb = bag.topics["rig/feedback"]
        stopped = bool(np.any(fb["status"]) or np.any(fb["fault_code"]))
        newest = int(np.max(fb["tick"])) if fb["tick"].size else -1
        missing = {t: r["missing"] for t, r in tick_report(bag, newest).items() if r["missing"]}
        (m,) = analyze([out], None, plots=False)
        log = rig_log(out)
        stops = [e.get("status") for e in log if e.get("event") == "status"]
        seen = int(float(diag.get(counter, 0)))
        row.rig = "RUNNING throughout" if not stopped else left_running(bag, out)
        row.run = (
            f"{res.status}: {res.reason.splitlines()[0] if res.reason else ''}; late "
            f"{diag.get('link_late')}, rejected {diag.get('link_rejected')}, lost "
            f"{diag.get('link_lost')}, fidelity {m.get('fidelity')}, complete {m['complete']}"
        )
        row.bag = f"newest tick {newest} of {sc.n_ticks}; missing {missing or 'none'}"
        check(row, seen > 0, f"{counter} is 0: the fault was not seen")
        check(row, not missing, f"samples missing from the bag: {missing}")
        if stopped:
            check(row, res.status == "failed", "the rig stopped and the run did not fail")
            check(
                row,
                "rig stopped" in res.reason or "rig link lost" in res.reason,
                "the cause does not name the rig's stop",
            )
            check(row, not m["complete"], "a run whose rig stopped is complete")
            check(row, "STOPPED" in stops, "the rig's log has no STOPPED")
        else:
            check(row, res.ok, f"the rig stayed RUNNING and the run {res.status}")
        return row

    return run


def emulator_killed_and_restarted(out: Path, server: str = RigServer.PYTHON.value) -> Row:
    row = Row(
        "emulator_killed",
        "the rig emulator SIGKILLed mid-run, then started again on its port",
        "run failed, cause the lost link; bag readable up to there; the bridge "
        "does not resume with the new rig (it latches the lost link)",
    )
    # 10 s: the kill comes at about 1.5 s; the recorder records on after its e-stop until the
    # run's end (a dead rig never reports STOPPED), 30 s of which took 6 s of wall time
    sc = apply_overrides(scenario(server), ["duration_s=10"])
    run = Run(sc, out, progress=False)
    th, box = start_and_wait(run)
    emu = next(p for p in run.procs if p.name == "rig_emulator")
    # the Python emulator runs under `ros2 run`; the C server is the process itself
    for c in children(emu.popen.pid) or [emu.popen.pid]:
        os.kill(c, signal.SIGKILL)
    killed_at = time.monotonic()
    restarted = subprocess.Popen(
        emu.cmd, env=run._env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        th.join(timeout=180)
    finally:
        restarted.send_signal(signal.SIGINT)
        restarted.wait(timeout=10)
    ended_s = time.monotonic() - killed_at
    res = box["result"]
    bag = read_topics(out)
    faults = set(np.asarray(bag.topics["rig/feedback"]["fault_code"]).tolist())
    safe = json.loads((out / "timing.json").read_text()).get("safe_stop", {})
    row.rig = (
        "emulator killed: its rig's state is the machine's own (unknown to the bridge);"
        " the restarted emulator got no session"
    )
    row.run = f"{res.status}: {res.reason.splitlines()[0]}"
    row.bag = (
        f"{bag.topics['rig/feedback']['tick'].size} feedback samples, truncated "
        f"{bag.truncated}, fault codes {sorted(faults)}; safe stop {safe.get('cause')}"
    )
    check(row, res.status == "failed", "the run did not fail")
    check(row, "rig link lost" in res.reason, "the cause does not name the lost link")
    check(row, 7 in faults, "no LINK_LOST fault in the bag")
    check(row, not bag.truncated, "the bag is truncated")
    # the orchestrator does not wait for a STOPPED that the dead emulator will never log
    # (it waited RIG_STOP_WAIT_S, 15 s, before: issue 24), and the note says what it recorded
    recorded = float(safe.get("recorded_after_s") or safe.get("stopped_after_s") or 0.0)
    row.run += (
        f"; run ended {ended_s:.1f} s after the kill, the recorder {recorded:.1f} s after "
        "its e-stop"
    )
    # what is left after the recorder's own wait for STOPPED is the orchestrator's stop of the
    # processes (before: RIG_STOP_WAIT_S more, for the dead emulator's log)
    check(
        row,
        ended_s < recorded + RIG_STOP_WAIT_S / 2,
        f"the run ended {ended_s - recorded:.1f} s after the recorder's wait",
    )
    note = safe.get("note", "")
    check(row, not note or "recorded after the e-stop" in note, f"safe_stop note: {note!r}")
    return row


def bridge_killed(out: Path, server: str = RigServer.PYTHON.value) -> Row:
    row = Row(
        "bridge_killed",
        "the bridge SIGKILLed mid-run",
        "the emulator's own command "
        "timeout: safe state, STOPPED within the timeout plus one hold and ramp",
    )
    from hil_tools.run.orchestrator import EMULATOR_TIMEOUT_MS

    sc = apply_overrides(scenario(server), ["duration_s=30", "compose=false"])  # a bridge
    run = Run(sc, out, progress=False)
    th, box = start_and_wait(run)
    bridge = next(p for p in run.procs if p.name == "bridge")
    for c in children(bridge.popen.pid):
        os.kill(c, signal.SIGKILL)
    th.join(timeout=180)
    res = box["result"]
    log = rig_log(out)
    timeout = next((e for e in log if e["event"] == "command_timeout"), None)
    stop = next((e for e in log if e.get("status") == "STOPPED"), None)
    limit_s = EMULATOR_TIMEOUT_MS[ClockMode.LOCKSTEP] * 1e-3
    hold_ramp_s = 0.2 + 0.07 / 0.02  # hold_ticks 200, 70 mm at 0.02 m/s (the defaults)
    row.run = f"{res.status}: {res.reason.splitlines()[0]}"
    if timeout and stop:
        t_to = (timeout["t_ns"] - timeout["last_command_ns"]) * 1e-9
        t_stop = (stop["t_ns"] - timeout["last_command_ns"]) * 1e-9
        row.rig = (
            f"command timeout {t_to:.3f} s after the last command (limit {limit_s} s), "
            f"STOPPED after {t_stop:.3f} s"
        )
        # the emulator is an ordinary process on a loaded two-core VM (a fresh clone's first
        # CI run measured 15.4 s): a real rig controller runs on a real-time target
        check(row, t_stop <= limit_s + hold_ramp_s + EMULATOR_LATE_S, "STOPPED too late")
    else:
        row.rig = "no command timeout / STOPPED in the emulator's log"
        check(row, False, row.rig)
    row.bag = f"truncated {read_topics(out).truncated}"
    check(row, res.status == "failed", "the run did not fail")
    return row


#: The intruder's first tick: far beyond any run's, so its samples are easy to find in a bag.
INTRUDER_TICK0 = 10_000_000
#: A process that joins a run's domain and publishes on a loop topic (argv: topic, type), as a
#: stranger would: the loop's own QoS, ticks far from the run's, 20 mm where there is a set-point.
INTRUDER = """
import sys, time, rclpy
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy
from hil_runtime.cdr import message_class
topic, msgtype = sys.argv[1], sys.argv[2]
rclpy.init()
node = rclpy.create_node("intruder")
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                 reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
cls = message_class(msgtype)
pub = node.create_publisher(cls, topic, qos)
k = 0
t_end = time.monotonic() + 60
while time.monotonic() < t_end:
    m = cls()
    m.tick = INTRUDER_TICK0 + k
    if hasattr(m, "z_set"):
        m.z_set = 0.02
    pub.publish(m)
    k += 1
    time.sleep(0.002)
""".replace("INTRUDER_TICK0", str(INTRUDER_TICK0))


def foreign_publisher(out: Path, server: str = RigServer.PYTHON.value) -> Row:
    row = Row(
        "foreign_publisher",
        "a second ROS process publishes rig/command (20 mm) on the run's domain",
        "run failed with the cause named; rig to its safe state; "
        "nothing of the stranger's in the bag",
    )
    sc = apply_overrides(scenario(server), ["duration_s=30"])
    run = Run(sc, out, progress=False)
    th, box = start_and_wait(run)
    domain = json.loads((out / "manifest.json").read_text())["ros_domain_id"]
    env = ros_env(int(domain))
    topic = "rig/command"
    intruder = subprocess.Popen(
        [sys.executable, "-c", INTRUDER, topic, wiring.link(topic).msg_type],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        th.join(timeout=180)
    finally:
        intruder.kill()
        intruder.wait(timeout=10)
    res = box["result"]
    bag = read_topics(out)
    status = np.asarray(bag.topics["rig/feedback"]["status"])
    ticks = bag.topics["rig/command"]["tick"]
    safe = json.loads((out / "timing.json").read_text()).get("safe_stop", {})
    row.rig = (
        f"status at the end {int(status[-1])} (0 RUNNING .. 3 STOPPED); "
        f"STOPPED {safe.get('stopped_after_s')} s after the e-stop"
    )
    row.run = f"{res.status}: {res.reason.splitlines()[0]}"
    row.bag = f"rig/command ticks {int(ticks.min())}..{int(ticks.max())}"
    check(
        row,
        res.status == "failed" and "foreign writer on rig/command" in res.reason,
        "the run did not fail with the foreign writer named",
    )
    check(row, status[-1] != 0, "the rig is still RUNNING")
    check(row, int(ticks.max()) < INTRUDER_TICK0, "the stranger's samples are in the bag")
    return row


ROWS: dict[str, Callable[..., Row]] = {
    "loss_1pct": link_fault(
        "loss_1pct",
        "1 % of datagrams lost, both ways",
        Faults(loss=0.01, seed=1),
        "link_retransmitted",
    ),
    "loss_10pct": link_fault(
        "loss_10pct", "10 % lost, both ways", Faults(loss=0.10, seed=2), "link_retransmitted"
    ),
    "burst_50ms": link_fault(
        "burst_50ms",
        "every datagram lost for 50 ms",
        # timed from the 200th datagram: after the handshake and the graph's start-up
        Faults(burst_start_s=0.5, burst_s=0.05, burst_after=200, seed=3),
        "link_retransmitted",
    ),
    "duplicate": link_fault(
        "duplicate", "5 % sent twice", Faults(duplicate=0.05, seed=4), "link_rejected"
    ),
    "reorder": link_fault(
        "reorder",
        "5 % held back behind the next one",
        Faults(reorder=0.05, seed=5),
        "link_retransmitted",
    ),
    "delay_20ms": link_fault(
        "delay_20ms",
        "1 % delayed by 20 ms",
        Faults(delay_spike=0.01, delay_spike_s=0.02, seed=6),
        "link_retransmitted",
    ),
    "bit_flip": link_fault(
        "bit_flip", "2 % with one bit flipped", Faults(bit_flip=0.02, seed=7), "link_rejected"
    ),
    "truncated": link_fault(
        "truncated", "2 % cut short", Faults(truncate=0.02, seed=8), "link_rejected"
    ),
    "oversized": link_fault(
        "oversized", "2 % with bytes appended", Faults(oversize=0.02, seed=9), "link_rejected"
    ),
    "wrong_key": link_fault(
        "wrong_key",
        "2 % re-signed with another key",
        Faults(mutate=resign_with_wrong_key, mutate_p=0.02, seed=10),
        "link_rejected",
    ),
    "replay": link_fault(
        "replay",
        "2 % followed by a replay of an older datagram",
        Faults(replay=0.02, seed=11),
        "link_rejected",
    ),
    # issue 34: the link's faults in real time (no retransmission: late feedback, or the rig's
    # own watchdog; the verdict and the record must hold either way)
    "rt_loss_1pct": rt_link_fault(
        "rt_loss_1pct", "1 % of datagrams lost, both ways", Faults(loss=0.01, seed=1), "link_late"
    ),
    "rt_burst_50ms": rt_link_fault(
        "rt_burst_50ms",
        "every datagram lost for 50 ms (past the rig's 20-sample watchdog)",
        Faults(burst_start_s=1.0, burst_s=0.05, burst_after=200, seed=3),
        "link_late",
    ),
    "rt_delay_20ms": rt_link_fault(
        "rt_delay_20ms",
        "1 % delayed by 20 ms",
        Faults(delay_spike=0.01, delay_spike_s=0.02, seed=6),
        "link_late",
    ),
    "rt_bit_flip": rt_link_fault(
        "rt_bit_flip", "2 % with one bit flipped", Faults(bit_flip=0.02, seed=7), "link_rejected"
    ),
    "rt_replay": rt_link_fault(
        "rt_replay",
        "2 % followed by a replay of an older datagram",
        Faults(replay=0.02, seed=11),
        "link_rejected",
    ),
    "emulator_killed": emulator_killed_and_restarted,
    "bridge_killed": bridge_killed,
    "foreign_publisher": foreign_publisher,
    **{f"hello_{m}": hello_replay(m) for m in ("before", "during", "after", "flood")},
}
