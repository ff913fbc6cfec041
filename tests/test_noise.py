"""Brownian noise of the modal model (SPEC 8): equipartition and its exact discretisation.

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
