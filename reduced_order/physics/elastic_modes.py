"""Modal masses, stiffnesses and gyroscopic couplings of the elastic rotor's tilt and bounce modes.

The modes of :mod:`reduced_order.physics.elastic_rotor` (the annular Kirchhoff plate on the four
exact tethers) are normalised to unit rotor motion: the joint circle's rotation ``theta2 = 1 rad``
(tilt about E2), ``theta3 = 1 rad`` (about E3, the E2 tilt turned by 90 degrees about E1) or the
mean deflection ``1 m`` at ``r = R`` (bounce). The in-plane drive keeps the rigid rotor (the plate
is very stiff in its plane).

Modal mass and stiffness. The plate contributes ``q^T M q`` (kinetic energy, with the section's
rotary inertia) and ``q^T K q`` (strain energy), summed over the harmonics; each tether, driven at
its tip by ``(U, Delta, psi)`` of the mode, vibrates in its exact shape at the mode's frequency
(:class:`~reduced_order.physics.modes.Mode`: bending shape from the tip values, twist
``psi sin(q x) / sin(q L)``) and adds ``int (lam U^2 + rho I2 Delta^2 + rho Ip psi^2) dx`` and
``int (EI Delta'^2 + KGA (U' + Delta)^2 + D psi'^2) dx``. An exact mode satisfies Rayleigh's
quotient ``K / M = omega^2``.

Gyroscopic coupling. In the die frame rotating at ``Omega``, the Coriolis force density
``-2 rho Omega x u_t`` gives ``G_ab(W) = 2 int rho phi_a . (W x phi_b) dV``
(:mod:`reduced_order.physics.coupling`). A plate point at height ``z`` displaces by
``w E1 - z grad w`` (Kirchhoff), the drive moves the rotor rigidly, ``phi_D = E1 x X``. With
``x2 = r cos(theta)``, ``x3 = r sin(theta)`` (``theta`` from E2 towards E3):

* drive-tilt, rate about E3: ``phi_D . (E3 x phi_T2) = -x3 w`` (the in-plane parts are
  orthogonal), so the plate's share is ``g = 2 int mu x3 w dA = 2 pi mu int r^2 W_1 dr`` with
  ``W_1`` the tilt's ``sin(theta)`` harmonic (rigid: ``W_1 = r``, ``g = J1 = J1 + J2 - J3``);
* tilt-tilt, rate about E1: only the sections' rotations couple,
  ``G = 2 (mu h^2 / 12) int grad w2 . (E1 x grad w3) dA
  = 2 (mu h^2 / 12) pi sum_n n [W_n V_n]_R^Ro`` with ``V_n = -sin(n pi / 2) W_n`` the harmonics
  of the turned tilt (rigid: ``g23 = m h^2 / 6 = J2 + J3 - J1``);
* inertial participation of the tilt about E2: ``b_T = int mu x3 w dA
  + (mu h^2 / 12) int dw/dx3 dA = pi mu int r^2 W_1 dr + (mu h^2 / 12) pi [r W_1]_R^Ro``
  (rigid: ``J2``);
* bounce participation mass: ``m_B* = int mu w dA + sum int lam U dx`` (rigid: ``m`` plus the
  tethers' share).

The tethers add their fields' terms exactly as for the rigid rotor
(:func:`~reduced_order.physics.coupling.tether_gyroscopic`,
:func:`~reduced_order.physics.coupling.tether_participation`).

numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from .coupling import TETHER_FRAMES, _mode_fields, tether_gyroscopic, tether_participation
from .design import Design, section_properties
from .elastic_rotor import ElasticMode, ElasticRotor
from .modes import ModalAnalysis, Mode, family, modal_analysis
from .tether import clamped_tip_matrices

__all__ = ["ElasticModalMode", "ElasticCoupling", "elastic_mode", "elastic_coupling"]

_GX, _GW = np.polynomial.legendre.leggauss(48)
_E = np.eye(3)


def _tether_shapes(design: Design, omega: float, tips: np.ndarray, x: np.ndarray) -> list[dict]:
    """Exact shapes of the four tethers at ``omega`` driven by their tip motions.

    ``tips`` is ``(4, 3)``: ``(U [m], Delta [rad], psi [rad])`` of the tethers at 0, 90, 180,
    270 deg; returns per tether the dict of :meth:`Mode.shapes` (``U, Delta, dU, dDelta, psi,
    dpsi``) at ``x``.
    """
    tilt = family(design, "tilt")  # out-of-plane bending beam and the torsion of a tether
    P, _ = clamped_tip_matrices(np.array(omega), tilt.beam)
    out = []
    for U, D, psi in tips:
        s = Mode(tilt, 1, float(omega), np.linalg.solve(P, np.array([U, D]))).shapes(x)
        s["psi"] = psi * s["psi"]
        s["dpsi"] = psi * s["dpsi"]
        out.append(s)
    return out


@dataclass(frozen=True)
class ElasticModalMode:
    """One elastic-rotor mode (tilt about E2 or bounce) with its energies at unit rotor motion.

    Attributes
    ----------
    rotor : ElasticRotor
        The family's model.
    mode : ElasticMode
        The first mode of the family.
    """

    rotor: ElasticRotor
    mode: ElasticMode = field(repr=False)

    @property
    def omega(self) -> float:
        """Natural circular frequency [rad/s]."""
        return self.mode.omega

    @property
    def frequency_hz(self) -> float:
        """Natural frequency [Hz]."""
        return self.mode.frequency_hz

    @cached_property
    def tether_shapes(self) -> list[dict]:
        """The four tethers' shapes at the 48 Gauss points of ``[0, L]`` (unit rotor motion)."""
        return _tether_shapes(self.rotor.design, self.omega, self.mode.tip_motion, self._x)

    @property
    def _x(self) -> np.ndarray:
        return 0.5 * self.rotor.design.tether_length * (_GX + 1.0)

    @property
    def _wq(self) -> np.ndarray:
        return 0.5 * self.rotor.design.tether_length * _GW

    def _plate_form(self, index: int) -> float:
        A = self.rotor.matrices[index]
        q = self.mode.coefficients
        return float(np.einsum("hi,hij,hj->", q, A, q))

    @cached_property
    def plate_mass(self) -> float:
        """The plate's ``q^T M q`` [kg m^2 or kg]."""
        return self._plate_form(0)

    @cached_property
    def tether_mass(self) -> float:
        """The tethers' kinetic-energy share [kg m^2 or kg]."""
        fam = family(self.rotor.design, "tilt")
        b = fam.beam
        return sum(float(self._wq @ (b.lam * s["U"] ** 2 + b.rhoI * s["Delta"] ** 2
                                     + fam.rho_Ip * s["psi"] ** 2)) for s in self.tether_shapes)

    @property
    def modal_mass(self) -> float:
        """Plate plus tethers [kg m^2 (tilt) or kg (bounce)]."""
        return self.plate_mass + self.tether_mass

    @cached_property
    def strain_energy_stiffness(self) -> float:
        """Twice the strain energy (plate and tethers) at unit rotor motion [N m/rad or N/m];
        equals ``omega^2 * modal_mass`` for an exact mode (Rayleigh's quotient)."""
        fam = family(self.rotor.design, "tilt")
        b = fam.beam
        tethers = sum(float(self._wq @ (b.EI * s["dDelta"] ** 2
                                        + b.KGA * (s["dU"] + s["Delta"]) ** 2
                                        + fam.D * s["dpsi"] ** 2)) for s in self.tether_shapes)
        return self._plate_form(1) + tethers

    @property
    def modal_stiffness(self) -> float:
        """``omega^2 * modal_mass`` [N m/rad or N/m]."""
        return self.omega**2 * self.modal_mass

    def turned(self) -> ElasticModalMode:
        """The tilt about E3 of the symmetric device: this tilt about E2 turned by 90 degrees
        about E1, ``w3(r, theta) = w2(r, theta - pi / 2)``: harmonic ``n`` of ``sin`` becomes
        ``-sin(n pi / 2) cos(n theta)``, and the tether at ``j`` 90 degrees takes the motion of
        the one at ``j - 1``. Same frequency and modal mass."""
        if self.rotor.family != "tilt_e2":
            raise ValueError(f"only the tilt about E2 turns into the tilt about E3, not "
                             f"{self.rotor.family!r}")
        rotor = replace(self.rotor, family="tilt_e3")
        turn = -np.sin(0.5 * math.pi * np.asarray(rotor.harmonics, dtype=float))
        m = self.mode
        return ElasticModalMode(rotor, ElasticMode(m.omega, m.harmonics,
                                                   m.coefficients * turn[:, None],
                                                   np.roll(m.tip_motion, 1, axis=0)))

    def to_dict(self) -> dict[str, float]:
        """``frequency_hz``, ``modal_mass``, ``modal_stiffness`` (``gyro-fmu modes --json``), as
        :meth:`Mode.to_dict <reduced_order.physics.modes.Mode.to_dict>`."""
        return {"frequency_hz": self.frequency_hz, "modal_mass": self.modal_mass,
                "modal_stiffness": self.modal_stiffness}

    def radial_harmonic(self, n: int, r: np.ndarray) -> np.ndarray:
        """``W_n(r)`` of the mode's harmonic ``n`` [m per unit rotor motion].

        Parameters
        ----------
        n : int
            A harmonic of the family.
        r : array_like
            Radii [m].
        """
        from .annular_plate import radial_basis

        p, _, _ = radial_basis(self.rotor.plate, self.rotor.N, np.asarray(r, dtype=float))
        return np.tensordot(self.mode.coefficients[self.rotor.harmonics.index(n)], p, axes=(0, 0))

    def die_fields(self, tips: np.ndarray | None = None) -> list[tuple]:
        """Per tether, in the order of :data:`~reduced_order.physics.coupling.TETHER_FRAMES`,
        ``(u, delta1, delta2)`` in die axes at the Gauss points [m, rad per unit rotor motion].

        Parameters
        ----------
        tips : ndarray, shape (4, 3), optional
            Tip motions replacing the mode's (the turned tilt); the shapes follow them.
        """
        shapes = (self.tether_shapes if tips is None else
                  _tether_shapes(self.rotor.design, self.omega, tips, self._x))
        out = [None] * 4
        for j, s in enumerate(shapes):  # the tether at j 90 deg from E2 is TETHER_FRAMES[j - 1]
            A = TETHER_FRAMES[(j + 3) % 4]
            out[(j + 3) % 4] = (np.outer(s["U"], A[0]),
                                np.outer(s["Delta"], A[2]) + np.outer(s["psi"], A[1]),
                                -np.outer(s["psi"], A[0]))
        return out


def elastic_mode(design: Design, name: str, n_harmonics: int = 256, N: int = 32,
                 bending_factor: float | None = None) -> ElasticModalMode:
    """The first ``"tilt_e2"`` or ``"bounce"`` mode of the elastic rotor with its energies.

    Parameters
    ----------
    design : Design
        The device (an annular rotor).
    name : str
        ``"tilt_e2"``, ``"tilt_e3"`` or ``"bounce"``.
    n_harmonics, N : int
        Harmonics and radial basis size (:class:`ElasticRotor`).
    bending_factor : float, optional
        Plate bending factor; the design's ``rotor_bending_factor`` by default (0: the fill
        factor).

    Returns
    -------
    ElasticModalMode
    """
    beta = design.rotor_bending if bending_factor is None else bending_factor
    er = ElasticRotor(design, name, n_harmonics, N, beta)
    roots = er.natural_frequencies()
    if roots.size == 0:
        raise RuntimeError(f"{name}: no natural frequency below the first pole")
    return ElasticModalMode(er, er.mode(float(roots[0])))


@dataclass(frozen=True)
class ElasticCoupling:
    """Gyroscopic couplings and participations of the elastic rotor (rigid drive).

    Attributes
    ----------
    g, g_E2 : float
        Drive-tilt coupling for a rate about E3 and about E2 (equal by symmetry) [kg m^2].
    g23 : float
        Tilt-tilt coupling for a rate about E1 [kg m^2].
    inertial_tilt : float
        The tilt's inertial participation ``b_T`` [kg m^2].
    bounce_participation : float
        ``m_B*`` [kg].
    """

    g: float
    g_E2: float
    g23: float
    inertial_tilt: float
    bounce_participation: float


def elastic_coupling(tilt: ElasticModalMode, bounce: ElasticModalMode,
                     analysis: ModalAnalysis | None = None) -> ElasticCoupling:
    """g, g23, ``b_T`` and ``m_B*`` from the plate's and tethers' fields (module docstring).

    Parameters
    ----------
    tilt : ElasticModalMode
        The tilt about E2 (``"tilt_e2"``).
    bounce : ElasticModalMode
        The bounce mode.
    analysis : ModalAnalysis, optional
        The rigid rotor's modal analysis, for the drive's fields (computed when not given).

    Returns
    -------
    ElasticCoupling
    """
    design = tilt.rotor.design
    if analysis is None:
        analysis = modal_analysis(design, n_modes=1)
    sec = section_properties(design)
    plate = tilt.rotor.plate
    mu, R, Ro = plate.areal_mass, plate.inner_radius, plate.outer_radius
    rot = tilt.rotor.rotary_mass
    x, wq = tilt._x, tilt._wq
    rg, wg = np.polynomial.legendre.leggauss(64)
    rg, wg = 0.5 * (Ro + R) + 0.5 * (Ro - R) * rg, 0.5 * (Ro - R) * wg
    W1 = tilt.radial_harmonic(1, np.array([R, Ro]))
    x3w = math.pi * mu * float(wg @ (rg**2 * tilt.radial_harmonic(1, rg)))  # int mu x3 w dA
    drive = _mode_fields(analysis, x)["drive"][1]
    t2 = tilt.die_fields()
    turned = tilt.turned()
    t3 = turned.die_fields()
    g = 2.0 * x3w - 2.0 * tether_gyroscopic(sec, wq, _E[2], drive, t2)
    g_E2 = 2.0 * x3w + 2.0 * tether_gyroscopic(sec, wq, _E[1], drive, t3)
    edge = 0.0
    for n in tilt.rotor.harmonics:
        Wn = tilt.radial_harmonic(n, np.array([R, Ro]))
        Vn = turned.radial_harmonic(n, np.array([R, Ro]))
        edge += n * (Wn[1] * Vn[1] - Wn[0] * Vn[0])
    g23 = -2.0 * (rot * math.pi * edge + tether_gyroscopic(sec, wq, _E[0], t2, t3))
    centre = design.attach_radius - design.tether_length + x
    b_T = (x3w + rot * math.pi * (Ro * W1[1] - R * W1[0])
           + tether_participation(sec, wq, centre, _E[1], t2))
    W0 = bounce.radial_harmonic(0, rg)
    m_star = (2.0 * math.pi * mu * float(wg @ (rg * W0))
              + sec.lam * sum(float(wq @ s["U"]) for s in bounce.tether_shapes))
    return ElasticCoupling(g=float(g), g_E2=float(g_E2), g23=float(g23),
                           inertial_tilt=float(b_T), bounce_participation=float(m_star))
