"""``gyro-fmu demo``: build the FMUs if needed, run the closed-loop experiment, report and plot.

Runs :func:`system_examples.experiment.run_experiment` in both sense modes (open loop and force
rebalance) over MemsGyro.fmu + DriveElectronics.fmu + SenseElectronics.fmu with fmpy, then

* prints the results table (or, with ``--json``, one JSON object, SI units) with the measured
  figures next to the python-control predictions and a pass/fail column for the acceptance
  criteria (:data:`CRITERIA`);
* writes ``results.json``, ``closed_loop_<mode>.csv`` (time series) and the PNG plots
  ``drive.png`` (amplitude settling and PLL lock), ``sense_channels.png`` (demodulated tilt
  channels, rebalance torques) and ``rate_estimates.png`` (rate estimates vs the rate table,
  with the predicted step responses).

JSON keys (SI): ``f_drive_hz``, ``drive_frequency_hz``, ``amplitude_setpoint_rad``,
``drive_amplitude_rad``, ``settling_time_s``, ``settling_time_predicted_s`` (drive: from the
open-loop run; ``runs`` has both), and per mode and axis (``{"open_loop": {"rate_2": ..,
"rate_3": ..}, "force_rebalance": {...}}``) ``scale_factor_measured``,
``scale_factor_predicted``, ``cross_axis_ratio``, ``bias_rad_s``, ``bandwidth_hz_measured``,
``bandwidth_hz_predicted``; plus ``checks``, ``passed``, ``designs``, ``runtime``, ``files``.

Design: ``run_demo(design=...)`` (``gyro-fmu demo --preset NAME --set FIELD=VALUE``; default
preset ``paper``) runs every unit on that design: MemsGyro.fmu and GyroSensor.fmu get its fields,
the electronics FMUs the loops designed for it, and the imperfect device's deviations apply to
it; the results record ``preset`` and ``overrides``.

Imperfect device: unless ``perturbations`` is empty the demo also runs, in open loop,
the device with the tether deviations :data:`~system_examples.experiment.DEFAULT_PERTURBATIONS`
(``gyro-fmu demo --perturb tether1.width=-1% ...`` to choose others, ``--no-imperfect`` to
skip): MemsGyro.fmu with its ``tether<j>_...`` parameters, the electronics designed for and
calibrated on that device's reduced-order model. ``res["imperfect"]`` holds per axis
(``"rate_2"``, ``"rate_3"``) ``quadrature_rad_s_measured/predicted`` (zero-rate
``quadrature_<k>_est``),
``cross_axis_ratio_measured/predicted`` (change of the other axis' estimate per unit rate step),
``bias_rad_s_measured/predicted`` (zero-rate in-phase output), ``scale_factor_measured/predicted``
and their ``*_error_relative``, the python-control prediction
(:func:`reduced_order.analysis.sense_chain.imperfect_sense_prediction`) and the
:func:`reduced_order.analysis.coupled.analyse` figures; the checks ``imperfect_quadrature.<axis>``
and
``imperfect_cross_axis.<axis>`` require 10 % agreement. Files: ``closed_loop_imperfect.csv``,
``imperfect.png``.

GyroSensor (FMU backend): beside each symmetric run, GyroSensor.fmu (the baseband
sensor, exact for any step; here 1e-4 s) runs the same rate profile with the same electronics
(:func:`system_examples.sensor_study.sensor_beside`): ``res["sensor"]`` holds the largest
difference of the rate estimates (outside the tilt's angular-acceleration ring after each step),
its scale factor and bandwidth next to the carrier loop's, and the Allan deviation of a 200 s
noisy record at 10 ms against the python-control prediction
(:func:`system_examples.noise_study.sensor_noise`); checks ``sensor_*``, plot ``sensor.png``.

Geometric nonlinearity: ``run_demo(geometric_nonlinearity=True)`` (``gyro-fmu demo
--geometric-nonlinearity``) puts the tethers' stretching into MemsGyro.fmu and GyroSensor.fmu
(their ``geometric_nonlinearity``) and designs the electronics at the operating point of the
drive amplitude (:func:`reduced_order.analysis.loops.design_electronics` with ``nonlinearity``:
``f_center = f_D(a)``, the calibration with the stretching, the loops on the mechanics there),
for the symmetric and the imperfect runs; the checks then hold at the operating point (the PLL
locks to ``f_D(a)``, the scale factor is 1). The results record ``geometric_nonlinearity`` and
the ``operating_point`` (:class:`reduced_order.models.operating_point.OperatingPoint`); the
native GyroSensor.fmu is compared with the option as without it.

Native GyroSensor (FMU backend, when a C compiler is installed): the demo builds the
native GyroSensor.fmu of its device (steps in C, no Python at run time;
:mod:`fmu_src.native_build`) into ``<out>/native-fmus`` and runs it beside the Python
GyroSensor.fmu on the same runs, noise off: ``res["sensor"]["native"]`` holds the largest
difference of every output relative to its full scale, check ``sensor_native.<mode>``
(:data:`CRITERIA`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.physics.design import Design

from .closed_loop import SimResult
from .experiment import (
    DEFAULT_PERTURBATIONS,
    IMPERFECT_EXPERIMENT,
    MODES,
    Experiment,
    design_model,
    design_or_paper,
    fmu_paths,
    imperfect_setup,
    run_experiment,
)
from .jsonio import json_text, write_atomic
from .loop_analysis import true_amplitude
from .noise_study import sensor_noise
from .quadrature_study import ZERO_RATE_FLOOR, compare_quadrature_control
from .report import write_imperfect_plot, write_plots, write_sensor_plot
from .results import Check, DemoResult
from .sensor_study import SENSOR_OUTPUT_NAMES, sensor_beside

__all__ = ["CRITERIA", "NATIVE_DIR_NAME", "ensure_fmus", "ensure_native_sensor", "run_demo"]

#: the acceptance criteria: name -> (description, limit)
CRITERIA = {
    "pll_lock": ("|f_lock / f_drive - 1|", 5e-4),
    "amplitude": ("|a / a_set - 1|", 0.01),
    "settling_time": ("|t_s / t_s,pred - 1|", 0.20),
    "scale_factor": ("|SF / SF_pred - 1|", 0.01),
    "cross_axis": ("|cross-axis output / step|", 0.01),
    # the symmetric device has no quadrature or coupling source: its zero-rate output is zero
    # by construction, so this is a symmetry check of the co-simulation (signs, wiring, timing),
    # not a bias measurement (the imperfect device's zero-rate output is compared with its
    # prediction in res["imperfect"])
    "zero_rate_symmetry": ("|zero-rate output / step| (symmetry check)", 0.001),
    "bandwidth": ("|BW / BW_pred - 1|", 0.10),
    "imperfect_quadrature": ("|Q / Q_pred - 1| (imperfect device, zero rate)", 0.10),
    "imperfect_cross_axis": ("|cross-axis / cross-axis_pred - 1| (imperfect device)", 0.10),
    # quadrature control on the imperfect device
    "imperfect_qc_quadrature": ("|Q_controlled / Q_uncompensated|", 0.01),
    "imperfect_qc_bias": ("|bias - bias_pred| / max(|bias_pred|, "
                          f"{10 * ZERO_RATE_FLOOR:g} rad/s) (controlled)", 0.10),
    "imperfect_qc_torque": ("peak quadrature torque / qc_torque_limit (< 1: no saturation)", 1.0),
    "sensor_rate_error": ("max |GyroSensor - carrier loop| / step", 0.01),
    "sensor_scale_factor": ("|SF_GyroSensor / SF_carrier - 1|", 1e-3),
    "sensor_bandwidth": ("|BW_GyroSensor / BW_carrier - 1|", 0.05),
    "sensor_arw": ("|ARW_GyroSensor / ARW_pred - 1| (long tau)", 0.15),
    "sensor_native": ("max |native - Python GyroSensor| / full scale (noise off)", 1e-9),
}
#: the folder (in the demo's output folder) of the native GyroSensor.fmu of the demo's device
NATIVE_DIR_NAME = "native-fmus"
#: GyroSensor's noisy record in the demo [s] (at 10 ms: about a second of wall time)
SENSOR_RECORD_S = 200.0


def ensure_fmus(fmu_dir: str | os.PathLike, rebuild: bool = False, log=None) -> dict[str, Path]:
    """Build the project's FMUs into ``fmu_dir`` unless they are there and current.

    Current: built from the sources as they are now
    (:func:`fmu_src.build.fmus_are_current`). FMUs built from other sources are rebuilt, with a
    status line saying so; in a folder that cannot be written they are used as they are, with a
    status line saying that.

    Parameters
    ----------
    fmu_dir : str or Path
        Folder of the FMUs (created).
    rebuild : bool
        Build even if the FMUs are current.
    log : callable, optional
        ``log(message)`` for the status lines.

    Returns
    -------
    dict of str to Path
        The FMU files by role (``plant``, ``sensor``, ``drive``, ``sense``).
    """
    from fmu_src.build import build_all, fmus_are_current

    say = log or (lambda message: None)
    folder = Path(fmu_dir)
    paths = fmu_paths(folder)
    present = all(p.is_file() for p in paths.values())
    if present and not rebuild and not fmus_are_current(folder):
        if os.access(folder, os.W_OK | os.X_OK):
            say(f"the FMUs in {folder} were built from other sources: rebuilding them")
            rebuild = True
        else:
            say(f"the FMUs in {folder} were built from other sources, and the folder cannot be "
                "written: using them as they are")
    if rebuild or not present:
        say(f"building the FMUs into {folder} ...")
        build_all(folder, log=say)
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        raise RuntimeError(f"FMU build did not produce {missing}")
    return paths


def ensure_native_sensor(native_dir: str | os.PathLike, design: Design, log=None
                         ) -> Path | None:
    """Build the native GyroSensor.fmu of ``design`` (its steps in C) into ``native_dir``.

    Returns None, with a status line, when there is no C compiler
    (:func:`fmu_src.runtime.c_compiler`): the demo then runs the Python FMUs only.

    Parameters
    ----------
    native_dir : str or Path
        Folder of the FMU (created).
    design : Design
        The demo's device.
    log : callable, optional
        ``log(message)`` for the status lines.
    """
    from fmu_src.native_build import build_native_fmu, native_spec, native_values
    from fmu_src.runtime import c_compiler

    say = log or (lambda message: None)
    try:
        c_compiler()
    except RuntimeError as exc:
        say(f"the native GyroSensor.fmu is not built: {exc}")
        return None
    say(f"building the native GyroSensor.fmu into {native_dir} ...")
    spec = native_spec("GyroSensor")
    return build_native_fmu(spec, native_dir, native_values(spec, design=design),
                            windows=False)


def _native_sensor_summary(runs: dict[str, SimResult], analyses: dict[str, dict],
                           sensor_runs: dict[str, SimResult], native_fmu: Path,
                           experiment: Experiment, model, design: Design
                           ) -> tuple[dict, dict[str, Check]]:
    """(``res["sensor"]["native"]``, checks): the native GyroSensor.fmu beside the Python one,
    on the same runs, noise off."""
    out: dict[str, Any] = {"fmu": str(native_fmu), "modes": {}}
    checks = {}
    for mode, run in runs.items():
        native, figures = sensor_beside(run, analyses[mode]["parameters"], native_fmu, model,
                                        experiment.settle_s, experiment.lock_window_s,
                                        design=design)
        python = sensor_runs[mode]
        worst = max(float(np.max(np.abs(native.data[k] - python.data[k])))
                    / max(float(np.max(np.abs(python.data[k]))), 1e-300)
                    for k in SENSOR_OUTPUT_NAMES)
        out["modes"][mode] = {"max_difference_relative": worst,
                              "step_us": 1e6 * figures["step_s"]
                              / figures["speed_sim_s_per_wall_s"]}
        checks[f"sensor_native.{mode}"] = _check(worst, CRITERIA["sensor_native"][1])
    return out, checks


def _check(value: float, limit: float) -> Check:
    return Check(float(value), limit)


def _per_mode(analyses: dict[str, dict], key: str, pred_key: str | None = None) -> dict:
    out = {}
    for mode, an in analyses.items():
        if pred_key is None:
            out[mode] = {ax: v[key] for ax, v in an["axes"].items()}
        else:
            out[mode] = {ax: an["predictions"]["axes"][ax][pred_key] for ax in an["axes"]}
    return out


def _summary(analyses: dict[str, dict], design, experiment: Experiment
             ) -> tuple[dict, dict[str, Check], dict, dict, dict]:
    """(figures, checks, designs, runs, runtime) of the symmetric runs."""
    first = analyses[next(iter(analyses))]
    d = first["drive"]
    res: dict[str, Any] = {
        "f_drive_hz": d["f_drive_hz"],
        # the tilt of the model the electronics are designed for; below the drive (a negative
        # split) the sense loops' gains are negative
        "f_tilt_hz": float(design.model.natural_frequencies_hz[1]),
        "mode_split_hz": float(design.model.natural_frequencies_hz[1]
                               - design.model.natural_frequencies_hz[0]),
        "drive_frequency_hz": d["drive_frequency_hz"],
        "lock_error_relative": d["lock_error_relative"],
        "lock_time_s": d["lock_time_s"],
        "lock_time_predicted_s": first["predictions"]["lock_time_s"],
        "amplitude_setpoint_rad": d["amplitude_setpoint_rad"],
        "drive_amplitude_rad": d["drive_amplitude_rad"],
        "amplitude_error_relative": d["amplitude_error_relative"],
        "settling_time_s": d["settling_time_s"],
        "settling_time_predicted_s": first["predictions"]["settling_time_s"],
        "scale_factor_measured": _per_mode(analyses, "scale_factor_measured"),
        "scale_factor_predicted": _per_mode(analyses, "scale_factor_measured", "scale_factor"),
        "cross_axis_ratio": _per_mode(analyses, "cross_axis_ratio"),
        "bias_rad_s": _per_mode(analyses, "bias_rad_s"),
        "bandwidth_hz_measured": _per_mode(analyses, "bandwidth_hz_measured"),
        "bandwidth_hz_predicted": _per_mode(analyses, "bandwidth_hz_measured", "bandwidth_hz"),
        "quadrature_rad_s": _per_mode(analyses, "quadrature_rad_s"),
        "mechanical_scale_factor_measured": {
            ax: v["mechanical_scale_factor_measured"]
            for ax, v in analyses.get("open_loop", {"axes": {}})["axes"].items()},
        "mechanical_scale_factor_predicted":
            design.sense_filter.predictions["mechanical_scale_factor"],
        "rate_step_rad_s": experiment.rate_step,
    }
    checks: dict[str, Any] = {
        "pll_lock": _check(res["lock_error_relative"], CRITERIA["pll_lock"][1]),
        "amplitude": _check(res["amplitude_error_relative"], CRITERIA["amplitude"][1]),
        "settling_time": _check(res["settling_time_s"] / res["settling_time_predicted_s"] - 1.0,
                                CRITERIA["settling_time"][1]),
    }
    for mode, an in analyses.items():
        for ax, v in an["axes"].items():
            p = an["predictions"]["axes"][ax]
            tag = f"{mode}.{ax}"
            checks[f"scale_factor.{tag}"] = _check(
                v["scale_factor_measured"] / p["scale_factor"] - 1.0, CRITERIA["scale_factor"][1])
            checks[f"cross_axis.{tag}"] = _check(v["cross_axis_ratio"], CRITERIA["cross_axis"][1])
            checks[f"zero_rate_symmetry.{tag}"] = _check(v["bias_ratio"],
                                                         CRITERIA["zero_rate_symmetry"][1])
            checks[f"bandwidth.{tag}"] = _check(
                v["bandwidth_hz_measured"] / p["bandwidth_hz"] - 1.0, CRITERIA["bandwidth"][1])
    designs = {
        "pll": design.pll.to_dict(), "agc": design.agc.to_dict(),
        "sense_lpf": design.sense_filter.to_dict(),
        "force_rebalance": {**design.force_rebalance.to_dict(),
                            "axes": design.sense_predictions("force_rebalance")},
        "drive_lpf": {"order": design.drive_lpf[0], "cutoff_hz": design.drive_lpf[1]},
    }
    runs = {mode: {k: v for k, v in an.items() if k != "predictions"}
            for mode, an in analyses.items()}
    runtime = {mode: _runtime(an) for mode, an in analyses.items()}
    return res, checks, designs, runs, runtime


def _runtime(an: dict[str, Any]) -> dict[str, float]:
    """Wall time and speed of one run (its :func:`~system_examples.loop_analysis.analyse`)."""
    return {"wall_s": an["wall_time_s"], "steps": an["steps"],
            "simulated_s": an["simulated_time_s"],
            "speed_sim_s_per_wall_s": an["speed_sim_s_per_wall_s"],
            "us_per_step": 1e6 * an["wall_time_s"] / an["steps"]}


def _imperfect_summary(an: dict[str, Any], experiment: Experiment) -> tuple[dict, dict]:
    """(``res["imperfect"]``, checks) of the open-loop run of the imperfect device."""
    cmp_ = an["imperfect"]
    pred = an["predictions"]["imperfect"]
    axes = cmp_["axes"]
    keys = ("quadrature_rad_s", "cross_axis_ratio", "bias_rad_s", "scale_factor")
    out: dict[str, Any] = {**an["device"]}
    for k in keys:
        for suffix in ("measured", "predicted", "error_relative"):
            out[f"{k}_{suffix}"] = {ax: v[f"{k}_{suffix}"] for ax, v in axes.items()
                                    if f"{k}_{suffix}" in v}
    out["quadrature_change_measured"] = {ax: v["quadrature_change_measured"]
                                         for ax, v in axes.items()}
    out["quadrature_change_predicted"] = {ax: v["quadrature_change_predicted"]
                                          for ax, v in axes.items()}
    out["analyse"] = {**(pred.imperfect_analyse.to_dict() if pred.imperfect_analyse else {}),
                      "quadrature_rad_s_per_axis": {ax: v.get("quadrature_analyse_rad_s")
                                                    for ax, v in axes.items()},
                      "cross_axis_per_axis": {ax: v.get("cross_axis_analyse")
                                              for ax, v in axes.items()}}
    out["prediction"] = pred.to_dict()
    out["lock_frequency_hz_measured"] = cmp_["lock_frequency_hz_measured"]
    out["lock_frequency_hz_predicted"] = cmp_["lock_frequency_hz_predicted"]
    out["scale_factor_calibration"] = cmp_["scale_factor_calibration"]
    out["mode"] = "open_loop"
    out["experiment"] = asdict(experiment)
    out["drive"] = an["drive"]
    checks = {}
    for ax, v in axes.items():
        checks[f"imperfect_quadrature.{ax}"] = _check(v["quadrature_rad_s_error_relative"],
                                                      CRITERIA["imperfect_quadrature"][1])
        checks[f"imperfect_cross_axis.{ax}"] = _check(v["cross_axis_ratio_error_relative"],
                                                      CRITERIA["imperfect_cross_axis"][1])
    return out, checks


def _sensor_summary(runs: dict[str, SimResult], analyses: dict[str, dict], sensor_fmu: Path,
                    experiment: Experiment, model, loops, design: Design
                    ) -> tuple[dict, dict, dict[str, Check]]:
    """(``res["sensor"]``, the sensor runs, checks): GyroSensor.fmu beside the symmetric runs."""
    from reduced_order.constants import FLICKER_CORNER, PICKOFF_NOISE, ROOM_TEMPERATURE
    from reduced_order.models.sensor import SensorNoise

    out: dict[str, Any] = {"modes": {}}
    sensor_runs = {}
    checks = {}
    for mode, run in runs.items():
        an = analyses[mode]
        sensor_runs[mode], cmp_ = sensor_beside(run, an["parameters"], sensor_fmu, model,
                                                experiment.settle_s, experiment.lock_window_s,
                                                design=design)
        out["modes"][mode] = cmp_
        out["step_s"] = cmp_["step_s"]
        checks[f"sensor_rate_error.{mode}"] = _check(
            max(cmp_["max_error_rad_s"].values()) / experiment.rate_step,
            CRITERIA["sensor_rate_error"][1])
        for ax, v in an["axes"].items():
            s = cmp_["axes"][ax]
            checks[f"sensor_scale_factor.{mode}.{ax}"] = _check(
                s["scale_factor_measured"] / v["scale_factor_measured"] - 1.0,
                CRITERIA["sensor_scale_factor"][1])
            checks[f"sensor_bandwidth.{mode}.{ax}"] = _check(
                s["bandwidth_hz_measured"] / v["bandwidth_hz_measured"] - 1.0,
                CRITERIA["sensor_bandwidth"][1])
    noise = SensorNoise(ROOM_TEMPERATURE, PICKOFF_NOISE, FLICKER_CORNER)
    record = sensor_noise(design, sensor_fmu, noise, seconds=SENSOR_RECORD_S,
                          loops=loops)
    out["noise"] = record.to_dict()
    arw = record.arw_deg_rt_h
    checks["sensor_arw"] = _check(arw["simulated"] / arw["predicted"] - 1.0,
                                  CRITERIA["sensor_arw"][1])
    return out, sensor_runs, checks


def _design_source(device: Design, preset_name: str | None,
                   overrides: dict[str, float] | None) -> dict[str, Any]:
    """``{"preset", "overrides"}`` of the results: how the demo's design was given (as given,
    or else as preset ``paper`` with the fields that differ from it; ``preset`` None if those
    do not make the design)."""
    from reduced_order import preset

    if preset_name is not None:
        return {"preset": preset_name, "overrides": dict(overrides or {})}
    paper = preset("paper")
    base = paper.parameter_values()
    changed = {k: v for k, v in device.parameter_values().items() if base.get(k) != v}
    try:
        same = (paper.replace(**changed) if changed else paper) == device
    except ValueError:
        same = False
    return {"preset": "paper" if same else None, "overrides": changed}


def run_demo(out_dir: str | os.PathLike = "out/demo", *, backend: str = "fmu",
             fmu_dir: str | os.PathLike | None = None, experiment: Experiment | None = None,
             modes=MODES, progress: bool = True, plots: bool = True, csv_every: int = 8,
             log=None, perturbations=DEFAULT_PERTURBATIONS,
             imperfect_experiment: Experiment | None = None, rebuild: bool = False,
             design: Design | None = None, preset_name: str | None = None,
             overrides: dict[str, float] | None = None,
             geometric_nonlinearity: bool = False) -> DemoResult:
    """Run the demo and write its files (see the module docstring).

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    backend : str
        ``"fmu"`` (default) or ``"python"`` (same electronics and plant code in-process).
    fmu_dir : path, optional
        Folder of the FMUs (default ``out_dir/fmus``); built there if missing or built from
        other sources (:func:`ensure_fmus`).
    experiment : Experiment, optional
    modes : sequence of str
        Sense modes to run.
    progress : bool
        Progress bar on stderr.
    plots : bool
        Write the PNG plots.
    csv_every : int
        Decimation of the CSV time series.
    log : callable, optional
        ``log(message)`` for status lines (default: stderr when ``progress``).
    perturbations : sequence of str or of 4 TetherDeviation, optional
        Tether deviations of the imperfect device run in open loop after the symmetric runs
        (:func:`~system_examples.experiment.imperfect_setup`); empty or ``None`` skips it.
    imperfect_experiment : Experiment, optional
        Timing of the imperfect run (default
        :data:`~system_examples.experiment.IMPERFECT_EXPERIMENT`, with ``steps_per_period``,
        ``rate_step`` and ``nco_offset`` of ``experiment`` when that is given).
    rebuild : bool
        Build the FMUs even if they are current.
    design : Design, optional
        The device (default: preset ``paper``): MemsGyro.fmu, GyroSensor.fmu and the python
        backend get its design fields, the electronics are designed for it
        (:func:`~system_examples.experiment.design_model`), and the imperfect device's
        deviations apply to it.
    preset_name, overrides : optional
        How ``design`` was given (``--preset``, ``--set``), recorded as ``"preset"`` and
        ``"overrides"`` in the results (default: preset ``"paper"`` and, as overrides, the
        design's fields that differ from it).
    geometric_nonlinearity : bool
        The tethers' stretching in the plant and GyroSensor, the electronics at its operating
        point (module docstring).

    Returns
    -------
    DemoResult
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp = experiment or Experiment()
    if log is None and progress:
        log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    if backend == "fmu":
        fmu_dir = Path(fmu_dir) if fmu_dir is not None else out / "fmus"
        ensure_fmus(fmu_dir, rebuild=rebuild, log=log)
    device = design_or_paper(design)
    source = _design_source(device, preset_name, overrides)
    geometric = bool(geometric_nonlinearity)
    _, loops = design_model(device, exp.steps_per_period, geometric)
    model = loops.model  # at the operating point with the stretching (the lock frequency)
    runs: dict[str, SimResult] = {}
    analyses: dict[str, dict] = {}
    for mode in modes:
        r, an = run_experiment(mode, backend, exp, fmu_dir=fmu_dir, progress=progress,
                               design=device, geometric_nonlinearity=geometric)
        runs[mode], analyses[mode] = r, an
    res, checks, designs, summaries, runtime = _summary(analyses, loops, exp)
    res = {**source, "geometric_nonlinearity": geometric, **res}
    if loops.operating_point is not None:
        res["operating_point"] = loops.operating_point.to_dict()
    sensor, sensor_runs = None, {}
    if backend == "fmu":
        sensor, sensor_runs, schecks = _sensor_summary(
            runs, analyses, fmu_paths(fmu_dir)["sensor"], exp, model, loops, device)
        checks.update(schecks)
        native = ensure_native_sensor(out / NATIVE_DIR_NAME, device, log)
        if native is not None:
            sensor["native"], nchecks = _native_sensor_summary(runs, analyses, sensor_runs,
                                                               native, exp, model, device)
            checks.update(nchecks)
    imperfect = None
    imp_run = None
    if perturbations:
        if imperfect_experiment is not None:
            iexp = imperfect_experiment
        elif experiment is not None:
            iexp = dataclasses.replace(IMPERFECT_EXPERIMENT, steps_per_period=exp.steps_per_period,
                                       rate_step=exp.rate_step, nco_offset=exp.nco_offset)
        else:
            iexp = IMPERFECT_EXPERIMENT
        setup = imperfect_setup(perturbations, iexp.steps_per_period, device, geometric)
        imp_run, ian = run_experiment("open_loop", backend, iexp, fmu_dir=fmu_dir,
                                      progress=progress, imperfect=setup, label="imperfect")
        imperfect, ichecks = _imperfect_summary(ian, iexp)
        checks.update(ichecks)
        qc = compare_quadrature_control(setup, iexp, backend, fmu_dir, progress, without=ian)
        imperfect["quadrature_control"] = qc
        for ax, v in qc["axes"].items():
            checks[f"imperfect_qc_quadrature.{ax}"] = _check(
                v["quadrature_residual_relative"], CRITERIA["imperfect_qc_quadrature"][1])
            checks[f"imperfect_qc_bias.{ax}"] = _check(v["bias_error_relative"],
                                                       CRITERIA["imperfect_qc_bias"][1])
            checks[f"imperfect_qc_torque.{ax}"] = _check(
                v["torque_N_m_measured"] / qc["torque_limit_N_m"],
                CRITERIA["imperfect_qc_torque"][1])
        runtime["imperfect_open_loop"] = _runtime(ian)
    files = {"csv": [], "png": []}
    cols = [c for c in runs[next(iter(runs))].data]
    for mode, r in runs.items():
        p = out / f"closed_loop_{mode}.csv"
        amp = true_amplitude(r, res["f_drive_hz"])
        r.data["drive_amplitude"] = amp
        write_atomic(p, lambda tmp, r=r: r.to_csv(tmp, every=csv_every,
                                                  columns=cols + ["drive_amplitude"]))
        files["csv"].append(str(p))
    if imp_run is not None:
        p = out / "closed_loop_imperfect.csv"
        imp_run.data["drive_amplitude"] = true_amplitude(imp_run, imperfect["f_drive_hz"])
        write_atomic(p, lambda tmp: imp_run.to_csv(tmp, every=csv_every,
                                                   columns=cols + ["drive_amplitude"]))
        files["csv"].append(str(p))
    files["json"] = str(out / "results.json")
    result = DemoResult(figures=res, checks=checks, designs=designs, runs=summaries,
                        runtime=runtime, experiment=exp, backend=backend, imperfect=imperfect,
                        files=files, total_wall_s=math.nan, sensor=sensor)
    if plots:
        files["png"] = [str(p) for p in write_plots(runs, result, out, design=device)]
        if imp_run is not None:
            files["png"].append(str(write_imperfect_plot(imp_run, result, out)))
        if sensor is not None:
            files["png"].append(str(write_sensor_plot(runs, sensor_runs, result, out)))
    result = dataclasses.replace(result, total_wall_s=time.perf_counter() - t0)
    text = json_text(result, indent=1)
    write_atomic(out / "results.json", lambda tmp: Path(tmp).write_text(text))
    return result

