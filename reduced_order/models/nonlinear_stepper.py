"""Stepping the reduced-order model with the geometric nonlinearity (MemsGyro.fmu).

The equations (:mod:`reduced_order.models.geometric_nonlinearity`), in first-order form with
inputs ``u`` and rates ``W`` held over the step,

    x' = A0 x + B u + F(x),    F(x) = [0; -M^-1 (f_nl(q) + G(W) q')],

with ``A0`` the linear system at zero rate. The Coriolis terms are part of the forcing ``F``, so
the linear propagator does not depend on the rates. With the particular solution
``x_p = -A0^-1 B u`` and ``A0 = S V diag(lam) V^-1 S^-1`` (``S`` the power-of-two balancing of
:func:`scipy.linalg.matrix_balance`, computed once), the interaction-picture variable

    v(s) = exp(-lam s) V^-1 S^-1 (x(s) - x_p)

obeys ``v' = g(s, v) = exp(-lam s) V^-1 S^-1 F(x_p + Re(S V exp(lam s) v))``: the linear part
(drive, tilt and bounce oscillators with their damping, and the held inputs) is propagated
exactly, and only the nonlinear and Coriolis forcing is integrated numerically. That is done by
the ``s``-stage Gauss-Legendre collocation method (the Lawson exponential version of the Gauss
method; order ``2 s``, A-stable, here ``s = 6``, order 12) on substeps of at most
``T_drive / 32`` (:attr:`NonlinearStepper.max_substep`; a step of T_drive / 32 is one substep).
The collocation equations ``V_k = v0 + h sum_j a_kj g(c_j h, V_j)`` are solved by fixed-point
iteration from the linear solution ``V_k = v0``, all stages at once (about twenty small numpy
operations per sweep); the iteration contracts by about ``h^2 max|f_nl'| / M + 2 h |W|`` per
sweep (measured: at most 9e-3 at 0.01 rad and T_drive / 32, 4e-4 at 0.002 rad) and stops
when the change of every eigen-coordinate is below :data:`TOLERANCE` of the largest start value
of its block (drive and tilt; bounce): 4 sweeps at 0.002 rad, 5 to 6 at 0.01 rad. The end point
``v(h) = v0 + h sum_j b_j g_j`` takes the forcing of the last sweep. Without nonlinearity and
rates the step is the exact zero-order-hold map (to rounding).

Accuracy (tests/test_geometric_nonlinearity.py): against DOP853 (rtol 1e-12) of the same
equations over 40 drive periods at 0.01 rad with tilt, bounce and rates in motion, 2e-11 of
each state's amplitude at T_drive / 32 and at T_drive / 320 (the reference's own error).

The result of a step depends only on the buffer and the step size: the FMU state is the buffer.
A step whose iteration does not converge (far outside the fitted range) gives non-finite
states.

numpy and scipy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import matrix_balance

from .geometric_nonlinearity import GeometricNonlinearity
from .modal_model import ModalModel
from .stepper import STATE_POSITIONS

__all__ = ["NonlinearStepper", "TOLERANCE", "STAGES", "SUBSTEPS_PER_DRIVE_PERIOD",
           "MAX_ITERATIONS"]

#: relative change of the stage values at which the fixed-point iteration stops [1]; the end
#: point's error is about the contraction factor times this (below 1e-12 per step up to 0.01 rad)
TOLERANCE = 1e-10
#: Gauss-Legendre stages (order 2 s)
STAGES = 6
#: the longest substep is T_drive / this
SUBSTEPS_PER_DRIVE_PERIOD = 32
#: fixed-point sweeps after which a step gives up (non-finite states)
MAX_ITERATIONS = 60
_POS = list(STATE_POSITIONS)


def _gauss_legendre(s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes ``c``, weights ``b`` and the collocation matrix ``a`` of the s-stage Gauss method:
    ``a_kj = int_0^(c_k) l_j(t) dt`` of the Lagrange basis ``l_j`` of the nodes."""
    x, w = np.polynomial.legendre.leggauss(s)
    c, b = 0.5 * (x + 1.0), 0.5 * w
    a = np.empty((s, s))
    for j in range(s):
        others = np.delete(c, j)
        basis = np.polynomial.polynomial.polyfromroots(others) / np.prod(c[j] - others)
        integral = np.polynomial.polynomial.polyint(basis)
        a[:, j] = np.polynomial.polynomial.polyval(c, integral)
    return c, b, a


class NonlinearStepper:
    """Steps :class:`ModalModel` with :class:`GeometricNonlinearity` (module docstring).

    Parameters
    ----------
    model : ModalModel
        The modal equations.
    terms : GeometricNonlinearity
        The geometric-nonlinearity coefficients of the device.
    stages : int
        Gauss-Legendre stages.

    Raises
    ------
    ValueError
        If the linear part is not diagonalisable to working accuracy.
    """

    def __init__(self, model: ModalModel, terms: GeometricNonlinearity,
                 stages: int = STAGES) -> None:
        self.model = model
        self.terms = terms
        A0, B = model.state_matrices()
        Minv = np.linalg.inv(model.mass_matrix)
        sc = matrix_balance(A0, permute=False, separate=True)[1][0]
        lam, V = np.linalg.eig(A0 / sc[:, None] * sc[None, :])
        Vinv = np.linalg.inv(V)
        if (not np.all(np.isfinite(Vinv)) or np.any(lam == 0.0)
                or np.linalg.norm(V, 1) * np.linalg.norm(Vinv, 1) > 1e4):
            raise ValueError("the linear modal system is not diagonalisable to working accuracy")
        self._lam = lam
        self._to_x = sc[:, None] * V  # x - x_p = Re(S V w)
        P = Vinv / sc[None, :]  # w = V^-1 S^-1 (x - x_p)
        self._from_x = P
        # forcing in eigen-coordinates from the work array [f_nl(q); q'] (8, s):
        # [P[:, 4:] (-M^-1), P[:, 4:] (-M^-1 G(W))]
        self._from_force = -P[:, 4:] @ Minv
        self._from_coriolis = np.stack(
            [-P[:, 4:] @ Minv @ model.gyroscopic(np.eye(3)[i]) for i in range(3)]).reshape(3, -1)
        self._particular = -np.linalg.solve(A0, B)  # x_p = this @ u
        K = np.diag(model.stiffness_matrix).copy()
        self._K_rest = K[1:, None]  # K_T2, K_T3, K_B as a column
        # rows on x^0 ... x^n (x = theta_1^2): K_D d(x), t, t, b, and the back-reaction
        # factors t'/(2 theta), t'/(2 theta), b'/(2 theta)
        c = terms.polynomial_matrix()
        self._poly = np.vstack((K[0] * c[0], c[1], c[1], c[2], 0.5 * c[3], 0.5 * c[3],
                                0.5 * c[4]))
        self._powers = np.arange(self._poly.shape[1], dtype=float)[:, None]
        self._c, self._b, self._a = _gauss_legendre(int(stages))
        self._work = np.zeros((8, self._c.size))
        #: the longest substep [s]
        self.max_substep = 1.0 / (SUBSTEPS_PER_DRIVE_PERIOD * model.natural_frequencies_hz[0])
        # eigen-coordinates for the stopping test, ordered: those dominated by the drive and
        # tilt states first, then those dominated by the bounce states (x_1, x_1')
        bounce = np.linalg.norm(V[[3, 7]], axis=0) > np.linalg.norm(V[[0, 1, 2, 4, 5, 6]], axis=0)
        order = np.argsort(bounce, kind="stable")
        self._lam = self._lam[order]
        self._to_x = self._to_x[:, order]
        self._from_x = self._from_x[order]
        self._from_force = self._from_force[order]
        self._from_coriolis = self._from_coriolis.reshape(3, 8, 4)[:, order].reshape(3, -1)
        self._split = int(np.count_nonzero(~bounce))
        self._memo_h = None
        self._memo = None
        self._rates_key = None
        self._rhs = None
        #: fixed-point sweeps of the last substep (benchmarks, tests)
        self.last_iterations = 0

    def _exponentials(self, h: float) -> tuple:
        """``exp(lam c h)`` (8, s), ``exp(-lam c h)``, ``exp(lam h)``, ``h a^T`` and ``h b``
        for the substep h."""
        if h != self._memo_h:
            z = self._lam[:, None] * (self._c[None, :] * h)
            self._memo = (np.exp(z), np.exp(-z), np.exp(self._lam * h), h * self._a.T,
                          h * self._b)
            self._memo_h = h
        return self._memo

    def _forcing(self, Vs: np.ndarray, E: np.ndarray, Einv: np.ndarray, xp: np.ndarray,
                 rhs_matrix: np.ndarray) -> np.ndarray:
        """``g`` at the stages ``Vs`` (8, s): the forcing in eigen-coordinates."""
        X = (self._to_x @ (E * Vs)).real
        X += xp
        work = self._work
        th1 = X[0]
        Y = self._poly @ ((th1 * th1) ** self._powers)  # (7, s)
        q = X[1:4]
        KX = self._K_rest * q
        np.multiply(Y[1:4], KX, out=work[1:4])
        KX *= q
        Y[4:] *= KX
        np.multiply(th1, Y[0] + Y[4] + Y[5] + Y[6], out=work[0])
        work[4:] = X[4:]
        return Einv * (rhs_matrix @ work)

    def _substep(self, x: np.ndarray, xp: np.ndarray, h: float, rhs_matrix: np.ndarray
                 ) -> np.ndarray | None:
        """One collocation substep from ``x`` (ModalModel order); None if not converged."""
        E, Einv, Eend, haT, hb = self._exponentials(h)
        v0 = self._from_x @ (x - xp[:, 0])
        v0c = v0[:, None]
        Vs = np.repeat(v0c, self._c.size, axis=1)
        k = self._split
        # stopping test: the change of every eigen-coordinate below TOLERANCE of the largest
        # start value of its block (of all blocks if that block is at rest)
        size = np.abs(v0).tolist()
        scale = max(size)
        limits = [TOLERANCE * (max(size[:k], default=0.0) or scale),
                  TOLERANCE * (max(size[k:], default=0.0) or scale)]
        sweeps = 0
        while True:
            sweeps += 1
            g = self._forcing(Vs, E, Einv, xp, rhs_matrix)
            new = g @ haT
            new += v0c
            change = np.abs(new - Vs)
            Vs = new
            worst = change[:k].max()
            if worst <= limits[0] and (k == 8 or change[k:].max() <= limits[1]):
                break
            if sweeps == MAX_ITERATIONS or not math.isfinite(worst):
                return None
        self.last_iterations = sweeps
        # the end point with the forcing of the last sweep (its stages are converged to the
        # tolerance; the Gauss weights b)
        v1 = v0 + g @ hb
        return xp[:, 0] + (self._to_x @ (Eend * v1)).real

    def step(self, x: np.ndarray, h: float, rates: tuple[float, float, float],
             inputs: np.ndarray) -> np.ndarray:
        """State after one step with held rates and inputs; ``x`` is not modified.

        Parameters
        ----------
        x : ndarray, shape (8,)
            State in ModalModel order ``(theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s])``.
        h : float
            Step size [s] (any size > 0: split into substeps of at most
            :attr:`max_substep`).
        rates : tuple of 3 floats
            Die angular rate ``(W1, W2, W3)`` [rad/s], held over the step.
        inputs : ndarray, shape (5,)
            torque_1..3 [N m], force_1 [N], accel_1 [m/s^2], held over the step.

        Returns
        -------
        ndarray, shape (8,)
            The state after the step (non-finite if the iteration did not converge or a state,
            input or rate is not finite).
        """
        x = np.array(x, dtype=float)
        h = float(h)
        if h == 0.0:
            return x
        if not (math.isfinite(h) and h > 0.0):
            return np.full(8, np.nan)
        rates = np.asarray(rates, dtype=float)
        u = np.asarray(inputs, dtype=float)
        xp = (self._particular @ u)[:, None]
        key = tuple(rates.tolist())
        if key != self._rates_key:  # [P[:, 4:] (-M^-1), P[:, 4:] (-M^-1 G(W))], memoised
            self._rhs = np.hstack((self._from_force,
                                   np.dot(rates, self._from_coriolis).reshape(8, 4)))
            self._rates_key = key
        rhs_matrix = self._rhs
        n = max(1, math.ceil(h / self.max_substep * (1.0 - 1e-12)))
        hs = h / n
        for _ in range(n):
            x = self._substep(x, xp, hs, rhs_matrix)
            if x is None:
                return np.full(8, np.nan)
        return x

    def advance(self, buf: np.ndarray, h: float) -> None:
        """Advance the stepper buffer (:data:`reduced_order.models.stepper.BUFFER`) in place.

        Parameters
        ----------
        buf : ndarray, shape (16,)
            States, held inputs and rates (SI units); the first 8 entries are overwritten.
        h : float
            Step size [s].
        """
        buf[_POS] = self.step(buf[_POS], h, (buf[13], buf[14], buf[15]), buf[8:13])
