"""Component tests and identification without ROS: the test programs, and the fits checked on
the virtual rig, where the truth is known (eq. (8)'s G_Act; the thermodynamic air spring's
parameters), with the force sensor's noise on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil_tools.analysis import identify as ident
from quarter_car_sim.excitation import (
    Chirp,
    Envelope,
    Excitation,
    Hold,
    SineGrid,
    check_program,
    mls,
    parse_list,
)
from quarter_car_sim.models import SAMPLE_TIME_S as DT
from quarter_car_sim.models import ParameterError
from quarter_car_sim.models.actuator import G_ACT_DEN, G_ACT_NUM, AirSpringGeometry
from quarter_car_sim.models.air_spring import ThermoParams
from test_rig_bridge.params import VIRTUAL_RIG_THERMO
from test_rig_bridge.rig import RigInputs, RigParams, TestRig, butterworth_coefficients

FILT = butterworth_coefficients(170.0, DT)
PAPER_DC = G_ACT_NUM[-1] / G_ACT_DEN[-1]
PAPER_F3DB = ident.f_3db(np.asarray(G_ACT_NUM), np.asarray(G_ACT_DEN))


# ------------------------------------------------------------------------- test programs
@pytest.mark.parametrize("n_bits", [5, 7, 10, 11])
def test_prbs_is_a_maximum_length_sequence(n_bits: int) -> None:
    s = mls(n_bits, seed=3)
    assert s.size == 2**n_bits - 1 and set(s) == {-1.0, 1.0}
    assert s.sum() == 1.0  # one more +1 than -1
    # two-valued autocorrelation: N at lag 0, -1 at every other lag
    corr = [float(np.dot(s, np.roll(s, k))) for k in range(1, s.size)]
    assert set(corr) == {-1.0}


def test_excitation_is_zero_before_its_start_and_periodic_after() -> None:
    ex = Excitation("prbs", 400.0, start_s=1.0, clock_ticks=5, n_bits=7)
    assert all(ex.value(k) == 0.0 for k in range(1000))
    vals = [ex.value(1000 + k) for k in range(2 * ex.period)]
    assert set(vals) == {-400.0, 400.0}
    assert vals[: ex.period] == vals[ex.period :]
    assert all(vals[i] == vals[i - i % 5] for i in range(len(vals)))  # held 5 samples a bit
    ms = Excitation("multisine", 300.0, start_s=0.0, f0_hz=1.0, f1_hz=50.0, period_s=1.0)
    x = np.asarray([ms.value(k) for k in range(1000)])
    assert np.max(np.abs(x)) == pytest.approx(300.0)
    spec = np.abs(np.fft.rfft(x))
    excited = spec[1:51] > 0.1 * spec.max()
    assert excited.all() and np.all(spec[52:] < 1e-6 * spec.max())  # 1 .. 50 Hz, nothing else


def test_sine_grid_dwells_are_continuous_and_their_rate_is_the_derivative() -> None:
    g = SineGrid((0.002, 0.01), (1.0, 5.0), settle_cycles=2, measure_cycles=3, offset_m=0.001)
    assert [(d.amplitude_m, d.frequency_hz) for d in g.dwells] == [
        (0.002, 1.0),
        (0.002, 5.0),
        (0.01, 1.0),
        (0.01, 5.0),
    ]
    d = g.dwells[2]
    assert d.measure_start - d.start == 3 * 1000 and d.measure_end - d.measure_start == 3 * 1000
    k = np.arange(g.n_ticks)
    z, dz = g.values(k)
    assert z[0] == z[-1] == pytest.approx(0.001)  # starts and ends at the offset
    assert np.max(np.abs(np.diff(z))) < 0.01 * 2 * math.pi * 5 * DT * 1.01  # no step
    np.testing.assert_allclose(np.gradient(z, DT)[1:-1], dz[1:-1], atol=2e-3)
    # at full amplitude while measured
    zm = z[d.measure_start : d.measure_end] - 0.001
    assert np.max(zm) == pytest.approx(0.01, rel=1e-4) and np.min(zm) == pytest.approx(
        -0.01, rel=1e-4
    )
    assert g.value(d.measure_start + 250) == (
        float(z[d.measure_start + 250]),
        float(dz[d.measure_start + 250]),
    )


def test_a_program_beyond_the_rigs_envelope_is_refused_before_it_runs() -> None:
    env = Envelope(travel_m=0.07, velocity_mps=1.5, force_n=6000.0, stiffness_n_per_m=15000.0)
    check_program(SineGrid((0.001, 0.01), (0.5, 20.0)), env)
    with pytest.raises(ParameterError, match=r"dwell 20 mm at 20 Hz: peak velocity 2.51 m/s"):
        check_program(SineGrid((0.001, 0.02), (0.5, 20.0)), env)
    with pytest.raises(ParameterError, match="beyond the rig's travel limit 70 mm"):
        check_program(SineGrid((0.08,), (0.1,)), env)
    with pytest.raises(ParameterError, match="force limit"):
        check_program(Hold(0.05), Envelope(0.07, 1.5, 600.0, 15000.0))
    with pytest.raises(ParameterError, match="chirp of 5 mm to 60 Hz: peak velocity"):
        check_program(Chirp(0.005, 1.0, 60.0, 10.0), env)
    with pytest.raises(ParameterError, match="comma-separated list"):
        parse_list("1, two", "test_amplitudes_mm")
    with pytest.raises(ParameterError, match="numbers > 0"):
        parse_list("1, -2", "test_amplitudes_mm")


# ------------------------------------------------------------------------------- the rig
def _rig(noise: float, thermo: ThermoParams | None = None) -> TestRig:
    spring = "thermo" if thermo is not None else "linear"
    return TestRig(RigParams(spring=spring, noise_std_n=noise, noise_seed=7), thermo)


def _actuator_test(noise: float) -> tuple[np.ndarray, np.ndarray, int]:
    """The actuator test as the graph runs it, without ROS: u_Act (PRBS) -> actuator (eq. 8,
    a sample of hop) -> the rig's thermodynamic spring at z = 0 (a sample of hop) -> force."""
    from quarter_car_sim.cores import ActuatorCore

    ex = Excitation("prbs", 500.0, start_s=1.0, clock_ticks=5, n_bits=10)
    act = ActuatorCore(AirSpringGeometry())
    rig = _rig(noise, VIRTUAL_RIG_THERMO)
    n = 1000 + 3 * ex.period
    u = np.asarray([ex.value(k) for k in range(n)])
    force = np.empty(n)
    state = act.model.output(act.x)
    for k in range(n):
        o = rig.step(RigInputs(0.0, 0, state.delta_f_act, state.a_l, False, False))
        force[k] = o.f_meas
        state = act.step(u[k - 1] if k else 0.0)
    return u, force, 1000


def test_actuator_fit_recovers_eq8_through_the_rig_with_sensor_noise() -> None:
    u, force, start = _actuator_test(noise=5.0)
    fit = ident.fit_actuator(u, force, DT, FILT, start)
    assert fit.dc_gain == pytest.approx(PAPER_DC, rel=0.02)
    assert fit.f_3db_hz == pytest.approx(PAPER_F3DB, rel=0.02)
    # one zero, three poles; the residual is the sensor's noise through the force filter
    assert len(fit.num) == 2 and len(fit.den) == 4
    assert fit.fit_percent_holdout > 90.0
    assert 1.0 < fit.noise_std_n < 5.0
    for key in ("dc_gain", "f_3db_hz"):
        lo, hi = fit.ci95[key]
        assert lo < getattr(fit, key) < hi and hi - lo < 0.02 * getattr(fit, key)


def test_actuator_fit_of_another_structure_and_bad_input() -> None:
    u, force, start = _actuator_test(noise=0.0)
    two = ident.fit_actuator(u, force, DT, FILT, start, n_zeros=0, n_poles=2)
    three = ident.fit_actuator(u, force, DT, FILT, start)
    assert len(two.den) == 3 and two.fit_percent_holdout < three.fit_percent_holdout
    with pytest.raises(ident.IdentificationError, match="constant"):
        ident.fit_actuator(np.zeros_like(u), force, DT, FILT, start)
    with pytest.raises(ident.IdentificationError, match="strictly proper"):
        ident.fit_actuator(u, force, DT, FILT, start, n_zeros=3, n_poles=3)
    with pytest.raises(ident.IdentificationError, match="2 s of it"):
        ident.fit_actuator(u[:2500], force[:2500], DT, FILT, start)
    bad = force.copy()
    bad[3000] = np.nan
    with pytest.raises(ident.IdentificationError, match="non-finite"):
        ident.fit_actuator(u, bad, DT, FILT, start)


def _dwells(noise: float, grid: SineGrid) -> list[ident.DwellStiffness]:
    rig = _rig(noise, VIRTUAL_RIG_THERMO)
    a_l = VIRTUAL_RIG_THERMO.geometry.a_l0
    n = grid.n_ticks + 20
    zm, fm = np.empty(n), np.empty(n)
    for k in range(n):
        o = rig.step(RigInputs(grid.value(k)[0], 0, 0.0, a_l, False, False))
        zm[k], fm[k] = o.z_meas, o.f_meas
    return ident.dwell_stiffness(zm, fm, grid.dwells, DT, FILT, rig.params.delay_ticks)


GRID = SineGrid((0.001, 0.003, 0.01), (0.5, 2.0, 10.0), settle_cycles=2, measure_cycles=3)
#: the cycles of the named spring-sine-grid-hil
GRID_DEFAULT = SineGrid((0.001, 0.003, 0.01), (0.5, 2.0, 10.0), settle_cycles=3, measure_cycles=5)


def test_dwell_stiffness_of_the_noise_free_rig_is_the_analytic_model() -> None:
    """K* measured on the time-domain thermodynamic spring (RK4, Maxwell-slip friction) equals
    the linearized gas with heat exchange plus the friction element's describing function."""
    th = VIRTUAL_RIG_THERMO
    for d in _dwells(0.0, GRID):
        m = ident.thermo_kstar(
            np.asarray([d.frequency_hz]),
            np.asarray([d.amplitude_meas_m]),
            th.stiffness_n_per_m,
            th.tau_th_s,
            th.k_fric_n_per_m,
            th.f_fric_n,
        )[0]
        assert d.k_abs == pytest.approx(abs(m), rel=5e-3), d
        assert d.loss_deg == pytest.approx(math.degrees(np.angle(m)), abs=0.05), d


def test_spring_fit_recovers_the_thermodynamic_parameters_with_sensor_noise() -> None:
    """Tolerances (docs, "Characterize before HiL"): c within 2 %, the friction element within 10 %,
    the thermal time constant within 25 % (above 0.5 Hz its loss angle is about 1 degree),
    with 5 measured cycles a dwell as spring-sine-grid-hil measures."""
    fit = ident.fit_spring(_dwells(5.0, GRID_DEFAULT))
    th, truth = fit.thermo, VIRTUAL_RIG_THERMO
    assert th["stiffness_n_per_m"] == pytest.approx(truth.stiffness_n_per_m, rel=0.02)
    assert th["k_fric_n_per_m"] == pytest.approx(truth.k_fric_n_per_m, rel=0.10)
    assert th["f_fric_n"] == pytest.approx(truth.f_fric_n, rel=0.10)
    assert th["tau_th_s"] == pytest.approx(truth.tau_th_s, rel=0.25)
    for k in ("stiffness_n_per_m", "k_fric_n_per_m", "f_fric_n"):
        lo, hi = fit.thermo_ci95[k]
        assert lo < th[k] < hi
    # the linear model: the storage stiffness lies between c and c + k_fric
    assert truth.stiffness_n_per_m < fit.linear["stiffness_n_per_m"] < 15000.0
    assert fit.linear["damping_ns_per_m"] > 0
    assert fit.thermo_rms_rel_error < 0.02


def test_a_linear_spring_has_no_loss_and_its_stiffness() -> None:
    rig = _rig(0.0)
    n = GRID.n_ticks + 20
    zm, fm = np.empty(n), np.empty(n)
    for k in range(n):
        o = rig.step(RigInputs(GRID.value(k)[0], 0, 0.0, 0.0, False, False))
        zm[k], fm[k] = o.z_meas, o.f_meas
    ds = ident.dwell_stiffness(zm, fm, GRID.dwells, DT, FILT, 10)
    for d in ds:  # the force filter's lag is taken out: no loss angle
        assert d.k_abs == pytest.approx(rig.params.stiffness_n_per_m, rel=1e-4)
        assert abs(d.loss_deg) < 0.01
    with pytest.raises(ident.IdentificationError, match="at least 4 dwells"):
        ident.fit_spring(ds[:3])
    with pytest.raises(ident.IdentificationError, match="record ends before"):
        ident.dwell_stiffness(zm[:5000], fm[:5000], GRID.dwells, DT, FILT, 10)
