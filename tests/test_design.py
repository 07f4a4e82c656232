"""Controller design: H2 norms, free vs structured optima, export into the controller node."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from airspring_graph import metrics
from quarter_car_sim.models import SAMPLE_TIME_S
from suspension_controller.control import PAPER_PREVIEW_GAINS, PAPER_SKYHOOK_GAIN_NS_PER_M
from suspension_controller.design import (
    SIGMA_U_MAX,
    SIGMA_Z_MAX,
    cost,
    design_model,
    evaluate,
    export_static,
    free_h2,
    h2_norm,
    optimize_static,
)


def test_h2_norm_closed_forms() -> None:
    a = 3.0  # 1/(s+a): ||H||_2 = 1/sqrt(2a)
    assert h2_norm(np.array([[-a]]), np.array([[1.0]]), np.array([[1.0]])) == pytest.approx(
        1 / math.sqrt(2 * a), rel=1e-12
    )
    z, w = 0.3, 7.0  # 1/(s^2 + 2 z w s + w^2): ||H||_2^2 = 1/(4 z w^3)
    A = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    assert h2_norm(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])) == pytest.approx(
        math.sqrt(1 / (4 * z * w**3)), rel=1e-12
    )


def test_design_model_passive_matches_the_graph_model() -> None:
    """The continuous design model and the 1 ms graph model (sim mode) agree on passive."""
    from airspring_graph.analysis import graph_matrices, stationary_std
    from airspring_graph.reference import GraphConfig

    s = evaluate({})
    g = stationary_std(graph_matrices(GraphConfig(road="stochastic", controller="passive")))
    assert s.body_acc_std_mps2 == pytest.approx(g["ddz_b"], rel=0.01)
    assert s.compression_std_m == pytest.approx(g["z"], rel=0.01)


@pytest.mark.parametrize("alpha_f", [0.5, 5.0])
def test_no_structured_design_beats_the_free_one(alpha_f: float) -> None:
    m = design_model()
    _, free = free_h2(alpha_f, m)
    assert free.compression_std_m <= SIGMA_Z_MAX * 1.001
    assert free.actuator_command_std_n <= SIGMA_U_MAX * 1.001
    for structure in ("state", "skyhook"):
        _, s = optimize_static(structure, alpha_f, m)
        assert cost(free, alpha_f) <= cost(s, alpha_f) * 1.001, structure
    _, state = optimize_static("state", alpha_f, m)
    _, sky = optimize_static("skyhook", alpha_f, m)
    assert cost(state, alpha_f) <= cost(sky, alpha_f) * 1.001  # more freedom, not worse


def test_ideal_actuator_line_is_not_worse() -> None:
    for alpha_f in (0.5, 5.0):
        _, ideal = free_h2(alpha_f, design_model(ideal_actuator=True))
        _, real = free_h2(alpha_f, design_model())
        assert cost(ideal, alpha_f) <= cost(real, alpha_f) * 1.001


def test_optimized_skyhook_gain_is_near_the_papers() -> None:
    gains, s = optimize_static("skyhook", 0.0)
    k = gains["dz_b"]
    print(f"optimized skyhook gain {k:.0f} Ns/m (paper: {PAPER_SKYHOOK_GAIN_NS_PER_M:.0f} Ns/m)")
    assert -2500.0 < k < -1000.0
    assert s.body_acc_std_mps2 < evaluate({}).body_acc_std_mps2


@pytest.mark.graph
def test_exported_gains_run_in_the_controller_node(tmp_path: Path) -> None:
    """The exported file drives the real controller node; the recorded sigma agrees with the
    evaluated one (the graph's discrete model) within the statistics of the run length."""
    from airspring_graph.analysis import graph_matrices, stationary_std
    from airspring_graph.reference import GraphConfig
    from hil_tools.analysis import load_run
    from hil_tools.analysis import metrics as run_metrics
    from hil_tools.orchestrator import Run
    from hil_tools.scenario import apply_overrides, named
    from suspension_controller.control import ControllerParams

    gains, _ = optimize_static("skyhook", 2.0)
    f = tmp_path / "skyhook.yaml"
    export_static(gains, str(f))
    params = yaml.safe_load(f.read_text())["/**"]["ros__parameters"]
    assert params["controller"] == "static"
    sets = [f"controller.{k}={v}" for k, v in params.items()]
    sc = apply_overrides(named("stochastic-passive-sim"), [*sets, "seed=3"])
    res = Run(sc, tmp_path / "run", progress=False).execute()
    assert res.ok, res.reason
    run = load_run(tmp_path / "run")
    m = run_metrics(run)
    expected = stationary_std(
        graph_matrices(
            GraphConfig(
                road="stochastic",
                controller="static",
                mode="sim",
                controller_params=ControllerParams(gains=gains),
            )
        )
    )["ddz_b"]
    k0 = int(sc.transient_s / SAMPLE_TIME_S)
    acc = run.bag.topics["quarter_car/state"]["ddz_b"][
        np.argsort(run.bag.topics["quarter_car/state"]["tick"])
    ][k0:]
    batches = acc[: acc.size // 10 * 10].reshape(10, -1).std(axis=1)
    se = batches.std(ddof=1) / math.sqrt(10)
    assert abs(m[metrics.BODY_ACC_STD.name] - expected) < 4 * se + 1e-9


@pytest.mark.graph
def test_exported_h2_controller_runs_in_the_node_as_in_the_reference(tmp_path: Path) -> None:
    """The discretized free H2 controller, loaded from its YAML by the controller node, gives
    the offline reference's actuator commands to 1e-9 (the state-space path of the node)."""
    from airspring_graph.reference import GraphConfig, simulate
    from hil_tools.bagio import read_topics
    from hil_tools.orchestrator import Run
    from hil_tools.scenario import apply_overrides, named
    from suspension_controller.control import ControllerParams
    from suspension_controller.design import DESIGN_MEAS, export_state_space
    from suspension_controller.node import load_state_space

    k, _ = free_h2(1.0)
    f = tmp_path / "h2.yaml"
    export_state_space(k, list(DESIGN_MEAS[:4]), str(f))
    sc = apply_overrides(
        named("bump-passive-sim"),
        [
            "duration_s=1.5",
            "controller.controller=state_space",
            f"controller.state_space_file={f}",
            "controller.u_max=100000.0",
        ],
    )
    res = Run(sc, tmp_path / "run", progress=False).execute()
    assert res.ok, res.reason
    bag = read_topics(tmp_path / "run")
    ref = simulate(
        GraphConfig(
            road="bump",
            controller="state_space",
            mode="sim",
            controller_params=ControllerParams(state_space=load_state_space(str(f)), u_max=1e5),
        ),
        sc.n_ticks,
    )
    got = bag.topics["actuator/command"]
    u = got["u_act"][np.argsort(got["tick"])]
    assert np.max(np.abs(u)) > 1.0  # the controller acted
    np.testing.assert_allclose(u, ref["actuator/command"]["u_act"], rtol=0, atol=1e-9)


def test_weak_integral_action_in_the_design_model() -> None:
    """A small k_I barely changes sigma (as the paper says) and the structure can use it."""
    base = {k: v for k, v in PAPER_PREVIEW_GAINS.items() if v != 0.0}
    s0 = evaluate(base)
    s1 = evaluate({**base, "int_z": 500.0})
    assert s1.body_acc_std_mps2 == pytest.approx(s0.body_acc_std_mps2, rel=0.05)
    with pytest.raises(Exception, match="unstable"):
        evaluate({**base, "int_z": -5e4})  # the wrong sign destabilizes
    gains, s = optimize_static("preview_integral", 1.0)
    _, s_prev = optimize_static("preview", 1.0)
    assert "int_z" in gains
    assert cost(s, 1.0) <= cost(s_prev, 1.0) * 1.001  # one more freedom, not worse


def test_design_sigmas_carry_the_metric_names() -> None:
    """The design model's sigma are reported under the names of metrics.json (the design
    library cannot import the schema: suspension_controller must not depend on
    airspring_graph)."""
    fields = set(evaluate({}).as_dict())
    assert {m.name for m in metrics.SIGMAS} <= fields


def test_cli_evaluate_reports_the_design_and_the_graph_model(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``design_controller evaluate``: the design model's sigma as :func:`evaluate` gives them;
    with ``--graph`` the graph model's, under the metric names of metrics.json."""
    from hil_tools.design_cli import main

    assert main(["evaluate", "--controller", "skyhook", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = evaluate({"dz_b": PAPER_SKYHOOK_GAIN_NS_PER_M}).as_dict()
    assert {k: out[k] for k in expected} == expected
    assert out["controller"] == "skyhook"
    assert out["gains"] == {"dz_b": PAPER_SKYHOOK_GAIN_NS_PER_M}
    assert main(["evaluate", "--controller", "skyhook", "--graph", "sim", "--json"]) == 0
    graph = json.loads(capsys.readouterr().out)
    assert set(graph) == {m.name for m in metrics.SIGMAS} | {"controller", "gains"}
    assert graph[metrics.BODY_ACC_STD.name] == pytest.approx(
        expected[metrics.BODY_ACC_STD.name], rel=0.05
    )


def test_cli_optimize_exports_and_reports_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hil_tools.design_cli import main

    f = tmp_path / "sky.yaml"
    assert main(["optimize", "--structure", "skyhook", "--json", "--export", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["paper_k_dz_b"] == PAPER_SKYHOOK_GAIN_NS_PER_M
    params = yaml.safe_load(f.read_text())["/**"]["ros__parameters"]
    assert params == {"controller": "static", "k_dz_b": out["gains"]["dz_b"]}
    assert main(["evaluate", "--controller", "static", "--gain", "speed=1"]) == 2
    assert "unknown measurement 'speed'" in capsys.readouterr().err
