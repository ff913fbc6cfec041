"""Geometrically nonlinear beam FE of a drive tether: an independent check of the nonlinear rod.

:mod:`reduced_order.physics.nonlinear_tether` solves the tensioned tether in closed form at the
von Karman level (moderate rotations, constant axial force). This module discretises the same
tether without either assumption: a planar *corotational* beam (Crisfield, Non-linear Finite
Element Analysis of Solids and Structures, vol. 1, ch. 7), exact in the rigid-body motion of
every element, with large rotations and a varying axial force, solved by static energy
minimisation (Newton's method with a backtracking line search on the energy).

Element (two nodes, dofs ``(u_x, u_y, psi)`` at each, reference length ``l0 = L / n``): the
current chord ``d = (l0 + du_x, du_y)`` has length ``l`` and angle ``beta``; the local
rotations are ``psi_a - beta`` and ``psi_b - beta``. The energy is

    e = E A (l - l0)^2 / (2 l0) + 1/2 [t_a, t_b] K_b [t_a, t_b]^T,
    K_b = E I / (l0 (1 + Phi)) [[4 + Phi, 2 - Phi], [2 - Phi, 4 + Phi]],  Phi = 12 EI / (KGA l0^2),

the exact local Timoshenko stiffness, so the linear limit is exact on any mesh and the mesh
error is that of the geometry (chord instead of arc), ``O(h^2)``. Gradient and Hessian are
analytic (``dl/dd = d / l``, ``dbeta/dd = (-d_y, d_x) / l^2`` and their derivatives).

The drive tether in its own plane (x from the anchor to the rotor, y = -u2): anchor clamped,
rotor end on the rigid rotor rotated by theta about its centre at ``x = L - R``:
``u_x = R (cos(theta) - 1)``, ``u_y = R sin(theta)``, ``psi = theta``. The torque on the rotor is
the reaction at the tip projected on the tip's motion, ``tau = r . d(tip)/dtheta`` (the
derivative of the minimised energy, the envelope theorem), times the four tethers.

numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..results import Result
from .design import Design, section_properties

__all__ = ["CorotationalTether", "FEDriveCurve", "corotational_tether", "element_energy",
           "solve_tip", "fe_drive_curve"]


@dataclass(frozen=True)
class CorotationalTether:
    """A clamped-base planar corotational tether mesh.

    Attributes
    ----------
    L : float
        Length [m].
    EA, EI, KGA : float
        Axial [N], bending [N m^2] and shear [N] rigidities.
    n_elements : int
        Number of equal elements.
    """

    L: float
    EA: float
    EI: float
    KGA: float
    n_elements: int

    @property
    def l0(self) -> float:
        """Element reference length [m]."""
        return self.L / self.n_elements

    @property
    def bending_matrix(self) -> np.ndarray:
        """Local Timoshenko bending stiffness ``K_b`` of an element [N m/rad]."""
        phi = 12.0 * self.EI / (self.KGA * self.l0**2)
        return self.EI / (self.l0 * (1.0 + phi)) * np.array([[4.0 + phi, 2.0 - phi],
                                                             [2.0 - phi, 4.0 + phi]])


def corotational_tether(design: Design, n_elements: int) -> CorotationalTether:
    """The in-plane (drive) tether of ``design`` meshed with ``n_elements`` elements.

    Parameters
    ----------
    design : Design
        The device (EI1: bending in plane).
    n_elements : int
        Elements per tether (>= 1).

    Returns
    -------
    CorotationalTether
    """
    if not isinstance(n_elements, (int, np.integer)) or n_elements < 1:
        raise ValueError(f"n_elements must be a positive integer, got {n_elements!r}")
    sec = section_properties(design)
    return CorotationalTether(design.tether_length, design.youngs_modulus * sec.A, sec.EI1,
                              sec.KGA, int(n_elements))


def element_energy(mesh: CorotationalTether, q: np.ndarray, derivatives: bool = True
                   ) -> tuple[float, np.ndarray | None, np.ndarray | None, np.ndarray]:
    """Energy of the mesh at nodal displacements ``q`` and its gradient and Hessian.

    Parameters
    ----------
    mesh : CorotationalTether
        The mesh.
    q : ndarray, shape (3 (n + 1),)
        ``(u_x, u_y, psi)`` of every node, anchor first [m, m, rad].
    derivatives : bool
        Also return the gradient and Hessian.

    Returns
    -------
    energy : float
        Strain energy [J].
    gradient : ndarray or None
        ``dE/dq`` [N, N, N m].
    hessian : ndarray or None
        ``d2E/dq2``, dense.
    axial_force : ndarray
        ``E A (l - l0) / l0`` of each element [N].
    """
    n, l0 = mesh.n_elements, mesh.l0
    Q = q.reshape(n + 1, 3)
    dx = l0 + Q[1:, 0] - Q[:-1, 0]
    dy = Q[1:, 1] - Q[:-1, 1]
    ux = Q[1:, 0] - Q[:-1, 0]
    l2 = dx * dx + dy * dy
    l = np.sqrt(l2)
    stretch = (ux * (2.0 * l0 + ux) + dy * dy) / (l + l0)  # l - l0 without cancellation
    beta = np.arctan2(dy, dx)
    t = np.stack([Q[:-1, 2] - beta, Q[1:, 2] - beta], axis=-1)  # local rotations
    Kb = mesh.bending_matrix
    m = t @ Kb  # local end moments (Kb symmetric)
    N = mesh.EA * stretch / l0
    energy = float(np.sum(0.5 * N * stretch) + 0.5 * np.sum(t * m))
    if not derivatives:
        return energy, None, None, N
    # element quantities in z = (d_x, d_y, psi_a, psi_b)
    grad_l = np.stack([dx, dy], axis=-1) / l[:, None]
    grad_b = np.stack([-dy, dx], axis=-1) / l2[:, None]
    msum = m[:, 0] + m[:, 1]
    gz = np.concatenate([N[:, None] * grad_l - msum[:, None] * grad_b, m], axis=-1)
    eye = np.eye(2)
    hess_l = (eye - grad_l[:, :, None] * grad_l[:, None, :]) / l[:, None, None]
    hess_b = np.stack([np.stack([2 * dx * dy, dy * dy - dx * dx], -1),
                       np.stack([dy * dy - dx * dx, -2 * dx * dy], -1)], -2) / (l2 * l2)[:, None,
                                                                                          None]
    # t = [psi_a, psi_b] - beta: dt/dz = [[-grad_b, 1, 0], [-grad_b, 0, 1]]
    J = np.zeros((n, 2, 4))
    J[:, :, :2] = -grad_b[:, None, :]
    J[:, 0, 2] = J[:, 1, 3] = 1.0
    Hz = np.einsum("eai,ab,ebj->eij", J, Kb, J)
    Hz[:, :2, :2] += (mesh.EA / l0) * grad_l[:, :, None] * grad_l[:, None, :]
    Hz[:, :2, :2] += N[:, None, None] * hess_l - msum[:, None, None] * hess_b
    # z -> element dofs (ux_a, uy_a, psi_a, ux_b, uy_b, psi_b)
    T = np.zeros((4, 6))
    T[0, 0], T[0, 3], T[1, 1], T[1, 4], T[2, 2], T[3, 5] = -1, 1, -1, 1, 1, 1
    ge = gz @ T
    He = np.einsum("ia,eij,jb->eab", T, Hz, T)
    ndof = 3 * (n + 1)
    idx = 3 * np.arange(n)[:, None] + np.arange(6)[None, :]
    grad = np.zeros(ndof)
    np.add.at(grad, idx, ge)
    hess = np.zeros((ndof, ndof))
    np.add.at(hess, (idx[:, :, None], idx[:, None, :]), He)
    return energy, grad, hess, N


def _solve_banded(H: np.ndarray, g: np.ndarray, half_width: int = 5) -> np.ndarray:
    """``H^-1 g`` for the chain's banded Hessian (half bandwidth 5: two nodes of 3 dofs)."""
    n = H.shape[0]
    ab = np.zeros((2 * half_width + 1, n))
    for k in range(-half_width, half_width + 1):
        diag = np.diagonal(H, k)
        if k >= 0:
            ab[half_width - k, k:] = diag
        else:
            ab[half_width - k, :n + k] = diag
    return scipy.linalg.solve_banded((half_width, half_width), ab, g)


def solve_tip(mesh: CorotationalTether, tip: tuple[float, float, float],
              guess: np.ndarray | None = None, max_iterations: int = 50
              ) -> tuple[np.ndarray, np.ndarray]:
    """Static equilibrium with the anchor clamped and the tip dofs prescribed.

    Newton's method on the interior dofs, with a backtracking line search on the energy,
    until the step is below 1e-11 of the tip displacement.

    Parameters
    ----------
    mesh : CorotationalTether
        The mesh.
    tip : tuple of float
        ``(u_x, u_y, psi)`` of the tip node [m, m, rad].
    guess : ndarray or None
        Starting displacements (e.g. a neighbouring solution); default linear interpolation
        of the tip values.
    max_iterations : int
        Newton iterations before giving up.

    Returns
    -------
    q : ndarray
        Nodal displacements at equilibrium.
    reaction : ndarray, shape (3,)
        ``dE/dq`` at the tip node: the force and moment the tether exerts on whatever holds
        its tip, negated [N, N, N m].

    Raises
    ------
    RuntimeError
        If Newton's method does not converge.
    """
    n = mesh.n_elements
    tip = np.asarray(tip, dtype=float)
    if guess is None:
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        q = (s * tip[None, :]).ravel()
    else:
        q = np.array(guess, dtype=float)
    q[:3] = 0.0
    q[-3:] = tip
    free = slice(3, 3 * n)
    scale = max(float(np.max(np.abs(tip[:2]))), mesh.L * abs(tip[2]), 1e-300)
    for _ in range(max_iterations):
        energy, g, H, _ = element_energy(mesh, q)
        if n == 1:
            break
        step = -_solve_banded(H[free, free], g[free])
        alpha = 1.0
        while True:
            trial = q.copy()
            trial[free] += alpha * step
            if (element_energy(mesh, trial, False)[0] <= energy * (1.0 + 1e-13)
                    or alpha < 1e-6):
                break
            alpha *= 0.5
        q = trial
        if np.max(np.abs(alpha * step)) < 1e-11 * scale:
            break
    else:
        raise RuntimeError(f"corotational tether: Newton did not converge for tip {tip}")
    g = element_energy(mesh, q)[1]
    return q, g[-3:]


@dataclass(frozen=True)
class FEDriveCurve(Result):
    """Static restoring torque of the four corotational drive tethers vs the rotor angle.

    Attributes
    ----------
    n_elements : int
        Elements per tether.
    theta : ndarray
        Rotor angles [rad], ascending.
    torque : ndarray
        Restoring torque of the four tethers [N m].
    energy : ndarray
        Strain energy of the four tethers [J].
    axial_force : ndarray
        Mean element tension of a tether [N].
    """

    n_elements: int
    theta: np.ndarray
    torque: np.ndarray
    energy: np.ndarray
    axial_force: np.ndarray


def fe_drive_curve(design: Design, theta: np.ndarray, n_elements: int = 32) -> FEDriveCurve:
    """Torque-angle curve of the drive tethers from the corotational FE (continuation in theta).

    Parameters
    ----------
    design : Design
        The device.
    theta : array_like
        Rotor angles, each ``0 < theta < 0.5`` [rad] (solved in ascending order, each from the
        previous solution).
    n_elements : int
        Elements per tether.

    Returns
    -------
    FEDriveCurve
    """
    theta = np.sort(np.asarray(theta, dtype=float).ravel())
    if theta.size == 0 or not np.all(np.isfinite(theta)) or theta[0] <= 0 or theta[-1] >= 0.5:
        raise ValueError("FE drive angles must be finite, in (0, 0.5) rad")
    mesh = corotational_tether(design, n_elements)
    R = design.attach_radius
    q, prev = None, None
    torque, energy, force = [], [], []
    for t in theta:
        tip = (-2.0 * R * math.sin(0.5 * t) ** 2, R * math.sin(t), t)
        guess = None if q is None else q * (t / prev)
        q, reaction = solve_tip(mesh, tip, guess)
        prev = t
        torque.append(4.0 * float(reaction @ (-R * math.sin(t), R * math.cos(t), 1.0)))
        e, _, _, N = element_energy(mesh, q, False)
        energy.append(4.0 * e)
        force.append(float(np.mean(N)))
    return FEDriveCurve(int(n_elements), theta, np.array(torque), np.array(energy),
                        np.array(force))
