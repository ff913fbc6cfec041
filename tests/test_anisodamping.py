"""Anisodamping: the tilt pair's damping with its own principal axes, in the
design, the reduced model, MemsGyro.fmu, and its zero-rate bias from python-control and from the
co-simulation."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from fmu_slave import initialized_slave

from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.coupled import sense_metrics
from reduced_order.analysis.loops import design_electronics
from reduced_order.analysis.mode_matching import bias_for_split, tuned_modal_model
from reduced_order.analysis.sense_chain import sense_chain_outputs
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.models.reductors import imperfect_modal_model, tilt_damping
from reduced_order.models.statespace import gyro_lti
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import parse_perturbations
from system_examples.experiment import DEFAULT_PERTURBATIONS
from system_examples.profiles import RateProfile
from system_examples.vibration import _window_means, anisodamping_study, run_loop

DESIGN = preset("paper")
ANISO = {"Q_tilt_2": 2000.0, "Q_tilt_3": 500.0, "damping_axis_angle": math.radians(30.0)}


def test_design_fields_default_to_the_isotropic_damping():
    """Q_tilt_2 = Q_tilt_3 = 0 mean Q_tilt: the default model is bit for bit the diagonal one;
    the fields are FMU parameters (Design.parameters) and a bad value names the field."""
    names = [p.name for p in DESIGN.parameters()]
    assert {"Q_tilt_2", "Q_tilt_3", "damping_axis_angle"} <= set(names)
    assert DESIGN.tilt_quality_factors == (DESIGN.Q_tilt, DESIGN.Q_tilt)
    m = symmetric_modal_model(DESIGN)
    w, M = 2 * np.pi * m.natural_frequencies_hz, m.mass
    Q = np.array([DESIGN.Q_drive, DESIGN.Q_tilt, DESIGN.Q_tilt, DESIGN.Q_bounce])
    np.testing.assert_array_equal(m.damping_matrix, np.diag(w * M / Q))
    for bad in ({"Q_tilt_2": 0.05}, {"Q_tilt_3": -1.0}, {"damping_axis_angle": 2.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            DESIGN.replace(**bad)


def test_tilt_damping_has_its_principal_axes_at_the_angle():
    m = symmetric_modal_model(DESIGN.replace(**ANISO))
    C = m.damping_matrix
    crit = 2 * np.pi * m.natural_frequencies_hz[1] * m.mass[1]
    np.testing.assert_array_equal(C[1:3, 1:3], tilt_damping(crit, (2000.0, 500.0), ANISO[
        "damping_axis_angle"]))
    vals, vecs = np.linalg.eigh(C[1:3, 1:3])
    np.testing.assert_allclose(vals, [crit / 2000.0, crit / 500.0], rtol=1e-12)
    axis = vecs[:, 0] * np.sign(vecs[0, 0])  # the Q_tilt_2 axis: (cos f, sin f)
    np.testing.assert_allclose(axis, [math.cos(math.radians(30)), math.sin(math.radians(30))],
                               rtol=1e-12)
    assert not np.any(C[0, 1:]) and not np.any(C[3, :3])  # the drive and bounce damping apart
    np.testing.assert_allclose(tilt_damping(1.0, (3.0, 3.0), 0.4), np.eye(2) / 3.0, atol=1e-16)


def test_anisodamping_alone_gives_no_bias_on_the_symmetric_device():
    """Without a drive force on the tilt pair (no quadrature: the symmetric device) the tilt
    pair does not move at zero rate, whatever its damping: the zero-rate output stays 0."""
    m = symmetric_modal_model(DESIGN.replace(**ANISO))
    out = sense_chain_outputs(m, DRIVE_AMPLITUDE, 1e-6).outputs
    assert all(v == 0.0 for v in out.values()), out


@pytest.fixture(scope="module")
def study():
    return anisodamping_study()


def test_anisodamping_bias_cosimulation_vs_python_control(study):
    """The acceptance criterion. The device with the demo's tether deviations (quadrature 1.4 and
    2.4 rad/s), Q_tilt_2 = 2000, Q_tilt_3 = 500 at +-45 deg, against the same device with the
    mean damping (Q_tilt = 800): the anisodamping bias of the co-simulation agrees with
    python-control within 5 % (measured 1e-4) on both axes, and changes sign with the angle
    (-8.8e-3 / -5.1e-3 rad/s at +45 deg, +8.8e-3 / +5.1e-3 at -45 deg); the first-order closed
    form agrees within 5 % (measured 2.4 %)."""
    plus, minus = study.bias["+"], study.bias["-"]
    for name in ("rate_2_est", "rate_3_est"):
        for row in (plus, minus):
            assert abs(row["error_relative"][name]) < 0.05, (name, row)
            assert abs(row["error_relative"][name]) < 1e-3, (name, row)  # what it achieves
            assert row["estimate"][name] == pytest.approx(row["predicted"][name], rel=0.05)
        assert abs(plus["measured"][name]) > 4e-3, name  # well above the 1e-5 resolution
        assert plus["measured"][name] * minus["measured"][name] < 0.0, name
        assert plus["predicted"][name] == pytest.approx(-minus["predicted"][name], rel=1e-3)
    # the totals too: each device's zero-rate output (quadrature leakage plus anisodamping)
    for case in (study.isotropic, *study.cases):
        for name, p in case.predicted.items():
            assert case.measured[name] == pytest.approx(p, rel=2e-3, abs=1e-5), (name, case)


def test_fmu_takes_the_anisodamping_parameters(gyro_fmu):
    """MemsGyro.fmu with Q_tilt_2, Q_tilt_3, damping_axis_angle: the free decay of a tilt
    deflection matches python-control's model of the same design to 1e-6, and the off-diagonal
    damping moves the other tilt axis."""
    fmu, vr = initialized_slave(gyro_fmu, "aniso", {**ANISO, "initial_theta_2": 1e-3})
    model = symmetric_modal_model(DESIGN.replace(**ANISO))
    h = 1.0 / (32 * model.natural_frequencies_hz[1])
    n = 2000
    out_vr = [vr[k] for k in ("theta_2", "theta_3", "theta_2_dot", "theta_3_dot")]
    got = [fmu.getReal(out_vr)]
    for k in range(n):
        fmu.doStep(k * h, h)
        got.append(fmu.getReal(out_vr))
    fmu.terminate()
    fmu.freeInstance()
    got = np.array(got)
    x0 = np.zeros(8)
    x0[1] = 1e-3
    ref = control.initial_response(gyro_lti(model), T=h * np.arange(n + 1), X0=x0).states
    ref = ref[[1, 2, 5, 6]].T
    assert np.max(np.abs(got - ref) / np.max(np.abs(ref), axis=0)) < 1e-6
    assert np.max(np.abs(got[:, 1])) > 1e-5 * 1e-3  # theta_3 driven through c_23


def test_no_anisodamping_bias_in_force_rebalance(study):
    """Force rebalance nulls the tilt motion at the carrier, so the tilt damping has no
    velocity to act on: the anisodamping bias is exactly zero. The demo's imperfect device at
    +45 deg against its isotropic twin (the +-8.8e-3 / 5.1e-3 rad/s of open loop): python-control
    gives 6e-18 rad/s (bound 1e-12 of the open-loop bias), the carrier-level loop 2e-7 rad/s
    (2.3e-5 of it, its settling residue at 30 ms; bound 1e-4)."""
    base = preset("paper")
    devs = parse_perturbations(tuple(DEFAULT_PERTURBATIONS), base)
    designs = {"iso": base.replace(Q_tilt=800.0),
               "+": base.replace(Q_tilt_2=2000.0, Q_tilt_3=500.0,
                                 damping_axis_angle=math.pi / 4)}
    models = {k: imperfect_modal_model(ImperfectDevice(d, devs)) for k, d in designs.items()}
    electronics = design_electronics(models["iso"])
    sp = electronics.sense_parameters(True)
    pred, run = {}, {}
    for key, model in models.items():
        pred[key] = sense_chain_outputs(model, electronics.amplitude, sp["scale_factor"],
                                        mode="force_rebalance",
                                        rebalance_scale_factor=sp["rebalance_scale_factor"]
                                        ).outputs
        run[key] = _window_means(run_loop(model, electronics, RateProfile(), 0.030,
                                          force_rebalance=True), 0.025, 0.030)
    for name in ("rate_2_est", "rate_3_est"):
        open_loop = abs(study.bias["+"]["predicted"][name])
        assert abs(pred["+"][name] - pred["iso"][name]) < 1e-12 * open_loop, name
        assert abs(run["+"][name] - run["iso"][name]) < 1e-4 * open_loop, name


def test_at_mode_match_anisodamping_is_a_cross_axis_coupling():
    """At mode match the tilt pair answers a force through its damping alone,
    theta = (j w C_T)^-1 F: the off-diagonal c_23 turns a rate about one axis into the other
    tilt, in the Coriolis phase. The cross-axis of the theta_2 channel is c_23 / c_33, of the
    theta_3 channel c_23 / c_22: (c_2 - c_3) / (c_2 + c_3) sin 2f = -0.6 for Q 2000 / 500 at
    45 deg (the sense metrics of the tuned model, to 1e-9). Untuned (1550 Hz split) it is
    w c_23 / D = 0.37 % in magnitude and in quadrature with the direct response (in phase
    2.3e-5)."""
    design = DESIGN.replace(**{**ANISO, "damping_axis_angle": math.pi / 4})
    for split in (None, 0.0):
        model = tuned_modal_model(design, 0.0 if split is None else
                                  bias_for_split(design, split).bias)
        w = 2 * np.pi * model.natural_frequencies_hz[0]
        Z = model.stiffness_matrix - w * w * model.mass_matrix + 1j * w * model.damping_matrix
        sm = sense_metrics(Z, model.g, np.asarray(w))
        C = model.damping_matrix
        if split is None:
            D = model.stiffness[1] - model.mass[1] * w * w
            np.testing.assert_allclose(sm["cross_axis_abs"], abs(w * C[1, 2] / D), rtol=1e-3)
            assert np.all(np.abs(sm["cross_axis"]) < 1e-2 * sm["cross_axis_abs"])
        else:
            np.testing.assert_allclose(sm["cross_axis"], [C[1, 2] / C[2, 2], C[1, 2] / C[1, 1]],
                                       rtol=1e-9)
            np.testing.assert_allclose(sm["cross_axis"], (1 / 2000 - 1 / 500)
                                       / (1 / 2000 + 1 / 500), rtol=1e-9)
