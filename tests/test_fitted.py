"""Fitted component models carried into the linear models: the model files, the design tool's
and the analysis's predictions with them, and the actuator node's own G_Act."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hil_tools.analysis.report import _gap_closed
from hil_tools.analysis.runs import model_prediction
from hil_tools.design.command import main as design
from hil_tools.run.scenario import ScenarioError, apply_overrides, named
from quarter_car_sim import fitted
from quarter_car_sim.models import ParameterError
from quarter_car_sim.models.actuator import G_ACT_DEN, G_ACT_NUM


def _files(tmp_path: Path, c: float, num: tuple[float, ...] = G_ACT_NUM) -> tuple[Path, Path]:
    tmp_path.mkdir(parents=True, exist_ok=True)
    act, spr = tmp_path / "actuator.yaml", tmp_path / "spring.yaml"
    act.write_text(yaml.safe_dump({"model": "actuator", "num": list(num), "den": list(G_ACT_DEN)}))
    spr.write_text(
        yaml.safe_dump(
            {
                "model": "air_spring",
                "linear": {
                    "stiffness_n_per_m": c,
                    "stiffness_by_amplitude_mm": {1.0: c + 4000.0, 10.0: c},
                },
            }
        )
    )
    return act, spr


def test_model_files_are_checked(tmp_path: Path) -> None:
    act, spr = _files(tmp_path, 12_000.0)
    f = fitted.load(act, spr)
    assert f.g_act == (G_ACT_NUM, G_ACT_DEN) and f.stiffness_n_per_m == 12_000.0
    assert fitted.load_spring(spr, amplitude_mm=2.0) == 16_000.0  # the nearest tested amplitude
    assert "c fitted (12000 N/m)" in f.describe()
    with pytest.raises(ParameterError, match="not an air_spring model file"):
        fitted.load(spring=act)
    with pytest.raises(ParameterError, match="does not exist"):
        fitted.load(actuator=tmp_path / "none.yaml")
    bad = tmp_path / "unstable.yaml"
    bad.write_text(yaml.safe_dump({"model": "actuator", "num": [1.0], "den": [1.0, -2.0]}))
    with pytest.raises(ParameterError, match="not stable"):
        fitted.load(actuator=bad)
    assert not fitted.load().any


def test_the_paper_s_models_as_files_predict_what_the_paper_s_do(tmp_path: Path) -> None:
    sc = named("bump-skyhook-hil")
    base = model_prediction(sc)
    same = model_prediction(sc, fitted.load(*_files(tmp_path, 10_000.0)))
    assert same["body_acc_peak_mps2"] == pytest.approx(base["body_acc_peak_mps2"], rel=1e-12)
    stiffer = model_prediction(sc, fitted.load(*_files(tmp_path / "b", 14_000.0)))
    assert stiffer["body_acc_peak_mps2"] != pytest.approx(base["body_acc_peak_mps2"], rel=1e-3)
    assert "c fitted (14000 N/m)" in stiffer["models"]


def test_design_controller_uses_the_fitted_models(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    def sigma(*extra: str) -> dict[str, object]:
        assert design(["evaluate", "--controller", "skyhook", "--json", *extra]) == 0
        return json.loads(capsys.readouterr().out)

    paper = sigma()
    act, spr = _files(tmp_path, 10_000.0)
    same = sigma("--actuator-model", str(act), "--spring-model", str(spr))
    assert same["body_acc_std_mps2"] == pytest.approx(paper["body_acc_std_mps2"], rel=1e-9)
    assert "fitted" in str(same["models"]) and "paper" in str(paper["models"])
    slow, _ = _files(tmp_path / "s", 10_000.0, num=(6_097.0 / 4, 5.226e5 / 4))
    other = sigma("--actuator-model", str(slow))
    assert other["actuator_force_std_n"] < 0.5 * paper["actuator_force_std_n"]
    assert design(["evaluate", "--spring-model", str(act)]) == 2


def test_the_actuator_node_takes_a_fitted_g_act() -> None:
    sc = apply_overrides(
        named("bump-skyhook-sim"),
        [
            "actuator_valve.g_act_num=3048.5, 2.613e5",
            "actuator_valve.g_act_den=1, 209.1, 2.391e4, 5.272e5",
        ],
    )
    half = model_prediction(sc)
    assert (
        half["body_acc_peak_mps2"]
        != model_prediction(named("bump-skyhook-sim"))["body_acc_peak_mps2"]
    )
    with pytest.raises(ScenarioError, match="g_act_num"):
        apply_overrides(named("bump-skyhook-sim"), ["actuator_valve.g_act_num=1, x"])
    with pytest.raises(ScenarioError, match="stable"):
        apply_overrides(named("bump-skyhook-sim"), ["actuator_valve.g_act_den=1, -5, 1"])


def test_gap_closed() -> None:
    assert _gap_closed(1.0, 0.8, 1.0) == "+100 %"
    assert _gap_closed(1.0, 0.8, 0.9) == "+50 %"
    assert _gap_closed(1.0, 0.8, 1.4) == "-100 %"
    assert _gap_closed(1.0, 0.995, 1.2).startswith("-")
    assert _gap_closed(None, 0.8, 1.0) == "n/a"
