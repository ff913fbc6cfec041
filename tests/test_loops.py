"""Loop designs and the electronics algorithms they are implemented with."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.signal

from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.loops import (
    butterworth_filter,
    design_agc,
    design_electronics,
    design_force_rebalance,
    design_pll,
    design_sense_filter,
    drive_envelope,
    margins,
    pade_delay,
)
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.models.baseband import coriolis_response, drive_baseband
from reduced_order.models.electronics import (
    DriveElectronics,
    SenseElectronics,
    ZohFilter,
    butterworth_ss,
)

MODEL = symmetric_modal_model(preset("paper"))
F_D = float(MODEL.natural_frequencies_hz[0])
W_D = 2 * math.pi * F_D
TAU_D = 2 * MODEL.mass[0] / MODEL.damping[0]


@pytest.fixture(scope="module")
def design():
    return design_electronics(MODEL)


def gain(sys, f_hz):
    response = control.frequency_response(sys, [2 * math.pi * f_hz])
    return complex(np.asarray(response.complex).ravel()[0])


# ----------------------------------------------------------------------------- building blocks
@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 8])
def test_butterworth_implementations_agree_with_scipy(order):
    fc = 250.0
    b, a = scipy.signal.butter(order, 2 * math.pi * fc, analog=True)
    f = np.array([1.0, 50.0, 250.0, 1000.0, 29400.0])
    _, H = scipy.signal.freqs(b, a, 2 * math.pi * f)
    A, B, C = butterworth_ss(order, fc)
    He = np.array([C @ np.linalg.solve(2j * math.pi * x * np.eye(order) - A, B) for x in f])
    Hc = np.array([gain(butterworth_filter(order, fc), x) for x in f])
    np.testing.assert_allclose(He, H, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(Hc, H, rtol=1e-9, atol=1e-14)
    assert abs(He[2]) == pytest.approx(1 / math.sqrt(2), rel=1e-12)


def test_zoh_filter_is_exact_for_held_inputs():
    A, B, C = butterworth_ss(4, 1000.0)
    filt = ZohFilter(A, B, C)
    h = 3e-5
    phiT, gam = filt.matrices(h)
    # DC gain of the discrete filter is exactly 1, and the step response matches python-control
    x = np.zeros(4)
    ys = []
    for _ in range(400):
        x = x @ phiT + gam
        ys.append(C @ x)
    t = h * np.arange(0, 401)
    ref = np.asarray(control.step_response(control.ss(A, B.reshape(-1, 1), C.reshape(1, -1), 0), t)
                     .outputs).ravel()
    np.testing.assert_allclose(ys, ref[1:], atol=1e-12)
    assert filt.matrices(h)[0] is phiT  # cached


def test_pade_delay_and_margins_of_known_loop():
    D = pade_delay(1e-3)
    assert abs(gain(D, 10.0)) == pytest.approx(1.0, rel=1e-12)
    assert float(np.real(gain(D, 0.0))) == pytest.approx(1.0)
    # L = wc/s e^{-sT}: phase margin 90 deg - wc T, gain margin pi/(2 wc T)
    wc, T = 2 * math.pi * 100.0, 2e-4
    L = control.ss([[0.0]], [[1.0]], [[wc]], [[0.0]]) * pade_delay(T)
    m = margins(L)
    assert m["crossover_hz"] == pytest.approx(100.0, rel=1e-6)
    assert m["phase_margin_deg"] == pytest.approx(90 - math.degrees(wc * T), abs=0.05)


def test_drive_envelope_is_dominant_part_of_exact_baseband():
    env = drive_envelope(MODEL)
    exact = control.ss(drive_baseband(MODEL)[["theta_1_Q"], ["torque_1_I"]])
    assert float(np.real(gain(env, 0.0))) == pytest.approx(1.0 / (W_D * MODEL.damping[0]), rel=1e-6)
    assert -1.0 / float(env.A[0, 0]) == pytest.approx(TAU_D, rel=1e-9)
    for f in (1.0, 10.0, 100.0, 1000.0):
        assert gain(env, f) == pytest.approx(gain(exact, f), rel=2e-3)


# ----------------------------------------------------------------------------- designs
def test_default_designs_have_healthy_margins(design):
    for loop, target in ((design.pll, 300.0), (design.agc, 150.0), (design.force_rebalance, 40.0)):
        m = loop.margins
        assert m["crossover_hz"] == pytest.approx(target, rel=1e-3), loop.name
        assert m["phase_margin_deg"] > 55.0, loop.name
        assert m["gain_margin_db"] > 10.0, loop.name
        assert 0.5 < m["stability_margin"] <= 1.0, loop.name
        assert np.all(np.real(control.poles(loop.closed_loop)) < 0), loop.name
    assert np.all(np.real(control.poles(design.force_rebalance.full_closed_loop)) < 0)


def test_agc_prediction_consistent_with_first_order_loop(design):
    agc = design.agc
    wc = 2 * math.pi * 150.0
    ts = agc.predictions["settling_time_s"]
    # pole-zero cancellation: the loop is ~wc/s below the filter, 1 % settling ~ ln(100)/wc
    # (somewhat faster for the true amplitude, which leads the filtered feedback)
    assert ts == pytest.approx(math.log(100) / wc, rel=0.25)
    assert agc.predictions["overshoot_percent"] < 1.0
    assert agc.gains["agc_ki"] / agc.gains["agc_kp"] == pytest.approx(1 / TAU_D, rel=1e-9)
    steady = DRIVE_AMPLITUDE * MODEL.damping[0] * W_D
    assert agc.predictions["steady_torque"] == pytest.approx(steady, rel=1e-6)
    # the linear start-up never reaches the torque limit
    assert agc.predictions["initial_torque"] < 0.5 * agc.gains["torque_limit"]


def test_pll_design(design):
    pll = design.pll
    assert pll.predictions["envelope_time_constant_s"] == pytest.approx(TAU_D, rel=1e-12)
    assert pll.gains["pll_ki"] / pll.gains["pll_kp"] == pytest.approx(2 * math.pi * 60.0, rel=1e-9)
    # type-1 loop on the NCO frequency: it follows the resonance with unit DC gain
    assert float(np.real(gain(pll.closed_loop, 0.0))) == pytest.approx(1.0, rel=1e-9)
    # pinned to the design's values (529.31 Hz, 7.597 ms), deterministic outputs of the linear
    # design: the bandwidth is control.bandwidth's root of |T| = -3 dB (converged far below
    # 1e-6); the lock time is read on a 20001-point grid over 40 / (2 pi 60 Hz) = 106 ms, so
    # it is known to one sample, 5.3 us = 7e-4 of it. (The closed-loop co-simulation checks
    # the drive settling against these predictions, test_closed_loop.)
    assert pll.predictions["closed_loop_bandwidth_hz"] == pytest.approx(529.314, rel=1e-5)
    ts_grid = 40.0 / (2 * math.pi * 60.0) / 20000
    assert pll.predictions["lock_time_s"] == pytest.approx(7.597e-3, abs=ts_grid)


def test_sense_filter_and_open_loop_path(design):
    sf = design.sense_filter
    p = sf.predictions
    assert p["attenuation_2f_db"] < -140.0  # demodulation ripple at 2 f_drive
    assert p["attenuation_split_db"] < -50.0  # baseband tilt resonance at the mode split
    assert p["scale_factor"] == pytest.approx(1.0, rel=1e-9)
    assert p["mechanical_scale_factor"] == pytest.approx(
        coriolis_response(MODEL, DRIVE_AMPLITUDE).real)
    # 0.975 urad of tilt per rad/s at a drive amplitude of 0.01 rad, linear in the amplitude
    assert p["mechanical_scale_factor"] == pytest.approx(0.975e-6 * DRIVE_AMPLITUDE / 0.01,
                                                         rel=2e-3)
    # the mechanics is flat well below the mode split: the bandwidth is the filter's, slightly
    # raised by the mechanical response's rise towards the 1550 Hz split (+3.0 Hz = 1.2 %).
    # Pinned to the design value 253.014 Hz (control.bandwidth root, deterministic: 1e-5)
    assert p["bandwidth_hz"] == pytest.approx(253.014, rel=1e-5)
    assert p["filter_bandwidth_hz"] == 250.0
    for ax in ("rate_2", "rate_3"):
        assert sf.axes[ax]["bandwidth_hz"] == pytest.approx(p["bandwidth_hz"], rel=1e-9)
        assert sf.axes[ax]["scale_factor"] == pytest.approx(1.0, rel=1e-9)


def test_force_rebalance_design(design):
    fr = design.force_rebalance
    g = fr.gains
    assert g["rebalance_scale_factor"] == pytest.approx(MODEL.g * DRIVE_AMPLITUDE * W_D,
                                                           rel=1e-12)
    assert g["fr_kp"] == 0.0 and g["fr_ki"] > 0
    for ax in ("rate_2", "rate_3"):
        a = fr.axes[ax]
        assert a["scale_factor"] == pytest.approx(1.0, rel=1e-9)
        assert abs(a["cross_axis_dc"]) < 1e-9
        # pinned to the design's closed-loop rate -> estimate bandwidth, 80.368 Hz (a
        # control.bandwidth root of the linear loop, deterministic: 1e-5); both axes of the
        # symmetric device are the same loop to rounding
        assert a["bandwidth_hz"] == pytest.approx(80.368, rel=1e-5)
        assert a["bandwidth_hz"] == pytest.approx(fr.axes["rate_2"]["bandwidth_hz"], rel=1e-12)
    # a 1 rad/s rate needs a rebalance torque well inside the limit
    assert g["rebalance_scale_factor"] < 0.1 * g["torque_limit"]


def test_designs_adapt_to_other_choices():
    h = MODEL.communication_step(16)
    assert h == pytest.approx(1 / (16 * F_D))
    pll = design_pll(MODEL, 200.0, step=h)
    agc = design_agc(MODEL, 0.005, 80.0, step=h)
    fr = design_force_rebalance(MODEL, 0.005, 20.0, zero_ratio=3.0, lpf_order=3,
                                lpf_cutoff_hz=150.0, step=h)
    sf = design_sense_filter(MODEL, 0.005, order=3, cutoff_hz=150.0)
    for loop in (pll, agc, fr):
        assert loop.margins["phase_margin_deg"] > 45.0
        assert loop.margins["gain_margin_db"] > 6.0
    assert fr.gains["fr_kp"] > 0
    assert agc.predictions["settling_time_s"] > 0.006  # slower loop, longer settling
    assert sf.predictions["mechanical_scale_factor"] == pytest.approx(
        coriolis_response(MODEL, 0.005).real)
    # the 150 Hz third-order filter, raised 0.5 % by the mechanics' rise (less than the
    # 1.2 % at 250 Hz); design value 150.783 Hz (control.bandwidth root, deterministic: 1e-5)
    assert sf.predictions["bandwidth_hz"] == pytest.approx(150.783, rel=1e-5)


def test_electronics_parameters_from_design(design):
    dp = design.drive_parameters()
    sp = design.sense_parameters(True)
    assert dp["f_center"] == pytest.approx(F_D)
    assert sp["force_rebalance"] == 1
    d = DriveElectronics.from_parameters(dp)
    s = SenseElectronics.from_parameters(sp)
    assert d.parameters()["pll_kp"] == dp["pll_kp"] and s.parameters()["fr_ki"] == sp["fr_ki"]
    # JSON-ready report
    import json

    json.dumps(design.to_dict(), default=float)


# ----------------------------------------------------------------------------- electronics
def _drive_free(**over):
    p = dict(f_center=F_D, amplitude_setpoint=0.01, pll_kp=0.0, pll_ki=0.0, agc_kp=0.0,
             agc_ki=0.0, torque_limit=1e-9, lpf_cutoff=2500.0, lpf_order=4)
    p.update(over)
    return DriveElectronics(**p)


def test_drive_demodulator_measures_amplitude_and_phase():
    d = _drive_free()
    h = 1 / (32 * F_D)
    a, e = 3e-3, 0.3
    for k in range(3000):  # NCO free-running at f_center (no PLL), theta_1 = a sin(phi + e)
        d.step(h, a * math.sin(W_D * k * h + e))
    y = dict(zip(("torque_1", "ref_cos", "ref_sin", "f_est", "amplitude_est", "phase_error",
                  "torque_amplitude"), d.outputs))
    assert y["amplitude_est"] == pytest.approx(a, rel=1e-4)
    assert y["phase_error"] == pytest.approx(e, abs=1e-4)
    assert y["f_est"] == F_D
    phi = W_D * 3000 * h
    assert y["ref_cos"] == pytest.approx(math.cos(phi), abs=1e-9)


def test_drive_torque_staircase_has_the_intended_fundamental():
    """ZOH compensation: the held torque samples' fundamental is u cos(phi(t))."""
    d = _drive_free(agc_kp=1e-9)  # constant torque amplitude u = agc_kp * setpoint (amplitude 0)
    n = 32
    h = 1 / (n * F_D)
    d.step(h, 0.0)  # the outputs before the first step cannot know h (no compensation yet)
    samples = []
    for _ in range(n):
        samples.append(d.outputs[0])
        d.step(h, 0.0)
    phi0 = W_D * h
    u = 1e-9 * 0.01
    # fundamental of the staircase held over [kh, (k+1)h]: c1 = (2/T) int torque cos(w t) dt
    k = np.arange(n)
    T = n * h
    a, b = phi0 + W_D * k * h, phi0 + W_D * (k + 1) * h
    c = np.sum(samples * (np.sin(b) - np.sin(a))) / W_D * 2 / T
    s = np.sum(samples * (np.cos(a) - np.cos(b))) / W_D * 2 / T
    assert c == pytest.approx(u, rel=1e-9)
    assert abs(s) < 1e-9 * u


def test_agc_anti_windup_and_limit():
    d = _drive_free(agc_kp=1e-8, agc_ki=1e-5, torque_limit=2e-12)
    h = 1 / (32 * F_D)
    for _ in range(2000):  # no response: the amplitude error stays at the setpoint
        d.step(h, 0.0)
    assert d.outputs[6] == pytest.approx(2e-12)
    assert d.state[2] <= 2e-12  # the integrator did not wind up beyond the limit


def test_sense_open_loop_rate_and_quadrature_from_synthetic_tilt():
    sf = 1e-6
    s = SenseElectronics(scale_factor=sf, rebalance_scale_factor=3e-14, lpf_cutoff=250.0)
    h = 1 / (32 * F_D)
    for k in range(20000):
        phi = W_D * k * h
        c, si = math.cos(phi), math.sin(phi)
        th3 = 2e-6 * c + 1e-7 * si  # rate_2 = +2 rad/s, quadrature 0.1 rad/s
        th2 = -0.5e-6 * c  # rate_3 = +0.5 rad/s
        s.step(h, th2, th3, c, si, F_D)
    y = dict(zip(("rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est", "torque_2",
                  "torque_3", "theta_2_I", "theta_2_Q", "theta_3_I", "theta_3_Q"), s.outputs))
    assert y["rate_2_est"] == pytest.approx(2.0, rel=1e-5)
    assert y["rate_3_est"] == pytest.approx(0.5, rel=1e-5)
    assert y["quadrature_2_est"] == pytest.approx(0.1, rel=1e-4)
    assert y["theta_3_I"] == pytest.approx(2e-6, rel=1e-5)
    assert y["torque_2"] == y["torque_3"] == 0.0


@pytest.mark.parametrize("cls, name, value", [
    (DriveElectronics, "amplitude_setpoint", -0.01), (DriveElectronics, "lpf_cutoff", 0.0),
    (DriveElectronics, "pll_kp", float("nan")), (DriveElectronics, "lpf_order", 9),
    (SenseElectronics, "scale_factor", 0.0), (SenseElectronics, "force_rebalance", 2),
    (SenseElectronics, "fr_ki", -1e300),
])
def test_electronics_reject_bad_parameters_naming_them(design, cls, name, value):
    params = design.drive_parameters() if cls is DriveElectronics else design.sense_parameters()
    params[name] = value
    with pytest.raises(ValueError, match=f"'{name}'"):
        cls.from_parameters(params)


def test_a_drive_too_slow_for_the_demodulators_is_refused_naming_the_limit(paper_design):
    """A drive resonance below twice the drive low-pass cut-off: no design, a named reason."""
    from dataclasses import replace

    from reduced_order.analysis.loops import CARRIER_TO_CUTOFF, design_electronics

    slow = symmetric_modal_model(replace(paper_design, tether_width=1e-8))
    f = float(slow.natural_frequencies_hz[0])
    assert f < CARRIER_TO_CUTOFF * 2500.0
    with pytest.raises(ValueError, match=r"drive resonance \(4\.8\d Hz\) is too low .* drive "
                                         r"low-pass cut-off \(2500 Hz\)"):
        design_electronics(slow)
