"""The device over temperature: MemsGyro.fmu's material, GyroSensor.fmu's die_temperature input
and its rebuild rule, the temperature study against its closed forms."""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest

from reduced_order.constants import CELSIUS_ZERO, SENSOR_TEMPERATURE_STEP
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.temperature import device_at_temperature
from reduced_order.physics.temperature import design_at_temperature, material_scaling
from reduced_order.studies.temperature import closed_form_drift, temperature_study

T_COLD, T_HOT = 233.15, 358.15  # -40 and 85 degC [K]


@pytest.fixture(scope="module")
def study(paper_design):
    """The paper device from -40 to 85 degC in steps of 5 degC."""
    return temperature_study(paper_design)


def _scalings(design, temperatures_k):
    return [material_scaling(design, t) for t in temperatures_k]


def test_mems_gyro_f_drive_follows_the_material(gyro_fmu, paper_design):
    """f_drive at 358.15 K against 298.15 K: -25 ... -40 ppm/K, and exactly sqrt(e s) of the
    reference's; the other calculated parameters with it."""
    from fmu_slave import initialized_slave

    values = {}
    for t in (298.15, 358.15, 300.0):
        fmu, vr = initialized_slave(gyro_fmu, f"g{t}", {"temperature": t})
        try:
            values[t] = dict(zip(("f_drive", "f_tilt", "f_bounce", "angular_gain"), fmu.getReal(
                [vr[n] for n in ("f_drive", "f_tilt", "f_bounce", "angular_gain")])))
        finally:
            fmu.terminate()
            fmu.freeInstance()
    tcf = (values[358.15]["f_drive"] / values[298.15]["f_drive"] - 1.0) / 60.0
    assert -40e-6 < tcf < -25e-6, tcf
    for t in (298.15, 358.15):
        s = material_scaling(paper_design, t)
        for name in ("f_drive", "f_tilt", "f_bounce"):
            assert values[t][name] == pytest.approx(values[300.0][name] * s.frequency_ratio,
                                                    rel=1e-12)
        assert values[t]["angular_gain"] == pytest.approx(values[300.0]["angular_gain"], rel=1e-9)


def test_mems_gyro_at_the_reference_is_todays_model(gyro_fmu, paper_design, paper_model):
    """At the reference temperature the model is the very model of the reference (the same
    object), and MemsGyro.fmu's default experiment is bit for bit the one with the material left
    at the reference (temperature 0, the switch "no Brownian forces")."""
    assert device_at_temperature(paper_model, paper_design, 300.0) is paper_model
    assert device_at_temperature(paper_model, paper_design, 0.0) is paper_model
    runs = [fmpy.simulate_fmu(str(gyro_fmu), start_values={"temperature": t,
                                                           "initial_theta_1": 1e-3,
                                                           "initial_theta_2": 1e-5})
            for t in (300.0, 0.0)]
    for name in runs[0].dtype.names:
        np.testing.assert_array_equal(runs[0][name], runs[1][name])


def test_nonlinearity_terms_do_not_change_under_the_similarity(paper_design):
    """The stretching terms are relative and angle-based: those of the design at 85 degC are
    those at the reference (the functions d, t, b to 1e-9)."""
    a = geometric_nonlinearity(paper_design)
    b = geometric_nonlinearity(design_at_temperature(paper_design, T_HOT))
    theta = np.linspace(1e-4, a.theta_max, 40)
    for fa, fb in zip(a.stiffening(theta), b.stiffening(theta)):
        np.testing.assert_allclose(fb, fa, rtol=1e-9)
    x = theta ** 2
    d = [np.polynomial.polynomial.polyval(x, g.polynomial_matrix()[0]) for g in (a, b)]
    np.testing.assert_allclose(d[1], d[0], rtol=1e-9)


def test_study_follows_the_closed_forms(study, paper_design):
    """Frequencies by sqrt(e s), the open-loop scale factor (fixed calibration) by
    1 / sqrt(e s), the force rebalance's by s^2 sqrt(e s), each to 1e-4 (sensor_figures reads the
    step at the end of its segment, where the tilt ring is below 1e-4 of the step);
    the slopes over the range within 0.1 ppm/K of the closed forms at T0 (the curvature);
    the symmetric device has no bias or quadrature at any temperature."""
    t = np.asarray(study.temperature_c) + CELSIUS_ZERO
    ref = study.reference
    for k, sc in enumerate(_scalings(paper_design, t)):
        e, s = sc.modulus_ratio, sc.length_ratio
        r = math.sqrt(e * s)
        assert study.f_drive_hz[k] / ref["f_drive_hz"] == pytest.approx(r, rel=1e-12)
        assert study.f_tilt_hz[k] / ref["f_tilt_hz"] == pytest.approx(r, rel=1e-12)
        assert study.lock_frequency_hz[k] / ref["lock_frequency_hz"] == pytest.approx(r, rel=1e-11)
        assert study.scale_factor_open_loop[k] / ref["scale_factor_open_loop"] == pytest.approx(
            1.0 / r, rel=1e-4)
        assert study.scale_factor_force_rebalance[k] / ref[
            "scale_factor_force_rebalance"] == pytest.approx(s * s * r, rel=1e-4)
    closed = closed_form_drift(paper_design)
    assert closed["scale_factor_open_loop_ppm_k"] == pytest.approx(30.7, abs=0.05)
    assert closed["scale_factor_force_rebalance_ppm_k"] == pytest.approx(-25.5, abs=0.05)
    for key, value in closed.items():
        assert study.coefficients[key] == pytest.approx(value, abs=0.1), key
    assert max(map(abs, study.bias_2_deg_h + study.quadrature_2_deg_h)) == 0.0


def test_study_shows_the_damping_bias_drift_with_the_q_law(paper_design):
    """Drive-tilt damping coupling: its bias -C_13 / g goes with the damping over the Coriolis
    gain, both per drive velocity, read through the fixed calibration: constant for n = 0 (to
    1e-9), and with Q (T0/T)^n the reference's bias times (T/T0)^n to the tilt's own damping
    squared, (w_D w_T / (Q (w_T^2 - w_D^2)))^2 (which the calibration's Re S does not
    follow)."""
    for n in (0.0, 1.0):
        design = paper_design.replace(q_temperature_exponent=n)
        st = temperature_study(design, start_c=-40.0, stop_c=85.0, step_c=62.5,
                               damping_coupling=(0.0, 0.01))
        t = np.asarray(st.temperature_c) + CELSIUS_ZERO
        bias = np.asarray(st.bias_2_deg_h)
        assert abs(st.reference["bias_2_deg_h"]) > 1.0
        fd, ft = st.reference["f_drive_hz"], st.reference["f_tilt_hz"]
        second = (fd * ft / (design.Q_tilt * (ft * ft - fd * fd))) ** 2
        np.testing.assert_allclose(bias, st.reference["bias_2_deg_h"] * (t / 300.0) ** n,
                                   rtol=1e-9 if n == 0.0 else second)


def _sensor(sensor_fmu, name, start):
    from fmu_slave import initialized_slave

    return initialized_slave(sensor_fmu, name, start)


@pytest.mark.parametrize("mode", [0, 1], ids=["open_loop", "force_rebalance"])
def test_gyro_sensor_under_a_temperature_ramp_drifts_as_the_study(sensor_fmu, study, mode):
    """rate_2 = 1 rad/s, die_temperature ramped from -40 to 85 degC over 20 s (10 ms steps, noise
    off): rate_2_est follows the study's scale factor at the input's temperature within
    |TCF| (SENSOR_TEMPERATURE_STEP + dT/dt tau): the model is held up to 0.1 K from the input,
    and the output lags the model by the slowest time constant of the sensor, tau = 2 Q / w_D
    (21.7 ms), after the first five of them."""
    h, t_end = 1e-2, 20.0
    n = int(round(t_end / h))
    key = "scale_factor_force_rebalance" if mode else "scale_factor_open_loop"
    fmu, vr = _sensor(sensor_fmu, f"ramp{mode}", {"noise_enabled": False,
                                                   "force_rebalance": mode,
                                                   "die_temperature": T_COLD})
    temps = T_COLD + (T_HOT - T_COLD) * np.arange(n) / n
    out = np.empty(n)
    try:
        for k in range(n):
            fmu.setReal([vr["rate_2"], vr["die_temperature"]], [1.0, temps[k]])
            fmu.doStep(k * h, h)
            out[k] = fmu.getReal([vr["rate_2_est"]])[0]
    finally:
        fmu.terminate()
        fmu.freeInstance()
    expected = np.interp(temps, np.asarray(study.temperature_c) + CELSIUS_ZERO,
                         np.asarray(getattr(study, key)))
    tau = 2.0 * 1000.0 / (2.0 * math.pi * study.reference["f_drive_hz"])  # Q_drive = Q_tilt
    rate = (T_HOT - T_COLD) / t_end
    tolerance = abs(study.coefficients[f"{key}_ppm_k"]) * 1e-6 * (SENSOR_TEMPERATURE_STEP
                                                                 + rate * tau)
    settled = np.arange(n) * h >= 5.0 * tau
    error = out[settled] / expected[settled] - 1.0
    assert np.max(np.abs(error)) < tolerance, (np.max(np.abs(error)), tolerance)
    drift = out[-1] / out[int(5 * tau / h)] - 1.0  # the drift itself is far above the tolerance
    assert abs(drift) > 100 * tolerance


def test_gyro_sensor_state_and_discard_undo_a_rebuild(sensor_fmu):
    """Noise on: a saved state restores the model temperature (the trajectory through rebuilds
    repeats bit for bit), and a discarded step takes its rebuild back."""
    fmu, vr = _sensor(sensor_fmu, "restore", {})
    out = [vr["rate_2_est"], vr["quadrature_3_est"], vr["drive_amplitude"]]

    def run(k0, n, temperature):
        values = []
        for k in range(k0, k0 + n):
            fmu.setReal([vr["rate_2"], vr["die_temperature"]], [0.3 * (k % 2),
                                                                temperature(k)])
            fmu.doStep(k * 1e-3, 1e-3)
            values.append(fmu.getReal(out))
        return values

    try:
        run(0, 5, lambda k: 300.0)
        state = fmu.getFMUstate()
        ramp = run(5, 10, lambda k: 300.0 + 0.3 * k)  # a rebuild at every step
        fmu.setFMUstate(state)
        assert run(5, 10, lambda k: 300.0 + 0.3 * k) == ramp
        fmu.setFMUstate(state)  # back at 300 K: the model of 300 K again
        held = run(5, 3, lambda k: 300.0)
        fmu.setFMUstate(state)
        assert run(5, 3, lambda k: 300.0) == held
        fmu.freeFMUstate(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()

    from fmu_src.gyro_sensor_slave import GyroSensor

    slave = GyroSensor(instance_name="discard")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    slave.do_step(0.0, 1e-3)
    sensor, x = slave._stepper.sensor, slave._x.copy()
    slave._u[3] = 320.0
    assert slave.advance(1e-3, 1e-3)
    assert slave._model_temperature == 320.0 and slave._stepper.sensor is not sensor
    slave.discard_step()
    assert slave._model_temperature == 300.0 and slave._stepper.sensor is sensor
    np.testing.assert_array_equal(slave._x, x)
