"""The sensor-level figures of one sampled device: scale factor per axis, bias, quadrature,
cross-axis, scale-factor mismatch between the axes, angle random walk.

:func:`sensor_figures` is the one place where the sensor-level Monte Carlo
(:mod:`reduced_order.studies.distributed`, ``study="sensor"``) turns a device into its sensor
figures, by running its GyroSensor model on a rate profile:

1. the device's reduced-order model,
   :func:`~reduced_order.models.reductors.imperfect_modal_model` of the
   :class:`~reduced_order.physics.imperfect_device.ImperfectDevice` (condensed at ``omega_ref``,
   by default at the device's own drive frequency), or the same model given as ``model`` (the
   sensor-level study takes it from its batch solve of the modes,
   :func:`~reduced_order.studies.montecarlo.solve_modal_batch` with ``reduced_models``, instead
   of condensing every device a second time);
2. its baseband sensor (:func:`reduced_order.models.sensor.sensor_model`, the model of
   GyroSensor.fmu) with the electronics designed once for the nominal design
   (:func:`~reduced_order.analysis.loops.design_electronics`, cached per process) and
   calibrated to the device's own in-phase mechanical scale factor (a trimmed part);
3. the profile, stepped exactly at 1 ms (:class:`~reduced_order.models.sensor.SensorStepper`,
   noise off): zero rate, then ``rate_2`` stepped to ``rate_step`` at :data:`SEGMENT_S`, then
   ``rate_3`` too at twice that; each figure is read at the end of its segment (the
   angular-acceleration ring of a step has decayed to below 1e-4 of it): scale factor and
   cross-axis ratio of each step, bias (in-phase zero-rate output) and quadrature of each axis;
4. the angle random walk of ``rate_2_est`` from the thermomechanical and pickoff noise, by
   python-control (:func:`~reduced_order.analysis.sensor.noise_budget`).

With ``damping_coupling`` (the sensor-level Monte Carlo's per-device draw) the model's damping
matrix carries that drive-tilt damping coupling
(:func:`~reduced_order.models.reductors.drive_tilt_damping`); its bias is in ``bias_2_rad_s``,
``bias_3_rad_s``, and its closed form ``-C_13 / g``, ``C_12 / g``
(:func:`~reduced_order.analysis.sense_chain.damping_coupling_outputs`) beside them.

The figures are deterministic: ``seed`` is accepted for a noisy simulation and not used. Cost:
about 2 ms per device from a given model, 1 ms more to condense the device when it is not given
(``benchmarks/distributed_montecarlo.py`` measures both).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import numpy as np

from ..analysis.loops import ElectronicsDesign, design_electronics
from ..analysis.noise_budget import deg_per_root_hour
from ..analysis.sense_chain import damping_coupling_outputs
from ..analysis.sensor import adc_sampled, noise_budget, sensor_electronics
from ..constants import DRIVE_AMPLITUDE, PICKOFF_NOISE, ROOM_TEMPERATURE
from ..models.modal_model import ModalModel
from ..models.reductors import drive_tilt_damping, imperfect_modal_model, symmetric_modal_model
from ..models.sensor import SensorNoise, SensorStepper, nominal_calibration, sensor_model
from ..physics.design import Design
from ..physics.imperfect_device import ImperfectDevice
from ..physics.imperfect_tethers import TetherDeviation

__all__ = ["SENSOR_FIGURES", "SEGMENT_S", "STEP_S", "sensor_figures"]

#: length of each segment of the rate profile [s] and the sensor's step [s]
SEGMENT_S = 0.1
STEP_S = 1e-3

#: the keys of :func:`sensor_figures`, with their units
SENSOR_FIGURES = {
    "lock_frequency_hz": "drive frequency the PLL locks to at zero rate [Hz]",
    "mechanical_scale_factor": "in-phase mechanical scale factor, the electronics' calibration "
                               "[rad/(rad/s)]",
    "scale_factor_2": "change of rate_2_est per rad/s of rate_2 [1]",
    "scale_factor_3": "change of rate_3_est per rad/s of rate_3 [1]",
    "scale_factor_mismatch": "(scale_factor_2 - scale_factor_3) / their mean [1]",
    "bias_2_rad_s": "rate_2_est at zero rate (in-phase zero-rate output) [rad/s]",
    "bias_3_rad_s": "rate_3_est at zero rate [rad/s]",
    "damping_bias_2_rad_s": "the drive-tilt damping coupling's part of bias_2_rad_s in closed "
                            "form, -C_13 / g [rad/s]",
    "damping_bias_3_rad_s": "the drive-tilt damping coupling's part of bias_3_rad_s in closed "
                            "form, C_12 / g [rad/s]",
    "quadrature_2_rad_s": "quadrature_2_est at zero rate [rad/s]",
    "quadrature_3_rad_s": "quadrature_3_est at zero rate [rad/s]",
    "cross_axis_2": "change of rate_3_est per rad/s of rate_2 [1]",
    "cross_axis_3": "change of rate_2_est per rad/s of rate_3 [1]",
    "arw_deg_rt_h": "angle random walk of rate_2_est, thermomechanical and pickoff "
                    "[deg/sqrt(h)]",
}


@functools.lru_cache(maxsize=4)
def _nominal(design: Design, drive_amplitude: float) -> ElectronicsDesign:
    """The loop designs of the nominal design (cached: every device of a study shares them)."""
    return design_electronics(symmetric_modal_model(design), drive_amplitude)


def sensor_figures(design: Design, deviations: Sequence[TetherDeviation], seed: int | None = None,
                   omega_ref: float | None = None, drive_amplitude: float = DRIVE_AMPLITUDE,
                   rate_step: float = 1.0, temperature: float = ROOM_TEMPERATURE,
                   model: ModalModel | None = None,
                   damping_coupling: tuple[float, float] | None = None, *,
                   calibration: ModalModel | None = None,
                   force_rebalance: bool = False) -> dict[str, float]:
    """Sensor figures of one device (see the module docstring for what they are and how).

    Parameters
    ----------
    design : Design
        Nominal design.
    deviations : sequence of TetherDeviation
        The four tethers' deviations.
    seed : int, optional
        Noise seed of the sensor simulation; unused by the (noise-free) prediction.
    omega_ref : float, optional
        Condensation frequency of the reduced model [rad/s]; default the device's drive
        frequency from the scalar solver.
    drive_amplitude : float
        Drive amplitude setpoint [rad].
    rate_step : float
        Rate step of the profile [rad/s].
    temperature : float
        Temperature of the thermomechanical noise [K].
    model : ModalModel, optional
        The device's reduced-order model when it is known already: that of ``deviations``
        condensed at ``omega_ref`` (then neither is used again). Default
        ``imperfect_modal_model(ImperfectDevice(design, deviations), omega_ref)``.
    damping_coupling : tuple of 2 floats, optional
        The device's drive-tilt damping couplings ``(kappa_2, kappa_3)`` [1], put into the
        model's damping matrix (default: the model's, i.e. the design's).
    calibration : ModalModel, optional
        The device whose calibration the electronics keep (e.g. the device at its reference
        temperature while ``model`` is at another); default the device itself (trimmed).
    force_rebalance : bool
        Sense mode of the electronics (default open loop).

    Returns
    -------
    dict
        ``{key: float}`` for every key of :data:`SENSOR_FIGURES`.

    Raises
    ------
    ValueError
        A deviation the device cannot take (e.g. a negative width), or damping couplings that
        make the damping matrix indefinite.
    """
    del seed  # the figures are deterministic (module docstring)
    if model is None:
        model = imperfect_modal_model(ImperfectDevice(design, tuple(deviations)), omega_ref)
    if damping_coupling is not None:
        C = np.array(model.damping_matrix)
        C[0, 1:3] = C[1:3, 0] = 0.0  # the given couplings replace the model's
        C = drive_tilt_damping(C, tuple(float(k) for k in damping_coupling))
        model = dataclasses.replace(model, damping_matrix=C)
    loops = _nominal(design, float(drive_amplitude))
    # trimmed to the device (or to the calibration's)
    sf, k = nominal_calibration(model if calibration is None else calibration, drive_amplitude)
    electronics = dataclasses.replace(sensor_electronics(loops, model, bool(force_rebalance)),
                                      scale_factor=sf, rebalance_scale_factor=k)
    noise = adc_sampled(SensorNoise(temperature, PICKOFF_NOISE), model)
    sensor = sensor_model(model, electronics, noise)
    budget = noise_budget(sensor, noise)
    stepper = SensorStepper(sensor)  # no seed: the profile runs without noise
    x = stepper.initial_state()
    n = int(round(SEGMENT_S / STEP_S))
    levels = []
    for rates in ((0.0, 0.0, 0.0), (0.0, rate_step, 0.0), (0.0, rate_step, rate_step)):
        for i in range(n):
            y = stepper.step(x, rates, STEP_S, (len(levels) * n + i) * STEP_S)
        levels.append(dict(zip(sensor.output_names, np.array(y).tolist())))
    zero, two, both = levels
    damping_bias = damping_coupling_outputs(model)
    sf2 = (two["rate_2_est"] - zero["rate_2_est"]) / rate_step
    sf3 = (both["rate_3_est"] - two["rate_3_est"]) / rate_step
    return {
        "lock_frequency_hz": sensor.carrier / (2.0 * np.pi),
        "mechanical_scale_factor": sf,
        "scale_factor_2": sf2,
        "scale_factor_3": sf3,
        "scale_factor_mismatch": (sf2 - sf3) / (0.5 * (sf2 + sf3)),
        "bias_2_rad_s": zero["rate_2_est"],
        "bias_3_rad_s": zero["rate_3_est"],
        "damping_bias_2_rad_s": damping_bias["rate_2_est"],
        "damping_bias_3_rad_s": damping_bias["rate_3_est"],
        "quadrature_2_rad_s": zero["quadrature_2_est"],
        "quadrature_3_rad_s": zero["quadrature_3_est"],
        "cross_axis_2": (two["rate_3_est"] - zero["rate_3_est"]) / rate_step,
        "cross_axis_3": (both["rate_2_est"] - two["rate_2_est"]) / rate_step,
        "arw_deg_rt_h": deg_per_root_hour(budget.total_arw),
    }
