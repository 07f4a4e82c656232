"""Controller design: H2 norms, free vs structured optima, export into the controller node."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from airspring_graph import metrics
from hil_tools.design.model import (
    SCALE,
    SIGMA_U_MAX,
    SIGMA_Z_MAX,
    STRUCTURES,
    Schur,
    UnstableError,
    cost,
    design_model,
    evaluate,
    h2_norm,
)
from hil_tools.design.synthesis import (
    ALPHA_U_FLOOR,
    LIMIT_RTOL,
    DesignError,
    Limits,
    StaticProblem,
    _FreeProblem,
    export_static,
    free_h2,
    optimize_static,
)
from quarter_car_sim.models import SAMPLE_TIME_S
from suspension_controller.control import PAPER_PREVIEW_GAINS, PAPER_SKYHOOK_GAIN_NS_PER_M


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


def test_the_schur_lyapunov_solve_is_scipys_to_the_last_bit() -> None:
    from scipy import linalg

    m = design_model()
    rng = np.random.default_rng(3)
    for _ in range(20):
        acl = m.a + np.outer(m.bu[:, 0], rng.normal(0.0, 300.0, m.n))
        q = -m.bn @ m.bn.T
        assert np.array_equal(Schur(acl).lyap(q), linalg.solve_continuous_lyapunov(acl, q))
        assert Schur(acl).max_real == pytest.approx(np.max(np.linalg.eigvals(acl).real))


@pytest.mark.parametrize("structure", ["state", "skyhook", "preview"])
def test_the_searchs_exact_gradients_are_the_central_differences(structure: str) -> None:
    """The adjoint gradients of eq. (10) and of the limits' slack, against central differences
    (step 1e-5 of a scaled gain), at stable and unstable gain sets; passive has no u to
    differentiate (a zero row)."""
    m = design_model()
    rng = np.random.default_rng(7)
    seen = set()
    for alpha_f in (1.0, 30.0):
        prob = StaticProblem(structure, alpha_f, m, Limits())
        n = len(prob.names)
        for _ in range(6):
            x = rng.uniform(-0.3, 0.3, n)
            seen.add(isinstance(prob.sigmas(x), float))
            if not isinstance(prob.sigmas(x), float):  # the search's own closed loop is evaluate's
                mine = list(prob.sigmas(x).as_dict().values())  # type: ignore[union-attr]
                ref = list(evaluate(prob.gains(x), m, band=False).as_dict().values())
                assert np.array_equal(mine, ref, equal_nan=True)
            h = 1e-5
            steps = np.eye(n) * h
            g = np.array([prob.objective(x + e) - prob.objective(x - e) for e in steps]) / (2 * h)
            j = np.array([prob.slack(x + e) - prob.slack(x - e) for e in steps]).T / (2 * h)
            # central differences' round-off: the values' own (about 1e-10 relative) / h
            f, sl = prob.objective(x), prob.slack(x)
            np.testing.assert_allclose(prob.objective_grad(x), g, rtol=1e-5, atol=2e-5 * abs(f))
            np.testing.assert_allclose(
                prob.slack_jac(x), j, rtol=1e-5, atol=2e-5 * np.max(np.abs(sl))
            )
        assert prob.slack_jac(np.zeros(n))[1].tolist() == [0.0] * n
    assert seen == {True, False}  # both the stable and the unstable branch were checked


def test_design_model_passive_matches_the_graph_model() -> None:
    """The continuous design model and the 1 ms graph model (sim mode) agree on passive."""
    from airspring_graph.analysis import graph_matrices, stationary_std
    from airspring_graph.reference import GraphConfig

    s = evaluate({})
    g = stationary_std(graph_matrices(GraphConfig(road="stochastic", controller="passive")))
    assert s.body_acc_std_mps2 == pytest.approx(g["ddz_b"], rel=0.01)
    assert s.compression_std_m == pytest.approx(g["z"], rel=0.01)


@pytest.mark.parametrize("controller", ["passive", "skyhook"])
def test_graph_wheel_load_is_the_continuous_models_to_half_a_percent(controller: str) -> None:
    """F_W of one instant (state and road of t_k) and the road held at the mean of each step:
    the 1 ms graph's sigma_FW is the continuous model's within 0.5 % (with the road of t_{k-1}
    against the state of t_k it was 2.3 % low)."""
    from airspring_graph.analysis import graph_matrices, stationary_std
    from airspring_graph.reference import GraphConfig
    from suspension_controller.control import ControllerParams

    gains = {} if controller == "passive" else {"dz_b": PAPER_SKYHOOK_GAIN_NS_PER_M}
    cfg = GraphConfig(
        road="stochastic", controller="static", controller_params=ControllerParams(gains=gains)
    )
    g = stationary_std(graph_matrices(cfg))
    s = evaluate(gains)
    f_w0 = cfg.quarter_car.static_wheel_load_n
    assert g["f_w"] / f_w0 == pytest.approx(s.wheel_load_std_rel, rel=0.005)


@pytest.mark.parametrize("alpha_f", [0.5, 5.0, 43.65])
def test_no_structured_design_beats_the_free_one(alpha_f: float) -> None:
    m = design_model()
    free = free_h2(alpha_f, m)
    assert free.sigmas.compression_std_m <= SIGMA_Z_MAX * (1 + 1e-6)
    assert free.sigmas.actuator_command_std_n <= SIGMA_U_MAX * (1 + 1e-6)
    for structure in ("state", "skyhook"):
        s = optimize_static(structure, alpha_f, m)
        assert free.cost <= s.cost * 1.001, structure
    state = optimize_static("state", alpha_f, m)
    sky = optimize_static("skyhook", alpha_f, m)
    assert state.cost <= sky.cost * 1.001  # more freedom, not worse


def test_ideal_actuator_line_is_not_worse() -> None:
    for alpha_f in (0.5, 5.0):
        ideal = free_h2(alpha_f, design_model(ideal_actuator=True))
        real = free_h2(alpha_f, design_model())
        assert ideal.cost <= real.cost * 1.001


@pytest.mark.parametrize("preview", [False, True])
@pytest.mark.parametrize("alpha_f", [0.3, 3.0, 22.76, 43.65, 150.0])
def test_free_design_meets_the_kkt_conditions(alpha_f: float, preview: bool) -> None:
    """Each weight of eq. (11) is a multiplier of eq. (10): a limit that binds is met to the
    stated tolerance, a weight whose limit does not bind is at its floor; no point lies far
    inside both limits while a weight shapes it (today's code: alpha_F 43.65 gave sigma_z
    5 mm and sigma_u 75 N; 22.76 with preview broke the z limit)."""
    d = free_h2(alpha_f, design_model(), preview)
    s = d.sigmas
    assert s.compression_std_m <= SIGMA_Z_MAX * (1 + 1e-9)
    assert s.actuator_command_std_n <= SIGMA_U_MAX * (1 + 1e-9)
    if d.alpha_z > 0:
        assert s.compression_std_m >= SIGMA_Z_MAX * (1 - LIMIT_RTOL)
    if d.alpha_u > ALPHA_U_FLOOR * 1.0001:
        assert s.actuator_command_std_n >= SIGMA_U_MAX * (1 - LIMIT_RTOL)
    # the weights are the smallest that meet the limits: 10 % less on a binding limit's
    # weight breaks that limit
    prob = _FreeProblem(design_model(), alpha_f, preview, 1e-4, Limits())
    if d.alpha_u > ALPHA_U_FLOOR * 1.0001:
        _, s_lower = prob.synthesize(d.alpha_z, d.alpha_u * 0.9)
        assert s_lower.actuator_command_std_n > SIGMA_U_MAX or (
            s_lower.compression_std_m > SIGMA_Z_MAX
        )
    if d.alpha_z > 0:
        _, s_lower = prob.synthesize(d.alpha_z * 0.9, d.alpha_u)
        assert s_lower.compression_std_m > SIGMA_Z_MAX


def test_free_line_dominates_the_state_line_at_five_alphas() -> None:
    """Static feedback of the states is a special case of the free controller on the same
    measurements: at every alpha_F the free design's eq. (10) cost is not higher (today's
    code: 8.94 against 8.64 at alpha_F 43.65)."""
    m = design_model()
    for alpha_f in (0.3, 2.0, 10.0, 43.65, 150.0):
        free = free_h2(alpha_f, m)
        state = optimize_static("state", alpha_f, m)
        assert free.cost <= state.cost * (1 + 1e-3), alpha_f


@pytest.mark.parametrize("alpha_f", [0.1, 1.0, 5.0, 22.76, 43.65, 150.0])
def test_preview_structure_beats_the_papers_gains(alpha_f: float) -> None:
    """Eq. (12) optimized is never worse than the paper's own HiL gains (which are a point of
    that structure within the limits); today's code returned all-zero gains."""
    d = optimize_static("preview", alpha_f)
    paper = cost(evaluate(PAPER_PREVIEW_GAINS), alpha_f)
    assert d.cost <= paper * (1 + 1e-9)
    assert d.cost <= d.certificate * (1 + 1e-9)
    assert any(abs(v) > 1.0 for v in d.gains.values())
    assert d.sigmas.compression_std_m <= SIGMA_Z_MAX * (1 + 1e-3)
    assert d.sigmas.actuator_command_std_n <= SIGMA_U_MAX * (1 + 1e-3)


def test_an_unstable_start_is_left_and_a_limit_met() -> None:
    """The optimizer starts from gains that destabilize the loop and still ends stable, within
    the limits, no worse than the best feasible start."""
    unstable = np.array([1.0, -1.0, 1.0, -1.0])
    with pytest.raises(UnstableError):
        evaluate({"z_b": 1e5, "dz_b": -1e4, "z_w": 1e5, "dz_w": -1e4})
    d = optimize_static("state", 10.0, starts=[unstable])
    assert d.cost <= d.certificate * (1 + 1e-9)
    assert Limits().violation(d.sigmas) <= 1e-3


def test_limits_that_cannot_be_met_are_a_clear_error() -> None:
    with pytest.raises(DesignError, match="limits"):
        optimize_static("skyhook", 1.0, limits=Limits(sigma_z_m=1e-4, sigma_u_n=1e-3))


@pytest.mark.graph
def test_exported_gains_run_in_the_controller_node(tmp_path: Path) -> None:
    """The exported file drives the real controller node; the recorded sigma agrees with the
    evaluated one (the graph's discrete model) within the statistics of the run length."""
    from airspring_graph.analysis import graph_matrices, stationary_std
    from airspring_graph.reference import GraphConfig
    from hil_tools.analysis.rundata import load_run
    from hil_tools.analysis.runs import metrics as run_metrics
    from hil_tools.run.orchestrator import Run
    from hil_tools.run.scenario import apply_overrides, named
    from suspension_controller.control import ControllerParams

    gains = optimize_static("skyhook", 2.0).gains
    f = tmp_path / "skyhook.yaml"
    export_static(gains, str(f))
    params = yaml.safe_load(f.read_text())["/**"]["ros__parameters"]
    assert params["controller"] == "static"
    sets = [f"controller.{k}={v}" for k, v in params.items()]
    # composed: the controller node's own code in one process, in a third of the wall time;
    # 12 s (7 s after the transient), since the check is against the run's own standard error
    sc = apply_overrides(
        named("stochastic-passive-sim"), [*sets, "seed=3", "compose=true", "duration_s=12"]
    )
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
    from hil_tools.bags.bagio import read_topics
    from hil_tools.design.model import DESIGN_MEAS
    from hil_tools.design.synthesis import export_state_space
    from hil_tools.run.orchestrator import Run
    from hil_tools.run.scenario import apply_overrides, named
    from suspension_controller.control import ControllerParams
    from suspension_controller.node import load_state_space

    # at small alpha_F the H2-optimal controller is itself unstable (the node refuses those)
    k = free_h2(10.0).controller
    f = tmp_path / "h2.yaml"
    export_state_space(k, list(DESIGN_MEAS[:4]), str(f))
    sc = apply_overrides(
        named("bump-passive-sim"),
        [
            "duration_s=1.5",
            "controller.controller=state_space",
            f"controller.state_space_file={f}",
            "controller.u_max=100000.0",
            "compose=true",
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
    prev = optimize_static("preview", 1.0)
    # the preview optimum with k_I = 0 is a start: never worse than a start it was given
    embedded = np.array([prev.gains[n] / SCALE[n] for n in STRUCTURES["preview"]] + [0.0])
    d = optimize_static("preview_integral", 1.0, starts=[embedded])
    assert "int_z" in d.gains
    assert d.cost <= prev.cost * 1.001  # one more freedom, not worse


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
    from hil_tools.design.command import main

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
    from hil_tools.design.command import main

    f = tmp_path / "sky.yaml"
    assert main(["optimize", "--structure", "skyhook", "--json", "--export", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["paper_k_dz_b"] == PAPER_SKYHOOK_GAIN_NS_PER_M
    params = yaml.safe_load(f.read_text())["/**"]["ros__parameters"]
    assert params == {"controller": "static", "k_dz_b": out["gains"]["dz_b"]}
    assert main(["evaluate", "--controller", "static", "--gain", "speed=1"]) == 2
    assert "unknown measurement 'speed'" in capsys.readouterr().err
