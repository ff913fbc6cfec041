"""Independent bounds on the elastic rotor's first tilt and bounce frequencies.

``gyro-fmu modes --set rotor_model=elastic`` prints the first roots of the tip-condensed
determinant of :class:`~reduced_order.physics.elastic_rotor.ElasticRotor` at its defaults
(``n_harmonics = 256``, ``N = 32``). Each is the first eigenvalue ``lam_E = min a / m`` of a
semi-discrete system on its symmetry family's admissible space ``S``: the plate in the Ritz space
``V = V(256, 32)`` (radial polynomials of degree < 32 in each of the family's first 256
harmonics; the section's rotary inertia in the mass), the four tethers as exact continua
(Timoshenko bending, St Venant torsion, clamped at the anchors) whose tips ``(U, Delta, psi)``
equal the arc means of ``(w, -dw/dr, (1/r) dw/dtheta)`` over the joints; ``a`` is twice the strain
energy (positive definite on ``S``: the tethers are clamped), ``m`` twice the kinetic energy per
``omega^2``.

The helpers rebuild that system without the determinant: the plate's Ritz matrices, rotary
inertia and arc means integrated here (Gauss sums, checked against the model's matrices), the
tethers' static shapes derived here. The estimates, and why each bounds ``lam_E``:

* rigid plate (upper): the rigid motion (``W = 1`` or ``W = r``, in ``V``) with any tether fields
  is a subspace of ``S``, so by the min-max principle its first eigenvalue is >= ``lam_E``. Its
  joints move by the arc means of the rigid motion, ``s = sinc(w / 2R)`` times the rigid rotor's
  tip vector for tilt (exactly it for bounce): it is the rigid rotor of
  :mod:`~reduced_order.physics.modes` with the inertia ``J / s^2``, so
  ``f_E <= f_rigid,s <= f_rigid``.
* clamped joints (upper): tethers rigid, i.e. at rest, and zero joint means: the plate in
  ``V(32, 16) subset V`` on the null space of the constraints is again a subspace of ``S``.
  Zero values at points across the width would not be (their arc means need not vanish), so the
  arc means are imposed.
* massless tethers (upper): dropping the tethers' mass raises every Rayleigh quotient; the
  plate on the tethers' static tip stiffness (the tethers' fields minimised at fixed tips) has
  ``lam_1 >= lam_E``.
* Rayleigh quotient (upper): ``a(u) / m(u) >= lam_E`` for any ``u`` in ``S``; here the plate's
  static deflection on the tethers' static stiffness under the rigid motion's inertia load (one
  inverse-iteration step from the rigid shape), with the tethers in their static shapes.
* mass split, Dunkerley (lower): ``m = m_p + m_t`` (plate, tethers), both positive semidefinite,
  so ``1 / lam_E = max m / a <= max m_p / a + max m_t / a`` (Weyl's inequality for the positive
  operators ``a^-1/2 m_p a^-1/2`` and ``a^-1/2 m_t a^-1/2``). The first term is ``1 / lam_1``;
  the second is at most the clamped-free tethers' ``1 / lam_cf`` (the plate's energy is >= 0 and
  the joints only restrain the tips), and ``1 / lam_cf`` is at most the sum over all the
  cantilever's modes, ``trace(F m_t)`` with the Timoshenko cantilever's influence functions at
  the load point: ``lam L^4 / (12 EI) + lam L^2 / (2 KGA) + rho I L^2 / (2 EI)`` (bending),
  ``rho Ip L^2 / (2 D)`` (torsion). Hence ``f_E >= (f_1^-2 + (2 pi)^2 max trace)^-1/2``.

Dunkerley with the rigid / clamped split, ``1 / f^2 <= 1 / f_rigid^2 + 1 / f_clamped^2``, does
*not* bound ``f_E``. It needs the flexibility to be the sum of the rigid rotor's and the clamped
plate's, which is that of the series system ``S_a + S_b`` (rigid-plate states plus clamped-plate
states; the energies add): there every joint follows a rigid motion of the plate. In ``S`` the
joints' slopes and twists follow the plate's local deformation under the tethers' moments, so
``S_a + S_b`` is a proper subspace of ``S``; Dunkerley bounds the stiffer series system's
frequency from below, and that frequency bounds ``f_E`` from above, which says nothing about
``f_E`` below. The split gives 15.7 kHz for the paper's tilt, 17 % above ``f_E``: the plate's
compliance at the joint arcs, not its bending as a whole, makes the rotor soft. The tests assert
what holds: a Ritz value of the series system lies above both the split's value and ``f_E``.

Numerics: a dense eigensolver's error in the lowest eigenvalue is about ``eps`` times the largest
(here up to 1e-4 relative at ``V``), so the lower bound and the Rayleigh quotient go by block
solves (Woodbury identity, Lanczos shift-invert), which agree with inverse iteration and with a
determinant for massless tethers to 1e-13. The dense clamped values agree with inverse iteration
to 1e-7, far inside their margins.

Measured [Hz] (``f_E`` the CLI's; clamped in ``V(32, 16)``; split: Dunkerley with
``rigid,s`` and ``clamped``; series: the two-shape Ritz value of the series system):

    preset  family  lower     f_E       Rayleigh  massless  rigid,s   rigid     clamp  split  series
    paper   tilt    13382.95  13395.34  13395.48  13409.70  16250.12  16250.16  61372  15709  15873
    paper   bounce  17372.19  17408.88  17410.24  17430.84  25200.00  25200.00  72482  23802  24062
    solid   tilt    14740.84  14757.43  14757.52  14776.62  16250.10  16250.15  85047  15961  16067
    solid   bounce  18938.77  18985.42  18985.52  19014.83  22978.10  22978.10  97748  22368  22539

(solid: the ``solid-annulus`` preset.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache

import numpy as np
import pytest
import strict_json
from numpy.polynomial import legendre
from scipy.linalg import block_diag as scipy_block_diag
from scipy.linalg import eigh, null_space
from scipy.sparse import block_diag
from scipy.sparse.linalg import LinearOperator, eigsh
from threadpoolctl import threadpool_limits

from reduced_order import preset
from reduced_order.physics.annular_plate import AnnularPlate, radial_basis
from reduced_order.physics.design import Design, section_properties
from reduced_order.physics.elastic_rotor import ElasticRotor, rotor_plate
from reduced_order.physics.modes import family
from system_examples.cli import main

#: the CLI's plate discretisation (elastic_mode's defaults): harmonics and radial basis size
H_CLI, N_CLI = 256, 32
#: the clamped-joint plate's dense Ritz model (a subspace of the CLI's)
H_CLAMPED, N_CLAMPED = 32, 16
TETHER_ANGLES = 0.5 * math.pi * np.arange(4)
RIGID_FAMILY = {"tilt_e2": "tilt", "bounce": "bounce"}


# ------------------------------------------------------------------------------ the model
@dataclass(frozen=True)
class PlateFamily:
    """One symmetry family of the plate in a Ritz space, with its joint maps.

    Attributes
    ----------
    plate : AnnularPlate
        The rotor plate.
    harmonics : tuple of int
        The family's harmonics (bounce ``0, 4, 8, ...``; tilt about E2 ``1, 3, 5, ...``).
    M, K : ndarray, shape (H, N, N)
        Mass (with the section's rotary inertia) and stiffness per harmonic [kg, N/m].
    T : ndarray, shape (H, 12, N)
        Arc means ``(U, Delta, psi)`` of the four joints per unit coefficient.
    rigid : ndarray, shape (N,)
        Coefficients of the rigid motion in the first harmonic (``W = 1`` m or ``W = r`` per rad).
    """

    plate: AnnularPlate
    harmonics: tuple[int, ...]
    M: np.ndarray
    K: np.ndarray
    T: np.ndarray
    rigid: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, N)``."""
        return self.M.shape[0], self.M.shape[1]

    def rigid_vector(self) -> np.ndarray:
        """The rigid motion as ``(H, N)`` coefficients."""
        q = np.zeros(self.shape)
        q[0] = self.rigid
        return q


@cache
def plate_family(name: str, family_name: str, H: int, N: int) -> PlateFamily:
    """Assemble the plate family ``family_name`` (``"tilt_e2"`` or ``"bounce"``) of a preset.

    Per harmonic ``n`` (``c_n = 2 pi`` for ``n = 0``, else ``pi``), with the basis ``p_k`` of
    :func:`~reduced_order.physics.annular_plate.radial_basis` and Gauss sums in ``r``:

    * ``K = D c_n int [a a^T + b b^T + nu (a b^T + b a^T) + 2 (1 - nu) c c^T] r dr``,
      ``a = p''``, ``b = p'/r - n^2 p/r^2``, ``c = n (p'/r - p/r^2)`` (Kirchhoff curvatures),
      assembled from six ``n``-free integrals as a polynomial in ``n^2``;
    * ``M = c_n int [mu p p^T + (mu h^2 / 12) (p' p'^T + n^2 p p^T / r^2)] r dr`` (the section's
      rotary inertia included);
    * the arc means over ``theta_j +- w / (2 R)`` of ``w``, ``-dw/dr`` and ``(1/r) dw/dtheta``
      at ``r = R`` by 12-point Gauss sums in ``theta`` (exact to rounding for ``n w / 2R < 1``).
    """
    design = preset(name)
    plate = rotor_plate(design)
    R, Ro, D, nu, mu = (plate.inner_radius, plate.outer_radius, plate.bending_stiffness,
                        plate.poissons_ratio, plate.areal_mass)
    x, wx = legendre.leggauss(N + 40)
    r = 0.5 * (Ro + R) + 0.5 * (Ro - R) * x
    wr = 0.5 * (Ro - R) * wx * r  # weights of int ... r dr
    G, G1, G2 = radial_basis(plate, N, r)
    P, Q = G1 / r, G / r**2

    def inner(X: np.ndarray, Y: np.ndarray) -> np.ndarray:  # int X Y^T r dr
        return (X * wr) @ Y.T

    def sym(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        return inner(X, Y) + inner(Y, X)

    harmonics = (tuple(4 * k for k in range(H)) if family_name == "bounce"
                 else tuple(2 * k + 1 for k in range(H)))
    n = np.array(harmonics, dtype=float)[:, None, None]
    cn = np.where(n == 0.0, 2.0 * math.pi, math.pi)
    n2 = n * n
    K = D * cn * (inner(G2, G2) + inner(P, P) - n2 * sym(P, Q) + n2 * n2 * inner(Q, Q)
                  + nu * (sym(G2, P) - n2 * sym(G2, Q))
                  + 2.0 * (1.0 - nu) * n2 * (inner(P, P) - sym(P, Q) + inner(Q, Q)))
    rot = mu * design.thickness**2 / 12.0
    M = cn * (mu * inner(G, G) + rot * (inner(G1, G1) + n2 * inner(G / r, G / r)))
    # joints: arc means at r = R
    p, dp, _ = radial_basis(plate, N, np.array(R))
    ta, tw = legendre.leggauss(12)
    theta = TETHER_ANGLES[:, None] + design.tether_width / (2.0 * R) * ta  # (4, 12)
    nt = n[:, :, :, None] * theta  # (H, 1, 4, 12)
    if family_name == "bounce":  # w = W cos(n theta)
        f, df = np.cos(nt), -n[:, :, :, None] * np.sin(nt)
    else:  # w = W sin(n theta)
        f, df = np.sin(nt), n[:, :, :, None] * np.cos(nt)
    mean, dmean = 0.5 * f[:, 0] @ tw, 0.5 * df[:, 0] @ tw  # (H, 4)
    T = np.stack([mean[:, :, None] * p, -mean[:, :, None] * dp, dmean[:, :, None] * p / R],
                 axis=2)  # (H, 4, 3, N)
    rigid = np.linalg.lstsq(G.T, np.ones_like(r) if family_name == "bounce" else r,
                            rcond=None)[0]
    return PlateFamily(plate, harmonics, 0.5 * (M + np.swapaxes(M, 1, 2)),
                       0.5 * (K + np.swapaxes(K, 1, 2)), T.reshape(H, 12, N), rigid)


@dataclass(frozen=True)
class TetherStatics:
    """The clamped tethers' static shapes driven at their tips, and their energies.

    Bending (Timoshenko, no load along the span): ``KGA (U' + Delta) = V`` and
    ``EI Delta' = V x + EI a``, so ``Delta = V x^2 / (2 EI) + a x`` and
    ``U = V x / KGA - V x^3 / (6 EI) - a x^2 / 2`` (``U = Delta = 0`` at the anchor ``x = 0``),
    ``(V, a)`` fixed by the tip's ``(U, Delta)``. Torsion: ``psi = psi_L x / L``.

    Attributes
    ----------
    stiffness, mass : ndarray, shape (12, 12)
        Twice the strain energy and twice the kinetic energy per ``omega^2`` of the four
        tethers in these shapes, as quadratic forms of the tips ``(U, Delta, psi)`` [N/m, N, N m;
        kg, kg m, kg m^2]: the stiffness is the exact static tip stiffness (the shapes are the
        static solutions), the mass that of these (not the dynamic) shapes.
    trace : float
        ``max`` over bending and torsion of the clamped-free tether's ``sum 1 / omega_k^2``
        [s^2], from the influence functions at the load point.
    """

    stiffness: np.ndarray
    mass: np.ndarray
    trace: float


@cache
def tether_statics(name: str) -> TetherStatics:
    """:class:`TetherStatics` of a preset's tethers (out-of-plane bending and torsion)."""
    design = preset(name)
    sec = section_properties(design)
    L, EI, KGA, lam, rhoI = (design.tether_length, sec.EI2, sec.KGA, sec.lam, sec.rho_I2)
    D, rhoIp = sec.D, sec.rho_I1 + sec.rho_I2
    xg, wg = legendre.leggauss(16)
    x, wq = 0.5 * L * (xg + 1.0), 0.5 * L * wg
    # (U, Delta) at the tip per unit (V, a), inverted: (V, a) per unit tip (U, Delta)
    tip = np.array([[L / KGA - L**3 / (6 * EI), -0.5 * L**2], [0.5 * L**2 / EI, L]])
    Va = np.linalg.inv(tip)
    U = np.outer(x / KGA - x**3 / (6 * EI), Va[0]) + np.outer(-0.5 * x**2, Va[1])
    Dl = np.outer(0.5 * x**2 / EI, Va[0]) + np.outer(x, Va[1])
    dDl = np.outer(x / EI, Va[0]) + np.outer(np.ones_like(x), Va[1])
    shear = np.outer(np.ones_like(x) / KGA, Va[0])  # U' + Delta = V / KGA
    block_k, block_m = np.zeros((3, 3)), np.zeros((3, 3))
    block_k[:2, :2] = (dDl.T * wq) @ dDl * EI + (shear.T * wq) @ shear * KGA
    block_m[:2, :2] = (U.T * wq) @ U * lam + (Dl.T * wq) @ Dl * rhoI
    block_k[2, 2], block_m[2, 2] = D / L, rhoIp * L / 3.0
    trace = max(lam * L**4 / (12 * EI) + lam * L**2 / (2 * KGA) + rhoI * L**2 / (2 * EI),
                rhoIp * L**2 / (2 * D))
    return TetherStatics(np.kron(np.eye(4), block_k), np.kron(np.eye(4), block_m), trace)


def hz(lam: float) -> float:
    """Frequency [Hz] of the eigenvalue ``lam = omega^2``."""
    return math.sqrt(lam) / (2.0 * math.pi)


# -------------------------------------------------------------------------- the estimates
def rigid_constrained_hz(design: Design, fam: PlateFamily, family_name: str) -> float:
    """The plate held rigid in the elastic system: the rigid rotor with the plate's rigid inertia
    and the joints' arc means of the rigid motion (``s`` times the rigid tip vector)."""
    q = fam.rigid
    inertia = float(q @ fam.M[0] @ q)
    tips = (fam.T[0] @ q).reshape(4, 3)
    rigid = family(design, RIGID_FAMILY[family_name])
    # the rigid tip vectors: (U, Delta) = (-R, 1) per unit rotation of the tethers on the axis
    # perpendicular to the tilt axis, (1, 0) for bounce; every component scales by s
    s = float(-tips[3, 0] / design.attach_radius if family_name != "bounce" else tips[0, 0])
    return float(replace(rigid, inertia=inertia / s**2).natural_frequencies(1)[0]) / (2 * math.pi)


@dataclass(frozen=True)
class ClampedPlate:
    """The plate of a family with zero joint means, in the free plate's modal coordinates.

    Per harmonic, the mass-orthonormal free-plate modes ``Phi_n`` (all ``N`` of them, so the
    space is the whole Ritz space) make ``M = I`` and ``K = diag(Lambda)``; the joint
    constraints ``T Phi eta = 0`` are imposed by an orthonormal basis ``Z`` of their null space.

    Attributes
    ----------
    fam : PlateFamily
        The family.
    Phi : ndarray, shape (H, N, N)
        Free-plate modes per harmonic.
    Lambda : ndarray, shape (H N,)
        Their eigenvalues [rad^2/s^2].
    Z : ndarray, shape (H N, H N - rank)
        Null-space basis of the joint constraints in modal coordinates.
    """

    fam: PlateFamily
    Phi: np.ndarray
    Lambda: np.ndarray
    Z: np.ndarray

    @classmethod
    def of(cls, fam: PlateFamily) -> ClampedPlate:
        """Build the modal model and the constraint null space."""
        pairs = [eigh(k, m) for k, m in zip(fam.K, fam.M)]
        Lambda = np.concatenate([w for w, _ in pairs])
        Phi = np.array([v for _, v in pairs])
        B = np.concatenate(list(np.einsum("hkn,hnj->hkj", fam.T, Phi)), axis=1)  # (12, H N)
        return cls(fam, Phi, Lambda, null_space(B, rcond=1e-10))

    def first_eigenvalue(self) -> float:
        """The clamped plate's first eigenvalue [rad^2/s^2]."""
        A = (self.Z.T * self.Lambda) @ self.Z
        return float(eigh(A, eigvals_only=True, subset_by_index=[0, 0])[0])

    def series_ritz_hz(self, statics: TetherStatics) -> float:
        """Ritz value of the series system (joints following a rigid motion) on two shapes.

        The rigid motion with the tethers in their static shapes, and the clamped-joint plate's
        static deflection under the rigid motion's inertia load (tethers at rest): both in
        ``S_a + S_b``, so the value bounds the series system's first frequency from above.
        """
        fam = self.fam
        qr = fam.rigid_vector()
        eta_r = np.einsum("hnk,hnj,hj->hk", self.Phi, fam.M, qr).ravel()  # Phi^-1 q_r
        A = (self.Z.T * self.Lambda) @ self.Z
        y = self.Z @ np.linalg.solve(A, self.Z.T @ eta_r)
        B = np.column_stack([eta_r, y])
        Kr, Mr = (B.T * self.Lambda) @ B, B.T @ B
        u = np.einsum("hkn,hn->k", fam.T, qr)
        Kr[0, 0] += u @ statics.stiffness @ u
        Mr[0, 0] += u @ statics.mass @ u
        return hz(eigh(Kr, Mr, eigvals_only=True)[0])


class TipStiffPlate:
    """The plate of a family on a tip stiffness ``C``: ``(K_p + T^T C T) q = lam M_p q``.

    ``K_p`` is block diagonal over the harmonics and ``T^T C T`` has rank 12, so solves go by
    the Woodbury identity around ``K_p + g m m^T`` (``m = M_p q_r``, ``q_r`` the rigid motion that
    ``K_p`` leaves singular), each block by a dense solve.
    """

    def __init__(self, fam: PlateFamily, C: np.ndarray) -> None:
        self.fam, self.C = fam, C
        H, N = fam.shape
        qr = fam.rigid_vector()
        m = np.einsum("hij,hj->hi", fam.M, qr)
        g = (2.0 * math.pi * 1e4) ** 2 / float(np.sum(qr * m))  # m m^T g at a typical omega^2
        self.A0 = fam.K.copy()
        self.A0[0] += g * np.outer(m[0], m[0])
        self.U = np.concatenate([np.swapaxes(fam.T, 1, 2), m[:, :, None]], axis=2)  # (H, N, 13)
        self.X = np.linalg.solve(self.A0, self.U)
        cap = np.einsum("hnk,hnl->kl", self.U, self.X)
        cap[:12, :12] += np.linalg.inv(C)
        cap[12, 12] -= 1.0 / g
        self.cap = cap
        self.n = H * N

    def stiffness(self, q: np.ndarray) -> np.ndarray:
        """``(K_p + T^T C T) q`` for flat ``q``."""
        q = q.reshape(self.fam.shape)
        u = np.einsum("hkj,hj->k", self.fam.T, q)
        return (np.einsum("hij,hj->hi", self.fam.K, q)
                + np.einsum("hki,k->hi", self.fam.T, self.C @ u)).ravel()

    def solve(self, f: np.ndarray) -> np.ndarray:
        """``(K_p + T^T C T)^-1 f`` for flat ``f``."""
        y = np.linalg.solve(self.A0, f.reshape(self.fam.shape)[:, :, None])[:, :, 0]
        z = np.linalg.solve(self.cap, np.einsum("hnk,hn->k", self.U, y))
        return (y - np.einsum("hnk,k->hn", self.X, z)).ravel()

    def first_eigenvalue(self) -> float:
        """The first eigenvalue [rad^2/s^2] (Lanczos, shift-invert about 0)."""
        op = LinearOperator((self.n, self.n), matvec=self.stiffness, dtype=float)
        inv = LinearOperator((self.n, self.n), matvec=self.solve, dtype=float)
        mass = block_diag(list(self.fam.M), format="csr")
        lam = eigsh(op, k=2, M=mass, sigma=0.0, OPinv=inv, which="LM", tol=0.0,
                    return_eigenvectors=False)
        return float(np.min(lam))


@cache
def estimates(name: str, family_name: str, H: int = H_CLI, N: int = N_CLI) -> dict[str, float]:
    """Every estimate of a preset's family (``"tilt_e2"`` or ``"bounce"``) for the plate in
    ``V(H, N)`` [Hz]; the clamped and series ones in ``V(min(H, 32), min(N, 16))``."""
    design = preset(name)
    statics = tether_statics(name)
    fam = plate_family(name, family_name, H, N)
    plate_on_tethers = TipStiffPlate(fam, statics.stiffness)
    lam_1 = plate_on_tethers.first_eigenvalue()
    # Rayleigh: static deflection under the rigid motion's inertia load (plate and tethers)
    qr = fam.rigid_vector().ravel()
    Tall = np.concatenate(list(fam.T), axis=1)
    Mp = block_diag(list(fam.M), format="csr")
    q = plate_on_tethers.solve(Mp @ qr + Tall.T @ (statics.mass @ (Tall @ qr)))
    u = Tall @ q
    rayleigh = (q @ plate_on_tethers.stiffness(q)) / (q @ (Mp @ q) + u @ statics.mass @ u)
    clamped = ClampedPlate.of(plate_family(name, family_name, min(H, H_CLAMPED),
                                           min(N, N_CLAMPED)))
    f_clamped = hz(clamped.first_eigenvalue())
    f_rigid_s = rigid_constrained_hz(design, fam, family_name)
    return {
        "lower": hz(1.0 / (1.0 / lam_1 + statics.trace)),
        "rayleigh": hz(rayleigh),
        "massless_tethers": hz(lam_1),
        "rigid_constrained": f_rigid_s,
        "clamped": f_clamped,
        "series_ritz": clamped.series_ritz_hz(statics),
        "dunkerley_split": (f_rigid_s**-2 + f_clamped**-2) ** -0.5,
    }


def cli_modes(name: str, elastic: bool, capsys) -> dict:
    """``gyro-fmu modes --json --preset NAME [--set rotor_model=elastic]``, parsed."""
    args = ["modes", "--json", "--preset", name] + (
        ["--set", "rotor_model=elastic"] if elastic else [])
    assert main(args) == 0
    return strict_json.loads(capsys.readouterr().out)


# ------------------------------------------------------------------------------ the tests
@pytest.fixture(autouse=True)
def _one_blas_thread():
    """One BLAS thread: the matrices are small (at most 512 x 512 dense), and on shared cores
    OpenBLAS's threads only wait for each other (a 509 x 509 eigh: 0.04 s alone, seconds so)."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.mark.parametrize("name", ["paper", "solid-annulus"])
def test_own_assembly_is_the_models(name):
    """The helpers describe the elastic rotor's system: the same plate matrices and joint maps,
    and tether static stiffnesses that are the rigid rotor's on its tip vectors."""
    design = preset(name)
    for family_name in ("tilt_e2", "bounce"):
        fam = plate_family(name, family_name, 8, 12)
        M, K, T = ElasticRotor(design, family_name, 8, 12).matrices
        for mine, theirs in ((fam.M, M), (fam.K, K), (fam.T, T)):
            scale = np.abs(theirs).max(axis=(1, 2), keepdims=True)
            np.testing.assert_allclose(mine / scale, theirs / scale, rtol=0, atol=1e-10)
        # the rigid motion has no strain energy and the rigid rotor's inertia
        q = fam.rigid
        assert abs(q @ fam.K[0] @ q) < 1e-12 * np.abs(fam.K[0]).max() * (q @ q)
        rigid = family(design, RIGID_FAMILY[family_name])
        assert float(q @ fam.M[0] @ q) == pytest.approx(rigid.inertia, rel=1e-12)
    C = tether_statics(name).stiffness
    R = design.attach_radius
    tilt = np.zeros(12)
    tilt[[3, 4, 9, 10]] = [R, -1.0, -R, 1.0]  # the E3 tethers bend
    tilt[[2, 8]] = [1.0, -1.0]  # the E2 tethers twist
    assert tilt @ C @ tilt == pytest.approx(family(design, "tilt").static_stiffness(), rel=1e-12)
    bounce = np.tile([1.0, 0.0, 0.0], 4)
    assert bounce @ C @ bounce == pytest.approx(family(design, "bounce").static_stiffness(),
                                                rel=1e-12)
    # the static shapes' stiffness is the Timoshenko cantilever's: the exact dynamic tip
    # stiffness of the elastic rotor's tethers tends to it as omega -> 0
    Z0 = ElasticRotor(design, "bounce", 2, 4).tether_stiffness(1e3)
    np.testing.assert_allclose(C, Z0, rtol=1e-6, atol=1e-9 * np.abs(C).max())


@pytest.mark.parametrize("name", ["paper", "solid-annulus"])
def test_bounds_hold_for_a_coarse_plate(name):
    """The same bounds computed for ``V(16, 12)`` bracket ElasticRotor(16, 12), and the Lanczos
    eigenvalue of the plate on the massless tethers is the dense one."""
    H, N = 16, 12
    design = preset(name)
    C = tether_statics(name).stiffness
    for family_name in RIGID_FAMILY:
        f_E = ElasticRotor(design, family_name, H, N).first_frequency_hz()
        est = estimates(name, family_name, H, N)
        assert est["lower"] <= f_E <= est["rayleigh"]
        assert f_E <= min(est["massless_tethers"], est["rigid_constrained"], est["clamped"],
                          est["series_ritz"])
        fam = plate_family(name, family_name, H, N)
        M, K = (scipy_block_diag(*fam.M), scipy_block_diag(*fam.K))
        Tall = np.concatenate(list(fam.T), axis=1)
        lam = eigh(K + Tall.T @ C @ Tall, M, eigvals_only=True, subset_by_index=[0, 0])[0]
        assert hz(lam) == pytest.approx(est["massless_tethers"], rel=1e-6)


@pytest.mark.parametrize("name", ["paper", "solid-annulus"])
def test_cli_frequencies_lie_within_the_bounds(name, capsys):
    """``gyro-fmu modes --json --set rotor_model=elastic`` against the independent estimates:
    ``lower <= f_E <= rayleigh``, ``f_E <= massless_tethers``, ``f_E <= rigid_constrained <=
    rigid``, ``f_E <= clamped``; the drive is the rigid rotor's, mode for mode."""
    elastic = cli_modes(name, True, capsys)["families"]
    rigid = cli_modes(name, False, capsys)["families"]
    assert elastic["drive"] == rigid["drive"]
    for family_name, key in RIGID_FAMILY.items():
        f_E = elastic[key][0]["frequency_hz"]
        f_rigid = rigid[key][0]["frequency_hz"]
        est = estimates(name, family_name)
        assert est["lower"] <= f_E <= est["rayleigh"]
        assert f_E <= est["massless_tethers"]
        # the same inertia (test_own_assembly_is_the_models) on tethers scaled by s^2 <= 1
        assert f_E <= est["rigid_constrained"] <= f_rigid * (1.0 + 1e-9)
        assert f_E <= est["clamped"]


@pytest.mark.parametrize("name", ["paper", "solid-annulus"])
def test_rigid_and_clamped_split(name):
    """Dunkerley with the rigid / clamped split bounds the series system, not the elastic one:
    the series system's Ritz value lies above it (Dunkerley) and above ``f_E`` (a subspace).
    Only these hold; ``f_E`` itself lies well below the split's value."""
    for family_name in RIGID_FAMILY:
        est = estimates(name, family_name)
        assert est["dunkerley_split"] <= est["series_ritz"]
        assert est["lower"] <= est["series_ritz"]
