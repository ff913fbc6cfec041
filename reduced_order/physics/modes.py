"""Exact natural frequencies, mode shapes and modal masses of the drive, tilt and bounce families.

Each family (drive, tilt, bounce) reduces to one rotor equation once the tethers' exact tip dynamic
stiffness (:mod:`reduced_order.physics.tether`) is substituted:

    f(omega) = sum_tethers e^T K_tip(omega) e + (torsion tethers) K_t(omega) - J omega^2 = 0,

with ``e`` the tip displacement per unit rotor motion. This is the corrected form of the paper's
equations:

* drive: ``e = (-R, 1)`` (``u2(L) = -R theta1``, ``delta23(L) = theta1``), four tethers bending
  in plane (EI1, y22), inertia J1 (paper eq. 21, with u2'' in the first field equation);
* tilt about E2: ``e = (-R, 1)`` in the rotor coordinate ``phi = -theta2``, two tethers bending out
  of plane (EI2, y11, where the printed eq. 27 has EI1 and y22) and two twisting, with the moment
  ``-2 D psi'(L)`` (the printed ``+D(delta12' + delta21')`` vanishes identically), inertia J2;
* bounce: ``e = (1, 0)`` (guided tip), four tethers bending out of plane, rotor mass m, and the
  force on the rotor ``-n(L)`` (the printed eq. 34 has the opposite sign, EI1/y22 for EI2/y11 and
  delta23 for delta13).

``f`` has poles at the tethers' clamped-clamped frequencies and decreases strictly with omega^2
between them (a dynamic stiffness of a conservative system), so there is exactly one root below
the first pole and one between consecutive poles: bracketing between the poles, then
``scipy.optimize.brentq``, finds every root once and only once (Wittrick-Williams argument).

Modal masses are normalised to unit rotor motion (theta1 = 1 rad, phi = 1 rad, X = 1 m): the
rotor's inertia plus ``sum int (lam U^2 + rhoI Delta^2) dx`` (and ``int rho Ip psi^2`` for
torsion); the modal stiffness is ``omega^2 M``, checked against twice the strain energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from ..constants import CLAMPED_CLAMPED_ROOT
from .design import Design, section_properties
from .tether import (
    BeamProps,
    beam_basis,
    clamped_tip_matrices,
    tip_dynamic_stiffness,
    tip_matrices_scalar,
    tip_quadratic_scalar,
    torsion_tip_stiffness,
    torsion_wavenumber,
)

__all__ = ["FAMILIES", "Family", "Mode", "ModalAnalysis", "family", "modal_analysis"]

FAMILIES = ("drive", "tilt", "bounce")
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(48)


@dataclass(frozen=True)
class Family:
    """One family's rotor equation: the tether counts, tip vector and rotor inertia.

    Attributes
    ----------
    name : str
        ``"drive"``, ``"tilt"`` or ``"bounce"``.
    beam : BeamProps
        Bending properties of the bending tethers in the family's plane.
    n_bend : int
        Number of bending tethers.
    tip : tuple of float
        Tip displacement ``(U(L), Delta(L))`` per unit rotor motion.
    inertia : float
        Rotor inertia of the family: J1, J2 [kg m^2] or the mass m [kg].
    n_torsion : int
        Number of twisting tethers (tilt only).
    D, rho_Ip : float
        Torsional rigidity [N m^2] and polar rotary inertia per length rho (I1 + I2) [kg m].
    unit : str
        Unit of the rotor coordinate (``"rad"`` or ``"m"``).
    """

    name: str
    beam: BeamProps
    n_bend: int
    tip: tuple[float, float]
    inertia: float
    n_torsion: int = 0
    D: float = 0.0
    rho_Ip: float = 0.0
    unit: str = "rad"

    def tether_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """The tethers' exact dynamic stiffness on the rotor coordinate, ``sum e^T K_tip e``.

        Units N m/rad (drive, tilt) or N/m (bounce); tends to the static stiffness as omega -> 0.

        Parameters
        ----------
        omega : array_like
            Circular frequency [rad/s].
        """
        if np.ndim(omega) == 0:  # fast scalar path for the root finders
            w = float(omega)
            k = self.n_bend * tip_quadratic_scalar(w, self.beam, self.tip)
            if self.n_torsion:
                qL = w * math.sqrt(self.rho_Ip / self.D) * self.beam.L
                k += self.n_torsion * (self.D / self.beam.L * qL / math.tan(qL) if qL > 1e-6
                                       else self.D / self.beam.L)
            return k
        omega = np.asarray(omega, dtype=float)
        e = np.asarray(self.tip)
        K = tip_dynamic_stiffness(omega, self.beam)
        k = self.n_bend * np.einsum("i,...ij,j->...", e, K, e)
        if self.n_torsion:
            k = k + self.n_torsion * torsion_tip_stiffness(omega, self.D, self.rho_Ip, self.beam.L)
        return k

    def rotor_residual(self, omega: np.ndarray) -> np.ndarray:
        """``f(omega)``: tether dynamic stiffness minus rotor inertia times omega^2.

        Units N m/rad (drive, tilt) or N/m (bounce). Zero at the natural frequencies.

        Parameters
        ----------
        omega : array_like
            Circular frequency [rad/s].
        """
        omega = np.asarray(omega, dtype=float)
        return self.tether_stiffness(omega) - self.inertia * omega**2

    def inertia_for_frequency(self, frequency_hz: float) -> float:
        """The rotor inertia that puts this family's first mode at ``frequency_hz``.

        ``f(omega) = 0`` is linear in the inertia: ``J = K_tethers(omega) / omega^2`` [kg m^2 or
        kg]. Valid below the first pole (the target must be a first mode).

        Parameters
        ----------
        frequency_hz : float
            Target frequency of the first mode [Hz].
        """
        omega = 2.0 * np.pi * frequency_hz
        if not 0.0 < omega < self.poles(1)[0]:
            raise ValueError(f"{self.name} target {frequency_hz!r} Hz is not below the first "
                             "clamped-clamped tether frequency")
        return float(self.tether_stiffness(np.array(omega))) / omega**2

    def static_stiffness(self) -> float:
        """The tethers' static stiffness on the rotor coordinate (Timoshenko, closed form).

        A clamped Timoshenko cantilever has the tip flexibility
        ``[[L^3/(3 EI) + L/KGA, -L^2/(2 EI)], [-L^2/(2 EI), L/EI]]`` from ``(n, m)`` to
        ``(U, Delta)``; a torsion tether adds ``D / L``. Units N m/rad or N/m.
        """
        b, e = self.beam, np.asarray(self.tip)
        flex = np.array([[b.L**3 / (3 * b.EI) + b.L / b.KGA, -b.L**2 / (2 * b.EI)],
                         [-b.L**2 / (2 * b.EI), b.L / b.EI]])
        k = self.n_bend * float(e @ np.linalg.solve(flex, e))
        return k + self.n_torsion * self.D / b.L if self.n_torsion else k

    def bending_pole_scale(self) -> float:
        """Euler-Bernoulli first clamped-clamped frequency of a bending tether [rad/s]."""
        b = self.beam
        return CLAMPED_CLAMPED_ROOT**2 / b.L**2 * np.sqrt(b.EI / b.lam)

    def poles(self, count: int) -> np.ndarray:
        """The first ``count`` poles of ``f``: clamped-clamped tether frequencies [rad/s].

        Bending poles are the sign changes of ``det P`` (:func:`clamped_tip_matrices`) on a grid
        uniform in sqrt(omega) (the clamped-clamped roots are about pi apart in beta L), refined
        with brentq; torsion poles are ``q L = n pi``.

        Parameters
        ----------
        count : int
            Number of poles.
        """
        w1 = self.bending_pole_scale()
        found: list[float] = []
        beta_L = np.arange(0.5, CLAMPED_CLAMPED_ROOT + np.pi * (count + 1), 0.05)  # beta L grid
        while len(found) < count:
            omegas = w1 * (beta_L / CLAMPED_CLAMPED_ROOT) ** 2
            det = np.linalg.det(clamped_tip_matrices(omegas, self.beam)[0])
            idx = np.nonzero(np.sign(det[:-1]) != np.sign(det[1:]))[0]
            found = [brentq(self._cc_determinant, omegas[i], omegas[i + 1],
                            xtol=1e-14 * omegas[i], rtol=1e-15) for i in idx]
            beta_L = np.arange(0.5, beta_L[-1] + np.pi * count, 0.05)
        poles = list(found[:count])
        if self.n_torsion:
            c = 1.0 / torsion_wavenumber(1.0, self.D, self.rho_Ip)
            poles += [n * np.pi / self.beam.L * c for n in range(1, count + 1)]
        return np.sort(np.asarray(poles))[:count]

    def _cc_determinant(self, omega: float) -> float:
        p11, p12, p21, p22 = tip_matrices_scalar(omega, self.beam)[0]
        return p11 * p22 - p12 * p21

    def _lowest_bracket(self, first_pole: float) -> float:
        """A frequency below the first root where ``f > 0``: ``f(0)`` is the static stiffness,
        but the exact basis cancels at very low frequency, so stay as high as possible."""
        a = 1e-3 * first_pole
        while self.rotor_residual(a) <= 0.0 and a > 1e-12 * first_pole:
            a *= 0.1
        return a

    def natural_frequencies(self, count: int = 3) -> np.ndarray:
        """The first ``count`` natural circular frequencies [rad/s], one per pole interval.

        Parameters
        ----------
        count : int
            Number of frequencies.
        """
        poles = self.poles(count)
        lo_edges = np.concatenate([[0.0], poles[:-1]])
        roots = []
        for n, (lo, hi) in enumerate(zip(lo_edges, poles)):
            # f -> +inf just above a pole and -inf just below the next; step in from the poles
            # until the signs show (the clamped-clamped determinant is rounded near its zeros)
            for eps in (1e-10, 1e-8, 1e-6, 1e-4):
                a = lo * (1.0 + eps) if lo > 0.0 else self._lowest_bracket(hi)
                b = hi * (1.0 - eps)
                fa, fb = self.rotor_residual(a), self.rotor_residual(b)
                if fa > 0.0 > fb:
                    break
            else:
                raise RuntimeError(
                    f"{self.name} mode {n + 1}: no sign change of the frequency function between "
                    f"{a / 2 / np.pi:.6g} Hz and {b / 2 / np.pi:.6g} Hz (f = {fa:.3g}, {fb:.3g})"
                )
            roots.append(brentq(self.rotor_residual, a, b,
                                xtol=1e-15 * hi, rtol=4 * np.finfo(float).eps, maxiter=200))
        return np.asarray(roots)


def family(design: Design, name: str) -> Family:
    """The rotor equation of family ``name`` for ``design`` (see the module docstring).

    Parameters
    ----------
    design : Design
        The device.
    name : str
        One of :data:`FAMILIES`: ``"drive"``, ``"tilt"``, ``"bounce"``.

    Returns
    -------
    Family
        Tethers, tip vector and rotor inertia of the family.
    """
    sec = section_properties(design)
    rotor = design.rotor_mass_properties
    L, R = design.tether_length, design.attach_radius
    out_of_plane = BeamProps(EI=sec.EI2, KGA=sec.KGA, lam=sec.lam, rhoI=sec.rho_I2, L=L)
    if name == "drive":
        in_plane = BeamProps(EI=sec.EI1, KGA=sec.KGA, lam=sec.lam, rhoI=sec.rho_I1, L=L)
        return Family("drive", in_plane, 4, (-R, 1.0), rotor.J1)
    if name == "tilt":
        return Family("tilt", out_of_plane, 2, (-R, 1.0), rotor.J2, n_torsion=2, D=sec.D,
                      rho_Ip=sec.rho_I1 + sec.rho_I2)
    if name == "bounce":
        return Family("bounce", out_of_plane, 4, (1.0, 0.0), rotor.mass, unit="m")
    raise ValueError(f"family must be one of {FAMILIES}, got {name!r}")


@dataclass(frozen=True)
class Mode:
    """One natural mode, normalised to unit rotor motion.

    Attributes
    ----------
    family : Family
        The family it belongs to.
    index : int
        1, 2, 3, ... within the family.
    omega : float
        Natural circular frequency [rad/s].
    coefficients : ndarray, shape (2,)
        Coefficients of the clamped-base solutions ``(phi1, phi2)`` of
        :func:`~reduced_order.physics.tether.beam_basis` for unit rotor motion.
    """

    family: Family
    index: int
    omega: float
    coefficients: np.ndarray = field(repr=False)

    @property
    def frequency_hz(self) -> float:
        """Natural frequency [Hz]."""
        return self.omega / (2.0 * np.pi)

    def shapes(self, x: np.ndarray, normalisation: str = "rotor") -> dict[str, np.ndarray]:
        """Mode shapes along a bending tether (and the twist of a torsion tether for tilt).

        Parameters
        ----------
        x : array_like
            Positions from the anchor, 0 <= x <= L [m].
        normalisation : {"rotor", "mass"}
            ``"rotor"``: unit rotor motion (theta1 = 1 rad, phi = -theta2 = 1 rad, X = 1 m);
            ``"mass"``: mass-orthonormal, i.e. scaled by ``1 / sqrt(modal_mass)``.

        Returns
        -------
        dict
            ``U`` [m], ``Delta`` [rad] (for drive: U2, Delta23; tilt and bounce: U1, Delta13),
            ``dU``, ``dDelta`` and, for tilt, ``psi`` [rad] and ``dpsi``.
        """
        if normalisation not in ("rotor", "mass"):
            raise ValueError(f"normalisation must be 'rotor' or 'mass', got {normalisation!r}")
        scale = 1.0 if normalisation == "rotor" else 1.0 / np.sqrt(self.modal_mass)
        x = np.asarray(x, dtype=float)
        fam = self.family
        basis = beam_basis(self.omega, fam.beam, x)
        out = {"U": basis["U"] @ self.coefficients, "Delta": basis["D"] @ self.coefficients,
               "dU": basis["dU"] @ self.coefficients, "dDelta": basis["dD"] @ self.coefficients}
        if fam.n_torsion:
            q = torsion_wavenumber(self.omega, fam.D, fam.rho_Ip)
            s = np.sin(q * fam.beam.L)
            out["psi"] = np.sin(q * x) / s
            out["dpsi"] = q * np.cos(q * x) / s
        return {k: scale * v for k, v in out.items()}

    def integrate(self, integrand) -> float:
        """Integral along a tether, ``int_0^L integrand(shapes(x)) dx`` (48-point Gauss).

        Parameters
        ----------
        integrand : callable
            Maps the dict of :meth:`shapes` (unit rotor motion) at the quadrature points to an
            array of values there.

        Returns
        -------
        float
            The integral (the integrand's unit times m).
        """
        L = self.family.beam.L
        x = 0.5 * L * (_GAUSS_X + 1.0)
        return 0.5 * L * float(_GAUSS_W @ integrand(self.shapes(x)))

    @cached_property
    def tether_mass(self) -> float:
        """The tethers' share of the modal mass (unit rotor motion) [kg m^2 or kg]."""
        fam, b = self.family, self.family.beam
        m = fam.n_bend * self.integrate(lambda s: b.lam * s["U"] ** 2 + b.rhoI * s["Delta"] ** 2)
        if fam.n_torsion:
            m += fam.n_torsion * self.integrate(lambda s: fam.rho_Ip * s["psi"] ** 2)
        return m

    @property
    def modal_mass(self) -> float:
        """Rotor inertia plus the tethers' kinetic-energy contribution [kg m^2 or kg]."""
        return self.family.inertia + self.tether_mass

    @property
    def modal_stiffness(self) -> float:
        """``omega^2 * modal_mass`` [N m/rad or N/m]."""
        return self.omega**2 * self.modal_mass

    @cached_property
    def strain_energy_stiffness(self) -> float:
        """Twice the strain energy per unit rotor amplitude squared [N m/rad or N/m].

        ``sum int (EI Delta'^2 + KGA (U' + Delta)^2) dx + sum int D psi'^2 dx``; equals the modal
        stiffness for an exact mode (Rayleigh's quotient), an independent check.
        """
        fam, b = self.family, self.family.beam
        k = fam.n_bend * self.integrate(
            lambda s: b.EI * s["dDelta"] ** 2 + b.KGA * (s["dU"] + s["Delta"]) ** 2)
        if fam.n_torsion:
            k += fam.n_torsion * self.integrate(lambda s: fam.D * s["dpsi"] ** 2)
        return k

    def to_dict(self) -> dict[str, float]:
        """``frequency_hz``, ``modal_mass``, ``modal_stiffness`` (``gyro-fmu modes --json``)."""
        return {"frequency_hz": self.frequency_hz, "modal_mass": self.modal_mass,
                "modal_stiffness": self.modal_stiffness}


def _mode(fam: Family, index: int, omega: float) -> Mode:
    P, _ = clamped_tip_matrices(np.array(omega), fam.beam)
    coeffs = np.linalg.solve(P, np.asarray(fam.tip))
    return Mode(fam, index, float(omega), coeffs)


@dataclass(frozen=True)
class ModalAnalysis:
    """The first natural modes of the three families of one design.

    Attributes
    ----------
    design : Design
        The analysed design.
    families : dict
        ``{"drive": [Mode, ...], "tilt": [...], "bounce": [...]}``.
    """

    design: Design
    families: dict[str, list[Mode]]

    def frequencies_hz(self) -> dict[str, list[float]]:
        """Natural frequencies per family [Hz]."""
        return {k: [m.frequency_hz for m in v] for k, v in self.families.items()}

    def first(self, name: str) -> Mode:
        """The first (operating) mode of family ``name``.

        Parameters
        ----------
        name : str
            ``"drive"``, ``"tilt"`` or ``"bounce"``.
        """
        return self.families[name][0]


def modal_analysis(design: Design, n_modes: int = 3) -> ModalAnalysis:
    """Solve the three boundary-value problems (drive, tilt, bounce) exactly.

    Parameters
    ----------
    design : Design
        The device.
    n_modes : int
        Number of modes per family (>= 1).

    Returns
    -------
    ModalAnalysis
        Frequencies, shapes and modal masses of the drive, tilt and bounce families.
    """
    if n_modes < 1:
        raise ValueError(f"n_modes must be at least 1, got {n_modes!r}")
    fams = {}
    for name in FAMILIES:
        fam = family(design, name)
        fams[name] = [_mode(fam, i + 1, w) for i, w in enumerate(fam.natural_frequencies(n_modes))]
    return ModalAnalysis(design, fams)
