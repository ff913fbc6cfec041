"""The noise study behind ``gyro-fmu noise`` (SPEC 8): predicted and simulated rate noise.

The prediction is the angle random walk of the open-loop sense chain from the thermomechanical
and the pickoff noise (:mod:`reduced_order.analysis.noise_budget`). The simulation is the
carrier-level three-FMU loop (open loop, zero rate) with MemsGyro's Brownian forces and the
sense pickoffs' readout noise on, the electronics designed for the
design (python-control, :func:`reduced_order.analysis.loops.design_electronics`); the overlapping
Allan deviation of ``rate_2_est`` after the drive loop has settled gives the simulated ARW (read
off between 8 ms, well above the sense low-pass, and a tenth of the record).

Flicker and quantisation noise are not modelled yet: there is no flicker floor, so no bias
instability (``null`` in the JSON, with a note).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.analysis.loops import design_electronics
from reduced_order.analysis.noise_budget import (
    allan_deviation,
    angle_random_walk,
    deg_per_root_hour,
    pickoff_arw,
    thermomechanical_arw,
)
from reduced_order.constants import (
    ARW_TAU_MIN_S,
    DRIVE_AMPLITUDE,
    NOISE_MIN_RECORD_S,
    PICKOFF_NOISE,
    ROOM_TEMPERATURE,
    STEPS_PER_DRIVE_PERIOD,
)
from reduced_order.models.electronics import DRIVE_OUTPUTS, SENSE_OUTPUTS
from reduced_order.models.reductors import symmetric_modal_model
from reduced_order.physics.design import Design
from reduced_order.results import Result

from .closed_loop import ClosedLoop
from .experiment import fmu_paths
from .profiles import RateProfile
from .units import DRIVE_INPUTS, PLANT_INPUTS, PLANT_OUTPUTS, SENSE_INPUTS, FmuUnit

__all__ = ["SETTLE_S", "NoiseStudy", "noise_study", "plot_allan"]

#: the drive loop's lock and the AGC's settling, left out of the record [s]
SETTLE_S = 0.2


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
        ``{"predicted", "simulated"}`` angle random walk [deg/sqrt(h)].
    bias_instability_deg_h : dict
        ``{"predicted", "simulated"}`` [deg/h]; ``None`` while no flicker source is modelled.
    budget : list of dict
        ``[{"source", "arw_deg_rt_h"}]`` per modelled source.
    allan : dict
        ``{"tau_s", "adev_rad_s"}`` of the simulated ``rate_2_est``.
    simulated_s : float
        Length of the analysed record [s].
    note : str
        What is and is not modelled yet.
    """

    drive_amplitude_rad: float
    drive_amplitude_measured_rad: float
    temperature_K: float
    Q_tilt: float
    arw_deg_rt_h: dict[str, Any]
    bias_instability_deg_h: dict[str, Any]
    budget: list[dict[str, Any]]
    allan: dict[str, list[float]]
    simulated_s: float
    note: str


def noise_study(design: Design, fmu_dir: str | os.PathLike, *, seconds: float = 1.0,
                seed: int = 1, temperature: float = ROOM_TEMPERATURE,
                pickoff_noise: float = PICKOFF_NOISE, progress: Any = None) -> NoiseStudy:
    """Predict the thermomechanical ARW and measure it in the carrier-level loop.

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
        Temperature [K].
    pickoff_noise : float
        Readout noise density of the tilt pickoffs [rad/sqrt(Hz)].
    progress : bool or callable, optional
        Passed to :meth:`system_examples.closed_loop.ClosedLoop.run`.

    Returns
    -------
    NoiseStudy
        The figures.
    """
    if not (math.isfinite(seconds) and seconds >= NOISE_MIN_RECORD_S):
        raise ValueError(f"the record must be at least {NOISE_MIN_RECORD_S:g} s long "
                         f"(got {seconds!r})")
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
                                         "noise_seed": seed + 1,
                                         "pickoff_noise": pickoff_noise}))
        h = 1.0 / (STEPS_PER_DRIVE_PERIOD * f_drive)
        run = ClosedLoop(*units, RateProfile(), h).run(SETTLE_S + seconds, progress=progress,
                                                        label="noise")
    finally:
        for unit in units:
            unit.close()
    settled = run.time >= SETTLE_S
    record = run["rate_2_est"][settled]
    tau, adev = allan_deviation(record, 1.0 / h)
    simulated = angle_random_walk(tau, adev, (ARW_TAU_MIN_S, 0.1 * seconds))
    carrier = 2.0 * math.pi * f_drive
    budget = {"thermomechanical": thermomechanical_arw(model, DRIVE_AMPLITUDE, temperature,
                                                       carrier=carrier),
              "pickoff": pickoff_arw(model, pickoff_noise, DRIVE_AMPLITUDE, carrier=carrier)}
    predicted = math.hypot(*budget.values())  # independent sources add in power
    return NoiseStudy(
        drive_amplitude_rad=DRIVE_AMPLITUDE,
        drive_amplitude_measured_rad=float(np.mean(run["amplitude_est"][settled])),
        temperature_K=float(temperature),
        Q_tilt=float(design.Q_tilt),
        arw_deg_rt_h={"predicted": deg_per_root_hour(predicted),
                      "simulated": deg_per_root_hour(simulated)},
        bias_instability_deg_h={"predicted": None, "simulated": None},
        budget=[{"source": k, "arw_deg_rt_h": deg_per_root_hour(v)} for k, v in budget.items()],
        allan={"tau_s": tau.tolist(), "adev_rad_s": adev.tolist()},
        simulated_s=float(seconds),
        note="thermomechanical and pickoff noise so far (flicker and quantisation are not "
             "modelled yet): no flicker floor, so no bias instability")


def plot_allan(study: NoiseStudy, path: str | os.PathLike) -> Path:
    """Log-log Allan deviation of the simulated rate with the predicted ``N / sqrt(tau)``.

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

    tau = np.asarray(study.allan["tau_s"])
    deg_h = np.degrees(np.asarray(study.allan["adev_rad_s"])) * 3600.0
    n = study.arw_deg_rt_h["predicted"]  # deg/sqrt(h): sigma [deg/h] = 60 N / sqrt(tau [s])
    fig, ax = new_figure(figsize=(7.0, 5.0))
    a = ax[0, 0]
    a.loglog(tau, deg_h, "o-", label="carrier-level loop (rate_2_est)")
    white = tau >= 1e-3  # the prediction holds above the sense low-pass (250 Hz)
    a.loglog(tau[white], 60.0 * n / np.sqrt(tau[white]), "--",
             label=f"predicted ARW {n:.3g} deg/sqrt(h) (python-control)")
    a.set_xlabel("averaging time tau [s]")
    a.set_ylabel("Allan deviation [deg/h]")
    a.set_title(f"Rate noise, a = {study.drive_amplitude_rad:g} rad, T = {study.temperature_K:g} K,"
                f" Q_tilt = {study.Q_tilt:g}")
    a.grid(True, which="both", alpha=0.3)
    a.legend()
    return save_figure(fig, path)
