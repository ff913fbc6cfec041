"""The drive-tilt damping coupling (damping_coupling_2, damping_coupling_3): a damping torque on
theta_k in phase with the drive velocity, read as the rate bias C_1k / g on the axis whose
Coriolis torque acts on theta_k, in open loop and in force rebalance; by python-control, in
GyroSensor.fmu, in the carrier-level loop and in the sensor-level Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_slave import initialized_slave

from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.loops import design_electronics
from reduced_order.analysis.noise_budget import thermomechanical_rate_psd
from reduced_order.analysis.sense_chain import damping_coupling_outputs, imperfect_sense_prediction
from reduced_order.analysis.sensor import noise_budget, sensor_electronics
from reduced_order.constants import DRIVE_AMPLITUDE, PICKOFF_NOISE, ROOM_TEMPERATURE
from reduced_order.models.sensor import SensorNoise, sensor_model
from reduced_order.studies.distributed import run_batch
from reduced_order.studies.montecarlo import Tolerances, sample_damping_couplings
from system_examples.profiles import RateProfile
from system_examples.vibration import _window_means, run_loop

DESIGN = preset("paper")
KAPPA = 1e-4
MODES = ("open_loop", "force_rebalance")
#: (design field, the estimate it shows on, the other estimate, sign of the bias per C_1k / g)
CASES = (("damping_coupling_2", "rate_3_est", "rate_2_est", 1.0),
         ("damping_coupling_3", "rate_2_est", "rate_3_est", -1.0))


def _closed_form(model) -> float:
    """kappa sqrt(C_11 C_22) / g from the natural frequencies, masses and Q's: C_kk = w M / Q."""
    w, M = 2 * np.pi * model.natural_frequencies_hz, model.mass
    return KAPPA * math.sqrt(w[0] * M[0] / DESIGN.Q_drive * w[1] * M[1] / DESIGN.Q_tilt) / model.g


@pytest.fixture(scope="module")
def nominal():
    return symmetric_modal_model(DESIGN)


def test_the_closed_form_is_the_bias_of_python_control():
    """kappa_2 = 1e-4 on the paper device: C_12 / g = 6.867e-3 rad/s, on rate_3_est with the sign
    of C_12 and on rate_2_est with that of -C_13; the python-control prediction (exact phasors of
    the four-mode model) agrees to 1e-9 (measured 1.2e-12) in both modes, the other axis is
    exactly 0 (the coupling does not reach the other tilt of the symmetric device)."""
    for field, axis, other, sign in CASES:
        model = symmetric_modal_model(DESIGN.replace(**{field: KAPPA}))
        bias = sign * _closed_form(model)
        assert abs(bias) == pytest.approx(6.867e-3, rel=1e-4)
        assert damping_coupling_outputs(model) == {axis: bias, other: 0.0}
        for mode in MODES:
            p = imperfect_sense_prediction(model, DRIVE_AMPLITUDE, mode=mode)
            assert p.zero_rate[axis] == pytest.approx(bias, rel=1e-9), (field, mode)
            assert p.zero_rate[other] == 0.0, (field, mode)
            assert p.damping_coupling_bias[axis] == pytest.approx(bias, rel=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_gyro_sensor_fmu_reads_the_bias(sensor_fmu, mode):
    """GyroSensor.fmu with the coupling as a parameter, noise off, after 20 ms: the bias is the
    closed form to 1e-9 (measured 2e-13), the other axis exactly 0."""
    for field, axis, other, sign in CASES:
        fmu, vr = initialized_slave(sensor_fmu, field, {
            field: KAPPA, "noise_enabled": False, "force_rebalance": mode == "force_rebalance"})
        for k in range(20):
            fmu.doStep(k * 1e-3, 1e-3)
        got = dict(zip((axis, other), fmu.getReal([vr[axis], vr[other]])))
        fmu.terminate()
        fmu.freeInstance()
        bias = sign * _closed_form(symmetric_modal_model(DESIGN.replace(**{field: KAPPA})))
        assert got[axis] == pytest.approx(bias, rel=1e-9), (field, got)
        assert got[other] == 0.0, (field, got)


@pytest.mark.parametrize("mode", MODES)
def test_carrier_level_loop_reads_the_bias(nominal, mode):
    """The carrier-level loop in-process (the plant of MemsGyro.fmu and the electronics of
    DriveElectronics.fmu and SenseElectronics.fmu, designed for the device without the
    coupling) at zero rate, mean over 25-30 ms: the bias within 1e-4 of python-control
    (measured 1.2e-5 in both modes; the 5 % criterion), the other axis exactly 0."""
    electronics = design_electronics(nominal)
    sp = electronics.sense_parameters(mode == "force_rebalance")
    for field, axis, other, sign in CASES:
        model = symmetric_modal_model(DESIGN.replace(**{field: KAPPA}))
        pred = imperfect_sense_prediction(model, electronics.amplitude, sp["scale_factor"],
                                          mode=mode,
                                          rebalance_scale_factor=sp["rebalance_scale_factor"])
        run = run_loop(model, electronics, RateProfile(), 0.030,
                       force_rebalance=mode == "force_rebalance")
        got = _window_means(run, 0.025, 0.030)
        assert got[axis] == pytest.approx(pred.zero_rate[axis], rel=1e-4), (field, got)
        assert got[axis] == pytest.approx(sign * _closed_form(model), rel=0.05)
        assert got[other] == 0.0, (field, got)


def test_correlated_brownian_torques_leave_the_noise_unchanged(nominal):
    """The coupled damping matrix correlates the drive's and the tilt's Brownian torques
    (4 k_B T C_12); the tilt's own torque PSD stays 4 k_B T C_22, and the drive torque acts on
    the drive, which the AGC holds: it reaches the rate only through C_12 again, so the ARW of
    rate_3_est changes at second order in kappa. At kappa_2 = 0.1 the full baseband sensor (all
    four modes, the full 4 k_B T C, the drive loop) moves by 3e-7 (bound 1e-6) and the tilt
    block's rate PSD (thermomechanical_rate_psd) by 2.5e-7: the slice is still right."""
    electronics = design_electronics(nominal)
    noise = SensorNoise(ROOM_TEMPERATURE, PICKOFF_NOISE)
    arw, psd = [], []
    for kappa in (0.0, 0.1):
        model = symmetric_modal_model(DESIGN.replace(damping_coupling_2=kappa))
        sensor = sensor_model(model, sensor_electronics(electronics, model), noise)
        arw.append(noise_budget(sensor, noise, "rate_3_est").arw["thermomechanical"])
        psd.append(math.sqrt(thermomechanical_rate_psd(model, [0.0])[0, 1] / 2.0))
    assert arw[1] == pytest.approx(arw[0], rel=1e-6)
    assert psd[1] == pytest.approx(psd[0], rel=1e-6)
    assert psd[0] == pytest.approx(arw[0], rel=1e-6)  # the two routes of the budget


def test_monte_carlo_draws_the_coupling_per_sample_and_the_bias_follows():
    """--damping-coupling SIGMA: each sample draws kappa_2, kappa_3 ~ N(0, SIGMA) from its own
    stream (child 1 of its seed sequence: the same whatever the batch), the tether deviations
    stay those without it, and the bias moves by the device's response to the equivalent rate
    (W2, W3) = (-C_13 / g, C_12 / g): scale factor and cross-axis of the device applied to it,
    within 1e-3 of the larger of the two (measured 2.5e-4: the 1 rad/s steps' second order)."""
    sigma, seed = 1e-4, 3
    tol = Tolerances(damping_coupling=sigma)
    a = run_batch(DESIGN, tol, "sensor", seed, 0, 4)["columns"]
    b = run_batch(DESIGN, Tolerances(), "sensor", seed, 0, 4)["columns"]
    tail = run_batch(DESIGN, tol, "sensor", seed, 2, 4)["columns"]
    kappa = np.array([np.random.default_rng(np.random.SeedSequence(seed).spawn(4)[i].spawn(2)[1])
                      .normal(0.0, sigma, 2) for i in range(4)])
    assert np.array_equal(np.stack([a["damping_coupling_2"], a["damping_coupling_3"]], 1), kappa)
    assert np.array_equal(sample_damping_couplings(seed, range(4), sigma), kappa)
    for name in ("width_1", "skew_4", "drive_hz", "damping_coupling_2", "bias_2_rad_s"):
        assert np.array_equal(tail[name], a[name][2:]), name
    for name in ("width_1", "skew_4", "drive_hz", "tilt_split_hz"):
        assert np.array_equal(a[name], b[name]), name
    w2, w3 = a["damping_bias_2_rad_s"], a["damping_bias_3_rad_s"]
    scale = np.maximum(abs(w2), abs(w3))
    d2 = a["bias_2_rad_s"] - b["bias_2_rad_s"]
    d3 = a["bias_3_rad_s"] - b["bias_3_rad_s"]
    assert np.all(abs(d2 - b["scale_factor_2"] * w2 - b["cross_axis_3"] * w3) < 1e-3 * scale)
    assert np.all(abs(d3 - b["scale_factor_3"] * w3 - b["cross_axis_2"] * w2) < 1e-3 * scale)
    assert np.all(scale > 1e-4)  # kappa ~ 1e-4: C_1k / g ~ 7e-3 rad/s, well resolved
