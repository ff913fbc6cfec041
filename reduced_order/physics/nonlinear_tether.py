"""The nonlinear rod: large deflection of a tether with both ends held axially.

The linearized Green-Naghdi rod (:mod:`reduced_order.physics.tether`) drops the terms of the
paper's eq. (20) that couple the axial force ``n3`` to the flexure: its rotor equation keeps only
``u2`` and ``delta23``. Both ends of a tether are held axially (anchor and rotor), so a transverse
tip deflection stretches it. This module keeps that coupling at the von Karman (moderate
rotation) level of the rod: the membrane strain of the centreline is

    eps = u3' + u'^2 / 2,      (u: the flexural displacement u2 or u1),

and, the tethers being quasi-static at the drive frequency (their first clamped-clamped mode is
near 1.2 MHz, the drive 14.7 kHz), axial equilibrium makes the axial force constant along the
tether,

    N = (E A / L) (u3(L) + 1/2 int_0^L u'^2 dx),

with ``u3(L)`` the axial tip displacement imposed by the rotor. The flexure is then the static
Timoshenko beam under the tension N (shear force on the deformed centreline):

    (K G A (u' + delta) + N u')' = 0,    E I delta'' - K G A (u' + delta) = 0,

solved in closed form (:func:`tensioned_solution`): with ``D = KGA + N`` and
``k^2 = N KGA / (EI D)``, ``delta = b S + q P``, ``u' = (Q - KGA delta) / D``,
``C = cosh(k x)``, ``S = sinh(k x) / k``, ``P = (C - 1) / k^2``, ``T = (S - x) / k^2`` (even in
k: real for tension and compression, regular as ``N -> 0``), ``q = Q KGA / (EI D)``, the two
constants ``(b, Q)`` from the tip displacement and rotation. ``Q`` is the transverse force and
``EI delta'(L)`` the moment at the tip; ``[Q, M] = K_N [U(L), Delta(L)]`` defines the tensioned
tip stiffness, which at ``N = 0`` is the linear static stiffness of
:meth:`reduced_order.physics.modes.Family.static_stiffness`.

Drive (four tethers bending in plane, EI1): the rotor's exact tip kinematics, eq. (16) of the
paper, ``u2(L) = -R sin(theta)``, ``delta23(L) = sin(theta)``, ``u3(L) = R (cos(theta) - 1)``;
the tension N solves the scalar compatibility equation above (``scipy.optimize.brentq``; its
residual increases monotonically with N, because tension straightens the tether). The strain
energy is ``V = 1/2 int (EI delta'^2 + KGA gamma^2) + N^2 L / (2 E A)`` per tether and the torque
on the rotor, by the envelope theorem,

    tau = n [(M - R Q) cos(theta) - N R sin(theta)]      (= dV/dtheta).

Small-amplitude limit: ``N = E A c theta^2`` with the stretch coefficient
``c = (1/2 int U0'^2 dx - R/2) / L`` of the linear static shape ``U0`` (unit rotation;
Euler-Bernoulli: ``c = 3 r (r - 1) / 5 + 1/15``, ``r = R / L``), and the restoring torque is
``tau = K1 theta + K3 theta^3 + O(theta^5)`` with

    K3 = 2 n E A L c^2 - 2 K1 / 3

(the second term from ``sin(theta)`` in the tip kinematics; 1e-4 of the first here).

Tilt and bounce under the drive tension (:func:`tilt_stiffness`, :func:`bounce_stiffness`): a
small out-of-plane motion of a tether already carrying N adds ``N (u3(L) + 1/2 int u1'^2)`` to
its energy: the tensioned out-of-plane beam (EI2) with the tilt tip ``(-R, 1)`` (including the
axial tip term ``-N R``) or the guided bounce tip ``(1, 0)``. The twisting tethers of tilt gain
the Wagner term ``N (I1 + I2) / (A L)`` on top of ``D / L``.

numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..results import Result
from .design import Design, section_properties
from .modes import family
from .tether import BeamProps

__all__ = ["TensionedSolution", "TetherState", "even_functions", "tensioned_solution",
           "tensioned_tip_stiffness", "drive_tether_state", "drive_restoring_torque",
           "drive_stretch_coefficient", "drive_cubic_stiffness", "tilt_stiffness",
           "bounce_stiffness", "DRIVE_TETHERS", "MAX_ANGLE", "MAX_KL", "MAX_STRAIN"]

#: number of tethers bending in plane in the drive mode
DRIVE_TETHERS = 4
#: largest drive angle of the rod [rad]: moderate rotations (slopes ~0.3 at the paper's
#: R / L), and a boundary layer ``1 / k`` still resolved by the 64-point quadrature
MAX_ANGLE = 0.1
#: largest tension parameter ``k L = L sqrt(N / EI)`` (about): the 64-point quadrature of the
#: boundary layers ``exp(-k x)`` is good to 1e-6 there, and the closed form loses digits beyond
MAX_KL = 30.0
#: largest membrane strain of the rod [1]: moderate strains (silicon breaks near 1-2 %)
MAX_STRAIN = 0.02
_GX, _GW = np.polynomial.legendre.leggauss(64)


def even_functions(s: float, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """``C, S, P, T`` of ``k^2 = s`` at ``x``: the basis of the tensioned beam.

    ``C = cosh(k x)``, ``S = sinh(k x) / k``, ``P = (C - 1) / k^2``, ``T = (S - x) / k^2``; all
    even in k, hence real for ``s > 0`` (tension) and ``s < 0`` (compression, circular
    functions), and evaluated by their Taylor series where ``|s| x^2`` is small.

    Parameters
    ----------
    s : float
        ``k^2`` [1/m^2].
    x : array_like
        Positions [m].

    Returns
    -------
    C, S, P, T : ndarray
        [1], [m], [m^2], [m^3].
    """
    x = np.asarray(x, dtype=float)
    z = s * x * x
    if abs(s) * float(np.max(x, initial=0.0)) ** 2 < 1e-3:  # series, error < 1e-16 relative
        C = 1 + z / 2 + z**2 / 24 + z**3 / 720 + z**4 / 40320
        S = x * (1 + z / 6 + z**2 / 120 + z**3 / 5040 + z**4 / 362880)
        P = x**2 * (1 / 2 + z / 24 + z**2 / 720 + z**3 / 40320 + z**4 / 3628800)
        T = x**3 * (1 / 6 + z / 120 + z**2 / 5040 + z**3 / 362880 + z**4 / 39916800)
        return C, S, P, T
    k = math.sqrt(abs(s))
    if s > 0.0:
        C, S = np.cosh(k * x), np.sinh(k * x) / k
    else:
        C, S = np.cos(k * x), np.sin(k * x) / k
    return C, S, (C - 1.0) / s, (S - x) / s


@dataclass(frozen=True)
class TensionedSolution:
    """Static flexure of a clamped-base tether under the axial force N (module docstring).

    Attributes
    ----------
    N : float
        Axial force, tension positive [N].
    Q : float
        Transverse force at the tip, ``KGA (u' + delta) + N u'`` [N].
    M : float
        Moment at the tip ``EI delta'(L)`` [N m].
    b : float
        Coefficient of ``S`` in ``delta`` [1/m].
    stretch : float
        ``1/2 int_0^L u'^2 dx``: the axial length the flexure takes up [m].
    bending_energy : float
        ``1/2 int (EI delta'^2 + KGA (u' + delta)^2) dx`` [J].
    """

    N: float
    Q: float
    M: float
    b: float
    stretch: float
    bending_energy: float


def _coefficients(b: BeamProps, N: float) -> tuple[float, float, np.ndarray, np.ndarray]:
    """``D = KGA + N``, ``s = k^2``, and the 2x2 matrices ``[u(L), delta(L)] = A [b, Q]`` and
    ``[Q, M] = F [b, Q]`` of the tensioned tether."""
    D = b.KGA + N
    if D <= 0.0:
        raise ValueError(f"axial force {N!r} N exceeds the shear rigidity in compression")
    s = N * b.KGA / (b.EI * D)
    if s * b.L**2 > MAX_KL**2:
        raise ValueError(f"the tension {N:.3g} N makes the tether string-like (k L = "
                         f"{math.sqrt(s) * b.L:.3g} > {MAX_KL:g}): outside the nonlinear rod's "
                         "range; use a smaller drive amplitude")
    C, S, P, T = (float(v) for v in even_functions(s, np.array(b.L)))
    g = b.KGA / (b.EI * D)
    A = np.array([[-b.KGA * P / D, (b.L - b.KGA * g * T) / D],
                  [S, g * P]])
    F = np.array([[0.0, 1.0], [b.EI * C, b.KGA * S / D]])
    return D, s, A, F


def tensioned_solution(b: BeamProps, N: float, tip: tuple[float, float]) -> TensionedSolution:
    """Solve the tensioned Timoshenko tether for the tip displacement and rotation ``tip``.

    Parameters
    ----------
    b : BeamProps
        Bending properties in the plane of the flexure (``lam``, ``rhoI`` unused).
    N : float
        Axial force (tension positive; compression above the buckling load is not checked) [N].
    tip : tuple of float
        ``(U(L), Delta(L))`` [m, rad]; the base is clamped, ``U(0) = Delta(0) = 0``.

    Returns
    -------
    TensionedSolution
    """
    D, s, A, F = _coefficients(b, N)
    coef_b, Q = np.linalg.solve(A, np.asarray(tip, dtype=float))
    x = 0.5 * b.L * (_GX + 1.0)
    C, S, P, _ = even_functions(s, x)
    q = Q * b.KGA / (b.EI * D)
    delta = coef_b * S + q * P
    d_delta = coef_b * C + q * S
    du = (Q - b.KGA * delta) / D
    w = 0.5 * b.L * _GW
    M = float(F[1] @ (coef_b, Q))
    stretch = 0.5 * float(w @ du**2)
    bending = 0.5 * float(w @ (b.EI * d_delta**2 + b.KGA * (du + delta) ** 2))
    return TensionedSolution(float(N), float(Q), float(M), float(coef_b), stretch, bending)


def tensioned_tip_stiffness(b: BeamProps, N: float) -> np.ndarray:
    """Tip stiffness ``K_N`` of the tensioned clamped-base tether: ``[Q, M] = K_N [U, Delta]``.

    Parameters
    ----------
    b : BeamProps
        Bending properties.
    N : float
        Axial force, tension positive [N].

    Returns
    -------
    ndarray, shape (2, 2)
        [N/m, N, N m]; symmetric; ``e^T K_N e = int (EI delta'^2 + KGA gamma^2 + N u'^2) dx``
        for the tip motion e. At ``N = 0`` the linear static tip stiffness.
    """
    _, _, A, F = _coefficients(b, N)
    return F @ np.linalg.inv(A)


def _in_plane(design: Design) -> BeamProps:
    sec = section_properties(design)
    return BeamProps(EI=sec.EI1, KGA=sec.KGA, lam=sec.lam, rhoI=sec.rho_I1,
                     L=design.tether_length)


def _out_of_plane(design: Design) -> BeamProps:
    sec = section_properties(design)
    return BeamProps(EI=sec.EI2, KGA=sec.KGA, lam=sec.lam, rhoI=sec.rho_I2,
                     L=design.tether_length)


@dataclass(frozen=True)
class TetherState(Result):
    """Large-deflection static state of one drive tether at the rotor angle ``theta``.

    Attributes
    ----------
    theta : float
        Rotor angle theta1 [rad].
    axial_force : float
        Tension N [N].
    strain : float
        Mean membrane strain ``N / (E A)`` [1].
    energy : float
        Strain energy (bending, shear and membrane) of the tether [J].
    torque : float
        Torque the tether exerts back on the rotor, ``dV/dtheta`` (restoring, so positive for
        ``theta > 0``) [N m].
    """

    theta: float
    axial_force: float
    strain: float
    energy: float
    torque: float


def drive_tether_state(design: Design, theta: float) -> TetherState:
    """One drive tether, rotor at ``theta``: tension from the compatibility equation, torque.

    Parameters
    ----------
    design : Design
        The device.
    theta : float
        Rotor drive angle [rad], ``|theta| <= MAX_ANGLE`` (the von Karman rod assumes moderate
        rotations).

    Returns
    -------
    TetherState

    Raises
    ------
    ValueError
        For a non-finite or too large angle, or a membrane strain above ``MAX_STRAIN`` or a
        tension above the ``MAX_KL`` limit (string-like tether).
    """
    theta = float(theta)
    if not (math.isfinite(theta) and abs(theta) <= MAX_ANGLE):
        raise ValueError(f"drive angle must be finite with |theta| <= {MAX_ANGLE:g} rad, "
                         f"got {theta!r}")
    b = _in_plane(design)
    R, L = design.attach_radius, design.tether_length
    EA = design.youngs_modulus * section_properties(design).A
    tip = (-R * math.sin(theta), math.sin(theta))
    u3 = -2.0 * R * math.sin(0.5 * theta) ** 2  # R (cos theta - 1)

    def residual(N: float) -> float:
        return N - EA / L * (u3 + tensioned_solution(b, N, tip).stretch)

    N0 = -residual(0.0)  # the tension of the linear shape, an upper bound
    if N0 > MAX_STRAIN * EA:
        raise ValueError(f"a drive angle of {theta:g} rad stretches the tethers by about "
                         f"{N0 / EA:.3g} (> {MAX_STRAIN:g}): outside the moderate-strain rod; "
                         "use a smaller drive amplitude")
    if N0 == 0.0:
        N = 0.0
    else:
        lo, hi = sorted((0.0, N0))
        N = brentq(residual, lo, hi, xtol=1e-15 * abs(N0), rtol=4 * np.finfo(float).eps)
    sol = tensioned_solution(b, N, tip)
    energy = sol.bending_energy + N * N * L / (2.0 * EA)
    torque = (sol.M - R * sol.Q) * math.cos(theta) - N * R * math.sin(theta)
    return TetherState(theta, float(N), float(N / EA), float(energy), float(torque))


def drive_restoring_torque(design: Design, theta: np.ndarray) -> np.ndarray:
    """Restoring torque of the four drive tethers on the rotor [N m] (the nonlinear rod).

    Parameters
    ----------
    design : Design
        The device.
    theta : array_like
        Rotor drive angles [rad].

    Returns
    -------
    ndarray
        ``tau(theta)``, odd in theta; ``M_D theta'' + tau(theta) = 0`` is the free drive mode.
    """
    theta = np.asarray(theta, dtype=float)
    flat = [DRIVE_TETHERS * drive_tether_state(design, t).torque for t in theta.ravel()]
    return np.asarray(flat).reshape(theta.shape)


def drive_stretch_coefficient(design: Design) -> float:
    """``c`` of the small-amplitude drive tension ``N = E A c theta^2`` [1/rad^2].

    ``c = (1/2 int U0'^2 dx - R/2) / L`` for the linear static shape ``U0`` of unit rotation
    (Timoshenko); Euler-Bernoulli gives ``3 r (r - 1) / 5 + 1/15`` with ``r = R / L``.

    Parameters
    ----------
    design : Design
        The device.
    """
    R, L = design.attach_radius, design.tether_length
    return (tensioned_solution(_in_plane(design), 0.0, (-R, 1.0)).stretch - 0.5 * R) / L


def drive_cubic_stiffness(design: Design) -> float:
    """Cubic coefficient K3 of the drive restoring torque, ``tau = K1 theta + K3 theta^3 + ...``.

    ``K3 = 2 n E A L c^2 - 2 K1 / 3`` (module docstring) [N m/rad^3], with K1 the linear static
    stiffness of the four tethers.

    Parameters
    ----------
    design : Design
        The device.
    """
    L = design.tether_length
    EA = design.youngs_modulus * section_properties(design).A
    c = drive_stretch_coefficient(design)
    K1 = family(design, "drive").static_stiffness()
    return 2.0 * DRIVE_TETHERS * EA * L * c * c - 2.0 * K1 / 3.0


def tilt_stiffness(design: Design, axial_force: float) -> float:
    """Static tilt stiffness with every tether carrying the tension ``axial_force`` [N m/rad].

    Two tethers bend out of plane under tension (tip ``(-R, 1)``, with the axial tip term
    ``-N R``); two twist, ``D / L`` plus the Wagner term ``N (I1 + I2) / (A L)``. At zero force
    the linear static tilt stiffness.

    Parameters
    ----------
    design : Design
        The device.
    axial_force : float
        Tension N of each tether (from the drive) [N].
    """
    R, L = design.attach_radius, design.tether_length
    sec = section_properties(design)
    e = np.array([-R, 1.0])
    bend = float(e @ tensioned_tip_stiffness(_out_of_plane(design), axial_force) @ e)
    bend -= axial_force * R
    twist = sec.D / L + axial_force * (sec.I1 + sec.I2) / (sec.A * L)
    return 2.0 * bend + 2.0 * twist


def bounce_stiffness(design: Design, axial_force: float) -> float:
    """Static bounce stiffness with every tether carrying the tension ``axial_force`` [N/m].

    Four tethers bend out of plane under tension with the guided tip ``(1, 0)``.

    Parameters
    ----------
    design : Design
        The device.
    axial_force : float
        Tension N of each tether (from the drive) [N].
    """
    return 4.0 * float(tensioned_tip_stiffness(_out_of_plane(design), axial_force)[0, 0])
