"""The native MemsGyro.fmu (C step, device baked at build time) against the Python
MemsGyro.fmu: the same trajectories through fmpy's FMU2Slave (noise off, rates changing every
step, a resonant drive torque; smooth, kicked and input-derivative rates; a variable step; runs
that switch between constant and variable steps, taking the same path as the Python stepper at
every step; the drive-tilt damping coupling; the material at other temperatures), the
Brownian noise's equipartition, and an FMU state restore that repeats the trajectory (also
across the point where a step size gets its Dyson anchors)."""

from __future__ import annotations

import json
import math
import re
import struct

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmu_slave import initialized_slave, refused_initialisation_log

from fmu_src.native.memsgyro_data import MEMS_GYRO
from fmu_src.native_build import build_native_fmu, native_values
from reduced_order.constants import BOLTZMANN
from reduced_order.models.reductors import device_modal_model
from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import deviations_from_parameters
from reduced_order.physics.temperature import material_scaling
from reduced_order.signals import MEMS_GYRO_OUTPUTS, TETHER_DEVIATIONS

OUTPUTS = tuple(p.name for p in MEMS_GYRO_OUTPUTS)
INPUTS = ("rate_1", "rate_2", "rate_3", "torque_1", "torque_2", "torque_3", "force_1", "accel_1")
RATES = INPUTS[:3]
#: tether deviations of the imperfect device (drive-tilt-bounce elastic coupling)
PERTURBATIONS = ("tether1.width=-1%", "tether2.angle=0.5deg", "tether3.skew=0.2deg",
                 "tether4.thickness=-20nm")
#: agreement of the two FMUs, relative to each output's largest magnitude in the run
AGREEMENT = 1e-10


def device_values(perturbations=()) -> dict:
    """The build-time parameter values of the paper device with ``perturbations``."""
    return native_values(MEMS_GYRO, "paper", perturbations=list(perturbations) or None)


def device_model(values: dict):
    """The Python ModalModel of the device of ``values``."""
    design = Design(**{p.name: float(values[p.name]) for p in Design.parameters()})
    deviations = deviations_from_parameters(
        design, {p.name: float(values[p.name]) for p in TETHER_DEVIATIONS})
    return device_modal_model(design, deviations)


@pytest.fixture(scope="module")
def paper_native(native_fmu_dir):
    """``(native MemsGyro.fmu of the paper device, its build-time values)``."""
    return native_fmu_dir / "MemsGyro.fmu", device_values()


@pytest.fixture(scope="module")
def imperfect_native(tmp_path_factory):
    """``(native MemsGyro.fmu of the imperfect device, its build-time values)``."""
    values = device_values(PERTURBATIONS)
    path = build_native_fmu(MEMS_GYRO, tmp_path_factory.mktemp("native_imperfect"), values,
                            windows=False)
    return path, values


def deviation_parameters(values: dict) -> dict:
    """The tether deviation parameters of ``values`` (run-time parameters of the Python FMU)."""
    return {p.name: values[p.name] for p in TETHER_DEVIATIONS}


class Excitation:
    """The inputs of a comparison run at time ``t`` [s]: rates that change at every step (a
    sine on each axis and a 3 rad/s step at ``t_step``), a drive torque at the drive frequency,
    small tilt torques at the drive frequency (force rebalance), a bounce force at the bounce
    frequency and a 2 kHz die acceleration."""

    def __init__(self, f_drive: float, f_bounce: float, t_step: float) -> None:
        self.f_drive, self.f_bounce, self.t_step = f_drive, f_bounce, t_step

    def __call__(self, t: float) -> list[float]:
        step = 3.0 if t >= self.t_step else 0.0
        return [2.0 + 4.0 * math.sin(2 * math.pi * 700 * t) + step,
                5.0 * math.sin(2 * math.pi * 500 * t) + step,
                -1.0 + 4.0 * math.sin(2 * math.pi * 300 * t),
                1e-10 * math.cos(2 * math.pi * self.f_drive * t),
                1e-15 * math.sin(2 * math.pi * self.f_drive * t),
                -2e-15 * math.cos(2 * math.pi * self.f_drive * t),
                1e-12 * math.sin(2 * math.pi * self.f_bounce * t),
                10.0 * math.sin(2 * math.pi * 2000.0 * t)]

    def rate_derivatives(self, t: float) -> list[float]:
        """The time derivatives of the rate sines [rad/s^2]."""
        return [4.0 * 2 * math.pi * 700 * math.cos(2 * math.pi * 700 * t),
                5.0 * 2 * math.pi * 500 * math.cos(2 * math.pi * 500 * t),
                4.0 * 2 * math.pi * 300 * math.cos(2 * math.pi * 300 * t)]


def run(path, steps, inputs, start=None, derivatives=None) -> np.ndarray:
    """The outputs after each step of ``steps`` [s] of the FMU at ``path`` with the inputs
    ``inputs(t)`` (and rate derivatives ``derivatives(t)``) at each step start."""
    fmu, vr = initialized_slave(path, "compare", start)
    in_vr, out_vr = [vr[n] for n in INPUTS], [vr[n] for n in OUTPUTS]
    rate_vr = [vr[n] for n in RATES]
    out = np.empty((len(steps), len(OUTPUTS)))
    t = 0.0
    try:
        for k, h in enumerate(steps):
            fmu.setReal(in_vr, inputs(t))
            if derivatives is not None:
                fmu.setRealInputDerivatives(rate_vr, [1, 1, 1], derivatives(t))
            fmu.doStep(t, h)
            t += h
            out[k] = fmu.getReal(out_vr)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return out


def relative_disagreement(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """The largest difference of each output over the run, relative to its largest
    magnitude in ``reference``."""
    scale = np.max(np.abs(reference), axis=0)
    assert np.all(scale > 0.0), scale  # every output is excited
    return np.max(np.abs(other - reference), axis=0) / scale


def compare(gyro_fmu, native, n_steps=1200, start=None, derivatives=False, steps=None,
            python_start=None):
    """The relative disagreement of the native and the Python FMU (the Python one given the
    device's tether deviations and ``python_start``, the design fields the native one bakes,
    at run time) over a run at h = T_drive / 32."""
    path, values = native
    model = device_model(values)
    h = model.communication_step()
    steps = [h] * n_steps if steps is None else steps
    excitation = Excitation(model.drive_frequency_hz, float(model.coupled_frequencies_hz()[3]),
                            t_step=0.4 * sum(steps))
    rates = excitation.rate_derivatives if derivatives else None
    start = {"noise_enabled": 0, **(start or {})}
    python = run(gyro_fmu, steps, excitation,
                 {**start, **deviation_parameters(values), **(python_start or {})}, rates)
    return relative_disagreement(python, run(path, steps, excitation, start, rates))


def test_paper_device_agrees_with_the_python_fmu(gyro_fmu, paper_native):
    """Paper device, rates changing every step, resonant drive: within 1e-10 of full scale
    (measured 2.9e-13 over 1200 steps: the two share the anchor grid)."""
    assert np.max(compare(gyro_fmu, paper_native)) < AGREEMENT


def test_imperfect_device_agrees_with_the_python_fmu(gyro_fmu, imperfect_native):
    """An imperfect device (elastic drive-tilt-bounce coupling: one coupled block): within
    1e-10 of full scale (measured 5.1e-13)."""
    assert np.max(compare(gyro_fmu, imperfect_native)) < AGREEMENT


def test_damping_parameters_agree_with_the_python_fmu(gyro_fmu, paper_native):
    """Run-time quality factors and anisodamping (Q_tilt_2, Q_tilt_3, damping_axis_angle) and
    initial conditions (measured 8.4e-14)."""
    start = {"Q_drive": 500.0, "Q_tilt": 50.0, "Q_tilt_2": 40.0, "Q_tilt_3": 0.0,
             "Q_bounce": 20.0, "damping_axis_angle": 0.3, "initial_theta_2": 1e-5,
             "initial_x_1": 1e-11}
    assert np.max(compare(gyro_fmu, paper_native, 600, start)) < AGREEMENT


def test_drive_tilt_damping_coupling_agrees_with_the_python_fmu(gyro_fmu, paper_native):
    """Run-time drive-tilt damping couplings kappa_2, kappa_3 (measured 1.4e-13)."""
    start = {"damping_coupling_2": 1e-4, "damping_coupling_3": -3e-4, "Q_drive": 2000.0}
    assert np.max(compare(gyro_fmu, paper_native, 600, start)) < AGREEMENT


def test_an_active_damper_fails_initialisation_as_in_python(gyro_fmu, paper_native):
    """Couplings that make the damping matrix indefinite (strong anisodamping at 45 degrees):
    both FMUs refuse them with the same message."""
    start = {"Q_tilt_2": 100.0, "Q_tilt_3": 1e4, "damping_axis_angle": math.pi / 4,
             "damping_coupling_2": 0.5, "damping_coupling_3": -0.5}
    pattern = r"damping_coupling_2 = \S+ and damping_coupling_3 = \S+ make the damping matrix " \
              r"indefinite \(an active damper\) with this tilt damping"
    want = re.search(pattern, refused_initialisation_log(gyro_fmu, start))
    got = re.search(pattern, refused_initialisation_log(paper_native[0], start))
    assert want and got and got.group(0) == want.group(0)


#: the material of the temperature runs: Q falling with temperature
WARM_MATERIAL = {"q_temperature_exponent": 1.5}


@pytest.mark.parametrize("temperature", [233.15, 358.15])
def test_the_material_at_temperature_agrees_with_the_python_fmu(gyro_fmu, imperfect_native,
                                                                temperature):
    """The imperfect device at -40 C and 85 C (frequencies, inertias, damping scaled by
    similarity): within 1e-10 of full scale (measured 1.9e-13, 8.2e-14)."""
    start = {**WARM_MATERIAL, "temperature": temperature, "damping_coupling_3": 1e-4}
    assert np.max(compare(gyro_fmu, imperfect_native, 600, start)) < AGREEMENT


def test_calculated_parameters_follow_the_temperature(gyro_fmu, paper_native):
    """At 358.15 K f_drive, f_tilt, f_bounce and tilt_split are the Python FMU's (to rounding)
    and those at 298.15 K times the material's frequency ratio sqrt(e s) of the two
    temperatures; angular_gain = g / M_T keeps its value."""
    path, values = paper_native
    design = Design(**{p.name: float(values[p.name]) for p in Design.parameters()})
    hot, room = ({**WARM_MATERIAL, "temperature": t} for t in (358.15, 298.15))
    native_hot, native_room = (np.array(calculated_parameters(path, s)) for s in (hot, room))
    np.testing.assert_allclose(native_hot, calculated_parameters(gyro_fmu, hot), rtol=1e-13)
    ratio = (material_scaling(design, 358.15).frequency_ratio
             / material_scaling(design, 298.15).frequency_ratio)
    assert ratio < 1.0 - 1e-3  # silicon softens: about -31 ppm/K
    np.testing.assert_allclose(native_hot, native_room * [ratio, ratio, ratio, 1.0, ratio],
                               rtol=1e-13)


def test_temperature_zero_leaves_the_material_at_the_reference(paper_native):
    """temperature 0 (no Brownian forces): the device of reference_temperature."""
    path, values = paper_native
    reference = {"temperature": values["reference_temperature"]}
    assert calculated_parameters(path, {"temperature": 0.0}) == calculated_parameters(
        path, reference)


def test_rate_step_kick_agrees_with_the_python_fmu(gyro_fmu, paper_native):
    """rate_step_kick: every change of the samples is a velocity jump -M^-1 b dW (measured
    1.7e-13)."""
    start = {"rate_step_kick": 1}
    assert np.max(compare(gyro_fmu, paper_native, 600, start)) < AGREEMENT


def test_input_derivatives_agree_with_the_python_fmu(gyro_fmu, imperfect_native):
    """Rate derivatives set every step: the rate linear over the step, Coriolis at its mean
    (measured 4.0e-13)."""
    assert np.max(compare(gyro_fmu, imperfect_native, 600, derivatives=True)) < AGREEMENT


def variable_steps(h: float, n: int, k0: int = 0) -> list[float]:
    """``n`` step sizes that differ at every step, about ``h`` (between h / 2 and 3 h / 2)."""
    return [h * (1.0 + 0.5 * math.sin(0.7 * k)) for k in range(k0, k0 + n)]


@pytest.mark.parametrize("device", ["paper_native", "imperfect_native"])
def test_variable_steps_agree_with_the_python_fmu(gyro_fmu, device, request):
    """A step that changes at every step (never anchored: the direct path of the native FMU,
    one matrix exponential per block at the actual step and rates; the eigen path of the Python
    one): within 1e-10 (measured 2.3e-14 for the paper device, 2.5e-13 for the imperfect one's
    coupled block)."""
    native = request.getfixturevalue(device)
    h = device_model(native[1]).communication_step()
    assert np.max(compare(gyro_fmu, native, steps=variable_steps(h, 300))) < AGREEMENT


#: byte layout of the native FMU state's header (native_fmu.c StateHeader): magic, format,
#: GUID digest, n_values, n_dynamic, n_streams, time, last successful time, initialized
_NATIVE_HEADER = struct.Struct("<8s5Q2dQ")
#: the decision state in the native MemsGyro's dynamic state (memsgyro.c DYN_RUN_STEP ...):
#: after the previous rate sample, the run's step and count, the number of anchored step sizes
#: and those
_NATIVE_DECISION = 4


def native_decision(fmu) -> dict:
    """The decision state of a native MemsGyro instance, read from its serialised FMU state,
    in the form of ``ExactStepper.decision_state``."""
    state = fmu.getFMUstate()
    try:
        blob = bytes(fmu.serializeFMUstate(state))
    finally:
        fmu.freeFMUstate(state)
    header = _NATIVE_HEADER.unpack_from(blob)
    n_values, n_dynamic = header[3], header[4]
    dyn = struct.unpack_from(f"<{n_dynamic}d", blob, _NATIVE_HEADER.size + 8 * n_values)
    run_step, run_count, n_anchored = dyn[_NATIVE_DECISION:_NATIVE_DECISION + 3]
    first = _NATIVE_DECISION + 3
    return {"anchored_steps": list(dyn[first:first + int(n_anchored)]), "run_step": run_step,
            "run_count": int(run_count)}


def python_decision(fmu) -> dict:
    """The stepper's decision state of a Python MemsGyro instance, read from the JSON header
    of its serialised FMU state (fmu_src.slave_base: magic, size, header)."""
    state = fmu.getFMUstate()
    try:
        blob = bytes(fmu.serializeFMUstate(state))
    finally:
        fmu.freeFMUstate(state)
    magic = b"GYROFMU-STATE\x00\x01\x00"
    assert blob.startswith(magic)
    (size,) = struct.unpack_from("<Q", blob, len(magic))
    start = len(magic) + 8
    return json.loads(blob[start:start + size])["extra"]["stepper"]


def lockstep(fmus, steps, inputs) -> tuple[list[np.ndarray], list[list[dict]]]:
    """The outputs after each step of ``steps`` [s] of the ``(fmu, vr, decision)`` triples
    stepped together with the inputs ``inputs(t)``, and each one's decision state after each
    step (``decision(fmu)``)."""
    outs = [np.empty((len(steps), len(OUTPUTS))) for _ in fmus]
    decisions = [[] for _ in fmus]
    t = 0.0
    for k, h in enumerate(steps):
        u = inputs(t)
        for (fmu, vr, decision), out, seen in zip(fmus, outs, decisions):
            fmu.setReal([vr[n] for n in INPUTS], u)
            fmu.doStep(t, h)
            out[k] = fmu.getReal([vr[n] for n in OUTPUTS])
            seen.append(decision(fmu))
        t += h
    return outs, decisions


def test_constant_and_variable_steps_take_the_python_paths(gyro_fmu, paper_native):
    """40 constant steps (anchored at the 32nd), variable steps, the anchored step again (Dyson
    at once), 40 steps of a new size (anchored at the 32nd): after every step the native
    decision state is the Python stepper's (both switch paths at the same steps), and the
    outputs agree within 1e-10 of full scale (measured 2.6e-14)."""
    path, values = paper_native
    model = device_model(values)
    h = model.communication_step()
    steps = ([h] * 40 + variable_steps(h, 100) + [h] * 40 + [0.75 * h] * 40)
    excitation = Excitation(model.drive_frequency_hz, float(model.coupled_frequencies_hz()[3]),
                            t_step=0.4 * sum(steps))
    start = {"noise_enabled": 0}
    python, vr = initialized_slave(gyro_fmu, "python", {**start, **deviation_parameters(values)})
    native, nvr = initialized_slave(path, "native", start)
    try:
        (reference, other), (expected, decisions) = lockstep(
            [(python, vr, python_decision), (native, nvr, native_decision)], steps, excitation)
    finally:
        for fmu in (python, native):
            fmu.terminate()
            fmu.freeInstance()
    assert decisions == expected
    assert expected[-1]["anchored_steps"] == [h, 0.75 * h]  # both sizes anchored
    assert [d["anchored_steps"] for d in expected[30:32]] == [[], [h]]  # at the 32nd step
    assert np.max(relative_disagreement(reference, other)) < AGREEMENT


def stationary_variances(path, start, h, n_steps, n_skip) -> np.ndarray:
    """The mean square of each output after ``n_skip`` steps of a zero-input run."""
    fmu, vr = initialized_slave(path, "noisy", start)
    out_vr = [vr[n] for n in OUTPUTS]
    total, count = np.zeros(len(OUTPUTS)), 0
    try:
        for k in range(n_steps):
            fmu.doStep(k * h, h)
            if k >= n_skip:
                total += np.square(fmu.getReal(out_vr))
                count += 1
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return total / count


def test_thermal_noise_is_in_equipartition(paper_native):
    """Noise on, zero inputs, Q = 10 (a short correlation time): each coordinate's stationary
    variance is k_B T / K_ii and each velocity's k_B T / M_ii within 5 % over 1.2e5 steps of a
    quarter drive period (about 6000 energy decay times of the drive; seeds 1 to 5 measured
    within 2 %; about 1 s)."""
    path, values = paper_native
    model = device_model(values)
    temperature = 300.0
    start = {"noise_enabled": 1, "noise_seed": 7, "temperature": temperature, "Q_drive": 10.0,
             "Q_tilt": 10.0, "Q_bounce": 10.0}
    h = 0.25 / model.drive_frequency_hz
    measured = stationary_variances(path, start, h, 120_000, 2_000)
    kt = BOLTZMANN * temperature
    coordinates = kt / np.diag(model.stiffness_matrix)
    velocities = kt / np.diag(model.mass_matrix)
    expected = np.concatenate((coordinates[:3], velocities[:3], coordinates[3:], velocities[3:]))
    np.testing.assert_allclose(measured, expected, rtol=0.05)


def steps_from(fmu, vr, excitation, steps, k0, n) -> np.ndarray:
    """The outputs after the steps k0 .. k0 + n - 1 of the step sizes ``steps`` [s] with the
    inputs ``excitation(t)``."""
    in_vr, out_vr = [vr[name] for name in INPUTS], [vr[name] for name in OUTPUTS]
    out = []
    for k in range(k0, k0 + n):
        t = math.fsum(steps[:k])
        fmu.setReal(in_vr, excitation(t))
        fmu.doStep(t, steps[k])
        out.append(fmu.getReal(out_vr))
    return np.array(out)


def restore_schedule(h: float, kind: str) -> list[float]:
    """The step sizes of a restore run: constant, or 10 variable steps, 45 of h (anchored at
    step 41), 25 variable, 30 of h (anchored already), 40 of 0.8 h (anchored at step 141)."""
    if kind == "constant":
        return [h] * 150
    return (variable_steps(h, 10) + [h] * 45 + variable_steps(h, 25, 10) + [h] * 30
            + [0.8 * h] * 40)


@pytest.mark.parametrize("kind, saved_at", [("constant", 30), ("mixed", 30), ("mixed", 70),
                                            ("mixed", 120)])
def test_a_restored_state_repeats_the_trajectory(paper_native, kind, saved_at):
    """Noise on, rates changing: a state saved mid-run, restored into the same instance and
    into a fresh one (empty memos), repeats the steps that followed it bit for bit; with mixed
    constant and variable steps saved within a run of equal steps before it is anchored (30),
    between variable steps with a step size anchored (70) and before a new size is anchored
    (120): the decision state is part of the FMU state."""
    path, values = paper_native
    h = device_model(values).communication_step()
    steps = restore_schedule(h, kind)
    excitation = Excitation(14700.0, 25200.0, t_step=40 * h)
    start = {"noise_enabled": 1, "noise_seed": 3}
    first, vr = initialized_slave(path, "first", start)
    fresh, _ = initialized_slave(path, "fresh", start)
    n = len(steps) - saved_at
    try:
        steps_from(first, vr, excitation, steps, 0, saved_at)
        blob = first.serializeFMUstate(first.getFMUstate())
        reference = steps_from(first, vr, excitation, steps, saved_at, n)
        first.setFMUstate(first.deSerializeFMUstate(blob))
        again = steps_from(first, vr, excitation, steps, saved_at, n)
        fresh.setFMUstate(fresh.deSerializeFMUstate(blob))
        restored = steps_from(fresh, vr, excitation, steps, saved_at, n)
    finally:
        for fmu in (first, fresh):
            fmu.terminate()
            fmu.freeInstance()
    assert np.array_equal(reference, again)
    assert np.array_equal(reference, restored)


CALCULATED = ("f_drive", "f_tilt", "f_bounce", "angular_gain", "tilt_split")


def calculated_parameters(path, start) -> list[float]:
    """The calculated parameters of an initialised instance."""
    fmu, vr = initialized_slave(path, "calculated", start)
    try:
        return fmu.getReal([vr[n] for n in CALCULATED])
    finally:
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.parametrize("device", ["paper_native", "imperfect_native"])
def test_calculated_parameters_are_the_python_fmus(gyro_fmu, device, request):
    """f_drive, f_tilt, f_bounce, angular_gain and tilt_split: the Python FMU's values."""
    path, values = request.getfixturevalue(device)
    python = calculated_parameters(gyro_fmu, deviation_parameters(values))
    assert calculated_parameters(path, {}) == python


def test_a_tilt_quality_factor_below_its_minimum_fails_initialisation(paper_native):
    """Q_tilt_2 is 0 (= Q_tilt) or at least Q_tilt's minimum: 0.05 fails initialisation."""
    with pytest.raises(FMICallException):
        initialized_slave(paper_native[0], "bad", {"Q_tilt_2": 0.05})
