"""Controllers, the offline reference and the linear analysis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airspring_graph.analysis import (
    graph_matrices,
    model_band_std,
    response_to_noise,
    stationary_std,
)
from airspring_graph.reference import GraphConfig, simulate
from quarter_car_sim.models import SAMPLE_TIME_S, ParameterError
from suspension_controller.control import (
    MEASUREMENTS,
    PAPER_PREVIEW_GAINS,
    PAPER_SKYHOOK_GAIN_NS_PER_M,
    Controller,
    ControllerParams,
    StateSpaceController,
)


def m_vec(**vals: float) -> np.ndarray:
    return np.array([vals.get(n, 0.0) for n in MEASUREMENTS])


def test_skyhook_and_preview_laws() -> None:
    sky = Controller(ControllerParams.of_kind("skyhook"))
    assert sky.step(m_vec(dz_b=0.1)).u_act == pytest.approx(PAPER_SKYHOOK_GAIN_NS_PER_M * 0.1)
    prev = Controller(ControllerParams.of_kind("preview"))
    vals = {"dz_b": 0.1, "z": 0.01, "z_r": 0.01, "dz_r": 0.2, "ddz_r": 3.0}
    expected = sum(PAPER_PREVIEW_GAINS[k] * v for k, v in vals.items())
    assert prev.step(m_vec(**vals)).u_act == pytest.approx(expected)
    assert PAPER_PREVIEW_GAINS["ddz_r"] == -18.29


def test_saturation_with_anti_windup() -> None:
    c = Controller(
        ControllerParams(gains={"dz_b": PAPER_SKYHOOK_GAIN_NS_PER_M}, k_i=1000.0, u_max=100.0)
    )
    out = c.step(m_vec(dz_b=1.0, z=0.01))
    assert out.saturated and out.u_act == -100.0 and out.u_unsat < -100.0
    assert c.integral == 0.0  # frozen while saturated
    out = c.step(m_vec(z=0.01))
    assert not out.saturated and c.integral == pytest.approx(SAMPLE_TIME_S * 0.01)
    assert out.u_act == pytest.approx(1000.0 * SAMPLE_TIME_S * 0.01)


def test_state_space_controller_rejects_unstable_and_bad_shapes() -> None:
    with pytest.raises(ParameterError, match="unstable"):
        StateSpaceController(
            a=np.array([[1.5]]),
            b=np.array([[1.0]]),
            c=np.array([[1.0]]),
            d=np.array([[0.0]]),
            inputs=("dz_b",),
        )
    with pytest.raises(ParameterError, match="shapes"):
        StateSpaceController(
            a=np.eye(2) * 0.5,
            b=np.ones((2, 2)),
            c=np.ones((1, 2)),
            d=np.zeros((1, 1)),
            inputs=("dz_b",),
        )
    with pytest.raises(ParameterError, match="unknown measurement"):
        ControllerParams(gains={"speed": 1.0})


def test_state_space_static_equivalent() -> None:
    """A state-space controller with only D = k equals the static law."""
    ss = StateSpaceController(
        a=np.zeros((1, 1)),
        b=np.zeros((1, 1)),
        c=np.zeros((1, 1)),
        d=np.array([[PAPER_SKYHOOK_GAIN_NS_PER_M]]),
        inputs=("dz_b",),
    )
    a = Controller(ControllerParams(state_space=ss))
    b = Controller(ControllerParams.of_kind("skyhook"))
    for v in (0.1, -0.3, 0.05):
        assert a.step(m_vec(dz_b=v)).u_act == pytest.approx(b.step(m_vec(dz_b=v)).u_act)


@pytest.mark.parametrize("mode", ["sim", "hil"])
@pytest.mark.parametrize("controller", ["passive", "skyhook", "preview"])
def test_linear_tick_map_equals_reference_loop(mode: str, controller: str) -> None:
    """Two independent implementations of the graph's discrete system agree to 1e-9."""
    cfg = GraphConfig(road="bump", controller=controller, mode=mode)
    ref = simulate(cfg, 2000)
    lti = graph_matrices(cfg)
    road = np.column_stack([ref["road/preview"][k] for k in ("z_r", "dz_r", "ddz_r")])
    out = lti.simulate(road)
    np.testing.assert_allclose(
        out[:, lti.output_index("ddz_b")], ref["quarter_car/state"]["ddz_b"], rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(
        out[:, lti.output_index("f_w")], ref["quarter_car/state"]["f_w"], rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(
        out[:, lti.output_index("u_act")], ref["actuator/command"]["u_act"], rtol=0, atol=1e-9
    )
    dev = ref["rig/feedback"]["f_meas"] - ref["rig/feedback"]["f_static"]
    np.testing.assert_allclose(out[:, lti.output_index("f_meas_dev")], dev, rtol=0, atol=1e-9)


def test_lyapunov_sigma_matches_long_seeded_simulation() -> None:
    """The stationary sigma (discrete Lyapunov) against 120 s of the seeded stochastic road
    through the graph's tick map. The tick map is the reference's graph: after the plant's start
    from its static state (gone within 3 s) the two give the same samples to 1e-9, checked here
    on the first 8 s; the 120 s are then run through the tick map (1.7 s, the reference
    itself takes 8 s)."""
    cfg = GraphConfig(road="stochastic", controller="skyhook", mode="hil", seed=11)
    lti = graph_matrices(cfg)
    expected = stationary_std(lti)
    n = round(120.0 / SAMPLE_TIME_S)  # 120 s: 20 batches of 5.75 s after the fade-in
    road_core = cfg.loops()["road_preview"]
    road_out = [road_core.compute(k, {})["road/preview"] for k in range(n)]
    road = np.array([[r["z_r"], r["dz_r"], r["ddz_r"]] for r in road_out])
    out = lti.simulate(road)
    ref = simulate(cfg, 8_000)
    np.testing.assert_array_equal(road[:8_001, 0], ref["road/preview"]["z_r"])
    settled = slice(3_000, 8_001)
    for name, got in (
        ("ddz_b", ref["quarter_car/state"]["ddz_b"]),
        ("f_w", ref["quarter_car/state"]["f_w"]),
        ("z", ref["quarter_car/state"]["z"]),
        ("u_act", ref["actuator/command"]["u_act"]),
    ):
        want = out[: got.size, lti.output_index(name)]
        np.testing.assert_allclose(want[settled], got[settled], rtol=0, atol=1e-9, err_msg=name)
    # 5 s fade-in of the loop (the road itself starts stationary)
    start = round(5.0 / SAMPLE_TIME_S)
    for name in ("ddz_b", "f_w", "z", "u_act"):
        x = out[start:, lti.output_index(name)]
        nb = 20
        batches = x[: len(x) // nb * nb].reshape(nb, -1).std(axis=1)
        se = batches.std(ddof=1) / math.sqrt(nb)  # standard error from the data itself
        assert abs(x.std() - expected[name]) < 4 * se, (name, x.std(), expected[name], se)


def test_band_sigma_is_part_of_the_total() -> None:
    lti = graph_matrices(GraphConfig(road="stochastic", controller="passive", mode="sim"))
    total = stationary_std(lti)["ddz_b"]
    f_nyquist = 0.5 / SAMPLE_TIME_S
    # 5 000 points give the variance to 2e-5 here (as 40 000 do): the spectrum is smooth
    full = model_band_std(lti, "ddz_b", 1e-3, f_nyquist - 1.0, n=5_000)
    assert full == pytest.approx(total, rel=1e-3)  # Parseval: PSD integral = variance
    assert model_band_std(lti, "ddz_b", 0.1, 1.0) < total


def test_frf_of_passive_car_at_low_frequency_follows_the_road() -> None:
    """Below the body mode the body moves with the road: |ddz_B / n| = |ddz_R / n|."""
    lti = graph_matrices(GraphConfig(road="stochastic", controller="passive", mode="sim"))
    f = np.array([0.05])
    h = response_to_noise(lti, f)[0, lti.output_index("ddz_b")]
    from airspring_graph.analysis import form_filter_response

    assert abs(h) == pytest.approx(abs(form_filter_response(f)[0, 2]), rel=0.02)


def test_unstable_loop_is_reported() -> None:
    cfg = GraphConfig(
        controller="static",
        mode="sim",
        controller_params=ControllerParams(gains={"z": 2e6}, u_max=1e9),
    )
    with pytest.raises(ParameterError, match="unstable"):
        graph_matrices(cfg)
