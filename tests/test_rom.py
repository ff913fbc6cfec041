"""Physics checks of the reduced-order model and its python-control analysis.

Each test compares a simulation or an eigenvalue computation with an independent prediction:
the modal analysis, the closed-form gyroscopic two-mode problem, energy conservation, the
closed-form Coriolis response, and the baseband model of the sense path.
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
import strict_json

from reduced_order import modal_analysis, modal_model_from_analysis
from reduced_order.analysis.plots import bode_plots
from reduced_order.analysis.responses import (
    demodulate,
    drive_frequency,
    drive_response,
    gyroscopic_pair_hz,
    gyroscopic_shift_hz,
    held_drive_system,
    mechanical_scale_factor,
    mode_split_hz,
    sense_bandwidth_hz,
    sense_minus_3db_hz,
    sense_response,
)
from reduced_order.analysis.summary import rom_summary
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.models.baseband import sense_baseband
from reduced_order.models.statespace import gyro_lti, gyro_nonlinear
from system_examples.cli import main as cli_main
from system_examples.cli.rom_commands import parse_rates

A_DRIVE = DRIVE_AMPLITUDE
PTS_PER_CYCLE = 16


def _grid(model, duration, pts=PTS_PER_CYCLE):
    """Time grid with ``pts`` samples per drive period."""
    dt = 1.0 / (model.natural_frequencies_hz[0] * pts)
    return np.arange(0.0, duration, dt)


def _closed_form_S(model, design, a=A_DRIVE):
    """Closed form (g/M_T) w_D a / (w_T^2 - w_D^2 + j w_T w_D / Q_T), per rad/s."""
    wD, wT = 2 * np.pi * model.natural_frequencies_hz[:2]
    return (model.g / model.mass[1]) * wD * a / (wT**2 - wD**2 + 1j * wT * wD / design.Q_tilt)


def _steady_complex_amplitude(t, y, w, cycles=20):
    """Least-squares ``y ~ Re(S e^{jwt})`` over the last ``cycles`` carrier periods."""
    sel = t >= t[-1] - cycles * 2 * np.pi / w
    X = np.column_stack([np.cos(w * t[sel]), np.sin(w * t[sel])])
    (c, s), *_ = np.linalg.lstsq(X, y[sel], rcond=None)
    return complex(c, -s)


# --------------------------------------------------------------------------- poles


def test_zero_rate_poles_are_modal_frequencies_with_design_q(paper_design):
    d = paper_design.replace(Q_drive=500.0, Q_tilt=2000.0, Q_bounce=800.0)
    analysis = modal_analysis(d, n_modes=1)
    model = modal_model_from_analysis(analysis)
    expected = []
    for name, Q in (("drive", 500.0), ("tilt", 2000.0), ("tilt", 2000.0), ("bounce", 800.0)):
        w = 2 * np.pi * analysis.first(name).frequency_hz
        zeta = 1.0 / (2.0 * Q)
        for sign in (1.0, -1.0):
            expected.append(complex(-zeta * w, sign * w * math.sqrt(1.0 - zeta**2)))
    expected = np.array(sorted(expected, key=lambda z: (z.imag, z.real)))
    poles = np.array(sorted(control.poles(gyro_lti(model)), key=lambda z: (z.imag, z.real)))
    assert np.max(np.abs(poles - expected) / np.abs(expected)) < 1e-10
    # decay rate over frequency gives back each Q
    Q_of_pole = np.abs(poles) / (-2.0 * poles.real)
    assert np.allclose(sorted(set(np.round(Q_of_pole, 6))), [500.0, 800.0, 2000.0], rtol=1e-9)


@pytest.mark.parametrize("axis", [2, 3])
def test_rate_shifts_drive_and_tilt_poles_as_gyroscopic_coupling_predicts(paper_model, axis):
    """A rate about E3 couples drive and tilt-2 with g (E2: drive and tilt-3); they repel."""
    f0 = paper_model.natural_frequencies_hz
    p0 = control.poles(gyro_lti(paper_model)) / (2 * np.pi)
    p0 = np.sort(p0.imag[p0.imag > 0])  # damped zero-rate poles [Hz]
    undamped = dataclasses.replace(paper_model, damping_matrix=np.zeros((4, 4)))
    split = f0[1] - f0[0]
    for W in (30.0, 100.0, 300.0, 1000.0, 3000.0):
        rates = np.zeros(3)
        rates[axis - 1] = W
        fD, fT = gyroscopic_pair_hz(paper_model, W)  # closed form, undamped 2-dof problem
        # undamped LTI: eigenvalues exactly the closed form
        pu = control.poles(gyro_lti(undamped, rates)) / (2 * np.pi)
        assert np.max(np.abs(pu.real)) < 1e-9 * np.max(np.abs(pu))  # conservative: on the axis
        pu = np.sort(pu.imag[pu.imag > 0])  # drive, tilt (uncoupled), tilt (coupled), bounce
        assert abs(pu[0] - fD) < 1e-9 * fD
        assert abs(pu[2] - fT) < 1e-9 * fT
        assert abs(pu[1] - f0[1]) < 1e-9 * f0[1]  # the other tilt mode is untouched
        # damped LTI (Q = 1000): the shifts of the damped poles are the undamped closed form's
        p = control.poles(gyro_lti(paper_model, rates))
        p = np.sort(p.imag[p.imag > 0]) / (2 * np.pi)
        shift_D, shift_T = p[0] - p0[0], p[2] - p0[2]
        assert shift_D < 0.0 < shift_T
        assert shift_D == pytest.approx(fD - f0[0], rel=1e-5)
        assert shift_T == pytest.approx(fT - f0[1], rel=1e-5)
        assert abs(p[1] - p0[1]) < 1e-9 * f0[1]
        # second-order perturbation: accurate to O((shift / split))
        eD, eT = gyroscopic_shift_hz(paper_model, W)
        tol = 3.0 * abs(fT - fD - split) / split + 1e-9
        assert eD == pytest.approx(fD - f0[0], rel=tol)
        assert eT == pytest.approx(fT - f0[1], rel=tol)
    # at 1000 rad/s the drive drops by 7.72 Hz (perturbation estimate 7.76 Hz), tilt rises 8.6 Hz
    assert gyroscopic_pair_hz(paper_model, 1000.0)[0] - f0[0] == pytest.approx(-7.72, abs=0.005)
    assert gyroscopic_shift_hz(paper_model, 1000.0)[0] == pytest.approx(-7.76, abs=0.005)


# ------------------------------------------------------- nonlinear system vs LTI


def test_nonlinear_system_at_constant_rate_equals_lti(paper_model):
    rates = np.array([30.0, 100.0, -70.0])  # all three couplings active
    lti, x0 = held_drive_system(paper_model, A_DRIVE, rates)
    nl, x0n = held_drive_system(paper_model, A_DRIVE, None)
    assert np.array_equal(x0, x0n)
    x0 = x0.copy()
    x0[1], x0[6], x0[3] = 2e-4, -5.0, 1e-9  # tilt-2 angle, tilt-3 rate, bounce offset
    t = _grid(paper_model, 1.0e-3, pts=32)
    r_lin = control.forced_response(lti, t, np.zeros((lti.ninputs, t.size)), X0=x0)
    U = np.zeros((nl.ninputs, t.size))
    U[:3] = rates[:, None]
    r_nl = control.input_output_response(
        nl, t, U, X0=x0, solve_ivp_method="DOP853",
        solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-20})
    for i, name in enumerate(lti.output_labels):
        scale = np.max(np.abs(r_lin.outputs[i]))
        assert scale > 0.0, name
        assert np.max(np.abs(r_nl.outputs[i] - r_lin.outputs[i])) < 1e-7 * scale, name


def test_undamped_gyroscopic_terms_do_no_work(paper_model):
    undamped = dataclasses.replace(paper_model, damping_matrix=np.zeros((4, 4)))
    sys = gyro_nonlinear(undamped)
    M, K = undamped.mass, undamped.stiffness
    wD = drive_frequency(undamped)
    x0 = np.zeros(8)
    x0[4] = A_DRIVE * wD  # drive on its orbit
    x0[2] = 0.2 * A_DRIVE  # tilt-3 deflected
    x0[3] = 1e-6 * A_DRIVE  # bounce deflected [m]
    rates = np.array([2000.0, 5000.0, -4000.0])  # a large constant rate [rad/s]
    t = _grid(undamped, 1.0e-3, pts=32)
    U = np.zeros((sys.ninputs, t.size))
    U[:3] = rates[:, None]
    r = control.input_output_response(sys, t, U, X0=x0, solve_ivp_method="DOP853",
                                      solve_ivp_kwargs={"rtol": 1e-12, "atol": 1e-22})
    q, v = r.states[:4], r.states[4:]
    modal_energy = 0.5 * (M[:, None] * v**2 + K[:, None] * q**2)
    E = modal_energy.sum(axis=0)
    # the Coriolis torques move energy between drive and tilt (tens of % here) ...
    drive = modal_energy[0] / E[0]
    assert drive.max() - drive.min() > 0.2  # measured 0.61 .. 0.98
    # ... but do no work: the total stays constant to solver tolerance
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-10  # measured 1e-13


# ------------------------------------------------------------- Coriolis response


@pytest.fixture(scope="module")
def steady_runs(paper_model):
    """Drive held at resonance, rate about E2 or E3 (+- 1 rad/s), run to steady state.

    Returns the complex amplitudes ``y = Re(Y e^{j w_D t})`` of theta_1..3 per (axis, sign).
    (The Coriolis reaction on the drive detunes it by ~1e-6 W^2 rad of phase, W in rad/s: see
    :func:`test_coriolis_reaction_detunes_the_drive_as_the_pole_shift_predicts`.)
    """
    t = _grid(paper_model, 0.3)  # 15 tilt decay times 2 Q / w_T
    w = drive_frequency(paper_model)
    out = {}
    for axis in (2, 3):
        for sign in (1.0, -1.0):
            rates = np.zeros(3)
            rates[axis - 1] = sign
            sys, x0 = held_drive_system(paper_model, A_DRIVE, rates)
            y = control.forced_response(sys, t, np.zeros((sys.ninputs, t.size)), X0=x0).outputs
            out[axis, sign] = {name: _steady_complex_amplitude(t, y[i], w)
                               for i, name in enumerate(sys.output_labels[:3])}
    return out


def test_steady_sense_amplitude_matches_closed_form(paper_model, paper_design, steady_runs):
    S_ref = _closed_form_S(paper_model, paper_design)
    S_sim = steady_runs[2, 1.0]["theta_3"]  # per rad/s
    assert abs(S_sim - S_ref) < 1e-5 * abs(S_ref)  # required: 0.1 %; measured 1.1e-6
    sf = mechanical_scale_factor(paper_model, A_DRIVE)
    assert sf.amplitude == pytest.approx(abs(S_ref), rel=1e-12)
    assert sf.in_phase == pytest.approx(S_ref.real, rel=1e-12)
    # ~0.975 urad per rad/s at 0.01 rad (angular gain 2, split 1.55 kHz), linear in the drive
    # amplitude, nearly in phase
    assert sf.amplitude == pytest.approx(9.7525e-7 * A_DRIVE / 0.01, rel=1e-4)
    assert abs(sf.phase_deg) < 0.3
    # the drive amplitude stays at its setpoint
    # the drive holds its amplitude and phase theta_1 = a sin(w_D t), i.e. Y = -j a
    assert abs(steady_runs[2, 1.0]["theta_1"] + 1j * A_DRIVE) < 1e-5 * A_DRIVE


def test_reversing_the_rate_reverses_the_sense_phase(steady_runs):
    for axis, out in ((2, "theta_3"), (3, "theta_2")):
        pos = steady_runs[axis, 1.0][out]  # complex amplitude at +1 rad/s
        neg = steady_runs[axis, -1.0][out]  # at -1 rad/s
        assert abs(neg + pos) < 1e-6 * abs(pos)
        dphi = math.degrees(np.angle(neg / pos))
        assert abs(abs(dphi) - 180.0) < 1e-3


def test_coriolis_reaction_detunes_the_drive_as_the_pole_shift_predicts(paper_model):
    """The reaction torque ``g W2 theta_3'`` on the drive is the gyroscopic frequency shift:
    a drive torque held at the zero-rate resonance then lags by ``2 Q_D |df_D| / f_D``."""
    W = 30.0
    t = _grid(paper_model, 0.3)
    sys, x0 = held_drive_system(paper_model, A_DRIVE, (0.0, W, 0.0))
    y = control.forced_response(sys, t, np.zeros((sys.ninputs, t.size)), X0=x0).outputs
    Y1 = _steady_complex_amplitude(t, y[0], drive_frequency(paper_model)) / (-1j * A_DRIVE)
    df_D = gyroscopic_pair_hz(paper_model, W)[0] - paper_model.natural_frequencies_hz[0]
    Q_D = math.sqrt(paper_model.stiffness[0] * paper_model.mass[0]) / paper_model.damping[0]
    lag = 2.0 * Q_D * df_D / paper_model.natural_frequencies_hz[0]  # negative: drive lags
    assert np.angle(Y1) == pytest.approx(lag, rel=1e-3)  # -9.50e-4 rad
    assert abs(Y1) == pytest.approx(1.0, abs=1e-5)


def test_rate_about_e2_drives_tilt_about_e3_and_vice_versa(paper_model, paper_design, steady_runs):
    S = _closed_form_S(paper_model, paper_design)  # at 1 rad/s
    e2, e3 = steady_runs[2, 1.0], steady_runs[3, 1.0]
    assert abs(e2["theta_3"] - S) < 1e-5 * abs(S)  # rate_2 -> +theta_3
    assert abs(e3["theta_2"] + S) < 1e-5 * abs(S)  # rate_3 -> -theta_2 (g W3 theta_1' on th2)
    assert abs(e2["theta_2"]) < 1e-8 * abs(S)  # no cross-axis response (g23 W1 = 0)
    assert abs(e3["theta_3"]) < 1e-8 * abs(S)


# --------------------------------------------------------- baseband and bandwidth
#
# A demodulator sees the slow part of the tilt motion. A rate step with content near
# f_T + f_D (~31 kHz) also excites, through the Coriolis modulation, the counter-rotating
# image of the tilt transient, which demodulates onto the split frequency: for an ideal
# (instantaneous) step that differs from the baseband model's zero-state step by ~2.5 % of the
# ringing, (f_T - f_D) / (2 (f_T + f_D)). A rate table cannot step in 10 us; with a 0.5 ms
# raised-cosine ramp that content is gone and the two agree to ~1e-4.

RAMP = 0.5e-3  # [s]


def _ramp(t, W):
    return W * np.where(t < RAMP, 0.5 * (1.0 - np.cos(np.pi * t / RAMP)), 1.0)


@pytest.fixture(scope="module")
def rate_step(paper_model):
    """Full model, drive held at resonance, rate_2 ramped from 0 to 1 rad/s in 0.5 ms.

    The nonlinear model (rates as inputs) runs the ramp; the LTI model at the final rate
    continues from its end state. The baseband model holds the drive ideally; in the full model
    the Coriolis reaction ``g W2 theta_3'`` perturbs the drive by ~6e-7 W2^2 relative.
    """
    W2 = 1.0
    t = _grid(paper_model, 0.3)  # 15 decay times of the split-frequency ringing
    k = int(np.searchsorted(t, RAMP))
    nl, x0 = held_drive_system(paper_model, A_DRIVE, None)
    U = np.zeros((nl.ninputs, k + 1))
    U[1] = _ramp(t[:k + 1], W2)
    r1 = control.input_output_response(nl, t[:k + 1], U, X0=x0, solve_ivp_method="DOP853",
                                       solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-20})
    lti, _ = held_drive_system(paper_model, A_DRIVE, (0.0, W2, 0.0))
    assert list(lti.state_labels) == list(nl.state_labels)
    r2 = control.forced_response(lti, t[k:] - t[k], np.zeros((lti.ninputs, t.size - k)),
                                 X0=r1.states[:, -1])
    y = np.concatenate([r1.outputs[:, :-1], r2.outputs], axis=1)
    bb = sense_baseband(paper_model, A_DRIVE)
    rb = control.forced_response(bb, t, np.vstack([_ramp(t, W2), np.zeros_like(t)]))
    return {"t": t, "W2": W2, "rate": _ramp(t, W2), "theta_3": y[2], "theta_2": y[1],
            "theta_1": y[0], "bb": bb, "bb_I": rb.outputs[2], "bb_Q": rb.outputs[3]}


def test_full_model_rate_step_is_the_baseband_step(paper_model, rate_step):
    t, W2, th3 = rate_step["t"], rate_step["W2"], rate_step["theta_3"]
    w = drive_frequency(paper_model)
    n = t <= 0.05
    yI, yQ = rate_step["bb_I"][n], rate_step["bb_Q"][n]
    # the carrier signal rebuilt from the two baseband channels is the full model's theta_3
    rebuilt = yI * np.cos(w * t[n]) + yQ * np.sin(w * t[n])
    assert np.max(np.abs(rebuilt - th3[n])) < 1e-5 * np.max(np.abs(th3[n]))
    # demodulating the full model gives the baseband model's output (after the same low-pass)
    dI, dQ, lpf = demodulate(t[n], th3[n], w, cutoff_hz=5000.0)
    pI = control.forced_response(lpf, t[n], yI).outputs
    pQ = control.forced_response(lpf, t[n], yQ).outputs
    scale = np.max(np.abs(dI))
    assert np.max(np.abs(dI - pI)) < 1e-3 * scale
    assert np.max(np.abs(dQ - pQ)) < 1e-3 * scale
    # the demodulated step rings at the mode split around the in-phase scale factor
    sf = mechanical_scale_factor(paper_model)
    assert np.mean(dI[t[n] > 0.04]) == pytest.approx(W2 * sf.in_phase, rel=0.05)
    assert np.max(dI) > 1.4 * W2 * sf.in_phase  # 1.51: overshoot of the lightly damped split
    ring = dI[t[n] > 0.01] - W2 * sf.in_phase
    crossings = np.count_nonzero(np.diff(np.sign(ring)) != 0) / 2.0
    f_ring = crossings / (t[n][-1] - 0.01)
    assert f_ring == pytest.approx(mode_split_hz(paper_model), rel=0.02)
    # the cross axis stays at rest
    assert np.max(np.abs(rate_step["theta_2"])) == 0.0


def test_bandwidth_from_full_model_rate_step(paper_model, rate_step):
    """Frequency response of the demodulated full-model rate step: its bandwidth (the gain leaves
    +-3 dB on the rise to the split peak) and its -3 dB point beyond the peak
    (control.bandwidth), against the baseband model's."""
    t = rate_step["t"]
    w = drive_frequency(paper_model)
    dI, _, lpf = demodulate(t, rate_step["theta_3"], w, cutoff_hz=6000.0)
    dt = t[1] - t[0]
    tail = t > t[-1] - 0.01

    def transform(x, nu):  # X(j nu) of a signal settling to a constant, times j nu
        x_inf = np.mean(x[tail])
        g = (x - x_inf) * np.exp(-1j * nu * t)
        return x_inf + 1j * nu * dt * (g.sum() - 0.5 * (g[0] + g[-1]))

    def H(f_hz):  # demodulated theta_3 per rad/s of rate_2, LPF removed
        nu = 2 * np.pi * f_hz
        return transform(dI, nu) / transform(rate_step["rate"], nu) / lpf(1j * nu)

    sf = mechanical_scale_factor(paper_model)
    dc = abs(H(0.0))
    assert dc == pytest.approx(sf.in_phase, rel=1e-4)
    from scipy.optimize import brentq
    split = mode_split_hz(paper_model)
    f_bw = sense_bandwidth_hz(paper_model)
    # below the 1550 Hz split (peaked response): the baseband model's +3 dB point on the rise to
    # the peak, 852.27 Hz = 0.55 x split (README: 852 Hz; two-pole sqrt(1 - 10^(-3/20)) = 0.540),
    # deterministic (1e-6); the measured response's own crossing is compared with it (5e-4)
    assert f_bw == pytest.approx(852.272, rel=1e-6)
    assert f_bw / split == pytest.approx(math.sqrt(1 - 10 ** (-3 / 20)), rel=0.02)
    assert abs(H(f_bw)) / dc == pytest.approx(10 ** (3 / 20), rel=1e-3)
    f_meas = brentq(lambda f: abs(H(f)) / dc - 10 ** (3 / 20), 0.2 * split, 0.9 * split,
                    xtol=1e-3)
    assert f_meas == pytest.approx(f_bw, rel=5e-4)
    # above the split: the -3 dB point beyond the peak, 2330.28 Hz, a control.bandwidth root
    f_m3 = sense_minus_3db_hz(paper_model)
    assert f_m3 == pytest.approx(2330.284, rel=1e-6)
    f_meas = brentq(lambda f: abs(H(f)) / dc - 10 ** (-3 / 20), 1.2 * split, 3.0 * split,
                    xtol=1e-3)
    assert f_meas == pytest.approx(f_m3, rel=5e-4)
    # the whole measured response up to the -3 dB point is the baseband model's (the ramp's
    # spectrum has its first zero at 3 / (2 RAMP) = 3 kHz: stay below)
    f = np.array([100.0, 500.0, f_bw, 1000.0, 1400.0, split, 1700.0, 2000.0, f_m3])
    resp = sense_response(paper_model, A_DRIVE, omega=2 * np.pi * f)
    assert np.allclose(resp.omega, 2 * np.pi * f)
    measured = np.array([abs(H(x)) for x in f])
    assert np.max(np.abs(measured / resp.magnitude.ravel() - 1.0)) < 1e-3


# ----------------------------------------------------------- summary, CLI, plots


def test_rom_summary_and_cli(paper_model, capsys, tmp_path):
    s = rom_summary(paper_model, (0.0, 0.0, 100.0)).to_dict()  # the JSON of gyro-fmu rom
    assert s["states"] == s["outputs"] == list(gyro_lti(paper_model).state_labels)
    assert s["inputs"] == ["torque_1", "torque_2", "torque_3", "force_1", "accel_1"]
    poles = np.array([complex(*p) for p in s["poles_hz"]])
    assert poles.size == 8 and np.all(poles.real < 0)
    assert s["mode_split_hz"] == pytest.approx(1550.16, abs=0.01)
    assert s["coupling"] / s["coupling_rigid"] == pytest.approx(1.0, abs=0.01)
    assert s["angular_gain"] == pytest.approx(2.0, rel=1e-3)
    assert s["scale_factor_rad_per_rad_s"] == pytest.approx(9.7525e-7 * A_DRIVE / 0.01, rel=1e-4)
    assert s["bandwidth_hz"] == pytest.approx(sense_bandwidth_hz(paper_model), rel=1e-12)
    assert 0.5 < s["bandwidth_hz"] / s["mode_split_hz"] < 0.6  # on the rise to the split peak
    assert 1.4 < s["minus_3db_hz"] / s["mode_split_hz"] < 1.6  # beyond it
    # drive resonance peak: |H| = Q / K_D at f_D
    wD = drive_frequency(paper_model)
    peak = drive_response(paper_model, omega=np.array([wD])).magnitude.ravel()[0]
    assert peak == pytest.approx(1000.0 / paper_model.stiffness[0], rel=1e-6)
    rc = cli_main(["rom", "--rate", "0,0,100", "--json"])
    assert rc == 0
    js = strict_json.loads(capsys.readouterr().out)
    assert np.allclose(js["poles_hz"], s["poles_hz"], rtol=1e-9, atol=0.0)
    for bad in ("1,2", "1,2,3,4", "a,b,c", "1,inf,0", "1,,2"):
        with pytest.raises(ValueError, match="--rate must be three"):
            parse_rates(bad)
    paths = bode_plots(paper_model, tmp_path)
    assert [p.name for p in paths] == ["bode_drive.png", "bode_sense_carrier.png",
                                       "bode_sense_baseband.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
