"""Reduced-order modal equations with Coriolis coupling, as plain numpy matrices.

Generalised coordinates ``q = (theta_1, theta_2, theta_3, x_1)``: the first drive mode, the first
tilt modes about E2 and E3 and the first bounce mode, each normalised to unit rotor motion
(rad, rad, rad, m). With the die turning at the rate ``Omega`` (die axes)

    M_D th1'' + C_D th1' + K_D th1 - g (W3 th2' - W2 th3')       = torque_1 - b_D W1'
    M_T th2'' + C_T th2' + K_T th2 + g W3 th1' - g23 W1 th3'      = torque_2 - b_T W2'
    M_T th3'' + C_T th3' + K_T th3 - g W2 th1' + g23 W1 th2'      = torque_3 - b_T W3'
    M_B x1''  + C_B x1'  + K_B x1                                 = force_1 - m_B* accel_1

with ``C = omega M / Q`` (the tilt pair's 2 x 2 block may have its own principal axes:
anisodamping). The centrifugal terms (order ``W^2 J``) are omitted: relative to the
modal stiffness they are ``(W / omega)^2``, below 1e-6 for rates up to 90 rad/s (5000 deg/s).

The die's angular acceleration ``W'`` acts through the inertial participations
``b = (b_D, b_T, b_T)`` (:func:`reduced_order.physics.coupling.inertial_participation`; about
``M``). For a rate held constant over each step (zero-order hold) ``W'`` is a train of impulses:
at a step boundary where the rates change by ``dW`` the velocities jump by ``-M^-1 b dW``
(positions are continuous), exactly; :meth:`ModalModel.angular_acceleration_input` is that jump
per unit ``dW``, and the input matrix of ``W'`` in the first-order form.

State vector ``x = (q, q')``; inputs ``u = (torque_1, torque_2, torque_3, force_1, accel_1)``.
The model is built by the reductors of :mod:`reduced_order.models.reductors` (symmetric and
imperfect device); it knows nothing of the design it came from (pyMOR's split of models and
reductors). numpy and scipy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

from ..constants import STEPS_PER_DRIVE_PERIOD
from ..results import Result
from ..signals import COORDINATES, MECHANICAL_INPUTS, RATES, STATES, names

__all__ = ["COORDINATE_NAMES", "STATE_NAMES", "STATE_UNITS", "INPUT_NAMES", "INPUT_UNITS",
           "RATE_NAMES", "ModalModel", "communication_step"]

COORDINATE_NAMES = names(COORDINATES)
STATE_NAMES = names(STATES)
STATE_UNITS = tuple(s.unit for s in STATES)
INPUT_NAMES = names(MECHANICAL_INPUTS)
INPUT_UNITS = tuple(s.unit for s in MECHANICAL_INPUTS)
RATE_NAMES = names(RATES)


def communication_step(f_drive_hz: float, steps_per_period: int = STEPS_PER_DRIVE_PERIOD
                       ) -> float:
    """Communication step ``h = 1 / (N f_D)`` of the carrier-level co-simulation [s].

    Parameters
    ----------
    f_drive_hz : float
        Drive frequency ``f_D`` [Hz]: the frequency the drive loop locks to
        (:attr:`ModalModel.drive_frequency_hz`, MemsGyro.fmu's ``f_drive``).
    steps_per_period : int
        Communication steps per drive period ``N`` [1].

    Returns
    -------
    float
        The step [s].

    Raises
    ------
    ValueError
        A drive frequency that is not a positive finite number, or ``steps_per_period`` not an
        integer of at least 1.

    >>> communication_step(1000.0, 4)
    0.00025
    """
    try:
        f = float(f_drive_hz)
    except (TypeError, ValueError):
        f = math.nan
    if not (math.isfinite(f) and f > 0.0):
        raise ValueError(f"f_drive_hz must be a positive finite frequency [Hz], got {f_drive_hz!r}")
    try:
        n = int(steps_per_period)
    except (TypeError, ValueError, OverflowError):
        n = 0
    if isinstance(steps_per_period, bool) or n != steps_per_period or n < 1:
        raise ValueError(f"steps_per_period must be an integer >= 1, got {steps_per_period!r}")
    return 1.0 / (n * f)


@dataclass(frozen=True, eq=False)
class ModalModel(Result):
    """Second-order modal equations of the four operating modes with Coriolis coupling (SI).

    ``M q'' + (C + G(Omega)) q' + K q = B u`` with ``q = COORDINATE_NAMES`` and
    ``u = INPUT_NAMES``; units of the rows and columns: kg m^2 (rotations) and kg (bounce) for
    ``M``, N m s/rad and N s/m for ``C``, N m/rad and N/m for ``K``.

    Attributes
    ----------
    mass_matrix : ndarray, shape (4, 4)
        Symmetric positive-definite mass matrix ``M``; diagonal ``(M_D, M_T, M_T, M_B)`` for the
        symmetric device, with inertial coupling for an imperfect one.
    damping_matrix : ndarray, shape (4, 4)
        Symmetric damping matrix ``C`` (``diag(omega M / Q)`` for modal damping).
    stiffness_matrix : ndarray, shape (4, 4)
        Symmetric stiffness matrix ``K``; its off-diagonal (elastic coupling of an imperfect
        device) gives quadrature and cross-axis sensitivity.
    g, g23 : float
        Gyroscopic couplings drive-tilt and tilt-tilt, from the modal fields [kg m^2].
    g_rigid : float
        Rigid-rotor value ``J1 + J2 - J3`` [kg m^2].
    bounce_participation : float
        ``m_B*``, the bounce mode's participation mass for a die acceleration along E1 [kg].
    inertial_participation : array_like, shape (3,), optional
        ``(b_D, b_T, b_T)``, the generalised inertial torque of the drive and tilt modes per
        unit angular acceleration of the die about E1, E2, E3 [kg m^2]; default the
        rotation masses ``(M_D, M_T, M_T)`` (the diagonal of ``M``).
    """

    mass_matrix: np.ndarray
    damping_matrix: np.ndarray
    stiffness_matrix: np.ndarray
    g: float
    g23: float
    g_rigid: float
    bounce_participation: float
    inertial_participation: np.ndarray | tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for f in ("mass_matrix", "damping_matrix", "stiffness_matrix"):
            a = np.array(getattr(self, f), dtype=float)
            if a.shape != (4, 4) or not np.all(np.isfinite(a)):
                raise ValueError(f"{f} must be a finite 4 x 4 matrix, got shape {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, f, a)
        b = self.inertial_participation
        b = np.diag(self.mass_matrix)[:3].copy() if b is None else np.array(b, dtype=float)
        if b.shape != (3,) or not np.all(np.isfinite(b)):
            raise ValueError(f"inertial_participation must be three finite numbers [kg m^2], "
                             f"got {self.inertial_participation!r}")
        b.setflags(write=False)
        object.__setattr__(self, "inertial_participation", b)

    @property
    def mass(self) -> np.ndarray:
        """Diagonal of the mass matrix ``(M_D, M_T, M_T, M_B)`` [kg m^2, ..., kg]."""
        return np.diag(self.mass_matrix).copy()

    @property
    def damping(self) -> np.ndarray:
        """Diagonal of the damping matrix [N m s/rad, ..., N s/m]."""
        return np.diag(self.damping_matrix).copy()

    @property
    def stiffness(self) -> np.ndarray:
        """Diagonal of the stiffness matrix ``omega^2 M`` [N m/rad, ..., N/m]."""
        return np.diag(self.stiffness_matrix).copy()

    @property
    def is_coupled(self) -> bool:
        """True when M or K has off-diagonal entries (an imperfect device)."""
        off = ~np.eye(4, dtype=bool)
        return bool(np.any(self.mass_matrix[off]) or np.any(self.stiffness_matrix[off]))

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies of the (uncoupled) drive, tilt, tilt, bounce [Hz]."""
        return np.sqrt(self.stiffness / self.mass) / (2.0 * np.pi)

    @property
    def drive_frequency_hz(self) -> float:
        """The drive frequency the drive loop locks to at zero rate, MemsGyro.fmu's ``f_drive``
        [Hz]: the drive frequency of the coupled (M, K) (:meth:`coupled_frequencies_hz`) for an
        imperfect device (:attr:`is_coupled`), the natural one otherwise (there the two agree
        to a few units in the last place)."""
        f = self.coupled_frequencies_hz() if self.is_coupled else self.natural_frequencies_hz
        return float(f[0])

    def communication_step(self, steps_per_period: int = STEPS_PER_DRIVE_PERIOD) -> float:
        """Communication step ``1 / (N f_D)`` at :attr:`drive_frequency_hz` [s]
        (:func:`communication_step`).

        Parameters
        ----------
        steps_per_period : int
            Communication steps per drive period ``N`` [1].
        """
        return communication_step(self.drive_frequency_hz, steps_per_period)

    def coupled_frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies of the coupled (M, K) [Hz], ordered as the coordinates: each
        eigenmode is assigned to the coordinate that dominates its kinetic energy (drive, the
        lower and upper tilt mode, bounce); equals :attr:`natural_frequencies_hz` without
        coupling."""
        M, K = self.mass_matrix, self.stiffness_matrix
        w2, V = eigh(K, M)
        share = V * (M @ V)  # kinetic-energy share of each coordinate in each mode
        out = np.empty(4)
        tilt = []
        for k in np.argsort(w2):
            i = int(np.argmax(np.abs(share[:, k])))
            f = np.sqrt(w2[k]) / (2.0 * np.pi)
            if i in (1, 2):
                tilt.append(f)
            else:
                out[i] = f
        out[1], out[2] = sorted(tilt)
        return out

    def coriolis_gain(self, drive_amplitude: float, carrier: float | None = None) -> float:
        """``g a w``: the Coriolis torque amplitude on a tilt coordinate per unit rate about
        the other in-plane axis, with the drive at amplitude ``a`` and circular frequency ``w``
        [N m s/rad]; the force-rebalance calibration (``rebalance_scale_factor``).

        Parameters
        ----------
        drive_amplitude : float
            Drive amplitude ``a`` [rad].
        carrier : float, optional
            Drive circular frequency ``w`` [rad/s] (default: the drive natural frequency).
        """
        w = 2.0 * np.pi * float(self.natural_frequencies_hz[0]) if carrier is None else carrier
        return float(self.g * drive_amplitude * w)

    @property
    def angular_gain(self) -> float:
        """``g / M_T``, the sense-mode angular gain [1] (about 2 for a flat rotor)."""
        return self.g / self.mass[1]

    def gyroscopic(self, rates: np.ndarray) -> np.ndarray:
        """The 4 x 4 gyroscopic matrix ``G(Omega)`` [kg m^2/s].

        Parameters
        ----------
        rates : array_like, shape (3,)
            Die angular rate ``(W1, W2, W3)`` about E1, E2, E3 [rad/s].

        Returns
        -------
        ndarray, shape (4, 4)
            Skew-symmetric ``G``, rows and columns ordered as ``COORDINATE_NAMES``.
        """
        W1, W2, W3 = (float(r) for r in rates)
        g, g23 = self.g, self.g23
        return np.array([
            [0.0, -g * W3, g * W2, 0.0],
            [g * W3, 0.0, -g23 * W1, 0.0],
            [-g * W2, g23 * W1, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
        ])

    def input_matrix(self) -> np.ndarray:
        """Generalised forces per input, shape (4, 5), for ``u = INPUT_NAMES``."""
        Bq = np.zeros((4, 5))
        Bq[0, 0] = Bq[1, 1] = Bq[2, 2] = Bq[3, 3] = 1.0
        Bq[3, 4] = -self.bounce_participation
        return Bq

    def angular_acceleration_input(self) -> np.ndarray:
        """Input matrix ``B_W`` of the die's angular acceleration, shape (8, 3) [1, m/rad].

        ``x' = A x + B u + B_W W'`` with ``B_W = [0; -M^-1 diag(b)]`` (the ``-b W'`` terms of
        the module docstring, ``b`` = :attr:`inertial_participation`). For zero-order-hold rates
        a step ``dW`` of the held rates at a step boundary is an impulse of ``W'``: the state
        jumps by ``B_W dW`` (the velocities only; through ``M^-1`` an imperfect device's
        inertial coupling spreads it over the coordinates).

        Returns
        -------
        ndarray, shape (8, 3)
            Rows: the states (ModalModel order); columns: ``W1', W2', W3'`` [rad/s^2], or the
            rate steps ``dW1, dW2, dW3`` [rad/s] for the jump. Dimensionless in the rotation
            rows, m/rad in the bounce row (non-zero only with inertial coupling).
        """
        Bw = np.zeros((4, 3))
        Bw[[0, 1, 2], [0, 1, 2]] = -self.inertial_participation
        out = np.zeros((8, 3))
        out[4:] = np.linalg.solve(self.mass_matrix, Bw)
        return out

    def state_matrices(self, rates: np.ndarray = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """First-order form ``x' = A x + B u`` for constant rates.

        Parameters
        ----------
        rates : array_like, shape (3,)
            Constant die angular rate ``(W1, W2, W3)`` about E1, E2, E3 [rad/s].

        Returns
        -------
        A : ndarray, shape (8, 8)
        B : ndarray, shape (8, 5)
        """
        Minv = np.linalg.inv(self.mass_matrix)
        A = np.zeros((8, 8))
        A[:4, 4:] = np.eye(4)
        A[4:, :4] = -Minv @ self.stiffness_matrix
        A[4:, 4:] = -Minv @ (self.damping_matrix + self.gyroscopic(rates))
        B = np.zeros((8, 5))
        B[4:, :] = Minv @ self.input_matrix()
        return A, B
