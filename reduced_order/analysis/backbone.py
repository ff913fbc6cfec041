"""The drive backbone f_D(a), the drive-induced tilt and bounce stiffening, a_1%.

Reduced model. The tethers are quasi-static at the drive frequency, so the drive mode is the
one-degree-of-freedom conservative oscillator

    M theta'' + tau(theta) = 0,    M = K1 / omega_D^2,

with ``tau`` the static restoring torque of the four tethers (the nonlinear rod,
:func:`reduced_order.physics.nonlinear_tether.drive_restoring_torque`, or the corotational FE,
:func:`reduced_order.physics.nonlinear_fem.fe_drive_curve`), ``K1 = tau'(0)`` and ``omega_D``
the exact linear drive frequency, so that ``f_D(0)`` is the linear modal frequency. Both routes
are treated alike (:class:`DriveCurve`): ``tau(theta) / theta`` sampled at Chebyshev nodes in
``theta^2`` on ``(0, theta_max]`` and fitted by a polynomial in ``theta^2``,
``tau = sum_j K_(2j+1) theta^(2j+1)``; the rod's tension ``N(theta) / theta^2`` likewise. The
fit lives in :mod:`reduced_order.models.drive_curve` (re-exported here), which the reduced-order
model's ``geometric_nonlinearity`` uses too, so that its free drive period is this backbone.

Backbone. The exact period of the oscillator at the amplitude a (energy integral, with
``theta = a sin(phi)`` and the factor ``cos(phi)`` cancelled analytically, so the integrand is
smooth):

    omega(a) / omega_D = 1 / [(2/pi) int_0^(pi/2) dphi / sqrt(sum_j (K_(2j+1) / K1) a^(2j)
                               (2 / (2j + 2)) sum_(i=0..j) sin(phi)^(2i))],

which for the Duffing oscillator is the elliptic-integral result
``pi sqrt(1 + eps) / (2 K(m))``, ``eps = K3 a^2 / K1``, ``m = eps / (2 (1 + eps))``; the
first-order harmonic balance ``omega^2 = omega_D^2 (1 + 3 K3 a^2 / (4 K1) + ...)`` is given too.
``a_1%`` solves ``f_D(a) / f_D(0) - 1 = 0.01`` (``scipy.optimize.brentq``); the default drive
amplitude is a_1% rounded down to one significant digit
(:func:`default_drive_amplitude`).

Tilt and bounce. The drive motion ``theta = a cos(omega t)`` (its harmonics neglected) makes
every tether's tension ``N(a cos(omega t))``, hence the tilt and bounce stiffness ``K(t)``
(:func:`reduced_order.physics.nonlinear_tether.tilt_stiffness`, ``bounce_stiffness``) periodic
at ``2 f_D``: ``K(t) = K_mean + K_2 cos(2 omega t) + ...`` (trapezoidal rule over one period,
spectrally accurate). The reported tilt and bounce frequencies are
``f(0) sqrt(K_mean / K(0))``; the modulation is the relative depth ``K_2 / K_mean`` of the
parametric ``2 f_D`` term.

Scale factor. At each amplitude the operating point of the reduced-order model with the
stretching (:func:`reduced_order.models.operating_point.operating_point`, the same drive curve
and the tilt and bounce terms of :mod:`reduced_order.models.geometric_nonlinearity`) gives the
open-loop scale factor by harmonic balance, the mean stiffening and half the ``2 f_D``
modulation acting on the in-phase (Coriolis) tilt, and its ratio to the linear model's ``Re S``
at the same amplitude: what a sensor calibrated on the linear model reads; the force-rebalance
calibration ``g a w_D(a)`` moves by ``f_D(a) / f_D(0)`` only. ``a_SF1%`` solves
``|SF(a) / Re S(a) - 1| = 0.01`` (:func:`a_sf_1pct`), the linear range by the scale factor; the
sensitivity ``d ln SF / d ln a`` at the default amplitude is 1 for the linear model (SF is
proportional to a) plus the stretching's part, about ``2 c a^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..constants import DRIVE_AMPLITUDE
from ..models.drive_curve import (
    MAX_AMPLITUDE,
    MAX_FIT_RESIDUAL,
    REPORTED_AMPLITUDES,
    SHIFT_1PCT,
    DriveCurve,
    chebyshev_angles,
    covering_rod_curve,
    fit_drive_curve,
    rod_curve,
)
from ..models.geometric_nonlinearity import GeometricNonlinearity, geometric_nonlinearity
from ..models.modal_model import ModalModel
from ..models.operating_point import operating_point
from ..models.reductors import symmetric_modal_model
from ..physics.design import Design
from ..physics.modes import modal_analysis
from ..physics.nonlinear_fem import fe_drive_curve
from ..physics.nonlinear_tether import (
    bounce_stiffness,
    drive_cubic_stiffness,
    drive_stretch_coefficient,
    tilt_stiffness,
)
from ..results import Result

__all__ = ["DriveCurve", "BackbonePoint", "FECheck", "Backbone", "REPORTED_AMPLITUDES",
           "BACKBONE_AMPLITUDES", "SHIFT_1PCT", "MAX_AMPLITUDE", "MAX_FIT_RESIDUAL",
           "chebyshev_angles", "fit_drive_curve", "rod_curve", "fe_curve",
           "default_drive_amplitude", "a_1pct", "a_sf_1pct", "scale_factor_sensitivity",
           "backbone_point", "backbone"]

#: the rows of :func:`backbone` besides a_1%: the reported amplitudes and the default drive
#: amplitude [rad]
BACKBONE_AMPLITUDES = tuple(sorted(set(REPORTED_AMPLITUDES) | {DRIVE_AMPLITUDE}))

_CYCLE = 2.0 * np.pi * np.arange(32) / 32  # trapezoidal nodes of one drive period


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
    """The default drive amplitude: ``a_1pct`` rounded down to one significant digit.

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
    scale_factor_rad_per_rad_s : float
        Open-loop scale factor with the stretching (harmonic balance at the operating point;
        NaN inside the tilt's parametric resonance) [rad per rad/s].
    scale_factor_ratio : float
        That over the linear model's ``Re S`` at the same amplitude [1].
    rebalance_scale_factor_ratio : float
        ``g a w_D(a) / (g a w_D(0))`` = ``f_D(a) / f_D(0)``: the force-rebalance scale factor
        against the linear calibration [1].
    tilt_stable : bool
        False inside the tilt's parametric resonance of the ``2 f_D`` modulation.
    """

    amplitude_rad: float
    drive_hz: float
    tilt_hz: float
    bounce_hz: float
    drive_shift: float
    tilt_modulation: float
    bounce_modulation: float
    tension_mean_n: float
    scale_factor_rad_per_rad_s: float
    scale_factor_ratio: float
    rebalance_scale_factor_ratio: float
    tilt_stable: bool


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
        a_1% rounded down to one significant digit (the default drive amplitude) [rad].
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
    a_sf_1pct_rad : float
        Amplitude at which the open-loop scale factor has moved by 1 % from the linear
        model's (:func:`a_sf_1pct`; NaN if it does not within the fitted range) [rad].
    scale_factor_sensitivity : float
        ``d ln SF / d ln a`` of the open-loop scale factor at the default drive amplitude [1]
        (1 for the linear model).
    backbone : tuple of BackbonePoint
        Ascending amplitudes, including 0.001, the default drive amplitude 0.002, a_1%, 0.005
        and 0.01 rad.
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
    a_sf_1pct_rad: float
    scale_factor_sensitivity: float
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


def backbone_point(design: Design, curve: DriveCurve, linear_hz: dict, amplitude: float,
                   model: ModalModel | None = None, terms: GeometricNonlinearity | None = None
                   ) -> BackbonePoint:
    """Drive, tilt and bounce frequencies and the scale factor at one drive amplitude.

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
    model : ModalModel, optional
        The device's reduced-order model (default: ``symmetric_modal_model(design)``).
    terms : GeometricNonlinearity, optional
        Its stretching terms on ``curve`` (default:
        ``geometric_nonlinearity(design, curve)``).

    Returns
    -------
    BackbonePoint
    """
    model = symmetric_modal_model(design) if model is None else model
    terms = geometric_nonlinearity(design, curve) if terms is None else terms
    point = operating_point(model, terms, amplitude, peak=True)  # the orbit of this peak
    ratio = point.drive_frequency_ratio  # the curve's exact period
    Kt, Kt2, N = _cycle_stiffness(design, curve, amplitude, tilt_stiffness)
    Kb, Kb2, _ = _cycle_stiffness(design, curve, amplitude, bounce_stiffness)
    Kt0, Kb0 = tilt_stiffness(design, 0.0), bounce_stiffness(design, 0.0)
    return BackbonePoint(float(amplitude), linear_hz["drive"] * ratio,
                         linear_hz["tilt"] * math.sqrt(Kt / Kt0),
                         linear_hz["bounce"] * math.sqrt(Kb / Kb0), ratio - 1.0, Kt2 / Kt,
                         Kb2 / Kb, N, point.scale_factor, point.scale_factor_ratio,
                         point.rebalance_scale_factor_ratio, point.tilt_stable)


def a_sf_1pct(model: ModalModel, terms: GeometricNonlinearity) -> float:
    """The smallest drive amplitude at which the open-loop scale factor with the stretching is
    1 % off the linear model's (``|scale_factor_ratio - 1| = 0.01``,
    :attr:`~reduced_order.models.operating_point.OperatingPoint.scale_factor_ratio`) [rad].

    The ratio is sampled on 64 amplitudes up to the terms' fitted range (a sample inside the
    tilt's parametric resonance ends the search) and the first crossing refined (brentq).

    Parameters
    ----------
    model : ModalModel
        The device.
    terms : GeometricNonlinearity
        Its stretching terms.

    Returns
    -------
    float
        The amplitude [rad], NaN if the scale factor moves by less than 1 % over the range.
    """
    def g(a: float) -> float:
        return (abs(operating_point(model, terms, a, peak=True).scale_factor_ratio - 1.0)
                - SHIFT_1PCT)

    grid = terms.theta_max * np.arange(1, 65) / 64
    lo = 0.0
    for a in grid:
        value = g(float(a))
        if not math.isfinite(value):
            break
        if value >= 0.0:
            return float(brentq(g, max(lo, 1e-6 * a), float(a), xtol=1e-14, rtol=1e-12))
        lo = float(a)
    return math.nan


def scale_factor_sensitivity(model: ModalModel, terms: GeometricNonlinearity,
                             amplitude: float) -> float:
    """``d ln SF / d ln a`` of the open-loop scale factor with the stretching at ``amplitude``
    (central difference, relative step 1e-4; 1 for the linear model, SF ~ a) [1].

    Parameters
    ----------
    model : ModalModel
        The device.
    terms : GeometricNonlinearity
        Its stretching terms.
    amplitude : float
        Drive amplitude [rad].
    """
    e = 1e-4
    hi, lo = (operating_point(model, terms, amplitude * (1.0 + s * e), peak=True).scale_factor
              for s in (1.0, -1.0))
    return float(math.log(hi / lo) / math.log((1.0 + e) / (1.0 - e)))


def _check_amplitudes(amplitudes) -> list[float]:
    out = []
    for a in amplitudes:
        if not (isinstance(a, (int, float)) and math.isfinite(a) and 0.0 < a <= MAX_AMPLITUDE):
            raise ValueError(f"drive amplitudes must be numbers in (0, {MAX_AMPLITUDE:g}] rad, "
                             f"got {a!r}")
        out.append(float(a))
    return out


def a_1pct(design: Design) -> float:
    """The drive amplitude a_1% at which the drive frequency has risen by 1 % [rad].

    ``default_drive_amplitude(a_1pct(design))`` is the default drive amplitude.

    Parameters
    ----------
    design : Design
        The device.

    Raises
    ------
    ValueError
        If the shift stays below 1 % up to :data:`MAX_AMPLITUDE`.
    """
    return covering_rod_curve(design, REPORTED_AMPLITUDES[-1]).amplitude_for_shift(SHIFT_1PCT)


def backbone(design: Design, amplitudes=BACKBONE_AMPLITUDES, fe_elements: int | None = 32
             ) -> Backbone:
    """Backbone, tilt and bounce stiffening, scale factor, a_1% and a_SF1% of ``design``.

    Parameters
    ----------
    design : Design
        The device.
    amplitudes : sequence of float
        Drive amplitudes to report besides a_1%, each in ``(0, MAX_AMPLITUDE]`` [rad]
        (default :data:`BACKBONE_AMPLITUDES`).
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
    rod = covering_rod_curve(design, max(amps + [REPORTED_AMPLITUDES[-1]]))
    theta_max = rod.theta_max
    a1 = rod.amplitude_for_shift(SHIFT_1PCT)
    analysis = modal_analysis(design, 1)
    linear_hz = {k: analysis.first(k).frequency_hz for k in ("drive", "tilt", "bounce")}
    model = symmetric_modal_model(design)
    terms = geometric_nonlinearity(design, rod)
    points = tuple(backbone_point(design, rod, linear_hz, a, model, terms)
                   for a in sorted(set(amps + [a1])))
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
    default = default_drive_amplitude(a1)
    return Backbone(a1, default, K3, K1, drive_stretch_coefficient(design),
                    3.0 * K3 / (8.0 * K1), a_sf_1pct(model, terms),
                    scale_factor_sensitivity(model, terms, default), linear_hz, points, rod,
                    check)
