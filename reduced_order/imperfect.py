"""Imperfect devices: the rotor as a rigid body with six degrees of freedom on four tethers that
may each differ (issue #6).

Model
-----
The rotor is rigid, with mass ``m`` and principal inertias ``J1, J2, J3`` about the die axes
(:attr:`reduced_order.design.Design.rotor_mass_properties`). Its six degrees of freedom are, in
this order (:data:`DOF_NAMES`),

    q = (x1, x2, x3, theta1, theta2, theta3)   [m, m, m, rad, rad, rad],

the translation of its centre of mass along E1, E2, E3 and its (small) rotation about E1, E2, E3.
The rotor mass matrix is ``M_R = diag(m, m, m, J1, J2, J3)``.

Each tether ``j`` is a straight linearized Green-Naghdi rod (SPEC 2.3) of its own length, width,
thickness, angular position and sidewall skew (:class:`TetherDeviation`). It is clamped at its
anchor and rigidly attached to the rotor at ``P_j = R A3_j``, so that (paper eq. 7, linearized)

    tip displacement  u(L) = x + theta x P_j,          tip director rotation = theta.

Angular position: tether ``j`` lies along the radial unit vector ``A3_j`` of paper eq. (2),
rotated about E1 (right-handed) by its ``angle`` deviation; the whole tether (anchor and
attachment) turns, it stays radial, and the attachment stays at radius R. Length deviations move
the anchor (radius ``R - L_j``); width and thickness deviations change the tether's section only
(the rotor is nominal).

Section of a skewed tether (assumption stated)
----------------------------------------------
A sidewall skew ``s`` makes the section a parallelogram: in the tether's section coordinates
``xi1`` (along A1 = E1, thickness h) and ``xi2`` (along A2, width w), the section is
``{(xi1, xi2) = (t1, t2 + t1 tan s): |t1| <= h/2, |t2| <= w/2}`` (the top face shifted towards +A2
for ``s > 0``; w is the width measured parallel to the die). Its area is still ``A = w h`` and its
centroidal second moments are exact:

    I_11 = int xi1^2 dA = w h^3 / 12,
    I_22 = int xi2^2 dA = h w^3 / 12 + tan^2(s) w h^3 / 12,
    I_12 = int xi1 xi2 dA = tan(s) w h^3 / 12.

The principal axes are the A1, A2 axes turned about A3 by ``beta``,
``tan(2 beta) = 2 I_12 / (I_11 - I_22)`` (|beta| < 45 deg, B1 the axis nearest A1), with the
principal moments ``I_B1, I_B2`` (:func:`skewed_section`). Because ``I_11 - I_22`` is small for the
nearly square Table-1 section (h/w = 1.095), ``beta`` is about 6 times the skew. A parallelogram is
centrally symmetric, so its shear centre is the centroid: in the principal frame the two bending
planes, torsion and extension decouple (linear theory). Further assumptions: the shear rigidity
``K G A`` is the same in both planes; the St Venant torsional rigidity ``D`` is eq. (28) of the
rectangle ``w x h`` (the skew changes it at second order in ``s``); the polar rotary inertia is
``rho (I_11 + I_22)``.

Exact tip dynamic stiffness of one tether
-----------------------------------------
In its principal frame ``(B1, B2, B3 = A3)`` the tether carries, with no coupling between them,

* bending with displacement along B1: Timoshenko, ``E I_B1``, ``rho I_B1``
  (:func:`reduced_order.tether.beam_basis`), coordinates ``(U_B1, Delta_B1) = (u.B1, -theta.B2)``
  (the analogue of ``(u1, delta13)``);
* bending with displacement along B2: ``E I_B2``, ``rho I_B2``, ``(U_B2, Delta_B2) =
  (u.B2, theta.B1)`` (the analogue of ``(u2, delta23)``);
* extension: ``EA k cot(k L)``, ``k = omega sqrt(rho / E)`` (exact rod), coordinate ``u.B3``;
* torsion: ``D q cot(q L)``, ``q = omega sqrt(rho Ip / D)``, coordinate ``psi = theta.B3``.

With ``T_j`` the 6 x 6 map from ``q`` to these tip coordinates, the rotor's dynamic stiffness is
``K(omega) = sum_j T_j^T blockdiag(K_B1, K_B2, k_ax, k_t) T_j`` (+ a constant extra stiffness, e.g.
electrostatic) and the natural frequencies are the roots of ``det(K(omega) - omega^2 M_R) = 0``.
For the symmetric device this is exactly the three families of :mod:`reduced_order.modes`
(drive, tilt twice, bounce) plus two in-plane translations (carried mainly by tether extension).

Root finding (Wittrick-Williams)
--------------------------------
``N(omega) = sum_j J0_j(omega) + s{K(omega) - omega^2 M_R}`` counts the natural frequencies below
``omega`` (``J0_j``: clamped-clamped frequencies of tether j below omega, from its four
uncoupled fields; ``s{}``: number of negative eigenvalues). Between consecutive poles the
eigenvalues of the mass-scaled dynamic matrix decrease monotonically with omega, so the ``i``-th
sorted eigenvalue has exactly one zero for each count it gains: each root is found by ``brentq``
on its own sorted eigenvalue, with no mode missed or duplicated, also for nearly (or exactly)
degenerate tilt pairs. Roots at a pole (tether modes with the rotor at rest) are counted by the
jump of ``N`` across the pole (a root within 1e-7, relative, of a pole is reported at the pole).
Below 1e-4 of the first pole (where the exact basis loses digits by cancellation) modes, if any,
are the quasi-static eigenpairs of ``(K(0), M_R)`` with the closed-form static stiffness; a
static stiffness that is not positive definite (electrostatic pull-in) raises ``ValueError``.

Imperfection figures (:func:`analyse`)
--------------------------------------
* tilt split: difference of the two tilt frequencies [Hz];
* tilt principal-axis angle: direction of the lower tilt mode's rotation vector in the
  theta2-theta3 plane, from E2 towards E3, folded into (-90, 90] deg;
* drive-tilt coupling ``K_12, K_13``: off-diagonal entries of the exact dynamic stiffness
  (condensed onto the ROM coordinates) at the drive frequency [N m/rad];
* quadrature: the rate whose Coriolis torque ``g Omega w_D a`` equals the elastic coupling
  torque ``K_12 a`` (``~ K_12 / (g w_D)`` on the theta_2 channel), and cross-axis sensitivity:
  indicated rate per unit rate about the other in-plane axis, both from the reduced model at the
  drive frequency (:func:`sense_metrics`). ``g`` is the symmetric design's coupling.

Reduced-order model (:func:`reduced_matrices`): 4 x 4 mass and stiffness matrices in the
coordinates of :mod:`reduced_order.rom`, with the elastic (and tether-inertia) off-diagonal
coupling, by exact dynamic condensation at the operating frequency.

numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from functools import lru_cache
from typing import Sequence

import numpy as np
from scipy.optimize import brentq

from .design import Design, torsional_rigidity
from .modes import Family
from .tether import BeamProps, beam_basis

__all__ = [
    "DOF_NAMES", "DOF_UNITS", "ROM_COORDINATES", "ROM_INDEX", "DEVIATION_FIELDS",
    "TetherDeviation", "SkewedSection", "skewed_section", "TetherGeometry", "ImperfectDevice",
    "CoupledMode", "CoupledAnalysis", "analyse", "analyse_frequencies", "reduced_matrices",
    "sense_metrics", "nominal_coupling", "deviations_from_arrays",
]

#: rotor degrees of freedom, in the order of every 6-vector and 6 x 6 matrix of this module
DOF_NAMES = ("x_1", "x_2", "x_3", "theta_1", "theta_2", "theta_3")
DOF_UNITS = ("m", "m", "m", "rad", "rad", "rad")
#: coordinates of the reduced-order model (reduced_order.rom) and their indices in DOF_NAMES
ROM_COORDINATES = ("theta_1", "theta_2", "theta_3", "x_1")
ROM_INDEX = (3, 4, 5, 0)
_CONDENSED = (1, 2)  # in-plane translations x2, x3: condensed out of the reduced model
DEVIATION_FIELDS = ("length", "width", "thickness", "angle", "skew")

_E = np.eye(3)
#: nominal azimuth of tether j's radial direction A3 (paper eq. 2), measured about E1 from E3
_NOMINAL_ANGLE = np.array([0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi])
_POLE_EPS = 1e-7  # relative step off a pole when counting


@dataclass(frozen=True)
class TetherDeviation:
    """Deviations of one tether from the nominal design (SI units).

    Attributes
    ----------
    length : float
        Change of the tether length [m] (the anchor moves; the attachment stays at radius R).
    width : float
        Change of the in-plane width w [m].
    thickness : float
        Change of the tether thickness h [m] (the rotor is unchanged).
    angle : float
        Rotation of the tether's angular position about E1, right-handed [rad].
    skew : float
        Sidewall skew of the section [rad]: the section is a parallelogram whose top face is
        shifted by ``h tan(skew)`` towards the tether's +A2 direction (module docstring).
    """

    length: float = 0.0
    width: float = 0.0
    thickness: float = 0.0
    angle: float = 0.0
    skew: float = 0.0

    def __post_init__(self) -> None:
        for name in DEVIATION_FIELDS:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"tether deviation {name} must be a finite number, got {value!r}")
        if abs(self.skew) >= 0.25 * math.pi:
            raise ValueError(f"tether skew must be smaller than 45 deg, got {self.skew!r} rad")

    def is_zero(self) -> bool:
        """True when every deviation is exactly zero."""
        return all(getattr(self, n) == 0.0 for n in DEVIATION_FIELDS)

    def to_dict(self) -> dict[str, float]:
        """The deviations as a dictionary (SI units, angles in rad)."""
        return asdict(self)


@dataclass(frozen=True)
class SkewedSection:
    """Second moments of a parallelogram (skewed) tether section (module docstring).

    Attributes
    ----------
    A : float
        Area ``w h`` [m^2].
    I11, I22, I12 : float
        Centroidal second moments in the tether axes: ``int xi1^2``, ``int xi2^2``,
        ``int xi1 xi2`` [m^4] (xi1 along A1 = E1, xi2 along A2).
    beta : float
        Rotation of the principal axes about A3 from (A1, A2) [rad].
    I_B1, I_B2 : float
        Principal second moments ``int (xi . B1)^2`` (bending with displacement along B1, near the
        out-of-plane direction) and ``int (xi . B2)^2`` [m^4].
    D : float
        St Venant torsional rigidity (eq. 28 of the rectangle w x h) [N m^2].
    """

    A: float
    I11: float
    I22: float
    I12: float
    beta: float
    I_B1: float
    I_B2: float
    D: float


def _section_arrays(w, h, skew, G):
    """Vectorised :func:`skewed_section`: arrays ``A, I11, I22, I12, beta, I_B1, I_B2, D``."""
    w, h, skew = (np.asarray(v, dtype=float) for v in (w, h, skew))
    t = np.tan(skew)
    A = w * h
    I11 = w * h**3 / 12.0
    I22 = h * w**3 / 12.0 + t * t * I11
    I12 = t * I11
    diff = I11 - I22
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.where(I12 == 0.0, 0.0, 0.5 * np.arctan(2.0 * I12 / diff))
    c, s = np.cos(beta), np.sin(beta)
    I_B1 = c * c * I11 + 2.0 * s * c * I12 + s * s * I22
    I_B2 = s * s * I11 - 2.0 * s * c * I12 + c * c * I22
    a, b = np.minimum(w, h), np.maximum(w, h)
    D = G * b * a**3 * (1.0 / 3.0 - 0.21 * (a / b) * (1.0 - a**4 / (12.0 * b**4)))
    return A, I11, I22, I12, beta, I_B1, I_B2, D


def skewed_section(width: float, thickness: float, skew: float, shear_modulus: float
                   ) -> SkewedSection:
    """Section properties of a parallelogram section of width w, thickness h and skew s.

    Parameters
    ----------
    width, thickness : float
        w (parallel to the die) and h [m].
    skew : float
        Sidewall skew angle s [rad].
    shear_modulus : float
        G [Pa], for the torsional rigidity.

    Returns
    -------
    SkewedSection
        Exact second moments; the torsional rigidity is that of the rectangle (w, h)
        (eq. 28, :func:`reduced_order.design.torsional_rigidity`).
    """
    A, I11, I22, I12, beta, IB1, IB2, _ = _section_arrays(width, thickness, skew, shear_modulus)
    return SkewedSection(A=float(A), I11=float(I11), I22=float(I22), I12=float(I12),
                         beta=float(beta), I_B1=float(IB1), I_B2=float(IB2),
                         D=torsional_rigidity(shear_modulus, width, thickness))


@dataclass(frozen=True)
class TetherGeometry:
    """One tether of an imperfect device: dimensions, frames and section.

    Attributes
    ----------
    index : int
        1 ... 4.
    length, width, thickness : float
        L_j, w_j, h_j [m].
    azimuth : float
        Angle of the radial direction A3 about E1 from E3 [rad] (nominal (j - 1) 90 deg).
    skew : float
        Sidewall skew [rad].
    frame : ndarray, shape (3, 3)
        Rows A1, A2, A3 in die axes (eq. 2, turned by the angle deviation).
    principal_frame : ndarray, shape (3, 3)
        Rows B1, B2, B3 = A3: the section's principal axes.
    attachment : ndarray, shape (3,)
        ``P_j = R A3`` [m].
    section : SkewedSection
        Section properties.
    """

    index: int
    length: float
    width: float
    thickness: float
    azimuth: float
    skew: float
    frame: np.ndarray = field(repr=False)
    principal_frame: np.ndarray = field(repr=False)
    attachment: np.ndarray = field(repr=False)
    section: SkewedSection = field(repr=False)


def _frames(azimuth: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tether frames A (rows A1, A2, A3) and principal frames B, shape (..., 3, 3)."""
    ca, sa = np.cos(azimuth), np.sin(azimuth)
    z, o = np.zeros_like(ca), np.ones_like(ca)
    A1 = np.stack([o, z, z], axis=-1)
    A2 = np.stack([z, ca, sa], axis=-1)
    A3 = np.stack([z, -sa, ca], axis=-1)
    cb, sb = np.cos(beta)[..., None], np.sin(beta)[..., None]
    B1 = cb * A1 + sb * A2
    B2 = -sb * A1 + cb * A2
    return np.stack([A1, A2, A3], axis=-2), np.stack([B1, B2, A3], axis=-2)


class _TetherArrays:
    """Tether properties of a batch of devices as arrays of shape (n_devices, 4).

    Attributes hold the two bending planes (1: displacement along B1, 2: along B2), extension and
    torsion, and the maps ``T`` (n, 4, 6, 6) from the rotor dofs to each tether's tip coordinates
    ``(U_B1, Delta_B1, U_B2, Delta_B2, U_B3, psi)``.
    """

    def __init__(self, design: Design, dev: dict[str, np.ndarray]) -> None:
        d = design
        shape = np.broadcast(*[np.asarray(dev[k]) for k in DEVIATION_FIELDS]).shape
        if len(shape) != 2 or shape[1] != 4:
            raise ValueError(f"deviation arrays must have shape (n, 4), got {shape}")
        get = {k: np.broadcast_to(np.asarray(dev[k], dtype=float), shape) for k in DEVIATION_FIELDS}
        self.L = d.tether_length + get["length"]
        self.w = d.tether_width + get["width"]
        self.h = d.thickness + get["thickness"]
        self.skew = get["skew"].copy()
        self.azimuth = _NOMINAL_ANGLE + get["angle"]
        for name, arr in (("length", self.L), ("width", self.w), ("thickness", self.h)):
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
                raise ValueError(f"tether {name} must stay positive after the deviations")
        if np.any(self.L >= d.attach_radius):
            raise ValueError("tether length must stay shorter than attach_radius "
                             "(anchor radius > 0)")
        if np.any(np.abs(self.skew) >= 0.25 * np.pi):
            raise ValueError("tether skew must be smaller than 45 deg")
        E, G, rho, K = d.youngs_modulus, d.shear_modulus, d.density, d.shear_factor
        A, I11, I22, I12, beta, IB1, IB2, D = _section_arrays(self.w, self.h, self.skew, G)
        self.A, self.I11, self.I22, self.I12, self.beta = A, I11, I22, I12, beta
        self.EI1, self.EI2 = E * IB1, E * IB2
        self.rhoI1, self.rhoI2 = rho * IB1, rho * IB2
        self.KGA = K * G * A
        self.lam = rho * A
        self.EA = E * A
        self.D = D
        self.rho_Ip = rho * (I11 + I22)
        self.rho, self.E = rho, E
        self.frame, self.principal = _frames(self.azimuth, beta)
        P = d.attach_radius * self.frame[..., 2, :]
        self.P = P
        B1, B2, B3 = (self.principal[..., i, :] for i in range(3))
        n = shape[0]
        T = np.zeros((n, 4, 6, 6))
        T[..., 0, :3], T[..., 0, 3:] = B1, np.cross(P, B1)
        T[..., 1, 3:] = -B2
        T[..., 2, :3], T[..., 2, 3:] = B2, np.cross(P, B2)
        T[..., 3, 3:] = B1
        T[..., 4, :3], T[..., 4, 3:] = B3, np.cross(P, B3)
        T[..., 5, 3:] = B3
        self.T = T
        self.n = n

    def take(self, idx: np.ndarray) -> "_TetherArrays":
        """The sub-batch ``idx`` (a shallow copy with every per-device array sliced)."""
        new = object.__new__(_TetherArrays)
        for k, v in self.__dict__.items():
            new.__dict__[k] = v[idx] if isinstance(v, np.ndarray) and v.ndim >= 1 else v
        new.n = len(np.arange(self.n)[idx])
        return new

    def local_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """Tip dynamic stiffness of every tether in its tip coordinates, shape (n, 4, 6, 6).

        ``omega`` has shape (n,) [rad/s]. Units mix N/m, N, N m/rad like the coordinates.
        """
        w = np.broadcast_to(np.asarray(omega, dtype=float)[:, None], self.L.shape)
        K = np.zeros(self.L.shape + (6, 6))
        K[..., 0:2, 0:2] = _timoshenko_tip(w, self.EI1, self.KGA, self.lam, self.rhoI1, self.L)
        K[..., 2:4, 2:4] = _timoshenko_tip(w, self.EI2, self.KGA, self.lam, self.rhoI2, self.L)
        K[..., 4, 4] = _rod_tip(w * np.sqrt(self.rho / self.E), self.EA, self.L)
        K[..., 5, 5] = _rod_tip(w * np.sqrt(self.rho_Ip / self.D), self.D, self.L)
        return K

    def dynamic_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """``K(omega) = sum_j T_j^T K_j T_j``, shape (n, 6, 6), dofs :data:`DOF_NAMES`."""
        Kl = self.local_stiffness(omega)
        return np.einsum("njai,njab,njbk->nik", self.T, Kl, self.T)

    def static_stiffness(self) -> np.ndarray:
        """Closed-form static stiffness ``K(0)``, shape (n, 6, 6).

        Per bending plane the inverse of the clamped Timoshenko cantilever's tip flexibility
        ``[[L^3/(3 EI) + L/KGA, -L^2/(2 EI)], [-L^2/(2 EI), L/EI]]`` (as
        :meth:`reduced_order.modes.Family.static_stiffness`); ``EA / L`` and ``D / L``.
        """
        L = self.L
        Kl = np.zeros(L.shape + (6, 6))
        for sl, EI in ((slice(0, 2), self.EI1), (slice(2, 4), self.EI2)):
            flex = np.empty(L.shape + (2, 2))
            flex[..., 0, 0] = L**3 / (3.0 * EI) + L / self.KGA
            flex[..., 0, 1] = flex[..., 1, 0] = -L**2 / (2.0 * EI)
            flex[..., 1, 1] = L / EI
            Kl[..., sl, sl] = np.linalg.inv(flex)
        Kl[..., 4, 4] = self.EA / L
        Kl[..., 5, 5] = self.D / L
        return np.einsum("njai,njab,njbk->nik", self.T, Kl, self.T)

    def first_pole_lower_bound(self) -> np.ndarray:
        """A lower bound of each device's lowest clamped-clamped tether frequency [rad/s].

        Half the smallest Euler-Bernoulli bending estimate ``4.73^2 / L^2 sqrt(EI / lam)``
        (shear and rotary inertia lower it by well under a factor 2 for these slender tethers),
        and the exact torsion and extension poles ``pi c / L``.
        """
        eb = 4.730040745**2 / self.L**2 * np.sqrt(np.minimum(self.EI1, self.EI2) / self.lam)
        tor = np.pi / self.L * np.sqrt(self.D / self.rho_Ip)
        ax = np.pi / self.L * np.sqrt(self.E / self.rho)
        return np.min(np.minimum(0.5 * eb, np.minimum(tor, ax)), axis=1)


def _timoshenko_tip(omega, EI, KGA, lam, rhoI, L) -> np.ndarray:
    """Exact 2 x 2 tip dynamic stiffness of clamped Timoshenko beams, elementwise over arrays.

    Same formulas as :func:`reduced_order.tether.tip_dynamic_stiffness` (``[n(L), m(L)] = K
    [U(L), Delta(L)]``, ``n = KGA (Delta + U')``, ``m = EI Delta'``), with the properties given as
    arrays broadcast against ``omega``.
    """
    t = beam_basis(omega, BeamProps(EI=EI, KGA=KGA, lam=lam, rhoI=rhoI, L=L), L)
    P = np.stack([t["U"], t["D"]], axis=-2)
    F = np.stack([KGA[..., None] * (t["D"] + t["dU"]), EI[..., None] * t["dD"]], axis=-2)
    return F @ np.linalg.inv(P)


def _rod_tip(k: np.ndarray, rigidity: np.ndarray, L: np.ndarray) -> np.ndarray:
    """``rigidity k cot(k L)``: exact tip stiffness of a clamped rod (extension or torsion)."""
    kL = k * L
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(kL) > 1e-6, rigidity / L * kL / np.tan(kL),
                        rigidity / L * (1.0 - kL**2 / 3.0))


def _deviation_arrays(deviations: Sequence[TetherDeviation]) -> dict[str, np.ndarray]:
    return {k: np.array([[getattr(t, k) for t in deviations]], dtype=float)
            for k in DEVIATION_FIELDS}


@dataclass(frozen=True)
class CoupledMode:
    """One natural mode of the six-dof rotor on its four tethers.

    Attributes
    ----------
    index : int
        1, 2, ... in ascending frequency.
    omega : float
        Natural circular frequency [rad/s].
    vector : ndarray, shape (6,)
        Rotor motion (dofs :data:`DOF_NAMES`), scaled so that its dominant entry is +1 (all zero
        for a tether mode with the rotor at rest).
    energy_fractions : ndarray, shape (6,)
        Share of each dof in the rotor's kinetic energy ``M_ii v_i^2 / sum`` [1].
    """

    index: int
    omega: float
    vector: np.ndarray = field(repr=False)
    energy_fractions: np.ndarray = field(repr=False)

    @property
    def frequency_hz(self) -> float:
        """Natural frequency [Hz]."""
        return self.omega / (2.0 * np.pi)

    @property
    def dominant(self) -> str:
        """Name of the dof with the largest kinetic-energy share (``"none"``: rotor at rest)."""
        if not np.any(self.energy_fractions):
            return "none"
        return DOF_NAMES[int(np.argmax(self.energy_fractions))]

    @property
    def tilt_axis_deg(self) -> float:
        """Angle of the tilt axis ``(theta2, theta3)`` from E2 towards E3, in (-90, 90] [deg]."""
        return _axis_angle_deg(self.vector[4], self.vector[5])

    @property
    def label(self) -> str:
        """Dominant motion in words: drive, tilt (with its axis), bounce, in-plane translation."""
        f = self.energy_fractions
        if not np.any(f):
            return "tether mode (rotor at rest)"
        groups = {"drive": f[3], "tilt": f[4] + f[5], "bounce": f[0], "in-plane": f[1] + f[2]}
        name = max(groups, key=groups.get)
        share = groups[name]
        if name == "tilt":
            text = f"tilt, axis {self.tilt_axis_deg:+.2f} deg from E2"
        elif name == "in-plane":
            text = f"in-plane translation, {_axis_angle_deg(self.vector[1], self.vector[2]):+.1f}" \
                   " deg from E2"
        else:
            text = {"drive": "drive (rotation about E1)", "bounce": "bounce (translation E1)"}[name]
        return text if share > 0.999 else f"{text} ({100 * share:.1f} %)"

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {"index": self.index, "frequency_hz": self.frequency_hz, "dominant": self.dominant,
                "label": self.label,
                "energy_fractions": dict(zip(DOF_NAMES, map(float, self.energy_fractions))),
                "vector": dict(zip(DOF_NAMES, map(float, self.vector)))}


def _axis_angle_deg(a: float, b: float) -> float:
    """Angle of the line through (a, b) from the first axis, folded into (-90, 90] degrees."""
    ang = math.degrees(math.atan2(b, a))
    while ang <= -90.0:
        ang += 180.0
    while ang > 90.0:
        ang -= 180.0
    return ang


class ImperfectDevice:
    """A rigid six-dof rotor on four tethers that may each deviate from the design.

    Parameters
    ----------
    design : Design
        The nominal device (rotor, material, nominal tethers).
    deviations : sequence of 4 TetherDeviation, optional
        Deviations of tethers 1 ... 4 (default: none: the symmetric device).
    extra_stiffness : array_like, shape (6, 6), optional
        A frequency-independent symmetric stiffness added on the rotor dofs (e.g. the electrostatic
        stiffness of :func:`reduced_order.electrostatics.electrostatic_stiffness`, key ``"K6"``)
        [N/m, N, N m/rad].

    Notes
    -----
    See the module docstring for the model and its assumptions.
    """

    def __init__(self, design: Design, deviations: Sequence[TetherDeviation] | None = None,
                 extra_stiffness: np.ndarray | None = None) -> None:
        if deviations is None:
            deviations = (TetherDeviation(),) * 4
        deviations = tuple(deviations)
        if len(deviations) != 4 or not all(isinstance(t, TetherDeviation) for t in deviations):
            raise ValueError("deviations must be a sequence of four TetherDeviation")
        self.design = design
        self.deviations: tuple[TetherDeviation, ...] = deviations
        self._arrays = _TetherArrays(design, _deviation_arrays(deviations))
        r = design.rotor_mass_properties
        self.mass_matrix = np.diag([r.mass, r.mass, r.mass, r.J1, r.J2, r.J3])
        self._scale = 1.0 / np.sqrt(np.diag(self.mass_matrix))
        if extra_stiffness is None:
            self.extra_stiffness = np.zeros((6, 6))
        else:
            Ke = np.asarray(extra_stiffness, dtype=float)
            if Ke.shape != (6, 6) or not np.all(np.isfinite(Ke)):
                raise ValueError("extra_stiffness must be a finite 6 x 6 matrix")
            self.extra_stiffness = 0.5 * (Ke + Ke.T)
        self._poles_cache: tuple[float, np.ndarray] | None = None
        self._modes_cache: dict[int, list[CoupledMode]] = {}

    # ------------------------------------------------------------------ description
    @property
    def tethers(self) -> list[TetherGeometry]:
        """The four tethers' geometry, frames and sections."""
        a, out = self._arrays, []
        for j in range(4):
            sec = SkewedSection(A=a.A[0, j], I11=a.I11[0, j], I22=a.I22[0, j], I12=a.I12[0, j],
                                beta=a.beta[0, j], I_B1=a.EI1[0, j] / a.E, I_B2=a.EI2[0, j] / a.E,
                                D=a.D[0, j])
            out.append(TetherGeometry(j + 1, a.L[0, j], a.w[0, j], a.h[0, j], a.azimuth[0, j],
                                      a.skew[0, j], a.frame[0, j], a.principal[0, j], a.P[0, j],
                                      sec))
        return out

    @property
    def is_symmetric(self) -> bool:
        """True when no tether deviates and there is no extra stiffness."""
        return all(t.is_zero() for t in self.deviations) and not np.any(self.extra_stiffness)

    # ------------------------------------------------------------------ dynamic stiffness
    def dynamic_stiffness(self, omega: float) -> np.ndarray:
        """The tethers' (plus the extra) dynamic stiffness on the rotor dofs, shape (6, 6).

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].
        """
        K = self._arrays.dynamic_stiffness(np.array([float(omega)]))[0]
        return 0.5 * (K + K.T) + self.extra_stiffness

    def dynamic_matrix(self, omega: float) -> np.ndarray:
        """``K(omega) - omega^2 M_R``: zero determinant at the natural frequencies, (6, 6)."""
        return self.dynamic_stiffness(omega) - omega**2 * self.mass_matrix

    def _scaled_eig(self, omega: float) -> tuple[np.ndarray, np.ndarray]:
        s = self._scale
        return np.linalg.eigh(self.dynamic_matrix(omega) * np.outer(s, s))

    def _sorted_eigenvalue(self, omega: float, i: int) -> float:
        s = self._scale
        return float(np.linalg.eigvalsh(self.dynamic_matrix(omega) * np.outer(s, s))[i])

    def _negative_count(self, omega: float) -> int:
        s = self._scale
        return int(np.sum(np.linalg.eigvalsh(self.dynamic_matrix(omega) * np.outer(s, s)) < 0.0))

    # ------------------------------------------------------------------ Wittrick-Williams
    def poles(self, omega_max: float) -> np.ndarray:
        """Clamped-clamped frequencies of the four tethers up to ``omega_max`` [rad/s].

        Each tether contributes the clamped-clamped spectra of its two bending planes
        (:meth:`reduced_order.modes.Family.poles`), of torsion and of extension; the result is
        sorted, with repetitions (identical tethers share poles).
        """
        if self._poles_cache is not None and self._poles_cache[0] >= omega_max:
            p = self._poles_cache[1]
            return p[p <= omega_max]
        a = self._arrays
        out: list[float] = []
        for j in range(4):
            for EI, rhoI in ((a.EI1[0, j], a.rhoI1[0, j]), (a.EI2[0, j], a.rhoI2[0, j])):
                beam = BeamProps(float(EI), float(a.KGA[0, j]), float(a.lam[0, j]), float(rhoI),
                                 float(a.L[0, j]))
                fam = Family("clamped", beam, 1, (1.0, 0.0), 1.0)
                count = 2
                while True:
                    p = fam.poles(count)
                    if p[-1] > omega_max:
                        break
                    count *= 2
                out += [float(x) for x in p if x <= omega_max]
            for c in (np.sqrt(a.D[0, j] / a.rho_Ip[0, j]), np.sqrt(a.E / a.rho)):
                first = np.pi * c / a.L[0, j]
                out += [n * first for n in range(1, int(omega_max // first) + 1)]
        p = np.sort(np.asarray(out))
        self._poles_cache = (omega_max, p)
        return p

    def count(self, omega: float) -> int:
        """Wittrick-Williams count: the number of natural frequencies below ``omega``.

        ``N = sum_j J0_j(omega) + s{K(omega) - omega^2 M_R}``; undefined exactly on a pole.
        """
        return int(np.sum(self.poles(omega) < omega)) + self._negative_count(omega)

    def static_stiffness(self) -> np.ndarray:
        """Closed-form static stiffness ``K(0)`` of the tethers plus the extra stiffness, (6, 6)."""
        K = self._arrays.static_stiffness()[0]
        return 0.5 * (K + K.T) + self.extra_stiffness

    def _check_stable(self) -> None:
        s = self._scale
        if np.linalg.eigvalsh(self.static_stiffness() * np.outer(s, s))[0] <= 0.0:
            raise ValueError("the device is statically unstable: the extra (electrostatic) "
                             "stiffness makes the suspension indefinite (pull-in)")

    def _quasi_static_roots(self, a: float) -> list[tuple[float, np.ndarray]]:
        """Modes below ``a``, far below every pole: eigenpairs of ``(K(0), M_R)``.

        The exact tip basis loses accuracy by cancellation below ~1e-4 of the first pole; there
        the tethers' own inertia changes a frequency by less than ``(a / pole)^2`` relative.
        """
        s = self._scale
        lam, V = np.linalg.eigh(self.static_stiffness() * np.outer(s, s))
        return [(math.sqrt(l), V[:, i]) for i, l in enumerate(lam) if math.sqrt(l) < a]

    def natural_frequencies(self, n_modes: int = 6) -> np.ndarray:
        """The lowest ``n_modes`` natural circular frequencies [rad/s], with multiplicity.

        Parameters
        ----------
        n_modes : int
            Number of frequencies (>= 1).
        """
        return np.array([m.omega for m in self.modes(n_modes)])

    def modes(self, n_modes: int = 6) -> list[CoupledMode]:
        """The lowest ``n_modes`` natural modes (Wittrick-Williams, module docstring).

        Parameters
        ----------
        n_modes : int
            Number of modes (>= 1).

        Returns
        -------
        list of CoupledMode
            Ascending frequency; each with its rotor motion vector.
        """
        if not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
            raise ValueError(f"n_modes must be a positive integer, got {n_modes!r}")
        for k, cached in self._modes_cache.items():
            if k >= n_modes:
                return cached[:n_modes]
        first = float(self._arrays.first_pole_lower_bound()[0])
        omega_max = 4.0 * first
        found: list[tuple[float, np.ndarray | None]] = []
        self._check_stable()
        # first interval: quasi-static below 1e-4 of the first pole, then the exact basis
        a = 1e-4 * first
        low = self._quasi_static_roots(a)
        found += low
        na = self._negative_count(a)
        if na != len(low):
            raise RuntimeError(f"{na} modes below {a:.4g} rad/s, {len(low)} quasi-static")
        while len(found) < n_modes:
            poles = self.poles(omega_max)
            edges = poles[poles > a]
            if edges.size == 0 or edges[0] >= 0.5 * omega_max:
                omega_max *= 2.0
                continue
            hi = float(edges[0])
            b = max(hi * (1.0 - _POLE_EPS), a)
            nb = self._negative_count(b)
            roots = [(brentq(self._sorted_eigenvalue, a, b, args=(i,), xtol=1e-15 * b,
                             rtol=4 * np.finfo(float).eps, maxiter=200), i)
                     for i in range(na, nb)] if b > a else []
            found += self._vectors(roots)
            # roots at the pole (tether modes with the rotor at rest): the jump of the count
            # across it, N(hi (1 + eps)) - N(hi (1 - eps)), with any poles in that window
            a = hi * (1.0 + _POLE_EPS)
            na = self._negative_count(a)
            jump = int(np.sum((poles > b) & (poles < a))) + na - nb
            found += [(hi, None)] * max(0, jump)
        found.sort(key=lambda p: p[0])
        modes = []
        for k, (w, v) in enumerate(found[:n_modes]):
            if v is None:
                vec, frac = np.zeros(6), np.zeros(6)
            else:
                vs = v
                frac = vs**2 / np.sum(vs**2)
                vec = vs * self._scale
                vec = vec / vec[int(np.argmax(frac))]
            modes.append(CoupledMode(k + 1, float(w), vec, frac))
        self._modes_cache[n_modes] = modes
        return modes

    def _vectors(self, roots: list[tuple[float, int]]) -> list[tuple[float, np.ndarray]]:
        """Mass-scaled null vectors of roots found on their sorted eigenvalues ``i``.

        Roots closer than 1e-9 (relative) form a cluster, degenerate to the precision of the
        dynamic matrix: their vectors are taken together from one eigen-decomposition at the
        cluster's mean frequency, so that they are orthogonal (for a degenerate pair the axes are
        otherwise arbitrary).
        """
        out: list[tuple[float, np.ndarray]] = []
        k = 0
        while k < len(roots):
            m = k + 1
            while m < len(roots) and roots[m][0] - roots[m - 1][0] < 1e-9 * roots[m][0]:
                m += 1
            cluster = roots[k:m]
            _, V = self._scaled_eig(float(np.mean([w for w, _ in cluster])))
            out += [(w, V[:, i]) for w, i in cluster]
            k = m
        return out

    def condensed_dynamic_matrix(self, omega: float) -> np.ndarray:
        """``K(omega) - omega^2 M_R`` condensed onto the ROM coordinates, shape (4, 4).

        The in-plane translations x2, x3 are eliminated exactly at ``omega`` (dynamic
        condensation, a Schur complement); the rows and columns are :data:`ROM_COORDINATES`.
        """
        return _condense(self.dynamic_matrix(omega)[None])[0]


def _condense(D: np.ndarray) -> np.ndarray:
    """Schur complement of the (x2, x3) block of a batch of 6 x 6 dynamic matrices, (n, 4, 4)."""
    r, c = list(ROM_INDEX), list(_CONDENSED)
    Drr = D[:, r][:, :, r]
    Drc = D[:, r][:, :, c]
    Dcc = D[:, c][:, :, c]
    out = Drr - Drc @ np.linalg.solve(Dcc, np.swapaxes(Drc, 1, 2))
    return 0.5 * (out + np.swapaxes(out, 1, 2))


# ---------------------------------------------------------------------- reduced model


@lru_cache(maxsize=32)
def nominal_coupling(design: Design) -> dict[str, float]:
    """Gyroscopic coupling and modal data of the symmetric design (cached).

    Returns
    -------
    dict
        ``g`` [kg m^2] (from the modal fields, :mod:`reduced_order.coupling`), the nominal modal
        masses ``M`` (4,) and frequencies ``omega`` (4,) of (drive, tilt, tilt, bounce), and ``Q``
        (4,). Imperfections change ``g`` only at first order in the deviations (relative 1e-3 for
        a 1 % deviation); it is taken from the symmetric design.
    """
    from .rom import ModalModel

    mm = ModalModel.from_design(design)
    return {"g": float(mm.g), "g23": float(mm.g23), "M": tuple(map(float, mm.mass)),
            "omega": tuple(map(float, 2 * np.pi * mm.natural_frequencies_hz)),
            "Q": (design.Q_drive, design.Q_tilt, design.Q_tilt, design.Q_bounce)}


def _damping(design: Design) -> np.ndarray:
    """Modal damping ``diag(omega_i M_i / Q_i)`` of the nominal modes, ROM order (4, 4)."""
    nc = nominal_coupling(design)
    return np.diag(np.array(nc["omega"]) * np.array(nc["M"]) / np.array(nc["Q"]))


def reduced_matrices(device: ImperfectDevice, omega_ref: float | None = None,
                     rel_step: float = 2e-3) -> dict:
    """Mass and stiffness matrices of the reduced-order model of an imperfect device.

    The exact dynamic matrix is condensed onto the ROM coordinates ``(theta_1, theta_2, theta_3,
    x_1)`` (unit rotor motion, as :class:`reduced_order.rom.ModalModel`) at the reference frequency
    (the in-plane translations are eliminated exactly), then linearised in ``omega^2``:

        M = -d D_red / d omega^2 (omega_ref),   K = D_red(omega_ref) + omega_ref^2 M,

    so that ``K - omega^2 M`` equals the exact condensed dynamic matrix at ``omega_ref`` and agrees
    with it to first order around it. ``M`` is the rotor's inertia plus the tethers' kinetic
    energy of their exact shapes at ``omega_ref`` (for a symmetric device, the modal mass of
    :mod:`reduced_order.modes` when ``omega_ref`` is the mode's frequency).

    Accuracy: the error of ``K - omega^2 M`` is second order in ``omega^2 - omega_ref^2``; with
    tethers much lighter than the rotor and all operating modes far below the first tether pole
    (~1.2 MHz) it is ~1e-6 relative on the bounce entries at 25 kHz for ``omega_ref`` at the drive
    frequency (``tests/test_imperfect.py`` measures the diagonal against ``ModalModel`` and the
    reduced model's frequencies against the exact coupled ones).

    Parameters
    ----------
    device : ImperfectDevice
        The device.
    omega_ref : float, optional
        Reference circular frequency [rad/s]; default: the device's drive frequency (the
        operating frequency, where quadrature and Coriolis forces act).
    rel_step : float
        Relative step in ``omega^2`` of the fourth-order central difference for ``M``.

    Returns
    -------
    dict
        ``coordinates``; ``omega_ref`` [rad/s]; ``M``, ``K`` (4, 4)
        [kg m^2 ... kg, N m/rad ... N/m];
        ``C`` (4, 4): modal damping ``omega_i M_i / Q_i`` of the nominal modes (diagonal);
        ``D_ref``: the exact condensed dynamic matrix at ``omega_ref``; ``g``: the nominal
        gyroscopic coupling [kg m^2].
    """
    if omega_ref is None:
        omega_ref = analyse_frequencies(device)["drive"]
    w2 = float(omega_ref) ** 2
    if not math.isfinite(w2) or w2 <= 0.0:
        raise ValueError(f"omega_ref must be a positive frequency, got {omega_ref!r}")
    h = rel_step * w2
    Ds = {k: device.condensed_dynamic_matrix(math.sqrt(w2 + k * h)) for k in (-2, -1, 0, 1, 2)}
    dD = (Ds[-2] - 8.0 * Ds[-1] + 8.0 * Ds[1] - Ds[2]) / (12.0 * h)
    M = -0.5 * (dD + dD.T)
    K = Ds[0] + w2 * M
    K = 0.5 * (K + K.T)
    return {"coordinates": ROM_COORDINATES, "omega_ref": float(omega_ref), "M": M, "K": K,
            "C": _damping(device.design), "D_ref": Ds[0],
            "g": nominal_coupling(device.design)["g"]}


def sense_metrics(Z: np.ndarray, g: float, omega: np.ndarray) -> dict[str, np.ndarray]:
    """Quadrature and cross-axis figures from the complex dynamic matrix at the drive frequency.

    The drive is held at ``theta_1 = a e^{i omega t}``; the sense coordinates
    ``s = (theta_2, theta_3, x_1)`` respond to the rate ``Omega`` through the Coriolis terms of
    the ROM (``+g W3 theta1'`` in the theta_2 equation, ``-g W2 theta1'`` in theta_3) and to the
    drive through the coupling column ``Z_s1`` (quadrature). With ``r = Z_ss^-1 f``:

    * the theta_2 channel measures W3: direct response ``S = r(W3)``, cross response
      ``r(W2)``, quadrature ``r_q``;
    * the theta_3 channel measures W2: direct ``r(W2)``, cross ``r(W3)``.

    ``cross_axis`` is the in-phase (with the direct response) part of ``cross / direct``: the
    indicated rate per unit rate about the other in-plane axis [1]. ``quadrature_rate`` is
    ``Re(i r_q / S)``: the rate amplitude whose Coriolis torque equals the quadrature torque, in
    quadrature with it [rad/s] (``~ K_21 / (g omega)`` on theta_2, ``-K_31 / (g omega)`` on
    theta_3); ``zero_rate_output`` is ``Re(r_q / S)``, its in-phase leak [rad/s].

    Parameters
    ----------
    Z : ndarray, shape (..., 4, 4), complex
        ``K - omega^2 M + i omega C`` in ROM coordinates (theta_1, theta_2, theta_3, x_1).
    g : float
        Gyroscopic coupling [kg m^2].
    omega : array_like, shape (...)
        Drive circular frequency [rad/s].

    Returns
    -------
    dict
        Arrays of shape (..., 2) for the (theta_2, theta_3) channels: ``cross_axis``,
        ``quadrature_rate``, ``zero_rate_output``, and ``scale_factor`` [rad per rad/s per rad of
        drive] (the complex direct response).
    """
    Z = np.asarray(Z, dtype=complex)
    omega = np.asarray(omega, dtype=float)
    Zss = Z[..., 1:, 1:]
    Zs1 = Z[..., 1:, 0]
    iwg = 1j * omega * g
    zeros = np.zeros(Z.shape[:-2])
    f_w3 = np.stack([-iwg * np.ones_like(zeros), zeros, zeros], axis=-1)
    f_w2 = np.stack([zeros, iwg * np.ones_like(zeros), zeros], axis=-1)
    F = np.stack([f_w3, f_w2, -Zs1], axis=-1)  # (..., 3, 3): columns W3, W2, quadrature
    R = np.linalg.solve(Zss, F)
    r3, r2, rq = R[..., :, 0], R[..., :, 1], R[..., :, 2]
    direct = np.stack([r3[..., 0], r2[..., 1]], axis=-1)
    cross = np.stack([r2[..., 0], r3[..., 1]], axis=-1)
    quad = np.stack([rq[..., 0], rq[..., 1]], axis=-1)
    return {"cross_axis": np.real(cross / direct), "cross_axis_abs": np.abs(cross / direct),
            "quadrature_rate": np.real(1j * quad / direct),
            "zero_rate_output": np.real(quad / direct), "scale_factor": direct}


# ---------------------------------------------------------------------- coupled analysis


def _identify(modes: Sequence[CoupledMode]) -> dict[str, int]:
    """Indices (into ``modes``) of the drive, the two tilt and the bounce modes.

    Greedy on the kinetic-energy shares: the drive has the largest theta1 share, the tilt pair the
    two largest theta2 + theta3 shares among the rest, the bounce the largest x1 share.
    """
    F = np.array([m.energy_fractions for m in modes])
    left = set(range(len(modes)))
    out: dict[str, int] = {}
    tilt = F[:, 4] + F[:, 5]
    for key, score in (("drive", F[:, 3]), ("tilt", tilt), ("tilt_2", tilt), ("bounce", F[:, 0])):
        cand = sorted(left, key=lambda i: -score[i])
        if not cand:
            break
        out[key] = cand[0]
        left.discard(cand[0])
    if "tilt" in out and "tilt_2" in out:
        lo, hi = sorted((out["tilt"], out["tilt_2"]), key=lambda i: modes[i].omega)
        out["tilt_low"], out["tilt_high"] = lo, hi
    return out


def analyse_frequencies(device: ImperfectDevice, n_modes: int = 6) -> dict[str, float]:
    """Circular frequencies of the drive, the two tilt and the bounce modes [rad/s]."""
    modes = device.modes(n_modes)
    ids = _identify(modes)
    return {"drive": modes[ids["drive"]].omega, "tilt_low": modes[ids["tilt_low"]].omega,
            "tilt_high": modes[ids["tilt_high"]].omega, "bounce": modes[ids["bounce"]].omega}


@dataclass(frozen=True)
class CoupledAnalysis:
    """Coupled modes and imperfection figures of one device.

    Attributes
    ----------
    modes : list of CoupledMode
        The lowest natural modes.
    drive_hz, tilt_low_hz, tilt_high_hz, bounce_hz : float
        Frequencies of the identified modes [Hz].
    tilt_split_hz : float
        ``tilt_high_hz - tilt_low_hz`` [Hz].
    tilt_axis_deg : float
        Principal-axis angle of the tilt pair: the axis of the lower tilt mode in the
        theta2-theta3 plane, from E2 towards E3, in (-90, 90] [deg]; NaN when the pair is
        degenerate to numerical precision (split below 1e-9 of the tilt frequency).
    drive_tilt_coupling : tuple of float
        ``(K_12, K_13)``: off-diagonal entries theta1-theta2 and theta1-theta3 of the exact
        condensed dynamic stiffness at the drive frequency [N m/rad].
    quadrature_rate : tuple of float
        Equivalent quadrature rate of the theta_2 and theta_3 channels [rad/s]
        (:func:`sense_metrics`; ``~ (K_12 / (g w_D), -K_13 / (g w_D))``).
    cross_axis : tuple of float
        Cross-axis sensitivity of the theta_2 (W3-measuring) and theta_3 (W2-measuring) channels
        [1], from the reduced model at the drive frequency (:func:`sense_metrics`).
    zero_rate_output : tuple of float
        In-phase leak of the quadrature [rad/s].
    g : float
        Gyroscopic coupling used [kg m^2].
    """

    modes: list[CoupledMode]
    drive_hz: float
    tilt_low_hz: float
    tilt_high_hz: float
    bounce_hz: float
    tilt_split_hz: float
    tilt_axis_deg: float
    drive_tilt_coupling: tuple[float, float]
    quadrature_rate: tuple[float, float]
    cross_axis: tuple[float, float]
    zero_rate_output: tuple[float, float]
    g: float

    def to_dict(self) -> dict:
        """JSON-ready dictionary (SI units; deg/s copies of the rates)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "modes"}
        out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()}
        out["quadrature_rate_deg_s"] = [math.degrees(v) for v in self.quadrature_rate]
        out["modes"] = [m.to_dict() for m in self.modes]
        return out


def analyse(device: ImperfectDevice, n_modes: int = 6) -> CoupledAnalysis:
    """Coupled modes, tilt split and axes, drive-tilt coupling, quadrature and cross-axis.

    Parameters
    ----------
    device : ImperfectDevice
        The device.
    n_modes : int
        Number of modes to compute (>= 4; the first six are the rotor's rigid-body modes).

    Returns
    -------
    CoupledAnalysis
    """
    if n_modes < 4:
        raise ValueError(f"n_modes must be at least 4 (drive, two tilt, bounce), got {n_modes!r}")
    modes = device.modes(n_modes)
    ids = _identify(modes)
    md, lo, hi, mb = (modes[ids[k]] for k in ("drive", "tilt_low", "tilt_high", "bounce"))
    split = hi.frequency_hz - lo.frequency_hz
    axis = lo.tilt_axis_deg if split > 1e-9 * lo.frequency_hz else float("nan")
    wD = md.omega
    Dc = device.condensed_dynamic_matrix(wD)
    nc = nominal_coupling(device.design)
    Z = Dc + 1j * wD * _damping(device.design)
    sm = sense_metrics(Z, nc["g"], np.asarray(wD))
    pair = lambda a: (float(a[0]), float(a[1]))  # noqa: E731
    return CoupledAnalysis(
        modes=modes, drive_hz=md.frequency_hz, tilt_low_hz=lo.frequency_hz,
        tilt_high_hz=hi.frequency_hz, bounce_hz=mb.frequency_hz, tilt_split_hz=split,
        tilt_axis_deg=axis, drive_tilt_coupling=(float(Dc[0, 1]), float(Dc[0, 2])),
        quadrature_rate=pair(sm["quadrature_rate"]), cross_axis=pair(sm["cross_axis"]),
        zero_rate_output=pair(sm["zero_rate_output"]), g=nc["g"])


def deviations_from_arrays(arrays: dict[str, np.ndarray], i: int) -> tuple[TetherDeviation, ...]:
    """The four :class:`TetherDeviation` of sample ``i`` of deviation arrays of shape (n, 4)."""
    return tuple(TetherDeviation(**{k: float(np.asarray(arrays[k])[i, j]) for k in arrays})
                 for j in range(4))



def imperfect_modal_model(device: ImperfectDevice, omega_ref: float | None = None):
    """The reduced-order :class:`~reduced_order.rom.ModalModel` of an imperfect device.

    The symmetric device gives :meth:`ModalModel.from_design` unchanged (bit-exact). Otherwise
    the mass and stiffness are the full matrices of :func:`reduced_matrices` (their
    off-diagonal parts become ``mass_coupling`` / ``stiffness_coupling``: elastic drive-tilt
    coupling gives quadrature, tilt-tilt coupling turns the sense axes); damping, the gyroscopic
    couplings g, g23 and the bounce participation mass are those of the nominal design.

    Parameters
    ----------
    device : ImperfectDevice
        The device.
    omega_ref : float, optional
        Condensation frequency [rad/s]; default the device's drive frequency.

    Returns
    -------
    ModalModel
    """
    from .rom import ModalModel

    nominal = ModalModel.from_design(device.design)
    if all(d.is_zero() for d in device.deviations) and not np.any(device.extra_stiffness):
        return nominal
    red = reduced_matrices(device, omega_ref)
    M, K = red["M"], red["K"]
    return ModalModel(mass=np.diag(M).copy(), stiffness=np.diag(K).copy(),
                      damping=nominal.damping, g=nominal.g, g23=nominal.g23,
                      g_rigid=nominal.g_rigid, bounce_participation=nominal.bounce_participation,
                      mass_coupling=M - np.diag(np.diag(M)),
                      stiffness_coupling=K - np.diag(np.diag(K)))
