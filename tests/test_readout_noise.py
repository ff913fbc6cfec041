"""The readout's flicker and quantisation noise: the Gauss–Markov sum against 1/f, the
carrier-level SenseElectronics.fmu against the baseband sensor model, and the ADC."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_slave import initialized_slave

from reduced_order.analysis.noise_budget import allan_deviation
from reduced_order.analysis.sensor import gyro_sensor, predicted_allan
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.models.flicker import FlickerNoise, flicker_gains, flicker_poles
from reduced_order.models.sensor import SensorNoise, nominal_calibration


def test_gauss_markov_sum_follows_one_over_f():
    """sum_k b_k^2 / (w_k^2 + w^2) is p^2 f_c / f within 0.27 dB (the ripple of one pole per
    decade) from a decade above the lowest corner to f_c."""
    p, fc = 3e-12, 2.0
    poles = flicker_poles(fc)
    b = flicker_gains(p, fc, poles)
    f = np.logspace(-4, math.log10(fc), 200)
    w = 2 * np.pi * f
    s = np.sum(b[None, :] ** 2 / (poles[None, :] ** 2 + w[:, None] ** 2), axis=1)
    ratio_db = 10 * np.log10(s / (p * p * fc / f))
    assert np.max(np.abs(ratio_db)) < 0.27


def test_flicker_noise_has_the_ieee_flat_allan_deviation():
    """The stepped processes (exact for any step): flat Allan deviation 0.664 B with
    B = sqrt(pi h_-1), h_-1 = 2 p^2 f_c (one-sided), within 10 % over tau 0.1-10 s."""
    p, fc, h = 1.0, 1.0, 0.01
    noise = FlickerNoise(p, fc, 1, seed=3)
    x = np.array([noise.step(h)[0] for _ in range(100_000)])
    tau, adev = allan_deviation(x, 1.0 / h)
    flat = 0.664 * math.sqrt(math.pi * 2.0 * p * p * fc)
    keep = (tau >= 0.1) & (tau <= 10.0)
    assert np.all(np.abs(adev[keep] / flat - 1.0) < 0.10), adev[keep] / flat


def _run_sense(path, start, theta, n, h, f):
    """SenseElectronics.fmu fed ``theta(k)`` on both pickoffs and references at ``f`` [Hz]."""
    fmu, vr = initialized_slave(path, "sense", start)
    vin = [vr[k] for k in ("theta_2", "theta_3", "ref_cos", "ref_sin", "f_est")]
    vout = [vr["theta_2_I"], vr["theta_3_Q"]]
    out = np.empty((n, 2))
    try:
        for k in range(n):
            phi = 2 * np.pi * f * k * h
            t = theta(k)
            fmu.setReal(vin, [t, t, math.cos(phi), math.sin(phi), f])
            fmu.doStep(k * h, h)
            out[k] = fmu.getReal(vout)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return out


@pytest.mark.slow
def test_carrier_level_flicker_matches_the_baseband_model(fmu_dir, paper_model):
    """SenseElectronics.fmu with its readout noise (white and 1/f, corner 100 Hz), zero input,
    references at the drive frequency: the Allan deviation of the demodulated theta_2_I at
    10-100 ms against the baseband sensor model's (python-control, readout sources only)."""
    f_d = float(paper_model.natural_frequencies_hz[0])
    h = 1.0 / (8 * f_d)
    p, fc = 1e-9, 100.0
    out = _run_sense(fmu_dir / "SenseElectronics.fmu",
                     {"pickoff_noise": p, "flicker_corner": fc, "noise_enabled": True,
                      "noise_seed": 5}, lambda k: 0.0, int(3.0 / h), h, f_d)
    skip = int(0.05 / h)  # the filters' start
    tau, adev = allan_deviation(out[skip:, 0], 1.0 / h, taus=[0.01, 0.02, 0.05, 0.1])
    sensor = gyro_sensor(paper_model, noise=SensorNoise(0.0, p, fc))
    sf, _ = nominal_calibration(paper_model, DRIVE_AMPLITUDE)
    # rate_3_est = -theta_2_I / SF
    predicted = sf * predicted_allan(sensor, tau, "rate_3_est", ["pickoff", "flicker"])
    assert np.all(np.abs(adev / predicted - 1.0) < 0.15), adev / predicted


def test_adc_rounds_the_angle_inputs(fmu_dir, paper_model):
    """With adc_lsb (noise on, white and flicker off) the outputs are those of the FMU without
    the ADC fed the inputs rounded to the lsb, bit for bit."""
    f_d = float(paper_model.natural_frequencies_hz[0])
    h, lsb, n = 1.0 / (32 * f_d), 2e-9, 400
    rng = np.random.default_rng(0)
    theta = 1e-8 * rng.standard_normal(n)
    quiet = {"pickoff_noise": 0.0, "flicker_corner": 0.0, "noise_enabled": True}
    a = _run_sense(fmu_dir / "SenseElectronics.fmu", {**quiet, "adc_lsb": lsb},
                   lambda k: theta[k], n, h, f_d)
    b = _run_sense(fmu_dir / "SenseElectronics.fmu", {**quiet, "adc_lsb": 0.0},
                   lambda k: lsb * round(theta[k] / lsb), n, h, f_d)
    np.testing.assert_array_equal(a, b)
    c = _run_sense(fmu_dir / "SenseElectronics.fmu", {**quiet, "adc_lsb": 0.0},
                   lambda k: theta[k], n, h, f_d)
    assert np.max(np.abs(a - c)) > 0.0  # it does quantise
