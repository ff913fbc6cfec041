"""Exact zero-order-hold stepping of the reduced-order model (the MemsGyro FMU's integrator).

For inputs held constant over a step of length h, rates included, the state advances as
``x(t + h) = Phi x(t) + Gamma u`` with ``[[Phi, Gamma], [0, I]] = expm(h [[A(W), B], [0, 0]])``
(:func:`scipy.linalg.expm`): no stability limit, and the step may change from call to call. The
bounce block (x_1, force_1, accel_1) does not depend on the rates and is cached per step size;
the drive-tilt block (theta_1..3 and their rates, torque_1..3) does. (An imperfect device whose
elastic coupling ties bounce to drive and tilt is stepped as one block.)

Rates that change every step would cost one matrix exponential per step. Instead the drive-tilt
map is expanded about an anchor rate ``W*`` (where it is an exact ``expm``) in ``d = W - W*``.
``A(W) = A(W*) + sum_i d_i A_i`` is affine in the rates, so the Dyson series

    Phi(W* + d) = Phi* + sum_i d_i L_i + sum_ij d_i d_j Q_ij + R3

has first- and second-order coefficients given exactly by matrix exponentials of block
upper-triangular matrices (Van Loan): ``expm([[X, E], [0, X]])`` holds ``L`` in its top-right
block, ``expm([[X, E, 0], [0, X, F], [0, 0, X]])`` holds ``Q``. The remainder is bounded by
``(h a |d|_1)^3 / 6`` (``a`` the largest gyroscopic rate gain g / M, about 2), and a new anchor is
taken before it exceeds :data:`REMAINDER_TOLERANCE` (1e-13) of the state, the size of the
rounding error of the matrix exponential itself at these step sizes: every step is exact to
rounding. Repeated (step, rate) pairs reuse the anchor: one matrix-vector product per step,
and a rate that changes every step costs two small products.

The stepper works in place on one buffer (:data:`BUFFER`), which the FMU exposes as its
variables and saves as its FMU state.

numpy and scipy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from ..signals import MECHANICAL_INPUTS, MEMS_GYRO_OUTPUTS, RATES, names
from .modal_model import ModalModel

__all__ = ["BUFFER", "REMAINDER_TOLERANCE", "ExactStepper"]

#: layout of the stepper buffer: the 8 states (in the FMU's output order), the 5 held inputs,
#: the 3 rates
BUFFER = names(MEMS_GYRO_OUTPUTS + MECHANICAL_INPUTS + RATES)
_DT_Z = [0, 1, 2, 3, 4, 5, 8, 9, 10]  # drive-tilt states and inputs in the buffer
_BO_Z = [6, 7, 11, 12]  # bounce state and inputs in the buffer
#: relative size of the neglected third-order Dyson term, ``(h a |d|_1)^3 / 6``
REMAINDER_TOLERANCE = 1e-13
_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
_DT_STATES = [0, 1, 2, 4, 5, 6]  # drive-tilt states in the ModalModel state vector
_BO_STATES = [3, 7]
_STATE_POS = [0, 1, 2, 6, 3, 4, 5, 7]  # buffer position of each ModalModel state
_MONOMIALS = 10  # 1, d1, d2, d3, d1^2, d1 d2, d1 d3, d2^2, d2 d3, d3^2


class ExactStepper:
    """Exact ZOH discretisation of :class:`~reduced_order.models.modal_model.ModalModel`.

    Parameters
    ----------
    model : ModalModel
        The modal equations (8 states, 5 held inputs, 3 held rates).
    cache_size : int
        Number of step sizes whose anchors are kept; emptied when full.
    """

    def __init__(self, model: ModalModel, cache_size: int = 64) -> None:
        self.model = model
        A0, B = model.state_matrices()
        # generator [[A, B], [0, 0]] and its rate derivatives, in buffer coordinates
        self._gen = np.zeros((13, 13))
        self._gen[np.ix_(_STATE_POS, _STATE_POS)] = A0
        self._gen[np.ix_(_STATE_POS, range(8, 13))] = B
        self._dgen = np.zeros((3, 13, 13))
        for i in range(3):
            rates = np.zeros(3)
            rates[i] = 1.0
            self._dgen[i][np.ix_(_STATE_POS, _STATE_POS)] = model.state_matrices(rates)[0] - A0
        # blocks (state rows, z columns, rate dependent): the bounce block separates unless an
        # imperfect device couples it to drive and tilt
        dt_rows, bo_rows = list(range(6)), [6, 7]
        coupled = (np.any(self._gen[np.ix_(dt_rows, _BO_Z)])
                   or np.any(self._gen[np.ix_(bo_rows, _DT_Z)])
                   or np.any(self._dgen[:, bo_rows, :]))
        self._blocks = ([(list(range(8)), list(range(13)), True)] if coupled else
                        [(dt_rows, _DT_Z, True), (bo_rows, _BO_Z, False)])
        gain = np.max(np.abs(self._dgen))  # largest g / M [1]
        self._reach = (6.0 * REMAINDER_TOLERANCE) ** (1.0 / 3.0) / max(gain, 1e-300)
        self._anchors: dict = {}
        self._last_rates: tuple | None = None
        self._cache_size = cache_size
        self.anchor_count = 0  #: anchors computed so far (benchmarks)

    def _generator(self, rates: tuple[float, float, float]) -> np.ndarray:
        return self._gen + np.tensordot(rates, self._dgen, axes=1)

    def _anchor(self, h: float, rates: tuple[float, float, float]) -> tuple:
        """Exact map and its first and second rate derivatives at ``rates``, as one
        (10 x 8) x 13 stack acting on ``buf[:13]`` (monomials 1, d1, ..., d3^2)."""
        G = self._generator(rates)
        stack = np.zeros((_MONOMIALS, 8, 13))
        for rows, cols, rate_dependent in self._blocks:
            X = h * G[np.ix_(cols, cols)]
            r, n = len(rows), len(cols)
            stack[0][np.ix_(rows, cols)] = expm(X)[:r]
            if not rate_dependent:
                continue
            E = h * self._dgen[:, cols][:, :, cols]

            def van_loan(*blocks: np.ndarray) -> np.ndarray:
                """Top-right block of expm of the block bidiagonal [[X, E1, ..], [0, X, ..] ..]."""
                k = len(blocks) + 1
                big = np.zeros((k * n, k * n))
                for m in range(k):
                    big[m * n:(m + 1) * n, m * n:(m + 1) * n] = X
                for m, Em in enumerate(blocks):
                    big[m * n:(m + 1) * n, (m + 1) * n:(m + 2) * n] = Em
                return expm(big)[:r, (k - 1) * n:]

            first = [van_loan(E[i]) for i in range(3)]  # Frechet derivatives L_i
            diag = [van_loan(E[i], E[i]) for i in range(3)]  # Q_ii
            # d_i d_j (i != j) carries Q_ij + Q_ji = Q(Ei + Ej) - Q_ii - Q_jj (polarisation)
            second = [diag[i] if i == j else
                      van_loan(E[i] + E[j], E[i] + E[j]) - diag[i] - diag[j] for i, j in _PAIRS]
            for k, coeff in enumerate(first + second, start=1):
                stack[k][np.ix_(rows, cols)] = coeff
        self.anchor_count += 1
        # (anchor rates, exact map, expansion stack, work array for the products)
        return rates, stack[0].copy(), stack.reshape(_MONOMIALS * 8, 13), np.empty(_MONOMIALS * 8)

    def advance(self, buf: np.ndarray, h: float) -> None:
        """Advance ``buf`` (layout :data:`BUFFER`) in place by one step ``h`` [s].

        The states are replaced by those after the step, with the inputs (N m, N, m/s^2) and
        rates (rad/s) in ``buf`` held over it. This is the FMU's hot path.

        Parameters
        ----------
        buf : ndarray, shape (16,)
            States, held inputs and rates in the order of :data:`BUFFER` (SI units); its first
            8 entries are overwritten.
        h : float
            Step size [s].
        """
        r1, r2, r3 = rates = tuple(buf[13:16].tolist())
        anchor = self._anchors.get(h)
        if anchor is not None:
            a, phi, stack, work = anchor
            if rates == a:
                np.dot(phi, buf[:13], out=work[:8])
                buf[:8] = work[:8]
                return
            d1, d2, d3 = r1 - a[0], r2 - a[1], r3 - a[2]
            held = rates == self._last_rates  # rates settled: anchor there for one product
            self._last_rates = rates
            if not held and h * (abs(d1) + abs(d2) + abs(d3)) <= self._reach:
                mono = np.array((1.0, d1, d2, d3, d1 * d1, d1 * d2, d1 * d3, d2 * d2, d2 * d3,
                                 d3 * d3))
                np.dot(stack, buf[:13], out=work)
                np.dot(mono, work.reshape(_MONOMIALS, 8), out=buf[:8])
                return
        if len(self._anchors) >= self._cache_size:
            self._anchors.clear()
        anchor = self._anchors[h] = self._anchor(h, rates)
        buf[:8] = anchor[1] @ buf[:13]

    def step(self, x: np.ndarray, h: float, rates: tuple[float, float, float],
             inputs: np.ndarray) -> np.ndarray:
        """State after one step with held rates and inputs; ``x`` is not modified.

        Parameters
        ----------
        x : ndarray, shape (8,)
            State in ModalModel order ``(theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s])``.
        h : float
            Step size [s].
        rates : tuple of 3 floats
            Die angular rate ``(W1, W2, W3)`` [rad/s], held over the step.
        inputs : ndarray, shape (5,)
            torque_1..3 [N m], force_1 [N], accel_1 [m/s^2], held over the step.

        Returns
        -------
        ndarray, shape (8,)
            The state after the step (ModalModel order).
        """
        buf = self.pack(x, inputs, rates)
        self.advance(buf, h)
        return self.unpack(buf)

    @staticmethod
    def pack(x: np.ndarray, inputs: np.ndarray, rates) -> np.ndarray:
        """Buffer (:data:`BUFFER`) from a ModalModel state, the 5 inputs and the 3 rates.

        Parameters
        ----------
        x : ndarray, shape (8,)
            State in ModalModel order (theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s]).
        inputs : ndarray, shape (5,)
            torque_1..3 [N m], force_1 [N], accel_1 [m/s^2].
        rates : array_like, shape (3,)
            Die angular rate ``(W1, W2, W3)`` [rad/s].

        Returns
        -------
        ndarray, shape (16,)
            The buffer.
        """
        x = np.asarray(x, dtype=float)
        return np.concatenate((x[_DT_STATES], x[_BO_STATES], np.asarray(inputs, float),
                               np.asarray(rates, float)))

    @staticmethod
    def unpack(buf: np.ndarray) -> np.ndarray:
        """ModalModel state (theta_1..3, x_1, their rates) from a buffer.

        Parameters
        ----------
        buf : ndarray, shape (16,)
            Buffer in the layout of :data:`BUFFER` (only its first 8 entries are read).

        Returns
        -------
        ndarray, shape (8,)
            State in ModalModel order (theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s]).
        """
        x = np.empty(8)
        x[_DT_STATES] = buf[:6]
        x[_BO_STATES] = buf[6:8]
        return x

    def exact_matrix(self, h: float, rates: tuple[float, float, float]) -> np.ndarray:
        """``[Phi, Gamma]`` (8 x 13, acting on ``buf[:13]``) by one direct matrix exponential
        of the whole system (reference).

        Parameters
        ----------
        h : float
            Step size [s].
        rates : tuple of 3 floats
            Die angular rate ``(W1, W2, W3)`` [rad/s], held over the step.

        Returns
        -------
        ndarray, shape (8, 13)
            Rows: the states in buffer order; columns: ``buf[:13]`` (states, then inputs).
        """
        return expm(h * self._generator(rates))[:8]
