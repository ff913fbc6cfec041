"""Exact zero-order-hold stepping of the reduced-order model (the MemsGyro FMU's integrator).

For inputs held constant over a step of length h, rates included, the state advances as
``x(t + h) = Phi x(t) + Gamma u`` with ``[[Phi, Gamma], [0, I]] = expm(h [[A(W), B], [0, 0]])``
(:func:`scipy.linalg.expm`): no stability limit, and the step may change from call to call.

Rates that change every step would cost one matrix exponential per step. Instead the map is
expanded about an anchor rate ``W*`` (where it is an exact ``expm``) in the rate deviation
``d = W - W*``. ``A(W) = A(W*) + sum_i d_i A_i`` is affine in the rates, so the Dyson series

    Phi(W* + d) = Phi* + sum_i d_i L_i + sum_ij d_i d_j Q_ij + R3,

has first- and second-order coefficients given exactly by the matrix exponentials of block
upper-triangular matrices (Van Loan): ``expm([[X, E], [0, X]])`` holds ``L`` in its top-right
block and ``expm([[X, E, 0], [0, X, F], [0, 0, X]])`` holds ``Q`` there. The remainder is
bounded by ``(h a |d|_1)^3 / 6`` (``a`` the largest gyroscopic rate gain, ``g / M``), and a new
anchor is taken before it exceeds 1e-16 of the state, so every step is exact to rounding. A step
then costs one 80 x 13 matrix-vector product; repeated (step, rate) pairs reuse the anchor.

numpy and scipy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from .rom import ModalModel

__all__ = ["ExactStepper"]

#: relative size of the neglected third-order Dyson term, ``(h a |d|_1)^3 / 6``
REMAINDER_TOLERANCE = 1e-16
_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


class ExactStepper:
    """Exact ZOH discretisation of :class:`~reduced_order.rom.ModalModel`.

    Parameters
    ----------
    model : ModalModel
        The modal equations (8 states, 5 held inputs, 3 held rates).
    cache_size : int
        Number of step sizes whose expansions are kept; emptied when full.
    """

    def __init__(self, model: ModalModel, cache_size: int = 64) -> None:
        self.model = model
        A0, B = model.state_matrices()
        self._gen0 = np.zeros((13, 13))  # [[A(0), B], [0, 0]]
        self._gen0[:8, :8] = A0
        self._gen0[:8, 8:] = B
        self._dgen = np.zeros((3, 13, 13))  # d(generator) / d(rate_i)
        for i in range(3):
            rates = np.zeros(3)
            rates[i] = 1.0
            self._dgen[i, :8, :8] = model.state_matrices(rates)[0] - A0
        gain = np.max(np.abs(self._dgen[:, 4:7, 4:7]))  # largest g / M [1]
        # a new anchor once (h gain |d|_1)^3 / 6 would exceed the tolerance
        self._reach = (6.0 * REMAINDER_TOLERANCE) ** (1.0 / 3.0) / max(gain, 1e-300)
        self._anchors: dict[float, tuple[tuple[float, float, float], np.ndarray, np.ndarray]] = {}
        self._cache_size = cache_size
        self.anchor_count = 0  #: number of anchors computed (for benchmarks)

    def _anchor(self, h: float, rates: tuple[float, float, float]) -> tuple:
        """Exact map and its first/second rate derivatives at ``rates`` for the step ``h``."""
        X = h * (self._gen0 + np.tensordot(rates, self._dgen, axes=1))
        E = h * self._dgen
        n = 13

        def van_loan(*blocks: np.ndarray) -> np.ndarray:
            """Top-right block of expm of the block bidiagonal [[X, E1, 0..], [0, X, E2..]..]."""
            k = len(blocks) + 1
            big = np.zeros((k * n, k * n))
            for m in range(k):
                big[m * n:(m + 1) * n, m * n:(m + 1) * n] = X
            for m, Em in enumerate(blocks):
                big[m * n:(m + 1) * n, (m + 1) * n:(m + 2) * n] = Em
            return expm(big)[:8, (k - 1) * n:]

        phi = expm(X)[:8]
        first = [van_loan(E[i]) for i in range(3)]  # Frechet derivatives L_i
        diag = [van_loan(E[i], E[i]) for i in range(3)]  # Q_ii
        # d_i d_j (i != j) carries Q_ij + Q_ji = Q(Ei + Ej) - Q_ii - Q_jj (polarisation)
        second = [diag[i] if i == j else van_loan(E[i] + E[j], E[i] + E[j]) - diag[i] - diag[j]
                  for i, j in _PAIRS]
        coeffs = [phi, *first, *second]
        # rows: coefficient k of the monomials (1, d1, d2, d3, d1^2, d1d2, d1d3, d2^2, d2d3, d3^2)
        stack = np.concatenate(coeffs, axis=0)
        self.anchor_count += 1
        return rates, phi, stack

    def step(self, x: np.ndarray, h: float, rates: tuple[float, float, float],
             inputs: np.ndarray) -> np.ndarray:
        """State after a step ``h`` [s] with held ``rates`` (W1, W2, W3) [rad/s] and ``inputs``
        (torque_1..3 [N m], force_1 [N], accel_1 [m/s^2]); ``x`` is not modified."""
        z = np.concatenate((x, inputs))
        anchor = self._anchors.get(h)
        if anchor is not None:
            a, phi, stack = anchor
            if rates == a:
                return phi @ z
            d1, d2, d3 = rates[0] - a[0], rates[1] - a[1], rates[2] - a[2]
            if h * (abs(d1) + abs(d2) + abs(d3)) <= self._reach:
                mono = np.array((1.0, d1, d2, d3, d1 * d1, d1 * d2, d1 * d3, d2 * d2, d2 * d3,
                                 d3 * d3))
                return mono @ (stack @ z).reshape(10, 8)
        if len(self._anchors) >= self._cache_size:
            self._anchors.clear()
        a, phi, stack = self._anchors[h] = self._anchor(h, tuple(float(r) for r in rates))
        return phi @ z

    def exact_matrix(self, h: float, rates: tuple[float, float, float]) -> np.ndarray:
        """``[Phi, Gamma]`` (8 x 13) by a direct matrix exponential (reference, no cache)."""
        return expm(h * (self._gen0 + np.tensordot(rates, self._dgen, axes=1)))[:8]
