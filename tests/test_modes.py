"""Exact modal analysis: presets, root finding, shapes, energies, validation, CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest
import strict_json

from reduced_order import Design, RotorMassProperties, family, modal_analysis, preset
from reduced_order.physics.tether import clamped_tip_matrices, tip_dynamic_stiffness
from system_examples.cli import main


@pytest.fixture(scope="module")
def paper():
    return modal_analysis(preset("paper"))


def sig(x: float, digits: int = 4) -> float:
    return float(f"{x:.{digits - 1}e}")


def test_paper_preset_frequencies_and_fit(paper):
    f = paper.frequencies_hz()
    assert [sig(f[k][0]) for k in ("drive", "tilt", "bounce")] == [14700.0, 16250.0, 25200.0]
    d = paper.design
    assert d.rotor_outer_radius == pytest.approx(347.4e-6, abs=0.05e-6)
    assert d.rotor_fill_factor == pytest.approx(0.388, abs=0.0005)


def test_solid_annulus_preset():
    a = modal_analysis(preset("solid-annulus"))
    f = a.frequencies_hz()
    assert [sig(f[k][0]) for k in ("drive", "tilt", "bounce")] == [14700.0, 16250.0, 22980.0]
    assert a.design.rotor_fill_factor == 1.0
    assert a.design.rotor_outer_radius == pytest.approx(299.45e-6, abs=0.01e-6)


def test_higher_modes_near_clamped_clamped_tether_frequencies(paper):
    for name, modes in paper.families.items():
        f = np.array([m.frequency_hz for m in modes])
        assert np.all(np.diff(f) > 0), name
        poles = family(paper.design, name).poles(3) / (2 * np.pi)
        # mode n+1 lies just above the n-th clamped-clamped frequency, within 0.5 %
        assert np.all((f[1:] > poles[:2]) & (f[1:] < poles[:2] * 1.005)), (name, f, poles)
        assert 1.2e6 < f[1] < 1.4e6 and 3.4e6 < f[2] < 3.8e6


def _full_determinant(fam, omega: float) -> float:
    """Determinant of the complete tether + rotor coefficient matrix (no poles)."""
    P, F = clamped_tip_matrices(np.array(omega), fam.beam)
    e = np.asarray(fam.tip)
    rows = [np.r_[P[0], -e[0], 0.0], np.r_[P[1], -e[1], 0.0]]
    rotor = np.r_[fam.n_bend * e @ F, -fam.inertia * omega**2, 0.0]
    if fam.n_torsion:  # psi = c sin(q x): psi(L) = phi, moment -D psi'(L) per tether
        q = omega * math.sqrt(fam.rho_Ip / fam.D)
        rotor[3] = fam.n_torsion * fam.D * q * math.cos(q * fam.beam.L)
        rows.append(np.r_[0.0, 0.0, -1.0, math.sin(q * fam.beam.L)])
    else:
        rows.append(np.r_[0.0, 0.0, 0.0, 1.0])
    return float(np.linalg.det(np.array(rows + [rotor])))


@pytest.mark.parametrize("name", ["drive", "tilt", "bounce"])
def test_root_finder_matches_dense_determinant_scan(paper, name):
    fam = paper.families[name][0].family
    roots = np.array([m.omega for m in paper.families[name]])
    grid = np.linspace(1.0, roots[-1] * 1.05, 20001)
    det = np.array([_full_determinant(fam, w) for w in grid])
    changes = np.nonzero(np.sign(det[:-1]) != np.sign(det[1:]))[0]
    # every sign change is a root found by the solver, and none is missed or duplicated
    assert len(changes) == len(roots)
    np.testing.assert_allclose(grid[changes], roots, atol=grid[1] - grid[0])


@pytest.mark.parametrize("name", ["drive", "tilt", "bounce"])
def test_shapes_satisfy_boundary_conditions_and_field_equations(paper, name):
    for mode in paper.families[name]:
        b, e = mode.family.beam, mode.family.tip
        s = mode.shapes(np.array([0.0, b.L]))
        size = mode.shapes(np.linspace(0, b.L, 101))
        np.testing.assert_allclose(s["U"], [0.0, e[0]], rtol=1e-9,
                                   atol=1e-10 * np.max(np.abs(size["U"])))
        np.testing.assert_allclose(s["Delta"], [0.0, e[1]], rtol=1e-9,
                                   atol=1e-10 * np.max(np.abs(size["Delta"])))
        # field equations, second derivatives by central differences of the exact first ones
        x = np.linspace(0.2, 0.8, 7) * b.L
        hx = 1e-4 * b.L
        sp, sm, s0 = mode.shapes(x + hx), mode.shapes(x - hx), mode.shapes(x)
        U2 = (sp["dU"] - sm["dU"]) / (2 * hx)
        D2 = (sp["dDelta"] - sm["dDelta"]) / (2 * hx)
        w2 = mode.omega**2
        r1 = b.KGA * (U2 + s0["dDelta"]) + b.lam * w2 * s0["U"]
        r2 = b.EI * D2 - b.KGA * (s0["Delta"] + s0["dU"]) + b.rhoI * w2 * s0["Delta"]
        scale1 = np.max(np.abs(b.KGA * U2)) + np.max(np.abs(b.KGA * s0["dDelta"]))
        scale2 = np.max(np.abs(b.KGA * (s0["Delta"] + s0["dU"]))) + np.max(np.abs(b.EI * D2))
        assert np.max(np.abs(r1)) < 1e-5 * scale1
        assert np.max(np.abs(r2)) < 1e-5 * scale2


def test_modal_stiffness_is_twice_strain_energy(paper):
    for modes in paper.families.values():
        for m in modes:
            assert m.strain_energy_stiffness == pytest.approx(m.modal_stiffness, rel=1e-9)


def test_modes_are_mass_orthogonal(paper):
    x = 0.5 * paper.design.tether_length * (np.polynomial.legendre.leggauss(48)[0] + 1)
    w = 0.5 * paper.design.tether_length * np.polynomial.legendre.leggauss(48)[1]
    for modes in paper.families.values():
        fam = modes[0].family
        sh = [m.shapes(x, normalisation="mass") for m in modes]
        scale = [1 / math.sqrt(m.modal_mass) for m in modes]
        gram = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                t = fam.n_bend * w @ (fam.beam.lam * sh[i]["U"] * sh[j]["U"]
                                      + fam.beam.rhoI * sh[i]["Delta"] * sh[j]["Delta"])
                if fam.n_torsion:
                    t += fam.n_torsion * w @ (fam.rho_Ip * sh[i]["psi"] * sh[j]["psi"])
                gram[i, j] = fam.inertia * scale[i] * scale[j] + t
        np.testing.assert_allclose(gram, np.eye(3), atol=1e-9)


def test_tip_dynamic_stiffness_is_symmetric_and_decreasing():
    fam = family(preset("paper"), "drive")
    w = np.linspace(0.1, 0.9, 9) * fam.poles(1)[0]
    K = tip_dynamic_stiffness(w, fam.beam)
    np.testing.assert_allclose(K[:, 0, 1], K[:, 1, 0], rtol=1e-8)
    f = fam.rotor_residual(w)
    assert np.all(np.diff(f) < 0)


def test_mass_normalisation(paper):
    m = paper.first("tilt")
    x = np.linspace(0, paper.design.tether_length, 5)
    np.testing.assert_allclose(m.shapes(x, "mass")["U"] * math.sqrt(m.modal_mass), m.shapes(x)["U"])
    with pytest.raises(ValueError, match="normalisation"):
        m.shapes(x, "energy")


@pytest.mark.parametrize("field, value", [
    ("attach_radius", -1e-6), ("tether_length", 0.0), ("thickness", float("nan")),
    ("tether_width", -2e-6), ("youngs_modulus", float("inf")), ("poissons_ratio", 0.51),
    ("poissons_ratio", -1.01), ("rotor_fill_factor", 0.0), ("rotor_fill_factor", 1.2),
    ("density", float("nan")), ("Q_tilt", -5.0), ("rotor_outer_radius", 100e-6),
    ("shear_factor", 0.0),
])
def test_bad_design_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        preset("paper").replace(**{field: value})


def test_rotor_given_by_mass_properties():
    base = preset("paper")
    r = base.rotor_mass_properties
    d = Design(rotor=RotorMassProperties(r.mass, r.J1, r.J2, r.J3))
    f = modal_analysis(d, n_modes=1).frequencies_hz()
    assert f["drive"][0] == pytest.approx(14700.0, rel=1e-9)
    with pytest.raises(ValueError, match="J1"):
        RotorMassProperties(1e-9, -1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="rotor_outer_radius"):
        Design()


def test_cli_modes_json(capsys):
    assert main(["modes", "--preset", "paper", "--json"]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    assert out["preset"] == "paper"
    assert set(out["families"]) == {"drive", "tilt", "bounce"}
    for modes in out["families"].values():
        assert len(modes) == 3
        assert set(modes[0]) == {"frequency_hz", "modal_mass", "modal_stiffness"}
    assert round(out["families"]["drive"][0]["frequency_hz"], 1) == 14700.0
    assert out["angular_gain"] == pytest.approx(2.0, rel=0.01)
    assert out["coupling"] == pytest.approx(out["coupling_rigid"], rel=0.01)


def test_cli_modes_plots(tmp_path, capsys):
    assert main(["modes", "--plot", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "modes_bounce.png", "modes_drive.png", "modes_tilt.png"]


@pytest.mark.parametrize("argv, needle", [
    (["modes", "--set", "tether_width=-2e-6"], "tether_width"),
    (["modes", "--set", "poissons_ratio=0.7"], "poissons_ratio"),
    (["modes", "--set", "rotor_fill_factor=nan"], "rotor_fill_factor"),
    (["modes", "--set", "colour=3"], "FIELD=VALUE"),
    (["modes", "--preset", "nope"], "preset"),
])
def test_cli_bad_arguments_one_line_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_help_exits_0(capsys):
    assert main(["modes", "--help"]) == 0
    assert "--preset" in capsys.readouterr().out


def test_gyroscopic_coupling_from_the_fields(paper_design):
    """g from the modal fields within 1 % of the rigid rotor's J1 + J2 - J3 (the
    tethers add their kinetic energy: measured +0.31 %); the same coupling for a rate about E2
    (by the four-fold symmetry of the device, to rounding); g23 of a flat rotor small against g
    (J2 + J3 - J1 = m h^2 / 6 for the annulus: a relative 2e-5)."""
    from reduced_order.physics.coupling import gyroscopic_coefficients

    c = gyroscopic_coefficients(modal_analysis(paper_design, n_modes=1))
    assert c.ratio == pytest.approx(1.00314, abs=5e-5)
    assert c.g_E2 == pytest.approx(c.g, rel=1e-12)
    assert abs(c.g23) < 1e-3 * c.g and abs(c.g23_rigid) < 1e-4 * c.g_rigid
