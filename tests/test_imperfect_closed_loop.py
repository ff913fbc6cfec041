"""Imperfect device in the closed loop: quadrature and cross-axis output of the
co-simulation vs the python-control prediction
(reduced_order.analysis.sense_chain.imperfect_sense_prediction)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from reduced_order.analysis.sense_chain import (
    drive_lock_frequency,
    imperfect_sense_prediction,
    sense_chain_outputs,
)
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.models.electronics import SenseElectronics
from reduced_order.models.statespace import gyro_lti
from reduced_order.signals import SENSE_ESTIMATES, names
from system_examples.cli import main as cli_main
from system_examples.demo import CRITERIA, run_demo
from system_examples.experiment import (
    DEFAULT_PERTURBATIONS,
    IMPERFECT_EXPERIMENT,
    Experiment,
    imperfect_setup,
    run_experiment,
)
from system_examples.loop_analysis import sine_response
from system_examples.report import results_table

SENSE_ESTIMATE_NAMES = names(SENSE_ESTIMATES)
#: the rate steps' inertial kick against the Coriolis signal, relative to a drive
#: amplitude of 10 mrad (the kick does not depend on the amplitude, the Coriolis signal is linear
#: in it): the residue of the kick in the analysis windows scales so
KICK_SCALE = 0.01 / DRIVE_AMPLITUDE
SHORT = Experiment().shortened(0.5)  # the symmetric runs of run_demo, shortened


@pytest.fixture(scope="module")
def setup():
    return imperfect_setup(DEFAULT_PERTURBATIONS)


@pytest.fixture(scope="module")
def python_open_loop(setup):
    return run_experiment("open_loop", "python", IMPERFECT_EXPERIMENT, imperfect=setup)


# ----------------------------------------------------------------------------- the prediction
def test_prediction_matches_a_python_control_time_simulation(setup):
    """Drive the LTI (control.forced_response) with the predicted torque at the predicted lock
    frequency from rest, demodulate with the sense electronics themselves: the steady outputs are
    the predicted ones, and theta_1 is a sin(phi) (the PLL's lock condition)."""
    model, a = setup.model, setup.design.amplitude
    sf = setup.design.sense_parameters()["scale_factor"]
    rates = (0.0, 0.5, -0.3)
    pred = sense_chain_outputs(model, a, sf, rates)
    f = pred.frequency_hz
    w = 2 * math.pi * f
    h = 1.0 / (16 * f)
    t = np.arange(int(round(0.25 / h))) * h  # 12 tilt time constants: transients < 1e-5
    u = np.zeros((5, t.size))
    # forced_response interpolates the input linearly between samples: a sinusoid's fundamental
    # comes out scaled by sinc^2(w h / 2) (0.987 at 16 samples per period), with no phase shift
    foh = (math.sin(w * h / 2) / (w * h / 2)) ** 2
    u[0] = np.real(pred.torque_1 * np.exp(1j * w * t)) / foh
    x0 = np.zeros(8)
    x0[4] = a * w  # the drive on its orbit, the sense modes at rest
    y = control.forced_response(gyro_lti(model, rates), t, u, X0=x0).outputs
    last = t > t[-1] - 2e-3
    g1 = sine_response(t[last], y[0][last], f)
    assert g1 / (-1j * a) == pytest.approx(1.0, abs=1e-5)  # theta_1 = a sin(w t)
    sense = SenseElectronics.from_parameters(setup.design.sense_parameters(False))
    for k in range(t.size):
        out = sense.step(h, y[1][k], y[2][k], math.cos(w * t[k]), math.sin(w * t[k]), f)
    got = dict(zip(("rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est"), out[:4]))
    for name in SENSE_ESTIMATE_NAMES:
        assert got[name] == pytest.approx(pred.outputs[name], abs=1e-6), name
    # the Coriolis part dominates the in-phase outputs, the quadrature the Q outputs
    assert got["rate_2_est"] == pytest.approx(0.5, rel=0.03)
    assert got["rate_3_est"] == pytest.approx(-0.3, rel=0.1)


def test_prediction_agrees_with_imperfect_analyse(setup):
    """imperfect.analyse normalises each channel by its complex direct response S_k, the
    electronics by one real calibration SF: with s_k = SF (scale factor + j quadrature change)
    the prediction must be analyse's figures rotated and scaled by s_k (module docstring)."""
    p = setup.prediction()
    ia = p.imperfect_analyse
    assert p.lock_frequency_hz == pytest.approx(ia.drive_hz, rel=1e-9)
    assert drive_lock_frequency(setup.model) == pytest.approx(
        setup.model.coupled_frequencies_hz()[0], rel=1e-8)
    for ax in ("rate_2", "rate_3"):
        k = ax[-1]
        ss = p.small_signal[ax]
        sfk, qck = ss.scale_factor, ss.quadrature_change
        qa = ia.quadrature_rad_s[f"quadrature_{k}_est"]
        za = ia.zero_rate_output_rad_s[f"rate_{k}_est"]
        assert p.zero_rate[f"quadrature_{k}_est"] == pytest.approx(sfk * qa + qck * za, rel=1e-5)
        assert p.zero_rate[f"rate_{k}_est"] == pytest.approx(sfk * za - qck * qa, rel=1e-4)
        # cross-axis: analyse's ratio (in the reading channel) times that channel's scale factor
        other = "rate_3" if ax == "rate_2" else "rate_2"
        sf_other = p.small_signal[other].scale_factor
        assert p.axes[ax].cross_axis_ratio == pytest.approx(
            ia.cross_axis[ax] * sf_other, rel=1e-2)
        # the steps of the experiment are the small-signal figures (second order in the rate)
        for key in ("scale_factor", "cross_axis_ratio"):
            assert getattr(p.axes[ax], key) == pytest.approx(getattr(ss, key), rel=1e-4)
    # clearly measurable, far from saturating the sense path: 1.42 and 2.42 rad/s quadrature,
    # 1.38 % cross-axis. The prediction is a linear-algebra evaluation (checked against
    # analyse above to 1e-5): pinned at 1e-5
    q = p.zero_rate
    assert q["quadrature_2_est"] == pytest.approx(1.41864, rel=1e-5)
    assert q["quadrature_3_est"] == pytest.approx(2.42394, rel=1e-5)
    assert all(0.005 < abs(p.axes[ax].cross_axis_ratio) < 0.05 for ax in ("rate_2", "rate_3"))


def test_symmetric_device_predicts_no_quadrature_and_no_cross_axis():
    from system_examples.experiment import paper_design

    model, design = paper_design()
    sf = design.sense_parameters()["scale_factor"]
    p = imperfect_sense_prediction(model, design.amplitude, sf)
    assert p.lock_frequency_hz == pytest.approx(model.natural_frequencies_hz[0], rel=1e-12)
    for name in SENSE_ESTIMATE_NAMES:
        assert abs(p.zero_rate[name]) < 1e-9, name
    for ax in ("rate_2", "rate_3"):
        assert abs(p.axes[ax].cross_axis_ratio) < 1e-6
        assert p.axes[ax].scale_factor == pytest.approx(1.0, abs=1e-5)


# ----------------------------------------------------------------------------- closed loop
def _assert_within(cmp_: dict, tol: float) -> None:
    for ax, v in cmp_["axes"].items():
        assert abs(v["quadrature_rad_s_error_relative"]) < tol, (ax, v)
        assert abs(v["cross_axis_ratio_error_relative"]) < tol, (ax, v)


def test_python_closed_loop_matches_the_prediction(python_open_loop):
    _, an = python_open_loop
    cmp_ = an["imperfect"]
    _assert_within(cmp_, 0.10)  # the required criterion ...
    # ... and what the co-simulation actually achieves: the rate steps' inertial kick
    # rings the tilt at the beat of tilt and drive, and its filtered residue in the windows is
    # 1.6e-2 of the 1.4 % cross-axis at the default 2 mrad (3e-3 at 10 mrad; without the kick
    # 5e-4): the kick against the Coriolis signal grows as 1 / a
    _assert_within(cmp_, 5e-3 * KICK_SCALE)
    for ax, v in cmp_["axes"].items():
        assert v["bias_rad_s_error_relative"] == pytest.approx(0.0, abs=0.01), ax
        # the kick's residue in the windows again: 1.0e-4 / 1.6e-4 at 2 mrad (9e-6 / 7e-6 with
        # the plant's velocity jump taken out)
        assert v["scale_factor_error_relative"] == pytest.approx(0.0, abs=3e-4), ax
    assert cmp_["lock_frequency_hz_measured"] == pytest.approx(
        cmp_["lock_frequency_hz_predicted"], rel=1e-6)


def test_force_rebalance_nulls_the_cross_axis_and_keeps_the_quadrature(setup):
    """Force rebalance (python backend): the quadrature estimate is the rebalanced quadrature
    torque (predicted within 0.1 %); nulling the tilt motion removes the elastic cross-axis path,
    so the cross-axis ratio is predicted 0 and measured < 2e-4 KICK_SCALE (vs 1.4 % open loop;
    2.9e-4 at 2 mrad, 1.0e-4 at 10 mrad, is the residue of the rate steps' inertial kick in the
    windows)."""
    _, an = run_experiment("force_rebalance", "python", IMPERFECT_EXPERIMENT, imperfect=setup)
    for ax, v in an["imperfect"]["axes"].items():
        assert abs(v["quadrature_rad_s_error_relative"]) < 1e-3, ax
        assert abs(v["cross_axis_ratio_predicted"]) < 1e-9, ax
        assert abs(v["cross_axis_ratio_measured"]) < 2e-4 * KICK_SCALE, ax
        assert v["scale_factor_measured"] == pytest.approx(1.0, abs=1e-3), ax


def test_fmu_closed_loop_matches_the_prediction_and_the_python_loop(fmu_dir, setup,
                                                                    python_open_loop):
    r, an = run_experiment("open_loop", "fmu", IMPERFECT_EXPERIMENT, fmu_dir=fmu_dir,
                           imperfect=setup)
    assert an["parameters"]["sense"]["scale_factor"] == pytest.approx(
        setup.design.sense_parameters()["scale_factor"], rel=1e-15)
    _assert_within(an["imperfect"], 0.10)
    _, py = python_open_loop
    for ax in ("rate_2", "rate_3"):
        for key in ("quadrature_rad_s_measured", "cross_axis_ratio_measured"):
            assert an["imperfect"]["axes"][ax][key] == pytest.approx(
                py["imperfect"]["axes"][ax][key], rel=1e-7), (ax, key)


def test_demo_reports_the_imperfect_run(tmp_path):
    result = run_demo(tmp_path, backend="python", experiment=SHORT, modes=("open_loop",),
                      progress=False, plots=True)
    res = result.to_dict()  # the JSON of results.json
    imp = res["imperfect"]
    assert imp["perturbations"] == list(DEFAULT_PERTURBATIONS)
    for key in ("quadrature_rad_s_measured", "quadrature_rad_s_predicted",
                "cross_axis_ratio_measured", "cross_axis_ratio_predicted",
                "bias_rad_s_measured", "bias_rad_s_predicted"):
        assert set(imp[key]) == {"rate_2", "rate_3"}, key
    for ax in ("rate_2", "rate_3"):
        for name in ("imperfect_quadrature", "imperfect_cross_axis"):
            assert res["checks"][f"{name}.{ax}"]["passed"], (name, ax)
    # the python backend has no GyroSensor.fmu to run beside the loop
    in_process = {k for k in CRITERIA if not k.startswith("sensor_")}
    assert {k.split(".")[0] for k in res["checks"]} == in_process and res["passed"]
    assert "sensor" not in res
    assert "quadrature_2_est (zero rate)" in results_table(result) and result.passed
    assert (tmp_path / "imperfect.png").stat().st_size > 1000
    assert (tmp_path / "closed_loop_imperfect.csv").stat().st_size > 1000
    off = run_demo(tmp_path / "off", backend="python", experiment=SHORT, modes=("open_loop",),
                   progress=False, plots=False, perturbations=()).to_dict()
    assert "imperfect" not in off and not any(k.startswith("imperfect") for k in off["checks"])


def test_demo_cli_rejects_bad_perturbations_before_running(tmp_path, capsys):
    assert cli_main(["demo", "--out", str(tmp_path), "--perturb", "tether1.width=-0.5"]) == 2
    assert "unit is required" in capsys.readouterr().err
    assert cli_main(["demo", "--out", str(tmp_path), "--perturb", "tether1.width=0%"]) == 2
    assert not any(tmp_path.iterdir())
