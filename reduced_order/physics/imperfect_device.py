"""Imperfect devices: the rotor as a rigid body with six degrees of freedom on four tethers that
may each differ.

Model
-----
The rotor is rigid, with mass ``m`` and principal inertias ``J1, J2, J3`` about the die axes
(:attr:`reduced_order.physics.design.Design.rotor_mass_properties`). Its six degrees of freedom
are, in
this order (:data:`DOF_NAMES`),

    q = (x1, x2, x3, theta1, theta2, theta3)   [m, m, m, rad, rad, rad],

the translation of its centre of mass along E1, E2, E3 and its (small) rotation about E1, E2, E3.
The rotor mass matrix is ``M_R = diag(m, m, m, J1, J2, J3)``.

Each tether ``j`` is a straight linearized Green-Naghdi rod (:mod:`reduced_order.physics.tether`)
of its own length, width, thickness, angular position and sidewall skew (:class:`TetherDeviation`).
It is clamped at its anchor and rigidly attached to the rotor at ``P_j = R A3_j``, so that
(paper eq. 7, linearized)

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
``tan(2 beta) = 2 I_12 / (I_11 - I_22)`` (``|beta| < 45 deg``, B1 the axis nearest A1), with the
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
  (:func:`reduced_order.physics.tether.beam_basis`), coordinates
  ``(U_B1, Delta_B1) = (u.B1, -theta.B2)``
  (the analogue of ``(u1, delta13)``);
* bending with displacement along B2: ``E I_B2``, ``rho I_B2``, ``(U_B2, Delta_B2) =
  (u.B2, theta.B1)`` (the analogue of ``(u2, delta23)``);
* extension: ``EA k cot(k L)``, ``k = omega sqrt(rho / E)`` (exact rod), coordinate ``u.B3``;
* torsion: ``D q cot(q L)``, ``q = omega sqrt(rho Ip / D)``, coordinate ``psi = theta.B3``.

With ``T_j`` the 6 x 6 map from ``q`` to these tip coordinates, the rotor's dynamic stiffness is
``K(omega) = sum_j T_j^T blockdiag(K_B1, K_B2, k_ax, k_t) T_j`` (+ a constant extra stiffness, e.g.
electrostatic) and the natural frequencies are the roots of ``det(K(omega) - omega^2 M_R) = 0``.
For the symmetric device this is exactly the three families of :mod:`reduced_order.physics.modes`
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
coordinates of :mod:`reduced_order.models.modal_model`, with the elastic (and tether-inertia)
off-diagonal
coupling, by exact dynamic condensation at the operating frequency.

numpy and scipy only.
"""


from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .design import Design
from .imperfect_tethers import (
    DOF_NAMES,
    ROM_INDEX,
    SkewedSection,
    TetherArrays,
    TetherDeviation,
    TetherGeometry,
    deviation_arrays,
)
from .modes import Family
from .tether import BeamProps

__all__ = ["ImperfectDevice", "CoupledMode", "condense_in_plane", "identify_modes",
           "analyse_frequencies"]

#: in-plane translations x2, x3: condensed out of the reduced model
CONDENSED_DOFS = (1, 2)
_POLE_EPS = 1e-7  # relative step off a pole when counting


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
        stiffness of :func:`reduced_order.physics.electrostatics.electrostatic_stiffness`, key
        ``"K6"``)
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
        if design.elastic_rotor:
            raise ValueError("the imperfect device's rotor is rigid: tether deviations cannot "
                             "be combined with rotor_model = 1 (elastic)")
        self.design = design
        self.deviations: tuple[TetherDeviation, ...] = deviations
        self._arrays = TetherArrays(design, deviation_arrays(deviations))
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
        """``K(omega) - omega^2 M_R``: zero determinant at the natural frequencies, (6, 6).

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].

        Returns
        -------
        ndarray, shape (6, 6)
            Rows and columns the rotor dofs :data:`DOF_NAMES` [N/m, N, N m/rad].
        """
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
        (:meth:`reduced_order.physics.modes.Family.poles`), of torsion and of extension; the result
        is
        sorted, with repetitions (identical tethers share poles).

        Parameters
        ----------
        omega_max : float
            Largest circular frequency [rad/s].

        Returns
        -------
        ndarray
            The poles ``<= omega_max``, ascending [rad/s].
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

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].

        Returns
        -------
        int
            Number of natural frequencies below ``omega``, with multiplicity.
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

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].

        Returns
        -------
        ndarray, shape (4, 4)
            Condensed dynamic matrix [N/m, N, N m/rad].
        """
        return condense_in_plane(self.dynamic_matrix(omega)[None])[0]


def condense_in_plane(D: np.ndarray) -> np.ndarray:
    """Schur complement of the (x2, x3) block of a batch of 6 x 6 dynamic matrices.

    Parameters
    ----------
    D : ndarray, shape (n, 6, 6)
        Dynamic matrices on the rotor dofs :data:`DOF_NAMES` [N/m, N, N m/rad].

    Returns
    -------
    ndarray, shape (n, 4, 4)
        Symmetrised condensed matrices; rows and columns :data:`ROM_COORDINATES`.
    """
    r, c = list(ROM_INDEX), list(CONDENSED_DOFS)
    Drr = D[:, r][:, :, r]
    Drc = D[:, r][:, :, c]
    Dcc = D[:, c][:, :, c]
    out = Drr - Drc @ np.linalg.solve(Dcc, np.swapaxes(Drc, 1, 2))
    return 0.5 * (out + np.swapaxes(out, 1, 2))


def identify_modes(modes: Sequence[CoupledMode]) -> dict[str, int]:
    """Indices (into ``modes``) of the drive, the two tilt and the bounce modes.

    Greedy on the kinetic-energy shares: the drive has the largest theta1 share, the tilt pair the
    two largest theta2 + theta3 shares among the rest, the bounce the largest x1 share.

    Parameters
    ----------
    modes : sequence of CoupledMode
        Modes of an :class:`ImperfectDevice` (their ``energy_fractions`` and ``omega``).

    Returns
    -------
    dict
        ``drive``, ``tilt``, ``tilt_2``, ``bounce``, and (when both tilts are found)
        ``tilt_low``, ``tilt_high`` (the tilt pair by frequency).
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
    """Circular frequencies of the drive, the two tilt and the bounce modes [rad/s].

    Parameters
    ----------
    device : ImperfectDevice
        The device.
    n_modes : int
        Number of lowest modes computed, among which the four are identified
        (:func:`identify_modes`).

    Returns
    -------
    dict
        ``drive``, ``tilt_low``, ``tilt_high``, ``bounce`` [rad/s].
    """
    modes = device.modes(n_modes)
    ids = identify_modes(modes)
    return {"drive": modes[ids["drive"]].omega, "tilt_low": modes[ids["tilt_low"]].omega,
            "tilt_high": modes[ids["tilt_high"]].omega, "bounce": modes[ids["bounce"]].omega}

