"""Exact harmonic solutions of one tether: linearized Green-Naghdi rod.

In-plane and out-of-plane flexure of the linearized Green-Naghdi rod are Timoshenko beams,

    K G A (u'' + delta')             = lambda u_tt
    E I delta'' - K G A (delta + u') = lambda y delta_tt,

and twist is St Venant torsion ``D psi'' = lambda (y11 + y22) psi_tt``. This module follows the
corrected forms, not the printed eqs. (21), (27), (34): the first field equation has
``u''`` (the paper prints ``u'``), and the torsion equation is the single equation above (the
paper's split "D/2" equations (27)_3 hold only for a square section).

Separation of variables ``u = U(x) sin(omega t)`` gives solutions ``exp(k x)`` with ``s = k^2`` a
root of ``KGA EI s^2 + omega^2 (KGA rhoI + lambda EI) s + lambda omega^2 (rhoI omega^2 - KGA) = 0``.
The paper's eigenvalues (24)/(31) are ``p1^2 = -s_minus`` and ``p2^2 = -s_plus``; below the
Timoshenko cut-off ``omega^2 < KGA / rhoI`` one has ``p2^2 < 0`` and the hyperbolic functions take
the argument ``sqrt(-p2^2)``. Here the basis ``C = cosh(k x)``, ``S = sinh(k x) / k``
is used: both are even in k, hence real for either sign of ``s``, so one formula serves below and
above the cut-off.

Everything here is numpy only and vectorised over ``omega``; it is vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["BeamProps", "beam_roots", "beam_basis", "clamped_tip_matrices", "tip_dynamic_stiffness",
           "torsion_tip_stiffness"]


@dataclass(frozen=True)
class BeamProps:
    """Timoshenko properties of a tether in one bending plane.

    Attributes
    ----------
    EI : float
        Bending rigidity [N m^2].
    KGA : float
        Shear rigidity [N].
    lam : float
        Mass per unit length [kg/m].
    rhoI : float
        Rotary inertia per unit length, ``lam * y`` [kg m].
    L : float
        Length [m].
    """

    EI: float
    KGA: float
    lam: float
    rhoI: float
    L: float


def beam_roots(omega: np.ndarray, b: BeamProps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots ``s = k^2`` of the Timoshenko dispersion relation and ``mu = lam omega^2 / KGA``.

    Parameters
    ----------
    omega : array_like
        Circular frequency [rad/s].
    b : BeamProps
        Beam properties.

    Returns
    -------
    s_minus, s_plus, mu : ndarray
        ``s_minus = -p1^2 < 0`` (oscillatory), ``s_plus = -p2^2`` (> 0 below the cut-off), and
        ``mu`` [1/m^2].
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    a = b.KGA * b.EI
    bb = w2 * (b.KGA * b.rhoI + b.lam * b.EI)
    c = b.lam * w2 * (b.rhoI * w2 - b.KGA)
    disc = np.sqrt(bb * bb - 4.0 * a * c)
    s_minus = (-bb - disc) / (2.0 * a)
    # the product of the roots is c/a: the small root from it avoids cancellation
    s_plus = np.where(s_minus != 0.0, c / (a * np.where(s_minus != 0.0, s_minus, 1.0)), 0.0)
    return s_minus, s_plus, w2 * b.lam / b.KGA


def _cs(s: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``C = cosh(k x)`` and ``S = sinh(k x) / k`` for ``k^2 = s`` (real for either sign of s)."""
    k = np.sqrt(np.asarray(s, dtype=complex))
    kx = k * x
    C = np.cosh(kx).real
    with np.errstate(invalid="ignore", divide="ignore"):
        S = np.where(np.abs(kx) > 1e-8, (np.sinh(kx) / np.where(k == 0, 1.0, k)).real, x)
    return C, S


def beam_basis(omega: np.ndarray, b: BeamProps, x: np.ndarray) -> dict[str, np.ndarray]:
    """The two solutions of the clamped-base (U(0) = Delta(0) = 0) beam at positions ``x``.

    The general solution with ``U(0) = Delta(0) = 0`` is ``a1 phi1 + a2 phi2``, with

    * ``phi1``: ``U = C1 - C2``, ``Delta = -(s1 + mu) S1 + (s2 + mu) S2``;
    * ``phi2``: ``U = r2 S1 - r1 S2``, ``Delta = -r1 r2 (C1 - C2)``, ``r_i = (s_i + mu) / s_i``.

    Parameters
    ----------
    omega : array_like
        Circular frequency [rad/s]; broadcast against ``x``.
    b : BeamProps
        Beam properties.
    x : array_like
        Positions along the tether, 0 at the anchor [m].

    Returns
    -------
    dict
        Keys ``U, dU, D, dD`` (each with a trailing axis of length 2 for phi1, phi2): deflection
        [m per unit coefficient], its slope, the section rotation Delta and its derivative.
    """
    s1, s2, mu = beam_roots(omega, b)
    s1, s2, mu = (np.asarray(v)[..., None] for v in (s1, s2, mu))
    x = np.asarray(x, dtype=float)[..., None]
    C1, S1 = _cs(s1, x)
    C2, S2 = _cs(s2, x)
    g1, g2 = s1 + mu, s2 + mu
    r1, r2 = g1 / s1, g2 / s2
    U = np.concatenate([C1 - C2, r2 * S1 - r1 * S2], axis=-1)
    dU = np.concatenate([s1 * S1 - s2 * S2, r2 * C1 - r1 * C2], axis=-1)
    D = np.concatenate([-g1 * S1 + g2 * S2, -r1 * r2 * (C1 - C2)], axis=-1)
    dD = np.concatenate([-g1 * C1 + g2 * C2, -r1 * r2 * (s1 * S1 - s2 * S2)], axis=-1)
    return {"U": U, "dU": dU, "D": D, "dD": dD}


def clamped_tip_matrices(omega: np.ndarray, b: BeamProps) -> tuple[np.ndarray, np.ndarray]:
    """Tip displacement and tip force matrices of the clamped-base beam.

    Parameters
    ----------
    omega : array_like
        Circular frequency [rad/s].
    b : BeamProps
        Beam properties.

    Returns
    -------
    P : ndarray, shape (..., 2, 2)
        ``[U(L), Delta(L)] = P @ a`` for the basis coefficients ``a``.
    F : ndarray, shape (..., 2, 2)
        ``[n(L), m(L)] = F @ a`` with shear force ``n = KGA (Delta + U')`` [N] and moment
        ``m = EI Delta'`` [N m] at the tip. ``det P = 0`` at the clamped-clamped frequencies.
    """
    t = beam_basis(omega, b, np.full(np.shape(omega), b.L))
    P = np.stack([t["U"], t["D"]], axis=-2)
    F = np.stack([b.KGA * (t["D"] + t["dU"]), b.EI * t["dD"]], axis=-2)
    return P, F


def tip_dynamic_stiffness(omega: np.ndarray, b: BeamProps) -> np.ndarray:
    """Exact dynamic stiffness of a tether clamped at its anchor, at its tip.

    Parameters
    ----------
    omega : array_like
        Circular frequency [rad/s].
    b : BeamProps
        Beam properties.

    Returns
    -------
    ndarray, shape (..., 2, 2)
        ``K`` with ``[n(L), m(L)] = K @ [U(L), Delta(L)]`` [N/m, N, N m]. It is symmetric, and
        decreases with omega^2 between its poles at the clamped-clamped frequencies.
    """
    P, F = clamped_tip_matrices(omega, b)
    return F @ np.linalg.inv(P)


def _cs_scalar(s: float, x: float) -> tuple[float, float]:
    """Scalar ``C = cosh(k x)``, ``S = sinh(k x) / k`` for ``k^2 = s``."""
    if s > 0.0:
        k = math.sqrt(s)
        return math.cosh(k * x), math.sinh(k * x) / k
    if s < 0.0:
        k = math.sqrt(-s)
        return math.cos(k * x), math.sin(k * x) / k
    return 1.0, x


def tip_matrices_scalar(omega: float, b: BeamProps) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Fast scalar form of :func:`clamped_tip_matrices`: ``P`` and ``F`` as row-major 4-tuples.

    The same formulas as :func:`beam_basis` at ``x = L`` in plain floats: the root finders call
    it thousands of times per design.
    """
    w2 = omega * omega
    a = b.KGA * b.EI
    bb = w2 * (b.KGA * b.rhoI + b.lam * b.EI)
    c = b.lam * w2 * (b.rhoI * w2 - b.KGA)
    s1 = (-bb - math.sqrt(bb * bb - 4.0 * a * c)) / (2.0 * a)
    s2 = c / (a * s1)
    mu = w2 * b.lam / b.KGA
    C1, S1 = _cs_scalar(s1, b.L)
    C2, S2 = _cs_scalar(s2, b.L)
    g1, g2 = s1 + mu, s2 + mu
    r1, r2 = g1 / s1, g2 / s2
    U = (C1 - C2, r2 * S1 - r1 * S2)
    dU = (s1 * S1 - s2 * S2, r2 * C1 - r1 * C2)
    D = (-g1 * S1 + g2 * S2, -r1 * r2 * (C1 - C2))
    dD = (-g1 * C1 + g2 * C2, -r1 * r2 * (s1 * S1 - s2 * S2))
    P = (U[0], U[1], D[0], D[1])
    F = (b.KGA * (D[0] + dU[0]), b.KGA * (D[1] + dU[1]), b.EI * dD[0], b.EI * dD[1])
    return P, F


def tip_quadratic_scalar(omega: float, b: BeamProps, e: tuple[float, float]) -> float:
    """``e^T K_tip(omega) e`` for a scalar omega (fast path of :func:`tip_dynamic_stiffness`)."""
    (p11, p12, p21, p22), (f11, f12, f21, f22) = tip_matrices_scalar(omega, b)
    det = p11 * p22 - p12 * p21
    if det == 0.0:  # exactly on a clamped-clamped frequency: the pole
        return math.inf
    # a = P^-1 e, then e . (F a)
    a1 = (p22 * e[0] - p12 * e[1]) / det
    a2 = (-p21 * e[0] + p11 * e[1]) / det
    return e[0] * (f11 * a1 + f12 * a2) + e[1] * (f21 * a1 + f22 * a2)


def torsion_wavenumber(omega: np.ndarray, D: float, rho_Ip: float) -> np.ndarray:
    """``q = omega sqrt(rho (I1 + I2) / D)`` of St Venant torsion [1/m]."""
    return np.asarray(omega, dtype=float) * np.sqrt(rho_Ip / D)


def torsion_tip_stiffness(omega: np.ndarray, D: float, rho_Ip: float, L: float) -> np.ndarray:
    """Dynamic torsional stiffness ``D q cot(q L)`` of a tether clamped at its anchor [N m/rad].

    The twist is ``psi(x) = psi(L) sin(q x) / sin(q L)``; the moment on the rotor is
    ``-D psi'(L)``. It tends to ``D / L`` as omega -> 0; poles at ``q L = n pi``.

    Parameters
    ----------
    omega : array_like
        Circular frequency [rad/s].
    D : float
        St Venant torsional rigidity [N m^2].
    rho_Ip : float
        Polar rotary inertia per unit length ``rho (I1 + I2)`` [kg m].
    L : float
        Tether length [m].
    """
    qL = torsion_wavenumber(omega, D, rho_Ip) * L
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(qL) > 1e-6, D / L * qL / np.tan(qL), D / L * (1.0 - qL**2 / 3.0))
