"""The component tests through the real node graph (the plant's slot driving the rig, the
controller's exciting the actuator), identified from their bags by ``scripts/identify``, on the
virtual thermodynamic rig with its sensor noise, where the truth is known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hil_tools import identify as ident
from hil_tools.identify_cli import main as identify
from hil_tools.orchestrator import Run
from hil_tools.scenario import apply_overrides, named
from quarter_car_sim.models.actuator import G_ACT_DEN, G_ACT_NUM
from test_rig_bridge.params import VIRTUAL_RIG_THERMO

pytestmark = pytest.mark.graph


def _run(tmp_path: Path, name: str, overrides: list[str] | None = None) -> Path:
    sc = apply_overrides(named(name), overrides or [])
    out = tmp_path / name
    res = Run(sc, out, progress=False).execute()
    assert res.ok, res.reason
    return out


def test_actuator_test_through_the_graph_identifies_eq8(tmp_path: Path) -> None:
    # two of the four PRBS periods, 1 + 2 x 5.115 + 0.5 s (identify fits the first 70 % of the
    # record and checks the fit on the last 30 %)
    run = _run(tmp_path, "actuator-prbs-hil", ["duration_s=11.8"])
    assert (run / "logs" / "plant.log").is_file()
    manifest = (run / "manifest.json").read_text()
    assert "component_test" in manifest  # the component test took the plant's place
    assert identify(["actuator", str(run)]) == 0
    doc = yaml.safe_load((run / "identified" / "actuator.yaml").read_text())
    dc = G_ACT_NUM[-1] / G_ACT_DEN[-1]
    f3 = ident.f_3db(np.asarray(G_ACT_NUM), np.asarray(G_ACT_DEN))
    assert doc["dc_gain"] == pytest.approx(dc, rel=0.02)
    assert doc["f_3db_hz"] == pytest.approx(f3, rel=0.02)
    assert doc["fit_percent_holdout"] > 90 and len(doc["den"]) == 4
    for png in ("actuator_frf.png", "actuator_validation.png"):
        assert (run / "identified" / png).stat().st_size > 10_000
    # the wrong test for the question: one clear error, exit 2
    assert identify(["spring", str(run)]) == 2


def test_spring_dwells_through_the_graph_identify_the_air_spring(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _run(
        tmp_path,
        "spring-sine-grid-hil",
        # composed: lockstep's record does not depend on the wiring (the actuator test above
        # runs one process per node, the component test's own executable in the plant's place)
        [
            "plant.test_amplitudes_mm=1,10",
            "plant.test_frequencies_hz=2,4,10",
            "duration_s=18.5",
            "compose=true",
        ],
    )
    assert identify(["spring", str(run), "--out", str(tmp_path / "fit")]) == 0
    doc = yaml.safe_load((tmp_path / "fit" / "spring.yaml").read_text())
    th, truth = doc["thermo"], VIRTUAL_RIG_THERMO
    assert th["stiffness_n_per_m"] == pytest.approx(truth.stiffness_n_per_m, rel=0.03)
    assert th["k_fric_n_per_m"] == pytest.approx(truth.k_fric_n_per_m, rel=0.15)
    assert th["f_fric_n"] == pytest.approx(truth.f_fric_n, rel=0.15)
    assert len(doc["dwells"]) == 6
    # 1 mm lies inside the friction element's elastic range (4 mm): stiffer, little loss
    by = {(d["amplitude_mm"], d["frequency_hz"]): d for d in doc["dwells"]}
    assert by[(1.0, 4.0)]["k_abs_n_per_m"] > by[(10.0, 4.0)]["k_abs_n_per_m"] + 2000
    assert by[(10.0, 4.0)]["loss_angle_deg"] > 5 > by[(1.0, 4.0)]["loss_angle_deg"]
    for png in ("spring_stiffness.png", "spring_loops.png"):
        assert (tmp_path / "fit" / png).stat().st_size > 10_000
    assert "truth" in capsys.readouterr().out
    assert identify(["actuator", str(run)]) == 2
    assert "not an actuator test" in capsys.readouterr().err
