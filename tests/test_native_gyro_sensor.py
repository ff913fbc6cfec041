"""The native GyroSensor.fmu (the baseband sensor model stepped in C, the device baked at build
time) against the Python GyroSensor.fmu: the affine model against sensor_model, the same
outputs through fmpy's FMU2Slave with the noise off (a rate profile of ramps, a step and a sine;
open loop and force rebalance; changed run-time parameters; true rate steps at a drive phase;
input derivatives; a variable step; an imperfect device; the drive-tilt damping coupling; a die
temperature ramp; geometric_nonlinearity at two setpoints and over a die temperature ramp),
the operating point's quadratures against the Python's, the same loop-stability and
parametric-resonance errors, the angle random walk with the noise on, and FMU state restores
(also across a rebuild at another die temperature)."""

from __future__ import annotations

import functools
import math
import re

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmu_slave import initialized_slave, logged_slave, refused_initialisation_log

import fmu_src.native.gyrosensor_data as gyrosensor_data
from fmu_src.native.gyrosensor_data import AFFINE_TOLERANCE, GYRO_SENSOR, affine_error
from fmu_src.native_build import build_native_fmu, native_values
from reduced_order import preset
from reduced_order.analysis.noise_budget import allan_deviation, angle_random_walk
from reduced_order.constants import ARW_TAU_MIN_S
from reduced_order.models.drive_curve import DriveCurve
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.operating_point import operating_point
from reduced_order.models.reductors import symmetric_modal_model
from reduced_order.physics.design import Design
from reduced_order.signals import GYRO_SENSOR_OUTPUTS, TETHER_DEVIATIONS
from system_examples.experiment import DEFAULT_PERTURBATIONS

OUTPUTS = tuple(s.name for s in GYRO_SENSOR_OUTPUTS)
RATES = ("rate_1", "rate_2", "rate_3")
H = 1e-3  # the communication step of the comparisons [s]
#: agreement of the two FMUs with the noise off, relative to each output's full scale (its
#: largest magnitude in the Python FMU's run)
AGREEMENT = 1e-9
NOISE_OFF = {"noise_enabled": False}


@pytest.fixture(scope="module")
def native_sensor(native_fmu_dir):
    """The native GyroSensor.fmu of the paper device (the defaults of the Python FMU)."""
    return native_fmu_dir / "GyroSensor.fmu"


@pytest.fixture(scope="module")
def imperfect_sensor(tmp_path_factory):
    """``(native GyroSensor.fmu of the imperfect device, its tether deviations)``."""
    values = native_values(GYRO_SENSOR, perturbations=list(DEFAULT_PERTURBATIONS))
    path = build_native_fmu(GYRO_SENSOR, tmp_path_factory.mktemp("native_imperfect"), values,
                            windows=False)
    return path, {p.name: values[p.name] for p in TETHER_DEVIATIONS}


def profile(n: int = 300, h: float = H) -> np.ndarray:
    """Rates [rad/s] at the step starts: a ramp on rate_1, a step and a ramp on rate_2, a
    20 Hz sine on rate_3."""
    t = np.arange(n) * h
    return np.column_stack([0.2 * np.clip((t - 0.15) * 20.0, 0.0, 1.0),
                            np.where(t >= 0.02, 1.0, 0.0) + 0.5 * np.clip((t - 0.1) * 10.0, 0, 1),
                            0.3 * np.sin(2 * math.pi * 20.0 * t) * (t > 0.05)])


@functools.lru_cache(maxsize=8)
def unzipped(path) -> str:
    """One extraction of an FMU for all its instances."""
    return extract(str(path))


def run(path, start: dict, rates: np.ndarray, h=H, derivatives: np.ndarray | None = None,
        temperatures: np.ndarray | None = None) -> np.ndarray:
    """The outputs at t = 0 and after each step (rows) of one run.

    Parameters
    ----------
    path : path
        The FMU.
    start : dict
        Parameter values set before initialisation.
    rates : ndarray, shape (n, 3)
        The rate inputs of each step [rad/s].
    h : float or sequence of float
        The step(s) [s].
    derivatives : ndarray, shape (n, 3), optional
        Their time derivatives for each step [rad/s^2] (fmi2SetRealInputDerivatives).
    temperatures : ndarray, shape (n,), optional
        The die temperature input of each step [K] (default: its start value).
    """
    steps = np.broadcast_to(np.asarray(h, dtype=float), (rates.shape[0],))
    fmu, vr = initialized_slave(path, "gs", start, unzip_dir=unzipped(path))
    try:
        ins, outs = [vr[n] for n in RATES], [vr[n] for n in OUTPUTS]
        y = [fmu.getReal(outs)]
        t = 0.0
        for k, r in enumerate(rates):
            fmu.setReal(ins, [float(x) for x in r])
            if derivatives is not None:
                fmu.setRealInputDerivatives(ins, [1, 1, 1], [float(x) for x in derivatives[k]])
            if temperatures is not None:
                fmu.setReal([vr["die_temperature"]], [float(temperatures[k])])
            fmu.doStep(t, float(steps[k]))
            t += float(steps[k])
            y.append(fmu.getReal(outs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return np.array(y)


def assert_agree(reference: np.ndarray, native: np.ndarray, what: str = "") -> None:
    """Every output (the columns, OUTPUTS in order) within AGREEMENT of its full scale in the
    reference run."""
    scale = np.max(np.abs(reference), axis=0)
    err = np.max(np.abs(native - reference), axis=0)
    bad = {name: f"{e:.3g} of {s:.3g}" for name, e, s in zip(OUTPUTS, err, scale)
           if not e <= AGREEMENT * s}
    assert not bad, (what, bad)


# -------------------------------------------------------------------------- the build
def test_affine_model_reproduces_sensor_model():
    """The baked decomposition at the build-time values and at random run-time points (both
    sense modes, with noise): every entry of A, B_u, C and B_w B_w^T within 1e-13 of
    sensor_model's, for the symmetric and an imperfect device."""
    for perturbations in (None, list(DEFAULT_PERTURBATIONS)):
        values = native_values(GYRO_SENSOR, perturbations=perturbations)
        assert affine_error(values) <= AFFINE_TOLERANCE


def test_a_wrong_decomposition_is_refused(monkeypatch):
    """A sense filter off by 1e-9 in one entry makes the build raise."""
    values = native_values(GYRO_SENSOR)
    original = gyrosensor_data._unit_butterworth

    def wrong(order):
        A, B, C = original(order)
        A[-1, -1] *= 1.0 + 1e-9
        return A, B, C

    monkeypatch.setattr(gyrosensor_data, "_unit_butterworth", wrong)
    with pytest.raises(ValueError, match="differs from sensor_model"):
        GYRO_SENSOR.data(values)


def test_constant_parameters_are_the_structure():
    """Geometry, tether deviations and filter orders are baked; the damping, the loops, the
    calibration and the noise stay run-time parameters."""
    constant = GYRO_SENSOR.constant_parameters
    assert {"attach_radius", "tether1_d_width", "drive_lpf_order", "lpf_order"} <= constant
    for name in ("Q_drive", "Q_tilt", "Q_tilt_2", "Q_tilt_3", "Q_bounce", "damping_axis_angle",
                 "agc_kp", "agc_ki", "fr_kp", "fr_ki", "drive_lpf_cutoff", "lpf_cutoff",
                 "drive_amplitude_setpoint", "scale_factor", "rebalance_scale_factor",
                 "force_rebalance", "rate_step_kick", "drive_phase", "damping_coupling_2",
                 "damping_coupling_3", "youngs_modulus_tc", "thermal_expansion",
                 "q_temperature_exponent", "reference_temperature",
                 "pickoff_noise", "flicker_corner", "adc_lsb", "noise_enabled", "noise_seed"):
        assert name not in constant, name


# ------------------------------------------------------------------------ no noise
@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_outputs_agree_with_the_python_fmu(sensor_fmu, native_sensor, fr):
    """The paper defaults, the rate profile at 1 ms: every output within 1e-9 of its full
    scale."""
    start = {**NOISE_OFF, "force_rebalance": fr}
    rates = profile()
    assert_agree(run(sensor_fmu, start, rates), run(native_sensor, start, rates))


@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_changed_run_time_parameters_agree(sensor_fmu, native_sensor, fr):
    """Quality factors with anisodamping at an angle, the loop gains, the filter cut-offs, the
    setpoint and the calibrations set on both FMUs."""
    start = {**NOISE_OFF, "force_rebalance": fr, "Q_drive": 4000.0, "Q_tilt": 2500.0,
             "Q_tilt_2": 600.0, "Q_tilt_3": 1800.0, "damping_axis_angle": 0.4,
             "Q_bounce": 300.0, "agc_kp": 1.2e-8, "agc_ki": 4e-7, "drive_lpf_cutoff": 3000.0,
             "lpf_cutoff": 200.0, "drive_amplitude_setpoint": 0.003}
    if fr:
        start.update(fr_kp=2e-9, fr_ki=1.1e-5, rebalance_scale_factor=1.5e-11)
    else:
        start.update(scale_factor=2.5e-6)
    rates = profile()
    assert_agree(run(sensor_fmu, start, rates), run(native_sensor, start, rates), str(start))


@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_rate_step_kick_agrees(sensor_fmu, native_sensor, fr):
    """True rate steps: the impulse rings the tilt with the phase of drive_phase."""
    start = {**NOISE_OFF, "force_rebalance": fr, "rate_step_kick": True, "drive_phase": 1.1}
    rates = profile()
    assert_agree(run(sensor_fmu, start, rates), run(native_sensor, start, rates))


@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_input_derivatives_agree(sensor_fmu, native_sensor, fr):
    """Rates linear over each step from the input derivatives (a 30 Hz motion on all axes)."""
    t = np.arange(200) * H
    w = 2 * math.pi * 30.0
    rates = np.column_stack([0.1 * np.sin(w * t), 0.5 * np.sin(w * t + 0.3),
                             0.4 * np.cos(w * t)])
    slopes = np.column_stack([0.1 * w * np.cos(w * t), 0.5 * w * np.cos(w * t + 0.3),
                              -0.4 * w * np.sin(w * t)])
    start = {**NOISE_OFF, "force_rebalance": fr, "drive_phase": 0.7}
    assert_agree(run(sensor_fmu, start, rates, derivatives=slopes),
                 run(native_sensor, start, rates, derivatives=slopes))


def test_variable_steps_agree(sensor_fmu, native_sensor):
    """Eleven step sizes in turn (more than the memo keeps), true rate steps."""
    steps = np.tile(1e-4 * np.arange(1, 12), 12)
    t = np.concatenate([[0.0], np.cumsum(steps)[:-1]])
    rates = np.column_stack([0.1 * np.ones_like(t), np.where(t >= 0.01, 1.0, 0.0),
                             np.where(t >= 0.03, -0.5, 0.0)])
    start = {**NOISE_OFF, "rate_step_kick": True}
    assert_agree(run(sensor_fmu, start, rates, steps), run(native_sensor, start, rates, steps))


def test_exact_for_any_step_with_frozen_integrators(native_sensor):
    """Integrators of zero gain (agc_ki = fr_ki = 0: P-only loops) keep their value exactly;
    true rate steps give the same outputs at 1 ms and at 0.1 ms steps (within 1e-9 of full
    scale; the delta angles of ten short steps add up to the long step's)."""
    start = {**NOISE_OFF, "force_rebalance": True, "agc_ki": 0.0, "fr_ki": 0.0, "fr_kp": 3e-9,
             "rate_step_kick": True}
    t = np.arange(100) * H
    rates = np.column_stack([0 * t, np.where(t >= 0.02, 1.0, 0.0), np.where(t >= 0.05, -0.3, 0)])
    long = run(native_sensor, start, rates)
    short = run(native_sensor, start, np.repeat(rates, 10, axis=0), H / 10)
    assert_agree(long[:, :5], short[::10, :5])
    summed = short[1:, 5:].reshape(100, 10, 2).sum(axis=1)
    np.testing.assert_allclose(summed, long[1:, 5:], rtol=0, atol=AGREEMENT * H)


@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_imperfect_device_agrees(sensor_fmu, imperfect_sensor, fr):
    """Tether deviations (quadrature, cross-axis, a lock frequency that depends on the
    damping), baked into the native FMU and set on the Python one, with changed Q's."""
    path, deviations = imperfect_sensor
    start = {**NOISE_OFF, "force_rebalance": fr, "Q_drive": 20000.0, "Q_tilt": 1500.0,
             "damping_axis_angle": -0.3, "Q_tilt_3": 900.0}
    rates = profile()
    assert_agree(run(sensor_fmu, {**start, **deviations}, rates), run(path, start, rates))


# ------------------------------------------------------------------------ stability
@pytest.mark.parametrize("start", [{"agc_ki": 1e-2}, {"force_rebalance": True, "fr_kp": 1e-3}],
                         ids=["drive", "force_rebalance"])
def test_an_unstable_loop_fails_initialisation_as_in_python(sensor_fmu, native_sensor, start):
    """The same message: the loop, its growth rate and its parameters."""
    pattern = r"the [a-z-]+ loop is unstable .* design parameters"
    want, got = (re.search(pattern, refused_initialisation_log(p, start, unzipped(p)))
                 for p in (sensor_fmu, native_sensor))
    assert want and got and got.group(0) == want.group(0)


# ------------------------------------------------------------------ geometric_nonlinearity
@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
@pytest.mark.parametrize("setpoint", [None, 1e-3], ids=["default_setpoint", "1mrad"])
def test_geometric_nonlinearity_agrees(sensor_fmu, native_sensor, fr, setpoint):
    """The mechanics at the operating point of the setpoint (the drive at f_D(a), the mean
    stiffening, the 2 f_D modulation) and the operating point's calibration: within 1e-9 of
    full scale, far from the linear model's outputs."""
    start = {**NOISE_OFF, "force_rebalance": fr, "geometric_nonlinearity": True}
    if setpoint is not None:
        start["drive_amplitude_setpoint"] = setpoint
    rates = profile(200)
    native = run(native_sensor, start, rates)
    assert_agree(run(sensor_fmu, start, rates), native, str(start))
    linear = run(native_sensor, {**start, "geometric_nonlinearity": False}, rates)
    scale = np.max(np.abs(native), axis=0)
    assert np.max(np.abs(linear - native)[:, :2] / scale[:2]) > 1e3 * AGREEMENT


@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_geometric_nonlinearity_with_explicit_calibration_and_temperature(sensor_fmu,
                                                                          native_sensor, fr):
    """An explicit calibration wins over the operating point's; a die temperature ramp
    (rebuilds at the operating point) agrees as without the option."""
    temperatures = die_ramp(120, 310.0, 314.0)
    start = {**NOISE_OFF, "force_rebalance": fr, "geometric_nonlinearity": True,
             "q_temperature_exponent": 1.0, "die_temperature": temperatures[0],
             "drive_amplitude_setpoint": 0.003}
    start.update({"rebalance_scale_factor": 1.5e-11} if fr else {"scale_factor": 2.5e-6})
    rates = profile(temperatures.size)
    assert_agree(run(sensor_fmu, start, rates, temperatures=temperatures),
                 run(native_sensor, start, rates, temperatures=temperatures), str(start))


def _native_operating_point(path, setpoint: float) -> dict[str, float]:
    """The operating point the native FMU logs at initialisation (logging on)."""
    md = read_model_description(str(path))
    fmu, messages = logged_slave(unzipped(path), md.guid, md.coSimulation.modelIdentifier,
                                 "point", logging_on=True)
    variables = {v.name: v.valueReference for v in md.modelVariables}
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.setBoolean([variables["geometric_nonlinearity"]], [True])
        fmu.setBoolean([variables["noise_enabled"]], [False])
        fmu.setReal([variables["drive_amplitude_setpoint"]], [setpoint])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.terminate()
    finally:
        fmu.freeInstance()
    number = r"([-+0-9.eE]+)"
    pattern = (rf"operating point at the drive amplitude {number} rad: peak {number} rad, drive "
               rf"frequency ratio {number}, tilt stiffening {number} and 2 f_D depth {number}, "
               rf"bounce stiffening {number} and 2 f_D depth {number}")
    found = [re.search(pattern, m) for _, _, m in messages]
    values = next(f for f in found if f).groups()
    keys = ("amplitude", "peak", "ratio", "t_mean", "t_2", "b_mean", "b_2")
    return dict(zip(keys, map(float, values)))


def test_operating_point_quadratures_agree_with_python(native_sensor):
    """The C's drive orbit (peak of the fundamental), the exact period's f_D(A) / f_D(0)
    (DriveCurve.frequency_ratio) and the tilt and bounce stiffening over the orbit, from 0.5 to
    9 mrad: within 1e-13 of the Python's (relative; the stiffening's parts against their
    size)."""
    design = preset("paper")
    terms = geometric_nonlinearity(design)
    nominal = symmetric_modal_model(design)
    curve = DriveCurve("rod", terms.theta_max, terms.torque_coefficients, np.zeros(1), 0.0)
    for a in (5e-4, 2e-3, 5e-3, 9e-3):
        c = _native_operating_point(native_sensor, a)
        p = operating_point(nominal, terms, a)
        t_2, b_2 = p.modulation()[2:]
        assert c["amplitude"] == a
        assert c["peak"] == pytest.approx(p.peak_amplitude_rad, rel=1e-13, abs=0)
        assert c["ratio"] == pytest.approx(float(curve.frequency_ratio(p.peak_amplitude_rad)),
                                           rel=1e-13, abs=0)
        for key, want in (("t_mean", p.tilt_stiffening), ("t_2", t_2),
                          ("b_mean", p.bounce_stiffening), ("b_2", b_2)):
            assert c[key] == pytest.approx(want, rel=1e-13, abs=0), (a, key)


@pytest.mark.parametrize("setpoint, match", [(0.0096, "parametric resonance"),
                                             (0.012, "range of the geometric-nonlinearity fits")],
                         ids=["parametric_resonance", "beyond_the_fits"])
def test_operating_point_errors_fail_initialisation(sensor_fmu, native_sensor, setpoint, match):
    """No steady scale factor (the tilt in its first parametric tongue) or a setpoint beyond
    the stretching's fits: initialisation fails, in both FMUs, with a message naming the
    setpoint."""
    start = {"geometric_nonlinearity": True, "drive_amplitude_setpoint": setpoint}
    python, native = (refused_initialisation_log(p, start, unzipped(p))
                      for p in (sensor_fmu, native_sensor))
    assert match in python and match in native, (python, native)
    assert "drive_amplitude_setpoint" in native


# ---------------------------------------------------------------------------- noise
@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_angle_random_walk_agrees(sensor_fmu, native_sensor, fr):
    """Noise on (the defaults: Brownian forces at 300 K, pickoff noise with its 1/f corner):
    the ARW read off the Allan deviation of rate_2_est and rate_3_est (60 s at 1 ms, tau from
    ARW_TAU_MIN_S to 0.1 s), averaged over the two axes (about 1 % statistical error), within
    5 % of the Python FMU's."""
    start = {"force_rebalance": fr, "noise_seed": 3}
    rates = np.zeros((60000, 3))
    arw = {}
    for name, path in (("python", sensor_fmu), ("native", native_sensor)):
        y = run(path, start, rates)[1:]
        arw[name] = np.mean([angle_random_walk(*allan_deviation(y[:, k], 1.0 / H),
                                               (ARW_TAU_MIN_S, 0.1)) for k in (0, 1)])
    assert arw["native"] == pytest.approx(arw["python"], rel=0.05)


def test_noise_is_seeded_and_starts_stationary(native_sensor):
    """Equal seeds give equal outputs (the initial state included), other seeds others; the
    spread of the initial rate estimate over seeds is that of the running estimate."""
    rates = np.zeros((2000, 3))
    a, b = (run(native_sensor, {"noise_seed": 5}, rates) for _ in range(2))
    np.testing.assert_array_equal(a, b)
    initial = np.array([run(native_sensor, {"noise_seed": s}, rates[:1])[0, 0]
                        for s in range(60)])
    assert np.std(initial) == pytest.approx(np.std(a[1:, 0]), rel=0.35)
    assert len(set(initial.tolist())) == initial.size


def test_state_restore_repeats_the_noisy_run(native_sensor):
    """fmi2GetFMUstate / SetFMUstate: the restored instance repeats its outputs bit for bit."""
    fmu, vr = initialized_slave(native_sensor, "restore", {"rate_step_kick": True})
    try:
        outs = [vr[n] for n in OUTPUTS]

        def steps(t0: float, n: int) -> list:
            values = []
            for k in range(n):
                fmu.setReal([vr["rate_2"]], [0.5 * (k % 3)])
                fmu.doStep(t0 + k * H, H)
                values.append(fmu.getReal(outs))
            return values

        steps(0.0, 10)
        state = fmu.getFMUstate()
        first = steps(0.01, 20)
        fmu.setFMUstate(state)
        assert steps(0.01, 20) == first
        fmu.freeFMUstate(state)
        fmu.terminate()
    finally:
        fmu.freeInstance()


# ------------------------------------------------------- damping coupling, temperature
def test_drive_tilt_damping_coupling_reads_as_a_rate_bias(sensor_fmu, native_sensor):
    """kappa_2 = 1e-4 at zero rate, force rebalance: the two FMUs agree, and the settled
    rate_3_est is the bias C_12 / g of the damping coupling (the rebalance nulls the tilt, so
    only its calibration g a w_D against the lock frequency stands between them; measured
    6e-14 apart)."""
    start = {**NOISE_OFF, "force_rebalance": True, "damping_coupling_2": 1e-4}
    rates = np.zeros((400, 3))
    python, native = run(sensor_fmu, start, rates), run(native_sensor, start, rates)
    for name in ("rate_3_est", "drive_amplitude", "angle_3_increment"):  # the excited outputs
        k = OUTPUTS.index(name)
        assert np.max(np.abs(native[:, k] - python[:, k])) <= AGREEMENT * np.max(
            np.abs(python[:, k])), name
    values = native_values(GYRO_SENSOR)
    design = Design(**{p.name: float(values[p.name]) for p in Design.parameters()})
    model = symmetric_modal_model(design.replace(damping_coupling_2=1e-4))
    bias = model.damping_matrix[0, 1] / model.g
    assert native[-1, OUTPUTS.index("rate_3_est")] == pytest.approx(bias, rel=1e-6)
    assert abs(native[-1, OUTPUTS.index("rate_2_est")]) < 1e-3 * bias


def die_ramp(n: int = 240, t0: float = 330.0, t1: float = 338.0) -> np.ndarray:
    """A die temperature ramp [K] over n steps: a rebuild every three steps."""
    return np.linspace(t0, t1, n)


@pytest.mark.parametrize("fr", [False, True], ids=["open_loop", "force_rebalance"])
def test_a_die_temperature_ramp_agrees(sensor_fmu, native_sensor, fr):
    """A die temperature ramp from 330 K (the model built there) over 8 K with the rate
    profile, Q falling with temperature: the native model follows it as the Python one does
    (rebuilds, drive phase, calibration at the reference), within 1e-9 of full scale; and the
    temperature matters far beyond that (against the run held at 330 K)."""
    temperatures = die_ramp()
    rates = profile(temperatures.size)
    start = {**NOISE_OFF, "force_rebalance": fr, "q_temperature_exponent": 1.0,
             "die_temperature": temperatures[0]}
    python = run(sensor_fmu, start, rates, temperatures=temperatures)
    native = run(native_sensor, start, rates, temperatures=temperatures)
    assert_agree(python, native, "ramp")
    held = run(native_sensor, start, rates)
    scale = np.max(np.abs(python), axis=0)
    assert np.max(np.abs(held - native)[:, :2] / scale[:2]) > 1e3 * AGREEMENT


def test_state_restore_across_a_rebuild(native_sensor):
    """A state saved at 300 K, restored after the model was rebuilt at 305 K (into the same
    and into a fresh instance): the steps after it, which rebuild again, repeat bit for bit;
    within 0.1 K of the model's temperature the input changes nothing."""
    def steps(fmu, vr, t0: float, n: int, temperature: float) -> list:
        values = []
        for k in range(n):
            fmu.setReal([vr["rate_2"], vr["die_temperature"]], [0.5 * (k % 3), temperature])
            fmu.doStep(t0 + k * H, H)
            values.append(fmu.getReal([vr[n] for n in OUTPUTS]))
        return values

    fmu, vr = initialized_slave(native_sensor, "restore", {"noise_seed": 3})
    fresh, _ = initialized_slave(native_sensor, "fresh", {"noise_seed": 9})
    try:
        steps(fmu, vr, 0.0, 10, 300.0)
        state = fmu.serializeFMUstate(fmu.getFMUstate())
        first = steps(fmu, vr, 0.01, 20, 305.0)
        fmu.setFMUstate(fmu.deSerializeFMUstate(state))
        assert steps(fmu, vr, 0.01, 20, 305.0) == first
        fresh.setFMUstate(fresh.deSerializeFMUstate(state))
        assert steps(fresh, vr, 0.01, 20, 305.0) == first
        fmu.setFMUstate(fmu.deSerializeFMUstate(state))
        held = steps(fmu, vr, 0.01, 5, 300.0)
        fmu.setFMUstate(fmu.deSerializeFMUstate(state))
        assert steps(fmu, vr, 0.01, 5, 300.09) == held  # within 0.1 K: the model is held
    finally:
        for f in (fmu, fresh):
            f.terminate()
            f.freeInstance()
