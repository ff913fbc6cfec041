"""The tethers' geometric (stretching) nonlinearity as terms of the reduced-order model.

The drive motion stretches the tethers (both ends are held axially): the drive restoring torque
hardens and the tension ``N(theta_1)`` stiffens tilt and bounce
(:mod:`reduced_order.physics.nonlinear_tether`). With the option ``geometric_nonlinearity`` the
modal equations of :class:`~reduced_order.models.modal_model.ModalModel` gain the potential

    V_nl = K_D sum_(j>=1) d_j theta_1^(2j+2) / (2j + 2)
           + 1/2 t(theta_1) (K_T2 theta_2^2 + K_T3 theta_3^2) + 1/2 b(theta_1) K_B x_1^2,

    t(theta_1) = sum_(j>=1) t_j theta_1^(2j),    b(theta_1) = sum_(j>=1) b_j theta_1^(2j),

whose gradient, the generalised force ``f_nl(q)`` (:meth:`GeometricNonlinearity.forces`), adds
to ``K q``: ``M q'' + (C + G(W)) q' + K q + f_nl(q) = B u``. ``K_D, K_T2, K_T3, K_B`` are the
diagonal of the model's (dynamic, modal) stiffness matrix, and the coefficients are relative:

* ``d_j = K_(2j+1) / K1`` of the rod's static drive curve ``tau = sum K_(2j+1) theta^(2j+1)``,
  the very polynomial of :func:`reduced_order.analysis.backbone.backbone`
  (:func:`~reduced_order.models.drive_curve.covering_rod_curve`). The free drive mode is then
  ``M_D theta'' + (K_D / K1) tau(theta) = 0``, whose exact period is backbone.py's ``f_D(a)``
  (the ratio ``f_D(a) / f_D(0)`` depends on ``K_(2j+1) / K1`` only);
* ``t(theta_1) = K_tilt(N(theta_1)) / K_tilt(0) - 1`` and ``b(theta_1)`` likewise, from
  :func:`~reduced_order.physics.nonlinear_tether.tilt_stiffness` and ``bounce_stiffness`` at the
  rod's tension ``N(theta_1)`` (:meth:`DriveCurve.tension`, as the backbone's tilt and bounce
  frequencies), fitted as ``t / theta_1^2`` by a polynomial in ``theta_1^2`` at the drive
  curve's Chebyshev nodes (largest relative residual :data:`MAX_STIFFENING_RESIDUAL`).

The instantaneous tilt and bounce stiffness is ``K (1 + t(theta_1))``: the mean and the
``2 f_D`` modulation of the backbone follow from it. The potential makes the drive equation
carry the back-reaction ``1/2 t'(theta_1) (K_T2 theta_2^2 + K_T3 theta_3^2) + ...``
(second order in the small tilt and bounce motion; it keeps the system conservative). Left out:
the tilt's and bounce's own stretching (fourth order in their small amplitudes), and, for an
imperfect device, the deviations' effect on the nonlinear terms (the nominal design's terms act
on the coupled model's coordinates). The polynomials are fitted on ``(0, theta_max]``
(:attr:`GeometricNonlinearity.theta_max`, 0.01 rad for the ``paper`` device); beyond it they
extrapolate.

numpy and scipy only: vendored into the MemsGyro FMU, which computes the terms at
initialisation from its design parameters (about 15 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import RIGID_ROTOR_STRETCHING
from ..physics.design import Design
from ..physics.nonlinear_tether import bounce_stiffness, tilt_stiffness
from ..results import Result
from .drive_curve import REPORTED_AMPLITUDES, DriveCurve, chebyshev_angles, covering_rod_curve

__all__ = ["GeometricNonlinearity", "MAX_STIFFENING_RESIDUAL", "geometric_nonlinearity"]

#: largest relative residual of the tilt and bounce stiffening fits ``t / theta^2`` [1]
MAX_STIFFENING_RESIDUAL = 1e-6
_STIFFENING_DEGREE = 6  # in theta^2: t_1 ... t_7


@dataclass(frozen=True, eq=False)
class GeometricNonlinearity(Result):
    """Coefficients of the geometric nonlinearity of one design (module docstring).

    Attributes
    ----------
    theta_max : float
        Range of the fits ``(0, theta_max]`` in theta_1 [rad].
    torque_coefficients : ndarray
        ``K1, K3, K5, ...`` of the rod's static drive torque ``tau = sum K_(2j+1)
        theta^(2j+1)`` (four tethers) [N m/rad^(2j+1)].
    tilt_coefficients : ndarray
        ``t_1, t_2, ...`` of ``K_tilt(theta_1) / K_tilt(0) - 1 = sum t_j theta_1^(2j)``
        [1/rad^(2j)].
    bounce_coefficients : ndarray
        ``b_1, b_2, ...`` of the bounce stiffness likewise [1/rad^(2j)].
    """

    theta_max: float
    torque_coefficients: np.ndarray
    tilt_coefficients: np.ndarray
    bounce_coefficients: np.ndarray

    def __post_init__(self) -> None:
        for f in ("torque_coefficients", "tilt_coefficients", "bounce_coefficients"):
            a = np.array(getattr(self, f), dtype=float)
            if a.ndim != 1 or a.size < 1 or not np.all(np.isfinite(a)):
                raise ValueError(f"{f} must be a non-empty vector of finite numbers")
            a.setflags(write=False)
            object.__setattr__(self, f, a)
        if not self.torque_coefficients[0] > 0.0:
            raise ValueError("the linear drive stiffness K1 must be positive")
        n = max(self.torque_coefficients.size - 1, self.tilt_coefficients.size,
                self.bounce_coefficients.size)
        # rows d(x), t(x), b(x), t'(theta)/theta, b'(theta)/theta on the powers x^0 ... x^n of
        # x = theta^2; t'(theta) = sum 2 j t_j theta^(2j - 1) = theta sum 2 j t_j x^(j - 1)
        c = np.zeros((5, n + 1))
        d = self.torque_coefficients[1:] / self.torque_coefficients[0]
        c[0, 1:d.size + 1] = d
        c[1, 1:self.tilt_coefficients.size + 1] = self.tilt_coefficients
        c[2, 1:self.bounce_coefficients.size + 1] = self.bounce_coefficients
        j = np.arange(1, n + 1)
        c[3, :n] = 2 * j * c[1, 1:]
        c[4, :n] = 2 * j * c[2, 1:]
        c.setflags(write=False)
        object.__setattr__(self, "_matrix", c)
        object.__setattr__(self, "_powers", np.arange(n + 1, dtype=float))

    def polynomial_matrix(self) -> np.ndarray:
        """The polynomials ``d(x), t(x), b(x), t'(theta)/theta, b'(theta)/theta`` of
        ``x = theta_1^2`` as rows of coefficients of ``x^0 ... x^n``, shape (5, n + 1).

        ``d(x) = sum_(j>=1) d_j x^j``, so the drive's nonlinear torque is
        ``K_D theta_1 d(theta_1^2)`` [1/rad^(2j)].
        """
        return self._matrix

    @property
    def drive_cubic_stiffness(self) -> float:
        """K3 of the rod's drive torque [N m/rad^3]."""
        return float(self.torque_coefficients[1]) if self.torque_coefficients.size > 1 else 0.0

    @property
    def drive_coefficients(self) -> np.ndarray:
        """``d_j = K_(2j+1) / K1``, j >= 1 [1/rad^(2j)]."""
        return self.torque_coefficients[1:] / self.torque_coefficients[0]

    def _polynomials(self, theta_1: np.ndarray) -> np.ndarray:
        """``d(x), t(x), b(x), t'(theta)/theta, b'(theta)/theta`` at ``x = theta_1^2``, shape
        (5,) + theta_1.shape."""
        x = np.asarray(theta_1 * theta_1, dtype=float)
        return np.tensordot(self._matrix, x[..., None] ** self._powers, axes=([1], [-1]))

    def stiffening(self, theta_1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``t(theta_1)`` and ``b(theta_1)``: relative tilt and bounce stiffening [1].

        Parameters
        ----------
        theta_1 : array_like
            Drive angles [rad].
        """
        p = self._polynomials(np.asarray(theta_1, dtype=float))
        return p[1], p[2]

    def forces(self, q: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
        """The generalised force ``f_nl(q) = grad V_nl`` (module docstring).

        Parameters
        ----------
        q : array_like, shape (4,) or (4, n)
            Coordinates ``theta_1, theta_2, theta_3`` [rad], ``x_1`` [m] (columns: several
            states at once).
        stiffness : array_like, shape (4,)
            ``K_D, K_T2, K_T3, K_B``: the model's modal stiffnesses [N m/rad, N/m].

        Returns
        -------
        ndarray, shape of ``q``
            Generalised forces [N m, N m, N m, N], to be added to ``K q``.
        """
        q = np.asarray(q, dtype=float)
        K = np.asarray(stiffness, dtype=float)
        th1, th2, th3, x1 = q[0], q[1], q[2], q[3]
        d, t, b, dt, db = self._polynomials(th1)
        kt2, kt3 = K[1] * th2, K[2] * th3
        kb = K[3] * x1
        f = np.empty_like(q)
        f[0] = th1 * (K[0] * d + 0.5 * (dt * (kt2 * th2 + kt3 * th3) + db * (kb * x1)))
        f[1] = t * kt2
        f[2] = t * kt3
        f[3] = b * kb
        return f

    def potential(self, q: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
        """``V_nl(q)`` [J] (module docstring); :meth:`forces` is its gradient.

        Parameters
        ----------
        q : array_like, shape (4,) or (4, n)
            Coordinates [rad, rad, rad, m].
        stiffness : array_like, shape (4,)
            ``K_D, K_T2, K_T3, K_B`` [N m/rad, N/m].
        """
        q = np.asarray(q, dtype=float)
        K = np.asarray(stiffness, dtype=float)
        th1 = q[0]
        x = th1 * th1
        j = np.arange(1, self.drive_coefficients.size + 1)
        drive = K[0] * sum(dj * x ** (jj + 1) / (2 * jj + 2)
                           for dj, jj in zip(self.drive_coefficients, j))
        t, b = self.stiffening(th1)
        return drive + 0.5 * t * (K[1] * q[1] ** 2 + K[2] * q[2] ** 2) + 0.5 * b * K[3] * q[3] ** 2


def _fit_stiffening(theta: np.ndarray, relative: np.ndarray, what: str) -> np.ndarray:
    """``relative / theta^2`` fitted by a polynomial in ``theta^2``: ``t_1, t_2, ...``."""
    theta_max = float(np.max(theta))
    x = (theta / theta_max) ** 2
    y = relative / theta**2
    deg = min(_STIFFENING_DEGREE, theta.size - 1)
    c = np.polynomial.polynomial.polyfit(x, y, deg)
    residual = float(np.max(np.abs(np.polynomial.polynomial.polyval(x, c) / y - 1.0)))
    if not residual < MAX_STIFFENING_RESIDUAL:
        raise ValueError(f"the {what} stiffening is not a polynomial in theta^2 to "
                         f"{MAX_STIFFENING_RESIDUAL:g} up to {theta_max:g} rad "
                         f"(residual {residual:.3g})")
    return c * theta_max ** (-2.0 * np.arange(deg + 1))


def geometric_nonlinearity(design: Design, curve: DriveCurve | None = None
                           ) -> GeometricNonlinearity:
    """The geometric-nonlinearity terms of ``design`` (module docstring).

    Parameters
    ----------
    design : Design
        The device (its nominal tethers).
    curve : DriveCurve, optional
        The rod's drive curve (default: the curve of
        :func:`reduced_order.analysis.backbone.backbone`, i.e.
        ``covering_rod_curve(design, REPORTED_AMPLITUDES[-1])``).

    Returns
    -------
    GeometricNonlinearity

    Raises
    ------
    ValueError
        If the rod cannot be solved over the range or a fit misses its tolerance, or for an
        elastic rotor (the tilt and bounce stiffening are those of the rigid rotor's modes).
    """
    if design.elastic_rotor:
        raise ValueError(RIGID_ROTOR_STRETCHING)
    if curve is None:
        curve = covering_rod_curve(design, REPORTED_AMPLITUDES[-1])
    theta = chebyshev_angles(curve.theta_max)
    tension = curve.tension(theta)
    kt0, kb0 = tilt_stiffness(design, 0.0), bounce_stiffness(design, 0.0)
    tilt = np.array([tilt_stiffness(design, float(n)) for n in tension]) / kt0 - 1.0
    bounce = np.array([bounce_stiffness(design, float(n)) for n in tension]) / kb0 - 1.0
    return GeometricNonlinearity(curve.theta_max, curve.torque_coefficients,
                                 _fit_stiffening(theta, tilt, "tilt"),
                                 _fit_stiffening(theta, bounce, "bounce"))
