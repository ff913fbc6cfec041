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
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import strict_json
from scipy.linalg import block_diag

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

    assert abs(rayleigh(w)) < 1e-12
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


def test_cli_modes_elastic(capsys):
    """``modes --set rotor_model=elastic``: the plate's first tilt and bounce beside the rigid
    drive, g from the plate's deflection, the rotor named in the table and the JSON."""
    assert main(["modes", "--set", "rotor_model=elastic", "--json"]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    assert out["rotor"] == {"model": "elastic",
                            "bending_factor": pytest.approx(preset("paper").rotor_fill_factor)}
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
