"""The drive backbone f_D(a), the drive-induced tilt and bounce stiffening, a_1% (SPEC 9.1).

Reduced model. The tethers are quasi-static at the drive frequency, so the drive mode is the
one-degree-of-freedom conservative oscillator

    M theta'' + tau(theta) = 0,    M = K1 / omega_D^2,

with ``tau`` the static restoring torque of the four tethers (the nonlinear rod,
:func:`reduced_order.physics.nonlinear_tether.drive_restoring_torque`, or the corotational FE,
:func:`reduced_order.physics.nonlinear_fem.fe_drive_curve`), ``K1 = tau'(0)`` and ``omega_D``
the exact linear drive frequency, so that ``f_D(0)`` is the linear modal frequency. Both routes
are treated alike (:class:`DriveCurve`): ``tau(theta) / theta`` sampled at Chebyshev nodes in
``theta^2`` on ``(0, theta_max]`` and fitted by a polynomial in ``theta^2``,
``tau = sum_j K_(2j+1) theta^(2j+1)``; the rod's tension ``N(theta) / theta^2`` likewise.

Backbone. The exact period of the oscillator at the amplitude a (energy integral, with
``theta = a sin(phi)`` and the factor ``cos(phi)`` cancelled analytically, so the integrand is
smooth):

    omega(a) / omega_D = 1 / [(2/pi) int_0^(pi/2) dphi / sqrt(sum_j (K_(2j+1) / K1) a^(2j)
                               (2 / (2j + 2)) sum_(i=0..j) sin(phi)^(2i))],

which for the Duffing oscillator is the elliptic-integral result
``pi sqrt(1 + eps) / (2 K(m))``, ``eps = K3 a^2 / K1``, ``m = eps / (2 (1 + eps))``; the
first-order harmonic balance ``omega^2 = omega_D^2 (1 + 3 K3 a^2 / (4 K1) + ...)`` is given too.
``a_1%`` solves ``f_D(a) / f_D(0) - 1 = 0.01`` (``scipy.optimize.brentq``); the default drive
amplitude rule of SPEC 9.1 is a_1% rounded down to one significant digit
(:func:`default_drive_amplitude`).

Tilt and bounce. The drive motion ``theta = a cos(omega t)`` (its harmonics neglected) makes
every tether's tension ``N(a cos(omega t))``, hence the tilt and bounce stiffness ``K(t)``
(:func:`reduced_order.physics.nonlinear_tether.tilt_stiffness`, ``bounce_stiffness``) periodic
at ``2 f_D``: ``K(t) = K_mean + K_2 cos(2 omega t) + ...`` (trapezoidal rule over one period,
spectrally accurate). The reported tilt and bounce frequencies are
``f(0) sqrt(K_mean / K(0))``; the modulation is the relative depth ``K_2 / K_mean`` of the
parametric ``2 f_D`` term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..physics.design import Design
from ..physics.modes import modal_analysis
from ..physics.nonlinear_fem import fe_drive_curve
from ..physics.nonlinear_tether import (
    DRIVE_TETHERS,
    bounce_stiffness,
    drive_cubic_stiffness,
    drive_stretch_coefficient,
    drive_tether_state,
    tilt_stiffness,
)
from ..results import Result

__all__ = ["DriveCurve", "BackbonePoint", "FECheck", "Backbone", "REPORTED_AMPLITUDES",
           "SHIFT_1PCT", "MAX_AMPLITUDE", "MAX_FIT_RESIDUAL", "chebyshev_angles", "fit_drive_curve",
           "rod_curve",
           "fe_curve", "default_drive_amplitude", "a_1pct", "backbone_point", "backbone"]

#: the amplitudes every backbone reports besides a_1% (SPEC 9.1) [rad]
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
_CYCLE = 2.0 * np.pi * np.arange(32) / 32  # trapezoidal nodes of one drive period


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


def fe_curve(design: Design, theta_max: float, n_elements: int = 32) -> DriveCurve:
    """The corotational FE's drive curve on ``(0, theta_max]``, fitted like the rod's.

    Parameters
    ----------
    design : Design
        The device.
    theta_max : float
        Largest angle [rad].
    n_elements : int
        Elements per tether.
    """
    c = fe_drive_curve(design, chebyshev_angles(theta_max), n_elements)
    return fit_drive_curve("fe", c.theta, c.torque, c.axial_force, n_elements)


def default_drive_amplitude(a_1pct: float) -> float:
    """SPEC 9.1's default drive amplitude: ``a_1pct`` rounded down to one significant digit.

    >>> default_drive_amplitude(0.002287)
    0.002

    Parameters
    ----------
    a_1pct : float
        Amplitude of a 1 % drive frequency shift [rad].
    """
    if not (math.isfinite(a_1pct) and a_1pct > 0.0):
        raise ValueError(f"a_1pct must be a finite positive number, got {a_1pct!r}")
    exponent = math.floor(math.log10(a_1pct))
    digit = math.floor(a_1pct / 10.0**exponent * (1.0 + 1e-12))
    if digit >= 10:  # log10 rounding just below a power of ten
        digit, exponent = 1, exponent + 1
    return float(f"{digit}e{exponent}")


@dataclass(frozen=True)
class BackbonePoint(Result):
    """The three frequencies at one drive amplitude.

    Attributes
    ----------
    amplitude_rad : float
        Drive amplitude a [rad].
    drive_hz : float
        Drive frequency f_D(a) (exact period of the reduced oscillator) [Hz].
    tilt_hz, bounce_hz : float
        Tilt and bounce frequencies with the mean drive-induced stiffening [Hz].
    drive_shift : float
        ``f_D(a) / f_D(0) - 1`` [1].
    tilt_modulation, bounce_modulation : float
        Relative ``2 f_D`` stiffness modulation ``K_2 / K_mean`` of tilt and bounce [1].
    tension_mean_n : float
        Cycle-mean tension of a tether [N].
    """

    amplitude_rad: float
    drive_hz: float
    tilt_hz: float
    bounce_hz: float
    drive_shift: float
    tilt_modulation: float
    bounce_modulation: float
    tension_mean_n: float


@dataclass(frozen=True)
class FECheck(Result):
    """The nonlinear rod against the corotational FE: drive frequency shifts.

    Attributes
    ----------
    n_elements : int
        Elements per tether of the FE.
    amplitudes_rad : tuple of float
        The compared amplitudes (0.01 rad and a_1%) [rad].
    shift_rod, shift_fe : tuple of float
        ``f_D(a) / f_D(0) - 1`` from the rod and from the FE, same reduction [1].
    relative_difference : tuple of float
        ``shift_fe / shift_rod - 1`` [1].
    cubic_stiffness_fe : float
        K3 of the FE fit [N m/rad^3].
    fe : DriveCurve
        The FE's fitted drive curve.
    """

    n_elements: int
    amplitudes_rad: tuple[float, ...]
    shift_rod: tuple[float, ...]
    shift_fe: tuple[float, ...]
    relative_difference: tuple[float, ...]
    cubic_stiffness_fe: float
    fe: DriveCurve


@dataclass(frozen=True)
class Backbone(Result):
    """The geometric nonlinearity of a design (``gyro-fmu backbone``).

    Attributes
    ----------
    a_1pct_rad : float
        Amplitude of a 1 % drive frequency shift [rad].
    default_drive_amplitude_rad : float
        a_1% rounded down to one significant digit (SPEC 9.1) [rad].
    drive_cubic_stiffness : float
        K3 of ``tau = K1 theta + K3 theta^3 + ...`` (rod, closed form) [N m/rad^3].
    drive_linear_stiffness : float
        K1 of the four tethers [N m/rad].
    stretch_coefficient : float
        c of the small-amplitude tension ``N = E A c theta^2`` [1/rad^2].
    duffing_shift_coefficient : float
        ``3 K3 / (8 K1)``: ``f_D(a) / f_D(0) - 1 ~ this * a^2`` for small a [1/rad^2].
    linear_hz : dict
        The linear first drive, tilt and bounce frequencies [Hz].
    backbone : tuple of BackbonePoint
        Ascending amplitudes, including 0.001, a_1%, 0.005 and 0.01 rad.
    rod : DriveCurve
        The rod's fitted drive curve.
    fe_check : FECheck or None
        The comparison with the corotational FE.
    """

    a_1pct_rad: float
    default_drive_amplitude_rad: float
    drive_cubic_stiffness: float
    drive_linear_stiffness: float
    stretch_coefficient: float
    duffing_shift_coefficient: float
    linear_hz: dict
    backbone: tuple[BackbonePoint, ...]
    rod: DriveCurve
    fe_check: FECheck | None


def _cycle_stiffness(design: Design, curve: DriveCurve, amplitude: float, stiffness
                     ) -> tuple[float, float, float]:
    """Mean, 2 f_D amplitude of ``stiffness(design, N(a cos phi))`` over a cycle, mean N."""
    N = curve.tension(amplitude * np.cos(_CYCLE))
    K = np.array([stiffness(design, float(n)) for n in N])
    return float(np.mean(K)), float(2.0 * np.mean(K * np.cos(2.0 * _CYCLE))), float(np.mean(N))


def backbone_point(design: Design, curve: DriveCurve, linear_hz: dict, amplitude: float
                   ) -> BackbonePoint:
    """Drive, tilt and bounce frequencies at one drive amplitude.

    Parameters
    ----------
    design : Design
        The device.
    curve : DriveCurve
        The drive curve (torque and tension), covering ``amplitude``.
    linear_hz : dict
        Linear ``"drive"``, ``"tilt"``, ``"bounce"`` frequencies [Hz].
    amplitude : float
        Drive amplitude [rad].

    Returns
    -------
    BackbonePoint
    """
    ratio = float(curve.frequency_ratio(amplitude))
    Kt, Kt2, N = _cycle_stiffness(design, curve, amplitude, tilt_stiffness)
    Kb, Kb2, _ = _cycle_stiffness(design, curve, amplitude, bounce_stiffness)
    Kt0, Kb0 = tilt_stiffness(design, 0.0), bounce_stiffness(design, 0.0)
    return BackbonePoint(float(amplitude), linear_hz["drive"] * ratio,
                         linear_hz["tilt"] * math.sqrt(Kt / Kt0),
                         linear_hz["bounce"] * math.sqrt(Kb / Kb0), ratio - 1.0, Kt2 / Kt,
                         Kb2 / Kb, N)


def _check_amplitudes(amplitudes) -> list[float]:
    out = []
    for a in amplitudes:
        if not (isinstance(a, (int, float)) and math.isfinite(a) and 0.0 < a <= MAX_AMPLITUDE):
            raise ValueError(f"drive amplitudes must be numbers in (0, {MAX_AMPLITUDE:g}] rad, "
                             f"got {a!r}")
        out.append(float(a))
    return out


def _covering_rod_curve(design: Design, theta_max: float) -> DriveCurve:
    """The rod curve on ``(0, theta_max]``, the range doubled (up to MAX_AMPLITUDE) until the
    drive frequency shift at its end reaches 1 %."""
    while True:
        rod = rod_curve(design, theta_max)
        if rod.frequency_ratio(theta_max) - 1.0 >= SHIFT_1PCT or theta_max >= MAX_AMPLITUDE:
            return rod
        theta_max = min(2.0 * theta_max, MAX_AMPLITUDE)


def a_1pct(design: Design) -> float:
    """The drive amplitude a_1% at which the drive frequency has risen by 1 % [rad].

    ``default_drive_amplitude(a_1pct(design))`` is SPEC 9.1's default drive amplitude.

    Parameters
    ----------
    design : Design
        The device.

    Raises
    ------
    ValueError
        If the shift stays below 1 % up to :data:`MAX_AMPLITUDE`.
    """
    return _covering_rod_curve(design, REPORTED_AMPLITUDES[-1]).amplitude_for_shift(SHIFT_1PCT)


def backbone(design: Design, amplitudes=REPORTED_AMPLITUDES, fe_elements: int | None = 32
             ) -> Backbone:
    """Backbone, tilt and bounce stiffening and a_1% of ``design`` (SPEC 9.1).

    Parameters
    ----------
    design : Design
        The device.
    amplitudes : sequence of float
        Drive amplitudes to report besides a_1%, each in ``(0, MAX_AMPLITUDE]`` [rad].
    fe_elements : int or None
        Elements per tether of the FE check (``None``: no check).

    Returns
    -------
    Backbone

    Raises
    ------
    ValueError
        For bad amplitudes, or if the drive frequency shifts by less than 1 % up to
        :data:`MAX_AMPLITUDE`.
    """
    amps = _check_amplitudes(amplitudes)
    rod = _covering_rod_curve(design, max(amps + [REPORTED_AMPLITUDES[-1]]))
    theta_max = rod.theta_max
    a1 = rod.amplitude_for_shift(SHIFT_1PCT)
    analysis = modal_analysis(design, 1)
    linear_hz = {k: analysis.first(k).frequency_hz for k in ("drive", "tilt", "bounce")}
    points = tuple(backbone_point(design, rod, linear_hz, a) for a in sorted(set(amps + [a1])))
    K1 = rod.linear_stiffness
    K3 = drive_cubic_stiffness(design)
    check = None
    if fe_elements is not None:
        fe = fe_curve(design, theta_max, fe_elements)
        compared = (REPORTED_AMPLITUDES[-1], a1)
        s_rod = tuple(float(rod.frequency_ratio(a)) - 1.0 for a in compared)
        s_fe = tuple(float(fe.frequency_ratio(a)) - 1.0 for a in compared)
        check = FECheck(int(fe_elements), compared, s_rod, s_fe,
                        tuple(f / r - 1.0 for f, r in zip(s_fe, s_rod)), fe.cubic_stiffness, fe)
    return Backbone(a1, default_drive_amplitude(a1), K3, K1, drive_stretch_coefficient(design),
                    3.0 * K3 / (8.0 * K1), linear_hz, points, rod, check)
