"""Rates sampled by a host: GyroSensor.fmu fed the samples of a smooth motion at a system
simulator's step reads that motion, not the ring of a rate step at every sample; true rate
steps (``rate_step_kick``) ring as the exact impulse; input derivatives make the rate linear
over the step."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmu_slave import initialized_slave

OUT = ("rate_2_est", "rate_3_est")


def run(fmu_path, rate_2, h: float, t_end: float, start: dict | None = None,
        rate_2_dot=None) -> tuple[np.ndarray, np.ndarray]:
    """``(t, [rate_2_est, rate_3_est])`` after each step of GyroSensor.fmu, noise off, with the
    sample ``rate_2(t)`` (and its derivative ``rate_2_dot(t)``, if given) at each step start."""
    fmu, vr = initialized_slave(fmu_path, "sampled", {"noise_enabled": 0, **(start or {})})
    n = int(round(t_end / h))
    out = np.empty((n, 2))
    try:
        for k in range(n):
            t = k * h
            fmu.setReal([vr["rate_2"]], [rate_2(t)])
            if rate_2_dot is not None:
                fmu.setRealInputDerivatives([vr["rate_2"]], [1], [rate_2_dot(t)])
            fmu.doStep(t, h)
            out[k] = fmu.getReal([vr[name] for name in OUT])
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return h * np.arange(1, n + 1), out


SINE_HZ = 50.0


def sine(t: float) -> float:
    """The 50 Hz, 1 rad/s sine [rad/s]."""
    return math.sin(2 * math.pi * SINE_HZ * t)


@pytest.fixture(scope="module")
def sine_reference(sensor_fmu) -> tuple[np.ndarray, np.ndarray]:
    """The sine sampled at 10 us: the smooth motion's own response."""
    return run(sensor_fmu, sine, 1e-5, 0.2)


def ramp(duration: float):
    """0 -> 1 rad/s linearly over ``duration`` [s], then held."""
    return lambda t: min(t / duration, 1.0)


@pytest.mark.parametrize(("duration", "h", "bound"), [(0.1, 1e-3, 1e-3), (0.01, 1e-3, 5e-3),
                                                      (0.05, 1e-2, 5e-3)])
def test_a_sampled_ramp_does_not_ring_the_other_axis(sensor_fmu, duration, h, bound):
    """A 0 -> 1 rad/s ramp on rate_2 sampled at the host's step: |rate_3_est| stays below the
    bound (measured 3.3e-4, 3.4e-3, 3.4e-6; the ramp's start and end, steps of the angular
    acceleration, ring it). Read as true rate steps the same samples ring it 30 to 500 times
    more (3.1e-2, 0.31, 1.6e-3)."""
    _, smooth = run(sensor_fmu, ramp(duration), h, 0.3)
    _, kicked = run(sensor_fmu, ramp(duration), h, 0.3, {"rate_step_kick": 1})
    assert np.max(np.abs(smooth[:, 1])) <= bound
    assert np.max(np.abs(kicked[:, 1])) > 9.0 * np.max(np.abs(smooth[:, 1]))
    assert smooth[-1, 0] == pytest.approx(1.0, abs=1e-3)  # the rate is read


def test_a_sampled_sine_reads_the_held_rate(sensor_fmu, sine_reference):
    """A 50 Hz, 1 rad/s sine on rate_2 at 1 ms: rate_2_est is the 10 us run delayed by h / 2
    (the host's hold) within 0.02 rad/s (measured 4.7e-3; undelayed 0.155, the hold's lag);
    |rate_3_est| <= 1e-2 rad/s once the sine's start has rung down (measured 3.0e-3: the
    acceleration constant over each step). The start itself, where the sine's acceleration
    switches on at t = 0, rings 1.06e-2 at 1 ms against 9.0e-3 in the 10 us run of the same
    motion: the 1 ms run is held within 1.25 times that."""
    h = 1e-3
    t, y = run(sensor_fmu, sine, h, 0.2)
    t_ref, y_ref = sine_reference
    late = t >= 0.05
    delayed = np.interp(t - h / 2, t_ref, y_ref[:, 0])
    assert np.max(np.abs(y[late, 0] - delayed[late])) < 0.02
    assert np.max(np.abs(y[late, 0] - np.interp(t, t_ref, y_ref[:, 0])[late])) > 0.1
    assert np.max(np.abs(y[t >= 0.03, 1])) <= 1e-2
    assert np.max(np.abs(y[:, 1])) <= 1.25 * np.max(np.abs(y_ref[:, 1]))


def test_input_derivatives_make_the_rate_linear_over_the_step(sensor_fmu, sine_reference):
    """The same sine with its derivative set for each step (fmi2SetRealInputDerivatives):
    rate_2_est follows the 10 us run without the hold's lag, within 0.02 rad/s (measured 0.016:
    second order in h; held: 0.155), and the other axis stays below 5e-3 (measured 3.1e-3)."""
    w = 2 * math.pi * SINE_HZ
    t, y = run(sensor_fmu, sine, 1e-3, 0.2, rate_2_dot=lambda t: w * math.cos(w * t))
    t_ref, y_ref = sine_reference
    late = t >= 0.05
    assert np.max(np.abs(y[late, 0] - np.interp(t, t_ref, y_ref[:, 0])[late])) < 0.02
    assert np.max(np.abs(y[:, 1])) < 5e-3


def test_true_rate_steps_ring_as_the_exact_impulse(sensor_fmu):
    """``rate_step_kick``: a 1 rad/s step of rate_2 at 1 ms steps rings rate_3_est (measured
    3.3 rad/s at its peak) as the limit of a short acceleration: the default sampling at a 1 us
    step (the acceleration spread over 1 us, centred 0.5 us after the step, a factor
    sinc(w_T h / 2) = 0.9996 from the impulse) gives the same ring within 1 % of its peak."""
    step = lambda t: 1.0 if t >= 0.02 - 1e-12 else 0.0  # noqa: E731
    t, y = run(sensor_fmu, step, 1e-3, 0.05, {"rate_step_kick": 1})
    t_ref, y_ref = run(sensor_fmu, step, 1e-6, 0.05)
    ring = np.max(np.abs(y[:, 1]))
    assert ring > 1.0
    reference = np.interp(t + 0.5e-6, t_ref, y_ref[:, 1])
    assert np.max(np.abs(y[:, 1] - reference)) < 0.01 * ring


def test_input_derivatives_are_checked(sensor_fmu):
    """Derivatives only of the rate inputs, of order 1, finite: anything else is fmi2Error and
    changes nothing."""
    fmu, vr = initialized_slave(sensor_fmu, "derivatives", {"noise_enabled": 0})
    try:
        for refs, order, value in (([vr["rate_2"]], 2, 1.0), ([vr["rate_2_est"]], 1, 1.0),
                                   ([vr["lpf_cutoff"]], 1, 1.0), ([vr["rate_3"]], 1, math.nan)):
            with pytest.raises(FMICallException):
                fmu.setRealInputDerivatives(refs, [order], [value])
        fmu.setRealInputDerivatives([vr["rate_1"], vr["rate_3"]], [1, 1], [0.0, 0.0])
        fmu.doStep(0.0, 1e-3)
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_mems_gyro_with_input_derivatives_follows_the_linear_rate(gyro_fmu):
    """MemsGyro.fmu, the drive ringing freely, rate_2 = 5 rad/s + 2e3 rad/s^2 t given as samples
    and derivatives: against the tight integration of the continuous equations (the Coriolis
    terms at the rate of each instant, the inertial torque -b_T W'), the error is second order
    in the step (the Coriolis terms at the step's mean rate; measured 1.5e-6 of each
    coordinate's amplitude at T_drive / 32, 4 times less at T_drive / 64). The samples alone
    start the acceleration a step late (no previous sample at the first step) and hold the rate:
    0.22 off (the tilt about E2, driven by that acceleration alone)."""
    from scipy.integrate import solve_ivp

    from reduced_order import preset, symmetric_modal_model

    model = symmetric_modal_model(preset("paper"))
    w0, slope, t_end = 5.0, 2e3, 300 / (32 * model.natural_frequencies_hz[0])
    names = ["theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot"]
    A0, B = model.state_matrices()
    dA = model.state_matrices((0.0, 1.0, 0.0))[0] - A0
    torque = np.zeros(5)
    torque[1] = -model.inertial_participation[1] * slope

    def error(per_period: int, derivatives: bool) -> float:
        h = 1.0 / (per_period * model.natural_frequencies_hz[0])
        n = int(round(t_end / h))
        fmu, vr = initialized_slave(gyro_fmu, "derivatives", {"initial_theta_1": 1e-3})
        out = []
        try:
            for k in range(n):
                fmu.setReal([vr["rate_2"]], [w0 + slope * k * h])
                if derivatives:
                    fmu.setRealInputDerivatives([vr["rate_2"]], [1], [slope])
                fmu.doStep(k * h, h)
                out.append(fmu.getReal([vr[name] for name in names]))
        finally:
            fmu.terminate()
            fmu.freeInstance()
        sol = solve_ivp(lambda t, x: (A0 + (w0 + slope * t) * dA) @ x + B @ torque,
                        (0.0, n * h), np.r_[1e-3, np.zeros(7)], method="DOP853",
                        t_eval=h * np.arange(1, n + 1), rtol=1e-12, atol=1e-20)
        ref = sol.y[[0, 1, 2, 4, 5, 6]].T
        return float(np.max(np.abs(np.array(out) - ref) / np.max(np.abs(ref), axis=0)))

    coarse, fine = error(32, True), error(64, True)
    assert coarse < 1e-5
    assert 3.0 < coarse / fine < 5.0  # second order
    assert error(32, False) > 1e4 * coarse
