"""The noise study behind ``gyro-fmu noise``: the budget, predicted and simulated rate
noise.

* **Prediction** (python-control, :mod:`reduced_order.analysis.sensor`): the baseband sensor of
  the design with the electronics' noise defaults (thermomechanical at ``temperature``, white
  pickoff, flicker, no quantisation); each source's ARW and the flicker's bias instability, and
  the Allan deviation integrated from the rate-noise spectrum.
* **Carrier level, short tau**: the three-FMU loop (open loop, zero rate) with MemsGyro's
  Brownian forces and the sense readout's noise on; the overlapping Allan deviation of
  ``rate_2_est`` after the drive loop has settled gives the ARW (read off between 8 ms, well
  above the sense low-pass, and a tenth of the record).
* **GyroSensor.fmu, long tau**: a long record of its delta angles at 10 ms (it is exact for any
  step), read off for the ARW (0.1-10 s).
* **Bias instability** (IEEE Std 952: ``sigma_min / 0.664``, ``sigma_min`` the minimum of the
  Allan deviation over ``tau``): predicted from the python-control Allan deviation over
  :data:`reduced_order.analysis.sensor.BIAS_TAU_RANGE_S`, whatever the record
  (:func:`~reduced_order.analysis.sensor.predicted_bias_instability`); simulated, the same
  read-off of GyroSensor.fmu's Allan deviation, only from a record at least 10 times the ``tau``
  of the predicted minimum long, else ``None`` with a note
  (:func:`~reduced_order.analysis.noise_budget.simulated_bias_instability`). For the paper
  device the minimum is at 5e3 s: the white noise hides the flicker floor up to about 600 s.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.analysis.loops import design_electronics
from reduced_order.analysis.noise_budget import (
    allan_deviation,
    angle_random_walk,
    deg_per_hour,
    deg_per_root_hour,
    simulated_bias_instability,
)
from reduced_order.analysis.sensor import (
    adc_sampled,
    gyro_sensor,
    noise_budget,
    predicted_allan,
    predicted_bias_instability,
)
from reduced_order.constants import (
    ARW_TAU_MIN_S,
    DRIVE_AMPLITUDE,
    FLICKER_CORNER,
    NOISE_MIN_RECORD_S,
    PICKOFF_NOISE,
    ROOM_TEMPERATURE,
)
from reduced_order.models.electronics import DRIVE_OUTPUTS, SENSE_OUTPUTS
from reduced_order.models.modal_model import communication_step
from reduced_order.models.reductors import symmetric_modal_model
from reduced_order.models.sensor import SensorNoise
from reduced_order.physics.design import Design
from reduced_order.results import Result

from .closed_loop import ClosedLoop
from .experiment import fmu_paths
from .profiles import RateProfile
from .sensor_study import run_sensor, sensor_parameters
from .units import DRIVE_INPUTS, PLANT_INPUTS, PLANT_OUTPUTS, SENSE_INPUTS, FmuUnit

__all__ = ["SETTLE_S", "SENSOR_STEP_S", "NoiseStudy", "SensorNoiseRecord", "sensor_noise",
           "noise_study", "plot_allan"]

#: the drive loop's lock and the AGC's settling, left out of the record [s]
SETTLE_S = 0.2
#: GyroSensor.fmu's step in the long record [s]
SENSOR_STEP_S = 0.01


@dataclass(frozen=True)
class NoiseStudy(Result):
    """Predicted and simulated rate noise of one design (JSON of ``gyro-fmu noise``).

    Attributes
    ----------
    drive_amplitude_rad : float
        Drive amplitude [rad] (the AGC setpoint the prediction uses).
    drive_amplitude_measured_rad : float
        Mean of the drive loop's amplitude estimate over the record [rad].
    temperature_K : float
        Temperature [K].
    Q_tilt : float
        Tilt quality factor [1].
    arw_deg_rt_h : dict
        Angle random walk [deg/sqrt(h)]: ``predicted`` (python-control), ``simulated`` (the
        carrier-level loop), ``simulated_sensor`` (GyroSensor.fmu at long tau).
    bias_instability_deg_h : dict
        ``predicted`` (minimum of the predicted Allan deviation / 0.664) and ``simulated``
        (of GyroSensor.fmu's; ``None`` with ``simulated_note`` for a record shorter than 10
        ``bias_instability_tau_s``) [deg/h].
    bias_instability_tau_s : float
        Averaging time of the predicted Allan minimum [s].
    budget : list of dict
        ``[{"source", "arw_deg_rt_h"}]`` per source (flicker with ``bias_instability_deg_h``).
    allan : dict
        ``{"tau_s", "adev_rad_s"}`` of the carrier-level ``rate_2_est``.
    sensor_allan : dict
        ``{"tau_s", "adev_rad_s", "predicted_rad_s"}`` of GyroSensor.fmu's delta angles.
    predicted_allan : dict
        ``{"tau_s", "adev_rad_s"}``: the predicted Allan deviation over the averaging times of
        the bias instability (independent of the records).
    simulated_s : float
        Length of the carrier-level record [s].
    sensor_s : float
        Length of the GyroSensor record [s].
    """

    drive_amplitude_rad: float
    drive_amplitude_measured_rad: float
    temperature_K: float
    Q_tilt: float
    arw_deg_rt_h: dict[str, Any]
    bias_instability_deg_h: dict[str, Any]
    bias_instability_tau_s: float
    budget: list[dict[str, Any]]
    allan: dict[str, list[float]]
    sensor_allan: dict[str, list[float]]
    predicted_allan: dict[str, list[float]]
    simulated_s: float
    sensor_s: float


@dataclass(frozen=True)
class SensorNoiseRecord(Result):
    """GyroSensor.fmu's rate noise from a long record, beside the python-control prediction.

    Attributes
    ----------
    record_s, step_s : float
        Length and step of the record [s].
    arw_deg_rt_h : dict
        ``{"predicted", "simulated"}`` angle random walk [deg/sqrt(h)] (read off 0.1-10 s).
    bias_instability_deg_h : dict
        ``{"predicted", "simulated"}`` [deg/h]: ``sigma_min / 0.664``, ``sigma_min`` the minimum
        of the predicted Allan deviation over
        :data:`~reduced_order.analysis.sensor.BIAS_TAU_RANGE_S`, and of the simulated one over
        the averaging times up to a tenth of the record, read only from a record at least 10
        ``bias_instability_tau_s`` long (else ``None``, and ``simulated_note`` says why).
    bias_instability_tau_s : float
        Averaging time of the predicted Allan minimum [s].
    budget : list of dict
        The budget rows (:meth:`reduced_order.analysis.sensor.NoiseBudget.rows`).
    allan : dict
        ``{"tau_s", "adev_rad_s", "predicted_rad_s"}`` of the delta angles.
    predicted_allan : dict
        ``{"tau_s", "adev_rad_s"}`` of the predicted Allan deviation over ``BIAS_TAU_RANGE_S``.
    wall_s : float
        Wall time of the record [s].
    """

    record_s: float
    step_s: float
    arw_deg_rt_h: dict[str, float]
    bias_instability_deg_h: dict[str, Any]
    bias_instability_tau_s: float
    budget: list[dict[str, Any]]
    allan: dict[str, list[float]]
    predicted_allan: dict[str, list[float]]
    wall_s: float


def sensor_noise(design: Design, sensor_fmu: str | os.PathLike, noise: SensorNoise, *,
                 seconds: float = 1000.0, seed: int = 1, loops=None) -> SensorNoiseRecord:
    """Record GyroSensor.fmu at zero rate and read its Allan deviation against python-control.

    Parameters
    ----------
    design : Design
        The device (symmetric).
    sensor_fmu : path
        GyroSensor.fmu.
    noise : SensorNoise
        Its noise parameters (``adc_sample_interval`` is the FMU's: the carrier-level step).
    seconds : float
        Length of the record [s] at :data:`SENSOR_STEP_S`.
    seed : int
        ``noise_seed``.
    loops : ElectronicsDesign, optional
        The loop designs (default :func:`design_electronics` of the design).

    Returns
    -------
    SensorNoiseRecord
    """
    model = symmetric_modal_model(design)
    loops = design_electronics(model) if loops is None else loops
    parameters = {"die_temperature": noise.temperature, "pickoff_noise": noise.pickoff_noise,
                  "flicker_corner": noise.flicker_corner, "adc_lsb": noise.adc_lsb}
    # the device and the loops of the prediction; the calibration is GyroSensor's own of the
    # device (0: the nominal one at the setpoint)
    used = {"drive": loops.drive_parameters(), "sense": loops.sense_parameters(False)}
    device = {**sensor_parameters(used, design=design), "scale_factor": 0.0,
              "rebalance_scale_factor": 0.0, "noise_enabled": True}
    run = run_sensor(sensor_fmu, RateProfile(), seconds, SENSOR_STEP_S,
                     {**device, **parameters, "noise_seed": seed}, instance_name="noise_sensor")
    tau, adev = allan_deviation(run["angle_2_increment"][1:] / SENSOR_STEP_S,
                                1.0 / SENSOR_STEP_S)
    noise = adc_sampled(noise, model)
    sensor = gyro_sensor(model, noise=noise, design=loops)
    budget = noise_budget(sensor, noise)
    predicted = predicted_allan(sensor, tau)
    minimum = predicted_bias_instability(sensor)
    simulated, note = simulated_bias_instability(tau, adev, float(seconds), minimum.tau_min_s)
    bias: dict[str, Any] = {"predicted": deg_per_hour(minimum.bias_instability),
                            "simulated": None if simulated is None else deg_per_hour(simulated)}
    if note is not None:
        bias["simulated_note"] = note
    return SensorNoiseRecord(
        record_s=float(seconds), step_s=SENSOR_STEP_S,
        arw_deg_rt_h={"predicted": deg_per_root_hour(budget.total_arw),
                      "simulated": deg_per_root_hour(angle_random_walk(tau, adev, (0.1, 10.0)))},
        bias_instability_deg_h=bias, bias_instability_tau_s=minimum.tau_min_s,
        budget=budget.rows(),
        allan={"tau_s": tau.tolist(), "adev_rad_s": adev.tolist(),
               "predicted_rad_s": predicted.tolist()},
        predicted_allan={"tau_s": minimum.tau_s.tolist(),
                         "adev_rad_s": minimum.adev_rad_s.tolist()},
        wall_s=run.wall_time)


def noise_study(design: Design, fmu_dir: str | os.PathLike, *, seconds: float = 1.0,
                seed: int = 1, temperature: float = ROOM_TEMPERATURE,
                pickoff_noise: float = PICKOFF_NOISE, flicker_corner: float = FLICKER_CORNER,
                sensor_seconds: float = 1000.0, progress: Any = None,
                log: Callable[[str], None] | None = None) -> NoiseStudy:
    """The noise budget, and the rate noise of the carrier-level loop and of GyroSensor.fmu.

    Parameters
    ----------
    design : Design
        The device (symmetric).
    fmu_dir : str or Path
        Folder with MemsGyro.fmu, DriveElectronics.fmu and SenseElectronics.fmu.
    seconds : float
        Length of the analysed record after :data:`SETTLE_S` [s]; the ARW is read off up to a
        tenth of it.
    seed : int
        ``noise_seed`` of MemsGyro.fmu (SenseElectronics.fmu gets ``seed + 1``).
    temperature : float
        Temperature of the Brownian forces [K] (0: none), the die temperature of MemsGyro.fmu
        and GyroSensor.fmu (which set their material with it, 0 leaving it at the design's
        ``reference_temperature``); the prediction and the electronics are the design's at its
        reference temperature.
    pickoff_noise : float
        Readout noise density of the tilt pickoffs [rad/sqrt(Hz)].
    flicker_corner : float
        1/f corner of the sense readout [Hz].
    sensor_seconds : float
        Length of the GyroSensor record [s] (its bias instability is read off up to a tenth,
        from a record at least 10 times the ``tau`` of the predicted Allan minimum long).
    progress : bool or callable, optional
        Passed to :meth:`system_examples.closed_loop.ClosedLoop.run`.
    log : callable, optional
        ``log(message)``: a line before each step that takes seconds.

    Returns
    -------
    NoiseStudy
        The figures.
    """
    if not (math.isfinite(seconds) and seconds >= NOISE_MIN_RECORD_S):
        raise ValueError(f"the record must be at least {NOISE_MIN_RECORD_S:g} s long "
                         f"(got {seconds!r})")
    say = log or (lambda message: None)
    say("designing the electronics (python-control) ...")
    model = symmetric_modal_model(design)
    loops = design_electronics(model)
    paths = fmu_paths(fmu_dir)
    plant = FmuUnit(paths["plant"], PLANT_INPUTS, PLANT_OUTPUTS, instance_name="noisy_gyro",
                    parameters={**design.parameter_values(), "noise_enabled": True,
                                "noise_seed": seed, "temperature": temperature})
    units = [plant]
    try:
        f_drive = plant.get(["f_drive"])[0]
        units.append(FmuUnit(paths["drive"], DRIVE_INPUTS, DRIVE_OUTPUTS, instance_name="drive",
                             parameters=loops.drive_parameters()))
        units.append(FmuUnit(paths["sense"], SENSE_INPUTS, SENSE_OUTPUTS, instance_name="sense",
                             parameters={**loops.sense_parameters(False), "noise_enabled": True,
                                         "noise_seed": seed + 1, "pickoff_noise": pickoff_noise,
                                         "flicker_corner": flicker_corner}))
        h = communication_step(f_drive)
        run = ClosedLoop(*units, RateProfile(), h).run(SETTLE_S + seconds, progress=progress,
                                                        label="noise")
    finally:
        for unit in units:
            unit.close()
    settled = run.time >= SETTLE_S
    record = run["rate_2_est"][settled]
    tau, adev = allan_deviation(record, 1.0 / h)
    simulated = angle_random_walk(tau, adev, (ARW_TAU_MIN_S, 0.1 * seconds))
    noise = SensorNoise(temperature, pickoff_noise, flicker_corner)
    say(f"GyroSensor.fmu: a {sensor_seconds:g} s noisy record for the long averaging times ...")
    long = sensor_noise(design, paths["sensor"], noise, seconds=sensor_seconds, seed=seed + 2,
                        loops=loops)
    return NoiseStudy(
        drive_amplitude_rad=DRIVE_AMPLITUDE,
        drive_amplitude_measured_rad=float(np.mean(run["amplitude_est"][settled])),
        temperature_K=float(temperature),
        Q_tilt=float(design.Q_tilt),
        arw_deg_rt_h={"predicted": long.arw_deg_rt_h["predicted"],
                      "simulated": deg_per_root_hour(simulated),
                      "simulated_sensor": long.arw_deg_rt_h["simulated"]},
        bias_instability_deg_h=long.bias_instability_deg_h,
        bias_instability_tau_s=long.bias_instability_tau_s,
        budget=long.budget,
        allan={"tau_s": tau.tolist(), "adev_rad_s": adev.tolist()},
        sensor_allan=long.allan,
        predicted_allan=long.predicted_allan,
        simulated_s=float(seconds),
        sensor_s=float(sensor_seconds))


def plot_allan(study: NoiseStudy, path: str | os.PathLike) -> Path:
    """Log-log Allan deviation of the carrier-level loop and of GyroSensor.fmu with the
    python-control prediction.

    Parameters
    ----------
    study : NoiseStudy
        From :func:`noise_study`.
    path : str or Path
        The PNG file.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    from reduced_order.analysis.plots import new_figure, save_figure

    to_deg_h = np.degrees(1.0) * 3600.0
    tau = np.asarray(study.allan["tau_s"])
    fig, ax = new_figure(figsize=(7.0, 5.0))
    a = ax[0, 0]
    a.loglog(tau, to_deg_h * np.asarray(study.allan["adev_rad_s"]), "o-",
             label="carrier-level loop (rate_2_est)")
    st = np.asarray(study.sensor_allan["tau_s"])
    a.loglog(st, to_deg_h * np.asarray(study.sensor_allan["adev_rad_s"]), "s-",
             label="GyroSensor.fmu (delta angles, 10 ms)")
    flicker = next(b for b in study.budget if b["source"] == "flicker")
    pt = np.asarray(study.predicted_allan["tau_s"])
    a.loglog(pt, to_deg_h * np.asarray(study.predicted_allan["adev_rad_s"]), "k--",
             label=f"python-control: ARW {study.arw_deg_rt_h['predicted']:.3g} deg/sqrt(h), "
                   f"flicker B {flicker['bias_instability_deg_h']:.3g} deg/h")
    b_pred = study.bias_instability_deg_h["predicted"]
    a.loglog([study.bias_instability_tau_s],
             [to_deg_h * min(study.predicted_allan["adev_rad_s"])], "kv",
             label=f"predicted minimum: B = {b_pred:.3g} deg/h at "
                   f"tau = {study.bias_instability_tau_s:.3g} s")
    a.set_xlabel("averaging time tau [s]")
    a.set_ylabel("Allan deviation [deg/h]")
    a.set_title(f"Rate noise, a = {study.drive_amplitude_rad:g} rad, T = {study.temperature_K:g} K,"
                f" Q_tilt = {study.Q_tilt:g}")
    a.grid(True, which="both", alpha=0.3)
    a.legend()
    return save_figure(fig, path)
