"""Quadrature control on an imperfect device: the open-loop run with and without it.

:func:`compare_quadrature_control` runs the imperfect device twice in open loop (the sense
electronics' ``quadrature_control`` off, then on) and compares the zero-rate outputs and the
control's torques with :func:`reduced_order.analysis.sense_chain.quadrature_controlled_outputs`:

* the residual quadrature, relative to the uncompensated one (the control nulls it);
* the bias (zero-rate in-phase output) without and with the control, and its prediction
  (with the tethers' stretching on the mechanics at the operating point with the ``2 f_D``
  modulation, :attr:`~system_examples.experiment.ImperfectSetup.modulation`), at the PLL's
  phase error in the zero-rate window (the run's ``phase_error``): while the drive frequency
  still drifts the PLL lags it, and the control, made on that reference, leaves the phase
  error times the uncompensated quadrature in the in-phase channels (``e = 0`` in steady
  state; with the stretching the AGC's slow amplitude tail drifts the drive frequency, so the
  term is the larger part of the bias at 30 ms);
* the torques the control needs (peak of ``torque_2``, ``torque_3`` in the zero-rate window)
  against the predicted amplitudes, and whether they reach the limit ``qc_torque_limit``
  (saturation);
* whether the force rebalance, sized for the rate range (its ``torque_limit``), would saturate
  on this device without the control: in force rebalance the loop's quadrature torque is the
  quadrature times ``rebalance_scale_factor`` (g a w).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from reduced_order.analysis.sense_chain import quadrature_controlled_outputs

from .experiment import Experiment, ImperfectSetup, run_experiment

__all__ = ["AXES", "ZERO_RATE_FLOOR", "compare_quadrature_control"]

#: the co-simulation's floor of a zero-rate output [rad/s]: what its discrete timing leaves
#: when the prediction is zero (the symmetric device's open-loop cross-axis is 1.4e-5 of a step)
ZERO_RATE_FLOOR = 2e-6

#: the sense axes: rate output, quadrature output and torque input of each
AXES = {"rate_2": ("rate_2_est", "quadrature_2_est", "torque_2", "u_2Q"),
        "rate_3": ("rate_3_est", "quadrature_3_est", "torque_3", "u_3Q")}


def compare_quadrature_control(setup: ImperfectSetup, experiment: Experiment,
                               backend: str = "fmu", fmu_dir: str | os.PathLike | None = None,
                               progress: bool = False,
                               without: dict[str, Any] | None = None) -> dict[str, Any]:
    """The imperfect device's zero-rate outputs without and with quadrature control.

    Parameters
    ----------
    setup : ImperfectSetup
        The device and its electronics (:func:`~system_examples.experiment.imperfect_setup`).
    experiment : Experiment
        Timing; the zero-rate window is the last ``lock_window_s`` before ``t_first``.
    backend : str
        ``"fmu"`` or ``"python"`` (:func:`~system_examples.experiment.run_experiment`).
    fmu_dir : path, optional
        Folder of the FMUs (``backend="fmu"``).
    progress : bool
        Progress bars on stderr.
    without : dict, optional
        The analysis of the run without the control, if it has been run already.

    Returns
    -------
    dict
        Per axis (``"rate_2"``, ``"rate_3"``): ``quadrature_rad_s_without``, ``..._with``,
        ``quadrature_residual_relative`` (with / without), ``bias_rad_s_without``,
        ``bias_rad_s_with``, ``bias_rad_s_predicted`` (at the window's PLL phase error),
        ``bias_rad_s_predicted_steady`` (at none), ``bias_error_relative`` ((with -
        predicted) / ``max(|predicted|, 10 ZERO_RATE_FLOOR)``, :data:`ZERO_RATE_FLOOR`: within
        0.1 means within 10 % or the floor),
        ``torque_N_m_measured`` (peak), ``torque_N_m_predicted``, ``torque_error_relative``,
        ``saturated``, ``rebalance_torque_N_m_without`` (the force rebalance's quadrature
        torque without the control), ``rebalance_saturated_without``, ``scale_factor_relative``
        (with / without); and ``torque_limit_N_m``, ``rebalance_torque_limit_N_m``,
        ``pll_phase_error_rad`` (mean of the run's ``phase_error`` in the zero-rate window),
        ``wall_s``.
    """
    sense = setup.design.sense_parameters()
    if without is None:
        _, without = run_experiment("open_loop", backend, experiment, fmu_dir=fmu_dir,
                                    progress=progress, imperfect=setup)
    run, with_ = run_experiment("open_loop", backend, experiment, fmu_dir=fmu_dir,
                                progress=progress, imperfect=setup, quadrature_control=True,
                                label="imperfect + quadrature control")
    window = ((run.time >= experiment.t_first - experiment.lock_window_s)
              & (run.time < experiment.t_first))
    phase_error = float(np.mean(run["phase_error"][window]))
    model, modulation = setup.prediction_model, setup.modulation
    steady = quadrature_controlled_outputs(model, setup.design.amplitude, sense["scale_factor"],
                                           modulation=modulation)
    pred = quadrature_controlled_outputs(model, setup.design.amplitude, sense["scale_factor"],
                                         modulation=modulation, phase_error=phase_error)
    limit = float(sense["qc_torque_limit"])
    rebalance_limit = float(sense["torque_limit"])
    out: dict[str, Any] = {"torque_limit_N_m": limit, "rebalance_torque_limit_N_m": rebalance_limit,
                           "pll_phase_error_rad": phase_error, "axes": {},
                           "wall_s": with_["wall_time_s"]}
    off, on = without["zero_rate"], with_["zero_rate"]
    for axis, (rate, quad, torque, u) in AXES.items():
        peak = float(np.max(np.abs(run[torque][window])))
        needed = abs(float(pred.torques[u]))
        rebalance_torque = abs(off[quad]) * float(sense["rebalance_scale_factor"])
        out["axes"][axis] = {
            "quadrature_rad_s_without": off[quad], "quadrature_rad_s_with": on[quad],
            "quadrature_residual_relative": abs(on[quad] / off[quad]),
            "bias_rad_s_without": off[rate], "bias_rad_s_with": on[rate],
            "bias_rad_s_predicted": float(pred.outputs[rate]),
            "bias_rad_s_predicted_steady": float(steady.outputs[rate]),
            "bias_error_relative": (on[rate] - float(pred.outputs[rate]))
            / max(abs(float(pred.outputs[rate])), 10.0 * ZERO_RATE_FLOOR),
            "torque_N_m_measured": peak, "torque_N_m_predicted": needed,
            "torque_error_relative": peak / needed - 1.0,
            "saturated": bool(peak >= limit),
            "rebalance_torque_N_m_without": rebalance_torque,
            "rebalance_saturated_without": bool(rebalance_torque >= rebalance_limit),
            "scale_factor_relative": (with_["axes"][axis]["scale_factor_measured"]
                                      / without["axes"][axis]["scale_factor_measured"]),
        }
    return out
