"""Exact zero-order-hold stepping of the reduced-order model (the MemsGyro FMU's integrator).

For inputs held constant over a step of length h (rates included), the state advances exactly:
``x(t + h) = Phi x(t) + Gamma u`` with ``[[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] h)``
(:func:`scipy.linalg.expm`). There is no stability limit and the step may change from call to
call. The model splits into the drive-tilt block (6 states, inputs torque_1..3, depends on the
rates) and the bounce block (2 states, inputs force_1, accel_1, independent of the rates), so
each step costs at most one 9 x 9 matrix exponential; discretisations are cached per step size
and rate vector, so piecewise-constant rates and a fixed step cost one matrix-vector product.

numpy and scipy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from scipy.linalg import expm

from .rom import ModalModel

__all__ = ["ExactStepper"]

_DT = np.array([0, 1, 2, 4, 5, 6])  # drive-tilt states in the full state vector
_BO = np.array([3, 7])  # bounce states


class ExactStepper:
    """Exact ZOH discretisation of :class:`~reduced_order.rom.ModalModel` with a cache.

    Parameters
    ----------
    model : ModalModel
        The modal equations.
    cache_size : int
        Number of (step, rates) discretisations kept; the cache is emptied when full.
    """

    def __init__(self, model: ModalModel, cache_size: int = 256) -> None:
        self.model = model
        A0, B = model.state_matrices()
        # augmented generators [[A, B], [0, 0]] of the two blocks (per unit step)
        self._aug_dt = np.zeros((9, 9))
        self._aug_dt[:6, :6] = A0[np.ix_(_DT, _DT)]
        self._aug_dt[:6, 6:] = B[_DT, :3]
        self._aug_bo = np.zeros((4, 4))
        self._aug_bo[:2, :2] = A0[np.ix_(_BO, _BO)]
        self._aug_bo[:2, 2:] = B[_BO, 3:]
        minv = 1.0 / model.mass[:3]
        g, g23 = model.g, model.g23
        G = [np.array([[0, 0, 0], [0, 0, -g23], [0, g23, 0]]),
             np.array([[0, 0, g], [0, 0, 0], [-g, 0, 0]]),
             np.array([[0, -g, 0], [g, 0, 0], [0, 0, 0]])]
        # d(generator)/d(rate_i): the gyroscopic terms -M^-1 G in the velocity rows
        self._d_dt = np.zeros((3, 9, 9))
        for i in range(3):
            self._d_dt[i, 3:6, 3:6] = -minv[:, None] * G[i]
        self._cache_dt: dict = {}
        self._cache_bo: dict = {}
        self._cache_size = cache_size

    def drive_tilt_matrix(self, h: float, rates: tuple[float, float, float]) -> np.ndarray:
        """``[Phi, Gamma]`` (6 x 9) of the drive-tilt block for step ``h`` [s] and ``rates``
        [rad/s]: ``x_dt(t + h) = Phi x_dt + Gamma (torque_1, torque_2, torque_3)``."""
        key = (h, rates)
        hit = self._cache_dt.get(key)
        if hit is None:
            W1, W2, W3 = rates
            d = self._d_dt
            hit = expm((self._aug_dt + W1 * d[0] + W2 * d[1] + W3 * d[2]) * h)[:6]
            if len(self._cache_dt) >= self._cache_size:
                self._cache_dt.clear()
            self._cache_dt[key] = hit
        return hit

    def bounce_matrix(self, h: float) -> np.ndarray:
        """``[Phi, Gamma]`` (2 x 4) of the bounce block for step ``h`` [s]."""
        hit = self._cache_bo.get(h)
        if hit is None:
            if len(self._cache_bo) >= self._cache_size:
                self._cache_bo.clear()
            hit = self._cache_bo[h] = expm(self._aug_bo * h)[:2]
        return hit

    def step(self, x: np.ndarray, h: float, rates: tuple[float, float, float],
             inputs: np.ndarray) -> np.ndarray:
        """State after a step ``h`` [s] with held ``rates`` [rad/s] and ``inputs``
        (torque_1..3 [N m], force_1 [N], accel_1 [m/s^2]); ``x`` is not modified."""
        out = np.empty(8)
        out[_DT] = self.drive_tilt_matrix(h, rates) @ np.concatenate((x[_DT], inputs[:3]))
        out[_BO] = self.bounce_matrix(h) @ np.concatenate((x[_BO], inputs[3:]))
        return out
