"""The die's angular acceleration: the inertial participations from the modal fields, the ring
of a resting device in MemsGyro.fmu and in python-control after a true rate step
(``rate_step_kick``) and after a sampled one (the default: the acceleration is spread over the
step), the FMU state around them, and the rectified output of an angular vibration."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmu_slave import initialized_slave

from reduced_order import preset, symmetric_modal_model
from reduced_order.models.statespace import RATE_DOT_NAMES, gyro_lti, gyro_nonlinear
from reduced_order.physics.coupling import inertial_matrix, inertial_participation
from reduced_order.physics.design import RotorMassProperties
from reduced_order.physics.modes import modal_analysis
from system_examples.vibration import vibration_rectification

DESIGN = preset("paper")
MODEL = symmetric_modal_model(DESIGN)
W = 2 * np.pi * MODEL.natural_frequencies_hz  # drive, tilt, tilt, bounce [rad/s]
# FMU outputs theta_1..3, their rates
ANGLES = ["theta_1", "theta_2", "theta_3"]
RATES_OUT = ["theta_1_dot", "theta_2_dot", "theta_3_dot"]


@pytest.fixture(scope="module")
def mems_gyro(gyro_fmu):
    """The session's MemsGyro.fmu and one extraction of it."""
    return gyro_fmu, extract(str(gyro_fmu))


class Gyro:
    """A MemsGyro instance through fmpy's FMU2Slave."""

    def __init__(self, fmu, name: str = "gyro", start: dict | None = None) -> None:
        path, unzipped = fmu
        self.fmu, self.vr = initialized_slave(path, name, start, unzipped)
        self.t = 0.0

    def run(self, h: float, rates: np.ndarray) -> np.ndarray:
        """``(theta_1..3, theta_1..3_dot)`` after each step with the held ``rates[k]``."""
        out = []
        vr_in = [self.vr[f"rate_{i}"] for i in (1, 2, 3)]
        vr_out = [self.vr[n] for n in ANGLES + RATES_OUT]
        for r in rates:
            self.fmu.setReal(vr_in, [float(v) for v in r])
            self.fmu.doStep(self.t, h)
            self.t += h
            out.append(self.fmu.getReal(vr_out))
        return np.array(out)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def _ring_amplitude(t: np.ndarray, y: np.ndarray, pole: complex) -> float:
    """Amplitude ``|c|`` of ``y = Re(c e^{pole t})`` by least squares (the damped ring)."""
    e = np.exp(pole * t)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([e.real, -e.imag]), y, rcond=None)
    return float(math.hypot(a, b))


def _tilt_pole(model, rates=(0.0, 0.0, 0.0), mode: int = 1) -> complex:
    p = gyro_lti(model, rates).poles()
    p = p[p.imag > 0]
    return complex(p[np.argmin(np.abs(p.imag - W[mode]))])


# ---------------------------------------------------------------- inertial participation
def test_inertial_participation_from_the_modal_fields():
    """b from the fields: diagonal, a little above M (the anchors turn with the die) and J;
    stored in the ModalModel; J exactly for massless tethers."""
    an = modal_analysis(DESIGN, n_modes=1)
    b = inertial_matrix(an)
    assert np.all(b[~np.eye(3, dtype=bool)] == 0.0)  # no cross-axis inertial coupling
    p = inertial_participation(an)
    assert p.tilt_E2 == pytest.approx(p.tilt_E3, rel=1e-12)
    assert p.drive / p.M_drive == pytest.approx(1.0007, abs=1e-4)  # measured 1.000699
    assert p.tilt_E2 / p.M_tilt == pytest.approx(1.0007, abs=1e-4)  # measured 1.000699
    assert p.drive / p.J1 == pytest.approx(1.0038, abs=1e-4)  # measured 1.003838
    assert p.tilt_E2 / p.J2 == pytest.approx(1.0038, abs=1e-4)
    np.testing.assert_array_equal(MODEL.inertial_participation, p.values)
    # the rigid-rotor limit: tethers without mass
    r = DESIGN.rotor_mass_properties
    light = DESIGN.replace(density=1e-6, rotor=RotorMassProperties(r.mass, r.J1, r.J2, r.J3))
    pl = inertial_participation(modal_analysis(light, n_modes=1))
    assert pl.drive == pytest.approx(r.J1, rel=1e-9)
    assert pl.tilt_E2 == pytest.approx(r.J2, rel=1e-9)


def test_default_inertial_participation_is_the_rotation_masses():
    m = dataclasses.replace(MODEL, inertial_participation=None)
    np.testing.assert_array_equal(m.inertial_participation, MODEL.mass[:3])
    Bw = MODEL.angular_acceleration_input()
    np.testing.assert_allclose(Bw[4:7], -np.diag(MODEL.inertial_participation / MODEL.mass[:3]),
                               rtol=1e-15)
    assert not np.any(Bw[:4]) and not np.any(Bw[7])  # positions continuous, no bounce jump
    with pytest.raises(ValueError, match="inertial_participation"):
        dataclasses.replace(MODEL, inertial_participation=(1.0, 2.0))


# ---------------------------------------------------------------- the rate-step ring
@pytest.mark.parametrize("axis", [1, 2, 3])
def test_rate_step_rings_the_same_axis_in_the_fmu_and_python_control(mems_gyro, axis):
    """Resting device, drive off, ``rate_step_kick``: a step dW of rate_<axis> makes coordinate
    <axis> ring with the amplitude (b/M) dW / w within 2 % (measured 1.25e-7, the damped
    frequency's w / w_d), in MemsGyro.fmu and in python-control (the impulse response of
    rate_<axis>_dot); the FMU's trajectory is the python-control one to 1e-9, and the other
    coordinates stay at rest."""
    i = axis - 1
    dW = 0.7
    h = 1.0 / (40 * MODEL.natural_frequencies_hz[i])
    n_before, n = 10, 600
    rates = np.zeros((n, 3))
    rates[n_before:, i] = dW
    g = Gyro(mems_gyro, name=f"step{axis}", start={"rate_step_kick": 1})
    got = g.run(h, rates)
    g.close()
    assert not np.any(got[:n_before])  # at rest until the step
    ring = got[n_before - 1:, i]  # from the step boundary t = n_before h on
    t = h * np.arange(ring.size)
    formula = MODEL.inertial_participation[i] / MODEL.mass[i] * dW / W[i]
    pole = _tilt_pole(MODEL, rates[-1], i)
    assert _ring_amplitude(t, ring, pole) / formula == pytest.approx(1.0, abs=0.02)
    # python-control: the step of the held rate is the impulse dW delta(t) of its derivative
    sys = gyro_lti(MODEL, rates[-1], angular_acceleration=True)
    ref = dW * control.impulse_response(sys[ANGLES + RATES_OUT, [RATE_DOT_NAMES[i]]],
                                        T=t).outputs[:, 0, :].T
    scale = np.max(np.abs(ref), axis=0)  # ref[0] is just after the impulse, got just before
    assert np.max(np.abs(got[n_before:, [i, i + 3]] - ref[1:, [i, i + 3]])
                  / scale[[i, i + 3]]) < 1e-9
    assert _ring_amplitude(t, ref[:, i], pole) / formula == pytest.approx(1.0, abs=1e-6)
    others = [k for k in range(3) if k != i]
    assert np.max(np.abs(got[:, others])) < 1e-12 * formula
    assert ring[1] < 0.0  # the rotor lags the die: the relative rotation starts backwards


@pytest.mark.parametrize("axis", [1, 2])
def test_sampled_rate_step_is_an_acceleration_over_the_step(mems_gyro, axis):
    """Resting device, drive off, default sampling: a change dW of the rate_<axis> sample is the
    constant angular acceleration dW / h over the next step. The FMU is python-control's exact
    zero-order-hold discretisation driven by that pulse of rate_<axis>_dot (to 1e-9), and its
    ring is the true step's times the pulse's spectrum at the pole, |sinc(w_d h / 2)|, within
    1e-6 (a coarse h, T_mode / 4, so that the factor is 0.90)."""
    i = axis - 1
    dW = 0.7
    h = 1.0 / (4 * MODEL.natural_frequencies_hz[i])
    n_before, n = 3, 400
    rates = np.zeros((n, 3))
    rates[n_before:, i] = dW
    g = Gyro(mems_gyro, name=f"sampled{axis}")
    got = g.run(h, rates)
    g.close()
    assert not np.any(got[:n_before])
    sys = gyro_lti(MODEL, rates[-1], angular_acceleration=True)
    d = control.c2d(sys[ANGLES + RATES_OUT, [RATE_DOT_NAMES[i]]], h, method="zoh")
    x, ref = np.zeros(d.nstates), []
    for k in range(n - n_before):
        x = d.A @ x + d.B[:, 0] * (dW / h if k == 0 else 0.0)
        ref.append(d.C @ x)
    ref = np.array(ref)
    scale = np.max(np.abs(ref), axis=0)
    assert np.max(np.abs(got[n_before:, [i, i + 3]] - ref[:, [i, i + 3]])
                  / scale[[i, i + 3]]) < 1e-9
    pole = _tilt_pole(MODEL, rates[-1], i)
    t = h * np.arange(1, n - n_before + 1)  # from the start of the accelerated step
    formula = MODEL.inertial_participation[i] / MODEL.mass[i] * dW / abs(pole.imag)
    x = abs(pole.imag) * h / 2
    amp = _ring_amplitude(t - h / 2, got[n_before:, i], pole)  # from the pulse's centre
    assert amp / (formula * abs(math.sin(x) / x)) == pytest.approx(1.0, abs=1e-6)


def test_nonlinear_system_with_a_smooth_rate_step_rings_as_the_jump():
    """gyro_nonlinear(angular_acceleration=True), the rate raised by dW over tau = T_tilt / 10
    with a Hann-shaped acceleration (the rate_2_dot input, the rate_2 input its integral): the
    ring of theta_2 is (b/M) dW / w_T times the pulse's spectrum at w_T,
    sinc(x) / (1 - (x / pi)^2) with x = w_T tau / 2, within 1e-4 (measured 7e-7; the jump is
    the limit tau -> 0)."""
    dW = 1.0
    tau = 1.0 / (10 * MODEL.natural_frequencies_hz[1])
    sys = gyro_nonlinear(MODEL, angular_acceleration=True)
    assert sys.ninputs == 11 and list(sys.input_labels[-3:]) == list(RATE_DOT_NAMES)
    t = np.linspace(0.0, 4 * tau, 801)
    s = np.minimum(t / tau, 1.0)
    U = np.zeros((sys.ninputs, t.size))
    U[1] = dW * (s - np.sin(2 * np.pi * s) / (2 * np.pi))  # rate_2
    U[9] = dW / tau * (1.0 - np.cos(2 * np.pi * s)) * (t <= tau)  # rate_2_dot
    r = control.input_output_response(sys, t, U, X0=np.zeros(8), solve_ivp_method="DOP853",
                                      solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-22,
                                                        "max_step": tau / 100})
    after = t >= tau
    pole = _tilt_pole(MODEL, (0.0, dW, 0.0))
    amp = _ring_amplitude(t[after] - tau / 2, r.states[1][after], pole)  # from the centre
    x = abs(pole.imag) * tau / 2
    spectrum = math.sin(x) / x / (1.0 - (x / math.pi) ** 2)
    formula = MODEL.inertial_participation[1] / MODEL.mass[1] * dW / W[1]
    assert amp / (formula * spectrum) == pytest.approx(1.0, abs=1e-4)


def test_ring_against_the_coriolis_amplitude():
    """The expected numbers: (b/M_T) / w_T = 9.8e-6 rad per rad/s, ten times the Coriolis tilt
    amplitude per rad/s at a drive amplitude of 0.01 rad, and 0.01 rad / a times that at the
    drive amplitude a (the Coriolis tilt is linear in a): 50 at the default 2 mrad."""
    from reduced_order.analysis.sense_chain import sense_chain_outputs
    from reduced_order.constants import DRIVE_AMPLITUDE

    ring = MODEL.inertial_participation[1] / MODEL.mass[1] / W[1]
    assert ring == pytest.approx(9.80e-6, rel=1e-3)
    ratio = {a: ring / abs(sense_chain_outputs(MODEL, a, 1.0, (0.0, 1.0, 0.0)).theta_3)
             for a in (0.01, DRIVE_AMPLITUDE)}
    assert 9.0 < ratio[0.01] < 11.0  # measured 10.05
    assert ratio[DRIVE_AMPLITUDE] == pytest.approx(ratio[0.01] * 0.01 / DRIVE_AMPLITUDE, rel=1e-9)


# ---------------------------------------------------------------- the FMU's bookkeeping
def test_first_step_makes_no_jump(mems_gyro):
    """A die already turning at t0: the rates of the first step are those before t0 (no jump);
    the trajectory is the constant-rate one."""
    h = 1.0 / (32 * MODEL.natural_frequencies_hz[0])
    rates = np.tile([0.0, 3.0, -2.0], (200, 1))
    g = Gyro(mems_gyro, name="turning", start={"initial_theta_1": 1e-3})
    got = g.run(h, rates)
    g.close()
    d = control.c2d(gyro_lti(MODEL, rates[0]), h, method="zoh")
    x, ref = np.r_[1e-3, np.zeros(7)], []
    for _ in rates:
        x = d.A @ x
        ref.append(x[[0, 1, 2, 4, 5, 6]])
    ref = np.array(ref)
    assert np.max(np.abs(got - ref) / np.max(np.abs(ref), axis=0)) < 1e-9


@pytest.mark.parametrize("kick", [0, 1])
def test_state_restore_and_discard_keep_the_jumps(mems_gyro, kick):
    """The previous rate sample is FMU state: a restored state (also into a fresh instance)
    repeats a trajectory with rate changes bit for bit, true steps or sampled; a rejected step
    (non-finite rate) undoes its use of the sample."""
    h = 1.0 / (32 * MODEL.natural_frequencies_hz[0])
    rates = np.zeros((120, 3))
    rates[30:, 1] = 1.0
    rates[60:, 2] = -2.0
    rates[90:, 0] = 0.5
    start = {"initial_theta_1": 1e-3, "rate_step_kick": kick}
    a = Gyro(mems_gyro, name="a", start=start)
    a.run(h, rates[:45])
    blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    t_saved = a.t
    first = a.run(h, rates[45:])
    a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(blob))
    a.t = t_saved
    np.testing.assert_array_equal(a.run(h, rates[45:]), first)
    b = Gyro(mems_gyro, name="b", start=start)  # a fresh instance
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    b.t = t_saved
    np.testing.assert_array_equal(b.run(h, rates[45:]), first)
    # a rejected step: the rates of the step before stay the jump's reference
    a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(blob))
    a.t = t_saved
    a.fmu.setReal([a.vr["rate_3"]], [float("nan")])
    with pytest.raises(FMICallException):
        a.fmu.doStep(a.t, h)
    np.testing.assert_array_equal(a.run(h, rates[45:]), first)
    a.close(), b.close()


# ---------------------------------------------------------------- angular vibration
def test_angular_vibration_at_the_drive_frequency_is_rectified():
    """A vibration about E2 at f_D (0.01 rad/s, an angle of 1e-7 rad) shifts the rate_3 and
    quadrature_3 estimates by b_T / (g a) times its amplitude (2.5 rad/s at the default drive
    amplitude a = 2 mrad): python-control predicts the co-simulation's rectified output within
    1 % (measured 8e-4) at the drive phase of the run; that is b_T / (g a) times what the same
    rate does through Coriolis (250 at 2 mrad); the E2 channel stays unmoved."""
    from reduced_order.constants import DRIVE_AMPLITUDE

    v = vibration_rectification(amplitude=0.01, axis=2)
    ratio = MODEL.inertial_participation[1] / (MODEL.g * DRIVE_AMPLITUDE)
    assert abs(v.error_relative) < 0.01
    assert v.magnitude_measured == pytest.approx(0.01 * ratio, rel=0.02)
    for name in ("rate_3_est", "quadrature_3_est"):
        assert v.measured[name] == pytest.approx(v.predicted[name],
                                                 abs=0.01 * v.magnitude_measured), name
    for name in ("rate_2_est", "quadrature_2_est"):
        assert abs(v.measured[name]) < 1e-5, name
    assert v.coriolis_ratio == pytest.approx(ratio, rel=0.01)
