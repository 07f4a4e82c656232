"""The component tests through the real node graph (the plant's slot driving the rig, the
controller's exciting the actuator), identified from their bags by ``scripts/identify``, on the
virtual thermodynamic rig with its sensor noise, where the truth is known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hil_tools.analysis import identify as ident
from hil_tools.bags.bagio import read_topics
from hil_tools.cli.identify import main as identify
from hil_tools.run.orchestrator import Run
from hil_tools.run.scenario import apply_overrides, named
from quarter_car_sim.models.actuator import G_ACT_DEN, G_ACT_NUM
from test_rig_bridge.params import VIRTUAL_RIG_THERMO

pytestmark = pytest.mark.graph


def _run(tmp_path: Path, name: str, overrides: list[str] | None = None) -> Path:
    sc = apply_overrides(named(name), overrides or [])
    out = tmp_path / name
    res = Run(sc, out, progress=False).execute()
    assert res.ok, res.reason
    return out


@pytest.fixture(scope="module")
def actuator_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The actuator test, composed: two of the four PRBS periods, 1 + 2 x 5.115 + 0.5 s
    (identify fits the first 70 % of the record and checks the fit on the last 30 %)."""
    return _run(
        tmp_path_factory.mktemp("actuator"),
        "actuator-prbs-hil",
        ["duration_s=11.8", "compose=true"],
    )


def test_actuator_test_through_the_graph_identifies_eq8(actuator_run: Path) -> None:
    run = actuator_run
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


def test_the_component_test_executable_takes_the_plants_place(
    tmp_path: Path, actuator_run: Path
) -> None:
    """One process per node: ``component_test`` runs in the plant's place, and its record of
    the first 1.5 s is the composed graph's (lockstep: the record does not depend on the
    wiring), so the identification above holds for it too."""
    run = _run(tmp_path, "actuator-prbs-hil", ["duration_s=1.5", "compose=false"])
    assert (run / "logs" / "plant.log").is_file()
    manifest = (run / "manifest.json").read_text()
    assert "component_test" in manifest  # the component test took the plant's place
    multi, composed = read_topics(run), read_topics(actuator_run)
    for topic in ("quarter_car/state", "actuator/command", "actuator/state", "rig/feedback"):
        a, b = multi.topics[topic], composed.topics[topic]
        ia = np.argsort(a["tick"])
        ib = np.argsort(b["tick"])[: ia.size]
        assert ia.size >= 1400, (topic, ia.size)
        np.testing.assert_array_equal(a["tick"][ia], b["tick"][ib])
        for f in a:
            np.testing.assert_allclose(
                np.asarray(a[f][ia], float), np.asarray(b[f][ib], float), rtol=0, atol=1e-9,
                err_msg=f"{topic}.{f}",
            )  # fmt: skip
    # the PRBS was on: the actuator moved
    assert np.ptp(multi.topics["actuator/command"]["u_act"]) > 100.0


def test_spring_dwells_through_the_graph_identify_the_air_spring(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _run(
        tmp_path,
        "spring-sine-grid-hil",
        # composed: lockstep's record does not depend on the wiring (one process per node, with
        # the component test's own executable in the plant's place: the test above)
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
