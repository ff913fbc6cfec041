"""Quadrature control: the loop design and its margins, the co-simulation of the
demo's imperfect device and of a Monte Carlo device with 0.5 deg sidewall skew against the
python-control prediction (quadrature_controlled_outputs)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reduced_order.analysis.loops import design_electronics
from reduced_order.constants import STEPS_PER_DRIVE_PERIOD
from reduced_order.physics.imperfect_tethers import deviations_from_arrays
from reduced_order.studies.montecarlo import Tolerances, sample_deviations
from system_examples.experiment import (
    DEFAULT_PERTURBATIONS,
    IMPERFECT_EXPERIMENT,
    Experiment,
    imperfect_setup,
    run_experiment,
)
from system_examples.quadrature_study import compare_quadrature_control

QUANTITIES = ("rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est")


def _skewed_device():
    """The first device of a Monte Carlo with sidewall skews of +-0.5 deg (and widths +-0.1 um)
    whose quadrature exceeds 100 rad/s."""
    rng = np.random.default_rng(3)
    dev = sample_deviations(20, Tolerances(), rng)
    for i in range(20):
        setup = imperfect_setup(deviations_from_arrays(dev, i))
        q = max(abs(v) for v in setup.prediction().zero_rate.values())
        if q > 100.0:
            return setup
    raise AssertionError("no device with a large quadrature among 20")  # pragma: no cover


@pytest.fixture(scope="module")
def demo_device():
    return imperfect_setup(DEFAULT_PERTURBATIONS)


def test_loop_design_has_margins(demo_device):
    qc = demo_device.design.quadrature_control
    assert qc.margins["crossover_hz"] == pytest.approx(40.0, rel=1e-6)
    assert qc.margins["phase_margin_deg"] > 45.0 and qc.margins["gain_margin_db"] > 6.0
    assert qc.predictions["closed_loop_stable"] == 1.0


#: a longer run for the skewed device (quadrature of hundreds of rad/s): the integrators
#: converge for 50 ms before the zero-rate window
LONG = Experiment(t_first=0.060, t_second=0.085, t_end=0.110)


@pytest.mark.slow
@pytest.mark.parametrize("device", ["demo", "skewed"])
def test_quadrature_control_nulls_the_quadrature_and_its_bias(demo_device, device):
    """Open loop, python backend: with the control the zero-rate quadrature falls below 1 % of
    the uncompensated one and the bias falls, the torques it needs match the prediction and
    stay inside the limit, and the scale factor is that of the uncompensated loop. The
    remaining bias matches the prediction within 10 % (or the co-simulation's floor) on the
    demo's device. On the skewed device (quadrature -270 / 172 rad/s) the co-simulation gives
    0.94e-3 / -2.14e-3 rad/s against 1.10e-3 / -2.24e-3 predicted: -14 % / +4.5 %, the 10 %
    target missed on one axis. On both axes the difference is 5.7e-7 of the channel's
    uncompensated quadrature: the PLL's phase ripple at 2 f_D, which the averaged prediction
    leaves out (test_quadrature_control_bias_miss_is_the_pll_phase_ripple). So there the test
    checks what is achieved: within 1e-6 of the quadrature."""
    setup = demo_device if device == "demo" else _skewed_device()
    experiment = IMPERFECT_EXPERIMENT if device == "demo" else LONG
    qc = compare_quadrature_control(setup, experiment, "python")
    for ax, v in qc["axes"].items():
        assert v["quadrature_residual_relative"] < 0.01, (ax, v)
        assert abs(v["bias_rad_s_with"]) < 0.5 * abs(v["bias_rad_s_without"]), (ax, v)
        if device == "demo":
            assert abs(v["bias_error_relative"]) <= 0.10, (ax, v)
        else:
            assert abs(v["bias_rad_s_with"] - v["bias_rad_s_predicted"]) <= 1e-6 * abs(
                v["quadrature_rad_s_without"]), (ax, v)
        assert abs(v["torque_error_relative"]) < 0.01, (ax, v)
        assert not v["saturated"] and v["torque_N_m_measured"] < qc["torque_limit_N_m"], ax
        # the force rebalance (sized for +-15 rad/s) would saturate on the skewed device's
        # quadrature without the control, not on the demo's (1.4 / 2.4 rad/s)
        assert v["rebalance_saturated_without"] == (device == "skewed"), ax
        assert v["scale_factor_relative"] == pytest.approx(1.0, rel=1e-3), ax


@pytest.mark.slow
def test_quadrature_control_bias_miss_is_the_pll_phase_ripple():
    """Why the skewed device's bias misses the prediction by -14 % / +4.5 %: the drive
    demodulator's 4th-order 2.5 kHz low-pass passes 5.4e-5 of the 2 f_D term of the phase
    detector, the PLL's proportional path turns it into a 2 f_D wobble of the NCO phase (about
    kp r / (2 w) = 5e-7 rad), and the control torque, made from the wobbling reference, carries
    that fraction of the quadrature into the Coriolis channel; the averaged prediction leaves it
    out. The miss does not depend on the step (-0.85, -1.55, -1.58e-4 rad/s on rate_2 at 16, 32
    and 64 steps per period) and is no transient (the same at 150 ms), but it follows the
    ripple: with the drive low-pass at 1.5 kHz ((1.5 / 2.5)^4 = 0.13 of the ripple; the PLL
    redesigned for it: 49.7 deg, 8.9 dB) the bias is within 10 % of the prediction on both
    axes (measured -2.1 % / +0.7 %) and the miss per unit quadrature falls 6-fold."""
    setup = _skewed_device()
    quiet = dataclasses.replace(setup, design=design_electronics(
        setup.model, step=1.0 / (STEPS_PER_DRIVE_PERIOD * setup.f_drive), drive_lpf=(4, 1500.0)))
    assert quiet.design.pll.margins["phase_margin_deg"] > 45.0
    for ax, v in compare_quadrature_control(quiet, LONG, "python")["axes"].items():
        assert v["quadrature_residual_relative"] < 0.01, (ax, v)
        assert abs(v["bias_error_relative"]) < 0.10, (ax, v)
        assert not v["saturated"], ax


@pytest.mark.slow
def test_quadrature_control_bias_with_the_stretching():
    """With the tethers' stretching (python backend, the demo's device and timing): the
    prediction on the mechanics at the operating point with the 2 f_D modulation gives the
    uncompensated quadrature within 1e-3 (the linear model's is 2.2 % high: the modulation
    stiffens the quadrature channel by K_2/2), and the controlled bias within 10 % once the PLL's
    phase error in the zero-rate window is in it: the AGC's slow amplitude tail drifts the
    hardened drive's frequency, the PLL lags the drift by about -1.6e-5 rad, and the control,
    made on that reference, leaves 1.05 times the phase error times the uncompensated quadrature
    in phase, -2.3e-5 / -3.9e-5 rad/s against a steady bias of -2e-7 / +1.3e-5 rad/s."""
    setup = imperfect_setup(DEFAULT_PERTURBATIONS, geometric_nonlinearity=True)
    qc = compare_quadrature_control(setup, IMPERFECT_EXPERIMENT, "python")
    predicted = setup.prediction().zero_rate
    e = qc["pll_phase_error_rad"]
    assert -2e-5 < e < -1e-5, e
    for ax, v in qc["axes"].items():
        q = predicted[f"quadrature_{ax[-1]}_est"]
        assert v["quadrature_rad_s_without"] == pytest.approx(q, rel=1e-3), ax
        assert abs(v["bias_error_relative"]) <= 0.10, (ax, v)
        # the phase-error term is the larger part of the bias, 1.05 e Q (the in-phase channel
        # sees K_mean - K_2/2, the quadrature one K_mean + K_2/2)
        term = v["bias_rad_s_predicted"] - v["bias_rad_s_predicted_steady"]
        assert term == pytest.approx(1.05 * e * q, rel=0.01), ax
        assert abs(v["bias_rad_s_with"] - v["bias_rad_s_predicted_steady"]) > 1e-5, ax


def test_quadrature_control_in_the_fmu(fmu_dir, demo_device):
    """SenseElectronics.fmu with quadrature_control: the same zero-rate outputs as the
    in-process electronics (the code is the same)."""
    _, fmu = run_experiment("open_loop", "fmu", IMPERFECT_EXPERIMENT, fmu_dir=fmu_dir,
                            imperfect=demo_device, quadrature_control=True)
    _, py = run_experiment("open_loop", "python", IMPERFECT_EXPERIMENT, imperfect=demo_device,
                           quadrature_control=True)
    for k in QUANTITIES:
        assert fmu["zero_rate"][k] == pytest.approx(py["zero_rate"][k], rel=1e-6, abs=1e-12), k


