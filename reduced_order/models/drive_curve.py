"""The static drive curve of the nonlinear rod as an odd polynomial.

The tethers are quasi-static at the drive frequency, so the drive mode's geometric nonlinearity
is its static restoring torque ``tau(theta)`` (the nonlinear rod,
:func:`reduced_order.physics.nonlinear_tether.drive_tether_state`, or the corotational FE) and
the tension ``N(theta)`` of each tether. Both are sampled at Chebyshev nodes in ``theta^2`` on
``(0, theta_max]`` and fitted by polynomials in ``theta^2``: ``tau = sum_j K_(2j+1)
theta^(2j+1)``, ``N = sum_j c_j theta^(2j+2)`` (:class:`DriveCurve`, :func:`fit_drive_curve`).

:meth:`DriveCurve.frequency_ratio` is the exact period of the conservative oscillator
``M theta'' + tau(theta) = 0`` (energy integral, with ``theta = a sin(phi)`` and the factor
``cos(phi)`` cancelled analytically, so the integrand is smooth):

    omega(a) / omega_D = 1 / [(2/pi) int_0^(pi/2) dphi / sqrt(sum_j (K_(2j+1) / K1) a^(2j)
                               (2 / (2j + 2)) sum_(i=0..j) sin(phi)^(2i))],

the backbone ``f_D(a)`` of :mod:`reduced_order.analysis.backbone` and of the reduced-order
model with ``geometric_nonlinearity`` (:mod:`reduced_order.models.geometric_nonlinearity`),
which share these fits. numpy and scipy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..physics.design import Design
from ..physics.nonlinear_tether import DRIVE_TETHERS, drive_tether_state
from ..results import Result

__all__ = ["DriveCurve", "REPORTED_AMPLITUDES", "SHIFT_1PCT", "MAX_AMPLITUDE",
           "MAX_FIT_RESIDUAL", "chebyshev_angles", "fit_drive_curve", "rod_curve",
           "covering_rod_curve"]

#: the amplitudes every backbone reports besides a_1% [rad]
REPORTED_AMPLITUDES = (0.001, 0.005, 0.01)
#: the drive frequency shift that defines a_1% [1]
SHIFT_1PCT = 0.01
#: largest amplitude of a backbone [rad]: twice the largest reported one. Beyond it the
#: polynomial in theta^2 converges slowly (the tension's series in theta^2 has a singularity
#: near the compressive buckling load, theta^2 ~ -7e-4 for the paper device)
MAX_AMPLITUDE = 0.02
#: largest relative residual of a drive-curve fit [1]
MAX_FIT_RESIDUAL = 1e-5
_FIT_NODES = 14
_FIT_DEGREE = 6  # in theta^2: K1 ... K13
_PHI_X, _PHI_W = np.polynomial.legendre.leggauss(48)


def chebyshev_angles(theta_max: float, count: int = _FIT_NODES) -> np.ndarray:
    """Angles whose squares are Chebyshev-Lobatto nodes of ``[0, theta_max^2]`` [rad].

    The nodes ``x_k = (1 - cos(pi k / count)) / 2``, ``k = 1 ... count`` (ascending, the last
    ``theta_max`` itself; ``theta = 0`` left out).

    Parameters
    ----------
    theta_max : float
        Largest angle of the fit [rad].
    count : int
        Number of nodes.
    """
    x = 0.5 * (1.0 - np.cos(np.pi * np.arange(1, count + 1) / count))
    return theta_max * np.sqrt(x)


@dataclass(frozen=True)
class DriveCurve(Result):
    """A static drive restoring torque fitted as an odd polynomial, and the tension.

    Attributes
    ----------
    source : str
        ``"rod"`` (nonlinear rod) or ``"fe"`` (corotational FE).
    theta_max : float
        Range of the fit ``(0, theta_max]`` [rad].
    torque_coefficients : ndarray
        ``K1, K3, K5, ...`` of ``tau = sum K_(2j+1) theta^(2j+1)`` [N m/rad^(2j+1)].
    tension_coefficients : ndarray
        ``N = sum c_j theta^(2j+2)`` for one tether [N/rad^(2j+2)].
    fit_residual : float
        Largest relative residual of the torque fit at its nodes [1].
    n_elements : int
        Elements per tether (FE; 0 for the rod).
    """

    source: str
    theta_max: float
    torque_coefficients: np.ndarray
    tension_coefficients: np.ndarray
    fit_residual: float
    n_elements: int = 0

    @property
    def linear_stiffness(self) -> float:
        """K1 [N m/rad]."""
        return float(self.torque_coefficients[0])

    @property
    def cubic_stiffness(self) -> float:
        """K3 of the fit [N m/rad^3]."""
        return float(self.torque_coefficients[1])

    def torque(self, theta: np.ndarray) -> np.ndarray:
        """Fitted restoring torque [N m].

        Parameters
        ----------
        theta : array_like
            Rotor angles [rad].
        """
        theta = np.asarray(theta, dtype=float)
        return theta * np.polynomial.polynomial.polyval(theta**2, self.torque_coefficients)

    def tension(self, theta: np.ndarray) -> np.ndarray:
        """Fitted tension of one tether [N].

        Parameters
        ----------
        theta : array_like
            Rotor angles [rad].
        """
        theta = np.asarray(theta, dtype=float)
        return theta**2 * np.polynomial.polynomial.polyval(theta**2, self.tension_coefficients)

    def _check(self, amplitude: np.ndarray) -> np.ndarray:
        a = np.abs(np.asarray(amplitude, dtype=float))
        if np.any(a > self.theta_max * (1 + 1e-12)):
            raise ValueError(f"amplitude beyond the fitted range {self.theta_max:g} rad")
        return a

    def frequency_ratio(self, amplitude: np.ndarray) -> np.ndarray:
        """``f_D(a) / f_D(0)`` from the exact period of the oscillator (module docstring).

        Parameters
        ----------
        amplitude : array_like
            Drive amplitudes a [rad].
        """
        a = self._check(amplitude)
        s2 = np.sin(0.25 * np.pi * (_PHI_X + 1.0)) ** 2  # sin(phi)^2 at the Gauss points
        k = self.torque_coefficients / self.linear_stiffness
        acc = np.zeros(a.shape + s2.shape)
        partial = np.zeros_like(s2)
        for j, kj in enumerate(k):
            partial = partial + s2**j  # sum_(i<=j) sin^(2i)
            acc = acc + (kj * 2.0 / (2 * j + 2)) * (a[..., None] ** (2 * j)) * partial
        if np.any(acc <= 0.0):
            raise ValueError("the fitted restoring torque is not monotone up to the amplitude")
        quarter_period = np.sum(0.25 * np.pi * _PHI_W / np.sqrt(acc), axis=-1)
        return 0.5 * np.pi / quarter_period

    def harmonic_balance_ratio(self, amplitude: np.ndarray) -> np.ndarray:
        """``f_D(a) / f_D(0)`` from first-order harmonic balance of the fitted torque.

        ``omega^2 / omega_D^2 = sum_j (K_(2j+1) / K1) a^(2j) 2 (2j+1)!! / (2j+2)!!``.

        Parameters
        ----------
        amplitude : array_like
            Drive amplitudes a [rad].
        """
        a = self._check(amplitude)
        w = np.array([2.0 * math.prod(range(1, 2 * j + 2, 2)) / math.prod(range(2, 2 * j + 3, 2))
                      for j in range(len(self.torque_coefficients))])
        k = self.torque_coefficients / self.linear_stiffness * w
        return np.sqrt(np.polynomial.polynomial.polyval(a**2, k))

    def amplitude_for_shift(self, shift: float = SHIFT_1PCT) -> float:
        """The amplitude at which ``f_D(a) / f_D(0) - 1 = shift`` [rad].

        Parameters
        ----------
        shift : float
            Relative drive frequency shift (> 0 for a hardening tether) [1].

        Raises
        ------
        ValueError
            If the shift is not reached within the fitted range.
        """
        def g(a: float) -> float:
            return float(self.frequency_ratio(a)) - 1.0 - shift

        if g(self.theta_max) < 0.0:
            raise ValueError(f"the drive frequency shift stays below {shift:g} up to "
                             f"{self.theta_max:g} rad")
        return float(brentq(g, 1e-9 * self.theta_max, self.theta_max, xtol=1e-14,
                            rtol=1e-13))


def fit_drive_curve(source: str, theta: np.ndarray, torque: np.ndarray, tension: np.ndarray,
                    n_elements: int = 0) -> DriveCurve:
    """Fit ``tau / theta`` and ``N / theta^2`` by polynomials in ``theta^2`` (least squares).

    Parameters
    ----------
    source : str
        ``"rod"`` or ``"fe"``.
    theta : array_like
        Sample angles > 0, e.g. :func:`chebyshev_angles` [rad].
    torque : array_like
        Restoring torque of the four tethers at ``theta`` [N m].
    tension : array_like
        Tension of one tether at ``theta`` [N].
    n_elements : int
        Elements per tether of an FE curve.

    Returns
    -------
    DriveCurve
    """
    theta, torque, tension = (np.asarray(v, dtype=float) for v in (theta, torque, tension))
    theta_max = float(np.max(theta))
    x = (theta / theta_max) ** 2
    deg = min(_FIT_DEGREE, theta.size - 1)
    y = torque / theta
    c = np.polynomial.polynomial.polyfit(x, y, deg)
    scale = theta_max ** (-2.0 * np.arange(deg + 1))
    residual = float(np.max(np.abs(np.polynomial.polynomial.polyval(x, c) / y - 1.0)))
    if not residual < MAX_FIT_RESIDUAL:
        raise ValueError(f"the {source} drive torque is not a polynomial in theta^2 to "
                         f"{MAX_FIT_RESIDUAL:g} up to {theta_max:g} rad (residual {residual:.3g})")
    cn = np.polynomial.polynomial.polyfit(x, tension / theta**2, deg)
    return DriveCurve(source, theta_max, c * scale, cn * scale, residual, int(n_elements))


def rod_curve(design: Design, theta_max: float) -> DriveCurve:
    """The nonlinear rod's drive curve on ``(0, theta_max]``.

    Parameters
    ----------
    design : Design
        The device.
    theta_max : float
        Largest angle [rad].
    """
    theta = chebyshev_angles(theta_max)
    states = [drive_tether_state(design, t) for t in theta]
    return fit_drive_curve("rod", theta, [DRIVE_TETHERS * s.torque for s in states],
                           [s.axial_force for s in states])



def covering_rod_curve(design: Design, theta_max: float) -> DriveCurve:
    """The rod curve on ``(0, theta_max]``, the range doubled (up to :data:`MAX_AMPLITUDE`) until
    the drive frequency shift at its end reaches 1 % (the curve of
    :func:`reduced_order.analysis.backbone.backbone`).

    Parameters
    ----------
    design : Design
        The device.
    theta_max : float
        Smallest range [rad].

    Returns
    -------
    DriveCurve
    """
    while True:
        rod = rod_curve(design, theta_max)
        if rod.frequency_ratio(theta_max) - 1.0 >= SHIFT_1PCT or theta_max >= MAX_AMPLITUDE:
            return rod
        theta_max = min(2.0 * theta_max, MAX_AMPLITUDE)
