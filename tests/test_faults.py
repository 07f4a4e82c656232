"""Every row of the rig link's fault campaign (hil_tools.fault_campaign) as a test, against
the Python emulator; against the C rig server (rig_link_c) the rows that try each of its parts:
a corrupted datagram (the checks), a replay (the sequence), a HELLO replayed after the BYE (the
offers of protocol 1.1), the bridge killed (its own command timeout and safe stop) and the
server killed. ``scripts/fault_campaign`` runs every row against both (bench/FAULTS.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_tools.fault_campaign import ROWS

pytestmark = pytest.mark.graph

C_ROWS = ["bit_flip", "replay", "hello_after", "bridge_killed", "emulator_killed"]


@pytest.mark.parametrize(
    ("name", "server"),
    [(n, "python") for n in ROWS] + [(n, "c") for n in C_ROWS],
    ids=[f"{n}" for n in ROWS] + [f"{n}-c" for n in C_ROWS],
)
def test_fault_campaign_row_is_as_expected(tmp_path: Path, name: str, server: str) -> None:
    row = ROWS[name](tmp_path / name, server=server)
    assert row.ok, f"{row.name}: {row.problems}; rig: {row.rig}; run: {row.run}; bag: {row.bag}"
