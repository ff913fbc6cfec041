"""The free annular Kirchhoff plate: the Ritz model against the exact Bessel-function solution.

Two radius ratios: the paper device's rotor (``R = 250 um``, ``Ro = 347.4 um``, ``R/Ro = 0.7196``)
and a wide annulus (``R/Ro = 0.3``); ``nu = 0.3``. Relative error of the first elastic Ritz
frequency against the exact root, by basis size N (Legendre polynomials of degree ``N - 1``):

    N    paper n=0  paper n=1  wide n=0  wide n=1
    4    1.2e-04    4.3e-04    5.6e-03   2.1e-02
    6    2.3e-07    7.0e-07    1.9e-04   3.6e-04
    8    1.5e-11    1.2e-10    2.6e-06   1.1e-05
    10   1.3e-13    9.4e-11    3.1e-08   2.0e-07
    12   3.8e-13    7.4e-10    3.3e-10   3.0e-09
    14   5.7e-13    8.3e-10    3.4e-12   1.4e-10
    16   2.9e-12    1.8e-08    1.8e-13   6.1e-10
    20   9.1e-11    4.2e-08    9.5e-13   2.5e-09

The error falls geometrically (spectral convergence: the modes are analytic on the annulus) until
rounding, which grows with N as the ratio of the largest to the lowest Ritz eigenvalue (about
``N^8``); the narrow annulus converges faster. The paper rotor's first elastic frequencies with
``D = phi E h^3 / (12 (1 - nu^2))`` and ``mu = phi rho h`` are 106.35 kHz (n = 0), 175.94 kHz
(n = 1) and 26.84 kHz (n = 2); ``lam^2 = omega Ro^2 sqrt(mu / D)`` = 13.892, 22.982, 3.5058.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reduced_order import preset
from reduced_order.physics.annular_plate import (
    AnnularPlate,
    free_plate_frequencies,
    free_plate_modes,
    plate_deflection,
    plate_field,
    plate_matrices,
    radial_basis,
    rigid_mode_count,
)
from reduced_order.physics.annular_plate_exact import (
    exact_free_plate_frequencies,
    free_edge_determinant,
    free_plate_wavenumbers,
)
from reduced_order.physics.design import RotorMassProperties

PAPER = AnnularPlate.from_design(preset("paper"))
WIDE = AnnularPlate(0.3e-3, 1e-3, PAPER.bending_stiffness, 0.3, PAPER.areal_mass)
PLATES = {"paper": PAPER, "wide": WIDE}
#: converged basis sizes (the table above)
CONVERGED = {"paper": 12, "wide": 14}


def exact(plate: AnnularPlate, n: int, count: int = 1) -> np.ndarray:
    return exact_free_plate_frequencies(n, plate.inner_radius, plate.outer_radius,
                                        plate.bending_stiffness, plate.poissons_ratio,
                                        plate.areal_mass, count)


@pytest.fixture(scope="module")
def exact_first():
    return {(k, n): exact(p, n)[0] for k, p in PLATES.items() for n in (0, 1)}


@pytest.mark.parametrize("name", PLATES)
@pytest.mark.parametrize("n", [0, 1])
def test_ritz_equals_exact_at_a_converged_basis(name, n, exact_first):
    ritz = free_plate_frequencies(PLATES[name], n, CONVERGED[name], count=1)[0]
    assert ritz == pytest.approx(exact_first[name, n], rel=1e-6)


@pytest.mark.parametrize("name, sizes", [("paper", (4, 6, 8)), ("wide", (4, 6, 8, 10, 12))])
@pytest.mark.parametrize("n", [0, 1])
def test_error_falls_spectrally_with_the_basis_size(name, sizes, n, exact_first):
    err = [abs(free_plate_frequencies(PLATES[name], n, N, count=1)[0] / exact_first[name, n] - 1)
           for N in sizes]
    # each step of 2 in N gains more than a decade; Ritz frequencies lie above the exact ones
    assert all(b < a / 10 for a, b in zip(err, err[1:])), err
    assert err[0] > 1e-5 and err[-1] < 1e-7


def test_second_elastic_modes_and_n2_agree():
    for n in (0, 1, 2):
        ritz = free_plate_frequencies(PAPER, n, 14, count=2)
        assert ritz == pytest.approx(exact(PAPER, n, 2), rel=1e-8)


@pytest.mark.parametrize("name", PLATES)
@pytest.mark.parametrize("n", [0, 1])
def test_rigid_body_modes_have_zero_frequency(name, n):
    plate = PLATES[name]
    omega2, Q = free_plate_modes(plate, n, CONVERGED[name])
    assert rigid_mode_count(n) == 1
    assert abs(omega2[0]) < 1e-9 * omega2[1]
    # its shape: W = const (translation) or W proportional to r (rotation about a diameter)
    r = np.linspace(plate.inner_radius, plate.outer_radius, 7)
    W, dW = plate_deflection(plate, Q[:, 0], r)
    expected = np.full_like(r, W[0]) if n == 0 else W[0] * r / r[0]
    assert W == pytest.approx(expected, rel=1e-8)
    assert dW == pytest.approx(np.gradient(expected, r), rel=1e-7, abs=1e-7 * abs(W[0]) / r[0])


def test_no_rigid_modes_above_one_nodal_diameter():
    omega2, _ = free_plate_modes(PAPER, 2, 10)
    assert rigid_mode_count(2) == 0 and omega2[0] > 0
    assert free_plate_frequencies(PAPER, 2, 10).size == 10


def test_rigid_modal_masses_are_the_rigid_rotors():
    """W = 1 carries the rotor's mass, W = r its thin-plate moment of inertia about a diameter."""
    d = preset("paper")
    rigid = RotorMassProperties.annulus(d.attach_radius, d.rotor_outer_radius, d.thickness,
                                        d.density, d.rotor_fill_factor)
    N = 8
    r = np.linspace(PAPER.inner_radius, PAPER.outer_radius, 3 * N)
    p, _, _ = radial_basis(PAPER, N, r)
    for n, shape, inertia in ((0, np.ones_like(r), rigid.mass),
                              (1, r, rigid.J2 - rigid.mass * d.thickness**2 / 12)):
        q = np.linalg.lstsq(p.T, shape, rcond=None)[0]
        M, K = plate_matrices(PAPER, n, N)
        assert q @ M @ q == pytest.approx(inertia, rel=1e-12)
        assert abs(q @ K @ q) < 1e-12 * np.max(np.abs(K)) * (q @ q)


def test_matrices_are_symmetric_semidefinite_and_quadrature_converged():
    for n in (0, 1, 3):
        M, K = plate_matrices(WIDE, n, 12)
        M2, K2 = plate_matrices(WIDE, n, 12, n_quad=80)
        assert np.max(np.abs(M2 - M)) < 1e-13 * np.max(np.abs(M))
        assert np.max(np.abs(K2 - K)) < 1e-12 * np.max(np.abs(K))
        assert np.array_equal(M, M.T) and np.array_equal(K, K.T)
        assert np.linalg.eigvalsh(M).min() > 0
        assert np.linalg.eigvalsh(K).min() > -1e-12 * np.linalg.eigvalsh(K).max()


def test_eigenvectors_are_mass_normalised():
    omega2, Q = free_plate_modes(PAPER, 1, 10)
    M, K = plate_matrices(PAPER, 1, 10)
    assert Q.T @ M @ Q == pytest.approx(np.eye(10), abs=1e-10)
    assert Q.T @ K @ Q == pytest.approx(np.diag(omega2), abs=1e-9 * omega2.max())


def test_basis_derivatives_and_the_field_at_the_joint():
    N, n = 9, 1
    q = np.random.default_rng(1).normal(size=N) * 1e-9
    R = PAPER.inner_radius
    h = 1e-4 * (PAPER.outer_radius - R)
    p, dp, d2p = radial_basis(PAPER, N, np.array([R - h, R, R + h]))
    assert dp[:, 1] == pytest.approx((p[:, 2] - p[:, 0]) / (2 * h), rel=1e-5)
    assert d2p[:, 1] == pytest.approx((dp[:, 2] - dp[:, 0]) / (2 * h), rel=1e-5, abs=1e-3)
    W, dW = plate_deflection(PAPER, q)  # at the inner edge by default
    assert W.shape == () and W == pytest.approx(p[:, 1] @ q, rel=1e-14)
    assert dW == pytest.approx(dp[:, 1] @ q, rel=1e-14)
    theta = np.linspace(-0.2, 0.2, 5)  # an arc at the joint
    w, w_r, w_t = plate_field(PAPER, n, q, R, theta)
    assert w == pytest.approx(W * np.cos(theta), rel=1e-14)
    assert w_r == pytest.approx(dW * np.cos(theta), rel=1e-14)
    dt = 1e-6
    wp, _, _ = plate_field(PAPER, n, q, R, theta + dt)
    wm, _, _ = plate_field(PAPER, n, q, R, theta - dt)
    assert w_t == pytest.approx((wp - wm) / (2 * dt) / R, rel=1e-6, abs=1e-12 * abs(W) / R)


def test_exact_roots_are_sign_changes_and_scale_with_the_plate():
    ratio = PAPER.inner_radius / PAPER.outer_radius
    lam = free_plate_wavenumbers(0, ratio, 0.3, count=2)
    for root in lam:
        a = free_edge_determinant(root * (1 - 1e-6), 0, ratio, 0.3)
        b = free_edge_determinant(root * (1 + 1e-6), 0, ratio, 0.3)
        assert a * b < 0
    omega = exact(PAPER, 0, 2)
    expected = lam**2 * math.sqrt(PAPER.bending_stiffness / PAPER.areal_mass) \
        / PAPER.outer_radius**2
    assert omega == pytest.approx(expected, rel=1e-14)
    assert lam[0] ** 2 == pytest.approx(13.892, abs=5e-4)


def test_paper_rotor_free_plate_frequencies():
    f = {n: free_plate_frequencies(PAPER, n, 12, count=1)[0] / (2 * math.pi) for n in (0, 1, 2)}
    assert f[0] == pytest.approx(106.35e3, rel=1e-4)
    assert f[1] == pytest.approx(175.94e3, rel=1e-4)
    assert f[2] == pytest.approx(26.84e3, rel=1e-3)


def test_the_solid_bending_factor_and_bad_inputs():
    d = preset("paper")
    solid = AnnularPlate.from_design(d, bending_factor=1.0)
    assert solid.bending_stiffness == pytest.approx(
        PAPER.bending_stiffness / d.rotor_fill_factor, rel=1e-14)
    with pytest.raises(ValueError, match="outer_radius"):
        AnnularPlate(1e-3, 1e-3, 1.0, 0.3, 1.0)
    with pytest.raises(ValueError, match="poissons_ratio"):
        AnnularPlate(1e-4, 1e-3, 1.0, 0.7, 1.0)
    with pytest.raises(ValueError, match="bending_factor"):
        AnnularPlate.from_design(d, bending_factor=0.0)
    with pytest.raises(ValueError, match="harmonic"):
        plate_matrices(PAPER, -1, 6)
    with pytest.raises(ValueError, match="basis size"):
        plate_matrices(PAPER, 0, 1)
    with pytest.raises(ValueError, match="count"):
        free_plate_frequencies(PAPER, 0, 6, count=6)
    with pytest.raises(ValueError, match="inner_ratio"):
        free_plate_wavenumbers(0, 1.2, 0.3)
    with pytest.raises(ValueError, match="roots"):
        free_plate_wavenumbers(0, 0.5, 0.3, count=1, lam_max=0.5)
