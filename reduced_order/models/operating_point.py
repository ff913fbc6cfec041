"""The operating point with the tethers' stretching: drive frequency, stiffening, calibration.

With the geometric nonlinearity (:mod:`reduced_order.models.geometric_nonlinearity`) the drive at
the amplitude ``a`` sets the operating point of the whole device. ``a`` is what the AGC holds:
the amplitude of the fundamental of ``theta_1`` (the demodulated drive); the free drive orbit
``M theta'' + (K_D / K1) tau(theta) = 0`` of the terms' torque polynomial has a slightly larger
peak ``A`` (its third harmonic; 6.3e-4 of a at 2 mrad for the ``paper`` device).

* **The drive orbit.** With ``theta = A sin(psi)`` the time along a quarter period is
  ``t(psi) = int_0^psi du / (w_D(0) sqrt(s(u)))``, ``s`` the energy integrand of
  :meth:`~reduced_order.models.drive_curve.DriveCurve.frequency_ratio` (its Gauss-Legendre
  nodes), so that ``phi = w t`` is the drive phase of the orbit ``theta_1(phi)``, 0 at the
  upward zero crossing (the electronics' convention ``theta_1 = a sin(phi) + ...``). Every
  cycle average is a quadrature over ``psi`` with ``dt = dpsi / (w_D(0) sqrt(s))``, each
  ``t(psi)`` a Gauss-Legendre integral of its own: the fundamental
  ``a = (2/T) int theta_1 sin(phi) dt``, from which ``A`` is found for a given ``a``
  (fixed-point iteration), and the mean and ``2 f_D`` parts of the stiffening.
* **Drive frequency** ``w_D(a) = w_D(0) f_D(A) / f_D(0)``, the exact period at the orbit's peak
  (the backbone of :mod:`reduced_order.analysis.backbone`); ``w_D(0)`` is the model's natural
  drive frequency. The drive acts as the linear stiffness ``K_D (w_D(a) / w_D(0))^2`` (its
  describing function at the exact period).
* **Tilt and bounce stiffening**: the relative stiffening ``t(theta_1)`` of the model over the
  orbit, ``t = t_mean - t_2 cos(2 phi) + ...`` (the tension is largest at the turning points,
  ``phi = pi/2``): the stiffness is ``K (1 + t_mean)`` with the parametric term
  ``-K t_2 cos(2 phi)``; the reported modulation is the backbone's relative depth
  ``t_2 / (1 + t_mean)``, and bounce likewise with ``b(theta_1)``.
* **Open-loop scale factor** (harmonic balance). The Coriolis torque ``g a w W`` on a tilt is
  in phase with the drive velocity ``cos(phi)``. Writing the tilt as
  ``x = X_c cos(phi) + X_s sin(phi)``, the fundamental of ``-K_2 cos(2 phi) x``
  (``K_2 = K t_2``) is ``-K_2/2 (X_c cos(phi) - X_s sin(phi))``: the in-phase part sees the
  stiffness ``K_mean - K_2/2`` (where the tension is smallest), the quadrature part
  ``K_mean + K_2/2``, so the modulation counts half. With damping ``C`` at ``w = w_D(a)``:

      [[K_mean - K_2/2 - M w^2,  C w                   ]  [X_c]   [g a w W]
       [-C w,                    K_mean + K_2/2 - M w^2]] [X_s] = [0      ],

  and the open-loop scale factor is ``X_c / W`` [rad of tilt per rad/s]: the demodulated
  ``theta_3_I`` per unit ``rate_2``. Without stiffening it is the linear ``Re S``
  (:func:`reduced_order.models.sensor.nominal_calibration`), which :func:`operating_point`
  also reports, so the ratio of the two is the scale-factor change the stretching makes. The
  determinant ``(K_mean - M w^2)^2 - (K_2/2)^2 + (C w)^2`` is negative inside the first
  parametric resonance of the tilt (the ``2 f_D`` modulation with the tilt near the drive,
  Mathieu's first tongue): the tilt then grows and has no steady scale factor
  (:attr:`OperatingPoint.tilt_stable` false, the scale factor NaN).
* **Force-rebalance calibration** ``g a w_D(a)``
  (:meth:`~reduced_order.models.modal_model.ModalModel.coriolis_gain`): the rebalance nulls the
  tilt, so only the drive frequency acts.

Left out: the tilt's response at ``3 f_D`` (it feeds back at second order in ``t_2``) and, for
an imperfect device, the deviations' effect on the terms (the nominal design's terms act on the
coupled model's coordinates, as in MemsGyro.fmu). The tilt of the calibration is ``theta_3``
(the nominal device's tilts are alike).

numpy and scipy only: vendored into GyroSensor.fmu.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..results import Result
from .drive_curve import DriveCurve
from .geometric_nonlinearity import GeometricNonlinearity
from .modal_model import ModalModel

__all__ = ["OperatingPoint", "operating_point", "operating_calibration", "operating_model",
           "modulation_stiffness", "modulation_feedback", "harmonic_balance_scale_factor",
           "ENVELOPE_CHANNELS"]

TWO_PI = 2.0 * math.pi
#: Gauss-Legendre nodes and weights on [-1, 1] of the orbit's quadratures
_GL_X, _GL_W = np.polynomial.legendre.leggauss(48)
#: the fixed-point iteration for the orbit's peak: relative tolerance, most iterations
_PEAK_TOLERANCE, _PEAK_ITERATIONS = 1e-15, 100
#: the tilt coordinate of the calibration (theta_3: rate_2 -> theta_3_I)
_TILT = 2
#: the demodulated channels of the coordinates, in the order of :func:`modulation_feedback`
ENVELOPE_CHANNELS = tuple((j, c) for j in range(4) for c in "IQ")


@dataclass(frozen=True)
class OperatingPoint(Result):
    """The device at the drive amplitude ``a`` with the tethers' stretching (module docstring).

    Attributes
    ----------
    amplitude_rad : float
        Drive amplitude a: the fundamental of theta_1, what the AGC holds [rad].
    peak_amplitude_rad : float
        The peak A of the drive orbit of that fundamental [rad].
    drive_frequency_ratio : float
        ``f_D(A) / f_D(0)`` (exact period) [1].
    drive_frequency_hz : float
        ``f_D(a)``: the model's natural drive frequency times that ratio [Hz].
    tilt_stiffening, bounce_stiffening : float
        Cycle-mean relative stiffening ``K_mean / K(0) - 1`` of tilt and bounce [1].
    tilt_modulation, bounce_modulation : float
        Relative ``2 f_D`` depth ``K_2 / K_mean`` of tilt and bounce [1].
    tilt_stable : bool
        The tilt is outside the parametric resonance of the ``2 f_D`` modulation (module
        docstring); else it grows and the open-loop scale factor is NaN.
    scale_factor : float
        Open-loop scale factor at the operating point (harmonic balance) [rad per rad/s = s].
    rebalance_scale_factor : float
        Force-rebalance calibration ``g a w_D(a)`` [N m s/rad].
    linear_scale_factor : float
        The linear model's ``Re S`` at the same amplitude [s].
    linear_rebalance_scale_factor : float
        The linear model's ``g a w_D(0)`` [N m s/rad].
    """

    amplitude_rad: float
    peak_amplitude_rad: float
    drive_frequency_ratio: float
    drive_frequency_hz: float
    tilt_stiffening: float
    tilt_modulation: float
    bounce_stiffening: float
    bounce_modulation: float
    tilt_stable: bool
    scale_factor: float
    rebalance_scale_factor: float
    linear_scale_factor: float
    linear_rebalance_scale_factor: float

    @property
    def scale_factor_ratio(self) -> float:
        """Open-loop scale factor over the linear model's ``Re S`` [1]: what an open-loop sensor
        calibrated on the linear model reads per unit rate."""
        return self.scale_factor / self.linear_scale_factor

    @property
    def rebalance_scale_factor_ratio(self) -> float:
        """``g a w_D(a)`` over ``g a w_D(0)``, ``f_D(a) / f_D(0)`` [1]: what a force-rebalance
        sensor calibrated on the linear model reads per unit rate."""
        return self.rebalance_scale_factor / self.linear_rebalance_scale_factor

    @property
    def calibration(self) -> tuple[float, float]:
        """``(scale_factor, rebalance_scale_factor)``: the electronics' calibration at the
        operating point [s, N m s/rad].

        Raises
        ------
        ValueError
            If the tilt is in the parametric resonance (:attr:`tilt_stable` false).
        """
        if not self.tilt_stable:
            raise ValueError(f"at the drive amplitude {self.amplitude_rad:g} rad the tilt is in "
                             "the parametric resonance of its 2 f_D stiffness modulation: it "
                             "has no steady scale factor")
        return self.scale_factor, self.rebalance_scale_factor

    def stiffening(self) -> np.ndarray:
        """Relative increase of the diagonal stiffness per coordinate at the operating point:
        ``((w_D(a) / w_D(0))^2 - 1, t_mean, t_mean, b_mean)`` [1]."""
        return np.array([self.drive_frequency_ratio ** 2 - 1.0, self.tilt_stiffening,
                         self.tilt_stiffening, self.bounce_stiffening])

    def modulation(self) -> np.ndarray:
        """Relative ``2 f_D`` stiffness amplitude per coordinate ``K_2 / K(0)``:
        ``(0, t_2, t_2, b_2)`` [1] (``K = K(0) (1 + t_mean) - K_2 cos(2 phi)`` for
        ``theta_1 = a sin(phi) + ...``)."""
        t2 = self.tilt_modulation * (1.0 + self.tilt_stiffening)
        b2 = self.bounce_modulation * (1.0 + self.bounce_stiffening)
        return np.array([0.0, t2, t2, b2])


def harmonic_balance_scale_factor(mass: float, damping: float, stiffness: float,
                                  modulation: float, carrier: float, coriolis_gain: float
                                  ) -> float:
    """In-phase tilt per unit rate ``X_c / W`` of the 2 x 2 harmonic balance (module docstring).

    Parameters
    ----------
    mass, damping, stiffness : float
        ``M``, ``C`` and the cycle-mean ``K_mean`` of the tilt [kg m^2, N m s/rad, N m/rad].
    modulation : float
        ``K_2`` of ``K = K_mean - K_2 cos(2 phi)`` for ``theta_1 = a sin(phi)`` [N m/rad].
    carrier : float
        Drive circular frequency w [rad/s].
    coriolis_gain : float
        ``g a w``: the Coriolis torque amplitude per unit rate [N m s/rad].

    Returns
    -------
    float
        The open-loop scale factor [rad per rad/s = s]; ``Re[g a w / (K - M w^2 + j w C)]``
        without modulation; NaN inside the parametric resonance (the determinant <= 0).
    """
    w = float(carrier)
    dc = stiffness - 0.5 * modulation - mass * w * w
    ds = stiffness + 0.5 * modulation - mass * w * w
    cw = damping * w
    det = dc * ds + cw * cw
    return float(coriolis_gain * ds / det) if det > 0.0 else math.nan


def _drive_frequency_ratio(terms: GeometricNonlinearity, peak: float) -> float:
    """``f_D(A) / f_D(0)``: the exact period of the terms' drive torque polynomial."""
    curve = DriveCurve("rod", terms.theta_max, terms.torque_coefficients, np.zeros(1), 0.0)
    return float(curve.frequency_ratio(peak))


def _energy_integrand(terms: GeometricNonlinearity, peak: float, psi: np.ndarray
                      ) -> np.ndarray:
    """``s(psi)`` of the orbit ``theta = A sin(psi)``: ``dt = dpsi / (w_D(0) sqrt(s))``."""
    k = terms.torque_coefficients / terms.torque_coefficients[0]
    s2 = np.sin(psi) ** 2
    acc = np.zeros_like(s2)
    partial = np.zeros_like(s2)
    for j, kj in enumerate(k):
        partial = partial + s2 ** j  # sum_(i<=j) sin^(2i)
        acc = acc + (kj * 2.0 / (2 * j + 2)) * peak ** (2 * j) * partial
    if np.any(acc <= 0.0):
        raise ValueError("the fitted restoring torque is not monotone up to the amplitude")
    return acc


def _orbit(terms: GeometricNonlinearity, peak: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quarter orbit of peak ``A`` at Gauss nodes in ``psi``: ``(theta_1, phi, weights)``,
    the weights those of the time average ``(1/T) int f dt = sum_k weights_k f_k`` over a
    quarter period (a function with the orbit's quarter-wave symmetry) [rad, rad, 1]."""
    psi = 0.25 * np.pi * (_GL_X + 1.0)
    dt = 0.25 * np.pi * _GL_W / np.sqrt(_energy_integrand(terms, peak, psi))
    # t(psi_k) = int_0^psi_k: Gauss-Legendre on [0, psi_k]
    u = 0.5 * psi[:, None] * (_GL_X[None, :] + 1.0)
    t = np.sum(0.5 * psi[:, None] * _GL_W[None, :]
               / np.sqrt(_energy_integrand(terms, peak, u)), axis=1)
    quarter = float(np.sum(dt))
    return peak * np.sin(psi), 0.5 * np.pi * t / quarter, dt / quarter


def _peak(terms: GeometricNonlinearity, amplitude: float) -> float:
    """The peak A of the drive orbit whose fundamental is ``amplitude`` [rad]."""
    peak = amplitude
    for _ in range(_PEAK_ITERATIONS):
        theta, phi, w = _orbit(terms, peak)
        fundamental = 2.0 * float(np.sum(w * theta * np.sin(phi)))
        new = peak * amplitude / fundamental
        if abs(new - peak) <= _PEAK_TOLERANCE * peak:
            return new
        peak = new
    raise ValueError(f"no drive orbit of fundamental amplitude {amplitude:g} rad found")


def _cycle(weights: np.ndarray, phi: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """Mean and ``-cos(2 phi)`` amplitude over the orbit of even values of theta_1 [1]."""
    return (float(np.sum(weights * values)),
            -2.0 * float(np.sum(weights * values * np.cos(2.0 * phi))))


def operating_point(model: ModalModel, terms: GeometricNonlinearity, amplitude: float, *,
                    peak: bool = False) -> OperatingPoint:
    """The operating point of ``model`` with the stretching ``terms`` at the drive amplitude
    ``amplitude`` (module docstring).

    Parameters
    ----------
    model : ModalModel
        The device (its diagonal: the nominal, symmetric device for a calibration).
    terms : GeometricNonlinearity
        Its geometric-nonlinearity terms
        (:func:`~reduced_order.models.geometric_nonlinearity.geometric_nonlinearity`).
    amplitude : float
        Drive amplitude a (the fundamental of theta_1, what the AGC holds), or with ``peak`` the
        orbit's peak A (the backbone's amplitude); the peak within ``(0, terms.theta_max]``
        [rad].
    peak : bool
        ``amplitude`` is the orbit's peak (default: its fundamental).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    ValueError
        For an amplitude that is not a positive number, or whose orbit leaves the terms'
        fitted range.
    """
    a = float(amplitude)
    if not (math.isfinite(a) and 0.0 < a <= terms.theta_max):
        raise ValueError(f"the drive amplitude must lie in (0, {terms.theta_max:g}] rad, the "
                         f"range of the geometric-nonlinearity fits (got {amplitude!r})")
    if peak:
        top = a
        theta, phi, weights = _orbit(terms, top)
        a = 2.0 * float(np.sum(weights * theta * np.sin(phi)))
    else:
        top = _peak(terms, a)
        if not top <= terms.theta_max * (1.0 + 1e-12):
            raise ValueError(f"at the drive amplitude {a:g} rad the drive orbit's peak "
                             f"{top:.6g} rad leaves the range of the geometric-nonlinearity "
                             f"fits (0, {terms.theta_max:g}] rad")
        theta, phi, weights = _orbit(terms, top)
    ratio = _drive_frequency_ratio(terms, top)
    t, b = terms.stiffening(theta)
    t_mean, t_2 = _cycle(weights, phi, t)
    b_mean, b_2 = _cycle(weights, phi, b)
    w0 = TWO_PI * float(model.natural_frequencies_hz[0])
    w = w0 * ratio
    M, C, K = (float(v[_TILT]) for v in (model.mass, model.damping, model.stiffness))
    k, k0 = model.coriolis_gain(a, w), model.coriolis_gain(a, w0)
    sf = harmonic_balance_scale_factor(M, C, K * (1.0 + t_mean), K * t_2, w, k)
    sf0 = harmonic_balance_scale_factor(M, C, K, 0.0, w0, k0)
    return OperatingPoint(a, top, ratio, float(model.natural_frequencies_hz[0]) * ratio, t_mean,
                          t_2 / (1.0 + t_mean), b_mean, b_2 / (1.0 + b_mean), math.isfinite(sf),
                          sf, k, sf0, k0)


def operating_calibration(model: ModalModel, terms: GeometricNonlinearity, amplitude: float
                          ) -> tuple[float, float]:
    """The electronics' calibration at the operating point: ``(scale_factor,
    rebalance_scale_factor)``, the counterpart with the stretching of
    :func:`reduced_order.models.sensor.nominal_calibration`.

    Parameters
    ----------
    model : ModalModel
        The nominal (symmetric) device.
    terms : GeometricNonlinearity
        Its geometric-nonlinearity terms.
    amplitude : float
        Drive amplitude a [rad].

    Returns
    -------
    tuple of float
        ``scale_factor`` [s], ``rebalance_scale_factor`` [N m s/rad].

    Raises
    ------
    ValueError
        For an amplitude outside the fits, or one at which the tilt is in the parametric
        resonance (no steady scale factor).
    """
    return operating_point(model, terms, amplitude).calibration


def operating_model(model: ModalModel, point: OperatingPoint) -> ModalModel:
    """The mechanics at the operating point: ``model`` with the cycle-mean stiffness
    ``K + diag(K_ii s_i)``, ``s`` = :meth:`OperatingPoint.stiffening` (the drive at the
    stiffness of its exact period, so the drive loop locks at ``f_D(a)``; tilt and bounce with
    their mean stiffening).

    Parameters
    ----------
    model : ModalModel
        The device.
    point : OperatingPoint
        Its operating point (:func:`operating_point`).
    """
    K = model.stiffness_matrix + np.diag(model.stiffness * point.stiffening())
    return dataclasses.replace(model, stiffness_matrix=K)


def modulation_stiffness(model: ModalModel, point: OperatingPoint) -> np.ndarray:
    """``K_2`` per coordinate, ``diag(K_ii) K_2 / K(0)`` (:meth:`OperatingPoint.modulation`)
    [N m/rad, ..., N/m]: the stiffness is ``K_mean - diag(K_2) cos(2 phi)`` for
    ``theta_1 = a sin(phi)``.

    Parameters
    ----------
    model : ModalModel
        The device.
    point : OperatingPoint
        Its operating point.
    """
    return model.stiffness * point.modulation()


def modulation_feedback(model: ModalModel, point: OperatingPoint) -> np.ndarray:
    """The ``2 f_D`` stiffness modulation at baseband: the envelope forces it makes from the
    demodulated coordinates, an envelope coupled with its conjugate.

    A coordinate ``q = q_I cos(phi) + q_Q sin(phi)`` under the force ``K_2 cos(2 phi) q`` (the
    stiffness ``K_mean - K_2 cos(2 phi)`` for ``theta_1 = a sin(phi)``) gets the fundamental
    ``K_2/2 (q_I cos(phi) - q_Q sin(phi))``: ``f_I = K_2/2 q_I`` and ``f_Q = -K_2/2 q_Q``, a
    real-linear (not complex-linear) map of the envelope, so the in-phase channel sees the
    stiffness ``K_mean - K_2/2`` and the quadrature one ``K_mean + K_2/2``.

    Parameters
    ----------
    model : ModalModel
        The device.
    point : OperatingPoint
        Its operating point.

    Returns
    -------
    ndarray, shape (8, 8)
        Generalised force envelopes per demodulated coordinate, rows and columns
        :data:`ENVELOPE_CHANNELS` (``(0, "I"), (0, "Q"), (1, "I"), ...``) [N m/rad, ..., N/m];
        diagonal.
    """
    half = 0.5 * modulation_stiffness(model, point)
    return np.diag(np.repeat(half, 2) * np.tile([1.0, -1.0], 4))
