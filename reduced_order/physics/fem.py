"""Finite-element model of the drive, tilt and bounce families: an independent check.

The exact solver (:mod:`reduced_order.physics.modes`) finds the roots of the rotor equation built
from the
tethers' exact dynamic stiffness. This module discretises the same energies instead,

    V = sum 1/2 int [EI delta'^2 + KGA (u' + delta)^2] dx + sum 1/2 int D psi'^2 dx,
    T = 1/2 J q_t^2 + sum 1/2 int (lam u_t^2 + rhoI delta_t^2) dx + sum 1/2 int rhoIp psi_t^2 dx,

(shear force ``n = KGA (delta + u')``, moment ``m = EI delta'``), and solves the generalised
eigenvalue problem ``K v = omega^2 M v`` with :func:`scipy.linalg.eigh`. Only the section
properties (:func:`reduced_order.physics.design.section_properties`) and the rotor's mass
properties are
shared with the exact solver; the tip kinematics are restated here from the exact solver:

* drive: four tethers bending in plane (EI1, rho I1), ``u(L) = -R theta1``, ``delta(L) = theta1``,
  rotor inertia J1;
* tilt about E2, in ``phi = -theta2``: two tethers bending out of plane (EI2, rho I2) with
  ``u(L) = -R phi``, ``delta(L) = phi``, and two twisting tethers (D, rho (I1 + I2)) with
  ``psi(L) = phi``; rotor inertia J2;
* bounce: four tethers bending out of plane with the guided tip ``u(L) = X``, ``delta(L) = 0``;
  rotor mass m.

Every tether is clamped at its anchor (x = 0). The tip conditions are imposed exactly, by
expressing the tip degrees of freedom through the rotor coordinate ``q`` (theta1, phi or X), so the
model is a conforming Rayleigh-Ritz discretisation of the family's energies.

Elements
--------
Bending, ``element="lagrange"`` (default): equal-order Lagrange elements of degree ``order = p``
(default 3) on Gauss-Lobatto nodes, ``(u, delta)`` at every node, stiffness and consistent mass
(translational ``lam`` and rotary ``rhoI`` inertia) integrated exactly. The static tip-loaded
shape (``u`` cubic, ``delta`` quadratic) lies in the space for ``p >= 3``, so the first (nearly
static) mode is accurate on any mesh. ``p = 1, 2`` lock in shear on these slender tethers: use
``p >= 3``.

Bending, ``element="iie"``: the two-node "interdependent interpolation" element (Reddy, Comput.
Methods Appl. Mech. Engrg. 149 (1997) 113-132), whose shape functions are the exact static
solutions on the element (``delta`` quadratic, ``u`` cubic, ``KGA (u' + delta) = EI delta''``):
exact static stiffness for any mesh, no locking, consistent mass from the same shape functions. It
is the element to use in the shear-rigid limit (``KGA`` -> infinity: it becomes the Hermite cubic
Rayleigh-beam element), where the equal-order Lagrange element locks and loses conditioning.

Torsion: Lagrange elements of degree ``order`` (``order = 1``: the classical linear element), with
``D`` and ``rho (I1 + I2)``, consistent mass.

Convergence (measured in ``tests/test_fem_convergence.py``; ``h = L / n_elements``): the model is
a conforming Rayleigh-Ritz discretisation with consistent mass, so every FE eigenvalue is an upper
bound of the exact one (min-max principle) and, for the Lagrange elements, whose spaces are nested
under mesh halving, decreases monotonically with refinement. The frequency error is

* Lagrange degree p: ``O(h^(2p))`` asymptotically (local orders 3.8, 4.5, 5.1, 5.7, 6.0 for
  p = 3 and n_elements = 2 ... 64). While the elements are longer than a few
  ``sqrt(EI / KGA)`` (~1 um here), the near-Kirchhoff shear constraint makes them behave like
  degree ``p - 1``, hence the pre-asymptotic ``h^(2p-2)``.
* IIE: ``~h^4`` on coarse meshes, ``h^2`` asymptotically, because the shear strain is constant on
  each element (the crossover is again at ``h ~ sqrt(EI / KGA)``).
* Torsion of degree p: ``O(h^(2p))``; it weighs little in the tilt modes.

Numerics
--------
The lowest eigenvalues are ~1e13 times smaller than the largest (the Timoshenko shear cut-off of
the short elements), so the problem is solved in flexibility form ``M v = mu K v``,
``mu = 1/omega^2``, after scaling every dof by ``1/sqrt(M_ii)``; the stiffness form loses ~6
digits. What remains is the conditioning of the assembled matrices themselves (relative
perturbations of 1e-16 in the entries of ``K`` move the first eigenvalue by ~1e-10): a relative
round-off floor of ~1e-10 (20 elements) to ~1e-9 (100 elements) for the first frequency.

Symmetric reduction
-------------------
A family's exact rotor equation assumes that all tethers of one kind deform alike. By default
(``tethers="symmetric"``) the model assembles one bending tether (and one torsion tether) with its
energies multiplied by the number of such tethers: the family's symmetric subspace, whose spectrum
is that of the exact rotor equation. ``tethers="all"`` assembles every tether separately; its
spectrum adds, for each group of ``n`` identical tethers, the clamped-clamped spectrum of one
tether with multiplicity ``n - 1`` (tethers moving against each other with the rotor at rest).

Numerics
--------
The lowest eigenvalues are ~1e13 times smaller than the largest (the Timoshenko shear cut-off of
the short elements), so the problem is solved in flexibility form ``M v = mu K v``, ``mu =
1/omega^2``, after a symmetric diagonal scaling: the wanted largest ``mu`` then carry a relative
error of order machine precision, where the stiffness form would lose several digits.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import scipy.linalg

from .design import Design, section_properties

__all__ = [
    "FAMILIES", "FEFamily", "FEMatrices", "FEModes", "timoshenko_element",
    "iie_timoshenko_element", "torsion_element", "fe_family", "fem_matrices", "fem_modes",
    "fem_frequencies", "clamped_clamped_frequencies",
]

FAMILIES = ("drive", "tilt", "bounce")


@dataclass(frozen=True)
class FEFamily:
    """Tether groups, tip kinematics and rotor inertia of one family (as in the exact solver).

    Attributes
    ----------
    name : str
        ``"drive"``, ``"tilt"`` or ``"bounce"``.
    L : float
        Tether length [m].
    EI, KGA, lam, rhoI : float
        Bending rigidity [N m^2], shear rigidity [N], mass per length [kg/m] and rotary inertia
        per length [kg m] of the bending tethers in the family's plane.
    n_bend : int
        Number of bending tethers.
    tip : tuple of float
        ``(u(L), delta(L))`` of a bending tether per unit rotor coordinate.
    inertia : float
        Rotor inertia on the rotor coordinate: J1, J2 [kg m^2] or m [kg].
    n_torsion : int
        Number of twisting tethers (tilt: 2), each with ``psi(L) = q``.
    D, rho_Ip : float
        Torsional rigidity [N m^2] and polar rotary inertia per length [kg m].
    """

    name: str
    L: float
    EI: float
    KGA: float
    lam: float
    rhoI: float
    n_bend: int
    tip: tuple[float, float]
    inertia: float
    n_torsion: int = 0
    D: float = 0.0
    rho_Ip: float = 0.0


def fe_family(design: Design, name: str) -> FEFamily:
    """The FE description of family ``name`` of ``design`` (see the module docstring).

    Parameters
    ----------
    design : Design
        The device.
    name : {"drive", "tilt", "bounce"}
        The family.

    Returns
    -------
    FEFamily
    """
    sec = section_properties(design)
    rotor = design.rotor_mass_properties
    L, R = design.tether_length, design.attach_radius
    if name == "drive":
        return FEFamily("drive", L, sec.EI1, sec.KGA, sec.lam, sec.rho_I1, 4, (-R, 1.0), rotor.J1)
    if name == "tilt":
        return FEFamily("tilt", L, sec.EI2, sec.KGA, sec.lam, sec.rho_I2, 2, (-R, 1.0), rotor.J2,
                        n_torsion=2, D=sec.D, rho_Ip=sec.rho_I1 + sec.rho_I2)
    if name == "bounce":
        return FEFamily("bounce", L, sec.EI2, sec.KGA, sec.lam, sec.rho_I2, 4, (1.0, 0.0),
                        rotor.mass)
    raise ValueError(f"family must be one of {FAMILIES}, got {name!r}")


@cache
def _lagrange(order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lagrange basis of degree ``order`` on Gauss-Lobatto nodes of [0, 1], at Gauss points.

    Returns
    -------
    nodes, N, dN, w : ndarray
        Nodes on [0, 1] (ends first and last), basis values ``N[g, a]`` and derivatives
        ``dN[g, a] = dN_a/dxi`` at ``order + 2`` Gauss points (exact for the degree-2p integrands),
        and the Gauss weights on [0, 1].
    """
    if not isinstance(order, (int, np.integer)) or order < 1:
        raise ValueError(f"element order must be a positive integer, got {order!r}")
    leg = np.polynomial.legendre
    inner = np.sort(leg.Legendre.basis(order).deriv().roots().real) if order > 1 else []
    t = np.concatenate([[-1.0], inner, [1.0]])  # Gauss-Lobatto nodes on [-1, 1]
    C = np.linalg.inv(leg.legvander(t, order))  # Legendre coefficients of the basis functions
    xg, wg = leg.leggauss(order + 2)
    N = leg.legvander(xg, order) @ C
    dN = 2.0 * leg.legvander(xg, order - 1) @ leg.legder(C, axis=0)  # d/dxi = 2 d/dt
    out = (0.5 * (t + 1.0), N, dN, 0.5 * wg)
    for a in out:
        a.flags.writeable = False  # cached: shared between calls
    return out


def timoshenko_element(EI: float, KGA: float, lam: float, rhoI: float, h: float, order: int = 3
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of a Lagrange Timoshenko element of degree ``order``.

    ``u`` and ``delta`` are both interpolated by the degree-p Lagrange polynomials on the
    ``p + 1`` Gauss-Lobatto nodes of the element (equal-order, conforming). Stiffness and mass are
    integrated exactly (``p + 2`` Gauss points), so the model is a Rayleigh-Ritz discretisation:
    FE eigenvalues are upper bounds and converge as ``h^(2p)``.

    Parameters
    ----------
    EI : float
        Bending rigidity [N m^2].
    KGA : float
        Shear rigidity [N].
    lam : float
        Mass per length [kg/m].
    rhoI : float
        Rotary inertia per length [kg m].
    h : float
        Element length [m].
    order : int
        Polynomial degree p >= 1 (p = 1 and 2 lock in shear on slender tethers; use p >= 3).

    Returns
    -------
    K, M : ndarray, shape (2 (p + 1), 2 (p + 1))
        For the element dofs ``(u_0, delta_0, u_1, delta_1, ..., u_p, delta_p)`` (nodes in
        increasing x) [m, rad]; SI units.
    """
    _, N, dN, w = _lagrange(order)
    n = 2 * N.shape[1]
    Nu, Nd, dNu, dNd = (np.zeros((N.shape[0], n)) for _ in range(4))
    Nu[:, 0::2], Nd[:, 1::2] = N, N
    dNu[:, 0::2], dNd[:, 1::2] = dN / h, dN / h  # d/dx = (1/h) d/dxi
    gamma = dNu + Nd  # shear strain u' + delta
    K = h * (EI * (dNd.T * w) @ dNd + KGA * (gamma.T * w) @ gamma)
    M = h * (lam * (Nu.T * w) @ Nu + rhoI * (Nd.T * w) @ Nd)
    return K, M


def iie_timoshenko_element(EI: float, KGA: float, lam: float, rhoI: float, h: float
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of the two-node interdependent-interpolation element.

    The shape functions (Reddy 1997) span the static solutions on the element: with
    ``xi = x / h`` and ``Phi = EI / (KGA h^2)``,

        delta = a1 + a2 xi + a3 xi^2 / 2,
        u / h = a0 + (Phi a3 - a1) xi - a2 xi^2 / 2 - a3 xi^3 / 6,

    so that ``KGA (u' + delta) = EI delta''`` (a constant shear force) holds exactly; the
    coefficients follow from the nodal values ``(u(0), delta(0), u(h), delta(h))``. The stiffness
    is the exact static stiffness of the Timoshenko element (no shear locking). The mass matrix
    is consistent (same shape functions, integrated exactly). Because the shear strain is
    constant on each element, the frequency error is ``O(h^4)`` on coarse meshes but ``O(h^2)``
    asymptotically.

    Parameters
    ----------
    EI : float
        Bending rigidity [N m^2].
    KGA : float
        Shear rigidity [N].
    lam : float
        Mass per length [kg/m].
    rhoI : float
        Rotary inertia per length [kg m].
    h : float
        Element length [m].

    Returns
    -------
    K, M : ndarray, shape (4, 4)
        For the element dofs ``(u0, delta0, u1, delta1)`` [m, rad]; SI units.
    """
    Phi = EI / (KGA * h * h)

    def basis(xi: np.ndarray) -> dict[str, np.ndarray]:
        # rows: quantity at xi; columns: a0..a3; "u" is u/h, "du" is du/dx, "dd" is d(delta)/dxi
        one, z = np.ones_like(xi), np.zeros_like(xi)
        return {
            "u": np.stack([one, -xi, -xi**2 / 2, Phi * xi - xi**3 / 6], axis=-1),
            "du": np.stack([z, -one, -xi, Phi - xi**2 / 2], axis=-1),
            "d": np.stack([z, one, xi, xi**2 / 2], axis=-1),
            "dd": np.stack([z, z, one, xi], axis=-1),
        }

    ends = basis(np.array([0.0, 1.0]))
    A = np.stack([ends["u"][0], ends["d"][0], ends["u"][1], ends["d"][1]])
    Ainv = np.linalg.inv(A)  # dimensionless dofs (u0/h, delta0, u1/h, delta1) -> a
    xg, w = np.polynomial.legendre.leggauss(5)  # exact for the degree-6 mass integrand
    xg, w = 0.5 * (xg + 1.0), 0.5 * w
    g = basis(xg)
    Nu, Ndu, Nd, Ndd = (g[k] @ Ainv for k in ("u", "du", "d", "dd"))
    gamma = Ndu + Nd  # shear strain u' + delta (constant on the element)
    Kn = (EI / h) * (Ndd.T * w) @ Ndd + (KGA * h) * (gamma.T * w) @ gamma
    Mn = (lam * h**3) * (Nu.T * w) @ Nu + (rhoI * h) * (Nd.T * w) @ Nd
    s = np.array([1.0 / h, 1.0, 1.0 / h, 1.0])  # physical dofs -> dimensionless dofs
    return Kn * np.outer(s, s), Mn * np.outer(s, s)


def torsion_element(D: float, rho_Ip: float, h: float, order: int = 1
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of a Lagrange St Venant torsion element.

    Parameters
    ----------
    D : float
        Torsional rigidity [N m^2].
    rho_Ip : float
        Polar rotary inertia per length ``rho (I1 + I2)`` [kg m].
    h : float
        Element length [m].
    order : int
        Polynomial degree p >= 1 on the Gauss-Lobatto nodes (1: linear, the classical
        ``D/h [[1, -1], [-1, 1]]``, ``rho Ip h / 6 [[2, 1], [1, 2]]``).

    Returns
    -------
    K, M : ndarray, shape (p + 1, p + 1)
        [N m/rad] and [kg m^2], nodes in increasing x.
    """
    _, N, dN, w = _lagrange(order)
    return (D / h) * (dN.T * w) @ dN, (rho_Ip * h) * (N.T * w) @ N


def _assemble(Ke: np.ndarray, Me: np.ndarray, n_elements: int, per_node: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """Assemble identical elements in a chain (element end node = next element's start node)."""
    step = Ke.shape[0] - per_node
    n = step * n_elements + per_node
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e in range(n_elements):
        sl = slice(step * e, step * e + Ke.shape[0])
        K[sl, sl] += Ke
        M[sl, sl] += Me
    return K, M


def _bending_tether(fam: FEFamily, n_elements: int, order: int, element: str
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Assembled matrices of one free-free bending tether, dofs (u_i, delta_i) along x."""
    h = fam.L / n_elements
    if element == "lagrange":
        Ke, Me = timoshenko_element(fam.EI, fam.KGA, fam.lam, fam.rhoI, h, order)
    elif element == "iie":
        Ke, Me = iie_timoshenko_element(fam.EI, fam.KGA, fam.lam, fam.rhoI, h)
    else:
        raise ValueError(f"element must be 'lagrange' or 'iie', got {element!r}")
    return _assemble(Ke, Me, n_elements, 2)


def _torsion_tether(fam: FEFamily, n_elements: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Assembled matrices of one free-free torsion tether, nodes in increasing x."""
    Ke, Me = torsion_element(fam.D, fam.rho_Ip, fam.L / n_elements, order)
    return _assemble(Ke, Me, n_elements, 1)


@dataclass(frozen=True)
class FEMatrices:
    """Assembled stiffness and mass of one family.

    Attributes
    ----------
    family : FEFamily
        The family.
    n_elements : int
        Elements per tether (uniform mesh).
    order : int
        Polynomial degree of the Lagrange bending elements and of the torsion elements.
    element : str
        Bending element: ``"lagrange"`` or ``"iie"``.
    tethers : str
        ``"symmetric"`` or ``"all"``.
    K, M : ndarray
        Stiffness and mass matrices (SI units; symmetric positive definite: the tethers are
        clamped).
    rotor_dof : int
        Index of the rotor coordinate ``q`` (the last dof).
    """

    family: FEFamily
    n_elements: int
    order: int
    element: str
    tethers: str
    K: np.ndarray
    M: np.ndarray
    rotor_dof: int


def fem_matrices(design: Design | FEFamily, name: str | None, n_elements: int, order: int = 3,
                 element: str = "lagrange", tethers: str = "symmetric") -> FEMatrices:
    """Assemble the FE model of one family.

    Dofs: for each assembled bending tether the ``(u, delta)`` of its nodes strictly between the
    anchor (clamped) and the tip (tied to the rotor), in increasing x; then those of each torsion
    tether (``psi``); last the rotor coordinate ``q`` (theta1 [rad], phi = -theta2 [rad] or
    X [m]).

    Parameters
    ----------
    design : Design or FEFamily
        The device, or directly a family description (then ``name`` is ignored).
    name : {"drive", "tilt", "bounce"}
        The family.
    n_elements : int
        Number of equal elements per tether (>= 1).
    order : int
        Polynomial degree of the Lagrange bending elements and of the torsion elements.
    element : {"lagrange", "iie"}
        Bending element: equal-order Lagrange (:func:`timoshenko_element`) or the two-node
        interdependent-interpolation element (:func:`iie_timoshenko_element`, ``order`` then
        applies to the torsion elements only).
    tethers : {"symmetric", "all"}
        ``"symmetric"``: one tether per group, energies times the group size (the family's
        symmetric subspace, as in the exact rotor equation); ``"all"``: every tether separately.

    Returns
    -------
    FEMatrices
    """
    if not isinstance(n_elements, (int, np.integer)) or n_elements < 1:
        raise ValueError(f"n_elements must be a positive integer, got {n_elements!r}")
    if tethers not in ("symmetric", "all"):
        raise ValueError(f"tethers must be 'symmetric' or 'all', got {tethers!r}")
    fam = design if isinstance(design, FEFamily) else fe_family(design, str(name))
    groups = []  # (K_tether, M_tether, tip vector, count, dofs per node)
    Kb, Mb = _bending_tether(fam, n_elements, order, element)
    groups.append((Kb, Mb, np.asarray(fam.tip, dtype=float), fam.n_bend, 2))
    if fam.n_torsion:
        Kt, Mt = _torsion_tether(fam, n_elements, order)
        groups.append((Kt, Mt, np.array([1.0]), fam.n_torsion, 1))
    blocks = []  # (K_tether, M_tether, tip, energy weight, dofs per node)
    for Kt_, Mt_, tip, count, per_node in groups:
        copies, weight = (1, float(count)) if tethers == "symmetric" else (count, 1.0)
        blocks += [(Kt_, Mt_, tip, weight, per_node)] * copies
    n_free = [blk[0].shape[0] - 2 * blk[4] for blk in blocks]
    ndof = sum(n_free) + 1
    K, M = np.zeros((ndof, ndof)), np.zeros((ndof, ndof))
    M[-1, -1] = fam.inertia
    offset = 0
    for (Kt_, Mt_, tip, weight, per_node), nf in zip(blocks, n_free):
        # tether dofs = T @ global dofs: anchor node dropped, interior identity, tip = tip * q
        T = np.zeros((Kt_.shape[0], ndof))
        T[per_node:per_node + nf, offset:offset + nf] = np.eye(nf)
        T[per_node + nf:, -1] = tip
        K += weight * T.T @ Kt_ @ T
        M += weight * T.T @ Mt_ @ T
        offset += nf
    return FEMatrices(fam, int(n_elements), int(order), element, tethers, K, M, ndof - 1)


def _lowest(K: np.ndarray, M: np.ndarray, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``n_modes`` eigenpairs ``(omega^2, v)`` of ``K v = omega^2 M v``.

    Solved as ``M v = mu K v`` (largest ``mu = 1 / omega^2``) after scaling every dof by
    ``1 / sqrt(M_ii)``; see the module docstring.
    """
    s = 1.0 / np.sqrt(np.diag(M))
    Ks, Ms = K * np.outer(s, s), M * np.outer(s, s)
    n = K.shape[0]
    n_modes = min(n_modes, n)
    mu, V = scipy.linalg.eigh(Ms, Ks, subset_by_index=[n - n_modes, n - 1])
    order = np.argsort(mu)[::-1]
    return 1.0 / mu[order], V[:, order] * s[:, None]


@dataclass(frozen=True)
class FEModes:
    """The lowest FE modes of one family.

    Attributes
    ----------
    frequency_hz : ndarray
        Natural frequencies [Hz], ascending.
    modal_mass : ndarray
        ``v^T M v`` of each mode normalised to unit rotor motion (``q = 1``) [kg m^2 or kg];
        compare :attr:`reduced_order.physics.modes.Mode.modal_mass`.
    modal_stiffness : ndarray
        ``v^T K v`` of the same vectors [N m/rad or N/m] (``= omega^2 modal_mass``).
    vectors : ndarray, shape (ndof, n_modes)
        Mode vectors normalised to unit rotor motion.
    matrices : FEMatrices
        The assembled model.
    """

    frequency_hz: np.ndarray
    modal_mass: np.ndarray
    modal_stiffness: np.ndarray
    vectors: np.ndarray
    matrices: FEMatrices


def fem_modes(design: Design | FEFamily, name: str | None, n_elements: int, n_modes: int = 3,
              order: int = 3, element: str = "lagrange") -> FEModes:
    """Lowest FE modes of family ``name`` in its symmetric subspace.

    Parameters
    ----------
    design : Design or FEFamily
        The device, or a family description (then ``name`` is ignored).
    name : {"drive", "tilt", "bounce"}
        The family.
    n_elements : int
        Elements per tether.
    n_modes : int
        Number of modes (>= 1).
    order, element
        See :func:`fem_matrices`.

    Returns
    -------
    FEModes
    """
    if n_modes < 1:
        raise ValueError(f"n_modes must be at least 1, got {n_modes!r}")
    mats = fem_matrices(design, name, n_elements, order, element, "symmetric")
    w2, V = _lowest(mats.K, mats.M, n_modes)
    V = V / V[mats.rotor_dof]
    mass = np.einsum("im,ij,jm->m", V, mats.M, V)
    stiffness = np.einsum("im,ij,jm->m", V, mats.K, V)
    return FEModes(np.sqrt(w2) / (2.0 * np.pi), mass, stiffness, V, mats)


def fem_frequencies(design: Design | FEFamily, name: str | None, n_elements: int,
                    n_modes: int = 3, order: int = 3, element: str = "lagrange",
                    tethers: str = "symmetric") -> np.ndarray:
    """Lowest FE natural frequencies of family ``name`` [Hz].

    Parameters
    ----------
    design : Design or FEFamily
        The device, or a family description (then ``name`` is ignored).
    name : {"drive", "tilt", "bounce"}
        The family.
    n_elements : int
        Elements per tether.
    n_modes : int
        Number of frequencies (>= 1).
    order, element, tethers
        See :func:`fem_matrices`. With ``tethers="all"`` the spectrum also holds the tethers'
        clamped-clamped modes with the rotor at rest.

    Returns
    -------
    ndarray
        Frequencies in Hz, ascending. They are upper bounds of the exact ones and converge to
        the roots of :meth:`reduced_order.physics.modes.Family.natural_frequencies` as ``h^(2p)``
        (Lagrange elements of degree p).
    """
    if n_modes < 1:
        raise ValueError(f"n_modes must be at least 1, got {n_modes!r}")
    mats = fem_matrices(design, name, n_elements, order, element, tethers)
    w2, _ = _lowest(mats.K, mats.M, n_modes)
    return np.sqrt(w2) / (2.0 * np.pi)


def clamped_clamped_frequencies(design: Design | FEFamily, name: str | None, n_elements: int,
                                n_modes: int = 3, kind: str = "bending", order: int = 3,
                                element: str = "lagrange") -> np.ndarray:
    """FE clamped-clamped frequencies of one tether of family ``name`` [Hz].

    These approximate the poles of the exact rotor equation; they are also the extra modes of
    the ``tethers="all"`` assembly (tethers moving against each other with the rotor at rest).

    Parameters
    ----------
    design : Design or FEFamily
        The device, or a family description (then ``name`` is ignored).
    name : {"drive", "tilt", "bounce"}
        The family (selects the bending plane).
    n_elements : int
        Elements per tether (``order * n_elements >= 2``).
    n_modes : int
        Number of frequencies.
    kind : {"bending", "torsion"}
        A bending tether, or (tilt) a torsion tether.
    order, element
        See :func:`fem_matrices`.

    Returns
    -------
    ndarray
        Frequencies in Hz, ascending.
    """
    fam = design if isinstance(design, FEFamily) else fe_family(design, str(name))
    if kind == "bending":
        K, M = _bending_tether(fam, n_elements, order, element)
        free = slice(2, -2)
    elif kind == "torsion":
        if not fam.n_torsion:
            raise ValueError(f"family {fam.name!r} has no torsion tethers")
        K, M = _torsion_tether(fam, n_elements, order)
        free = slice(1, -1)
    else:
        raise ValueError(f"kind must be 'bending' or 'torsion', got {kind!r}")
    w2, _ = _lowest(K[free, free], M[free, free], n_modes)
    return np.sqrt(w2) / (2.0 * np.pi)
