"""The calibration with the elastic (plate) rotor: the electrodes' stiffness on the plate's mode
shapes, its first-order (Rayleigh-Ritz) frequency correction, the drive, the fit, ``gyro-fmu
calibrate``.

* the modal electrostatic stiffness of the rigid shapes ``w = x1``, ``theta2 X3``,
  ``-theta3 X2`` is the closed-form ``K6`` of the rigid rotor, entry by entry, also for pads off
  the quadrants with their own biases and radii;
* the Rayleigh correction against the exact biased plate (the electrodes' stiffness assembled
  into the plate's Ritz matrices, all harmonics coupled) at ``beta = phi``, and in the rigid
  limit (``beta = 1000``) against the exact six-dof rigid device with the same electrodes;
* the elastic route's drive is the rigid six-dof device's drive with the same tether width;
* the fits' residuals are model - measured of the reported model, and the findings: the plate
  with ``beta ~ phi`` reproduces drive and bounce, leaves the tilt low, and the bias fits to 0;
* refusals are one line; ``gyro-fmu calibrate --json`` is strict JSON.

Resolution 16 to 48 harmonics x 12 to 18 radial functions: the figures are those of the coarse
models (the full model's table: ``gyro-fmu calibrate``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from strict_json import loads as strict_json

from reduced_order.physics.annular_plate import radial_basis
from reduced_order.physics.elastic_modes import ElasticModalMode, elastic_mode
from reduced_order.physics.elastic_rotor import ElasticMode, ElasticRotor
from reduced_order.physics.electrostatics import (
    Electrodes,
    angular_products,
    electrostatic_stiffness,
    facing_extent,
    modal_electrostatic_stiffness,
)
from reduced_order.physics.imperfect_device import ImperfectDevice, analyse_frequencies
from reduced_order.physics.imperfect_tethers import TetherDeviation
from reduced_order.physics.modes import modal_analysis
from reduced_order.studies.calibration import (
    calibrate,
    calibration_choices,
    model_frequencies_hz,
    physical_assessment,
)
from system_examples import cli

LOW = {"n_harmonics": 32, "N": 16}  # resolution of the fits


@pytest.fixture(scope="module")
def elastic(paper_design):
    """The paper device with the elastic rotor."""
    return paper_design.replace(rotor_model=1.0)


def _rigid_shape(design, family: str) -> ElasticModalMode:
    """The rigid rotor's unit motion as a plate shape of ``family`` (bounce ``w = 1``, tilt about
    E2 ``w = r sin(theta)``, about E3 ``w = -r cos(theta)``): exact in the polynomial basis."""
    rotor = ElasticRotor(design, family, 6, 4)
    plate = rotor.plate
    r = np.linspace(plate.inner_radius, plate.outer_radius, 9)
    p, _, _ = radial_basis(plate, rotor.N, r)
    W = {"bounce": np.ones_like(r), "tilt_e2": r, "tilt_e3": -r}[family]
    q = np.zeros((len(rotor.harmonics), rotor.N))
    q[rotor.harmonics.index(0 if family == "bounce" else 1)] = np.linalg.lstsq(p.T, W,
                                                                               rcond=None)[0]
    return ElasticModalMode(rotor, ElasticMode(1.0, rotor.harmonics, q, np.zeros((4, 3))))


# ------------------------------------------------------------------------------ electrostatics
@pytest.mark.parametrize("electrodes", [
    Electrodes(bias=3.0),
    Electrodes(bias=(3.0, 1.0, 4.0, 2.0), centres=(0.3, 1.9, 3.5, 5.0), span=1.0,
               inner_radius=280e-6, gap=1.5e-6),
], ids=["quadrants", "skewed pads"])
def test_modal_stiffness_of_the_rigid_shapes_is_K6(elastic, electrodes):
    K6 = electrostatic_stiffness(electrodes, elastic)["K6"]
    shapes = {0: _rigid_shape(elastic, "bounce"), 4: _rigid_shape(elastic, "tilt_e2"),
              5: _rigid_shape(elastic, "tilt_e3")}
    scale = np.sqrt(np.abs(np.diag(K6)))
    for i, a in shapes.items():
        for j, b in shapes.items():
            k = modal_electrostatic_stiffness(electrodes, a, b)
            assert abs(k - K6[i, j]) <= 1e-12 * scale[i] * scale[j], (i, j, k, K6[i, j])
    if electrodes.centres != Electrodes().centres:  # off-diagonal entries are exercised
        assert abs(K6[4, 5]) > 0.05 * scale[4] * scale[5]


def test_angular_products_are_the_integrals():
    x, w = np.polynomial.legendre.leggauss(200)
    a, b = -0.4, 1.1
    t = 0.5 * (b + a) + 0.5 * (b - a) * x
    n, m = (0, 1, 3, 4, 8), (0, 1, 2, 4, 5)
    for pn in ("cos", "sin"):
        for pm in ("cos", "sin"):
            f = getattr(np, pn)(np.outer(n, t))
            g = getattr(np, pm)(np.outer(m, t))
            want = (f * (0.5 * (b - a) * w)) @ g.T
            assert np.allclose(angular_products(n, pn, m, pm, a, b), want, atol=1e-14)


def _exact_biased_frequency(mode: ElasticModalMode, electrodes: Electrodes) -> float:
    """The first natural frequency of the plate on its tethers with the electrodes' stiffness
    assembled into the plate's Ritz coordinates (every pair of harmonics) [rad/s]."""
    rotor = mode.rotor
    r1, r2, fill = facing_extent(electrodes, rotor.design)
    x, wx = np.polynomial.legendre.leggauss(rotor.N + 2)
    rg, wg = 0.5 * (r1 + r2) + 0.5 * (r2 - r1) * x, 0.5 * (r2 - r1) * wx
    p, _, _ = radial_basis(rotor.plate, rotor.N, rg)
    A = sum(V * V * angular_products(rotor.harmonics, rotor.parity, rotor.harmonics,
                                     rotor.parity, c - electrodes.span / 2,
                                     c + electrodes.span / 2)
            for c, V in zip(electrodes.centres, electrodes.voltages))
    K = -electrodes.permittivity * fill / electrodes.gap**3 * np.kron(A, (p * wg * rg) @ p.T)
    q = mode.mode.coefficients.ravel()
    assert q @ K @ q == pytest.approx(modal_electrostatic_stiffness(electrodes, mode), rel=1e-12)
    lowest = lambda w: np.linalg.eigvalsh(rotor.dynamic_stiffness(w) + K)[0]  # noqa: E731
    return brentq(lowest, 0.3 * mode.omega, mode.omega * (1 - 1e-9), xtol=1e-11 * mode.omega)


@pytest.mark.parametrize("family, bound", [("tilt_e2", 2e-4), ("bounce", 5e-5)])
def test_rayleigh_correction_against_the_exact_biased_plate(elastic, family, bound):
    # beta = phi, 3.88 V (the rigid fit's bias): the tilt softens by 38 %, the bounce by 23 %.
    # Rayleigh / exact - 1 measured (24 x 14): tilt +6.8e-5, bounce +1.7e-5 (second order in
    # the softening: +3e-6 and +1e-6 at 2 V)
    el = Electrodes(bias=3.88)
    mode = elastic_mode(elastic, family, 24, 14)
    k = modal_electrostatic_stiffness(el, mode)
    assert k / mode.modal_stiffness < -0.2
    rayleigh = math.sqrt(mode.omega**2 + k / mode.modal_mass)
    exact = _exact_biased_frequency(mode, el)
    assert 0.0 < rayleigh / exact - 1.0 < bound


@pytest.mark.parametrize("bias", [0.0, 3.88, (4.5, 4.5, 0.0, 0.0), (4.0, 2.0, 3.0, 1.0)])
def test_rigid_limit_against_the_exact_rigid_device(paper_design, elastic, bias):
    # beta = 1000 against the six-dof rigid device with K6 (32 x 16): the plate's rigid limit
    # differs by -0.9e-4 (tilt) and -2.1e-4 (bounce) without bias; with 3.88 V (tilt -30 %) the
    # difference grows by 0.4e-4 and 0.3e-4: the Rayleigh-Ritz part. Pads at (4.5, 4.5, 0, 0) V
    # couple bounce and tilt (K6[0, 4], K6[0, 5]): per-mode Rayleigh alone would be 0.7 % off,
    # the 3 x 3 Ritz on (tilt E2, tilt E3, bounce) keeps it at 1.2e-4.
    el = Electrodes(bias=bias)
    values = {"width": -0.2e-6}
    rigid = model_frequencies_hz(paper_design, values, el)
    plate = model_frequencies_hz(elastic, {**values, "bending_factor": 1000.0}, el, **LOW)
    assert plate["drive"] == pytest.approx(rigid["drive"], rel=1e-10)
    assert -1.5e-4 < plate["tilt"] / rigid["tilt"] - 1 < -0.5e-4
    assert -2.6e-4 < plate["bounce"] / rigid["bounce"] - 1 < -1.8e-4


# ------------------------------------------------------------------------------ drive
@pytest.mark.parametrize("width", [0.0, -0.2e-6, 0.3e-6])
def test_drive_of_the_changed_design_is_the_rigid_device_drive(paper_design, width):
    d = paper_design.replace(tether_width=paper_design.tether_width + width)
    drive = modal_analysis(d, n_modes=1).first("drive").omega
    device = ImperfectDevice(paper_design, (TetherDeviation(width=width),) * 4)
    assert drive == pytest.approx(analyse_frequencies(device)["drive"], rel=1e-9)


# ------------------------------------------------------------------------------ the fits
def _consistent(fit, design) -> None:
    again = model_frequencies_hz(design, fit.values, **LOW)
    for k in ("drive", "tilt", "bounce"):
        assert fit.model_hz[k] == pytest.approx(again[k], rel=1e-12)
        assert fit.residual_hz[k] == pytest.approx(fit.model_hz[k] - fit.measured_hz[k])
        assert fit.residual_relative[k] == pytest.approx(fit.model_hz[k] / fit.measured_hz[k]
                                                         - 1, abs=1e-14)
    assert fit.rms_relative == pytest.approx(
        math.sqrt(np.mean([r * r for r in fit.residual_relative.values()])))


def test_elastic_fit_with_the_bending_factor(elastic):
    fit = calibrate(elastic, parameters=("width", "bending_factor"), **LOW)
    assert fit.success and fit.rotor["model"] == "elastic"
    assert fit.rotor["bending_factor"] == fit.values["bending_factor"]
    _consistent(fit, elastic)
    # 32 x 16: over-etch 40 nm per side, beta 0.49 = phi^0.76; drive +1.2 %, tilt -8.9 %,
    # bounce +4.4 %
    assert 20e-9 < fit.over_etch_per_side < 80e-9
    phi = elastic.rotor_fill_factor
    assert phi < fit.values["bending_factor"] < 1.5 * phi
    assert fit.residual_relative["tilt"] < -0.05 and fit.rms_relative < 0.08
    ok, why = physical_assessment(fit)
    assert not ok and any("outside phi^2" in w for w in why)
    # drive and tilt alone: fitted exactly, with a plate stiffer than the solid plate
    dt = calibrate(elastic, parameters=("width", "bending_factor"), weights={"bounce": 0.0},
                   **LOW)
    assert max(abs(dt.residual_relative[k]) for k in ("drive", "tilt")) < 1e-6
    assert dt.values["bending_factor"] > 1.0 and dt.residual_relative["bounce"] > 0.15


def test_elastic_fit_with_bias_drives_the_bias_to_zero(elastic):
    # the electrodes soften the tilt, which the plate already has too low: no bias helps
    fit = calibrate(elastic, **LOW)  # width + bias, beta = phi
    _consistent(fit, elastic)
    assert fit.values["bias"] < 1e-3
    assert abs(fit.residual_relative["bounce"]) < 0.02 and fit.residual_relative["tilt"] < -0.1
    es = fit.electrostatics
    assert es["tilt_softening"] > -1e-6
    # per V^2 the plate's tilt softens 1.7 times as much as its bounce (relative to the
    # mechanical stiffnesses): a bias raises the bounce/tilt ratio, already above the measured
    assert es["tilt_softening_per_V2"] < 1.5 * es["bounce_softening_per_V2"] < 0.0
    assert any("a bias raises the ratio" in n for n in fit.notes)


# ------------------------------------------------------------------------------ refusals
@pytest.mark.parametrize("rigid, call, needle", [
    (True, lambda d: calibrate(d, parameters=("width", "bending_factor")), "elastic rotor"),
    (True, lambda d: model_frequencies_hz(d, {"bending_factor": 0.3}), "elastic rotor"),
    (False, lambda d: calibrate(d, parameters=("width", "thickness"), **LOW), "thickness"),
    (False, lambda d: model_frequencies_hz(d, {"thickness": 1e-8}, **LOW), "thickness"),
    (False, lambda d: calibration_choices(d, keys=("a", "z")), "unknown calibration choice"),
])
def test_refusals_are_one_line(paper_design, elastic, rigid, call, needle):
    with pytest.raises(ValueError, match=needle) as err:
        call(paper_design if rigid else elastic)
    assert "\n" not in str(err.value)


# ------------------------------------------------------------------------------ the command
def test_cli_calibrate_json_is_strict(capsys):
    argv = ["calibrate", "--json", "--choices", "a,g", "--harmonics", "16", "--radial", "12"]
    assert cli.main(argv) == 0
    out = capsys.readouterr()
    data = strict_json(out.out)
    assert data["preset"] == "paper" and (data["n_harmonics"], data["N"]) == (16, 12)
    a, g = data["choices"]
    assert (a["key"], g["key"]) == ("a", "g")
    assert a["result"]["rotor"]["model"] == "rigid" and g["result"]["rotor"]["model"] == "elastic"
    assert a["result"]["residual_relative"]["bounce"] > 0.2  # the rigid rotor's bounce
    assert abs(g["result"]["residual_relative"]["bounce"]) < 0.02  # the plate's
    assert "calibration [" in out.err and "2/2" in out.err


def test_cli_calibrate_table(capsys):
    assert cli.main(["calibrate", "--choices", "g", "--harmonics", "16", "--radial", "12"]) == 0
    text = capsys.readouterr().out
    assert "measured drive 13700 Hz" in text and "over-etch" in text and "physical" in text
    assert "g: elastic, beta fixed: width on drive, bounce, no bias" in text


@pytest.mark.parametrize("argv, needle", [
    (["--choices", "a,z"], "--choices"),
    (["--choices", "a,a"], "--choices"),
    (["--harmonics", "0"], "--harmonics"),
    (["--radial", "1"], "--radial"),
])
def test_cli_calibrate_bad_input_one_line(capsys, argv, needle):
    assert cli.main(["calibrate", *argv]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gyro-fmu: error: ") and needle in lines[0]
