"""Independent verification of the exact roots.

* A Timoshenko finite-element model (:mod:`reduced_order.physics.fem`) converges to the exact roots
of
  :mod:`reduced_order.physics.modes` for all three families, at the expected order, from above.
* The Euler-Bernoulli rigid-rotor limit of the exact solver: shear-rigid (G -> infinity) and
  massless tethers give ``sqrt(k_EB / J)`` with the Euler-Bernoulli static stiffnesses, and each
  limit alone shows its trend (to the Rayleigh beam; to the Timoshenko static stiffness).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reduced_order.physics.design import Design, RotorMassProperties, section_properties
from reduced_order.physics.fem import (
    _lagrange,
    clamped_clamped_frequencies,
    fe_family,
    fem_frequencies,
    fem_matrices,
    fem_modes,
    iie_timoshenko_element,
    timoshenko_element,
    torsion_element,
)
from reduced_order.physics.modes import FAMILIES, family, modal_analysis

DESIGN = Design(rotor_outer_radius=347.4e-6, rotor_fill_factor=0.388)
ROTOR = DESIGN.rotor_mass_properties
ROUNDOFF = 2e-9  # relative round-off floor of the FE eigenvalues of the assembled matrices


@pytest.fixture(scope="module")
def exact() -> dict[str, np.ndarray]:
    """Exact first three frequencies [Hz] of each family."""
    ma = modal_analysis(DESIGN, 3)
    return {name: np.array([m.frequency_hz for m in ma.families[name]]) for name in FAMILIES}


def _rates(errors: list[np.ndarray]) -> np.ndarray:
    """Observed orders log2(e_N / e_2N) of successive mesh doublings, shape (pairs, modes)."""
    e = np.abs(np.asarray(errors))
    return np.log2(e[:-1] / e[1:])


# ---------------------------------------------------------------------------------------------
# elements


def test_iie_element_is_the_exact_static_timoshenko_stiffness():
    """One IIE element of length L: clamped-base tip stiffness EI/((1+phi)L^3) [[12, 6L], ...]."""
    sec = section_properties(DESIGN)
    L = DESIGN.tether_length
    K, M = iie_timoshenko_element(sec.EI1, sec.KGA, sec.lam, sec.rho_I1, L)
    phi = 12.0 * sec.EI1 / (sec.KGA * L**2)
    # (u, delta) with delta = -u' in the shear-rigid limit, hence +6L
    expected = sec.EI1 / ((1.0 + phi) * L**3) * np.array([[12.0, 6.0 * L],
                                                          [6.0 * L, (4.0 + phi) * L**2]])
    np.testing.assert_allclose(K[2:, 2:], expected, rtol=1e-12)
    np.testing.assert_allclose(K, K.T, rtol=1e-14, atol=0)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # translational mass of the element is lam L
    ones = np.array([1.0, 0.0, 1.0, 0.0])
    assert ones @ M @ ones == pytest.approx(sec.lam * L, rel=1e-13)


@pytest.mark.parametrize("order", [2, 3, 4, 5])
def test_lagrange_element_rigid_modes_and_mass(order):
    sec = section_properties(DESIGN)
    h = DESIGN.tether_length / 4
    K, M = timoshenko_element(sec.EI2, sec.KGA, sec.lam, sec.rho_I2, h, order)
    x = _lagrange(order)[0] * h  # node positions
    translation = np.zeros(2 * (order + 1))
    translation[0::2] = 1.0
    rotation = np.zeros(2 * (order + 1))
    rotation[0::2], rotation[1::2] = -x, 1.0  # u = -c x, delta = c: no strain
    scale = np.abs(K).max()
    assert np.abs(K @ translation).max() < 1e-12 * scale
    assert np.abs(K @ rotation).max() < 1e-12 * scale * h
    assert translation @ M @ translation == pytest.approx(sec.lam * h, rel=1e-13)
    assert rotation @ M @ rotation == pytest.approx(
        sec.lam * h**3 / 3 + sec.rho_I2 * h, rel=1e-12)


def test_torsion_elements_match_closed_forms():
    D, rIp, h = 2.0, 3.0, 0.5
    K1, M1 = torsion_element(D, rIp, h, 1)
    np.testing.assert_allclose(K1, D / h * np.array([[1, -1], [-1, 1]]), rtol=1e-14)
    np.testing.assert_allclose(M1, rIp * h / 6 * np.array([[2, 1], [1, 2]]), rtol=1e-14)
    K2, M2 = torsion_element(D, rIp, h, 2)
    np.testing.assert_allclose(
        K2, D / (3 * h) * np.array([[7, -8, 1], [-8, 16, -8], [1, -8, 7]]), atol=1e-13)
    np.testing.assert_allclose(
        M2, rIp * h / 30 * np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]]), atol=1e-14)


# ---------------------------------------------------------------------------------------------
# convergence to the exact roots


@pytest.mark.parametrize("name", FAMILIES)
def test_cubic_lagrange_converges_at_order_six(name, exact):
    """Cubic elements: modes 2-3 local order rising to 2p = 6; mode 1 at the round-off floor."""
    meshes = (2, 4, 8, 16, 32)
    errors = [(fem_frequencies(DESIGN, name, n, order=3) - exact[name]) / exact[name]
              for n in meshes]
    rates = _rates(errors)
    # modes 2-3: errors fall monotonically; the local order approaches 6 (pre-asymptotically
    # the near-Kirchhoff shear constraint makes the element behave like degree p - 1)
    assert np.all(rates[1:, 1:] > 3.5)
    assert np.all(rates[-1, 1:] > 5.3)
    assert np.all(np.abs(errors[-1][1:]) < 1e-6)
    assert np.all(np.abs(errors[3][1:]) < 1e-4)  # 16 elements
    # mode 1: the static shape is in the cubic space, so it is accurate on any mesh
    assert abs(errors[0][0]) < 1e-7
    assert np.all(np.abs(np.asarray(errors)[2:, 0]) < 3e-9)


@pytest.mark.parametrize("name", FAMILIES)
def test_quartic_lagrange_converges_faster(name, exact):
    errors = [(fem_frequencies(DESIGN, name, n, order=4) - exact[name]) / exact[name]
              for n in (2, 4, 8, 16)]
    rates = _rates(errors)
    assert np.all(rates[-2:, 1:] > 6.3)  # local order toward 2p = 8
    assert np.all(np.abs(errors[-1][1:]) < 2e-8)
    assert abs(errors[-1][0]) < 3e-9


@pytest.mark.parametrize("name", FAMILIES)
def test_mode1_converges_before_roundoff(name, exact):
    """Mode 1 on coarse cubic meshes: 1e-7 -> 1e-8 -> 5e-10 (order ~4, pre-asymptotic)."""
    errors = [(fem_frequencies(DESIGN, name, n, n_modes=1, order=3) - exact[name][:1])
              / exact[name][:1] for n in (1, 2, 4)]
    rates = _rates(errors)[:, 0]
    assert np.all(rates > 3.0)
    assert abs(errors[-1][0]) < 5e-9


@pytest.mark.parametrize("name", FAMILIES)
def test_iie_element_converges_at_order_two_asymptotically(name, exact):
    """IIE (constant shear strain per element): ~h^4 on coarse meshes, h^2 asymptotically."""
    errors = [(fem_frequencies(DESIGN, name, n, element="iie", order=1) - exact[name])
              / exact[name] for n in (4, 8, 64, 128)]
    assert _rates(errors[:2])[0, 1:].min() > 3.4
    r = _rates(errors[2:])[0, 1:]
    assert np.all((r > 1.9) & (r < 2.3))
    assert np.all(np.abs(errors[-1][1:]) < 1e-6)
    assert abs(errors[1][0]) < 1e-9


@pytest.mark.parametrize("name", FAMILIES)
@pytest.mark.parametrize("element,order", [("lagrange", 3), ("lagrange", 2), ("iie", 1)])
def test_fe_frequencies_are_upper_bounds(name, element, order, exact):
    """Conforming Ritz model with consistent mass: every FE frequency >= the exact one."""
    previous = None
    for n in (2, 4, 8, 16):
        f = fem_frequencies(DESIGN, name, n, order=order, element=element)
        assert np.all(f >= exact[name] * (1.0 - ROUNDOFF))
        assert np.all(f[1:] > exact[name][1:])
        if element == "lagrange" and previous is not None:
            # nested spaces under mesh halving: monotone from above
            assert np.all(f <= previous * (1.0 + ROUNDOFF))
        previous = f


@pytest.mark.parametrize("name", FAMILIES)
def test_fe_modal_mass_matches_exact(name):
    """Modal mass normalised to unit rotor motion from v^T M v."""
    fem = fem_modes(DESIGN, name, 16, order=4)
    ma = modal_analysis(DESIGN, 3)
    exact_mass = np.array([m.modal_mass for m in ma.families[name]])
    np.testing.assert_allclose(fem.modal_mass[0], exact_mass[0], rtol=1e-9)
    np.testing.assert_allclose(fem.modal_mass[1:], exact_mass[1:], rtol=1e-6)
    np.testing.assert_allclose(fem.modal_stiffness, (2 * np.pi * fem.frequency_hz) ** 2
                               * fem.modal_mass, rtol=1e-8)


@pytest.mark.parametrize("name", FAMILIES)
def test_all_tethers_add_only_clamped_clamped_modes(name):
    """Assembling every tether: symmetric family spectrum + (n - 1) x clamped-clamped spectra."""
    n_el, count = 6, 8
    full = fem_frequencies(DESIGN, name, n_el, n_modes=count, tethers="all")
    fam = fe_family(DESIGN, name)
    parts = [fem_frequencies(DESIGN, name, n_el, n_modes=count)]
    cc = clamped_clamped_frequencies(DESIGN, name, n_el, n_modes=count)
    parts += [cc] * (fam.n_bend - 1)
    if fam.n_torsion:
        parts += [clamped_clamped_frequencies(DESIGN, name, n_el, count, kind="torsion")] * (
            fam.n_torsion - 1)
    expected = np.sort(np.concatenate(parts))[:count]
    np.testing.assert_allclose(full, expected, rtol=1e-8)


@pytest.mark.parametrize("name", FAMILIES)
def test_clamped_clamped_fe_frequencies_match_exact_poles(name):
    """The exact rotor equation's poles are the tethers' clamped-clamped frequencies."""
    fam = family(DESIGN, name)
    poles = fam.poles(3) / (2 * np.pi)
    fe = clamped_clamped_frequencies(DESIGN, name, 16, n_modes=3, order=4)
    if fam.n_torsion:
        fe = np.sort(np.concatenate([
            fe, clamped_clamped_frequencies(DESIGN, name, 16, 3, kind="torsion", order=4)]))[:3]
    np.testing.assert_allclose(fe, poles, rtol=1e-7)
    assert np.all(fe >= poles * (1 - ROUNDOFF))


def test_fem_input_validation():
    with pytest.raises(ValueError):
        fem_frequencies(DESIGN, "wobble", 4)
    with pytest.raises(ValueError):
        fem_frequencies(DESIGN, "drive", 0)
    with pytest.raises(ValueError):
        fem_frequencies(DESIGN, "drive", 4, element="hermite")
    with pytest.raises(ValueError):
        fem_matrices(DESIGN, "drive", 4, tethers="some")
    with pytest.raises(ValueError):
        clamped_clamped_frequencies(DESIGN, "drive", 4, kind="torsion")


# ---------------------------------------------------------------------------------------------
# Euler-Bernoulli rigid-rotor limits of the exact solver


def _limit_design(mass_factor: float) -> Design:
    """The rotor of DESIGN given directly; tether density scaled by ``mass_factor``."""
    rotor = RotorMassProperties(ROTOR.mass, ROTOR.J1, ROTOR.J2, ROTOR.J3)
    return Design(rotor=rotor, density=DESIGN.density * mass_factor)


def _shear_scaled(fam, shear_factor: float):
    """The exact family with KGA scaled (D is left alone: it also grows with G)."""
    beam = dataclasses.replace(fam.beam, KGA=fam.beam.KGA * shear_factor)
    return dataclasses.replace(fam, beam=beam)


def _k_eb(design: Design, name: str) -> tuple[float, float]:
    """Euler-Bernoulli static stiffness of the family and its rotor inertia."""
    sec = section_properties(design)
    L, R = design.tether_length, design.attach_radius
    rot = design.rotor_mass_properties
    rotation = (12 * R**2 - 12 * R * L + 4 * L**2) / L**3
    if name == "drive":
        return 4 * sec.EI1 * rotation, rot.J1
    if name == "tilt":
        return 2 * sec.EI2 * rotation + 2 * sec.D / L, rot.J2
    return 4 * 12 * sec.EI2 / L**3, rot.mass


def _k_timoshenko(design: Design, name: str) -> float:
    """Exact Timoshenko static stiffness of the family from one IIE element per tether."""
    fam = fe_family(design, name)
    K, _ = iie_timoshenko_element(fam.EI, fam.KGA, fam.lam, fam.rhoI, fam.L)
    e = np.asarray(fam.tip)
    return fam.n_bend * e @ K[2:, 2:] @ e + fam.n_torsion * fam.D / fam.L


@pytest.mark.parametrize("name", FAMILIES)
def test_euler_bernoulli_rigid_rotor_limit(name):
    """Shear-rigid, massless tethers: omega_1 -> sqrt(k_EB / J), linearly in 1/G and in rho."""
    deviations = []
    for factor in (1e-1, 1e-2, 1e-3):
        design = _limit_design(factor)
        fam = _shear_scaled(family(design, name), 1.0 / factor)
        k, J = _k_eb(design, name)
        deviations.append(fam.natural_frequencies(1)[0] / np.sqrt(k / J) - 1.0)
    deviations = np.asarray(deviations)
    assert np.all(deviations < 0)  # shear flexibility and tether inertia both lower omega_1
    ratios = deviations[:-1] / deviations[1:]
    assert np.all((ratios > 8) & (ratios < 12))  # first order in both small parameters
    assert abs(deviations[-1]) < 5e-6


@pytest.mark.parametrize("name", FAMILIES)
def test_fe_euler_bernoulli_rigid_rotor_limit(name):
    """The FE model (shear-locking-free IIE) reproduces sqrt(k_EB / J) to round-off."""
    design = _limit_design(1e-8)
    fam = fe_family(design, name)
    fam = dataclasses.replace(fam, KGA=fam.KGA * 1e8)
    k, J = _k_eb(design, name)
    f = fem_frequencies(fam, None, 2, n_modes=1, element="iie")[0]
    assert 2 * np.pi * f == pytest.approx(np.sqrt(k / J), rel=1e-9)


@pytest.mark.parametrize("name", FAMILIES)
def test_shear_rigid_limit_rises_monotonically_to_rayleigh_beam(name):
    """G -> infinity (tether mass kept): all three roots rise, increments ~1/G, to the Rayleigh
    beam (rotary inertia kept), computed independently with shear-rigid IIE elements."""
    fam0 = family(DESIGN, name)
    factors = (1.0, 10.0, 100.0, 1e3, 1e4)
    f = np.array([_shear_scaled(fam0, g).natural_frequencies(3) for g in factors]) / (2 * np.pi)
    steps = np.diff(f, axis=0)
    assert np.all(steps > 0)
    ratios = steps[:-2] / steps[1:-1]
    assert np.all((ratios > 9) & (ratios < 11))
    fe = fe_family(DESIGN, name)
    rayleigh_fam = dataclasses.replace(fe, KGA=fe.KGA * 1e8)
    rayleigh = fem_frequencies(rayleigh_fam, None, 64, element="iie")
    assert np.all(f[-1] < rayleigh)  # the FE value is an upper bound of the Rayleigh root
    np.testing.assert_allclose(f[-1][0], rayleigh[0], rtol=1e-7)
    np.testing.assert_allclose(f[-1][1:], rayleigh[1:], rtol=1e-6)
    # the Rayleigh beam's first frequency alone is the Euler-Bernoulli stiffness with
    # the tethers' inertia: it stays below sqrt(k_EB / J)
    k, J = _k_eb(DESIGN, name)
    assert 2 * np.pi * rayleigh[0] < np.sqrt(k / J)


@pytest.mark.parametrize("name", FAMILIES)
def test_massless_limit_raises_first_root_to_timoshenko_static(name):
    """Lighter tethers (rotor fixed): omega_1 rises monotonically to sqrt(k_Timoshenko / J)."""
    factors = (1.0, 1e-1, 1e-2, 1e-3, 1e-4)
    w = np.array([family(_limit_design(e), name).natural_frequencies(1)[0] for e in factors])
    assert np.all(np.diff(w) > 0)
    _, J = _k_eb(DESIGN, name)
    w_static = np.sqrt(_k_timoshenko(DESIGN, name) / J)
    deviation = w / w_static - 1.0
    assert np.all(deviation < 0)
    assert abs(deviation[-1]) < 1e-6
    ratios = deviation[:-2] / deviation[1:-1]
    assert np.all((ratios > 9) & (ratios < 11))
    # the Timoshenko static stiffness lies just below the Euler-Bernoulli one
    k_eb, _ = _k_eb(DESIGN, name)
    assert 0 < 1 - _k_timoshenko(DESIGN, name) / k_eb < 2e-3


@pytest.mark.parametrize("name", FAMILIES)
def test_rotor_residual_at_low_frequency_is_static_stiffness(name):
    """``f(omega) + J omega^2`` near omega = 0 is the Timoshenko static stiffness.

    Evaluated at 1e-4 and 2e-4 of the clamped-clamped scale (where the exact basis is still
    accurate) and extrapolated in omega^2 (the tethers' inertia softens it by ~2e-7 there).
    """
    fam = family(DESIGN, name)
    w = np.array([1e-4, 2e-4]) * fam.bending_pole_scale()
    k1, k2 = fam.rotor_residual(w) + fam.inertia * w**2
    assert (4 * k1 - k2) / 3 == pytest.approx(_k_timoshenko(DESIGN, name), rel=1e-8)


@pytest.mark.parametrize("shear_factor", [1.0, 1e3])
def test_static_stiffness_accuracy(shear_factor):
    for name in FAMILIES:
        fam = _shear_scaled(family(DESIGN, name), shear_factor)
        fe = fe_family(DESIGN, name)
        fe = dataclasses.replace(fe, KGA=fe.KGA * shear_factor)
        K, _ = iie_timoshenko_element(fe.EI, fe.KGA, fe.lam, fe.rhoI, fe.L)
        e = np.asarray(fe.tip)
        k = fe.n_bend * e @ K[2:, 2:] @ e + fe.n_torsion * fe.D / fe.L
        assert fam.static_stiffness() == pytest.approx(k, rel=1e-8)
