"""Clean ends (issue 24, findings 6 and 7): SIGTERM to every process of a run, composed and
one process per node, ends each without a traceback and with its documented exit code, and
every JSON file the run wrote is strict JSON that says what was recorded."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest
from graphutil import children, run_in_thread, wait_progress

from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import apply_overrides, named

pytestmark = pytest.mark.graph


def strict_json(path: Path) -> Any:
    """``path`` read as RFC 8259 JSON: NaN and Infinity are refused, as strict parsers do."""

    def refuse(c: str) -> None:
        raise AssertionError(f"{path}: {c} is not JSON")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


@pytest.mark.parametrize(
    "clock_mode, compose", [("realtime", True), ("lockstep", False)], ids=["composed", "multi"]
)
def test_sigterm_ends_every_process_without_a_traceback(
    tmp_path: Path, clock_mode: str, compose: bool
) -> None:
    sc = apply_overrides(
        named("stochastic-skyhook-sim"),
        ["duration_s=60", "transient_s=0", f"clock_mode={clock_mode}", f"compose={compose}"],
    )
    run = Run(sc, tmp_path / "r", progress=False)
    th, box = run_in_thread(run)
    wait_progress(run)
    assert th.is_alive(), "the run ended before the signal"
    for p in run.procs:  # the node processes below their `ros2 run`, all at once
        for c in children(p.popen.pid):
            os.kill(c, signal.SIGTERM)
    th.join(timeout=120)
    assert not th.is_alive(), "the run did not end within 120 s of SIGTERM"
    assert box["result"].status == "failed"
    for log in (tmp_path / "r" / "logs").glob("*.log"):
        text = log.read_text(errors="replace")
        assert "Traceback" not in text, f"{log.name}:\n{text[-3000:]}"
    codes = strict_json(tmp_path / "r" / "status.json")["returncodes"]
    recorder = "compose" if compose else "sim_clock"
    assert codes[recorder] == 130, codes  # interrupted (documented in docs/guides/scenarios.md)
    assert all(rc in (0, 130) for rc in codes.values()), codes
    timing = strict_json(tmp_path / "r" / "timing.json")
    assert timing["status"].startswith("interrupted"), timing["status"]
    assert timing["planned_ticks"] == sc.n_ticks
    assert 100 <= timing["ticks"] < sc.n_ticks
    assert timing["sim_time_s"] == pytest.approx(timing["ticks"] * 1e-3)
    assert timing["wall_time_s"] is not None and timing["wall_time_s"] > 0
    for f in (tmp_path / "r").rglob("*.json"):
        strict_json(f)
