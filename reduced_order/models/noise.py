"""Thermomechanical (Brownian) noise of the modal model and its exact discretisation.

Fluctuation-dissipation theorem: the damping ``C`` of the modal equations
``M q'' + (C + G(Omega)) q' + K q = B u + f`` comes with a random generalised force ``f`` with
``E[f(t) f(s)^T] = 2 k_B T C delta(t - s)``, i.e. a one-sided power spectral density
``S_f = 4 k_B T C`` [(N m)^2/Hz for a rotation, N^2/Hz for bounce]. In first-order form
``x' = A x + L w`` with unit white noise ``w`` and ``L = [0; M^-1 R]``, ``R R^T = 2 k_B T C``:

* the stationary covariance ``P`` solves ``A P + P A^T + L L^T = 0``; it is equipartition,
  ``P = k_B T blockdiag(K^-1, M^-1)`` (``<q_i^2> = k_B T / K_i``, ``<q_i'^2> = k_B T / M_i``
  for a symmetric device), exactly, also with the Coriolis coupling: gyroscopic forces do no
  work (:func:`equipartition_covariance`, :func:`stationary_covariance`);
* over one step ``h`` the state advances by ``x_{k+1} = Phi x_k + Gamma u_k + w_k``, ``w_k``
  Gaussian with covariance ``Q(h) = int_0^h e^{A s} L L^T e^{A^T s} ds`` (Van Loan's block
  exponential, :func:`step_covariance`); then ``P = Phi P Phi^T + Q(h)`` for every ``h``: the
  statistics of a simulation do not depend on its step;
* :class:`ThermalNoise` draws those increments, seeded and restorable (MemsGyro.fmu), from a
  :class:`~reduced_order.models.random_stream.NormalStream` through the unique lower-triangular
  factor of ``Q(h)`` (:func:`~reduced_order.models.covariance.covariance_factor`), so a seed
  gives the same increments on every BLAS kernel.

numpy and scipy only (meant to be vendored into the FMUs).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from ..constants import BOLTZMANN, ROOM_TEMPERATURE
from .covariance import covariance_factor, noise_support
from .modal_model import ModalModel
from .random_stream import NormalStream

__all__ = ["thermomechanical_force_psd", "noise_input", "equipartition_covariance",
           "stationary_covariance", "step_covariance", "ThermalNoise"]


def _check_temperature(temperature: float) -> float:
    t = float(temperature)
    if not (np.isfinite(t) and t >= 0.0):
        raise ValueError(f"temperature must be a finite number >= 0 K (got {temperature!r})")
    return t


def thermomechanical_force_psd(model: ModalModel,
                               temperature: float = ROOM_TEMPERATURE) -> np.ndarray:
    """One-sided PSD matrix ``4 k_B T C`` of the Brownian generalised forces.

    Parameters
    ----------
    model : ModalModel
        The modal equations (their damping matrix ``C``).
    temperature : float
        Temperature [K].

    Returns
    -------
    ndarray, shape (4, 4)
        ``S_f`` [(N m)^2/Hz for the rotations, N^2/Hz for bounce, mixed off the diagonal].

    Examples
    --------
    >>> from reduced_order import preset, symmetric_modal_model
    >>> m = symmetric_modal_model(preset("paper"))
    >>> s = thermomechanical_force_psd(m, 300.0)
    >>> bool(np.allclose(s, 4 * 1.380649e-23 * 300.0 * m.damping_matrix))
    True
    """
    return 4.0 * BOLTZMANN * _check_temperature(temperature) * np.asarray(model.damping_matrix)


def noise_input(model: ModalModel, temperature: float = ROOM_TEMPERATURE) -> np.ndarray:
    """``L`` of ``x' = A x + L w`` (unit white ``w``) for the Brownian forces.

    Parameters
    ----------
    model : ModalModel
        The modal equations; state order as :meth:`ModalModel.state_matrices`.
    temperature : float
        Temperature [K].

    Returns
    -------
    ndarray, shape (8, 4)
        Zero rows for the coordinates; ``M^-1 R`` for the velocities, with
        ``R R^T = 2 k_B T C``: ``R`` is ``sqrt(2 k_B T)`` times the lower-triangular factor
        of ``C`` (:func:`~reduced_order.models.covariance.covariance_factor`; ``C`` may be
        singular, a mode without damping gets no noise) [rad s^-1.5, m s^-1.5 for bounce].
    """
    t = _check_temperature(temperature)
    C = np.asarray(model.damping_matrix)
    w = np.linalg.eigvalsh(C)
    if np.min(w) < -1e-12 * max(np.max(np.abs(w)), 1e-300):
        raise ValueError("the damping matrix is not positive semi-definite")
    root = covariance_factor(C)
    L = np.zeros((8, 4))
    L[4:] = np.linalg.solve(model.mass_matrix, np.sqrt(2.0 * BOLTZMANN * t) * root)
    return L


def equipartition_covariance(model: ModalModel,
                             temperature: float = ROOM_TEMPERATURE) -> np.ndarray:
    """The thermal-equilibrium covariance ``k_B T blockdiag(K^-1, M^-1)`` of the state.

    Parameters
    ----------
    model : ModalModel
        The modal equations.
    temperature : float
        Temperature [K].

    Returns
    -------
    ndarray, shape (8, 8)
        Covariance of ``(q, q')`` [rad^2, ..., m^2/s^2].
    """
    kt = BOLTZMANN * _check_temperature(temperature)
    P = np.zeros((8, 8))
    P[:4, :4] = kt * np.linalg.inv(model.stiffness_matrix)
    P[4:, 4:] = kt * np.linalg.inv(model.mass_matrix)
    return P


def stationary_covariance(model: ModalModel, temperature: float = ROOM_TEMPERATURE,
                          rates: np.ndarray = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Stationary state covariance under the Brownian forces, from the Lyapunov equation.

    Parameters
    ----------
    model : ModalModel
        The modal equations.
    temperature : float
        Temperature [K].
    rates : array_like, shape (3,)
        Constant die angular rate [rad/s].

    Returns
    -------
    ndarray, shape (8, 8)
        ``P`` with ``A P + P A^T + L L^T = 0`` [rad^2, ..., m^2/s^2].
    """
    A, _ = model.state_matrices(rates)
    L = noise_input(model, temperature)
    # in states scaled by their thermal sizes (powers of two: exact), rad and rad/s a factor
    # omega apart and the bounce metres would otherwise leave the equation badly scaled
    d = _state_scale(model, temperature)
    Ls = L / d[:, None]
    P = solve_continuous_lyapunov(A / d[:, None] * d[None, :], -Ls @ Ls.T)
    P = d[:, None] * P * d[None, :]
    return 0.5 * (P + P.T)


def _state_scale(model: ModalModel, temperature: float) -> np.ndarray:
    """Powers of two near the thermal standard deviation of each state (1 at 0 K)."""
    size = np.sqrt(np.diag(equipartition_covariance(model, max(temperature, 1.0))))
    return 2.0 ** np.round(np.log2(size))


def step_covariance(A: np.ndarray, LLt: np.ndarray, h: float,
                    scale: np.ndarray | None = None) -> np.ndarray:
    """Covariance of the noise a step ``h`` adds: ``int_0^h e^{A s} L L^T e^{A^T s} ds``.

    Van Loan (1978): ``expm(h [[-A, L L^T], [0, A^T]]) = [[., F12], [0, F22]]`` and the
    covariance is ``F22^T F12``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix [1/s].
    LLt : ndarray, shape (n, n)
        Noise intensity ``L L^T`` [state units^2 / s].
    h : float
        Step [s], > 0.
    scale : ndarray, shape (n,), optional
        Typical size of each state (e.g. the square root of the diagonal of
        :func:`equipartition_covariance`); the block exponential is taken in states divided by
        it (rounded to powers of two, so the scaling is exact), which keeps rad and rad/s
        (a factor omega apart) and metres on one footing.

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric covariance [state units^2].
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if not (np.isfinite(h) and h > 0.0):
        raise ValueError(f"step must be finite and > 0 s (got {h!r})")
    d = np.ones(n) if scale is None else 2.0 ** np.round(np.log2(np.asarray(scale, float)))
    big = np.zeros((2 * n, 2 * n))
    As = A / d[:, None] * d[None, :]
    big[:n, :n] = -As * h
    big[:n, n:] = np.asarray(LLt) / d[:, None] / d[None, :] * h
    big[n:, n:] = As.T * h
    F = expm(big)
    Q = d[:, None] * (F[n:, n:].T @ F[:n, n:]) * d[None, :]
    return 0.5 * (Q + Q.T)


class ThermalNoise(NormalStream):
    """Seeded Brownian-noise increments of the modal state, one per step, exact for any step.

    A step ``h`` at rates ``Omega`` adds ``w ~ N(0, Q(h, Omega))`` (:func:`step_covariance`,
    memoised for the last few ``(h, Omega)``) to the state the deterministic map produced; the
    unit normals are a :class:`NormalStream` (undo, state, restore).

    Parameters
    ----------
    model : ModalModel
        The modal equations.
    temperature : float
        Temperature [K].
    seed : int
        Seed of the generator (>= 0); equal seeds give equal noise.
    """

    _MEMO = 16

    def __init__(self, model: ModalModel, temperature: float, seed: int) -> None:
        super().__init__(seed, 8)
        self._model = model
        L = self._L = noise_input(model, temperature)
        self._LLt = L @ L.T
        self._scale = _state_scale(model, temperature)
        self._factors: dict = {}

    def _factor(self, h: float, rates: tuple[float, float, float]) -> np.ndarray:
        """``F`` with ``F F^T = Q(h, rates)``: the unique lower-triangular factor
        (:func:`~reduced_order.models.covariance.covariance_factor`), zero on the states the
        noise cannot reach."""
        key = (h, rates)
        F = self._factors.get(key)
        if F is None:
            A, _ = self._model.state_matrices(rates)
            d = self._scale
            Q = step_covariance(A, self._LLt, h, scale=d) / np.outer(d, d)
            F = d[:, None] * covariance_factor(Q, noise_support(A, self._L))
            if len(self._factors) >= self._MEMO:
                self._factors.clear()
            self._factors[key] = F
        return F

    def increment(self, h: float, rates: tuple[float, float, float]) -> np.ndarray:
        """The noise increment of one step, in ModalModel state order.

        Parameters
        ----------
        h : float
            Step [s].
        rates : tuple of 3 floats
            Die angular rate over the step [rad/s].

        Returns
        -------
        ndarray, shape (8,)
            ``(theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s])``.
        """
        return self._factor(h, rates) @ self.draw()
