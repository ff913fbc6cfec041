"""Reduced-order modal equations with Coriolis coupling (SPEC 2.5), as plain numpy matrices.

Generalised coordinates ``q = (theta_1, theta_2, theta_3, x_1)``: the first drive mode, the first
tilt modes about E2 and E3 and the first bounce mode, each normalised to unit rotor motion
(rad, rad, rad, m). With the die turning at the rate ``Omega`` (die axes)

    M_D th1'' + C_D th1' + K_D th1 - g (W3 th2' - W2 th3')       = torque_1
    M_T th2'' + C_T th2' + K_T th2 + g W3 th1' - g23 W1 th3'      = torque_2
    M_T th3'' + C_T th3' + K_T th3 - g W2 th1' + g23 W1 th2'      = torque_3
    M_B x1''  + C_B x1'  + K_B x1                                 = force_1 - m_B* accel_1

with ``C = omega M / Q``. The centrifugal terms (order ``W^2 J``) are omitted: relative to the
modal stiffness they are ``(W / omega)^2``, below 1e-6 for rates up to 90 rad/s (5000 deg/s).

State vector ``x = (q, q')``; inputs ``u = (torque_1, torque_2, torque_3, force_1, accel_1)``.
numpy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .coupling import gyroscopic_coefficients
from .design import Design
from .modes import ModalAnalysis, modal_analysis

__all__ = ["STATE_NAMES", "STATE_UNITS", "INPUT_NAMES", "INPUT_UNITS", "RATE_NAMES", "ModalModel"]

COORDINATES = ("theta_1", "theta_2", "theta_3", "x_1")
STATE_NAMES = COORDINATES + tuple(f"{c}_dot" for c in COORDINATES)
STATE_UNITS = ("rad", "rad", "rad", "m", "rad/s", "rad/s", "rad/s", "m/s")
INPUT_NAMES = ("torque_1", "torque_2", "torque_3", "force_1", "accel_1")
INPUT_UNITS = ("N.m", "N.m", "N.m", "N", "m/s2")
RATE_NAMES = ("rate_1", "rate_2", "rate_3")


@dataclass(frozen=True)
class ModalModel:
    """Modal masses, stiffnesses, damping and couplings of the four operating modes (SI).

    Attributes
    ----------
    mass : ndarray, shape (4,)
        Modal masses ``(M_D, M_T, M_T, M_B)`` [kg m^2, kg m^2, kg m^2, kg].
    stiffness : ndarray, shape (4,)
        Modal stiffnesses ``omega^2 M`` [N m/rad, ..., N/m].
    damping : ndarray, shape (4,)
        ``omega M / Q`` [N m s/rad, ..., N s/m].
    g, g23 : float
        Gyroscopic couplings drive-tilt and tilt-tilt, from the modal fields [kg m^2].
    g_rigid : float
        Rigid-rotor value ``J1 + J2 - J3`` [kg m^2].
    bounce_participation : float
        ``m_B*``, the bounce mode's participation mass for a die acceleration along E1 [kg].
    mass_coupling, stiffness_coupling : ndarray, shape (4, 4), optional
        Off-diagonal (symmetric) inertial and elastic coupling between the coordinates of an
        imperfect device (:mod:`reduced_order.imperfect`); zero for the symmetric device.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    g: float
    g23: float
    g_rigid: float
    bounce_participation: float
    mass_coupling: np.ndarray | None = None
    stiffness_coupling: np.ndarray | None = None

    def mass_matrix(self) -> np.ndarray:
        """Full 4 x 4 mass matrix [kg m^2 / kg]."""
        M = np.diag(self.mass)
        return M if self.mass_coupling is None else M + np.asarray(self.mass_coupling)

    def stiffness_matrix(self) -> np.ndarray:
        """Full 4 x 4 stiffness matrix [N m/rad / N/m]."""
        K = np.diag(self.stiffness)
        return K if self.stiffness_coupling is None else K + np.asarray(self.stiffness_coupling)

    @classmethod
    def from_analysis(cls, analysis: ModalAnalysis) -> "ModalModel":
        """Build the model from an exact modal analysis of a design."""
        d = analysis.design
        modes = [analysis.first(n) for n in ("drive", "tilt", "tilt", "bounce")]
        M = np.array([m.modal_mass for m in modes])
        w = np.array([m.omega for m in modes])
        Q = np.array([d.Q_drive, d.Q_tilt, d.Q_tilt, d.Q_bounce])
        c = gyroscopic_coefficients(analysis)
        bounce = analysis.first("bounce")
        lam = d.density * d.thickness * d.tether_width
        m_star = d.rotor_mass_properties.mass + 4.0 * lam * bounce._integrate(lambda s: s["U"])
        return cls(mass=M, stiffness=w**2 * M, damping=w * M / Q, g=float(c["g"]),
                   g23=float(c["g23"]), g_rigid=float(c["g_rigid"]),
                   bounce_participation=float(m_star))

    @classmethod
    def from_design(cls, design: Design) -> "ModalModel":
        """Modal analysis (first modes only) followed by :meth:`from_analysis`."""
        return cls.from_analysis(modal_analysis(design, n_modes=1))

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies of the (uncoupled) drive, tilt, tilt, bounce [Hz]."""
        return np.sqrt(self.stiffness / self.mass) / (2.0 * np.pi)

    def coupled_frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies of the coupled (M, K) [Hz], ordered as the coordinates: each
        eigenmode is assigned to the coordinate that dominates its kinetic energy (drive, the
        lower and upper tilt mode, bounce); equals :attr:`natural_frequencies_hz` without
        coupling."""
        from scipy.linalg import eigh

        M, K = self.mass_matrix(), self.stiffness_matrix()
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

    @property
    def angular_gain(self) -> float:
        """``g / M_T``, the sense-mode angular gain [1] (about 2 for a flat rotor)."""
        return self.g / self.mass[1]

    def gyroscopic(self, rates: np.ndarray) -> np.ndarray:
        """The 4 x 4 gyroscopic matrix ``G(Omega)`` [kg m^2/s] for rates ``(W1, W2, W3)`` [rad/s]."""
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

    def state_matrices(self, rates: np.ndarray = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """First-order form ``x' = A x + B u`` for constant rates.

        Returns
        -------
        A : ndarray, shape (8, 8)
        B : ndarray, shape (8, 5)
        """
        Minv = np.linalg.inv(self.mass_matrix())
        A = np.zeros((8, 8))
        A[:4, 4:] = np.eye(4)
        A[4:, :4] = -Minv @ self.stiffness_matrix()
        A[4:, 4:] = -Minv @ (np.diag(self.damping) + self.gyroscopic(rates))
        B = np.zeros((8, 5))
        B[4:, :] = Minv @ self.input_matrix()
        return A, B

    def to_dict(self) -> dict:
        """JSON-ready dictionary (lists of floats)."""
        return {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
                for k, v in asdict(self).items()}
