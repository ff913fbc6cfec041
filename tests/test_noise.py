"""Brownian noise of the modal model: equipartition and its exact discretisation.

* The stationary covariance of the Lyapunov equation is equipartition, k_B T K^-1 and
  k_B T M^-1, for the symmetric device at rest and rotating (gyroscopic forces do no work) and
  for an imperfect device with coupled M and K.
* The covariance a step adds (Van Loan) keeps equipartition stationary for any step:
  P = Phi P Phi^T + Q(h).
* Independent route: an ensemble stepped with the exact map and Gaussian draws of Q(h) reaches
  <q_i^2> = k_B T / K_i and <q_i'^2> = k_B T / M_i within 10 %, for two steps 10x apart.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from reduced_order import preset, symmetric_modal_model
from reduced_order.constants import BOLTZMANN
from reduced_order.models.noise import (
    equipartition_covariance,
    noise_input,
    stationary_covariance,
    step_covariance,
)
from reduced_order.models.reductors import imperfect_modal_model
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import TetherDeviation

DESIGN = preset("paper")
MODEL = symmetric_modal_model(DESIGN)
T_DRIVE = 1.0 / MODEL.natural_frequencies_hz[0]
TEMPERATURE = 300.0


def _imperfect():
    devs = (TetherDeviation(width=-0.01 * DESIGN.tether_width), TetherDeviation(angle=0.005),
            TetherDeviation(skew=2e-4), TetherDeviation())
    return imperfect_modal_model(ImperfectDevice(DESIGN, devs))


def _relative(P: np.ndarray, ref: np.ndarray) -> float:
    d = np.sqrt(np.diag(ref))
    return float(np.max(np.abs(P - ref) / np.outer(d, d)))


def test_equipartition_closed_form_of_the_symmetric_device():
    P = equipartition_covariance(MODEL, TEMPERATURE)
    kt = BOLTZMANN * TEMPERATURE
    np.testing.assert_allclose(np.diag(P), np.r_[kt / MODEL.stiffness, kt / MODEL.mass],
                               rtol=1e-14)
    assert np.count_nonzero(P - np.diag(np.diag(P))) == 0


@pytest.mark.parametrize("rates", [(0.0, 0.0, 0.0), (3.0, 10.0, -5.0)])
@pytest.mark.parametrize("coupled", [False, True])
def test_stationary_covariance_is_equipartition(rates, coupled):
    model = _imperfect() if coupled else MODEL
    assert model.is_coupled == coupled
    P = stationary_covariance(model, TEMPERATURE, rates)
    assert _relative(P, equipartition_covariance(model, TEMPERATURE)) < 1e-10


@pytest.mark.parametrize("h", [T_DRIVE / 32, 10 * T_DRIVE / 32, 1e-3])
@pytest.mark.parametrize("coupled", [False, True])
def test_step_covariance_keeps_equipartition_for_any_step(h, coupled):
    model = _imperfect() if coupled else MODEL
    A, _ = model.state_matrices((0.0, 4.0, -2.0))
    L = noise_input(model, TEMPERATURE)
    P = equipartition_covariance(model, TEMPERATURE)
    Q = step_covariance(A, L @ L.T, h, scale=np.sqrt(np.diag(P)))
    Phi = expm(A * h)
    assert _relative(Phi @ P @ Phi.T + Q, P) < 1e-10
    # and Q itself is a covariance: symmetric positive semi-definite
    assert np.min(np.linalg.eigvalsh(Q / np.outer(*(2 * [np.sqrt(np.diag(P))])))) > -1e-12


@pytest.mark.parametrize("steps_per_period", [32, 3.2])
def test_simulated_ensemble_reaches_equipartition(steps_per_period):
    """4000 devices (Q = 20, so that 6 decay times are a few hundred steps) stepped from rest
    with the exact map and Gaussian draws of Q(h)."""
    model = symmetric_modal_model(replace(DESIGN, Q_drive=20.0, Q_tilt=20.0, Q_bounce=20.0))
    h = T_DRIVE / steps_per_period
    A, _ = model.state_matrices((0.0, 10.0, 0.0))
    L = noise_input(model, TEMPERATURE)
    P = equipartition_covariance(model, TEMPERATURE)
    Phi = expm(A * h)
    draw = np.linalg.cholesky(step_covariance(A, L @ L.T, h, scale=np.sqrt(np.diag(P))))
    decay = 2.0 * 20.0 / (2.0 * np.pi * model.natural_frequencies_hz.min())  # 2Q/omega [s]
    n = int(np.ceil(6.0 * decay / h))
    rng = np.random.default_rng(20261215)
    x = np.zeros((8, 4000))
    for _ in range(n):
        x = Phi @ x + draw @ rng.standard_normal((8, 4000))
    kt = BOLTZMANN * TEMPERATURE
    expected = np.r_[kt / model.stiffness, kt / model.mass]
    np.testing.assert_allclose(np.var(x, axis=1), expected, rtol=0.10)


def test_negative_temperature_is_refused():
    with pytest.raises(ValueError, match="temperature"):
        noise_input(MODEL, -1.0)


# ----------------------------------------------------------------------------- MemsGyro.fmu
_OUTPUTS = ("theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot", "x_1",
            "x_1_dot")


def _noisy_instance(gyro_fmu, seed: int = 1, q: float = 20.0, name: str = "n"):
    """A MemsGyro.fmu instance with the Brownian forces on (Q = q), and its output references."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(gyro_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(gyro_fmu)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["Q_drive"], vr["Q_tilt"], vr["Q_bounce"], vr["temperature"]],
                [q, q, q, TEMPERATURE])
    fmu.setBoolean([vr["noise_enabled"]], [True])
    fmu.setInteger([vr["noise_seed"]], [seed])
    fmu.exitInitializationMode()
    return fmu, [vr[k] for k in _OUTPUTS]


def _steps(fmu, out, h: float, k0: int, n: int) -> np.ndarray:
    y = np.empty((n, 8))
    for k in range(n):
        fmu.doStep((k0 + k) * h, h)
        y[k] = fmu.getReal(out)
    return y


def _noisy_run(gyro_fmu, h: float, n: int, seed: int = 1, q: float = 20.0, name: str = "n"):
    """Outputs (theta_1..3, their rates, x_1, x_1_dot) of MemsGyro.fmu with the Brownian forces
    only (zero inputs), every step."""
    fmu, out = _noisy_instance(gyro_fmu, seed, q, name)
    y = _steps(fmu, out, h, 0, n)
    fmu.terminate()
    fmu.freeInstance()
    return y


@pytest.mark.parametrize("steps_per_period", [32, 3.2])
def test_mems_gyro_fmu_equipartition(gyro_fmu, steps_per_period):
    """Brownian forces only, zero inputs, Q = 20 (decay time 0.43 ms): the time averages over
    about 1000 decay times match k_B T / K_i and k_B T / M_i within 10 %, at two steps 10x
    apart."""
    model = symmetric_modal_model(replace(DESIGN, Q_drive=20.0, Q_tilt=20.0, Q_bounce=20.0))
    h = T_DRIVE / steps_per_period
    decay = 2.0 * 20.0 / (2.0 * np.pi * model.natural_frequencies_hz.min())
    n = int(1000 * decay / h)
    y = _noisy_run(gyro_fmu, h, n)[int(10 * decay / h):]  # after 10 decay times
    kt = BOLTZMANN * TEMPERATURE
    # outputs in the FMU's order: rotations, their rates, then bounce and its rate
    stiffness, mass = model.stiffness, model.mass
    expected = np.r_[kt / stiffness[:3], kt / mass[:3], kt / stiffness[3], kt / mass[3]]
    np.testing.assert_allclose(np.mean(y**2, axis=0), expected, rtol=0.10)


def test_mems_gyro_fmu_noise_seeds(gyro_fmu):
    """Equal seeds: identical noise. Different seeds: independent increments
    w_k = x_{k+1} - Phi x_k (whitened), correlation below 0.05 over 8 x 3000 samples."""
    h = T_DRIVE / 32
    a, b = (_noisy_run(gyro_fmu, h, 3000, seed=7, name=n) for n in ("a", "b"))
    c = _noisy_run(gyro_fmu, h, 3000, seed=8, name="c")
    assert np.array_equal(a, b)
    model = symmetric_modal_model(replace(DESIGN, Q_drive=20.0, Q_tilt=20.0, Q_bounce=20.0))
    to_model = [0, 1, 2, 6, 3, 4, 5, 7]  # FMU output order -> ModalModel state order
    A, _ = model.state_matrices()
    Phi = expm(A * h)
    L = noise_input(model, TEMPERATURE)
    sd = np.sqrt(np.diag(step_covariance(A, L @ L.T, h, scale=np.sqrt(np.diag(
        equipartition_covariance(model, TEMPERATURE))))))

    def increments(y):
        x = y[:, to_model]
        return ((x[1:] - x[:-1] @ Phi.T) / sd).ravel()

    wa, wc = increments(a), increments(c)
    assert 0.9 < np.std(wa) < 1.1  # they are the unit-variance increments
    r = np.corrcoef(wa, wc)[0, 1]
    assert abs(r) < 0.05, r


def test_mems_gyro_fmu_noisy_state_restores_bit_for_bit(gyro_fmu):
    """The noise generator is part of the FMU state: a fresh instance continues identically, also
    across a block of draws (256 steps)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    h = T_DRIVE / 32
    a, out = _noisy_instance(gyro_fmu, seed=3, name="a")
    _steps(a, out, h, 0, 200)
    blob = a.serializeFMUstate(a.getFMUstate())
    continued = _steps(a, out, h, 200, 400)
    md = read_model_description(str(gyro_fmu))
    b = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(gyro_fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="b")
    b.instantiate()
    b.setFMUstate(b.deSerializeFMUstate(blob))
    assert np.array_equal(_steps(b, out, h, 200, 400), continued)
    for fmu in (a, b):
        fmu.terminate()
        fmu.freeInstance()


def test_mems_gyro_fmu_discarded_step_takes_back_its_noise(gyro_fmu):
    import warnings

    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException

    h = T_DRIVE / 32
    (a, out), (b, _) = (_noisy_instance(gyro_fmu, seed=5, name=n) for n in ("a", "b"))
    _steps(a, out, h, 0, 50)
    _steps(b, out, h, 0, 50)
    torque = next(v.valueReference for v in read_model_description(str(gyro_fmu)).modelVariables
                  if v.name == "torque_1")
    a.setReal([torque], [1e308])
    with warnings.catch_warnings(), pytest.raises(FMICallException) as raised:
        warnings.simplefilter("ignore")  # numpy's overflow warning inside the FMU
        a.doStep(50 * h, h)
    assert raised.value.status == 2  # fmi2Discard
    a.setReal([torque], [0.0])
    assert np.array_equal(_steps(a, out, h, 50, 300), _steps(b, out, h, 50, 300))
    for fmu in (a, b):
        fmu.terminate()
        fmu.freeInstance()
