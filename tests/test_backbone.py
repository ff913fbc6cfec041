"""Geometric nonlinearity: the nonlinear rod, its FE check, the backbone, the CLI.

* the rod's linear limit is the existing linear static stiffness of every family, and its
  backbone starts at the exact linear drive frequency;
* the tensioned tether: energy identity, symmetry, torque = dV/dtheta, the Euler-Bernoulli
  stretch coefficient, the closed-form cubic coefficient;
* the corotational FE: analytic gradient and Hessian, exact linear limit, O(h^2) convergence to
  the rod, cubic coefficient and frequency shifts at 0.01 rad and a_1% within 5 % (measured:
  0.2 % at 32 elements);
* the backbone: the exact period against the Duffing elliptic integral, monotone, a_1% by its
  definition, the rounding rule, tilt and bounce stiffening against the first-order
  perturbation; the scale-factor columns (the operating point's: rows at 1 mrad and the
  default amplitude, the force-rebalance ratio is the drive shift, a_SF1% by its definition,
  the sensitivity d ln SF / d ln a);
* ``gyro-fmu backbone``: JSON shape, table, plot, one-line errors.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.special import ellipk
from strict_json import loads as strict_json

from reduced_order.analysis import backbone as bb
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.physics import nonlinear_fem as nf
from reduced_order.physics import nonlinear_tether as nt
from reduced_order.physics.design import section_properties
from reduced_order.physics.modes import family, modal_analysis
from system_examples import cli


@pytest.fixture(scope="module")
def result(paper_design):
    return bb.backbone(paper_design)


# ------------------------------------------------------------------------------ the rod
def test_linear_limit_is_the_linear_static_stiffness(paper_design):
    d = paper_design
    K1 = family(d, "drive").static_stiffness()
    e = np.array([-d.attach_radius, 1.0])
    K0 = nt.tensioned_tip_stiffness(nt._in_plane(d), 0.0)
    assert 4 * e @ K0 @ e == pytest.approx(K1, rel=1e-12)
    assert nt.tilt_stiffness(d, 0.0) == pytest.approx(family(d, "tilt").static_stiffness(),
                                                      rel=1e-12)
    assert nt.bounce_stiffness(d, 0.0) == pytest.approx(family(d, "bounce").static_stiffness(),
                                                        rel=1e-12)
    theta = 1e-7  # the membrane term is K3 theta^2 / K1 ~ 5e-11 here
    assert nt.drive_restoring_torque(d, theta) / theta == pytest.approx(K1, rel=1e-9)
    assert nt.drive_tether_state(d, 0.0).torque == 0.0


def test_backbone_starts_at_the_linear_modal_frequencies(paper_design, result):
    first = modal_analysis(paper_design, 1)
    p = bb.backbone_point(paper_design, result.rod, result.linear_hz, 1e-8)  # shift 2e-13
    assert p.drive_hz == pytest.approx(first.first("drive").frequency_hz, rel=1e-10)
    assert p.tilt_hz == pytest.approx(first.first("tilt").frequency_hz, rel=1e-10)
    assert p.bounce_hz == pytest.approx(first.first("bounce").frequency_hz, rel=1e-10)
    assert result.rod.linear_stiffness == pytest.approx(family(paper_design, "drive")
                                                        .static_stiffness(), rel=1e-7)


def test_tensioned_beam_energy_identity_and_symmetry(paper_design):
    b = nt._out_of_plane(paper_design)
    for N in (-1e-5, 0.0, 1e-6, 1e-4, 1e-3):
        K = nt.tensioned_tip_stiffness(b, N)
        assert K[0, 1] == pytest.approx(K[1, 0], rel=1e-9)
        tip = (3e-7, -2e-3)
        s = nt.tensioned_solution(b, N, tip)
        assert tip @ K @ tip == pytest.approx(2 * (s.bending_energy + N * s.stretch), rel=1e-9)
        assert (s.Q, s.M) == pytest.approx(tuple(K @ tip), rel=1e-9)
    # tension stiffens, compression softens
    k = [nt.tensioned_tip_stiffness(b, N)[0, 0] for N in (-1e-5, 0.0, 1e-4)]
    assert k[0] < k[1] < k[2]


def test_even_functions_series_and_closed_form_agree():
    """Both sides of the switch at |s| x_max^2 = 1e-3, tension and compression."""
    x = np.linspace(0.0, 1.0, 7)
    for sign in (1.0, -1.0):
        series = nt.even_functions(sign * 1e-3 * (1 - 1e-9), x)
        closed = nt.even_functions(sign * 1e-3 * (1 + 1e-9), x)
        for u, v in zip(series, closed):
            np.testing.assert_allclose(u, v, rtol=1e-8, atol=1e-15)


def test_torque_is_the_derivative_of_the_energy(paper_design):
    for theta in (1e-3, 5e-3, 1e-2, 5e-2):
        h = 1e-4 * theta
        dV = (nt.drive_tether_state(paper_design, theta + h).energy
              - nt.drive_tether_state(paper_design, theta - h).energy) / (2 * h)
        assert nt.drive_tether_state(paper_design, theta).torque == pytest.approx(dV, rel=1e-7)


def test_stretch_coefficient_and_cubic_stiffness(paper_design):
    d = paper_design
    r = d.attach_radius / d.tether_length
    c = nt.drive_stretch_coefficient(d)
    assert c == pytest.approx(3 * r * (r - 1) / 5 + 1 / 15, rel=1e-3)  # Euler-Bernoulli
    EA = d.youngs_modulus * section_properties(d).A
    theta = 1e-4
    assert nt.drive_tether_state(d, theta).axial_force == pytest.approx(EA * c * theta**2,
                                                                        rel=1e-3)
    K1 = family(d, "drive").static_stiffness()
    K3 = nt.drive_cubic_stiffness(d)
    assert (nt.drive_restoring_torque(d, theta) - K1 * theta) / theta**3 == pytest.approx(
        K3, rel=1e-3)
    assert bb.rod_curve(d, 0.01).cubic_stiffness == pytest.approx(K3, rel=1e-5)


def test_rod_rejects_bad_angles(paper_design):
    for bad in (float("nan"), float("inf"), 0.2):
        with pytest.raises(ValueError, match="drive angle"):
            nt.drive_tether_state(paper_design, bad)


# ------------------------------------------------------------------------------ the FE
def test_fe_gradient_and_hessian_are_the_derivatives_of_the_energy(paper_design):
    mesh = nf.corotational_tether(paper_design, 4)
    rng = np.random.default_rng(1)
    q = rng.normal(size=15) * 1e-6
    q[2::3] *= 3e3  # rotations ~ 3e-3 rad
    _, g, H, _ = nf.element_energy(mesh, q)
    h = 1e-11
    eye = np.eye(q.size)
    g_num = [(nf.element_energy(mesh, q + h * e, False)[0]
              - nf.element_energy(mesh, q - h * e, False)[0]) / (2 * h) for e in eye]
    H_num = np.array([(nf.element_energy(mesh, q + h * e)[1]
                       - nf.element_energy(mesh, q - h * e)[1]) / (2 * h) for e in eye])
    np.testing.assert_allclose(g_num, g, atol=1e-6 * np.max(np.abs(g)))
    np.testing.assert_allclose(H_num, H, atol=1e-6 * np.max(np.abs(H)))


def test_fe_linear_limit_is_exact_on_any_mesh(paper_design):
    K1 = family(paper_design, "drive").static_stiffness()
    for n in (1, 3, 10):
        c = nf.fe_drive_curve(paper_design, [1e-7], n)
        assert c.torque[0] / 1e-7 == pytest.approx(K1, rel=1e-8)


def test_fe_converges_to_the_rod(paper_design, result):
    """Drive frequency shift at 0.01 rad: error ~h^2 until the von Karman level (~5e-4)."""
    rod_shift = float(result.rod.frequency_ratio(0.01)) - 1
    errors = [abs(bb.fe_curve(paper_design, 0.01, n).frequency_ratio(0.01) - 1 - rod_shift)
              / rod_shift for n in (4, 8, 16, 32, 64)]
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5, errors  # O(h^2)
    assert errors[-1] < 2e-3, errors


def test_rod_and_fe_agree_within_5_percent(result):
    check = result.fe_check
    assert check.amplitudes_rad == (0.01, result.a_1pct_rad)
    assert all(abs(d) < 0.05 for d in check.relative_difference)  # required
    assert all(abs(d) < 0.005 for d in check.relative_difference)  # measured: 0.2 %
    assert check.cubic_stiffness_fe == pytest.approx(result.drive_cubic_stiffness, rel=0.005)


# ------------------------------------------------------------------------------ the backbone
def test_exact_period_is_the_duffing_elliptic_integral():
    curve = bb.DriveCurve("duffing", 0.1, np.array([1.0, 5000.0]), np.array([1.0]), 0.0)
    a = np.array([1e-4, 1e-3, 0.01, 0.05])
    eps = 5000.0 * a**2
    exact = np.pi * np.sqrt(1 + eps) / (2 * ellipk(eps / (2 * (1 + eps))))
    np.testing.assert_allclose(curve.frequency_ratio(a), exact, rtol=1e-12)
    np.testing.assert_allclose(curve.harmonic_balance_ratio(a), np.sqrt(1 + 0.75 * eps))
    assert curve.harmonic_balance_ratio(1e-4) == pytest.approx(exact[0], rel=1e-7)


def test_backbone_monotone_and_a_1pct_by_its_definition(result):
    amps = [p.amplitude_rad for p in result.backbone]
    assert amps == sorted(amps)
    assert set(amps) >= {0.001, DRIVE_AMPLITUDE, 0.005, 0.01, result.a_1pct_rad}
    for key in ("drive_hz", "tilt_hz", "bounce_hz"):
        values = [getattr(p, key) for p in result.backbone]
        assert all(a < b for a, b in zip(values, values[1:])), key
    a = np.linspace(0.0, 0.01, 41)
    assert np.all(np.diff(result.rod.frequency_ratio(a)) > 0)
    assert result.rod.frequency_ratio(result.a_1pct_rad) - 1 == pytest.approx(0.01, abs=1e-12)
    # the Duffing estimate sqrt(0.01 / (3 K3 / (8 K1))) within 1 %
    assert result.a_1pct_rad == pytest.approx((0.01 / result.duffing_shift_coefficient) ** 0.5,
                                              rel=0.01)
    assert result.default_drive_amplitude_rad == 0.002
    # ... the project's default drive amplitude (AGC setpoint, every analysis)
    assert result.default_drive_amplitude_rad == DRIVE_AMPLITUDE
    point = next(p for p in result.backbone if p.amplitude_rad == result.a_1pct_rad)
    assert point.drive_hz == pytest.approx(1.01 * result.linear_hz["drive"], rel=1e-12)


@pytest.mark.parametrize("a, rounded", [(0.002297, 0.002), (0.0099999, 0.009), (0.01, 0.01),
                                        (3.4e-5, 3e-5), (0.9, 0.9), (1.0, 1.0), (0.02, 0.02)])
def test_default_amplitude_rounds_down_to_one_digit(a, rounded):
    assert bb.default_drive_amplitude(a) == rounded


def test_default_amplitude_rejects_nonsense():
    for bad in (0.0, -1e-3, float("nan")):
        with pytest.raises(ValueError, match="a_1pct"):
            bb.default_drive_amplitude(bad)


def test_tilt_and_bounce_stiffening_first_order(paper_design, result):
    """Small a: the mean stiffening is N_mean times the geometric stiffness of the linear
    shape, and the 2 f_D part equals the mean part (N = E A c a^2 cos^2)."""
    d = paper_design
    a = 1e-4
    p = bb.backbone_point(d, result.rod, result.linear_hz, a)
    sec = section_properties(d)
    N_mean = 0.5 * d.youngs_modulus * sec.A * nt.drive_stretch_coefficient(d) * a**2
    assert p.tension_mean_n == pytest.approx(N_mean, rel=1e-4)
    R, L = d.attach_radius, d.tether_length
    b = nt._out_of_plane(d)
    geo_tilt = (2 * (2 * nt.tensioned_solution(b, 0.0, (-R, 1.0)).stretch - R)
                + 2 * (sec.I1 + sec.I2) / (sec.A * L))
    geo_bounce = 4 * 2 * nt.tensioned_solution(b, 0.0, (1.0, 0.0)).stretch
    for hz, f0, K0, geo, mod in (
            (p.tilt_hz, result.linear_hz["tilt"], nt.tilt_stiffness(d, 0.0), geo_tilt,
             p.tilt_modulation),
            (p.bounce_hz, result.linear_hz["bounce"], nt.bounce_stiffness(d, 0.0), geo_bounce,
             p.bounce_modulation)):
        dK = (hz / f0) ** 2 - 1
        assert dK == pytest.approx(geo * N_mean / K0, rel=1e-3)
        assert mod == pytest.approx(dK, rel=1e-3)


def test_scale_factor_columns(paper_design, paper_model, result):
    """Each row's scale factor is the operating point of the orbit of that peak
    (:func:`operating_point` with ``peak=True``); 1 mrad and 2 mrad read 1.010-1.018 and
    1.045-1.067 of the linear calibration (the carrier-level check is
    ``tests/test_operating_point.py``); force rebalance reads 1 + drive shift (1e-12); the ratio
    rises monotonically, so a_SF1% is where it is 1.01 (1e-10), below a_1% (the scale factor
    is about seven times more sensitive), and the sensitivity at the default amplitude is the
    log-derivative of a SF ratio (1 + ...; measured 1.110)."""
    from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
    from reduced_order.models.operating_point import operating_point

    terms = geometric_nonlinearity(paper_design, result.rod)
    rows = {p.amplitude_rad: p for p in result.backbone}
    assert 1.010 <= rows[0.001].scale_factor_ratio <= 1.018
    assert 1.045 <= rows[DRIVE_AMPLITUDE].scale_factor_ratio <= 1.067
    for p in result.backbone:
        assert p.rebalance_scale_factor_ratio == pytest.approx(1 + p.drive_shift, rel=1e-12)
        if p.tilt_stable:
            q = operating_point(paper_model, terms, p.amplitude_rad, peak=True)
            assert p.scale_factor_ratio == q.scale_factor_ratio
            assert p.scale_factor_rad_per_rad_s == pytest.approx(
                p.scale_factor_ratio * q.linear_scale_factor, rel=1e-14)
    stable = [p.scale_factor_ratio for p in result.backbone if p.tilt_stable]
    assert all(a < b for a, b in zip(stable, stable[1:]))
    assert not rows[0.01].tilt_stable  # the parametric resonance of the tilt
    a_sf = result.a_sf_1pct_rad
    assert operating_point(paper_model, terms, a_sf, peak=True).scale_factor_ratio \
        == pytest.approx(1.01, abs=1e-10)
    assert 0.5 * DRIVE_AMPLITUDE > a_sf > result.a_1pct_rad / 4
    a, e = DRIVE_AMPLITUDE, 1e-3
    sf = [operating_point(paper_model, terms, a * (1 + s), peak=True).scale_factor
          for s in (e, -e)]
    assert result.scale_factor_sensitivity == pytest.approx(
        np.log(sf[0] / sf[1]) / np.log((1 + e) / (1 - e)), rel=1e-6)
    assert 1.05 < result.scale_factor_sensitivity < 1.2


def test_backbone_rejects_bad_amplitudes(paper_design):
    for bad in ((0.5,), (0.0,), (float("nan"),), ("0.01",)):
        with pytest.raises(ValueError, match="amplitudes"):
            bb.backbone(paper_design, bad, fe_elements=None)


# ------------------------------------------------------------------------------ the command
def test_cli_json_shape(capsys):
    assert cli.main(["backbone", "--json", "--fe-elements", "8"]) == 0
    data = strict_json(capsys.readouterr().out)
    assert {"a_1pct_rad", "a_sf_1pct_rad", "scale_factor_sensitivity", "drive_cubic_stiffness",
            "backbone"} <= set(data)
    assert data["preset"] == "paper"
    for point in data["backbone"]:
        assert {"amplitude_rad", "drive_hz", "tilt_hz", "bounce_hz", "scale_factor_rad_per_rad_s",
                "scale_factor_ratio", "rebalance_scale_factor_ratio", "tilt_stable"} <= set(point)
        assert isinstance(point["tilt_stable"], bool)
        for k, v in point.items():
            if point["tilt_stable"] or not k.startswith("scale_factor"):
                assert isinstance(v, (float, bool)), k
            else:  # the tilt in the parametric resonance: no steady scale factor
                assert v is None or k.endswith("_note"), k
    amps = [p["amplitude_rad"] for p in data["backbone"]]
    for a in (0.001, DRIVE_AMPLITUDE, data["a_1pct_rad"], 0.005, 0.01):
        assert a in amps
    assert data["fe_check"]["n_elements"] == 8
    json.dumps(data)


def test_cli_table_and_plot(capsys, tmp_path):
    assert cli.main(["backbone", "--fe-elements", "0", "--plot", str(tmp_path / "p")]) == 0
    out = capsys.readouterr()
    assert "a_1% = 0.0022970" in out.out and "default drive amplitude 0.002 rad" in out.out
    assert "a_SF1% = 0.00086" in out.out and "SF ratio" in out.out
    assert "FE check" not in out.out
    assert (tmp_path / "p" / "backbone.png").stat().st_size > 10_000
    assert "wrote" in out.err


@pytest.mark.parametrize("argv, needle", [
    (["--set", "tether_width=abc"], "not a decimal number"),
    (["--set", "tether_width=-1"], "tether_width must be"),
    (["--fe-elements", "-3"], "at least 0"),
    (["--plot", "/dev/null"], "is not a folder"),
])
def test_cli_bad_input_one_line(capsys, argv, needle):
    assert cli.main(["backbone", *argv]) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gyro-fmu: error: ") and needle in lines[0]


def test_a_1pct_function_and_the_range_expansion(paper_design, result):
    assert bb.a_1pct(paper_design) == result.a_1pct_rad
    wide = bb.backbone(paper_design.replace(tether_width=10e-6), fe_elements=16)
    assert 0.01 < wide.a_1pct_rad < wide.rod.theta_max == bb.MAX_AMPLITUDE
    assert wide.default_drive_amplitude_rad == 0.01
    assert all(abs(d) < 0.05 for d in wide.fe_check.relative_difference)
    with pytest.raises(ValueError, match="stays below 0.01 up to 0.02 rad"):
        bb.a_1pct(paper_design.replace(tether_width=30e-6))
