"""Tilt and bounce of the plate rotor on the four exact tethers.

Rigid limit (``paper``; H harmonics, N radial functions): with the plate's bending factor
``beta`` the frequencies approach the rigid rotor's (:mod:`reduced_order.physics.modes`: tilt
16 250.16 Hz, bounce 25 200.00 Hz) as ``1 / beta``:

    beta / phi   bounce error   tilt error     (H = 16, N = 20)
    1e2          -5.79e-03      -2.45e-03
    1e3          -5.84e-04      -2.49e-04
    1e4          -5.84e-05      -2.75e-05
    1e5          -5.84e-06      -5.39e-06
    1e6          -5.84e-07      -3.18e-06

The tilt's floor, -2.9e-6, is the arc mean of the joint (``sinc(w / 2R)^2`` on the tethers'
stiffness); the rotary inertia ``mu h^2 / 12`` gives the plate the rigid rotor's J2.

Elastic rotor (``beta = phi``), first frequency [Hz] by harmonics H and basis size N:

    preset         family  H      N=12      N=20      N=28
    paper          bounce  16     17555.05  17555.03  17555.03
                           64     17451.83  17437.65  17437.54
                           256    17442.92  17411.73  17409.02
                           1024   17442.90  17411.54  17408.34
    paper          tilt    16     13574.14  13574.14  13574.14
                           64     13460.46  13459.19  13459.19
                           256    13421.24  13396.94  13395.37
                           1024   13421.06  13395.66  13393.10
    solid-annulus  bounce  16     19097.61  19097.61  19097.61
                           64     19008.78  19007.76  19007.76
                           256    18992.47  18985.58  18985.42
                           1024   18992.41  18985.06  18984.52
    solid-annulus  tilt    16     14875.18  14875.18  14875.18
                           64     14800.50  14800.49  14800.49
                           256    14761.62  14757.46  14757.43
                           1024   14761.12  14755.92  14755.57

(H = 1024, N = 44: paper 17407.58 / 13392.57 Hz, solid-annulus 18984.38 / 14755.52 Hz.) The
slow convergence in H is the plate's local compliance under the tethers' line moments, cut off by
the arc mean only at ``n ~ 2 R / w ~ 240``; high harmonics need the larger N (boundary layer of
width ``R / n`` at the joint).

The two-nodal-diameter families (first root, above the free plate's n = 2 pole, [Hz]):

    preset         family        H      N=12      N=20      N=28
    paper          saddle_bend   16     31413.04  31413.03  31413.03
                                 64     31363.07  31356.08  31356.02
                                 256    31358.83  31343.76  31342.45
    paper          saddle_twist  16     27428.83  27428.83  27428.83
                                 64     27424.27  27424.25  27424.25
                                 256    27423.25  27423.06  27423.06
    solid-annulus  saddle_bend   16     37081.39  37081.39  37081.39
                                 64     37046.53  37046.11  37046.11
                                 256    37040.18  37037.46  37037.40
    solid-annulus  saddle_twist  16     32807.09  32807.09  32807.09
                                 64     32805.41  32805.40  32805.40
                                 256    32804.97  32804.96  32804.96

(H = 1024, N = 44: paper 31341.76 / 27423.00 Hz, solid-annulus 37036.99 / 32804.94 Hz; the free
plates' n = 2 modes 26838.6 and 32258.3 Hz.) Twisting the tethers on the nodal lines adds
little (2 %); bending them at the antinodes 17 % (paper).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import strict_json
from scipy.linalg import block_diag, eigh

from reduced_order import preset
from reduced_order.physics.elastic_rotor import (
    ELASTIC_FAMILIES,
    ElasticRotor,
    elastic_frequencies_hz,
    rotor_plate,
)
from reduced_order.physics.modes import modal_analysis
from system_examples.cli import main


@pytest.fixture(scope="module")
def paper():
    return preset("paper")


@pytest.fixture(scope="module")
def rigid_hz(paper):
    return {k: v[0] for k, v in modal_analysis(paper, 1).frequencies_hz().items()}


@pytest.mark.parametrize("factor, tol_bounce, tol_tilt", [(1e3, 7e-4, 3e-4), (1e5, 7e-6, 6e-6)])
def test_rigid_limit(paper, rigid_hz, factor, tol_bounce, tol_tilt):
    beta = factor * paper.rotor_fill_factor
    bounce = ElasticRotor(paper, "bounce", 16, 20, beta).first_frequency_hz()
    tilt = ElasticRotor(paper, "tilt_e2", 16, 20, beta).first_frequency_hz()
    assert -tol_bounce < bounce / rigid_hz["bounce"] - 1.0 < 0.0
    assert -tol_tilt < tilt / rigid_hz["tilt"] - 1.0 < 0.0


def test_rigid_limit_mode_shapes(paper):
    """A stiff plate moves as the rigid rotor: the tips follow the rigid tip vectors."""
    R = paper.attach_radius
    beta = 1e5 * paper.rotor_fill_factor
    er = ElasticRotor(paper, "bounce", 8, 12, beta)
    tips = er.mode(er.natural_frequencies()[0]).tip_motion * np.array([1.0, R, R])
    np.testing.assert_allclose(tips, np.tile([1.0, 0.0, 0.0], (4, 1)), atol=1e-4)
    er = ElasticRotor(paper, "tilt_e2", 8, 12, beta)
    tips = er.mode(er.natural_frequencies()[0]).tip_motion
    # w = theta2 r sin(theta): the tethers on E3 bend (U = +-R, Delta = -+1), those on E2 twist
    expected = np.array([[0, 0, 1], [R, -1, 0], [0, 0, -1], [-R, 1, 0]])
    np.testing.assert_allclose(tips / np.array([R, 1, 1]), expected / np.array([R, 1, 1]),
                               atol=1e-4)


def test_assembled_dynamic_stiffness_is_singular_at_the_roots(paper):
    """The condensed determinant's roots and modes are those of the assembled Ritz system."""
    er = ElasticRotor(paper, "tilt_e3", 6, 12)
    w = er.natural_frequencies()[0]
    q = er.mode(w).coefficients.ravel()
    M = block_diag(*er.matrices[0])

    def rayleigh(omega):  # q^T Z(omega) q / (omega^2 q^T M q)
        return q @ er.dynamic_stiffness(omega) @ q / (omega**2 * (q @ M @ q))

    # set by the two routes' roundoff, not by the root's tolerance (1e-12 relative): 2e-13
    # to 1.9e-12 on OpenBLAS's kernels and thread counts
    assert abs(rayleigh(w)) < 2e-11
    assert rayleigh(1.01 * w) == pytest.approx(-0.0197, rel=1e-2)
    Zq = er.dynamic_stiffness(w) @ q
    assert np.linalg.norm(Zq) < 1e-8 * w**2 * np.linalg.norm(M @ q)


def test_convergence(paper):
    f = {(H, N): ElasticRotor(paper, "bounce", H, N).first_frequency_hz()
         for H, N in ((64, 20), (64, 28), (256, 28))}
    assert abs(f[64, 28] / f[64, 20] - 1.0) < 1e-5
    assert abs(f[256, 28] / f[64, 28] - 1.0) < 2e-3
    assert f[256, 28] == pytest.approx(17407.6, rel=1e-4)  # H = 1024, N = 44


def test_elastic_frequencies_and_symmetry(paper):
    f = elastic_frequencies_hz(paper, n_harmonics=64, N=20)
    assert set(f) == set(ELASTIC_FAMILIES)
    assert f["tilt_e2"] == pytest.approx(f["tilt_e3"], rel=1e-10)
    # flexibility lowers the tilt below the drive (14.7 kHz) and the bounce by about 31 %
    assert f["tilt_e2"] == pytest.approx(13459.19, rel=1e-5)
    assert f["bounce"] == pytest.approx(17437.65, rel=1e-5)


def test_frequencies_fall_with_the_bending_factor(paper):
    phi = paper.rotor_fill_factor
    for name in ("bounce", "tilt_e2"):
        f = [ElasticRotor(paper, name, 16, 12, b * phi).first_frequency_hz()
             for b in (100.0, 10.0, 3.0, 1.0, 0.5)]
        assert np.all(np.diff(f) < 0.0)


def test_rotor_plate_and_validation(paper):
    plate = rotor_plate(paper)
    stiff = rotor_plate(paper, 10.0)
    assert stiff.bending_stiffness == pytest.approx(
        plate.bending_stiffness * 10.0 / paper.rotor_fill_factor)
    assert stiff.areal_mass == plate.areal_mass
    with pytest.raises(ValueError, match="bending_factor"):
        rotor_plate(paper, -1.0)
    with pytest.raises(ValueError, match="family"):
        ElasticRotor(paper, "drive")
    with pytest.raises(ValueError, match="n_harmonics"):
        ElasticRotor(paper, "bounce", 0)


def test_solid_annulus():
    d = preset("solid-annulus")
    f = ElasticRotor(d, "tilt_e2", 64, 20).first_frequency_hz()
    assert f == pytest.approx(14800.49, rel=1e-5)
    assert math.isfinite(ElasticRotor(d, "bounce", 16, 12).first_frequency_hz())


# ------------------------------------------------------------------ reduced-order data
from reduced_order.models.reductors import elastic_modal_model, symmetric_modal_model  # noqa: E402
from reduced_order.physics.coupling import (  # noqa: E402
    gyroscopic_coefficients,
    inertial_participation,
)
from reduced_order.physics.elastic_modes import elastic_coupling, elastic_mode  # noqa: E402


@pytest.fixture(scope="module")
def rigid_analysis(paper):
    return modal_analysis(paper, 1)


@pytest.fixture(scope="module")
def stiff_modes(paper):
    beta = 1e3 * paper.rotor_fill_factor
    return elastic_mode(paper, "tilt_e2", 16, 20, beta), elastic_mode(paper, "bounce", 16, 20, beta)


def test_rigid_limit_of_modal_masses_and_couplings(paper, rigid_analysis, stiff_modes):
    """A plate 1000 times stiffer than the rotor's has the rigid rotor's modal data (0.5 %)."""
    tilt, bounce = stiff_modes
    assert tilt.modal_mass == pytest.approx(rigid_analysis.first("tilt").modal_mass, rel=5e-3)
    assert bounce.modal_mass == pytest.approx(rigid_analysis.first("bounce").modal_mass,
                                              rel=5e-3)
    c = elastic_coupling(tilt, bounce, rigid_analysis)
    rigid = gyroscopic_coefficients(rigid_analysis)
    assert c.g == pytest.approx(rigid.g, rel=5e-3)
    assert c.g_E2 == pytest.approx(c.g, rel=1e-12)
    assert c.g23 == pytest.approx(rigid.g23, rel=5e-3)
    assert c.inertial_tilt == pytest.approx(inertial_participation(rigid_analysis).tilt_E2,
                                            rel=5e-3)
    assert c.bounce_participation == pytest.approx(
        symmetric_modal_model(paper).bounce_participation, rel=5e-3)


def test_rayleigh_quotient(paper, stiff_modes):
    """Twice the strain energy (plate and tethers) equals omega^2 times the modal mass."""
    for m in (*stiff_modes, elastic_mode(paper, "tilt_e2", 16, 20),
              elastic_mode(paper, "bounce", 16, 20)):
        assert m.strain_energy_stiffness == pytest.approx(m.modal_stiffness, rel=1e-9)


def test_elastic_modal_model(paper):
    """rotor_model = 1: the drive is the rigid rotor's, tilt and bounce are the plate's."""
    rigid = symmetric_modal_model(paper)
    design = paper.replace(rotor_model=1.0)
    H, N = 64, 20
    model = elastic_modal_model(design, H, N)
    np.testing.assert_allclose(model.mass_matrix[0, 0], rigid.mass_matrix[0, 0], rtol=1e-12)
    np.testing.assert_allclose(model.stiffness_matrix[0, 0], rigid.stiffness_matrix[0, 0],
                               rtol=1e-12)
    np.testing.assert_allclose(model.damping_matrix[0, 0], rigid.damping_matrix[0, 0],
                               rtol=1e-12)
    assert model.inertial_participation[0] == pytest.approx(rigid.inertial_participation[0],
                                                            rel=1e-12)
    hz = np.sqrt(np.diag(model.stiffness_matrix) / np.diag(model.mass_matrix)) / (2 * math.pi)
    f = elastic_frequencies_hz(paper, n_harmonics=H, N=N)
    np.testing.assert_allclose(hz[1:], [f["tilt_e2"], f["tilt_e3"], f["bounce"]], rtol=1e-9)
    assert model.g_rigid == rigid.g_rigid
    assert model.g == pytest.approx(1.0812 * rigid.g, rel=2e-3)  # the outer rim lags the joint


def test_design_fields_and_validation(paper):
    assert paper.rotor_model == 0.0 and not paper.elastic_rotor
    assert paper.rotor_bending is None
    assert paper.replace(rotor_bending_factor=2.0).rotor_bending == 2.0
    with pytest.raises(ValueError, match="cannot be elastic"):
        paper.replace(rotor=paper.rotor_mass_properties, rotor_model=1.0)
    with pytest.raises(ValueError, match="rotor_model"):
        paper.replace(rotor_model=0.5)


def test_cli_modes_elastic(capsys, tmp_path):
    """``modes --set rotor_model=elastic``: the plate's first tilt and bounce beside the rigid
    drive, g from the plate's deflection, the rotor named in the table and the JSON, the plate
    modes not carried listed and their shapes drawn."""
    assert main(["modes", "--set", "rotor_model=elastic", "--json", "--out", str(tmp_path)]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    rotor = out["rotor"]
    assert {k: rotor[k] for k in ("model", "bending_factor")} == {
        "model": "elastic", "bending_factor": pytest.approx(preset("paper").rotor_fill_factor)}
    # the two-nodal-diameter pair, split by the tethers, below twice the bounce frequency
    assert [(m["family"], m["index"], m["carried"], m["multiplicity"])
            for m in rotor["not_carried"]] == [("saddle_twist", 1, False, 1),
                                               ("saddle_bend", 1, False, 1)]
    assert [m["frequency_hz"] for m in rotor["not_carried"]] == [
        pytest.approx(27423.06, abs=0.05), pytest.approx(31342.38, abs=0.05)]
    assert (tmp_path / "elastic_modes.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "modes_drive.png").is_file()
    f = {k: [m["frequency_hz"] for m in v] for k, v in out["families"].items()}
    assert len(f["drive"]) == 3 and len(f["tilt"]) == len(f["bounce"]) == 1
    assert round(f["drive"][0], 1) == 14700.0
    assert f["tilt"][0] == pytest.approx(13395.3, abs=0.1)
    assert f["bounce"][0] == pytest.approx(17408.9, abs=0.1)
    tilt = out["families"]["tilt"][0]
    assert out["angular_gain"] == pytest.approx(out["coupling"] / tilt["modal_mass"], rel=1e-12)
    assert out["coupling"] == pytest.approx(1.0805 * out["coupling_rigid"], rel=2e-3)
    assert main(["modes", "--set", "rotor_model=elastic", "--set",
                 "rotor_bending_factor=2"]) == 0
    text = capsys.readouterr().out
    assert "elastic rotor" in text and "bending factor 2:" in text
    assert sum(line.startswith("tilt") for line in text.splitlines()) == 1
    # a plate five times stiffer: the saddles rise above twice the (tether-held) bounce
    assert "not carried by the reduced-order model: none" in text
    assert not any(line.startswith("saddle_") for line in text.splitlines())


# ------------------------------------------------------------------ the whole spectrum
from reduced_order.analysis.elastic_plots import ELASTIC_MODES_PNG, plot_elastic_modes  # noqa: E402
from reduced_order.physics.annular_plate import free_plate_frequencies  # noqa: E402
from reduced_order.physics.elastic_rotor import PLATE_FAMILIES, elastic_spectrum  # noqa: E402

TWO_PI = 2.0 * math.pi


@pytest.mark.parametrize("name", PLATE_FAMILIES)
def test_roots_above_the_poles_are_those_of_the_assembled_system(paper, name):
    """Every root up to 160 kHz, most above poles of the condensed determinant, makes the
    assembled Ritz dynamic stiffness singular, and the Wittrick-Williams count equals the
    assembled matrix's negative eigenvalues plus the tethers' clamped-clamped frequencies."""
    er = ElasticRotor(paper, name, 6, 12)
    w_max = TWO_PI * 160e3
    roots = er.natural_frequencies(w_max)
    assert roots.size >= 1 and roots[-1] > er.upper_bound()  # a root above the first pole

    def smallest_singular_value(omega):  # relative to the largest
        s = np.linalg.svd(er.dynamic_stiffness(omega), compute_uv=False)
        return s[-1] / s[0]

    for w in roots:
        assert smallest_singular_value(w) < 1e-15
        assert smallest_singular_value(w) < 1e-3 * smallest_singular_value(w * (1.0 + 1e-4))
    for w in np.linspace(0.02, 1.0, 9) * w_max:
        negative = np.count_nonzero(np.linalg.eigvalsh(er.dynamic_stiffness(w)) < 0.0)
        assert er.mode_count(w) == negative + er.tether_poles(w).size
        assert er.mode_count(w) == np.count_nonzero(roots < w)
    # the signed determinant changes sign only at the roots, also across the plate's poles
    lam = er.free_eigenvalues
    poles = np.sqrt(lam[(lam > (0.02 * w_max) ** 2) & (lam < w_max**2)])
    assert poles.size >= 1
    grid = np.sort(np.concatenate([np.linspace(0.02, 1.0, 97) * w_max, poles * (1.0 - 1e-6),
                                   poles * (1.0 + 1e-6)]))
    signs = np.sign([er.signed_frequency_function(w) for w in grid])
    assert np.count_nonzero(signs[1:] != signs[:-1]) == np.count_nonzero(roots > grid[0])


def test_first_roots_unchanged_below_the_first_pole(paper):
    """Up to the first pole the roots are the same whether or not the search goes beyond it."""
    for name in ("tilt_e2", "bounce"):
        er = ElasticRotor(paper, name, 16, 12)
        below = er.natural_frequencies()
        beyond = er.natural_frequencies(3.0 * er.upper_bound())
        np.testing.assert_allclose(beyond[:below.size], below, rtol=1e-11)
        assert beyond.size > below.size


@pytest.fixture(scope="module")
def saddles(paper):
    return {(name, H, N): ElasticRotor(paper, name, H, N).natural_frequencies(TWO_PI * 40e3)[0]
            for name in ("saddle_bend", "saddle_twist") for H, N in ((16, 12), (16, 20), (64, 20))}


def test_saddle_frequencies_converge(saddles):
    for name, f64 in (("saddle_bend", 31356.08), ("saddle_twist", 27424.25)):
        assert abs(saddles[name, 16, 20] / saddles[name, 16, 12] - 1.0) < 1e-6
        assert abs(saddles[name, 64, 20] / saddles[name, 16, 20] - 1.0) < 2e-3
        assert saddles[name, 64, 20] / TWO_PI == pytest.approx(f64, rel=1e-6)


@pytest.mark.parametrize("name", ["saddle_bend", "saddle_twist"])
def test_saddles_between_the_free_plate_and_massless_tethers(paper, saddles, name):
    """The tethers (positive dynamic stiffness, falling with omega) hold the first saddle mode
    between the free plate's first two-nodal-diameter frequency and the frequency with the
    tethers as the stiffer springs they are at half the mode's frequency.

    At the root ``omega^2`` is the lowest eigenvalue of ``(K + T^T Z(omega) T, M)``: with
    ``Z(omega) >= 0`` it is at least the free plate's (springs raise frequencies), and as
    ``Z(omega) <= Z(omega / 2)`` (the tethers' inertia lowers their stiffness) at most that of
    ``(K + T^T Z(omega / 2) T, M)``."""
    er = ElasticRotor(paper, name, 16, 12)
    w = saddles[name, 16, 12]
    Z = er.tether_stiffness(w)
    assert np.all(np.linalg.eigvalsh(Z[:3, :3]) > 0.0)
    free = math.sqrt(er.free_eigenvalues[0, 0])  # harmonic 2, the family's lowest
    assert free == pytest.approx(np.sqrt(er.free_eigenvalues[:, 0].min()), rel=1e-12)
    M, K, T = er.matrices
    Tall = np.concatenate(list(T), axis=1)
    stiff = np.sqrt(eigh(block_diag(*K) + Tall.T @ er.tether_stiffness(0.5 * w) @ Tall,
                         block_diag(*M), eigvals_only=True)[0])
    assert free < w < stiff
    # the free plate without the section's rotary inertia: 26.84 kHz
    bare = free_plate_frequencies(rotor_plate(paper), 2, 12, 1)[0]
    assert bare / TWO_PI == pytest.approx(26838.6, rel=1e-5)
    assert 0.0 < bare / free - 1.0 < 1e-3


def test_four_fold_symmetry(paper):
    """The tethers split the free plate's n = 2 pair (saddle_bend, saddle_twist) but not the
    tilt pair; each family moves the tethers in its own pattern."""
    w_max = TWO_PI * 100e3
    tilt = {name: ElasticRotor(paper, name, 16, 12).natural_frequencies(w_max)
            for name in ("tilt_e2", "tilt_e3")}
    assert tilt["tilt_e2"].size == 2
    np.testing.assert_allclose(tilt["tilt_e3"], tilt["tilt_e2"], rtol=1e-10)
    bend = ElasticRotor(paper, "saddle_bend", 16, 12)
    twist = ElasticRotor(paper, "saddle_twist", 16, 12)
    wb, wt = bend.natural_frequencies(w_max)[0], twist.natural_frequencies(w_max)[0]
    assert wb / wt - 1.0 > 0.1  # bending the tethers at the antinodes is much the stiffer
    tb, tt = bend.mode(wb).tip_motion, twist.mode(wt).tip_motion
    alternate = np.array([1.0, -1.0, 1.0, -1.0])
    np.testing.assert_allclose(tb[:, 0], tb[0, 0] * alternate, rtol=1e-12)  # bend in turn
    np.testing.assert_allclose(tt[:, 2], tt[0, 2] * alternate, rtol=1e-12)  # twist in turn
    assert np.all(tb[:, 2] == 0.0) and np.all(tt[:, :2] == 0.0)
    assert bend.engages == (True, False) and twist.engages == (False, True)


@pytest.fixture(scope="module")
def spectrum(paper):
    return elastic_spectrum(paper, n_harmonics=16, N=12)


def test_elastic_spectrum(paper, spectrum):
    """Up to twice the bounce frequency: the carried tilt pair and bounce, then the two
    saddles; the frequencies are the families' roots."""
    assert [(m.family, m.index, m.carried, m.multiplicity) for m in spectrum.modes] == [
        ("tilt_e2", 1, True, 2), ("bounce", 1, True, 1), ("saddle_twist", 1, False, 1),
        ("saddle_bend", 1, False, 1)]
    f = {m.family: m.frequency_hz for m in spectrum.modes}
    assert spectrum.f_max_hz == pytest.approx(2.0 * f["bounce"], rel=1e-12)
    assert f["bounce"] == pytest.approx(ElasticRotor(paper, "bounce", 16, 12)
                                        .first_frequency_hz(), rel=1e-11)
    wide = elastic_spectrum(paper, 160e3, 6, 12)
    assert {m.family for m in wide.modes} == set(PLATE_FAMILIES) - {"tilt_e3"}
    assert [m.carried for m in wide.modes].count(True) == 2
    assert all(m.frequency_hz < 160e3 for m in wide.modes)
    assert strict_json.loads(json.dumps(wide.to_dict()))["modes"][-1]["family"] == "bounce"
    with pytest.raises(ValueError, match="f_max_hz"):
        elastic_spectrum(paper, -1.0, 6, 12)


def test_deflection_field(spectrum):
    """The drawn field has the normalisation of the modes: the bounce's mean deflection over
    the joint circle 1 m, the tilt's ``sin(theta)`` part there ``R`` (1 rad)."""
    theta = np.linspace(0.0, TWO_PI, 2048, endpoint=False)
    tilt, bounce = spectrum.carried
    R = tilt.rotor.plate.inner_radius
    w = bounce.rotor.deflection(bounce.shape(), R, theta)[0]
    assert w.mean() == pytest.approx(1.0, rel=1e-12)
    w = tilt.rotor.deflection(tilt.shape(), R, theta)[0]
    assert 2.0 * np.mean(w * np.sin(theta)) == pytest.approx(R, rel=1e-12)


def test_plot_elastic_modes(spectrum, tmp_path):
    paths = plot_elastic_modes(spectrum, tmp_path, not_carried=2)
    assert paths == [tmp_path / ELASTIC_MODES_PNG]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="not_carried"):
        plot_elastic_modes(spectrum, tmp_path, not_carried=-1)
