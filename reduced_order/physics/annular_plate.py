"""Transverse vibration of a Kirchhoff annular plate: a Ritz model per circumferential harmonic.

The plate occupies ``R <= r <= Ro`` and carries the areal mass ``mu`` [kg/m^2] and the bending
stiffness ``D`` [N m]. Its deflection in harmonic ``n`` is ``w(r, theta) = W(r) cos(n theta)``;
the harmonics of an axisymmetric plate decouple. The strain and kinetic energies

    U = D/2 int int [(lap w)^2 - 2 (1 - nu) (w_rr (w_r/r + w_tt/r^2) - (d/dr (w_t/r))^2)] r dr dt,
    T = mu/2 int int w_t^2 r dr dt,

with ``W(r) = sum_k q_k p_k(x)``, ``x = (2 r - R - Ro) / (Ro - R)`` and ``p_k`` the Legendre
polynomials normalised on ``[-1, 1]`` (``int p_j p_k dx = delta_jk``), become
``U = q^T K q / 2`` and ``T = qdot^T M q qdot / 2`` (the integral over ``theta`` included:
``2 pi`` for ``n = 0``, ``pi`` for ``n >= 1``). Per harmonic the curvatures are

    w_rr                 -> W'',
    w_r/r + w_tt/r^2     -> (r W' - n^2 W) / r^2,
    d/dr (w_t/r)         -> -n (r W' - W) / r^2   (times sin(n theta)),

so that ``K = D c_n int [a_i a_j + b_i b_j + nu (a_i b_j + a_j b_i) + 2 (1 - nu) c_i c_j] r dr``
with ``a = W''``, ``b = (r W' - n^2 W)/r^2``, ``c = n (r W' - W)/r^2``, and
``M = mu c_n int W_i W_j r dr``. No boundary condition is imposed on the basis: both edges are
free (natural conditions), and a model joined to something at ``r = R`` adds that joint's
energy. The integrals are Gauss-Legendre in ``r``; their integrands are polynomials divided by
powers of ``r``, analytic on the annulus, so the quadrature converges geometrically and the
default order reaches rounding. Since the free plate's modes are analytic in ``r``, the Ritz
frequencies converge spectrally with the basis size.

The free plate has rigid-body modes of zero frequency: translation (``n = 0``, ``W = 1``) and
rotation about a diameter (``n = 1``, ``W = r``); both lie in the polynomial space.

numpy and scipy only; pure functions of an :class:`AnnularPlate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre
from scipy.linalg import eigh

from .design import Design

__all__ = ["AnnularPlate", "rigid_mode_count", "radial_basis", "plate_matrices", "plate_deflection",
           "plate_field", "free_plate_modes", "free_plate_frequencies"]


@dataclass(frozen=True)
class AnnularPlate:
    """A uniform Kirchhoff annular plate.

    Attributes
    ----------
    inner_radius : float
        Inner edge radius R [m].
    outer_radius : float
        Outer edge radius Ro > R [m].
    bending_stiffness : float
        Plate bending stiffness D [N m].
    poissons_ratio : float
        Poisson's ratio nu, in (-1, 0.5].
    areal_mass : float
        Mass per unit area mu [kg/m^2].
    """

    inner_radius: float
    outer_radius: float
    bending_stiffness: float
    poissons_ratio: float
    areal_mass: float

    def __post_init__(self) -> None:
        for name in ("inner_radius", "outer_radius", "bending_stiffness", "areal_mass"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite positive number, got {value!r}")
        if not self.outer_radius > self.inner_radius:
            raise ValueError(f"outer_radius {self.outer_radius!r} must exceed inner_radius "
                             f"{self.inner_radius!r}")
        nu = self.poissons_ratio
        if not (isinstance(nu, (int, float)) and math.isfinite(nu) and -1.0 < nu <= 0.5):
            raise ValueError(f"poissons_ratio must be a finite number in (-1, 0.5], got {nu!r}")

    @classmethod
    def from_design(cls, design: Design, bending_factor: float | None = None) -> AnnularPlate:
        """The rotor of a design as a perforated plate from the attachment to the rim.

        ``mu = phi rho h`` and ``D = beta E h^3 / (12 (1 - nu^2))``, with ``phi`` the rotor's
        fill factor and ``beta`` the bending factor (``phi`` unless given).

        Parameters
        ----------
        design : Design
            The device; ``rotor_outer_radius`` and ``rotor_fill_factor`` must be set.
        bending_factor : float, optional
            Ratio ``beta`` of the perforated plate's bending stiffness to the solid plate's;
            defaults to the fill factor.

        Returns
        -------
        AnnularPlate
            The plate ``attach_radius <= r <= rotor_outer_radius``.
        """
        if design.rotor_outer_radius is None or design.rotor_fill_factor is None:
            raise ValueError("the design carries no rotor annulus (rotor_outer_radius and "
                             "rotor_fill_factor)")
        phi = design.rotor_fill_factor
        beta = phi if bending_factor is None else bending_factor
        if not (isinstance(beta, (int, float)) and math.isfinite(beta) and 0.0 < beta <= 1.0):
            raise ValueError(f"bending_factor must be a finite number in (0, 1], got {beta!r}")
        E, nu, h = design.youngs_modulus, design.poissons_ratio, design.thickness
        return cls(design.attach_radius, design.rotor_outer_radius,
                   beta * E * h**3 / (12.0 * (1.0 - nu**2)), nu, phi * design.density * h)


def rigid_mode_count(n: int) -> int:
    """Number of rigid-body modes of the free plate in harmonic ``n``.

    Parameters
    ----------
    n : int
        Circumferential harmonic (number of nodal diameters), ``n >= 0``.

    Returns
    -------
    int
        1 for ``n = 0`` (translation) and ``n = 1`` (rotation about a diameter), else 0.
    """
    return 1 if _harmonic(n) <= 1 else 0


def _harmonic(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"harmonic n must be an integer >= 0, got {n!r}")
    return int(n)


def _size(N: int) -> int:
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 2:
        raise ValueError(f"basis size N must be an integer >= 2, got {N!r}")
    return int(N)


def radial_basis(plate: AnnularPlate, N: int, r: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The radial basis functions and their first two radial derivatives at radii ``r``.

    ``p_k(x) = sqrt(k + 1/2) P_k(x)``, ``x = (2 r - R - Ro) / (Ro - R)``, ``k = 0 ... N - 1``.

    Parameters
    ----------
    plate : AnnularPlate
        The plate (its radii map ``r`` onto ``x``).
    N : int
        Basis size, ``N >= 2``.
    r : array_like
        Radii [m]; any shape (values outside ``[R, Ro]`` are the polynomials' continuation).

    Returns
    -------
    p, dp, d2p : ndarray
        Shape ``(N,) + r.shape``: ``p_k(r)`` [1], ``dp_k/dr`` [1/m], ``d2p_k/dr2`` [1/m^2].
    """
    N = _size(N)
    r = np.asarray(r, dtype=float)
    R, Ro = plate.inner_radius, plate.outer_radius
    x = (2.0 * r - R - Ro) / (Ro - R)
    scale = 2.0 / (Ro - R)
    coef = np.diag(np.sqrt(np.arange(N) + 0.5))
    p = legendre.legval(x, coef)
    dp = legendre.legval(x, legendre.legder(coef, 1, scl=scale))
    d2p = legendre.legval(x, legendre.legder(coef, 2, scl=scale))
    return p, dp, d2p


def _quadrature(plate: AnnularPlate, N: int, n_quad: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre radii ``r_g`` [m] on ``[R, Ro]`` and their weights ``w_g`` [m] (``dr``)."""
    R, Ro = plate.inner_radius, plate.outer_radius
    if n_quad is None:
        # integrands: degree <= 2N polynomials over r^k, analytic inside the Bernstein ellipse
        # through r = 0 (x = -a): the rational part's error falls as rho^(-2 m)
        a = (Ro + R) / (Ro - R)
        rho = a + math.sqrt(a * a - 1.0)
        n_quad = N + 4 + math.ceil(20.0 / math.log(rho))
    elif isinstance(n_quad, bool) or not isinstance(n_quad, (int, np.integer)) or n_quad < N:
        raise ValueError(f"n_quad must be an integer >= N = {N}, got {n_quad!r}")
    x, wx = legendre.leggauss(int(n_quad))
    return 0.5 * (Ro + R) + 0.5 * (Ro - R) * x, 0.5 * (Ro - R) * wx


def plate_matrices(plate: AnnularPlate, n: int, N: int, n_quad: int | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices of harmonic ``n`` in a basis of ``N`` radial functions.

    Parameters
    ----------
    plate : AnnularPlate
        The plate.
    n : int
        Circumferential harmonic, ``n >= 0``: ``w = W(r) cos(n theta)``.
    N : int
        Basis size, ``N >= 2`` (polynomials of degree ``N - 1`` in ``r``).
    n_quad : int, optional
        Gauss-Legendre points in ``r`` (``>= N``); the default reaches rounding.

    Returns
    -------
    M : ndarray
        ``(N, N)`` mass matrix [kg]: ``T = qdot^T M qdot / 2``, ``q`` [m] the coefficients of
        :func:`radial_basis`.
    K : ndarray
        ``(N, N)`` stiffness matrix [N/m]: ``U = q^T K q / 2``; free edges.
    """
    n, N = _harmonic(n), _size(N)
    rg, wg = _quadrature(plate, N, n_quad)
    W, W1, W2 = radial_basis(plate, N, rg)
    cn = 2.0 * math.pi if n == 0 else math.pi
    nu = plate.poissons_ratio
    a = W2
    b = (rg * W1 - n * n * W) / rg**2
    c = n * (rg * W1 - W) / rg**2
    wr = wg * rg
    Ka = (a * wr) @ a.T
    Kb = (b * wr) @ b.T
    Kab = (a * wr) @ b.T
    Kc = (c * wr) @ c.T
    K = plate.bending_stiffness * cn * (Ka + Kb + nu * (Kab + Kab.T) + 2.0 * (1.0 - nu) * Kc)
    M = plate.areal_mass * cn * ((W * wr) @ W.T)
    return 0.5 * (M + M.T), 0.5 * (K + K.T)


def plate_deflection(plate: AnnularPlate, q: np.ndarray, r: np.ndarray | float | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Radial shape ``W(r)`` and slope ``dW/dr`` of generalised coordinates ``q``.

    Parameters
    ----------
    plate : AnnularPlate
        The plate.
    q : array_like
        Coefficients of :func:`radial_basis` [m], shape ``(N,)`` or ``(N, k)`` (k shapes).
    r : array_like or float, optional
        Radii [m]; the inner edge ``R`` (the joint) by default.

    Returns
    -------
    W, dW : ndarray
        ``W(r)`` [m] and ``dW/dr(r)`` [1], shape ``r.shape`` (``+ (k,)`` for a matrix ``q``).
    """
    q = np.asarray(q, dtype=float)
    r = np.asarray(plate.inner_radius if r is None else r, dtype=float)
    p, dp, _ = radial_basis(plate, q.shape[0], r)
    return np.tensordot(p, q, axes=(0, 0)), np.tensordot(dp, q, axes=(0, 0))


def plate_field(plate: AnnularPlate, n: int, q: np.ndarray, r: np.ndarray, theta: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deflection and slopes of harmonic ``n`` at points ``(r, theta)``.

    Parameters
    ----------
    plate : AnnularPlate
        The plate.
    n : int
        Circumferential harmonic, ``n >= 0``.
    q : array_like
        Coefficients ``(N,)`` of :func:`radial_basis` [m].
    r, theta : array_like
        Radii [m] and angles [rad], broadcast together.

    Returns
    -------
    w, w_r, w_t : ndarray
        ``w = W cos(n theta)`` [m], ``dw/dr`` [1] and the circumferential slope
        ``(1/r) dw/dtheta = -n W sin(n theta) / r`` [1].
    """
    n = _harmonic(n)
    r, theta = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(theta, dtype=float))
    W, dW = plate_deflection(plate, np.asarray(q, dtype=float).ravel(), r)
    cos, sin = np.cos(n * theta), np.sin(n * theta)
    return W * cos, dW * cos, -n * W * sin / r


def free_plate_modes(plate: AnnularPlate, n: int, N: int, n_quad: int | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Ritz eigenpairs of the free plate (both edges free) in harmonic ``n``.

    Parameters
    ----------
    plate : AnnularPlate
        The plate.
    n : int
        Circumferential harmonic, ``n >= 0``.
    N : int
        Basis size, ``N >= 2``.
    n_quad : int, optional
        Gauss-Legendre points, as for :func:`plate_matrices`.

    Returns
    -------
    omega2 : ndarray
        ``(N,)`` squared circular frequencies [rad^2/s^2], ascending; the first
        :func:`rigid_mode_count` of them are the rigid-body modes, zero up to rounding (which
        may leave them slightly negative).
    Q : ndarray
        ``(N, N)`` mode shapes as columns of coefficients, ``Q^T M Q = I`` [1/kg^(1/2)].
    """
    M, K = plate_matrices(plate, n, N, n_quad)
    return eigh(K, M)


def free_plate_frequencies(plate: AnnularPlate, n: int, N: int, count: int | None = None,
                           n_quad: int | None = None) -> np.ndarray:
    """Elastic natural frequencies of the free plate in harmonic ``n`` (rigid modes left out).

    Parameters
    ----------
    plate : AnnularPlate
        The plate.
    n : int
        Circumferential harmonic, ``n >= 0``.
    N : int
        Basis size; the lowest frequencies are accurate once ``N`` well exceeds ``count``.
    count : int, optional
        Number of elastic frequencies (all ``N - rigid_mode_count(n)`` by default).
    n_quad : int, optional
        Gauss-Legendre points, as for :func:`plate_matrices`.

    Returns
    -------
    ndarray
        Circular frequencies [rad/s], ascending.
    """
    omega2, _ = free_plate_modes(plate, n, N, n_quad)
    elastic = omega2[rigid_mode_count(n):]
    if count is not None:
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) \
                or not 1 <= count <= elastic.size:
            raise ValueError(f"count must be an integer in [1, {elastic.size}], got {count!r}")
        elastic = elastic[:count]
    return np.sqrt(elastic)
