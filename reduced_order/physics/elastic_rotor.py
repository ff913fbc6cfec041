"""Out-of-plane modes of an elastic (Kirchhoff plate) rotor on four exact tethers.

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

Symmetry families. The four tethers at 90 deg couple harmonic ``n`` only with ``n +- 4 k``, and
the mirror ``theta -> -theta`` separates ``cos(n theta)`` from ``sin(n theta)``; at the tethers
``cos(n theta_j)`` and ``sin(n theta_j)`` are 0 or +-1, so each family moves the tethers in one
fixed pattern:

* ``bounce``: ``w = sum W_n(r) cos(n theta)``, ``n = 0, 4, 8, ...``; all four tethers bend
  alike (and its higher modes include the four-nodal-diameter modes with antinodes on the
  tethers);
* ``tilt_e2``: tilt about E2, ``w = sum W_n(r) sin(n theta)``, ``n = 1, 3, 5, ...``; the tethers
  on E3 bend and those on E2 twist;
* ``tilt_e3``: tilt about E3, ``cos(n theta)``, ``n`` odd; the roles of the tethers exchanged.
  It is ``tilt_e2`` turned by 90 deg about E1: the two families have the same frequencies;
* ``saddle_bend``: ``cos(n theta)``, ``n = 2, 6, 10, ...``: two nodal diameters at 45 deg to the
  tethers, the antinodes on them; the tethers bend, in turn up and down, and do not twist;
* ``saddle_twist``: ``sin(n theta)``, ``n = 2, 6, 10, ...``: the nodal diameters run along the
  tethers; the tethers twist, in turn one way and the other, and do not bend;
* ``quad_twist``: ``sin(n theta)``, ``n = 4, 8, ...``: four nodal diameters, two of them along the
  tethers; all four tethers twist alike.

Between them the six families hold every out-of-plane motion. The tethers break the plate's
axial symmetry: ``saddle_bend`` and ``saddle_twist`` (both from the free plate's two-nodal-
diameter pair) have different frequencies, while ``tilt_e2`` and ``tilt_e3`` stay a degenerate
pair. The reduced-order model carries the first mode of ``tilt_e2``, ``tilt_e3`` and ``bounce``
(:data:`ELASTIC_FAMILIES`); :func:`elastic_spectrum` lists the rest below a frequency.

Natural frequencies. With the plate coordinates ``q_n`` of each harmonic, the tip motions
``u = sum_n T_n q_n`` (12 = 4 tethers x 3) and the tethers' block-diagonal dynamic stiffness
``Z(omega)`` [N/m, N, N m], the assembled dynamic stiffness is
``A = sum_n (K_n - omega^2 M_n) + T^T Z T``. It is condensed onto the tips by the plate receptance
``H(omega) = sum_n T_n (K_n - omega^2 M_n)^-1 T_n^T``, summed over the free plate's modes of each
harmonic (``K_n phi = lambda M_n phi``, ``phi^T M_n phi = 1``:
``H = sum (T_n phi)(T_n phi)^T / (lambda - omega^2)``): a frequency is natural where

    det(I + H(omega) Z(omega)) = 0,

a 12 x 12 determinant (Sylvester's identity makes it the assembled determinant divided by the
plate's). The harmonics enter only through ``H``, so hundreds of harmonics are cheap: they are
needed, because the tips' slope and twist feel the plate's local compliance under a line moment,
which the arc mean cuts off only at ``n ~ 1 / alpha``.

The determinant has simple poles where the plate's (``lambda = omega^2``) or the engaged
tethers' dynamic stiffness (their clamped-clamped frequencies) does, and changes sign at each.
Multiplied by ``(-1)^p``, ``p(omega)`` the number of those poles below ``omega``, it changes sign
only at the natural frequencies (:meth:`ElasticRotor.signed_frequency_function`). The number of
natural frequencies below ``omega`` is known exactly, by the Wittrick-Williams count
(:meth:`ElasticRotor.mode_count`):

    J(omega) = p(omega) + pi(Z^-1 + H) - pi(Z),

``pi`` the number of positive eigenvalues: Haynsworth's inertia formula, applied twice to the
bordered matrix ``[[B, T^T], [T, -Z^-1]]`` with ``B = blockdiag(K_n - omega^2 M_n)``, gives the
negative eigenvalues of ``A`` as those of ``B`` (the plate's ``lambda < omega^2``) plus
``pi(Z^-1 + H) - pi(Z)``, and the clamped-clamped frequencies of the tethers the family moves
complete the count. The roots are
bracketed on a grid, the brackets split until each holds one root by ``J``, and refined with
:func:`scipy.optimize.brentq` on the signed determinant: no root is lost between poles, however
close two roots lie.

Mode shapes are the plate coordinates ``q_n = -(K_n - omega^2 M_n)^-1 T_n^T Z u`` of the null
vector ``u``, normalised to unit rotor motion at the joint circle: the mean deflection
``W_0(R) = 1 m`` (bounce) or the rotation of the joint circle ``theta2 = W_1(R) / R = 1 rad``
(tilt about E2, ``w = theta2 r sin(theta)`` when rigid) and ``theta3 = -W_1(R) / R = 1 rad`` (tilt
about E3, ``w = -theta3 r cos(theta)``); the saddle and ``quad_twist`` families, which have no
rigid counterpart, to the rim deflection ``W_n(Ro) = 1 m`` of their lowest harmonic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import brentq

from .annular_plate import AnnularPlate, _quadrature, plate_matrices, radial_basis, rigid_mode_count
from .design import Design, section_properties
from .modes import family as rigid_family
from .tether import tip_matrices_scalar, torsion_tip_stiffness, torsion_wavenumber

__all__ = ["ELASTIC_FAMILIES", "PLATE_FAMILIES", "TETHER_ANGLES", "rotor_plate", "ElasticRotor",
           "ElasticMode", "elastic_frequencies_hz", "SpectrumMode", "ElasticSpectrum",
           "elastic_spectrum"]

#: family: (angular function, lowest harmonic, harmonic step); see the module docstring
_FAMILIES = {"tilt_e2": ("sin", 1, 2), "tilt_e3": ("cos", 1, 2), "bounce": ("cos", 0, 4),
             "saddle_bend": ("cos", 2, 4), "saddle_twist": ("sin", 2, 4),
             "quad_twist": ("sin", 4, 4)}
#: the families whose first mode the reduced-order model carries
ELASTIC_FAMILIES = ("tilt_e2", "tilt_e3", "bounce")
#: every out-of-plane family of the rotor
PLATE_FAMILIES = tuple(_FAMILIES)
#: families with the same frequencies as another (turned by 90 deg about E1): {listed: partner}
_DEGENERATE = {"tilt_e2": "tilt_e3"}
#: the tethers' angles from E2 towards E3 [rad]
TETHER_ANGLES = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)
#: grid intervals of :func:`elastic_spectrum`'s root search
_SPECTRUM_GRID = 12
#: tip degrees of freedom (rows of ``T``) that bend and that twist the tethers
_BENDING_ROWS = np.array([0, 1, 3, 4, 6, 7, 9, 10])
_TWIST_ROWS = np.array([2, 5, 8, 11])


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
    if name not in _FAMILIES:
        raise ValueError(f"family must be one of {PLATE_FAMILIES}, got {name!r}")
    if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, (int, np.integer)) \
            or n_harmonics < 1:
        raise ValueError(f"n_harmonics must be an integer >= 1, got {n_harmonics!r}")
    parity, first, step = _FAMILIES[name]
    return tuple(first + step * k for k in range(n_harmonics)), parity


def _tether_factors(n: int, parity: str) -> tuple[np.ndarray, np.ndarray]:
    """``cos(n theta_j)`` (or ``sin``) and its ``theta`` derivative at the four tethers, exactly
    (0 or +-1 times n: ``n theta_j`` is a multiple of 90 deg)."""
    k = (n * np.arange(4)) % 4
    cos, sin = np.array([1, 0, -1, 0])[k], np.array([0, 1, 0, -1])[k]
    return (cos, -n * sin) if parity == "cos" else (sin, n * cos)


def _positive(A: np.ndarray, scale: np.ndarray) -> int:
    """Number of positive eigenvalues of the symmetric ``A``, by the congruence
    ``diag(scale) A diag(scale)`` (which keeps the inertia and evens out the units)."""
    S = scale[:, None] * A * scale[None, :]
    return int(np.count_nonzero(np.linalg.eigvalsh(0.5 * (S + S.T)) > 0.0))


@lru_cache(maxsize=4)
def _quadrature_basis(plate: AnnularPlate, N: int) -> tuple[np.ndarray, ...]:
    """Gauss radii ``r_g`` [m], weights [m] and the basis ``p_k(r_g)`` with its slope [1/m]."""
    rg, wg = _quadrature(plate, N, None)
    G, G1, _ = radial_basis(plate, N, rg)
    return rg, wg, G, G1


@lru_cache(maxsize=1024)
def _harmonic_matrices(plate: AnnularPlate, n: int, N: int, rotary: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass [kg] and stiffness [N/m] of harmonic ``n`` with the section's rotary inertia
    ``rotary = mu h^2 / 12`` [kg] (0: none), and the free plate's squared frequencies
    [rad^2/s^2]; read-only (shared by the families with the same harmonics)."""
    M, K = plate_matrices(plate, n, N)
    if rotary:
        rg, wg, G, G1 = _quadrature_basis(plate, N)
        cn = 2.0 * math.pi if n == 0 else math.pi
        Mr = rotary * cn * ((G1 * wg * rg) @ G1.T + n * n * ((G * wg / rg) @ G.T))
        M = M + 0.5 * (Mr + Mr.T)
    lam = eigh(K, M, eigvals_only=True)
    for a in (M, K, lam):
        a.flags.writeable = False
    return M, K, lam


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
        One of :data:`PLATE_FAMILIES` (see the module docstring).
    n_harmonics : int
        Number of circumferential harmonics of the family: bounce ``n = 0, 4, ...,
        4 (n_harmonics - 1)``; tilt ``n = 1, 3, ..., 2 n_harmonics - 1``; saddle ``n = 2, 6,
        ..., 4 n_harmonics - 2``; quad_twist ``n = 4, 8, ..., 4 n_harmonics``.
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

    @cached_property
    def rotary_mass(self) -> float:
        """The section's rotary inertia per unit area, ``mu h^2 / 12`` [kg] (0 without
        :attr:`rotary_inertia`)."""
        if not self.rotary_inertia:
            return 0.0
        return self.plate.areal_mass * self.design.thickness**2 / 12.0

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
        Ms, Ks, Ts = [], [], []
        for n in self.harmonics:
            M, K, _ = _harmonic_matrices(plate, n, N, self.rotary_mass)
            s = np.sinc(n * alpha / math.pi)  # the arc mean of cos(n theta), sin(n theta)
            c, dc = (s * f for f in _tether_factors(n, self.parity))
            T = np.empty((4, 3, N))
            T[:, 0, :] = c[:, None] * p
            T[:, 1, :] = -c[:, None] * dp
            T[:, 2, :] = dc[:, None] * p / R
            Ms.append(M)
            Ks.append(K)
            Ts.append(T.reshape(12, N))
        return np.array(Ms), np.array(Ks), np.array(Ts)

    @cached_property
    def free_eigenvalues(self) -> np.ndarray:
        """Squared free-plate frequencies of every harmonic, ``(H, N)`` [rad^2/s^2], ascending
        per harmonic (with the section's rotary inertia when :attr:`rotary_inertia`); the first
        :func:`~reduced_order.physics.annular_plate.rigid_mode_count` of a harmonic are its
        rigid-body modes, zero up to rounding. They are the poles of :meth:`receptance`."""
        return np.array([_harmonic_matrices(self.plate, n, self.N, self.rotary_mass)[2]
                         for n in self.harmonics])

    def plate_pole_count(self, omega: float) -> int:
        """The number of free-plate eigenvalues below ``omega^2`` (:attr:`free_eigenvalues`,
        rigid-body modes included): the poles of :meth:`receptance` below ``omega``.

        An eigenvalue is accurate only to about ``eps`` times its harmonic's largest; where one
        lies that close to ``omega^2`` its side is taken from the sign of
        ``det(K_n - omega^2 M_n)``, factored as :meth:`receptance` solves, so that the count
        and the receptance's poles agree.

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].
        """
        lam = self.free_eigenvalues
        w2 = omega**2
        below = np.count_nonzero(lam < w2, axis=1)
        count = int(below.sum())
        near = np.abs(lam - w2) < 1e3 * np.finfo(float).eps * np.abs(lam[:, -1:])
        M, K, _ = self.matrices
        for i in np.nonzero(near.any(axis=1))[0]:
            sign = np.linalg.slogdet(K[i] - w2 * M[i])[0]
            if sign != (-1.0) ** below[i]:  # one eigenvalue on the other side of omega^2
                nearest = lam[i, np.argmin(np.abs(lam[i] - w2))]
                count += 1 if nearest >= w2 else -1
        return count

    @cached_property
    def engages(self) -> tuple[bool, bool]:
        """Whether the family bends the tethers and whether it twists them."""
        T = self.matrices[2]
        return bool(np.any(T[:, _BENDING_ROWS])), bool(np.any(T[:, _TWIST_ROWS]))

    @cached_property
    def _tethers(self) -> tuple:
        sec = section_properties(self.design)
        beam = rigid_family(self.design, "bounce").beam  # out-of-plane bending (EI2, rho I2)
        return beam, sec.D, sec.rho_I1 + sec.rho_I2

    @cached_property
    def _tip_scale(self) -> np.ndarray:
        """``sqrt`` of the tethers' static tip stiffnesses ``(12 EI / L^3, 4 EI / L, D / L)`` per
        tip degree of freedom: scales the tip matrices to comparable entries."""
        beam, D, _ = self._tethers
        L = beam.L
        return np.tile(np.sqrt([12.0 * beam.EI / L**3, 4.0 * beam.EI / L, D / L]), 4)

    def _tether_block(self, omega: float) -> np.ndarray:
        beam, D, rho_Ip = self._tethers
        (p11, p12, p21, p22), (f11, f12, f21, f22) = tip_matrices_scalar(float(omega), beam)
        Kb = np.array([[f11, f12], [f21, f22]]) @ np.linalg.inv(
            np.array([[p11, p12], [p21, p22]]))
        block = np.zeros((3, 3))
        block[:2, :2] = 0.5 * (Kb + Kb.T)
        block[2, 2] = float(torsion_tip_stiffness(omega, D, rho_Ip, beam.L))
        return block

    def tether_stiffness(self, omega: float) -> np.ndarray:
        """The four tethers' exact tip dynamic stiffness ``Z(omega)``, block diagonal ``(12, 12)``.

        Per tether ``[[K_UU, K_UD, 0], [K_DU, K_DD, 0], [0, 0, K_psi]]`` [N/m, N, N m] on
        ``(U, Delta, psi)``.

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].
        """
        return np.kron(np.eye(4), self._tether_block(omega))

    def tether_poles(self, omega_max: float) -> np.ndarray:
        """The clamped-clamped frequencies below ``omega_max`` of the tethers the family moves
        [rad/s], ascending: bending if it bends them, torsion if it twists them (each counted
        once: the family moves its tethers in one pattern).

        Parameters
        ----------
        omega_max : float
            Upper limit [rad/s].
        """
        bends, twists = self.engages
        poles: list[float] = []
        if bends:
            cc = rigid_family(self.design, "bounce")  # the out-of-plane bending tethers only
            count = 1
            while (found := cc.poles(count))[-1] < omega_max:
                count *= 2
            poles += [float(w) for w in found if w < omega_max]
        if twists:
            beam, D, rho_Ip = self._tethers
            first = math.pi / (beam.L * float(torsion_wavenumber(1.0, D, rho_Ip)))
            poles += [k * first for k in range(1, int(omega_max / first) + 2)
                      if k * first < omega_max]
        return np.sort(np.asarray(poles, dtype=float))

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

    def _evaluate(self, omega: float, tether_poles: np.ndarray, count: bool = True
                  ) -> tuple[float, int]:
        """The signed frequency function and (``count``) the mode count at ``omega``, with the
        tethers' poles of :meth:`tether_poles` (up to at least ``omega``)."""
        H = self.receptance(omega)
        block = self._tether_block(omega)
        Z = np.kron(np.eye(4), block)
        poles = self.plate_pole_count(omega) + int(np.searchsorted(tether_poles, omega))
        g = (-1.0) ** poles * float(np.linalg.det(np.eye(12) + H @ Z))
        if not count:
            return g, 0
        scale = self._tip_scale
        Zinv = np.kron(np.eye(4), np.linalg.inv(block))
        return g, poles + _positive(Zinv + H, scale) - _positive(Z, 1.0 / scale)

    def signed_frequency_function(self, omega: float) -> float:
        """``(-1)^p det(I + H Z)`` [1], ``p`` the number of poles of :meth:`frequency_function`
        below ``omega`` (the free plate's eigenvalues ``lambda < omega^2`` and
        :meth:`tether_poles`): it changes sign at the natural frequencies only.

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s].
        """
        return self._evaluate(omega, self.tether_poles(omega), count=False)[0]

    def mode_count(self, omega: float) -> int:
        """The number of natural frequencies of the family below ``omega`` (Wittrick-Williams,
        module docstring).

        Parameters
        ----------
        omega : float
            Circular frequency [rad/s], not a natural frequency.
        """
        return self._evaluate(omega, self.tether_poles(omega))[1]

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
        lam = self.free_eigenvalues
        first = min(lam[i, rigid_mode_count(n)] for i, n in enumerate(self.harmonics))
        tilt = rigid_family(self.design, "tilt")
        return float(min(math.sqrt(max(first, 0.0)), tilt.poles(1)[0]))

    def natural_frequencies(self, omega_max: float | None = None, grid: int = 48) -> np.ndarray:
        """The natural circular frequencies of the family [rad/s], ascending.

        On a grid (uniform in omega) from ``1e-3`` of the first pole (:meth:`upper_bound`) to
        ``omega_max``, the intervals are split until :meth:`mode_count` finds at most one root
        in each, and the roots refined with brentq on :meth:`signed_frequency_function` (a root
        of multiplicity ``k`` is repeated ``k`` times).

        Parameters
        ----------
        omega_max : float, optional
            Upper limit [rad/s]; just below the first pole by default (the roots free of any
            pole of :meth:`frequency_function` below them).
        grid : int
            Number of grid intervals.
        """
        first = self.upper_bound() * (1.0 - 1e-6)
        hi = first if omega_max is None else float(omega_max)
        lo = 1e-3 * min(first, hi)
        if not (math.isfinite(hi) and hi > lo):
            raise ValueError(f"omega_max must be a finite number above {lo!r} rad/s, "
                             f"got {omega_max!r}")
        poles = self.tether_poles(hi)
        w = np.linspace(lo, hi, grid + 1)
        values = [self._evaluate(x, poles) for x in w]
        roots: list[float] = []

        def signed(x: float) -> float:
            return self._evaluate(x, poles, count=False)[0]

        def isolate(a: float, va: tuple, b: float, vb: tuple) -> None:
            k = vb[1] - va[1]
            if k <= 0:
                return
            if k == 1 and np.sign(va[0]) != np.sign(vb[0]):
                roots.append(brentq(signed, a, b, xtol=1e-12 * b, rtol=1e-14))
            elif b - a <= 1e-13 * b:  # a multiple root (or a root on a pole)
                roots.extend([0.5 * (a + b)] * k)
            else:
                m = 0.5 * (a + b)
                vm = self._evaluate(m, poles)
                isolate(a, va, m, vm)
                isolate(m, vm, b, vb)

        for i in range(grid):
            isolate(w[i], values[i], w[i + 1], values[i + 1])
        return np.sort(np.asarray(roots, dtype=float))

    def first_frequency_hz(self) -> float:
        """The family's first natural frequency below the first pole [Hz] (the tilt or bounce
        mode)."""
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
            Ritz coefficients and tip motions per unit mean deflection (bounce, 1 m), unit
            rotation of the joint circle (tilt, 1 rad) or unit rim deflection of the lowest
            harmonic (the other families, 1 m).
        """
        X, H = self._solves(omega)
        Z = self.tether_stiffness(omega)
        _, _, vt = np.linalg.svd(np.eye(12) + H @ Z)
        q = -np.einsum("hnj,j->hn", X, Z @ vt[-1])
        plate = self.plate
        R = plate.inner_radius
        if self.family == "bounce":
            scale = float(radial_basis(plate, self.N, np.array(R))[0] @ q[0])
        elif self.family in ("tilt_e2", "tilt_e3"):
            W = float(radial_basis(plate, self.N, np.array(R))[0] @ q[self.harmonics.index(1)])
            scale = W / R if self.family == "tilt_e2" else -W / R
        else:
            scale = float(radial_basis(plate, self.N, np.array(plate.outer_radius))[0] @ q[0])
        _, _, T = self.matrices
        tips = np.einsum("hin,hn->i", T, q) / scale
        return ElasticMode(float(omega), self.harmonics, q / scale, tips.reshape(4, 3))

    def deflection(self, mode: ElasticMode, r: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The plate's deflection ``w(r, theta)`` of a mode of this family [m per unit rotor
        motion].

        Parameters
        ----------
        mode : ElasticMode
            A mode from :meth:`mode`.
        r : array_like
            Radii [m], ``R <= r <= Ro``, shape ``(nr,)``.
        theta : array_like
            Angles from E2 towards E3 [rad], shape ``(nt,)``.

        Returns
        -------
        ndarray, shape (nr, nt)
            ``sum_n W_n(r) cos(n theta)`` (or ``sin``).
        """
        r = np.atleast_1d(np.asarray(r, dtype=float))
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        p, _, _ = radial_basis(self.plate, self.N, r)
        W = mode.coefficients @ p  # (harmonics, nr)
        angle = np.outer(np.asarray(mode.harmonics, dtype=float), theta)
        return W.T @ (np.cos(angle) if self.parity == "cos" else np.sin(angle))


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


@dataclass(frozen=True)
class SpectrumMode:
    """One natural mode of the elastic rotor in :func:`elastic_spectrum`.

    Attributes
    ----------
    family : str
        Its family (:data:`PLATE_FAMILIES`; ``"tilt_e2"`` stands for the degenerate pair with
        ``"tilt_e3"``).
    index : int
        Its order in the family, from 1.
    omega : float
        Natural circular frequency [rad/s].
    carried : bool
        Whether the reduced-order model carries it (the first tilt pair and the first bounce).
    multiplicity : int
        2 for the tilt pair (the ``tilt_e3`` mode, the ``tilt_e2`` one turned by 90 deg, has the
        same frequency), else 1.
    rotor : ElasticRotor
        The family's model (for :meth:`shape`).
    """

    family: str
    index: int
    omega: float
    carried: bool
    multiplicity: int
    rotor: ElasticRotor = field(repr=False, compare=False)

    @property
    def frequency_hz(self) -> float:
        """Natural frequency [Hz]."""
        return self.omega / (2.0 * math.pi)

    def shape(self) -> ElasticMode:
        """The mode shape (:meth:`ElasticRotor.mode`)."""
        return self.rotor.mode(self.omega)

    def to_dict(self) -> dict:
        """``family``, ``index``, ``frequency_hz``, ``carried``, ``multiplicity``."""
        return {"family": self.family, "index": self.index, "frequency_hz": self.frequency_hz,
                "carried": self.carried, "multiplicity": self.multiplicity}


@dataclass(frozen=True)
class ElasticSpectrum:
    """The out-of-plane natural modes of the elastic rotor below a frequency.

    Attributes
    ----------
    f_max_hz : float
        Upper limit [Hz].
    modes : tuple of SpectrumMode
        Every mode below ``f_max_hz``, ascending in frequency; a degenerate pair appears once.
    """

    f_max_hz: float
    modes: tuple[SpectrumMode, ...]

    @property
    def carried(self) -> tuple[SpectrumMode, ...]:
        """The modes the reduced-order model carries."""
        return tuple(m for m in self.modes if m.carried)

    @property
    def not_carried(self) -> tuple[SpectrumMode, ...]:
        """The modes the reduced-order model leaves out."""
        return tuple(m for m in self.modes if not m.carried)

    def to_dict(self) -> dict:
        """``f_max_hz`` and ``modes`` (each :meth:`SpectrumMode.to_dict`)."""
        return {"f_max_hz": self.f_max_hz, "modes": [m.to_dict() for m in self.modes]}


def elastic_spectrum(design: Design, f_max_hz: float | None = None, n_harmonics: int = 256,
                     N: int = 32, bending_factor: float | None = None) -> ElasticSpectrum:
    """Every out-of-plane natural mode of the elastic rotor below ``f_max_hz``, by family.

    The families of :data:`PLATE_FAMILIES` (``tilt_e3`` folded into its degenerate partner
    ``tilt_e2``), each solved by :meth:`ElasticRotor.natural_frequencies` up to ``f_max_hz`` on
    a coarse grid (the mode count isolates the roots, whatever the grid).

    Parameters
    ----------
    design : Design
        The device (an annular rotor).
    f_max_hz : float, optional
        Upper limit [Hz]. By default twice the first bounce frequency: the band up to the
        second harmonic of every mode the reduced-order model carries (and so of the drive,
        whose harmonics the tethers' stiffening and the electrostatic forces make), where an
        out-of-plane mode left out of the model could be excited.
    n_harmonics, N : int
        Harmonics per family and radial basis size (:class:`ElasticRotor`).
    bending_factor : float, optional
        Plate bending factor (:func:`rotor_plate`); the design's ``rotor_bending_factor`` by
        default (0 there: the fill factor).

    Returns
    -------
    ElasticSpectrum
        The modes, ascending in frequency, each marked carried or not.
    """
    beta = design.rotor_bending if bending_factor is None else bending_factor
    rotors = {name: ElasticRotor(design, name, n_harmonics, N, beta)
              for name in PLATE_FAMILIES if name not in _DEGENERATE.values()}
    roots: dict[str, np.ndarray] = {}
    if f_max_hz is None:
        roots["bounce"] = rotors["bounce"].natural_frequencies()  # below its first pole
        if roots["bounce"].size == 0:
            raise RuntimeError("bounce: no natural frequency below the first pole")
        f_max_hz = 2.0 * float(roots["bounce"][0]) / (2.0 * math.pi)
        if 2.0 * math.pi * f_max_hz >= rotors["bounce"].upper_bound() * (1.0 - 1e-6):
            del roots["bounce"]  # the roots above the first pole are wanted too
    elif isinstance(f_max_hz, bool) or not isinstance(f_max_hz, (int, float)) \
            or not (math.isfinite(f_max_hz) and f_max_hz > 0.0):
        raise ValueError(f"f_max_hz must be a finite positive number, got {f_max_hz!r}")
    w_max = 2.0 * math.pi * f_max_hz
    for name, er in rotors.items():
        if name not in roots:
            roots[name] = er.natural_frequencies(w_max, grid=_SPECTRUM_GRID)
    modes = [SpectrumMode(name, index, float(w), name in ELASTIC_FAMILIES and index == 1,
                          2 if name in _DEGENERATE else 1, rotors[name])
             for name, found in roots.items()
             for index, w in enumerate(found[found < w_max], 1)]
    return ElasticSpectrum(float(f_max_hz), tuple(sorted(modes, key=lambda m: m.omega)))
