"""GyroSensor: the baseband sensor model against independent routes, and GyroSensor.fmu against
the carrier-level loop."""

from __future__ import annotations

import math

import control
import fmpy
import numpy as np
import pytest

from fmu_src.checks import fmpy_validate
from reduced_order.analysis.loops import design_electronics, design_sense_filter
from reduced_order.analysis.noise_budget import (
    allan_deviation,
    angle_random_walk,
    pickoff_arw,
    thermomechanical_arw,
)
from reduced_order.analysis.responses import bandwidth_hz
from reduced_order.analysis.sense_chain import drive_lock_frequency, sense_chain_outputs
from reduced_order.analysis.sensor import (
    BIAS_TAU_RANGE_S,
    gyro_sensor,
    gyro_sensor_lti,
    noise_budget,
    predicted_allan,
    predicted_bias_instability,
)
from reduced_order.constants import DRIVE_AMPLITUDE, FLICKER_CORNER, PICKOFF_NOISE
from reduced_order.models.sensor import SensorNoise, lock_frequency, nominal_calibration
from system_examples.experiment import DEFAULT_PERTURBATIONS, imperfect_setup
from system_examples.profiles import RateProfile, Step
from system_examples.sensor_study import compare_with_carrier_loop, run_sensor


@pytest.fixture(scope="module")
def imperfect():
    return imperfect_setup(DEFAULT_PERTURBATIONS)


def test_open_loop_path_equals_the_loop_design(paper_model):
    """The assembled sensor's rate_2 -> rate_2_est is python-control's sense baseband, filter
    and calibration (design_sense_filter), at every frequency."""
    sys = gyro_sensor_lti(gyro_sensor(paper_model))[["rate_2_est"], ["rate_2"]]
    ref = design_sense_filter(paper_model).paths["rate_2"]
    w = 2 * np.pi * np.array([0.0, 10.0, 100.0, 253.0, 1000.0, 1550.0])
    a = np.asarray(control.frequency_response(sys, w).complex).ravel()
    b = np.asarray(control.frequency_response(ref, w).complex).ravel()
    assert np.max(np.abs(a - b)) < 1e-9


def test_force_rebalance_matches_the_loop_design(paper_model):
    """DC gain 1 and the bandwidth of design_force_rebalance (which adds a one-step delay)."""
    design = design_electronics(paper_model)
    sys = gyro_sensor_lti(gyro_sensor(paper_model, force_rebalance=True, design=design))
    assert float(control.dcgain(sys[["rate_2_est"], ["rate_2"]])) == pytest.approx(1.0, abs=1e-9)
    bw = bandwidth_hz(sys[["rate_2_est"], ["rate_2"]])
    assert bw == pytest.approx(design.force_rebalance.predictions["bandwidth_hz"], rel=5e-3)


@pytest.mark.parametrize("mode", ["open_loop", "force_rebalance"])
def test_imperfect_steady_outputs_match_the_sense_prediction(imperfect, mode):
    """Lock frequency, quadrature and zero-rate output of an imperfect device: the baseband
    sensor's steady state against sense_chain_outputs (phasors of the four-mode model)."""
    fr = mode == "force_rebalance"
    model, design = imperfect.model, imperfect.design
    nominal = imperfect.model  # the demo designs and calibrates on the imperfect model itself
    sensor = gyro_sensor(model, nominal, force_rebalance=fr, design=design)
    sf, k = nominal_calibration(nominal, design.amplitude)
    ref = sense_chain_outputs(model, design.amplitude, sf, mode=mode, rebalance_scale_factor=k)
    assert sensor.carrier / (2 * np.pi) == pytest.approx(ref.frequency_hz, rel=1e-10)
    if not fr:
        assert lock_frequency(model) / (2 * np.pi) == pytest.approx(
            drive_lock_frequency(model), rel=1e-10)
    y = dict(zip(sensor.output_names, sensor.steady_outputs))
    for name, value in ref.outputs.items():
        assert y[name] == pytest.approx(value, rel=1e-6, abs=1e-9), name
    assert y["drive_amplitude"] == pytest.approx(design.amplitude, rel=1e-9)


def test_noise_budget_matches_the_closed_forms(paper_model):
    """ARW of each white source and the flicker's bias instability against closed forms:
    N = sqrt(4 k T C_T)|S|/(k |Re S|), pickoff / Re S, lsb sqrt(h/6) / Re S and
    B = sqrt(2 pi f_c) p / Re S (IEEE 952: S_rate = B^2 / (2 pi f) two-sided)."""
    h = 1.0 / (32 * paper_model.natural_frequencies_hz[0])
    noise = SensorNoise(pickoff_noise=PICKOFF_NOISE, flicker_corner=FLICKER_CORNER, adc_lsb=1e-9,
                        adc_sample_interval=h)
    budget = noise_budget(gyro_sensor(paper_model, noise=noise), noise)
    sf, _ = nominal_calibration(paper_model, DRIVE_AMPLITUDE)
    assert budget.arw["thermomechanical"] == pytest.approx(thermomechanical_arw(paper_model),
                                                           rel=1e-3)
    assert budget.arw["pickoff"] == pytest.approx(pickoff_arw(paper_model, PICKOFF_NOISE),
                                                  rel=1e-3)
    assert budget.arw["quantisation"] == pytest.approx(1e-9 * math.sqrt(h / 6) / sf, rel=1e-3)
    # the Lorentzian sum follows 1/f within 0.27 dB (3 % in B)
    b = math.sqrt(2 * math.pi * FLICKER_CORNER) * PICKOFF_NOISE / sf
    assert budget.bias_instability == pytest.approx(b, rel=0.03)


def test_predicted_allan_has_the_white_and_flicker_limits(paper_model):
    """The Allan deviation integrated from the spectrum: N/sqrt(tau) where white noise
    dominates, 0.664 B on the flicker floor (white noise off)."""
    noise = SensorNoise(pickoff_noise=PICKOFF_NOISE, flicker_corner=FLICKER_CORNER)
    sensor = gyro_sensor(paper_model, noise=noise)
    budget = noise_budget(sensor, noise)
    tau = np.array([0.1, 1.0])
    white = predicted_allan(sensor, tau, sources=["thermomechanical", "pickoff"])
    assert white * np.sqrt(tau) == pytest.approx(budget.total_arw, rel=0.02)
    flat = predicted_allan(sensor, [10.0, 100.0], sources=["flicker"])
    assert flat / budget.bias_instability == pytest.approx(0.664, rel=0.03)


def test_predicted_bias_instability_is_the_minimum_on_the_flicker_floor(paper_model):
    """The minimum of the predicted Allan deviation / 0.664: the flicker alone is flat at 0.664 B
    (within the 0.27 dB ripple of the 1/f model) from 0.1 s to the end of the range; with the
    white noise, sigma^2 = N^2 / tau + (0.664 B)^2 at the longest tau of the range (the white
    slope still falling there, far beyond the crossover (N / 0.664 B)^2 = 600 s)."""
    noise = SensorNoise(pickoff_noise=PICKOFF_NOISE, flicker_corner=FLICKER_CORNER)
    sensor = gyro_sensor(paper_model, noise=noise)
    budget = noise_budget(sensor, noise)
    b, n = budget.bias_instability, budget.total_arw
    flicker = predicted_bias_instability(sensor, sources=["flicker"],
                                         tau_range_s=(0.1, BIAS_TAU_RANGE_S[1]))
    assert np.max(flicker.adev_rad_s) / np.min(flicker.adev_rad_s) < 10 ** (0.27 / 20)
    assert np.median(flicker.adev_rad_s) / 0.664 == pytest.approx(b, rel=0.03)
    total = predicted_bias_instability(sensor)
    crossover = (n / (0.664 * b)) ** 2
    assert 500.0 < crossover < 700.0
    assert total.tau_min_s == pytest.approx(BIAS_TAU_RANGE_S[1]) and total.tau_min_s > crossover
    expected = math.sqrt(b**2 + n**2 / (0.664**2 * total.tau_min_s))
    assert total.bias_instability == pytest.approx(expected, rel=0.04)
    assert total.bias_instability == pytest.approx(b, rel=0.05)  # 10.8 deg/h within 3 %


# ------------------------------------------------------------------------------- the FMU
def test_sensor_fmu_validates_and_runs_its_default_experiment_twice(sensor_fmu):
    assert fmpy_validate(sensor_fmu) == []
    a = fmpy.simulate_fmu(str(sensor_fmu))
    b = fmpy.simulate_fmu(str(sensor_fmu))
    assert a["time"][-1] == pytest.approx(1.0) and len(a) == 1001  # 1 s in steps of 1 ms
    np.testing.assert_array_equal(a["rate_2_est"], b["rate_2_est"])  # noise on, seed 1
    assert np.std(a["rate_2_est"]) > 0.0


_STEPS = RateProfile([Step(2, 0.02, 1.0), Step(3, 0.05, -0.5), Step(2, 0.07, 0.3)])


def test_sensor_fmu_is_exact_for_any_step_without_noise(sensor_fmu):
    """Noise off, true rate steps (``rate_step_kick``) on the coarsest grid: the outputs at
    common points agree to 1e-9 of the rate step for steps from 1e-5 s to 1e-2 s."""
    runs = {h: run_sensor(sensor_fmu, _STEPS, 0.1, h,
                          {"noise_enabled": False, "rate_step_kick": True})
            for h in (1e-5, 1e-4, 1e-3, 1e-2)}
    ref = runs[1e-2]
    for h, r in runs.items():
        every = int(round(1e-2 / h))
        for name in ("rate_2_est", "rate_3_est", "quadrature_2_est", "drive_amplitude"):
            assert np.max(np.abs(r[name][::every] - ref[name])) < 1e-9, (h, name)
        for name in ("angle_2_increment", "angle_3_increment"):  # the delta angles add up
            summed = r[name][1:].reshape(-1, every).sum(axis=1)
            assert np.max(np.abs(summed - ref[name][1:])) < 1e-9 * 1e-2, (h, name)
    assert ref["rate_2_est"][-1] == pytest.approx(1.3, abs=1e-3)  # the steps add up


def test_sensor_fmu_noise_statistics_do_not_depend_on_the_step(sensor_fmu):
    """Noise on: the standard deviation of rate_2_est within 5 % for steps 1e-4, 1e-3, 1e-2 s."""
    zero = RateProfile()
    std = {h: float(np.std(run_sensor(sensor_fmu, zero, t, h)["rate_2_est"][1:]))
           for h, t in ((1e-4, 10.0), (1e-3, 40.0), (1e-2, 40.0))}
    for s in std.values():
        assert s == pytest.approx(std[1e-2], rel=0.05), std


def test_sensor_fmu_seeds(sensor_fmu):
    """Equal seeds give equal noise, different seeds independent noise (|correlation| < 0.05)."""
    zero = RateProfile()
    a, b, c = (run_sensor(sensor_fmu, zero, 20.0, 1e-2, {"noise_seed": s})["rate_2_est"]
               for s in (7, 7, 8))
    np.testing.assert_array_equal(a, b)
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.05


def test_sensor_fmu_arw_at_long_tau_matches_python_control(sensor_fmu, paper_model):
    """The ARW read off the Allan deviation of GyroSensor.fmu's delta angles (1000 s at 10 ms,
    tau 0.1-10 s) against the python-control budget (thermomechanical + pickoff), and the
    whole Allan curve up to a hundredth of the record against the prediction from the
    spectrum, within 15 %."""
    r = run_sensor(sensor_fmu, RateProfile(), 1000.0, 1e-2)
    tau, adev = allan_deviation(r["angle_2_increment"][1:] / 1e-2, 100.0)
    noise = SensorNoise(pickoff_noise=PICKOFF_NOISE, flicker_corner=FLICKER_CORNER)
    sensor = gyro_sensor(paper_model, noise=noise)
    budget = noise_budget(sensor, noise)
    assert angle_random_walk(tau, adev, (0.1, 10.0)) == pytest.approx(budget.total_arw, rel=0.15)
    keep = (tau >= 0.05) & (tau <= 10.0)
    assert np.all(np.abs(adev[keep] / predicted_allan(sensor, tau[keep]) - 1.0) < 0.15)


def test_sensor_fmu_state_restores_bit_exactly(sensor_fmu):
    """fmi2GetFMUstate / SetFMUstate: a restored noisy run repeats itself bit for bit."""
    from fmu_slave import initialized_slave

    fmu, vr = initialized_slave(sensor_fmu, "s")
    try:
        out = [vr["rate_2_est"], vr["rate_3_est"]]

        def run(t0, n):
            values = []
            for k in range(n):
                fmu.setReal([vr["rate_2"]], [0.5 * (k % 3)])
                fmu.doStep(t0 + k * 1e-3, 1e-3)
                values.append(fmu.getReal(out))
            return values

        run(0.0, 10)
        state = fmu.getFMUstate()
        first = run(0.01, 20)
        fmu.setFMUstate(state)
        assert run(0.01, 20) == first
        fmu.freeFMUstate(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()


# ------------------------------------------------------------------ against the carrier loop
@pytest.mark.slow
@pytest.mark.parametrize("device", ["symmetric", "imperfect"])
@pytest.mark.parametrize("mode", ["open_loop", "force_rebalance"])
def test_sensor_fmu_against_the_carrier_loop(fmu_dir, imperfect, device, mode):
    """Same profile (steps, ramps and sines on both axes), noise off: the rate outputs within
    1 % of the step, scale factor within 0.1 %, bandwidth within 5 %, quadrature and cross-axis
    within 2 % (or 2e-4 where they are at the carrier loop's timing floor, ~1e-4)."""
    c = compare_with_carrier_loop(fmu_dir, mode, imperfect if device == "imperfect" else None)
    for name, err in c.max_error_rad_s.items():
        assert err < 0.01 * c.rate_step_rad_s, (name, err)
    for axis in ("rate_2", "rate_3"):
        a, b = c.carrier[axis], c.sensor[axis]
        assert b["scale_factor_measured"] == pytest.approx(a["scale_factor_measured"], rel=1e-3)
        assert b["bandwidth_hz_measured"] == pytest.approx(a["bandwidth_hz_measured"], rel=0.05)
        for key in ("cross_axis_ratio", "quadrature_rad_s", "bias_rad_s"):
            assert abs(b[key] - a[key]) <= max(0.02 * abs(a[key]), 2e-4), (axis, key)
    for key, value in c.quadrature_rad_s["carrier"].items():
        assert abs(c.quadrature_rad_s["sensor"][key] - value) <= max(0.02 * abs(value), 2e-4)
