"""Exact natural frequencies of a free annular Kirchhoff plate (Bessel-function solution).

In harmonic ``n`` the plate equation ``D lap^2 w + mu w_tt = 0`` with ``w = W(r) cos(n theta)
sin(omega t)`` has the general solution

    W = A J_n(k r) + B Y_n(k r) + C I_n(k r) + E K_n(k r),   k^4 = mu omega^2 / D.

A free edge carries neither radial moment nor Kirchhoff effective shear,

    W'' + nu (W'/r - n^2 W / r^2) = 0,
    W''' + W''/r - (1 + (2 - nu) n^2) W'/r^2 + (3 - nu) n^2 W / r^3 = 0,

at ``r = R`` and at ``r = Ro``: four homogeneous equations whose 4x4 determinant vanishes at the
natural frequencies. In the nondimensional wavenumber ``lam = k Ro`` the determinant depends only
on ``n``, the radius ratio ``R / Ro`` and ``nu``, and ``omega = lam^2 sqrt(D / mu) / Ro^2``.

The roots are bracketed by a sign change of the determinant on a grid in ``lam`` and refined
with ``scipy.optimize.brentq``. Each column is divided by its largest entry (a positive factor,
so the sign and the roots are kept) because ``I_n`` and ``K_n`` differ by orders of magnitude
across the annulus. Near ``lam = 0`` the four solutions become linearly dependent (this is also
where the rigid-body modes of ``n = 0`` and ``n = 1`` lie), so the grid starts above it.

numpy and scipy only; independent of the Ritz model of :mod:`.annular_plate`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.special import iv, ivp, jv, jvp, kv, kvp, yv, yvp

__all__ = ["free_edge_determinant", "free_plate_wavenumbers", "exact_free_plate_frequencies"]

_FUNCTIONS = ((jv, jvp), (yv, yvp), (iv, ivp), (kv, kvp))


def _check(n: int, inner_ratio: float, nu: float) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"harmonic n must be an integer >= 0, got {n!r}")
    if not (math.isfinite(inner_ratio) and 0.0 < inner_ratio < 1.0):
        raise ValueError(f"inner_ratio must lie in (0, 1), got {inner_ratio!r}")
    if not (math.isfinite(nu) and -1.0 < nu <= 0.5):
        raise ValueError(f"poissons_ratio must lie in (-1, 0.5], got {nu!r}")
    return int(n)


def free_edge_determinant(lam: float, n: int, inner_ratio: float, nu: float) -> float:
    """Determinant of the free-edge conditions at both edges, columns normalised.

    Parameters
    ----------
    lam : float
        Nondimensional wavenumber ``k Ro`` [1], > 0.
    n : int
        Circumferential harmonic, ``n >= 0``.
    inner_ratio : float
        Radius ratio ``R / Ro`` in (0, 1).
    nu : float
        Poisson's ratio.

    Returns
    -------
    float
        The determinant of the 4x4 matrix (rows: moment and effective shear at ``R``, then at
        ``Ro``; columns: ``J_n, Y_n, I_n, K_n``, each scaled to unit largest entry); it changes
        sign at the natural frequencies.
    """
    n = _check(n, inner_ratio, nu)
    A = np.empty((4, 4))
    for row, rho in ((0, inner_ratio), (2, 1.0)):
        z = lam * rho
        for col, (f, fp) in enumerate(_FUNCTIONS):
            W = f(n, z)
            W1, W2, W3 = (lam**m * fp(n, z, m) for m in (1, 2, 3))
            A[row, col] = W2 + nu * (W1 / rho - n * n * W / rho**2)
            A[row + 1, col] = (W3 + W2 / rho - (1.0 + (2.0 - nu) * n * n) * W1 / rho**2
                               + (3.0 - nu) * n * n * W / rho**3)
    A /= np.max(np.abs(A), axis=0)
    return float(np.linalg.det(A))


def free_plate_wavenumbers(n: int, inner_ratio: float, nu: float, count: int = 1,
                           lam_min: float = 0.1, step: float = 0.01,
                           lam_max: float = 200.0) -> np.ndarray:
    """The lowest elastic roots ``lam = k Ro`` of :func:`free_edge_determinant`.

    Parameters
    ----------
    n : int
        Circumferential harmonic, ``n >= 0``.
    inner_ratio : float
        Radius ratio ``R / Ro`` in (0, 1).
    nu : float
        Poisson's ratio.
    count : int, optional
        Number of roots.
    lam_min : float, optional
        Start of the bracketing grid [1]; below it the determinant is dominated by rounding
        (the rigid-body roots at ``lam = 0``). ``lam^2 = omega Ro^2 sqrt(mu / D)``.
    step : float, optional
        Grid step [1]; roots closer together than it may be missed.
    lam_max : float, optional
        End of the grid [1].

    Returns
    -------
    ndarray
        ``(count,)`` ascending roots [1].

    Raises
    ------
    ValueError
        If fewer than ``count`` roots lie on the grid.
    """
    n = _check(n, inner_ratio, nu)
    roots: list[float] = []
    a = lam_min
    fa = free_edge_determinant(a, n, inner_ratio, nu)
    while len(roots) < count and a < lam_max:
        b = a + step
        fb = free_edge_determinant(b, n, inner_ratio, nu)
        if fa == 0.0:
            roots.append(a)
        elif fa * fb < 0.0:
            roots.append(brentq(free_edge_determinant, a, b, args=(n, inner_ratio, nu),
                                xtol=1e-15, rtol=4.0 * np.finfo(float).eps, maxiter=200))
        a, fa = b, fb
    if len(roots) < count:
        raise ValueError(f"found {len(roots)} of {count} roots with lam in [{lam_min}, {lam_max}]")
    return np.array(roots)


def exact_free_plate_frequencies(n: int, inner_radius: float, outer_radius: float,
                                 bending_stiffness: float, poissons_ratio: float,
                                 areal_mass: float, count: int = 1) -> np.ndarray:
    """Lowest elastic natural frequencies of the free annular plate in harmonic ``n``.

    Parameters
    ----------
    n : int
        Circumferential harmonic, ``n >= 0``.
    inner_radius, outer_radius : float
        Edge radii R < Ro [m].
    bending_stiffness : float
        D [N m].
    poissons_ratio : float
        nu.
    areal_mass : float
        mu [kg/m^2].
    count : int, optional
        Number of frequencies.

    Returns
    -------
    ndarray
        ``(count,)`` circular frequencies [rad/s], ascending (rigid-body modes excluded).
    """
    if not (0.0 < inner_radius < outer_radius and bending_stiffness > 0.0 and areal_mass > 0.0):
        raise ValueError("need 0 < inner_radius < outer_radius and positive bending_stiffness "
                         "and areal_mass")
    lam = free_plate_wavenumbers(n, inner_radius / outer_radius, poissons_ratio, count)
    return lam**2 * math.sqrt(bending_stiffness / areal_mass) / outer_radius**2
