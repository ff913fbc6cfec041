"""MemsGyro.fmu: checks, agreement with python-control, exact stepping, state, errors."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import control
import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from scipy.integrate import solve_ivp

from fmu_src.checks import fmpy_validate, fmutool_check
from fmu_src.fmu_builder import build_null_fmu
from reduced_order import preset, symmetric_modal_model
from reduced_order.models.statespace import gyro_lti

MODEL = symmetric_modal_model(preset("paper"))
T_DRIVE = 1.0 / MODEL.natural_frequencies_hz[0]
OUTPUTS = ["theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot", "x_1",
           "x_1_dot"]
INPUTS = ["rate_1", "rate_2", "rate_3", "torque_1", "torque_2", "torque_3", "force_1", "accel_1"]
# FMU output order -> python-control state order (theta_1..3, x_1, dots)
TO_STATE = [0, 1, 2, 4, 5, 6, 3, 7]


class Runner:
    """A MemsGyro instance driven through fmpy's FMU2Slave API."""

    def __init__(self, path: Path, name: str = "gyro", start: dict | None = None,
                 unzipdir: str | None = None) -> None:
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.unzipdir = unzipdir or extract(str(path))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        switches = {v.name for v in md.modelVariables if v.type == "Boolean"}
        for names, setter, kind in (([k for k in start or {} if k not in switches],
                                     self.fmu.setReal, float),
                                    ([k for k in start or {} if k in switches],
                                     self.fmu.setBoolean, bool)):
            if names:
                setter([self.vr[k] for k in names], [kind(start[k]) for k in names])
        self.fmu.exitInitializationMode()
        self.t = 0.0
        self.in_vr = [self.vr[k] for k in INPUTS]
        self.out_vr = [self.vr[k] for k in OUTPUTS]

    def state(self) -> np.ndarray:
        """Outputs in python-control state order."""
        y = np.array(self.fmu.getReal(self.out_vr))
        x = np.empty(8)
        x[TO_STATE] = y
        return x

    def step(self, h: float, u: np.ndarray) -> None:
        self.fmu.setReal(self.in_vr, list(map(float, u)))
        self.fmu.doStep(self.t, h)
        self.t += h

    def run(self, h: float, inputs: np.ndarray) -> np.ndarray:
        """States at t = 0, h, 2h, ... for the held inputs ``inputs[k]`` (8 FMU inputs)."""
        out = [self.state()]
        for u in inputs:
            self.step(h, u)
            out.append(self.state())
        return np.array(out)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def rate_jump(x: np.ndarray, rates: np.ndarray, before: np.ndarray | None) -> np.ndarray:
    """``x`` after a step of the held rates from ``before`` to ``rates``: the impulse of the
    die's angular acceleration jumps the velocities by ``B_W dW`` (none before the
    first step)."""
    if before is None:
        return x
    return x + MODEL.angular_acceleration_input() @ (np.asarray(rates) - before)


def zoh_reference(x0: np.ndarray, h: float, inputs: np.ndarray, kick: bool = True) -> np.ndarray:
    """python-control reference: c2d (ZOH) of gyro_lti per constant-rate segment, with the
    velocity jump of each rate step (``kick``) or, for rate samples of a smooth motion, the
    inertial torques ``-b dW / h`` of the acceleration over the step after each change."""
    out = [np.asarray(x0, float)]
    x = out[0]
    cache = {}
    before = None
    for u in inputs:
        key = tuple(u[:3])
        if key not in cache:
            cache[key] = control.c2d(gyro_lti(MODEL, key), h, method="zoh")
        d = cache[key]
        held = np.array(u[3:], dtype=float)
        if kick:
            x = rate_jump(x, u[:3], before)
        elif before is not None:
            held[:3] -= MODEL.inertial_participation * (u[:3] - before) / h
        before = u[:3]
        x = d.A @ x + d.B @ held
        out.append(x)
    return np.array(out)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """Largest error per state channel relative to that channel's largest magnitude."""
    scale = np.max(np.abs(b), axis=0)
    scale[scale == 0] = 1.0
    return float(np.max(np.abs(a - b) / scale))


def test_fmpy_validate_and_fmutool_check(gyro_fmu):
    assert fmpy_validate(gyro_fmu) == []
    ok, report = fmutool_check(gyro_fmu)
    assert ok, report


def test_model_description_contract(gyro_fmu):
    md = read_model_description(str(gyro_fmu))
    byname = {v.name: v for v in md.modelVariables}
    for name in INPUTS:
        assert byname[name].causality == "input"
    for name in OUTPUTS:
        assert byname[name].causality == "output"
    for name in ("f_drive", "f_tilt", "f_bounce", "angular_gain"):
        assert byname[name].causality == "calculatedParameter"
    for v in md.modelVariables:  # FMI 2.0 gives Integer and Boolean variables no unit
        assert v.description and (v.unit or v.type in ("Integer", "Boolean")), v.name
    assert {v.name for v in md.modelVariables if v.type != "Real"} == {
        "noise_enabled", "noise_seed", "geometric_nonlinearity", "rate_step_kick"}
    assert md.coSimulation.canInterpolateInputs  # the rates' first derivatives
    assert byname["temperature"].unit == "K"
    assert byname["torque_1"].unit == "N.m" and byname["accel_1"].unit == "m/s2"
    assert [u.name for u in md.unitDefinitions]
    assert {o.variable.name for o in md.outputs} == set(OUTPUTS)
    assert md.defaultExperiment.stopTime and md.defaultExperiment.stepSize
    d = preset("paper")
    assert (float(byname["rotor_outer_radius"].start)
            == pytest.approx(d.rotor_outer_radius, rel=1e-15))
    with zipfile.ZipFile(gyro_fmu) as z:
        names = z.namelist()
        root = ET.fromstring(z.read("modelDescription.xml"))
    assert root.find("ModelStructure/InitialUnknowns") is not None
    assert any(n.startswith("resources/memsgyro_model_") for n in names)


def test_calculated_parameters_match_modal_analysis(gyro_fmu):
    r = Runner(gyro_fmu)
    f = r.fmu.getReal([r.vr[k] for k in ("f_drive", "f_tilt", "f_bounce", "angular_gain")])
    np.testing.assert_allclose(f, [*MODEL.natural_frequencies_hz[[0, 1, 3]], MODEL.angular_gain],
                               rtol=1e-12)
    r.close()


def _prony_pole(y: np.ndarray, h: float) -> complex:
    """Continuous pole of a single damped mode from its samples (linear prediction)."""
    A = np.c_[y[1:-1], y[:-2]]
    c = np.linalg.lstsq(A, y[2:], rcond=None)[0]
    z = np.roots([1.0, -c[0], -c[1]])
    return complex(np.log(z[np.argmax(z.imag)]) / h)


@pytest.mark.parametrize("coordinate, index", [("initial_theta_1", 0), ("initial_theta_2", 1),
                                               ("initial_theta_3", 2), ("initial_x_1", 3)])
def test_free_decay_matches_python_control(gyro_fmu, coordinate, index):
    amp = 1e-3 if index < 3 else 1e-9
    r = Runner(gyro_fmu, start={coordinate: amp})
    h = T_DRIVE / 32
    n = 3000
    got = r.run(h, np.zeros((n, 8)))
    r.close()
    x0 = np.zeros(8)
    x0[index] = amp
    t = h * np.arange(n + 1)
    ref = control.initial_response(gyro_lti(MODEL), T=t, X0=x0).states.T
    assert rel_err(got[:, [index, index + 4]], ref[:, [index, index + 4]]) < 1e-6
    pole = _prony_pole(got[:, index], h)
    expected = gyro_lti(MODEL).poles()
    expected = expected[np.argmin(np.abs(expected - pole))]
    assert abs(pole.imag - expected.imag) < 1e-9 * abs(expected.imag)  # frequency
    assert abs(pole.real - expected.real) < 1e-6 * abs(expected.real)  # decay rate


def test_sinusoidal_drive_at_constant_rate(gyro_fmu):
    h = T_DRIVE / 32
    n = 4000
    t = h * np.arange(n)
    u = np.zeros((n, 8))
    u[:, 2] = 50.0  # rate_3 [rad/s]
    # a pN.m drive torque, as the electronics give: theta_1 grows to 1.1 mrad (1e-9 N.m
    # would take it past the linear model's 0.5 rad range, where the FMU discards the step)
    u[:, 3] = 1e-12 * np.sin(2 * np.pi * MODEL.natural_frequencies_hz[0] * (t + h / 2))
    r = Runner(gyro_fmu)
    got = r.run(h, u)
    r.close()
    ref = zoh_reference(np.zeros(8), h, u)
    assert rel_err(got, ref) < 1e-6
    assert np.max(np.abs(got[:, 1])) > 1e-3 * np.max(np.abs(got[:, 0]))  # Coriolis sense motion


def _ivp_reference(x0: np.ndarray, h: float, inputs: np.ndarray) -> np.ndarray:
    """Tight-tolerance integration of the nonlinear model, segment by segment (the rate steps'
    velocity jumps between the segments)."""
    A0, B = MODEL.state_matrices()
    out = [np.asarray(x0, float)]
    x = out[0]
    before = None
    for u in inputs:
        x = rate_jump(x, u[:3], before)
        before = u[:3]
        A, _ = MODEL.state_matrices(u[:3])
        sol = solve_ivp(lambda t, y: A @ y + B @ u[3:], (0.0, h), x, method="DOP853",
                        rtol=1e-12, atol=1e-20)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def _rate_profile(n: int) -> np.ndarray:
    u = np.zeros((n, 8))
    u[:, 3] = 2e-10  # torque_1
    u[n // 4:, 1] = 20.0  # rate_2 steps
    u[n // 2:, 2] = -35.0  # rate_3 steps
    u[3 * n // 4:, 0] = 10.0  # rate_1 steps
    u[:, 6] = 1e-7  # force_1
    return u


def test_piecewise_constant_rates_match_tight_integration(gyro_fmu):
    """True rate steps (``rate_step_kick``): the tight integration of the piecewise-constant
    rates with the velocity jumps, and python-control's ZOH map."""
    h = T_DRIVE / 16
    u = _rate_profile(400)
    x0 = np.array([1e-3, 0, 0, 1e-9, 0, 0, 0, 0])
    r = Runner(gyro_fmu, start={"initial_theta_1": 1e-3, "initial_x_1": 1e-9,
                                "rate_step_kick": 1})
    got = r.run(h, u)
    r.close()
    assert rel_err(got, _ivp_reference(x0, h, u)) < 1e-6
    assert rel_err(got, zoh_reference(x0, h, u)) < 1e-9


@pytest.mark.parametrize("kick", [0, 1])
def test_rates_changing_every_step_are_exact(gyro_fmu, kick):
    """A new rate sample every step, as true steps or as samples of a smooth motion (the
    acceleration over each step its change over the step): python-control's ZOH maps."""
    h = T_DRIVE / 32
    n = 600
    t = h * np.arange(n)
    u = np.zeros((n, 8))
    u[:, 1] = 30.0 * np.sin(2 * np.pi * 500 * t)  # a new rate every step
    u[:, 2] = 5.0 + 1e4 * t  # ramp
    u[:, 3] = 2e-10
    r = Runner(gyro_fmu, start={"initial_theta_1": 1e-3, "rate_step_kick": kick})
    got = r.run(h, u)
    r.close()
    x0 = np.r_[1e-3, np.zeros(7)]
    assert rel_err(got, zoh_reference(x0, h, u, kick=bool(kick))) < 1e-9


def test_result_independent_of_communication_step(gyro_fmu):
    # true rate steps, piecewise constant on the coarsest grid (T_drive / 4): every run sees the
    # same motion
    coarse = T_DRIVE / 4
    n_coarse = 240
    u_coarse = _rate_profile(n_coarse)
    finals = {}
    for k in (1, 2, 4, 8, 16):  # h = T/4 ... T/64
        h = coarse / k
        r = Runner(gyro_fmu, name=f"h{k}", start={"initial_theta_1": 1e-3, "rate_step_kick": 1})
        states = r.run(h, np.repeat(u_coarse, k, axis=0))
        r.close()
        finals[k] = states[::k]
    for k in (2, 4, 8, 16):
        assert rel_err(finals[k], finals[1]) < 1e-6


def test_variable_step_sizes(gyro_fmu):
    rng = np.random.default_rng(3)
    steps = rng.uniform(0.2, 1.0, 200) * T_DRIVE / 8
    r = Runner(gyro_fmu, start={"initial_theta_1": 1e-3})
    u = np.zeros(8)
    u[2] = 40.0
    for h in steps:
        r.step(h, u)
    got = r.state()
    r.close()
    x = np.r_[1e-3, np.zeros(7)]
    A, _ = MODEL.state_matrices((0.0, 0.0, 40.0))
    from scipy.linalg import expm

    x = expm(A * steps.sum()) @ x
    assert np.max(np.abs(got - x) / np.max(np.abs(x.reshape(2, 4)), axis=1).repeat(4)) < 1e-9


def test_fmu_state_restore_repeats_trajectory(gyro_fmu):
    r = Runner(gyro_fmu, start={"initial_theta_1": 1e-3})
    h = T_DRIVE / 20
    u = _rate_profile(200)
    r.run(h, u[:50])
    saved = r.fmu.getFMUstate()
    blob = r.fmu.serializeFMUstate(saved)
    t_saved = r.t
    first = r.run(h, u[50:])
    r.fmu.setFMUstate(saved)
    r.t = t_saved
    again = r.run(h, u[50:])
    np.testing.assert_array_equal(first, again)
    r.fmu.setFMUstate(r.fmu.deSerializeFMUstate(blob))
    r.t = t_saved
    np.testing.assert_array_equal(r.run(h, u[50:]), first)
    r.fmu.freeFMUstate(saved)
    r.close()


def test_two_instances_and_another_fmu_in_one_process(gyro_fmu, tmp_path):
    null = build_null_fmu(tmp_path)
    a = Runner(gyro_fmu, name="a", start={"initial_theta_1": 1e-3})
    b = Runner(gyro_fmu, name="b", start={"initial_theta_2": 2e-3})
    md = read_model_description(str(null))
    n = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(null)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="null")
    n.instantiate()
    n.setupExperiment(startTime=0.0)
    n.enterInitializationMode()
    n.exitInitializationMode()
    h = T_DRIVE / 16
    zeros = np.zeros((100, 8))
    xa = a.run(h, zeros)
    xb = b.run(h, zeros)
    for k in range(10):
        n.doStep(k * h, h)
    assert n.getReal([v.valueReference for v in md.modelVariables if v.name == "theta_1"]) == [0.0]
    ref_a = zoh_reference(np.r_[1e-3, np.zeros(7)], h, zeros)
    ref_b = zoh_reference(np.r_[0, 2e-3, np.zeros(6)], h, zeros)
    assert rel_err(xa[:, :3], ref_a[:, :3]) < 1e-9 and np.all(xa[:, 1] == 0)
    assert rel_err(xb[:, :3], ref_b[:, :3]) < 1e-9 and np.all(xb[:, 0] == 0)
    a.close(), b.close()
    n.terminate()
    n.freeInstance()


def test_simulate_fmu_default_experiment(gyro_fmu):
    res = simulate_fmu(str(gyro_fmu), start_values={"initial_theta_1": 1e-3})
    md = read_model_description(str(gyro_fmu))
    assert res["time"][-1] == pytest.approx(float(md.defaultExperiment.stopTime))
    x0 = np.r_[1e-3, np.zeros(7)]
    ref = control.initial_response(gyro_lti(MODEL), T=res["time"], X0=x0).outputs[0]
    assert np.max(np.abs(res["theta_1"] - ref)) < 1e-6 * 1e-3


BAD_PARAMETERS = [("tether_length", -1e-6), ("poissons_ratio", 0.6), ("rotor_fill_factor", 1.5),
                  ("density", float("nan")), ("Q_tilt", 0.0)]


def test_bad_parameter_fails_initialisation_naming_it(gyro_fmu):
    """Each bad value: fmi2ExitInitializationMode returns fmi2Error (not fatal), the instance's
    own logger gets a line naming the parameter, and the next instance runs.

    In a subprocess: fmpy's native logger proxy keeps a pointer to the Python logger of the last
    ``simulate_fmu(logger=...)`` after that call returns (README, known issues)."""
    script = textwrap.dedent(f"""
        import math
        from fmpy import simulate_fmu
        from fmpy.fmi1 import FMICallException
        keep = []
        for name, value in {BAD_PARAMETERS!r}:
            messages = []
            def logger(env, instance, status, category, message, messages=messages):
                messages.append((status, message.decode()))
            keep.append(logger)
            try:
                simulate_fmu({str(gyro_fmu)!r}, start_values={{name: value}}, logger=logger)
                print("NO-ERROR", name)
            except FMICallException as exc:
                named = any(s == 3 and name in text for s, text in messages)
                print("RAISED", name, exc.status, named, str(exc).split()[0])
        res = simulate_fmu({str(gyro_fmu)!r}, stop_time=1e-4, logger=keep[-1],
                           start_values={{"initial_theta_1": 1e-3}})
        print("ALIVE", res["theta_1"][0], all(math.isfinite(v) for v in res["theta_1"]))
    """).replace("nan)", "float('nan'))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[-1] == "ALIVE 0.001 True", lines
    for name, _ in BAD_PARAMETERS:
        assert f"RAISED {name} 3 True fmi2ExitInitializationMode" in lines, (name, lines)


def test_nan_input_rejected_and_state_unchanged(gyro_fmu):
    r = Runner(gyro_fmu, name="nan", start={"initial_theta_1": 1e-3})
    h = T_DRIVE / 16
    r.run(h, np.zeros((10, 8)))
    before = r.state()
    bad = np.zeros(8)
    bad[4] = float("nan")
    r.fmu.setReal(r.in_vr, list(bad))
    with pytest.raises(FMICallException):
        r.fmu.doStep(r.t, h)
    np.testing.assert_array_equal(r.state(), before)
    bad[4] = float("inf")
    r.fmu.setReal(r.in_vr, list(bad))
    with pytest.raises(FMICallException):
        r.fmu.doStep(r.t, h)
    np.testing.assert_array_equal(r.state(), before)
    r.step(h, np.zeros(8))  # good inputs again: stepping resumes
    assert not np.array_equal(r.state(), before)
    r.close()


@pytest.mark.slow
def test_runs_in_a_fresh_venv_with_only_fmpy_numpy_scipy(gyro_fmu, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "numpy", "scipy", "fmpy"], check=True,
                   timeout=600)
    script = textwrap.dedent(f"""
        import importlib.util, sys
        for mod in ("reduced_order", "fmu_src", "control", "pythonfmu", "matplotlib"):
            assert importlib.util.find_spec(mod) is None, mod
        from fmpy import simulate_fmu
        r = simulate_fmu({str(gyro_fmu)!r}, start_values={{"initial_theta_1": 1e-3}},
                         input=None, output=["theta_1"])
        print(len(r), abs(r["theta_1"]).max())
    """)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    out = subprocess.run([str(py), "-c", script], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    rows, peak = out.stdout.split()
    assert int(rows) > 100 and float(peak) == pytest.approx(1e-3, rel=1e-6)


def test_imperfect_device_parameters_match_python_control(gyro_fmu):
    from reduced_order.models.reductors import imperfect_modal_model
    from reduced_order.physics.imperfect_device import ImperfectDevice
    from reduced_order.physics.imperfect_tethers import TetherDeviation

    design = preset("paper")
    start = {"tether1_d_width": -0.01 * design.tether_width, "tether2_angle": np.radians(0.3),
             "tether3_skew": np.radians(0.01), "initial_theta_1": 1e-3}
    devs = (TetherDeviation(width=start["tether1_d_width"]),
            TetherDeviation(angle=start["tether2_angle"]),
            TetherDeviation(skew=start["tether3_skew"]), TetherDeviation())
    model = imperfect_modal_model(ImperfectDevice(design, devs))
    r = Runner(gyro_fmu, name="imperfect", start=start)
    f = r.fmu.getReal([r.vr[k] for k in ("f_drive", "f_tilt", "tilt_split")])
    fc = model.coupled_frequencies_hz()
    np.testing.assert_allclose(f, [fc[0], fc[1], fc[2] - fc[1]], rtol=1e-10)
    assert f[2] > 10.0  # the width and angle errors split the tilt pair
    h = T_DRIVE / 32
    got = r.run(h, np.zeros((1500, 8)))
    r.close()
    t = h * np.arange(1501)
    ref = control.initial_response(gyro_lti(model), T=t, X0=np.r_[1e-3, np.zeros(7)]).states.T
    rotations = [0, 1, 2, 4, 5, 6]
    assert rel_err(got[:, rotations], ref[:, rotations]) < 1e-6
    # the skew couples drive and tilt elastically: the free drive vibration excites tilt
    assert np.max(np.abs(got[:, 1])) > 1e-4 * 1e-3


def test_bad_deviation_parameter_names_it(gyro_fmu):
    script = textwrap.dedent(f"""
        from fmpy import simulate_fmu
        try:
            simulate_fmu({str(gyro_fmu)!r}, start_values={{"tether2_d_width": -5e-6}},
                         debug_logging=True)
        except Exception as exc:
            print("RAISED", exc)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300)
    assert "RAISED" in out.stdout and "tether2_d_width" in out.stdout, out.stdout
