"""The closed-loop experiment of the demo: drive start-up, lock, then a rate step on each sense axis.

One run per sense mode (``"open_loop"``, ``"force_rebalance"``)::

    t = 0           drive electronics start with the NCO detuned by nco_offset, resonator at rest
    [0, t_first)    PLL lock and AGC settling; the last lock_window_s: lock, amplitude, bias
    t_first         rate_2 steps to rate_step (stays on)
    t_second        rate_3 steps to rate_step
    t_end           end

:func:`run_experiment` runs it with the FMUs (``backend="fmu"``) or with the same code
in-process (``backend="python"``) and returns the record and its analysis
(:func:`system_examples.closed_loop.analyse`) next to the python-control predictions.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from fmu_src.electronics import DRIVE_OUTPUTS, SENSE_OUTPUTS, DriveElectronics, SenseElectronics

from .closed_loop import (DRIVE_INPUTS, PLANT_INPUTS, PLANT_OUTPUTS, SENSE_INPUTS, ClosedLoop,
                          FmuUnit, PythonElectronics, PythonPlant, SimResult, analyse)
from .profiles import step_pair

__all__ = ["MODES", "FMU_NAMES", "Experiment", "paper_design", "fmu_paths", "run_experiment"]

MODES = ("open_loop", "force_rebalance")
FMU_NAMES = {"plant": "MemsGyro.fmu", "drive": "DriveElectronics.fmu",
             "sense": "SenseElectronics.fmu"}


@dataclass(frozen=True)
class Experiment:
    """Timing and sizes of the experiment (SI).

    Attributes
    ----------
    t_first, t_second, t_end : float
        Rate step on E2, rate step on E3, end [s].
    rate_step : float
        Size of both rate steps [rad/s].
    nco_offset : float
        Relative detuning of the NCO's free-running frequency from the drive resonance at
        start (the PLL must pull it in).
    steps_per_period : int
        Communication steps per drive period (``h = 1 / (steps_per_period f_drive)``).
    settle_s : float
        Time after a rate step before its scale-factor window [s].
    lock_window_s : float
        Zero-rate window before the first step [s].
    """

    t_first: float = 0.020
    t_second: float = 0.050
    t_end: float = 0.080
    rate_step: float = 1.0
    nco_offset: float = 0.002
    steps_per_period: int = 32
    settle_s: float = 0.015
    lock_window_s: float = 0.005

    def __post_init__(self) -> None:
        if not 0.0 < self.lock_window_s < self.t_first < self.t_second < self.t_end:
            raise ValueError("need 0 < lock_window_s < t_first < t_second < t_end")
        if not (self.t_second - self.t_first > self.settle_s and self.t_end - self.t_second > self.settle_s):
            raise ValueError("each step segment must be longer than settle_s")
        if not (math.isfinite(self.rate_step) and self.rate_step != 0.0):
            raise ValueError("rate_step must be a non-zero finite rate [rad/s]")
        if not abs(self.nco_offset) < 0.02:
            raise ValueError("nco_offset must be below 2 % (the PLL's pull-in range)")
        if int(self.steps_per_period) != self.steps_per_period or self.steps_per_period < 8:
            raise ValueError("steps_per_period must be an integer >= 8")

    def profile(self):
        return step_pair(self.t_first, self.t_second, self.rate_step)

    def shortened(self, factor: float) -> "Experiment":
        """The same experiment with every time scaled by ``factor``."""
        d = asdict(self)
        for k in ("t_first", "t_second", "t_end", "settle_s", "lock_window_s"):
            d[k] = d[k] * factor
        return Experiment(**d)


_DESIGN_CACHE: dict[Any, Any] = {}


def paper_design(steps_per_period: int = 32):
    """(model, electronics design) of preset ``paper`` (cached; python-control)."""
    key = int(steps_per_period)
    if key not in _DESIGN_CACHE:
        from reduced_order import ModalModel, preset
        from reduced_order.loops import default_step, design_electronics

        model = ModalModel.from_design(preset("paper"))
        _DESIGN_CACHE[key] = (model, design_electronics(model, step=default_step(model, key)))
    return _DESIGN_CACHE[key]


def fmu_paths(fmu_dir: str | os.PathLike) -> dict[str, Path]:
    """The three FMU files in ``fmu_dir`` by role."""
    return {k: Path(fmu_dir) / v for k, v in FMU_NAMES.items()}


def _units(backend: str, mode: str, experiment: Experiment, model, design, fmu_dir):
    fr = 1 if mode == "force_rebalance" else 0
    if backend == "python":
        plant = PythonPlant(model)
        f_drive = plant.f_drive
        dp = design.drive_parameters()
        dp["f_center"] = f_drive * (1.0 + experiment.nco_offset)
        drive = PythonElectronics(DriveElectronics.from_parameters(dp))
        sense = PythonElectronics(SenseElectronics.from_parameters(design.sense_parameters(fr)))
        return plant, drive, sense, f_drive, {"drive": dp, "sense": design.sense_parameters(fr)}
    if backend != "fmu":
        raise ValueError(f"backend must be 'fmu' or 'python', got {backend!r}")
    paths = fmu_paths(fmu_dir)
    for p in paths.values():
        if not p.is_file():
            raise ValueError(f"missing FMU {p} (run 'gyro-fmu build --out {fmu_dir}')")
    plant = FmuUnit(paths["plant"], PLANT_INPUTS, PLANT_OUTPUTS, instance_name="gyro")
    try:
        f_drive = float(plant.get(["f_drive"])[0])
        drive = FmuUnit(paths["drive"], DRIVE_INPUTS, DRIVE_OUTPUTS, instance_name="drive",
                        parameters={"f_center": f_drive * (1.0 + experiment.nco_offset)})
        sense = FmuUnit(paths["sense"], SENSE_INPUTS, SENSE_OUTPUTS, instance_name="sense",
                        parameters={"force_rebalance": float(fr)})
    except Exception:
        plant.close()
        raise
    used = {"drive": dict(zip(DriveElectronics.PARAMETERS, drive.get(DriveElectronics.PARAMETERS))),
            "sense": dict(zip(SenseElectronics.PARAMETERS, sense.get(SenseElectronics.PARAMETERS)))}
    return plant, drive, sense, f_drive, used


def run_experiment(mode: str, backend: str = "fmu", experiment: Experiment | None = None,
                   fmu_dir: str | os.PathLike | None = None, progress: bool = False
                   ) -> tuple[SimResult, dict[str, Any]]:
    """Run the experiment in one sense mode.

    Parameters
    ----------
    mode : str
        ``"open_loop"`` or ``"force_rebalance"``.
    backend : str
        ``"fmu"`` (fmpy over the three FMUs in ``fmu_dir``) or ``"python"`` (in-process).
    experiment : Experiment, optional
    fmu_dir : path, optional
        Folder with MemsGyro.fmu, DriveElectronics.fmu, SenseElectronics.fmu.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    (SimResult, dict)
        The record and :func:`~system_examples.closed_loop.analyse` of it, with the
        ``predictions`` of the loop designs and the parameters used.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    exp = experiment or Experiment()
    model, design = paper_design(exp.steps_per_period)
    plant, drive, sense, f_drive, used = _units(backend, mode, exp, model, design, fmu_dir)
    try:
        h = 1.0 / (exp.steps_per_period * f_drive)
        loop = ClosedLoop(plant, drive, sense, exp.profile(), h)
        result = loop.run(exp.t_end, progress=progress, label=f"{mode:>15s}")
    finally:
        for u in (sense, drive, plant):
            u.close()
    result.meta.update({"mode": mode, "backend": backend, "profile": exp.profile(),
                        "f_drive": f_drive, "parameters": used, "experiment": asdict(exp)})
    preds = {
        "settling_time_s": design.agc.predictions["settling_time_s"],
        "lock_time_s": design.pll.predictions["lock_time_s"],
        "axes": design.sense_predictions(mode),
    }
    analysis = analyse(result, f_drive=f_drive, amplitude_setpoint=design.amplitude,
                       settle_s=exp.settle_s, lock_window_s=exp.lock_window_s, predictions=preds)
    analysis["mode"] = mode
    analysis["backend"] = backend
    analysis["parameters"] = used
    return result, analysis
