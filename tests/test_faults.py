"""Every row of the rig link's fault campaign (hil_tools.fault_campaign) as a test."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_tools.fault_campaign import ROWS

pytestmark = pytest.mark.graph


@pytest.mark.parametrize("name", list(ROWS))
def test_fault_campaign_row_is_as_expected(tmp_path: Path, name: str) -> None:
    row = ROWS[name](tmp_path / name)
    assert row.ok, f"{row.name}: {row.problems}; rig: {row.rig}; run: {row.run}; bag: {row.bag}"
