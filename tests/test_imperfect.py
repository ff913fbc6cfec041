"""Imperfect devices: six-dof rotor on four different tethers, electrostatics,
calibration, Monte Carlo and the ``coupled`` command.

Independent checks:

* the symmetric device against the family solver of :mod:`reduced_order.physics.modes` (1e-9), and
its
  in-plane translations against a separately written one-line rotor equation;
* a whole-device finite-element model written here (fem.py elements for both bending planes,
  with the section's full second-moment tensor from the polygon formula instead of principal
  axes, torsion and extension; tip kinematics restated from the paper's eq. (7));
* first-order perturbation estimates built from the one-tether dynamic stiffnesses of
  :mod:`reduced_order.physics.tether` and the family residuals: the tilt split of a narrowed tether,
  the axis rotation of a displaced tether (degenerate and pre-split pairs), and the sign and size
  of the skew-induced drive-tilt coupling (Euler-Bernoulli/Mohr estimate ``-tan(s) k_tether``).
"""

from __future__ import annotations

import argparse
import io
import json
import math

import numpy as np
import pytest
import scipy.linalg
import strict_json
from scipy.optimize import brentq

from reduced_order import modal_analysis, preset, symmetric_modal_model
from reduced_order.analysis.coupled import analyse
from reduced_order.models.reductors import reduced_matrices
from reduced_order.physics.design import torsional_rigidity
from reduced_order.physics.electrostatics import Electrodes, electrostatic_stiffness, sector_moments
from reduced_order.physics.fem import timoshenko_element, torsion_element
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import (
    TetherDeviation,
    parse_perturbation,
    parse_perturbations,
    skewed_section,
)
from reduced_order.physics.modes import family
from reduced_order.physics.tether import tip_quadratic_scalar
from reduced_order.studies.calibration import calibrate, model_frequencies_hz
from reduced_order.studies.montecarlo import (
    Tolerances,
    _solve_scalar,
    plot_histograms,
    run_monte_carlo,
)
from system_examples.cli.coupled_commands import cmd_coupled, coupled_parser

Z = TetherDeviation()


def _first(design, name):
    return family(design, name).natural_frequencies(1)[0]


# --------------------------------------------------------------------------- symmetric device


@pytest.mark.parametrize("name", ["paper", "solid-annulus"])
def test_symmetric_device_reproduces_the_modal_analysis(name):
    d = preset(name)
    a = modal_analysis(d, n_modes=1)
    modes = ImperfectDevice(d).modes(6)
    w = [m.omega for m in modes]
    ref = [a.first("drive").omega, a.first("tilt").omega, a.first("tilt").omega,
           a.first("bounce").omega]
    assert np.max(np.abs(np.array(w[:4]) / ref - 1.0)) < 1e-9
    assert [m.dominant for m in modes[:4]] == ["theta_1", modes[1].dominant, modes[2].dominant,
                                                "x_1"]
    assert {modes[1].dominant, modes[2].dominant} <= {"theta_2", "theta_3"}
    # modes 5, 6: in-plane translations; x2 is carried by tethers 1, 3 bending in plane (guided
    # tip) and tethers 2, 4 stretching (exact rod EA k cot kL): a one-line rotor equation
    assert all(m.energy_fractions[1] + m.energy_fractions[2] > 1 - 1e-12 for m in modes[4:])
    fam = family(d, "drive")
    EA, L, m = d.youngs_modulus * d.thickness * d.tether_width, d.tether_length, \
        d.rotor_mass_properties.mass
    c = math.sqrt(d.youngs_modulus / d.density)

    def f(w):
        kL = w / c * L
        return 2 * tip_quadratic_scalar(w, fam.beam, (1.0, 0.0)) + 2 * EA / L * kL / math.tan(kL) \
            - m * w * w

    w_inplane = brentq(f, 0.5 * w[4], 0.99 * fam.poles(1)[0], xtol=1e-12, rtol=1e-15)
    assert abs(w[4] / w_inplane - 1) < 1e-9 and abs(w[5] / w_inplane - 1) < 1e-9


def test_reduced_matrices_of_the_symmetric_device_match_the_modal_model(paper_design):
    red = reduced_matrices(ImperfectDevice(paper_design))
    mm = symmetric_modal_model(paper_design)
    assert red.coordinates == ("theta_1", "theta_2", "theta_3", "x_1")
    assert np.max(np.abs(np.diag(red.M) / mm.mass - 1)) < 1e-5  # measured 1.2e-6 (bounce)
    assert np.max(np.abs(np.diag(red.K) / mm.stiffness - 1)) < 1e-5  # 7.8e-7
    off = red.K - np.diag(np.diag(red.K))
    assert np.max(np.abs(off) / np.sqrt(np.outer(mm.stiffness, mm.stiffness))) < 1e-9


# --------------------------------------------------------------------------- whole-device FE


def _polygon_moments(pts):
    """Area and centroidal second moments int x^2, int y^2, int xy of a polygon (Green)."""
    x, y = pts[:, 0], pts[:, 1]
    if (x * np.roll(y, -1) - np.roll(x, -1) * y).sum() < 0:
        x, y = x[::-1], y[::-1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    A = c.sum() / 2
    cx, cy = ((x + xn) * c).sum() / (6 * A), ((y + yn) * c).sum() / (6 * A)
    Ixx = ((x**2 + x * xn + xn**2) * c).sum() / 12 - A * cx**2
    Iyy = ((y**2 + y * yn + yn**2) * c).sum() / 12 - A * cy**2
    Ixy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * c).sum() / 24 - A * cx * cy
    return A, Ixx, Iyy, Ixy


def _device_fe(design, devs, n_el=8, order=3, n_modes=6):
    """Lowest frequencies [rad/s] and rotor vectors of a whole-device FE model.

    Each tether: nodes with (u1, delta13, u2, delta23, u3, psi) in its frame (A1, A2, A3),
    energies of the linearized rod with the full section tensor I_ab:
    E/2 (I11 d13'^2 + 2 I12 d13' d23' + I22 d23'^2) + KGA/2 ((u1' + d13)^2 + (u2' + d23)^2)
    + EA/2 u3'^2 + D/2 psi'^2, and the matching kinetic energy.
    """
    d = design
    E, G, rho, Ks = d.youngs_modulus, d.shear_modulus, d.density, d.shear_factor
    r = d.rotor_mass_properties
    E1 = np.array([1.0, 0.0, 0.0])
    blocks = []
    for j, dv in enumerate(devs):
        L = d.tether_length + dv.length
        w = d.tether_width + dv.width
        h = d.thickness + dv.thickness
        t = math.tan(dv.skew)
        pts = np.array([[-h / 2, -w / 2 - h / 2 * t], [-h / 2, w / 2 - h / 2 * t],
                        [h / 2, w / 2 + h / 2 * t], [h / 2, -w / 2 + h / 2 * t]])
        A, I11, I22, I12 = _polygon_moments(pts)
        D = torsional_rigidity(G, w, h)
        alpha = j * math.pi / 2 + dv.angle
        A3 = np.array([0.0, 0.0, 1.0]) * math.cos(alpha) + np.cross(E1, [0.0, 0.0, 1.0]) \
            * math.sin(alpha)
        A1, A2 = E1, np.cross(A3, E1)
        P = d.attach_radius * A3
        he = L / n_el
        K1, M1 = timoshenko_element(E * I11, Ks * G * A, rho * A, rho * I11, he, order)
        K2, M2 = timoshenko_element(E * I22, Ks * G * A, rho * A, rho * I22, he, order)
        Kc, _ = timoshenko_element(E * I12, 0.0, 0.0, 0.0, he, order)
        _, Mc = timoshenko_element(0.0, 0.0, 0.0, rho * I12, he, order)
        Ka, Ma = torsion_element(E * A, rho * A, he, order)
        Kt, Mt = torsion_element(D, rho * (I11 + I22), he, order)
        nn = order * n_el + 1
        K, M = np.zeros((6 * nn, 6 * nn)), np.zeros((6 * nn, 6 * nn))
        for e in range(n_el):
            nodes = order * e + np.arange(order + 1)
            p1 = np.ravel(np.column_stack([6 * nodes, 6 * nodes + 1]))
            p2 = np.ravel(np.column_stack([6 * nodes + 2, 6 * nodes + 3]))
            for idx, Ke, Me in ((p1, K1, M1), (p2, K2, M2), (6 * nodes + 4, Ka, Ma),
                                (6 * nodes + 5, Kt, Mt)):
                K[np.ix_(idx, idx)] += Ke
                M[np.ix_(idx, idx)] += Me
            for a_, b_ in ((p1, p2), (p2, p1)):
                K[np.ix_(a_, b_)] += Kc
                M[np.ix_(a_, b_)] += Mc
        # paper eq. (7) linearized: u(L) = x + theta x P, delta_a(L) = theta x A_a
        Ttip = np.zeros((6, 6))
        for k in range(6):
            x, th = np.zeros(3), np.zeros(3)
            (x if k < 3 else th)[k % 3] = 1.0
            u = x + np.cross(th, P)
            d1, d2 = np.cross(th, A1), np.cross(th, A2)
            Ttip[:, k] = [u @ A1, d1 @ A3, u @ A2, d2 @ A3, u @ A3, d1 @ A2]
        blocks.append((K, M, Ttip, nn))
    n_int = [6 * (nn - 2) for *_, nn in blocks]
    ndof = sum(n_int) + 6
    KG, MG = np.zeros((ndof, ndof)), np.zeros((ndof, ndof))
    MG[-6:, -6:] = np.diag([r.mass, r.mass, r.mass, r.J1, r.J2, r.J3])
    off = 0
    for (K, M, Ttip, _nn), ni in zip(blocks, n_int):
        T = np.zeros((K.shape[0], ndof))
        T[6:6 + ni, off:off + ni] = np.eye(ni)  # anchor node (first 6 dofs) clamped
        T[-6:, -6:] = Ttip
        KG += T.T @ K @ T
        MG += T.T @ M @ T
        off += ni
    s = 1 / np.sqrt(np.diag(MG))  # flexibility form, as reduced_order.physics.fem
    mu, V = scipy.linalg.eigh(MG * np.outer(s, s), KG * np.outer(s, s), driver="gvd")
    o = np.argsort(mu)[::-1][:n_modes]
    return np.sqrt(1 / mu[o]), (V[:, o] * s[:, None])[-6:]


def test_polygon_section_moments_match_the_skewed_section():
    w, h, s = 2.1e-6, 2.3e-6, math.radians(0.7)
    t = math.tan(s)
    pts = np.array([[-h / 2, -w / 2 - h / 2 * t], [-h / 2, w / 2 - h / 2 * t],
                    [h / 2, w / 2 + h / 2 * t], [h / 2, -w / 2 + h / 2 * t]])
    A, I11, I22, I12 = _polygon_moments(pts)
    sec = skewed_section(w, h, s, 61.5e9)
    assert np.allclose([A, I11, I22, I12], [sec.A, sec.I11, sec.I22, sec.I12], rtol=1e-12)
    # principal moments: invariants of the tensor
    assert math.isclose(sec.I_B1 + sec.I_B2, I11 + I22, rel_tol=1e-13)
    assert math.isclose(sec.I_B1 * sec.I_B2, I11 * I22 - I12**2, rel_tol=1e-12)
    assert math.isclose(math.tan(2 * sec.beta), 2 * I12 / (I11 - I22), rel_tol=1e-12)
    assert 5.5 < sec.beta / s < 6.5  # near-square section: beta ~ 6 x skew


def test_whole_device_finite_elements_confirm_an_imperfect_case(paper_design):
    d = paper_design
    devs = (TetherDeviation(width=-0.01 * d.tether_width, skew=math.radians(0.3), length=1e-6),
            TetherDeviation(angle=math.radians(0.5), thickness=2e-8),
            TetherDeviation(skew=math.radians(-0.2), width=3e-8),
            TetherDeviation(length=-5e-7, angle=-0.004))
    device = ImperfectDevice(d, devs)
    exact = analyse(device, n_modes=16)
    w = np.array([m.omega for m in exact.modes])
    w_fe, V = _device_fe(d, devs, n_modes=16)
    rel = w_fe / w - 1
    assert np.all(rel > -1e-9)  # conforming Rayleigh-Ritz: upper bounds (to round-off)
    assert np.max(np.abs(rel[:4])) < 1e-8  # measured 2e-11
    assert np.max(np.abs(rel[4:6])) < 1e-6  # in-plane translations, 2.4e-7
    # modes 7-16 (tethers' own modes near 1.2-3.4 MHz, coupled to the rotor): every one found
    # once by the Wittrick-Williams count; the 8-element FE is 5e-5 ... 4e-4 above them
    assert np.max(rel[6:]) < 1e-3
    assert all(device.count(0.5 * (a + b)) == k + 1 for k, (a, b) in enumerate(zip(w, w[1:])))
    # the imperfection figures from the FE vectors
    split_fe = (w_fe[2] - w_fe[1]) / (2 * np.pi)
    assert abs(split_fe - exact.tilt_split_hz) < 1e-6 * exact.tilt_split_hz + 1e-4
    v_lo = V[:, 1]
    axis = math.degrees(math.atan2(v_lo[5], v_lo[4]))
    axis = (axis + 90) % 180 - 90
    assert abs(axis - exact.tilt_axis_deg) < 1e-4
    vd = V[:, 0] / V[3, 0]
    assert np.allclose(vd[4:], exact.modes[0].vector[4:], rtol=1e-5, atol=1e-9)


def test_symmetric_device_counts_tether_modes_at_the_poles(paper_design):
    """Four identical tethers share their clamped-clamped frequencies; with the rotor at rest
    4 - 3 = 1 mode sits exactly at the first in-plane pole (three dynamic-stiffness eigenvalues,
    drive and the two in-plane translations, pass through infinity there)."""
    device = ImperfectDevice(paper_design)
    modes = device.modes(16)
    w = np.array([m.omega for m in modes])
    w_fe, _ = _device_fe(paper_design, (Z,) * 4, n_modes=16)
    assert np.all(w_fe / w - 1 > -1e-9) and np.max(w_fe / w - 1) < 1e-3
    at_rest = [m for m in modes if m.dominant == "none"]
    first_pole = device.poles(2 * w[-1])[0]
    assert len(at_rest) >= 1 and at_rest[0].omega == first_pole
    assert sum(1 for m in modes if abs(m.omega / first_pole - 1) < 1e-12) == 1


# --------------------------------------------------------------------------- perturbation tests


def _tilt_derivative(design):
    ft = family(design, "tilt")
    wT = ft.natural_frequencies(1)[0]
    h = 1e-6
    fp = (ft.rotor_residual(wT * (1 + h)) - ft.rotor_residual(wT * (1 - h))) / (2 * h * wT)
    return ft, wT, fp


def _torsion_k(design, width, w):
    D = torsional_rigidity(design.shear_modulus, width, design.thickness)
    rIp = design.density * (design.thickness * width**3 / 12 + width * design.thickness**3 / 12)
    qL = w * math.sqrt(rIp / D) * design.tether_length
    return D / design.tether_length * qL / math.tan(qL)


def test_one_narrowed_tether_splits_the_tilt_modes_as_predicted(paper_design):
    """First order: tether 1 bends in the theta2 tilt, twists in the theta3 tilt.

    Its out-of-plane tip dynamic stiffness is exactly proportional to w (EI2, KGA, lam, rhoI2
    all are), so the theta2 rotor equation changes by -1 % of one bending tether; the theta3 one
    by the change of the torsion stiffness D q cot(qL). ``d omega = -d f / f'``.
    """
    ft, wT, fp = _tilt_derivative(paper_design)
    w0 = paper_design.tether_width
    kb = tip_quadratic_scalar(wT, ft.beam, ft.tip)
    dkt = ((_torsion_k(paper_design, w0 * (1 + 1e-4), wT)
            - _torsion_k(paper_design, w0 * (1 - 1e-4), wT))
           / (2e-4 * w0) * (-0.01 * w0))
    d_theta2, d_theta3 = 0.01 * kb / fp, -dkt / fp
    predicted = (d_theta3 - d_theta2) / (2 * np.pi)
    r = analyse(ImperfectDevice(paper_design, (TetherDeviation(width=-0.01 * w0), Z, Z, Z)))
    # the first-order prediction, 38.155 Hz (-39.74 Hz bending, -1.59 Hz torsion): closed
    # forms and central differences with relative steps 1e-4 / 1e-6, truncation ~1e-8;
    # pinned at 1e-6. The coupled analysis is then checked against it below (2nd order 0.58 %)
    assert predicted == pytest.approx(38.15545, rel=1e-6)
    assert abs(r.tilt_split_hz / predicted - 1) < 0.01  # measured 0.58 % (second order)
    assert abs(r.tilt_low_hz - (wT + d_theta2) / (2 * np.pi)) < 0.5  # lower mode: about E2
    assert abs(r.tilt_axis_deg) < 1e-6


def test_a_displaced_tether_rotates_the_degenerate_tilt_axes_to_45_degrees(paper_design):
    """Tilt stiffness = sum_j [k_t I + (k_b - k_t) a_j a_j^T], a_j = A2_j in the theta2-theta3
    plane. Turning tether 1 by eps adds (k_b - k_t)(a a^T - E2 E2^T), eigenvalues
    +-(k_b - k_t) sin(eps) on the axes 45 deg + eps/2 and -45 deg + eps/2 (the softer one)."""
    ft, wT, fp = _tilt_derivative(paper_design)
    eps = math.radians(0.5)
    kb = tip_quadratic_scalar(wT, ft.beam, ft.tip)
    kt = _torsion_k(paper_design, paper_design.tether_width, wT)
    split = 2 * (kb - kt) * math.sin(eps) / abs(fp) / (2 * np.pi)
    r = analyse(ImperfectDevice(paper_design, (TetherDeviation(angle=eps), Z, Z, Z)))
    assert abs(r.tilt_split_hz / split - 1) < 1e-4  # measured 1.8e-6
    assert abs(r.tilt_axis_deg - (-45 + math.degrees(eps) / 2)) < 0.1  # measured 0.05 deg


def test_a_displaced_tether_rotates_pre_split_tilt_axes_as_predicted(paper_design):
    """Tether 1 narrowed 1 % (split along E2/E3), tether 2 turned by 0.5 deg: the 2 x 2 first-order
    matrix diag(df2, df3) + (k_b - k_t)[[s^2, -sc], [-sc, -s^2]] gives split and axis."""
    ft, wT, fp = _tilt_derivative(paper_design)
    w0, eps = paper_design.tether_width, math.radians(0.5)
    kb = tip_quadratic_scalar(wT, ft.beam, ft.tip)
    kt = _torsion_k(paper_design, w0, wT)
    dkt = ((_torsion_k(paper_design, w0 * (1 + 1e-4), wT)
            - _torsion_k(paper_design, w0 * (1 - 1e-4), wT))
           / (2e-4 * w0) * (-0.01 * w0))
    s, c = math.sin(eps), math.cos(eps)
    F = np.diag([-0.01 * kb, dkt]) + (kb - kt) * np.array([[s * s, -s * c], [-s * c, -s * s]])
    lam, V = np.linalg.eigh(F)
    axis = (math.degrees(math.atan2(V[1, 0], V[0, 0])) + 90) % 180 - 90
    split = (lam[1] - lam[0]) / abs(fp) / (2 * np.pi)
    r = analyse(ImperfectDevice(paper_design, (TetherDeviation(width=-0.01 * w0),
                                         TetherDeviation(angle=eps), Z, Z)))
    assert abs(r.tilt_split_hz / split - 1) < 0.01  # measured 0.5 %
    assert abs(r.tilt_axis_deg - axis) < 0.3  # 30.55 predicted, 30.36 exact
    # cross-axis of the reduced model vs the two-mode estimate sin(2 phi) w_T dw / (w_T^2 - w_D^2)
    wD, wlo, whi = (2 * np.pi * f for f in (r.drive_hz, r.tilt_low_hz, r.tilt_high_hz))
    wt = 0.5 * (wlo + whi)
    est = abs(math.sin(2 * math.radians(r.tilt_axis_deg))) * wt * (whi - wlo) / (wt**2 - wD**2)
    assert np.allclose(np.abs(r.cross_axis), est, rtol=0.05)


@pytest.mark.parametrize("skew_deg", [0.5, -0.2])
def test_sidewall_skew_couples_drive_and_tilt_with_the_predicted_sign_and_size(paper_design,
                                                                                 skew_deg):
    """A skewed tether 1 couples in-plane and out-of-plane bending through I_12 = tan(s) I_11:
    in Euler-Bernoulli statics exactly K_12 = -(I_12 / I_11) k_out = -tan(s) k_out (Mohr), with
    k_out the out-of-plane stiffness of one tether on the tilt rotation."""
    s = math.radians(skew_deg)
    ft = family(paper_design, "tilt")
    wD = _first(paper_design, "drive")
    k_out = tip_quadratic_scalar(wD, ft.beam, ft.tip)
    predicted = -math.tan(s) * k_out
    r = analyse(ImperfectDevice(paper_design, (TetherDeviation(skew=s), Z, Z, Z)))
    k12, k13 = r.drive_tilt_coupling
    assert np.sign(k12) == -np.sign(skew_deg)
    assert abs(k12 / predicted - 1) < 0.005  # measured 0.18 % (shear, dynamic corrections)
    assert abs(k13) < 1e-12 * abs(k12)
    # the drive mode carries the tilt theta2 = -K12 / f_T(w_D) per unit drive rotation
    ratio = r.modes[0].vector[4] / r.modes[0].vector[3]
    assert abs(ratio / (-k12 / ft.rotor_residual(2 * np.pi * r.drive_hz)) - 1) < 1e-4
    # quadrature: equivalent rate K12 / (g w_D) on the theta_2 channel
    q = k12 / (r.g * 2 * np.pi * r.drive_hz)
    assert abs(r.quadrature_rate[0] / q - 1) < 1e-3
    # skew on tether 3 (A2 = -E2) with the same local sign flips the coupling
    r3 = analyse(ImperfectDevice(paper_design, (Z, Z, TetherDeviation(skew=s), Z)))
    assert abs(r3.drive_tilt_coupling[0] / -k12 - 1) < 1e-9


def test_reduced_model_reproduces_the_coupled_frequencies(paper_design):
    devs = (TetherDeviation(width=-2e-8, skew=0.004), TetherDeviation(angle=0.006),
            TetherDeviation(skew=-0.003), Z)
    device = ImperfectDevice(paper_design, devs)
    r = analyse(device)
    red = reduced_matrices(device)
    f = np.sqrt(scipy.linalg.eigh(red.K, red.M, eigvals_only=True)) / (2 * np.pi)
    exact = np.array([r.drive_hz, r.tilt_low_hz, r.tilt_high_hz, r.bounce_hz])
    assert abs(f[0] / exact[0] - 1) < 1e-10  # at the reference frequency
    assert np.max(np.abs(f / exact - 1)) < 1e-6  # bounce, furthest from it: 2e-7
    assert np.allclose(red.K, red.K.T) and np.allclose(red.M, red.M.T)
    assert abs(red.K[0, 1] - red.D_ref[0, 1] - red.omega_ref ** 2 * red.M[0, 1]) \
        < 1e-12 * abs(red.K[0, 1])


def test_sense_metrics_agree_with_the_rom_gyroscopic_equations(paper_design):
    """Cross-axis and quadrature from :func:`sense_metrics` equal a direct solve of the ROM
    equations of reduced_order.models.modal_model (gyroscopic matrix of ModalModel) with the drive
    held at
    theta1 = exp(i w t) and small rates, for a device with skew on tether 2 (theta3 coupling)."""
    devs = (TetherDeviation(width=-3e-8), TetherDeviation(skew=0.004, angle=0.003), Z, Z)
    device = ImperfectDevice(paper_design, devs)
    r = analyse(device)
    red = reduced_matrices(device)
    wD = red.omega_ref
    mm = symmetric_modal_model(paper_design)

    def theta_s(rates):
        Zf = red.K - wD**2 * red.M + 1j * wD * (red.C + mm.gyroscopic(rates))
        return np.linalg.solve(Zf[1:, 1:], -Zf[1:, 0])

    eps = 1e-3
    q0 = theta_s((0, 0, 0))
    d3 = (theta_s((0, 0, eps)) - q0) / eps  # per rad/s about E3
    d2 = (theta_s((0, eps, 0)) - q0) / eps
    assert r.cross_axis[0] == pytest.approx(np.real(d2[0] / d3[0]), rel=1e-6)
    assert r.cross_axis[1] == pytest.approx(np.real(d3[1] / d2[1]), rel=1e-6)
    assert r.quadrature_rate[0] == pytest.approx(np.real(1j * q0[0] / d3[0]), rel=1e-6)
    assert r.quadrature_rate[1] == pytest.approx(np.real(1j * q0[1] / d2[1]), rel=1e-6)
    # theta_3 channel: the skewed tether 2 bends out of plane in the theta3 tilt
    k13 = r.drive_tilt_coupling[1]
    # (same local skew sign as on tether 1: K13 = -tan(s) k_out < 0, as K12 there)
    assert k13 < 0 and r.quadrature_rate[1] == pytest.approx(-k13 / (r.g * wD), rel=0.02)


# --------------------------------------------------------------------------- electrostatics


def test_electrostatic_stiffness_closed_forms_and_frequency_shift(paper_design):
    el = Electrodes(bias=3.0, gap=2.0e-6)
    es = electrostatic_stiffness(el, paper_design)
    R, Ro, phi = (paper_design.attach_radius, paper_design.rotor_outer_radius,
                  paper_design.rotor_fill_factor)
    eps = el.permittivity * el.voltages[0] ** 2 * phi / el.gap**3
    area = 4 * el.span * (Ro**2 - R**2) / 2
    assert math.isclose(es["k_bounce"], -eps * area, rel_tol=1e-12)
    # four symmetric pads: sum of int X3^2 over them = span (r2^4 - r1^4) / 4 * 2 (sin^2 + cos^2)
    assert math.isclose(es["k_tilt"][0], -eps * el.span * (Ro**4 - R**4) / 4 * 2, rel_tol=1e-12)
    assert es["k_tilt"][0] == pytest.approx(es["k_tilt"][1], rel=1e-12)
    assert np.all(np.linalg.eigvalsh(es["K6"]) <= 1e-18)
    assert np.all(es["K6"][3] == 0) and np.all(es["K6"][1:3] == 0)  # drive, in-plane untouched
    m = sector_moments(R, Ro, 0.0, 2 * math.pi)
    assert abs(m["X2"]) < 1e-20 and abs(m["X2X3"]) < 1e-25
    # exact bounce frequency with the extra stiffness: the bounce family residual + k_e = 0
    fb = family(paper_design, "bounce")
    wb = brentq(lambda w: fb.rotor_residual(w) + es["k_bounce"],
                0.5 * _first(paper_design, "bounce"), _first(paper_design, "bounce"),
                xtol=1e-10, rtol=1e-15)
    ft = family(paper_design, "tilt")
    wt = brentq(lambda w: ft.rotor_residual(w) + es["k_tilt"][0],
                0.3 * _first(paper_design, "tilt"), _first(paper_design, "tilt"),
                xtol=1e-10, rtol=1e-15)
    r = analyse(ImperfectDevice(paper_design, extra_stiffness=es["K6"]))
    assert abs(2 * np.pi * r.bounce_hz / wb - 1) < 1e-9
    assert abs(2 * np.pi * r.tilt_low_hz / wt - 1) < 1e-9
    assert abs(2 * np.pi * r.drive_hz / _first(paper_design, "drive") - 1) < 1e-9
    assert es["static_sag"] > 0 and es["pull_in_voltage"] > el.voltages[0]
    with pytest.raises(ValueError, match="unstable"):
        ImperfectDevice(paper_design, extra_stiffness=electrostatic_stiffness(
            el.replace(bias=20.0), paper_design)["K6"]).modes(6)


# --------------------------------------------------------------------------- calibration


def test_calibration_reports_its_fit_and_residuals(paper_design):
    fit = calibrate(paper_design)  # width + bias, three frequencies
    assert fit.success and set(fit.values) == {"width", "bias"}
    again = model_frequencies_hz(paper_design, fit.values)
    for k in ("drive", "tilt", "bounce"):
        assert fit.model_hz[k] == pytest.approx(again[k], rel=1e-12)
        assert fit.residual_hz[k] == pytest.approx(fit.model_hz[k] - fit.measured_hz[k])
    # the honest finding: the parallel-plate softening cannot reproduce tilt and bounce together
    assert fit.rms_relative > 0.05
    assert fit.residual_relative["bounce"] > 0.1
    # drive and tilt alone are fitted exactly; the bounce is then a (poor) prediction
    dt = calibrate(paper_design, weights={"bounce": 0.0})
    assert abs(dt.residual_relative["drive"]) < 1e-6 and abs(dt.residual_relative["tilt"]) < 1e-6
    # two parameters, two frequencies fitted to < 1e-6 (1e-12 measured): the solution is
    # determined to ~1e-6 relative. The drive (in-plane) does not see the out-of-plane
    # electrostatic spring, so the width (-96.49 nm) is fixed by the drive alone and the bias
    # (2.386 V) by the tilt.
    assert dt.values["width"] == pytest.approx(-96.494e-9, rel=1e-5)
    assert dt.values["bias"] == pytest.approx(2.38569, rel=1e-5)
    assert dt.model_hz["bounce"] > 20e3
    with pytest.raises(ValueError, match="V\\^2"):
        calibrate(paper_design, parameters=("bias", "gap"))


# --------------------------------------------------------------------------- Monte Carlo


def test_monte_carlo_is_vectorised_exact_and_reproducible(paper_design, tmp_path):
    tol = Tolerances(width=0.1e-6, skew=math.radians(0.5), angle=math.radians(0.2))
    stream = io.StringIO()
    res = run_monte_carlo(paper_design, 24, tol, seed=3, batch_size=10, progress=stream)
    assert "24/24" in stream.getvalue()
    assert res.n_samples == 24 and res.n_fallback == 0
    for i in (0, 13):
        s = _solve_scalar(paper_design, res.deviations, i)
        f = np.array([res.drive_hz[i], res.tilt_low_hz[i], res.tilt_high_hz[i], res.bounce_hz[i]])
        assert np.max(np.abs(s["f"] / f - 1)) < 1e-10
        assert abs(s["split"] - res.tilt_split_hz[i]) < 1e-6
        assert abs(s["axis"] - res.tilt_axis_deg[i]) < 1e-5
        assert np.allclose(s["quad"], res.quadrature_rate[i], rtol=1e-8)
        assert np.allclose(s["cross"], res.cross_axis[i], rtol=1e-5, atol=1e-12)
    again = run_monte_carlo(paper_design, 24, tol, seed=3, batch_size=7, progress=False)
    assert np.allclose(again.tilt_split_hz, res.tilt_split_hz, rtol=1e-9, atol=1e-7)
    summary = res.summary()
    assert summary["tilt_split_hz"]["n"] == 24 and summary["tilt_split_hz"]["min"] >= 0
    assert summary["abs_quadrature_rad_s_max"]["median"] > np.radians(100.0)  # skew: large
    json.dumps(res.to_dict(samples=True))
    paths = plot_histograms(res, tmp_path)
    assert paths[0].exists() and paths[0].stat().st_size > 10_000


# --------------------------------------------------------------------------- CLI


def test_perturbation_specs(paper_design):
    design = paper_design
    assert parse_perturbation("tether1.width=-1%", design) == (1, "width",
                                                                pytest.approx(-0.021e-6))
    assert parse_perturbation("tether2.angle=0.5deg", design)[2] == pytest.approx(
        math.radians(0.5))
    assert parse_perturbation("tether3.skew=0.2deg", design)[:2] == (3, "skew")
    assert parse_perturbation("tether4.length=+0.3um", design)[2] == pytest.approx(0.3e-6)
    assert parse_perturbation(" tether4.thickness = -20nm ", design)[2] == pytest.approx(-2e-8)
    assert parse_perturbation("tether1.skew=1e-3rad", design)[2] == pytest.approx(1e-3)
    devs = parse_perturbations(["tether1.width=-1%", "tether1.skew=0.1deg"], design)
    assert devs[0].width == pytest.approx(-0.021e-6) and devs[1].is_zero()
    for bad in ("tether5.width=1%", "tether0.width=1%", "tether1.wdth=1%", "tether1.width=1deg",
                "tether1.angle=2%", "tether1.width=1", "tether1.width=x%", "width=1%",
                "tether1.width=-100%", "tether1.length=200um"):
        with pytest.raises(ValueError) as exc:
            parse_perturbations([bad], design)
        assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="twice"):
        parse_perturbations(["tether1.width=1%", "tether1.width=2nm"], design)


def test_cmd_coupled_table_and_json(capsys):
    p = coupled_parser()
    args = p.parse_args(["--perturb", "tether1.width=-1%", "tether2.angle=0.5deg",
                         "--perturb", "tether3.skew=0.2deg"])
    assert args.perturb == ["tether1.width=-1%", "tether2.angle=0.5deg", "tether3.skew=0.2deg"]
    assert cmd_coupled(args) == 0
    out = capsys.readouterr().out
    assert "tilt split" in out and "drive (rotation about E1)" in out and "quadrature" in out
    assert cmd_coupled(p.parse_args(["--perturb", "tether1.width=-1%", "--json"])) == 0
    data = strict_json.loads(capsys.readouterr().out)
    assert len(data["modes"]) == 6 and data["modes"][0]["dominant"] == "theta_1"
    assert data["tilt_split_hz"] == pytest.approx(38.377, abs=0.01)
    assert abs(data["tilt_axis_deg"]) < 1e-6
    assert np.array(data["reduced_matrices"]["K"]).shape == (4, 4)
    assert cmd_coupled(p.parse_args(["--json"])) == 0
    assert strict_json.loads(capsys.readouterr().out)["tilt_axis_deg"] is None  # degenerate: null
    with pytest.raises(ValueError):
        cmd_coupled(argparse.Namespace(**{**vars(p.parse_args([])), "preset": "nope"}))


def test_cli_montecarlo_json_and_histograms(tmp_path, capsys):
    from system_examples.cli import main

    assert main(["montecarlo", "--samples", "60", "--seed", "3", "--json", "--out",
                 str(tmp_path)]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    assert out["n_samples"] == 60
    assert list(tmp_path.glob("*.png"))
    assert main(["montecarlo", "--samples", "0"]) == 2
