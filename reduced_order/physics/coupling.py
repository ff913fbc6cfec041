"""Gyroscopic (Coriolis) coupling of the operating modes from their displacement fields.

In the die frame, rotating at the rate Omega, the Coriolis force density ``-2 rho Omega x u_t``
gives the modal equations the term ``G(Omega) q_t`` with

    G_ab(Omega_hat) = 2 int rho phi_a . (Omega_hat x phi_b) dV,

summed over the rigid rotor and the four tethers. A rod's material point displaces by
``u(x) + xi_alpha delta_alpha(x)`` (``xi_alpha`` the section coordinates), so a tether contributes
``int [lam u_a.(W x u_b) + rho I2 delta1_a.(W x delta1_b) + rho I1 delta2_a.(W x delta2_b)] dx``
(``int xi1^2 dA = I2``, ``int xi2^2 dA = I1``, ``int xi1 xi2 dA = 0``). The rigid rotor's part is
``sum_i S_i f(E_i)`` with ``S_i = int rho X_i^2 dV = (J_j + J_k - J_i) / 2`` (principal axes).

Modes (unit rotor motion): drive theta1, tilt theta2 about E2 (the solver's ``phi = -theta2``),
tilt theta3 about E3 (the E2 tilt turned by 90 degrees about E1). With these fields

    g   = -G_{drive, tilt2}(E3) = G_{drive, tilt3}(E2)   (rigid rotor: J1 + J2 - J3),
    g23 = -G_{tilt2, tilt3}(E1)                          (rigid rotor: J2 + J3 - J1).

Angular acceleration of the die. A die turning with the angular acceleration
``dW/dt`` drags every material point along: in the die frame it feels the inertial (Euler) force
density ``-rho dW/dt x r``; for ``dW/dt = alpha e`` its generalised force on mode ``a`` is
``-b_a(e) alpha`` with the inertial participation

    b_a(e) = int rho phi_a . (e x r) dV
           = w_a . J e + sum_tethers int [lam u_a.(e x r_c) + rho I2 delta1_a.(e x A1)
                                          + rho I1 delta2_a.(e x A2)] dx,

(``e`` the unit axis; ``r_c = (R - L + x) A3`` the tether centre line; ``e x A_alpha`` the
directors' rigid rotation; ``w_a`` the mode's rotor axis and ``J`` the rotor's inertia tensor).
It is the modal mass ``M_a = int rho phi_a . phi_a dV`` with one of the two mode shapes replaced
by the die's rigid rotation. The rotor contributes its ``J`` to both; the rigid rotation moves
the tethers more than the mode does (the anchors turn with the die, the mode holds them), so
``J < M < b``: for the paper preset ``b / M = 1.0007`` and
``b / J = 1.0038`` for drive and tilt alike (:func:`inertial_participation`). The bounce mode's
participation vanishes by symmetry (opposite tethers cancel, the rotor's centre of mass lies on
the axes), and so do the cross terms ``b_a(E_i)``, ``a != i``.

numpy only; vendored into the MemsGyro FMU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .design import section_properties
from .modes import ModalAnalysis

__all__ = ["TETHER_FRAMES", "gyroscopic_matrix", "tether_gyroscopic", "tether_participation",
           "GyroscopicCoupling", "gyroscopic_coefficients",
           "inertial_matrix", "InertialParticipation", "inertial_participation"]

_E = np.eye(3)
#: eq. (2): the frames (A1, A2, A3) of tethers 1..4 as rows; A3 points radially outward
TETHER_FRAMES = np.array([
    [_E[0], _E[1], _E[2]],
    [_E[0], _E[2], -_E[1]],
    [_E[0], -_E[1], -_E[2]],
    [_E[0], -_E[2], _E[1]],
])
_GX, _GW = np.polynomial.legendre.leggauss(48)


def _mode_fields(analysis: ModalAnalysis, x: np.ndarray) -> dict[str, tuple[np.ndarray, list]]:
    """Rigid rotation axis and per-tether fields ``(u, delta1, delta2)`` of the three modes.

    Each field is an array of shape (len(x), 3) in die axes, per unit rotor rotation.
    """
    A = TETHER_FRAMES
    zero = np.zeros((x.size, 3))
    d = analysis.first("drive").shapes(x)
    t = analysis.first("tilt").shapes(x)
    # drive: u = U2 A2, delta2 = Delta23 A3 on all four tethers
    drive = [(np.outer(d["U"], A[j, 1]), zero, np.outer(d["Delta"], A[j, 2])) for j in range(4)]

    def bend(j: int, sign: float):
        return (sign * np.outer(t["U"], A[j, 0]), sign * np.outer(t["Delta"], A[j, 2]), zero)

    def twist(j: int, sign: float):
        psi = sign * t["psi"]  # rotation about A3: delta1 = psi A2, delta2 = -psi A1
        return (zero, np.outer(psi, A[j, 1]), -np.outer(psi, A[j, 0]))

    # theta2 = +1 is phi = -1: tether 1 bends with -shape, 3 with +shape; 2 twists -, 4 twists +
    tilt2 = [bend(0, -1.0), twist(1, -1.0), bend(2, 1.0), twist(3, 1.0)]
    # theta3 = +1: tether 4 bends with +shape, 2 with -shape; 1 twists +, 3 twists -
    tilt3 = [twist(0, 1.0), bend(1, -1.0), twist(2, -1.0), bend(3, 1.0)]
    return {"drive": (_E[0], drive), "tilt2": (_E[1], tilt2), "tilt3": (_E[2], tilt3)}


def gyroscopic_matrix(analysis: ModalAnalysis, axis: np.ndarray) -> np.ndarray:
    """``G(axis)`` between (drive, tilt2, tilt3) per unit rate about ``axis`` [kg m^2].

    Parameters
    ----------
    analysis : ModalAnalysis
        Modal analysis of the symmetric design (first modes are used).
    axis : array_like, shape (3,)
        Unit rate direction in die axes (E1, E2, E3).

    Returns
    -------
    ndarray, shape (3, 3)
        Skew-symmetric gyroscopic matrix; the modal equations read ``M q_tt + G q_t + ...``.
    """
    W = np.asarray(axis, dtype=float)
    design = analysis.design
    sec = section_properties(design)
    rotor = analysis.design.rotor_mass_properties
    J = np.array([rotor.J1, rotor.J2, rotor.J3])
    S = 0.5 * (J.sum() - 2.0 * J)  # int rho X_i^2 dV
    L = design.tether_length
    x = 0.5 * L * (_GX + 1.0)
    wq = 0.5 * L * _GW
    fields = _mode_fields(analysis, x)
    names = ("drive", "tilt2", "tilt3")
    G = np.zeros((3, 3))
    for a, na in enumerate(names):
        wa, ta = fields[na]
        for b, nb in enumerate(names):
            wb, tb = fields[nb]
            rigid = sum(S[i] * np.dot(np.cross(wa, _E[i]), np.cross(W, np.cross(wb, _E[i])))
                        for i in range(3))
            G[a, b] = 2.0 * (rigid + tether_gyroscopic(sec, wq, W, ta, tb))
    return G


def tether_gyroscopic(sec, wq: np.ndarray, axis: np.ndarray, fields_a: list,
                      fields_b: list) -> float:
    """The four tethers' ``sum int [lam u_a.(W x u_b) + rho I2 delta1_a.(W x delta1_b)
    + rho I1 delta2_a.(W x delta2_b)] dx`` [kg m^2 per unit rate and rotor motions].

    Parameters
    ----------
    sec : SectionProperties
        The tethers' section.
    wq : ndarray
        Quadrature weights along a tether [m].
    axis : ndarray, shape (3,)
        Rate direction ``W`` in die axes.
    fields_a, fields_b : list of 4 tuples
        Per tether (in the order of :data:`TETHER_FRAMES`) ``(u, delta1, delta2)``, each of shape
        ``(len(wq), 3)`` in die axes per unit rotor motion.
    """
    total = 0.0
    for (ua, d1a, d2a), (ub, d1b, d2b) in zip(fields_a, fields_b):
        dens = (sec.lam * np.einsum("ni,ni->n", ua, np.cross(axis, ub))
                + sec.rho_I2 * np.einsum("ni,ni->n", d1a, np.cross(axis, d1b))
                + sec.rho_I1 * np.einsum("ni,ni->n", d2a, np.cross(axis, d2b)))
        total += float(wq @ dens)
    return total


def tether_participation(sec, wq: np.ndarray, centre: np.ndarray, axis: np.ndarray,
                         fields: list) -> float:
    """The four tethers' share of the inertial participation ``b_a(e)`` [kg m^2 per unit rotor
    motion]: ``sum int [lam u_a.(e x r_c) + rho I2 delta1_a.(e x A1) + rho I1 delta2_a.(e x A2)]
    dx``.

    Parameters
    ----------
    sec : SectionProperties
        The tethers' section.
    wq : ndarray
        Quadrature weights along a tether [m].
    centre : ndarray
        Radius of the centre line at the quadrature points [m].
    axis : ndarray, shape (3,)
        Unit axis ``e`` of the die's angular acceleration.
    fields : list of 4 tuples
        Per tether ``(u, delta1, delta2)`` as for :func:`tether_gyroscopic`.
    """
    total = 0.0
    for A, (u, d1, d2) in zip(TETHER_FRAMES, fields):
        u_rigid = np.outer(centre, np.cross(axis, A[2]))
        dens = (sec.lam * np.einsum("ni,ni->n", u, u_rigid)
                + sec.rho_I2 * (d1 @ np.cross(axis, A[0]))
                + sec.rho_I1 * (d2 @ np.cross(axis, A[1])))
        total += float(wq @ dens)
    return total


@dataclass(frozen=True)
class GyroscopicCoupling:
    """The coupling coefficients g and g23 from the modal fields, beside the rigid rotor's.

    Attributes
    ----------
    g : float
        Drive-tilt coupling for a rate about E3, from the fields [kg m^2].
    g_E2 : float
        The same for a rate about E2 (equal to ``g`` by symmetry) [kg m^2].
    g23 : float
        Tilt-tilt coupling for a rate about E1, from the fields [kg m^2].
    g_rigid, g23_rigid : float
        Rigid-rotor values ``J1 + J2 - J3`` and ``J2 + J3 - J1`` [kg m^2].
    """

    g: float
    g_E2: float
    g23: float
    g_rigid: float
    g23_rigid: float

    @property
    def ratio(self) -> float:
        """``g / g_rigid`` [1] (required within 1 % of 1)."""
        return self.g / self.g_rigid


def gyroscopic_coefficients(analysis: ModalAnalysis) -> GyroscopicCoupling:
    """The coupling coefficients g and g23 from the fields, and the rigid-rotor values.

    Parameters
    ----------
    analysis : ModalAnalysis
        Modal analysis of the symmetric design (first drive and tilt modes are used).

    Returns
    -------
    GyroscopicCoupling
    """
    r = analysis.design.rotor_mass_properties
    g = -gyroscopic_matrix(analysis, _E[2])[0, 1]
    g_E2 = gyroscopic_matrix(analysis, _E[1])[0, 2]
    g23 = -gyroscopic_matrix(analysis, _E[0])[1, 2]
    return GyroscopicCoupling(g=float(g), g_E2=float(g_E2), g23=float(g23),
                              g_rigid=r.J1 + r.J2 - r.J3, g23_rigid=r.J2 + r.J3 - r.J1)


def inertial_matrix(analysis: ModalAnalysis) -> np.ndarray:
    """Inertial participation ``b_a(E_i)`` of (drive, tilt2, tilt3) per die axis [kg m^2].

    Parameters
    ----------
    analysis : ModalAnalysis
        Modal analysis of the symmetric design (first modes are used).

    Returns
    -------
    ndarray, shape (3, 3)
        Row ``a`` (drive, tilt2, tilt3), column ``i`` (E1, E2, E3): the generalised inertial
        force on mode ``a`` is ``-b[a, i] dW_i/dt`` (module docstring); diagonal for the
        symmetric device.
    """
    design = analysis.design
    sec = section_properties(design)
    rotor = design.rotor_mass_properties
    J = np.diag([rotor.J1, rotor.J2, rotor.J3])
    L = design.tether_length
    x = 0.5 * L * (_GX + 1.0)
    wq = 0.5 * L * _GW
    centre = design.attach_radius - L + x  # radius of the centre line [m]
    fields = _mode_fields(analysis, x)
    b = np.zeros((3, 3))
    for a, name in enumerate(("drive", "tilt2", "tilt3")):
        w, tethers = fields[name]
        for i in range(3):
            e = _E[i]
            b[a, i] = float(w @ J @ e) + tether_participation(sec, wq, centre, e, tethers)
    return b


@dataclass(frozen=True)
class InertialParticipation:
    """The inertial participations b_i beside the rotor's inertias and the modal masses.

    Attributes
    ----------
    drive, tilt_E2, tilt_E3 : float
        ``b_D = b_drive(E1)``, ``b_T = b_tilt2(E2)``, ``b_tilt3(E3)`` (equal to ``b_T`` by
        symmetry) [kg m^2].
    J1, J2 : float
        The rotor's inertias about E1 and E2 [kg m^2].
    M_drive, M_tilt : float
        Modal masses of the first drive and tilt modes [kg m^2].
    """

    drive: float
    tilt_E2: float
    tilt_E3: float
    J1: float
    J2: float
    M_drive: float
    M_tilt: float

    @property
    def values(self) -> tuple[float, float, float]:
        """``(b_D, b_T, b_T)``: the ``inertial_participation`` of the ModalModel [kg m^2]."""
        return (self.drive, self.tilt_E2, self.tilt_E3)


def inertial_participation(analysis: ModalAnalysis) -> InertialParticipation:
    """``b_D`` and ``b_T`` from the modal fields (:func:`inertial_matrix`), with ``J`` and ``M``.

    Parameters
    ----------
    analysis : ModalAnalysis
        Modal analysis of the symmetric design.

    Returns
    -------
    InertialParticipation
    """
    b = inertial_matrix(analysis)
    r = analysis.design.rotor_mass_properties
    return InertialParticipation(
        drive=float(b[0, 0]), tilt_E2=float(b[1, 1]), tilt_E3=float(b[2, 2]), J1=r.J1, J2=r.J2,
        M_drive=analysis.first("drive").modal_mass, M_tilt=analysis.first("tilt").modal_mass)
