"""The geometric nonlinearity in the time domain: the option
``geometric_nonlinearity`` of the python-control nonlinear system and of MemsGyro.fmu.

* the free drive period of ``gyro_nonlinear(..., geometric_nonlinearity=True)`` is backbone.py's
  f_D(a);
* MemsGyro.fmu with the option against DOP853 of the same equations (drive, tilt and bounce in
  motion, a held rate) at two step sizes 10x apart;
* the drive loop (DriveElectronics.fmu + MemsGyro.fmu) locks onto the backbone frequency;
* off, MemsGyro.fmu is the exact linear stepper, bit for bit.

Amplitudes are passed explicitly (never the default drive amplitude constant).
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmu_slave import initialized_slave
from scipy.integrate import solve_ivp

from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.backbone import backbone
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.statespace import gyro_nonlinear
from reduced_order.models.stepper import ExactStepper
from system_examples.units import FmuUnit

DESIGN = preset("paper")
MODEL = symmetric_modal_model(DESIGN)
BACKBONE = backbone(DESIGN, amplitudes=(0.002, 0.005, 0.01), fe_elements=None)
F_LINEAR = BACKBONE.linear_hz["drive"]
T_DRIVE = 1.0 / MODEL.natural_frequencies_hz[0]
#: MemsGyro.fmu outputs, and the ModalModel state index of each
OUTPUTS = ["theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot", "x_1",
           "x_1_dot"]
MODEL_INDEX = [0, 1, 2, 4, 5, 6, 3, 7]
_Q = np.array([1e-2, 1e-4, 1e-4, 1e-9])  # typical amplitudes [rad, rad, rad, m]
#: absolute tolerance of the DOP853 references: 1e-16 of typical amplitudes
ATOL = 1e-16 * np.concatenate((_Q, _Q * 2 * np.pi * MODEL.natural_frequencies_hz))


def f_backbone(amplitude: float) -> float:
    """backbone.py's f_D(a) [Hz] (the rod curve's exact period)."""
    return F_LINEAR * float(BACKBONE.rod.frequency_ratio(amplitude))


@pytest.fixture(scope="module")
def mems_gyro(gyro_fmu):
    """The session's MemsGyro.fmu and one extraction of it."""
    return gyro_fmu, extract(str(gyro_fmu))


def run_fmu(fmu, name: str, start: dict, h: float, n: int, rates=(0.0, 0.0, 0.0)
            ) -> np.ndarray:
    """Outputs (ModalModel state order) at t = 0, h, ..., n h of MemsGyro.fmu, rates held."""
    path, unzipped = fmu
    slave, vr = initialized_slave(path, name, start, unzipped)
    refs = [vr[k] for k in OUTPUTS]
    slave.setReal([vr["rate_1"], vr["rate_2"], vr["rate_3"]], list(rates))
    out = np.empty((n + 1, 8))
    out[0, MODEL_INDEX] = slave.getReal(refs)
    for k in range(n):
        slave.doStep(k * h, h)
        out[k + 1, MODEL_INDEX] = slave.getReal(refs)
    slave.terminate()
    slave.freeInstance()
    return out


def reference(system, x0: np.ndarray, t: np.ndarray, rates=(0.0, 0.0, 0.0)) -> np.ndarray:
    """DOP853 (rtol 1e-12) of the python-control system's updfcn, inputs held, at ``t``."""
    u = np.concatenate((rates, np.zeros(5)))
    sol = solve_ivp(lambda s, x: system.updfcn(s, x, u, {}), (t[0], t[-1]), x0,
                    method="DOP853", rtol=1e-12, atol=ATOL, t_eval=t)
    assert sol.success
    return sol.y.T


# ----------------------------------------------------------------------------- (a) backbone
@pytest.mark.parametrize("amplitude", [0.002, 0.01])
def test_free_drive_period_is_the_backbone(amplitude):
    """gyro_nonlinear(geometric_nonlinearity=True), undamped drive (Q_drive = 1e9) released
    from theta_1 = a at rest: the period from 40 upward zero crossings (DOP853) is
    backbone.py's f_D(a) within 1e-5 (measured -9.4e-10 at 0.002 rad, -1.3e-8 at 0.01 rad: the
    decay at Q = 1e9, 6e-8 of the amplitude over the run, times d ln f_D / d ln a); the shift
    itself is 0.76 % and 17 %."""
    system = gyro_nonlinear(DESIGN.replace(Q_drive=1e9), geometric_nonlinearity=True)
    x0 = np.zeros(8)
    x0[0] = amplitude
    u = np.zeros(8)

    def crossing(t, x):
        return x[0]

    crossing.direction = 1.0
    periods = 40
    expected = f_backbone(amplitude)
    sol = solve_ivp(lambda t, x: system.updfcn(t, x, u, {}), (0.0, (periods + 0.5) / expected),
                    x0, method="DOP853", rtol=1e-12, atol=ATOL, events=crossing)
    up = sol.t_events[0]
    assert up.size == periods
    f = (up.size - 1) / (up[-1] - up[0])
    assert f / F_LINEAR - 1.0 == pytest.approx(expected / F_LINEAR - 1.0, rel=0.05)
    assert f / expected - 1.0 == pytest.approx(0.0, abs=1e-5)


def test_instantaneous_stiffening_averages_to_the_backbone_tilt_and_bounce():
    """The ROM's tilt and bounce stiffness K (1 + t(theta_1)), averaged over the drive cycle
    theta_1 = a cos(phi), gives backbone.py's tilt and bounce frequencies and its 2 f_D
    modulation depth at every reported amplitude within 1e-9 (measured 1.4e-13 and 1.1e-11:
    the fits in theta_1^2 against the backbone's tension-by-tension evaluation)."""
    terms = geometric_nonlinearity(DESIGN)
    phi = 2.0 * np.pi * np.arange(32) / 32
    for p in BACKBONE.backbone:
        t, b = terms.stiffening(p.amplitude_rad * np.cos(phi))
        assert BACKBONE.linear_hz["tilt"] * np.sqrt(1.0 + t.mean()) == pytest.approx(
            p.tilt_hz, rel=1e-9)
        assert BACKBONE.linear_hz["bounce"] * np.sqrt(1.0 + b.mean()) == pytest.approx(
            p.bounce_hz, rel=1e-9)
        depth = 2.0 * np.mean((1.0 + t) * np.cos(2.0 * phi)) / (1.0 + t.mean())
        assert depth == pytest.approx(p.tilt_modulation, rel=1e-9)


# ----------------------------------------------------------------------------- (b) stepping
@pytest.mark.parametrize("divisions", [32, 320])
def test_fmu_matches_dop853_of_the_same_equations(mems_gyro, divisions):
    """MemsGyro.fmu with geometric_nonlinearity = true, steps T_drive/32 and T_drive/320, over
    40 drive periods: drive released at 0.01 rad, tilt at 1e-4 and -5e-5 rad, bounce at 2 nm,
    rates (0, 3, 20) rad/s held (Coriolis). Every output is DOP853's (rtol 1e-12) of the
    python-control system within 1e-6 of its amplitude (measured: 1.8e-11 at T/32, 1.4e-11 at
    T/320, the reference's own error); the nonlinearity matters in this run (the linear
    model's theta_2 differs by 106 % of its amplitude)."""
    start = {"geometric_nonlinearity": True, "initial_theta_1": 0.01, "initial_theta_2": 1e-4,
             "initial_theta_3": -5e-5, "initial_x_1": 2e-9}
    rates = (0.0, 3.0, 20.0)
    h = T_DRIVE / divisions
    n = 40 * divisions
    got = run_fmu(mems_gyro, f"nl{divisions}", start, h, n, rates)
    x0 = np.array([0.01, 1e-4, -5e-5, 2e-9, 0.0, 0.0, 0.0, 0.0])
    t = h * np.arange(n + 1)
    ref = reference(gyro_nonlinear(DESIGN, geometric_nonlinearity=True), x0, t, rates)
    amplitude = np.max(np.abs(ref), axis=0)
    error = np.max(np.abs(got - ref), axis=0) / amplitude
    assert np.all(error < 1e-6), error
    linear = reference(gyro_nonlinear(DESIGN), x0, t, rates)
    assert np.max(np.abs(linear[:, 1] - ref[:, 1])) > 0.1 * amplitude[1]


# ----------------------------------------------------------------------------- (c) drive loop
@pytest.mark.parametrize("setpoint", [0.002, 0.005])
def test_drive_loop_locks_onto_the_backbone(fmu_dir, setpoint):
    """DriveElectronics.fmu + MemsGyro.fmu (geometric_nonlinearity on, default electronics:
    f_center = the linear f_drive, pll_range 5 %), step 2 us, 16 ms: the PLL's frequency
    f_est averaged over 12-16 ms is f_D(a) of the AGC's averaged amplitude within 0.1 %
    (measured 1.9e-5 at 0.002 rad, 4.7e-4 at 0.005 rad: the AGC demodulates the fundamental,
    while a is the peak, 0.42 % larger at 0.005 rad through the third harmonic, and the AGC
    is still settling; against the peak amplitude 9.6e-6 and 1.0e-4). The lock is far from
    the linear f_drive (shift 0.76 % and 4.76 %)."""
    h = 2e-6
    plant = FmuUnit(fmu_dir / "MemsGyro.fmu", ["torque_1"], ["theta_1"],
                    {"geometric_nonlinearity": True}, instance_name=f"plant{setpoint}")
    drive = FmuUnit(fmu_dir / "DriveElectronics.fmu", ["theta_1"],
                    ["torque_1", "f_est", "amplitude_est"], {"amplitude_setpoint": setpoint},
                    instance_name=f"drive{setpoint}")
    try:
        n = int(round(0.016 / h))
        rec = np.empty((n, 4))
        for k in range(n):
            yp, yd = plant.get_outputs(), drive.get_outputs()
            rec[k] = (yp[0], *yd)
            plant.set_inputs([yd[0]])
            drive.set_inputs([yp[0]])
            plant.do_step(k * h, h)
            drive.do_step(k * h, h)
    finally:
        plant.close()
        drive.close()
    settled = rec[int(round(0.012 / h)):]
    f_lock, amplitude = float(np.mean(settled[:, 2])), float(np.mean(settled[:, 3]))
    peak = float(np.max(np.abs(settled[:, 0])))
    assert amplitude == pytest.approx(setpoint, rel=0.02)
    assert f_lock / f_backbone(amplitude) - 1.0 == pytest.approx(0.0, abs=1e-3)
    assert f_lock / f_backbone(peak) - 1.0 == pytest.approx(0.0, abs=1e-3)
    assert f_lock / F_LINEAR - 1.0 > 0.5 * (f_backbone(setpoint) / F_LINEAR - 1.0)


# ----------------------------------------------------------------------------- (d) off
def test_off_is_the_linear_stepper_bit_for_bit(mems_gyro):
    """geometric_nonlinearity = false (and the default): the FMU's outputs are the exact
    linear stepper's, bit for bit (drive at 0.01 rad, tilt, held rates, 100 steps)."""
    start = {"initial_theta_1": 0.01, "initial_theta_2": 1e-4}
    rates = (0.0, 3.0, 20.0)
    h = T_DRIVE / 32
    off = run_fmu(mems_gyro, "off", {**start, "geometric_nonlinearity": False}, h, 100, rates)
    default = run_fmu(mems_gyro, "default", start, h, 100, rates)
    stepper = ExactStepper(MODEL)
    x = np.array([0.01, 1e-4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    buf = ExactStepper.pack(x, np.zeros(5), rates)
    linear = [x]
    for _ in range(100):
        stepper.advance(buf, h)
        linear.append(ExactStepper.unpack(buf))
    np.testing.assert_array_equal(off, default)
    np.testing.assert_array_equal(off, np.array(linear))


def test_fmu_state_restore_repeats_the_nonlinear_trajectory(mems_gyro):
    """With the option on, a saved FMU state restored into the same and into a fresh instance
    repeats the trajectory bit for bit (the nonlinear state is the ROM state); an instance with
    the option off refuses the state (its parameters differ)."""
    path, unzipped = mems_gyro
    start = {"geometric_nonlinearity": True, "initial_theta_1": 0.005, "initial_theta_2": 1e-4}
    h = T_DRIVE / 32

    def run(slave, vr, k0: int, n: int) -> np.ndarray:
        slave.setReal([vr["rate_3"]], [5.0])
        out = []
        for k in range(k0, k0 + n):
            slave.doStep(k * h, h)
            out.append(slave.getReal([vr[m] for m in OUTPUTS]))
        return np.array(out)

    a, vr = initialized_slave(path, "sa", start, unzipped)
    run(a, vr, 0, 40)
    blob = a.serializeFMUstate(a.getFMUstate())
    first = run(a, vr, 40, 40)
    a.setFMUstate(a.deSerializeFMUstate(blob))
    np.testing.assert_array_equal(run(a, vr, 40, 40), first)
    b, vrb = initialized_slave(path, "sb", start, unzipped)
    b.setFMUstate(b.deSerializeFMUstate(blob))
    np.testing.assert_array_equal(run(b, vrb, 40, 40), first)
    c, vrc = initialized_slave(path, "sc", {**start, "geometric_nonlinearity": False}, unzipped)
    with pytest.raises(FMICallException):
        c.setFMUstate(c.deSerializeFMUstate(blob))
    for s in (a, b, c):
        s.terminate()
        s.freeInstance()
