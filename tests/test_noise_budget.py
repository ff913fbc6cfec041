"""The thermomechanical rate noise of the sense chain and the Allan read-off.

* python-control route (the exact baseband sense path with the Brownian torques' I and Q
  components) = closed form ``N = sqrt(4 k_B T C_T) |H| / (g a w |Re H|)``, both axes;
* scaling laws of the closed form: 1/a, sqrt(T);
* the Allan read-off keeps the IEEE 952 convention: white rate noise of one-sided PSD 2 N^2
  gives sigma(tau) = N / sqrt(tau) (overlapping), and a flat Allan floor gives
  B = sigma_min / 0.664;
* the overlapping Allan deviation equals allantools' ``oadev`` (an independent implementation)
  on white, random-walk and short records, for every automatic list of averaging times.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.noise_budget import (
    allan_deviation,
    angle_random_walk,
    bias_instability,
    deg_per_hour,
    deg_per_root_hour,
    pickoff_arw,
    simulated_bias_instability,
    thermomechanical_arw,
    thermomechanical_rate_psd,
)
from reduced_order.constants import DRIVE_AMPLITUDE

DESIGN = preset("paper")
MODEL = symmetric_modal_model(DESIGN)


def test_python_control_route_equals_the_closed_form():
    n = thermomechanical_arw(MODEL)
    psd = thermomechanical_rate_psd(MODEL, [0.0, 1.0])
    # one-sided rate PSD 2 N^2, the same on both axes (the symmetric device), white at 1 Hz
    np.testing.assert_allclose(psd, 2.0 * n**2, rtol=1e-6)
    # the figure: a few tenths of a degree per root hour at a drive amplitude of 0.01 rad
    assert 0.3 < deg_per_root_hour(thermomechanical_arw(MODEL, drive_amplitude=0.01)) < 1.0


def test_arw_scales_as_one_over_amplitude_and_root_temperature():
    n = thermomechanical_arw(MODEL, drive_amplitude=0.01)
    assert thermomechanical_arw(MODEL, drive_amplitude=0.005) == pytest.approx(2 * n, rel=1e-12)
    assert thermomechanical_arw(MODEL, drive_amplitude=0.01, temperature=1200.0) == pytest.approx(
        2 * n, rel=1e-12)


def test_higher_q_lowers_the_noise_floor():
    hi = symmetric_modal_model(replace(DESIGN, Q_tilt=4000.0))
    # off resonance (1.5 kHz below the tilt mode) H hardly depends on Q: N ~ 1/sqrt(Q)
    assert thermomechanical_arw(hi) == pytest.approx(thermomechanical_arw(MODEL) / 2, rel=1e-3)


def test_allan_read_off_of_white_rate_noise():
    fs, n_true = 1000.0, 2e-4  # Hz, rad/sqrt(s)
    rng = np.random.default_rng(952)
    # one-sided PSD 2 N^2 sampled at fs: variance (2 N^2) fs / 2
    rate = rng.standard_normal(400_000) * n_true * np.sqrt(fs)
    tau, adev = allan_deviation(rate, fs)
    assert angle_random_walk(tau, adev, (0.01, 10.0)) == pytest.approx(n_true, rel=0.03)


def test_bias_instability_from_a_flat_floor():
    tau = np.logspace(-2, 3, 30)
    b = 1e-5  # rad/s
    adev = np.sqrt((2e-6) ** 2 / tau + (0.664 * b) ** 2)  # white noise above a flicker floor
    assert bias_instability(adev) == pytest.approx(b, rel=0.01)
    assert deg_per_hour(b) == pytest.approx(np.degrees(b) * 3600)


def test_simulated_bias_instability_needs_ten_tau_of_the_minimum():
    """A record shorter than 10 tau_min ends on the white-noise slope: its min / 0.664 is only an
    upper bound (here 3.5 B), so there is none; a record of 10 tau_min reads the floor."""
    tau = np.logspace(-2, 4, 61)
    b, n = 1e-5, 2e-5  # rad/s, rad/sqrt(s): white meets the floor at (n / 0.664 b)^2 = 9 s
    adev = np.sqrt(n**2 / tau + (0.664 * b) ** 2)
    short = tau <= 0.1
    assert bias_instability(adev[short]) > 3.0 * b  # what a 1 s record's read-off would give
    value, note = simulated_bias_instability(tau[short], adev[short], 1.0, 1000.0)
    assert value is None and "1e+04 s" in note and "1000 s" in note
    value, note = simulated_bias_instability(tau, adev, 1e4, 1000.0)
    assert note is None and value == pytest.approx(b, rel=0.02)  # sigma(1000 s) = 1.004 x floor


def test_no_averaging_time_in_range_is_an_error():
    with pytest.raises(ValueError, match="averaging time"):
        angle_random_walk(np.array([1.0, 2.0]), np.array([1.0, 1.0]), (10.0, 20.0))


@pytest.mark.slow
def test_carrier_level_loop_arw_matches_the_prediction(fmu_dir, paper_design):
    """Only MemsGyro's Brownian forces (pickoff noise 0): the Allan deviation of rate_2_est in
    the carrier-level loop, read off above the 250 Hz sense low-pass, gives the predicted
    thermomechanical ARW within 15 % (system_examples.noise_study, as gyro-fmu noise runs it)."""
    from system_examples.noise_study import noise_study

    study = noise_study(paper_design, fmu_dir, seconds=1.0, seed=11, pickoff_noise=0.0,
                        sensor_seconds=200.0)
    assert study.drive_amplitude_measured_rad == pytest.approx(DRIVE_AMPLITUDE, rel=1e-3)  # settled
    arw = study.arw_deg_rt_h
    assert arw["predicted"] == pytest.approx(deg_per_root_hour(thermomechanical_arw(
        symmetric_modal_model(paper_design))), rel=1e-3)
    assert arw["simulated"] == pytest.approx(arw["predicted"], rel=0.15), arw
    # GyroSensor.fmu at long tau (0.1-10 s): the same ARW
    assert arw["simulated_sensor"] == pytest.approx(arw["predicted"], rel=0.15), arw


@pytest.mark.slow
def test_carrier_level_loop_pickoff_arw_matches_the_prediction(fmu_dir, paper_design):
    """Only the sense pickoffs' readout noise (1e-9 rad/sqrt(Hz), 250 times the default; 0 K):
    the rate estimate's ARW is pickoff_noise / |Re S| within 15 %."""
    from system_examples.noise_study import noise_study

    study = noise_study(paper_design, fmu_dir, seconds=1.0, seed=4, temperature=0.0,
                        pickoff_noise=1e-9, flicker_corner=0.0, sensor_seconds=20.0)
    assert study.drive_amplitude_measured_rad == pytest.approx(DRIVE_AMPLITUDE, rel=1e-3)  # settled
    arw = study.arw_deg_rt_h
    assert arw["predicted"] == pytest.approx(deg_per_root_hour(pickoff_arw(
        symmetric_modal_model(paper_design), 1e-9)), rel=1e-3)
    assert arw["simulated"] == pytest.approx(arw["predicted"], rel=0.15), arw


@pytest.mark.parametrize("taus", ["octave", "decade", "all", [0.01, 0.02, 0.05, 0.1, 1.0, 7.3]],
                         ids=str)
@pytest.mark.parametrize("record", ["white", "random walk on a mean", "37 samples"])
def test_allan_deviation_equals_allantools(record, taus):
    import allantools  # the reference, in the test extra
    rng = np.random.default_rng(1)
    y, fs = {"white": (rng.standard_normal(20_000), 100.0),
             "random walk on a mean": (5.0 + 1e-3 * np.cumsum(rng.standard_normal(5001)), 1e3),
             "37 samples": (rng.standard_normal(37), 2.0)}[record]
    tau_ref, adev_ref, _, _ = allantools.oadev(y, rate=fs, data_type="freq", taus=taus)
    tau, adev = allan_deviation(y, fs, taus)
    np.testing.assert_array_equal(tau, tau_ref)
    np.testing.assert_allclose(adev, adev_ref, rtol=1e-12, atol=0)


def test_allan_deviation_refuses_bad_input():
    with pytest.raises(ValueError, match="taus must be"):
        allan_deviation(np.ones(10), 1.0, "weekly")
    with pytest.raises(ValueError, match="finite"):
        allan_deviation(np.array([0.0, np.nan, 1.0]), 1.0)
