"""Tilt and bounce of an elastic (Kirchhoff plate) rotor on four exact tethers.

The rotor is the annular plate ``R <= r <= Ro`` of :mod:`reduced_order.physics.annular_plate`
(Ritz model per circumferential harmonic), with the rotary inertia of its section added
(``mu h^2 / 12`` per unit area times the squared slopes, so that the rigid plate has the rigid
rotor's in-plane inertias ``J2 = J3 = J1 / 2 + m h^2 / 12``). Four identical tethers, clamped at
their anchors, join it at ``r = R`` at the angles ``theta_j = j pi / 2`` (``theta`` measured from
E2 towards E3, E1 out of plane). Out of plane, each tether tip has three degrees of freedom: the
deflection ``U``, the bending section rotation ``Delta`` and the twist ``psi`` about the tether
axis. The joint spans the tether's width: over the arc ``theta_j +- alpha``, ``alpha = w / (2 R)``,

    U_j = < w >,    Delta_j = -< dw/dr >,    psi_j = < (1/r) dw/dtheta >,

with ``< . >`` the mean over the arc at ``r = R`` (the sign of ``Delta`` is that of the rigid
rotor's tip vectors in :mod:`reduced_order.physics.modes`). In harmonic ``n`` these means are the
point values times ``sinc(n alpha)``. The tethers act through their exact tip dynamic stiffness
(:mod:`reduced_order.physics.tether`: Timoshenko bending out of plane on ``(U, Delta)``, St Venant
torsion on ``psi``).

Symmetry families (the four tethers at 90 deg couple harmonic ``n`` with ``n +- 4 k``):

* ``bounce``: ``w = sum W_n(r) cos(n theta)``, ``n = 0, 4, 8, ...``; the tethers only bend;
* ``tilt_e2``: tilt about E2, ``w = sum W_n(r) sin(n theta)``, ``n = 1, 3, 5, ...``; the tethers
  on E3 bend and those on E2 twist;
* ``tilt_e3``: tilt about E3, ``cos(n theta)``, ``n`` odd; the roles of the tethers exchanged.

Natural frequencies. With the plate coordinates ``q_n`` of each harmonic, the tip motions
``u = sum_n T_n q_n`` (12 = 4 tethers x 3) and the tethers' block-diagonal dynamic stiffness
``Z(omega)`` [N/m, N, N m], the assembled dynamic stiffness is
``sum_n (K_n - omega^2 M_n) + T^T Z T``. It is condensed onto the tips by the plate receptance
``H(omega) = sum_n T_n (K_n - omega^2 M_n)^-1 T_n^T``: a frequency is natural where

    det(I + H(omega) Z(omega)) = 0,

a 12 x 12 determinant (Sylvester's identity makes it equal to the assembled determinant divided
by the plate's, so it is free of poles between the plate's free frequencies). The harmonics enter
only through ``H``, one small solve each, so hundreds of harmonics are cheap: they are needed,
because the tips' slope and twist feel the plate's local compliance under a line moment, which
the arc mean cuts off only at ``n ~ 1 / alpha``. The roots are bracketed on a grid below the
first pole (the family's first elastic free-plate frequency or the tethers' first clamped-clamped
frequency) and refined with :func:`scipy.optimize.brentq`.

Mode shapes are the plate coordinates ``q_n = -(K_n - omega^2 M_n)^-1 T_n^T Z u`` of the null
vector ``u``, normalised to unit rotor motion at the joint circle: the mean deflection
``W_0(R) = 1 m`` (bounce) or the rotation of the joint circle ``theta2 = W_1(R) / R = 1 rad``
(tilt about E2, ``w = theta2 r sin(theta)`` when rigid) and ``theta3 = -W_1(R) / R = 1 rad`` (tilt
about E3, ``w = -theta3 r cos(theta)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import brentq

from .annular_plate import AnnularPlate, _quadrature, plate_matrices, radial_basis
from .design import Design, section_properties
from .modes import family as rigid_family
from .tether import tip_matrices_scalar, torsion_tip_stiffness

__all__ = ["ELASTIC_FAMILIES", "rotor_plate", "ElasticRotor", "ElasticMode",
           "elastic_frequencies_hz"]

ELASTIC_FAMILIES = ("tilt_e2", "tilt_e3", "bounce")
TETHER_ANGLES = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)


def rotor_plate(design: Design, bending_factor: float | None = None) -> AnnularPlate:
    """The rotor as an annular plate, with any bending factor (also a stiffened one, > 1).

    ``mu = phi rho h`` and ``D = beta E h^3 / (12 (1 - nu^2))``, as
    :meth:`AnnularPlate.from_design`, but ``beta`` may exceed 1: ``beta >> 1`` approaches the
    rigid rotor.

    Parameters
    ----------
    design : Design
        The device (with ``rotor_outer_radius`` and ``rotor_fill_factor``).
    bending_factor : float, optional
        Ratio ``beta`` of the plate's bending stiffness to the solid plate's [1], positive;
        the fill factor ``phi`` by default.

    Returns
    -------
    AnnularPlate
        The plate ``attach_radius <= r <= rotor_outer_radius``.
    """
    plate = AnnularPlate.from_design(design)
    if bending_factor is None:
        return plate
    beta = bending_factor
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not (
            math.isfinite(beta) and beta > 0.0):
        raise ValueError(f"bending_factor must be a finite positive number, got {beta!r}")
    return replace(plate, bending_stiffness=plate.bending_stiffness * beta
                   / float(design.rotor_fill_factor))


def _family_harmonics(name: str, n_harmonics: int) -> tuple[tuple[int, ...], str]:
    if name not in ELASTIC_FAMILIES:
        raise ValueError(f"family must be one of {ELASTIC_FAMILIES}, got {name!r}")
    if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, (int, np.integer)) \
            or n_harmonics < 1:
        raise ValueError(f"n_harmonics must be an integer >= 1, got {n_harmonics!r}")
    if name == "bounce":
        return tuple(4 * k for k in range(n_harmonics)), "cos"
    return tuple(2 * k + 1 for k in range(n_harmonics)), ("sin" if name == "tilt_e2" else "cos")


@dataclass(frozen=True)
class ElasticMode:
    """One natural mode of an elastic-rotor family, normalised to unit rotor motion.

    Attributes
    ----------
    omega : float
        Natural circular frequency [rad/s].
    harmonics : tuple of int
        The circumferential harmonics ``n`` of the family.
    coefficients : ndarray, shape (len(harmonics), N)
        Ritz coefficients ``q_n`` [m per unit rotor motion] of :func:`radial_basis`:
        ``w = sum_n W_n(r) cos(n theta)`` (or ``sin``) with ``W_n = sum_k q_nk p_k(r)``.
    tip_motion : ndarray, shape (4, 3)
        ``(U [m], Delta [rad], psi [rad])`` of the tethers at 0, 90, 180, 270 deg per unit rotor
        motion.
    """

    omega: float
    harmonics: tuple[int, ...]
    coefficients: np.ndarray = field(repr=False)
    tip_motion: np.ndarray = field(repr=False)

    @property
    def frequency_hz(self) -> float:
        """Natural frequency [Hz]."""
        return self.omega / (2.0 * math.pi)


@dataclass(frozen=True)
class ElasticRotor:
    """One out-of-plane family of the plate rotor on the four exact tethers.

    Attributes
    ----------
    design : Design
        The device (an annular rotor: ``rotor_outer_radius`` and ``rotor_fill_factor``).
    family : str
        ``"tilt_e2"``, ``"tilt_e3"`` or ``"bounce"`` (see the module docstring).
    n_harmonics : int
        Number of circumferential harmonics of the family (bounce: ``n = 0, 4, ...,
        4 (n_harmonics - 1)``; tilt: ``n = 1, 3, ..., 2 n_harmonics - 1``).
    N : int
        Radial basis size per harmonic (Legendre polynomials of degree ``N - 1``).
    bending_factor : float or None
        Plate bending factor ``beta`` (:func:`rotor_plate`); ``None``: the fill factor.
    rotary_inertia : bool
        Include the plate section's rotary inertia ``mu h^2 / 12`` (the rigid rotor's
        ``m h^2 / 12`` in J2 and J3).
    """

    design: Design
    family: str = "tilt_e2"
    n_harmonics: int = 256
    N: int = 32
    bending_factor: float | None = None
    rotary_inertia: bool = True

    def __post_init__(self) -> None:
        _family_harmonics(self.family, self.n_harmonics)

    @cached_property
    def plate(self) -> AnnularPlate:
        """The plate model of the rotor."""
        return rotor_plate(self.design, self.bending_factor)

    @property
    def harmonics(self) -> tuple[int, ...]:
        """The family's circumferential harmonics ``n``."""
        return _family_harmonics(self.family, self.n_harmonics)[0]

    @property
    def parity(self) -> str:
        """``"cos"`` or ``"sin"``: the angular functions of the family."""
        return _family_harmonics(self.family, self.n_harmonics)[1]

    @cached_property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stacked plate mass ``M`` [kg], stiffness ``K`` [N/m] (each ``(H, N, N)``) and tip maps
        ``T`` ``(H, 12, N)`` of the harmonics (12 = 4 tethers x (U [m], Delta, psi [rad]) per
        unit coefficient [m])."""
        plate, N = self.plate, self.N
        R = plate.inner_radius
        alpha = self.design.tether_width / (2.0 * R)
        p, dp, _ = radial_basis(plate, N, np.array(R))
        rg, wg = _quadrature(plate, N, None)
        G, G1, _ = radial_basis(plate, N, rg)
        rot = plate.areal_mass * self.design.thickness**2 / 12.0 if self.rotary_inertia else 0.0
        theta = np.asarray(TETHER_ANGLES)
        Ms, Ks, Ts = [], [], []
        for n in self.harmonics:
            M, K = plate_matrices(plate, n, N)
            if rot:
                cn = 2.0 * math.pi if n == 0 else math.pi
                Mr = rot * cn * ((G1 * wg * rg) @ G1.T + n * n * ((G * wg / rg) @ G.T))
                M = M + 0.5 * (Mr + Mr.T)
            s = np.sinc(n * alpha / math.pi)  # the arc mean of cos(n theta), sin(n theta)
            if self.parity == "cos":
                c, dc = np.cos(n * theta) * s, -n * np.sin(n * theta) * s
            else:
                c, dc = np.sin(n * theta) * s, n * np.cos(n * theta) * s
            T = np.empty((4, 3, N))
            T[:, 0, :] = c[:, None] * p
            T[:, 1, :] = -c[:, None] * dp
            T[:, 2, :] = dc[:, None] * p / R
            Ms.append(M)
            Ks.append(K)
            Ts.append(T.reshape(12, N))
        return np.array(Ms), np.array(Ks), np.array(Ts)

    @cached_property
    def _tethers(self) -> tuple:
        sec = section_properties(self.design)
        beam = rigid_family(self.design, "bounce").beam  # out-of-plane bending (EI2, rho I2)
        return beam, sec.D, sec.rho_I1 + sec.rho_I2

    def tether_stiffness(self, omega: float) -> np.ndarray:
        """The four tethers' exact tip dynamic stiffness ``Z(omega)``, block diagonal ``(12, 12)``.

        Per tether ``[[K_UU, K_UD, 0], [K_DU, K_DD, 0], [0, 0, K_psi]]`` [N/m, N, N m] on
        ``(U, Delta, psi)``.

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].
        """
        beam, D, rho_Ip = self._tethers
        (p11, p12, p21, p22), (f11, f12, f21, f22) = tip_matrices_scalar(float(omega), beam)
        Kb = np.array([[f11, f12], [f21, f22]]) @ np.linalg.inv(
            np.array([[p11, p12], [p21, p22]]))
        block = np.zeros((3, 3))
        block[:2, :2] = 0.5 * (Kb + Kb.T)
        block[2, 2] = float(torsion_tip_stiffness(omega, D, rho_Ip, beam.L))
        return np.kron(np.eye(4), block)

    def _solves(self, omega: float) -> tuple[np.ndarray, np.ndarray]:
        M, K, T = self.matrices
        X = np.linalg.solve(K - omega**2 * M, np.swapaxes(T, 1, 2))  # (H, N, 12)
        return X, np.einsum("hin,hnj->ij", T, X)

    def receptance(self, omega: float) -> np.ndarray:
        """The plate's receptance at the tether tips, ``H = sum_n T_n (K_n - omega^2 M_n)^-1
        T_n^T``, ``(12, 12)`` [m/N, 1/N, 1/(N m)].

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s], not a free-plate frequency of the family.
        """
        return self._solves(omega)[1]

    def frequency_function(self, omega: float) -> float:
        """``det(I + H(omega) Z(omega))`` [1]: zero at the natural frequencies.

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].
        """
        return float(np.linalg.det(np.eye(12) + self.receptance(omega)
                                   @ self.tether_stiffness(omega)))

    def dynamic_stiffness(self, omega: float) -> np.ndarray:
        """The assembled dynamic stiffness in the plate's Ritz coordinates (all harmonics).

        ``blockdiag(K_n - omega^2 M_n) + T^T Z T`` [N/m], ``(H N, H N)``: singular at the natural
        frequencies (an independent check of :meth:`frequency_function`; dense, so for modest
        ``n_harmonics N`` only).

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].
        """
        M, K, T = self.matrices
        H, N = M.shape[0], self.N
        Zp = np.zeros((H * N, H * N))
        for i in range(H):
            Zp[i * N:(i + 1) * N, i * N:(i + 1) * N] = K[i] - omega**2 * M[i]
        Tall = np.concatenate(list(T), axis=1)  # (12, H N)
        return Zp + Tall.T @ self.tether_stiffness(omega) @ Tall

    def upper_bound(self) -> float:
        """The first pole of the frequency function [rad/s]: the family's first elastic
        free-plate frequency or the tethers' first clamped-clamped (bending or torsion)
        frequency, whichever is lower."""
        M, K, _ = self.matrices
        plate_poles = []
        for n, Mn, Kn in zip(self.harmonics, M, K):
            w2 = eigh(Kn, Mn, eigvals_only=True, subset_by_index=[0, 1])
            plate_poles.append(w2[1] if n <= 1 else w2[0])
        tilt = rigid_family(self.design, "tilt")
        return float(min(math.sqrt(max(min(plate_poles), 0.0)), tilt.poles(1)[0]))

    def natural_frequencies(self, grid: int = 48) -> np.ndarray:
        """The natural circular frequencies of the family below :meth:`upper_bound` [rad/s].

        Sign changes of :meth:`frequency_function` on a grid (uniform in omega) from
        ``1e-3`` of the bound to just below it, refined with brentq.

        Parameters
        ----------
        grid : int
            Number of grid intervals.
        """
        hi = self.upper_bound() * (1.0 - 1e-6)
        w = np.linspace(1e-3 * hi, hi, grid + 1)
        f = np.array([self.frequency_function(x) for x in w])
        idx = np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]
        return np.array([brentq(self.frequency_function, w[i], w[i + 1], xtol=1e-12 * w[i + 1],
                                rtol=1e-14) for i in idx])

    def first_frequency_hz(self) -> float:
        """The family's first natural frequency [Hz] (the tilt or bounce mode)."""
        roots = self.natural_frequencies()
        if roots.size == 0:
            raise RuntimeError(f"{self.family}: no natural frequency below the first pole")
        return float(roots[0]) / (2.0 * math.pi)

    def mode(self, omega: float) -> ElasticMode:
        """The mode at the natural frequency ``omega``, normalised to unit rotor motion.

        Parameters
        ----------
        omega : float
            A natural circular frequency of the family [rad/s] (from
            :meth:`natural_frequencies`).

        Returns
        -------
        ElasticMode
            Ritz coefficients and tip motions per unit mean deflection (bounce, 1 m) or unit
            rotation of the joint circle (tilt, 1 rad).
        """
        X, H = self._solves(omega)
        Z = self.tether_stiffness(omega)
        _, _, vt = np.linalg.svd(np.eye(12) + H @ Z)
        u = vt[-1]
        q = -np.einsum("hnj,j->hn", X, Z @ u)
        p, _, _ = radial_basis(self.plate, self.N, np.array(self.plate.inner_radius))
        i = 0 if self.family == "bounce" else self.harmonics.index(1)
        W = float(p @ q[i])
        if self.family == "bounce":
            scale = W
        else:
            R = self.plate.inner_radius
            scale = W / R if self.family == "tilt_e2" else -W / R
        _, _, T = self.matrices
        tips = np.einsum("hin,hn->i", T, q) / scale
        return ElasticMode(float(omega), self.harmonics, q / scale, tips.reshape(4, 3))


def elastic_frequencies_hz(design: Design, bending_factor: float | None = None,
                           n_harmonics: int = 256, N: int = 32) -> dict[str, float]:
    """First tilt (about E2 and E3) and bounce frequencies of the plate rotor [Hz].

    Parameters
    ----------
    design : Design
        The device.
    bending_factor : float, optional
        Plate bending factor (:func:`rotor_plate`); the fill factor by default.
    n_harmonics, N : int
        Harmonics per family and radial basis size.

    Returns
    -------
    dict
        ``{"tilt_e2": f, "tilt_e3": f, "bounce": f}`` [Hz].
    """
    return {name: ElasticRotor(design, name, n_harmonics, N, bending_factor).first_frequency_hz()
            for name in ELASTIC_FAMILIES}
