"""Physical facts of the pure models, each computed independently of the code under test."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import linalg

from quarter_car_sim.models import ParameterError, zoh
from quarter_car_sim.models.actuator import (
    G_ACT_DEN,
    G_ACT_NUM,
    AirSpringGeometry,
    HydraulicActuator,
    tf2ss,
)
from quarter_car_sim.models.air_spring import (
    GAMMA_AIR,
    ThermodynamicAirSpring,
    ThermoParams,
    small_signal_stiffness,
)
from quarter_car_sim.models.quarter_car import (
    QuarterCar,
    QuarterCarParams,
    StrutMode,
    natural_frequencies_hz,
)
from quarter_car_sim.models.road import (
    FORM_FILTER_DEN,
    FORM_FILTER_GAIN_M,
    ISO8608_N0,
    BumpRoad,
    BumpSpec,
    CsvRoad,
    SweepRoad,
    SweepSpec,
    covariance_matched_discretization,
    iso8608_gd,
    iso8608_matrices,
    paper_road,
    white_noise_filter_road_matrices,
)
from test_rig_bridge.rig import (
    Biquad,
    DelayLine,
    RigInputs,
    RigParams,
    RigStatus,
    TestRig,
    butterworth_coefficients,
)


def test_undamped_natural_frequencies_match_two_mass_formula() -> None:
    p = QuarterCarParams(d_s=0.0, d_t=0.0)
    # omega^4 - omega^2 (c_s/m_b + (c_s + c_t)/m_w) + c_s c_t / (m_b m_w) = 0
    b = p.c_s / p.m_b + (p.c_s + p.c_t) / p.m_w
    c = p.c_s * p.c_t / (p.m_b * p.m_w)
    w2 = np.array([(b - math.sqrt(b * b - 4 * c)) / 2, (b + math.sqrt(b * b - 4 * c)) / 2])
    expected = np.sqrt(w2) / (2 * math.pi)
    np.testing.assert_allclose(natural_frequencies_hz(p), expected, rtol=1e-9)
    # the paper's "body natural frequency of 1 Hz" and "wheel ... approximately 10 Hz"
    body, wheel = natural_frequencies_hz(QuarterCarParams())
    assert 0.8 < body < 1.1 and 9.0 < wheel < 12.5


def test_zoh_discretization_matches_integrated_free_response() -> None:
    qc = QuarterCar(QuarterCarParams(), StrutMode.INTERNAL)
    x0 = np.array([0.01, 0.0, -0.005, 0.0])
    x = x0
    for _ in range(100):
        x = qc.step(x, np.zeros(3))
    np.testing.assert_allclose(x, linalg.expm(qc.a * 0.1) @ x0, rtol=1e-9, atol=1e-15)


def test_static_loads() -> None:
    p = QuarterCarParams()
    assert p.static_wheel_load_n == pytest.approx(330 * 9.80665)
    # the rig's F(z=0) of Table 1 (2 850 N) carries the body: m_B g
    assert p.static_body_load_n == pytest.approx(2850, rel=0.01)


def test_g_act_dc_gain_and_poles() -> None:
    act = HydraulicActuator()
    dc_cont = G_ACT_NUM[-1] / G_ACT_DEN[-1]
    # discrete DC gain C (I - A)^-1 B equals the continuous one (ZOH preserves it)
    dc_disc = float((act.cd @ np.linalg.solve(np.eye(3) - act.ad, act.bd))[0, 0])
    assert dc_disc == pytest.approx(dc_cont, rel=1e-9)
    assert dc_cont == pytest.approx(0.99127, rel=1e-4)
    poles_c = np.roots(G_ACT_DEN)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(act.ad)),
        np.sort_complex(np.exp(poles_c * 1e-3)),
        rtol=1e-9,
    )
    # the paper's "edge frequency of 5 Hz" and more: all poles in the left half plane,
    # the slowest near 5 Hz... check the -3 dB bandwidth is between 5 and 40 Hz
    w = np.logspace(0, 3, 4000)
    h = np.abs(np.polyval(G_ACT_NUM, 1j * w) / np.polyval(G_ACT_DEN, 1j * w)) / dc_cont
    f3 = w[np.argmax(h < 1 / math.sqrt(2))] / (2 * math.pi)
    assert 5.0 < f3 < 40.0


def test_table1_geometry() -> None:
    g = AirSpringGeometry()
    assert g.area(g.r_p1_0, g.r_o1) == pytest.approx(11_740e-6, rel=0.01)
    assert g.area(g.r_p2_0, g.r_l2) == pytest.approx(9_545e-6, rel=0.01)
    assert g.a_l0 == pytest.approx(2_195e-6, rel=0.005)
    assert g.static_force_n == pytest.approx(2_850, rel=0.005)
    # radii move in opposite directions over the stroke
    r1, r2 = g.radii(g.y_max)
    assert r1 == pytest.approx(0.0555) and r2 == pytest.approx(0.0445)


def test_actuator_saturates_at_its_stroke() -> None:
    act = HydraulicActuator()
    x = act.initial_state()
    for _ in range(3000):
        x = act.step(x, 5_000.0)
    out = act.output(x)
    assert out.saturated
    assert out.y_act == pytest.approx(act.geometry.y_max)
    assert out.delta_f_act == pytest.approx(act.geometry.force_gain_n_per_m * act.geometry.y_max)


def test_thermodynamic_spring_small_signal_stiffness_is_eq4() -> None:
    params = ThermoParams(tau_th_s=math.inf)
    spring = ThermodynamicAirSpring(params)
    g = params.geometry
    c_eq4 = GAMMA_AIR * g.p0_abs * params.displacement_area_m2 * g.a_l0 / g.v0
    assert c_eq4 == pytest.approx(10_000.0, rel=1e-12)
    assert small_signal_stiffness(spring) == pytest.approx(c_eq4, rel=2e-3)
    # static force: eq. (1) at z = 0
    assert ThermodynamicAirSpring(params).force(0.0, g.a_l0) == pytest.approx(
        (g.p0_abs - g.p_amb) * g.a_l0, rel=1e-12
    )


def test_thermodynamic_spring_slow_compression_is_isothermal() -> None:
    """A compression much slower than the thermal time constant gives c / gamma."""
    params = ThermoParams(tau_th_s=0.05)
    spring = ThermodynamicAirSpring(params)
    a_l = params.geometry.a_l0
    f0 = spring.force(0.0, a_l)
    n = 20_000  # 20 s ramp to 2 mm
    for k in range(1, n + 1):
        f = spring.force(0.002 * k / n, a_l)
    stiffness = (f - f0) / 0.002
    assert stiffness == pytest.approx(10_000.0 / GAMMA_AIR, rel=0.02)


def test_bellows_friction_makes_stiffness_amplitude_dependent() -> None:
    params = ThermoParams(tau_th_s=math.inf, k_fric_n_per_m=5000.0, f_fric_n=20.0)

    def dynamic_stiffness(amp: float) -> float:
        spring = ThermodynamicAirSpring(params)
        t = np.arange(4000) * 1e-3
        z = amp * np.sin(2 * math.pi * 1.0 * t)
        f = np.array([spring.force(float(v), params.geometry.a_l0) for v in z])
        zz, ff = z[2000:], f[2000:] - f[2000:].mean()
        return float(np.dot(zz, ff) / np.dot(zz, zz))

    small, large = dynamic_stiffness(0.5e-3), dynamic_stiffness(20e-3)
    assert small == pytest.approx(15_000.0, rel=0.03)  # c + k_fric below the slip amplitude
    assert 10_000.0 < large < 11_500.0


def test_form_filter_discretization_preserves_stationary_covariance() -> None:
    a, b, _ = white_noise_filter_road_matrices(FORM_FILTER_GAIN_M, FORM_FILTER_DEN)
    p_cont = linalg.solve_continuous_lyapunov(a, -b @ b.T)
    ad, l_fac = covariance_matched_discretization(a, b, 1e-3)
    p_disc = linalg.solve_discrete_lyapunov(ad, l_fac @ l_fac.T)
    scale = np.diag(1 / np.sqrt(np.diag(p_cont)))  # compare as correlation-scaled matrices
    np.testing.assert_allclose(scale @ p_disc @ scale, scale @ p_cont @ scale, atol=1e-7)


def test_paper_road_sampled_std_equals_h2() -> None:
    road = paper_road(np.random.default_rng(3))
    expected = road.stationary_std()
    x = road.sample_block(400_000)
    # batch means: 20 batches of 20 s; tolerance 4 standard errors of the batch estimates
    batches = x.reshape(20, -1, 3).std(axis=1)
    se = batches.std(axis=0, ddof=1) / math.sqrt(20)
    np.testing.assert_array_less(np.abs(x.std(axis=0) - expected), 4 * se + 1e-12)
    # and the H2 norm itself against the closed-form variance of 1/(a3 s^3 + a2 s^2 + a1 s + 1)
    a3, a2, a1, _ = FORM_FILTER_DEN
    var_q = a2 / (2 * (a1 * a2 - a3))  # Routh-Hurwitz integral I_3 for unit white noise
    assert expected[0] == pytest.approx(FORM_FILTER_GAIN_M * math.sqrt(var_q), rel=1e-7)


def test_iso8608_psd_level() -> None:
    a, b, c = iso8608_matrices("B", 20.0)
    f = 2.0  # Hz, well inside the band (cut-off 0.2 Hz, low pass 25 Hz)
    h = c[0] @ np.linalg.solve(2j * math.pi * f * np.eye(3) - a, b)
    one_sided = 2 * abs(h[0]) ** 2
    expected = iso8608_gd("B") * ISO8608_N0**2 * 20.0 / f**2
    assert one_sided == pytest.approx(expected, rel=0.02)
    assert iso8608_gd("H") == pytest.approx(16e-6 * 4**7)
    with pytest.raises(ParameterError, match="ISO 8608 road class"):
        iso8608_gd("Z")


def test_bump_profile_and_derivatives() -> None:
    spec = BumpSpec()
    road = BumpRoad(spec)
    x = road.sample_block(1500)
    t = np.arange(1500) * 1e-3
    assert spec.duration_s == pytest.approx(0.36)
    assert x[:, 0].max() == pytest.approx(0.05, rel=1e-4)
    assert np.all(x[t < spec.start_s] == 0) and np.all(x[t > spec.start_s + 0.36 + 1e-9] == 0)
    inside = (t > spec.start_s + 0.01) & (t < spec.start_s + 0.35)
    dz_fd = np.gradient(x[:, 0], 1e-3)
    ddz_fd = np.gradient(x[:, 1], 1e-3)
    np.testing.assert_allclose(dz_fd[inside], x[inside, 1], atol=2e-4)
    np.testing.assert_allclose(ddz_fd[inside], x[inside, 2], atol=2e-3)


def test_sweep_derivatives() -> None:
    x = SweepRoad(SweepSpec(duration_s=5.0, f_end_hz=5.0)).sample_block(4000)
    np.testing.assert_allclose(np.gradient(x[:, 0], 1e-3)[10:-10], x[10:-10, 1], atol=2e-4)
    np.testing.assert_allclose(np.gradient(x[:, 1], 1e-3)[10:-10], x[10:-10, 2], atol=0.02)


def test_csv_road(tmp_path: Path) -> None:
    p = tmp_path / "road.csv"
    t = np.arange(0, 1.0001, 0.002)
    p.write_text("t,z_r\n" + "\n".join(f"{a:.6f},{0.01 * a:.8f}" for a in t))
    road = CsvRoad(p)
    x = road.sample_block(1200)
    assert x[500, 0] == pytest.approx(0.005, rel=1e-6)
    assert x[500, 1] == pytest.approx(0.01, rel=1e-6)
    assert np.all(x[1001:] == 0)


@pytest.mark.parametrize(
    "body, match",
    [
        ("t,z_r\n0,0\n0.001,0\n0.005,0\n0.006,0\n", "gap"),
        ("t,z_r\n0,0\n0.001,nan\n", "NaN"),
        ("t,z\n0,0\n0.001,0\n", "header"),
        ("t,z_r\n0,0\n0.001,0,3\n", "expected 2 values"),
        ("t,z_r\n0.5,0\n0.501,0\n", "start at 0"),
    ],
)
def test_csv_road_rejects_bad_files(tmp_path: Path, body: str, match: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with pytest.raises(ParameterError, match=match):
        CsvRoad(p)


def test_bad_parameters_raise() -> None:
    with pytest.raises(ParameterError, match="m_b"):
        QuarterCarParams(m_b=-1.0)
    with pytest.raises(ParameterError, match="p0_abs"):
        AirSpringGeometry(p0_abs=0.5e5)
    with pytest.raises(ParameterError, match="Nyquist"):
        RigParams(filter_cutoff_hz=600.0)


def test_butterworth_minus_3db_at_170_hz() -> None:
    b, a = butterworth_coefficients(170.0, 1e-3)
    filt = Biquad(np.asarray(b), np.asarray(a))
    t = np.arange(4000) * 1e-3
    x = np.sin(2 * math.pi * 170.0 * t)
    y = np.array([filt(float(v)) for v in x])[2000:]
    # amplitude by least squares on sin/cos at 170 Hz (independent of scipy's freqz)
    basis = np.column_stack(
        [np.sin(2 * math.pi * 170 * t[2000:]), np.cos(2 * math.pi * 170 * t[2000:])]
    )
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    assert float(np.hypot(*coef)) == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    # DC passes unchanged, and the filter starts in steady state
    f2 = Biquad(np.asarray(b), np.asarray(a), initial_value=2850.0)
    assert f2(2850.0) == pytest.approx(2850.0, rel=1e-12)


def test_butterworth_design_is_scipys_to_the_last_bit() -> None:
    """The rig's filter is designed without scipy.signal (a node's start-up); it must be
    scipy.signal.butter's design exactly, over the cut-offs a rig can have."""
    from scipy import signal

    rng = np.random.default_rng(20261218)
    for dt in (1e-3, 5e-4, 2e-3):
        nyq = 0.5 / dt
        cutoffs = [*rng.uniform(1e-3, 0.999 * nyq, 400), 1.0, 30.0, 170.0, 0.998 * nyq]
        for fc in cutoffs:
            b, a = butterworth_coefficients(float(fc), dt)
            rb, ra = signal.butter(2, float(fc), btype="low", fs=1.0 / dt)
            assert b.tobytes() == rb.tobytes() and a.tobytes() == ra.tobytes(), (fc, dt)
    for bad in (0.0, -1.0, 500.0, 600.0):
        with pytest.raises(ValueError, match="cut-off"):
            butterworth_coefficients(bad, 1e-3)


def test_actuator_realization_is_scipys_to_the_last_bit() -> None:
    """G_Act's state space without scipy.signal: tf2ss is scipy.signal's tf2ss exactly, and
    the ZOH is its cont2discrete(method="zoh") to the round-off of the matrix exponential
    (numpy's, not scipy.linalg's: see test_expm_and_lyapunov_are_scipys)."""
    from scipy import signal

    cases = [(G_ACT_NUM, G_ACT_DEN), ((3.0,), (2.0, 5.0)), ((1.0, 2.0, 3.0), (4.0, 1.0, 2.0, 9.0))]
    for num, den in cases:
        a, b, c = tf2ss(num, den)
        ra, rb, rc, _rd = signal.tf2ss(num, den)
        assert a.tobytes() == ra.tobytes() and b.tobytes() == rb.tobytes()
        assert c.tobytes() == rc.tobytes()
        ad, bd = zoh(a, b, 1e-3)
        rad, rbd, *_ = signal.cont2discrete((ra, rb, rc, _rd), 1e-3, method="zoh")
        np.testing.assert_allclose(ad, rad, rtol=1e-13, atol=1e-15 * np.abs(rad).max())
        np.testing.assert_allclose(bd, rbd, rtol=1e-13, atol=1e-15 * np.abs(rbd).max())
    act = HydraulicActuator()
    assert act.ad.tobytes() == zoh(*tf2ss(G_ACT_NUM, G_ACT_DEN)[:2], 1e-3)[0].tobytes()
    with pytest.raises(ParameterError, match="strictly proper"):
        tf2ss((1.0, 2.0), (1.0, 3.0))


def test_expm_and_lyapunov_are_scipys() -> None:
    """The nodes' matrix exponential and Lyapunov solve (numpy only, so that no node imports
    scipy.linalg at start-up) agree with scipy.linalg's: on the models' own matrices to a few
    units of round-off, and on random matrices whose norms take every Pade degree (3 to 13)
    and several squarings, to the conditioning of the exponential."""
    from quarter_car_sim.models import matrix

    def augmented(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        n = a.shape[0]
        b = b.reshape(n, -1)
        big = np.zeros((n + b.shape[1], n + b.shape[1]))
        big[:n, :n], big[:n, n:] = a, b
        return big * 1e-3

    qc = QuarterCar(QuarterCarParams(), StrutMode.INTERNAL)
    ff_a, ff_b, _ = white_noise_filter_road_matrices(FORM_FILTER_GAIN_M, FORM_FILTER_DEN)
    van_loan = np.block([[-ff_a, ff_b @ ff_b.T], [np.zeros((3, 3)), ff_a.T]]) * 1e-3
    models = [augmented(qc.a, qc.b), augmented(*tf2ss(G_ACT_NUM, G_ACT_DEN)[:2]), van_loan]
    for big in models:
        ref = linalg.expm(big)
        assert np.abs(matrix.expm(big) - ref).max() <= 4e-16 * np.abs(ref).max()
    rng = np.random.default_rng(7)
    for n in (2, 3, 4, 6):
        for norm in (1e-3, 0.1, 0.5, 1.5, 3.0, 10.0, 100.0):
            a = rng.standard_normal((n, n))
            a *= norm / np.abs(a).sum(axis=0).max()
            ref = linalg.expm(a)
            # a few units of round-off where no squaring is needed; beyond, the two algorithms'
            # round-off grows with the norm (and the exponential's conditioning, >= ||A||)
            tol = 2e-15 if norm <= 3.0 else 5e-14 * norm
            assert np.abs(matrix.expm(a) - ref).max() <= tol * np.abs(ref).max(), (n, norm)
    assert matrix.expm(np.zeros((3, 3))).tobytes() == np.eye(3).tobytes()
    with pytest.raises(ValueError, match="square"):
        matrix.expm(np.ones((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        matrix.expm(np.array([[0.0, np.nan], [0.0, 0.0]]))
    for a, b in ((ff_a, ff_b), (qc.a, qc.b.reshape(4, -1)[:, :1])):
        q = -b @ b.T
        ref = linalg.solve_continuous_lyapunov(a, q)
        x = matrix.solve_continuous_lyapunov(a, q)
        assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()
        np.testing.assert_allclose(a @ x + x @ a.T, q, atol=1e-12 * np.abs(q).max())


def test_delay_line_and_rig_delay_of_10_ms() -> None:
    d = DelayLine(10)
    out = [d(1.0 if k == 5 else 0.0) for k in range(30)]
    assert out.index(1.0) == 15
    rig = TestRig(RigParams(filter_cutoff_hz=499.0))
    z = []
    for k in range(40):
        o = rig.step(RigInputs(0.01 if k >= 3 else 0.0, 0, 0.0, 0.0, False, False))
        z.append(o.z_meas)
    assert z.index(0.01) == 13


def test_rig_safe_state_hold_then_ramp() -> None:
    rig = TestRig(RigParams(hold_ticks=50, ramp_speed_mps=0.02, delay_ticks=0))
    for _ in range(20):
        rig.step(RigInputs(0.01, 0, 0.0, 0.0, False, False))
    out = rig.step(RigInputs(0.01, 0, 0.0, 0.0, False, True))  # emergency stop
    assert out.status is RigStatus.SAFE_HOLD and out.z_meas == pytest.approx(0.01)
    statuses, zs = [], []
    for _ in range(1000):
        o = rig.step(RigInputs(0.03, 0, 0.0, 0.0, False, False))  # set-point now ignored
        statuses.append(o.status)
        zs.append(o.z_meas)
    assert statuses[45] is RigStatus.SAFE_HOLD and zs[45] == pytest.approx(0.01)
    assert RigStatus.SAFE_RAMP in statuses
    assert statuses[-1] is RigStatus.STOPPED and zs[-1] == 0.0
    # the ramp speed: 0.01 m at 0.02 m/s takes 0.5 s = 500 samples
    n_ramp = statuses.count(RigStatus.SAFE_RAMP)
    assert 490 <= n_ramp <= 510


def test_rig_travel_limit_trips_and_clips() -> None:
    rig = TestRig(RigParams(delay_ticks=0))
    out = rig.step(RigInputs(0.09, 0, 0.0, 0.0, False, False))
    assert out.fault.name == "TRAVEL_LIMIT" and out.status is RigStatus.SAFE_HOLD
    assert abs(out.z_meas) <= 0.070


def test_histogram_percentiles_against_numpy() -> None:
    from hil_runtime.ticks import Histogram

    rng = np.random.default_rng(3)
    x = rng.exponential(200e-6, size=50_000)
    x[:10] = [0.2, 0.0, 1e-7, 0.049, 0.051, 3e-3, 4e-3, 5e-3, 6e-3, 0.1]  # overflow and edges
    h = Histogram(bin_s=5e-6, limit_s=0.05)
    for v in x:
        h.add(float(v))
    assert h.n == x.size and h.max == x.max() and h.min == x.min()
    for q in (50, 90, 99, 99.9):
        # a bin's upper edge: never below the true percentile, at most one bin above
        exact = float(np.percentile(x, q, method="inverted_cdf"))
        assert exact <= h.percentile(q) <= exact + 5e-6, q
    assert h.percentile(100) == x.max()
    assert Histogram().percentile(50) == 0.0
    for edge in (0.0, 200e-6, 1e-3, 0.05):
        assert h.count_at_least(edge) == int((x >= edge).sum()), edge
    with pytest.raises(ValueError, match="limit"):
        h.count_at_least(0.051)
