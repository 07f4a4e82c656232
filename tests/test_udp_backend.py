"""The bridge over the rig link to the rig emulator: the same record as the in-process rig,
and the rig's own safe state when the bridge is gone."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from graphutil import children, run_in_thread, wait_progress

from hil_tools.bags.bagio import read_topics
from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import apply_overrides, named

pytestmark = pytest.mark.graph


def test_lockstep_over_the_rig_link_records_what_the_in_process_rig_records(
    tmp_path: Path,
) -> None:
    """The Python emulator and the C rig server (rig_link_c, the linear spring) over the link:
    both records equal the offline reference of the same scenario to 1e-9 (here: to the bit),
    the reference carrying the link's latency budget (bridge.rig_latency_ticks, issue 34), as
    real time over the link does: the in-process rig of the same TestRig, one sample later."""
    from airspring_graph.reference import simulate
    from hil_tools.run.reference_config import graph_config

    sc = apply_overrides(named("bump-preview-hil-udp"), ["duration_s=2.0", "compose=true"])
    ref = simulate(graph_config(sc), sc.n_ticks)
    virtual = simulate(graph_config(apply_overrides(named("bump-preview-hil"), ["duration_s=2.0"])),
                       sc.n_ticks)  # fmt: skip
    # the latency is in the reference: its loop is not the virtual rig's
    assert (
        np.max(np.abs(ref["quarter_car/state"]["ddz_b"] - virtual["quarter_car/state"]["ddz_b"]))
        > 1e-3
    )
    runs = {}
    for label, extra in (("python", []), ("c", ["rig_server=c"])):
        # composed (the record does not depend on the wiring: tests/test_compose.py); the
        # bridge-killed test below runs one process per node over the link
        sc = apply_overrides(
            named("bump-preview-hil-udp"), ["duration_s=2.0", "compose=true", *extra]
        )
        res = Run(sc, tmp_path / label, progress=False).execute()
        assert res.ok, res.reason
        runs[label] = read_topics(tmp_path / label)
    for label in ("python", "c"):
        b = runs[label]
        for topic, cols in ref.items():
            ib = np.argsort(b.topics[topic]["tick"])
            np.testing.assert_array_equal(b.topics[topic]["tick"][ib], cols["tick"])
            for f, x in cols.items():
                np.testing.assert_allclose(
                    np.asarray(b.topics[topic][f])[ib].astype(float),
                    np.asarray(x).astype(float),
                    rtol=0,
                    atol=1e-9,
                    err_msg=f"{label}: {topic}.{f}",
                )
        bridge = [d for d in b.diagnostics if d["name"].endswith("bridge")][-1]
        assert int(bridge["link_lost"]) == 0 and int(bridge["link_rejected"]) == 0, label
        assert float(bridge["link_rtt_p50_us"]) > 0
    a = runs["python"]
    assert np.max(np.abs(a.topics["rig/feedback"]["f_meas"])) > 100  # not a record of zeros
    listening = _rig_log(tmp_path / "c")[0]
    assert listening["event"] == "listening" and listening["server"] == "c", listening
    exit_ = _rig_log(tmp_path / "c")[-1]
    assert exit_["event"] == "exit" and exit_["rejected"] == {} and exit_["accepted"] > 2000


def _rig_log(run_dir: Path) -> list[dict[str, object]]:
    lines = (run_dir / "logs" / "rig_emulator.jsonl").read_text().splitlines()
    return [json.loads(x) for x in lines]


@pytest.mark.parametrize("server", ["python", "c"])
def test_killing_the_bridge_brings_the_rig_to_its_safe_state_on_its_own(
    tmp_path: Path, server: str
) -> None:
    sc = apply_overrides(
        named("stochastic-passive-hil-udp"),
        ["duration_s=60", "transient_s=0", "bridge.hold_ticks=100", "bridge.ramp_speed_mps=0.05",
         f"rig_server={server}"],
    )  # fmt: skip
    # the rig's own timeout at 3 s, not the lockstep's 10 s: what is tested is that it acts,
    # on time, and brings the rig to STOPPED (the campaign's row keeps the 10 s)
    run = Run(sc, tmp_path / "r", progress=False, rig_command_timeout_ms=3000.0)
    th, box = run_in_thread(run)
    wait_progress(run)
    bridge = next(p for p in run.procs if p.name == "bridge")
    for c in children(bridge.popen.pid):
        os.kill(c, signal.SIGKILL)
    th.join(timeout=180)
    assert box["result"].status == "failed"
    # no wait for a STOPPED nothing can report: the bridge was the rig/feedback writer
    assert "no safe stop through the graph: the bridge is gone" in box["result"].reason
    log = _rig_log(run.out)
    events = [e["event"] for e in log]
    assert "command_timeout" in events  # the rig's own interlock, not a BYE
    timeout = next(e for e in log if e["event"] == "command_timeout")
    t_stop = next(e["t_ns"] for e in log if e.get("status") == "STOPPED")
    t_last = timeout["last_command_ns"]
    limit_s = run.rig_timeout_ms * 1e-3
    assert limit_s == 3.0
    # the timeout acted on time, and the rig was STOPPED within the timeout plus one safe
    # stop: hold 100 samples, then at most 70 mm at 0.05 m/s (its own 1 kHz clock). The
    # emulator is an ordinary process on a loaded two-core machine: it may wake up to a few
    # hundred ms late (0.10 s in one CI run, 0.6 s over the whole stop in a fresh clone's
    # first run, beside pip's and colcon's work); a rig controller on a real-time target
    # would not
    late_s = 1.0
    assert limit_s <= (timeout["t_ns"] - t_last) * 1e-9 <= limit_s + late_s
    assert (t_stop - t_last) * 1e-9 <= limit_s + 0.1 + 0.07 / 0.05 + late_s
