"""Every row of the rig link's fault campaign (hil_tools.campaign.faults) as a test, against
the Python emulator; against the C rig server (rig_link_c) the rows that try each of its parts:
a corrupted datagram (the checks), a replay (the sequence), a HELLO replayed after the BYE (the
offers of protocol 1.1) and the server killed. ``scripts/fault_campaign`` runs every row
against both (bench/FAULTS.md).

The row ``bridge_killed`` is not run here: ``tests/test_udp_backend.py::
test_killing_the_bridge_brings_the_rig_to_its_safe_state_on_its_own`` kills the bridge against
both servers with tighter bounds (the same run, with the rig's command timeout at 3 s)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_tools.campaign.faults import ROWS

pytestmark = pytest.mark.graph

#: the rows of test_udp_backend's bridge-killed test
ELSEWHERE = {"bridge_killed"}
#: the real-time rows (issue 34) tried here: one that the link absorbs as late feedback, one
#: past the rig's watchdog, each against one server (scripts/fault_campaign runs all of them
#: against both: bench/FAULTS.md)
RT_HERE = {"rt_burst_50ms": "python", "rt_bit_flip": "c"}
PY_ROWS = [n for n in ROWS if n not in ELSEWHERE and not n.startswith("rt_")]
C_ROWS = ["bit_flip", "replay", "hello_after", "emulator_killed"]


def test_the_rows_left_to_other_tests_are_rows_of_the_campaign() -> None:
    """A row renamed in the campaign must not silently drop out of both tests."""
    assert set(ROWS) >= ELSEWHERE | set(RT_HERE), sorted((ELSEWHERE | set(RT_HERE)) - set(ROWS))


@pytest.mark.parametrize(
    ("name", "server"),
    [(n, "python") for n in PY_ROWS] + [(n, "c") for n in C_ROWS] + list(RT_HERE.items()),
    ids=[f"{n}" for n in PY_ROWS]
    + [f"{n}-c" for n in C_ROWS]
    + [f"{n}-{s}" for n, s in RT_HERE.items()],
)
def test_fault_campaign_row_is_as_expected(tmp_path: Path, name: str, server: str) -> None:
    row = ROWS[name](tmp_path / name, server=server)
    assert row.ok, f"{row.name}: {row.problems}; rig: {row.rig}; run: {row.run}; bag: {row.bag}"
