"""GyroSensor.fmu on a rate profile, and beside the carrier-level loop.

:func:`run_sensor` steps GyroSensor.fmu through fmpy with the profile's rates held over each
step. :func:`compare_with_carrier_loop` runs the carrier-level three-FMU loop and GyroSensor.fmu
on the same rate profile, :data:`COMPARISON_PROFILE`: steps of 1 rad/s on E2 (30 ms) and E3
(55 ms), then ramps and a sine on both axes up to 120 ms. The carrier loop starts unlocked (the
NCO detuned as in the demo) and GyroSensor locked, so the comparison starts 5 ms after the
first step; GyroSensor's drive phase is set to the carrier loop's NCO phase
(:func:`carrier_drive_phase`), so the tilt ring that each rate step kicks (the die's angular
acceleration) has the same phase in both. The scale factor, cross-axis, quadrature
and bandwidth of both come from the same step analysis
(:func:`system_examples.loop_analysis.step_figures`) of the step part. The GyroSensor gets the
device and the electronics parameters the carrier-level run used.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.models.modal_model import ModalModel, communication_step
from reduced_order.models.sensor import gyro_sensor_parameters, lock_frequency
from reduced_order.physics.design import Design
from reduced_order.results import Result
from reduced_order.signals import GYRO_SENSOR_OUTPUTS, RATES, names

from .closed_loop import ClosedLoop, SimResult
from .experiment import IMPERFECT_EXPERIMENT, ImperfectSetup, _units, design_model
from .loop_analysis import step_figures
from .profiles import Ramp, RateProfile, Sine, Step
from .units import FmuUnit

__all__ = ["SENSOR_OUTPUT_NAMES", "COMPARISON_PROFILE", "COMPARISON_STEPS_END_S",
           "COMPARISON_MARGIN_S", "run_sensor", "carrier_drive_phase", "sensor_parameters",
           "SensorComparison", "rate_errors", "sensor_beside", "compare_with_carrier_loop"]

SENSOR_OUTPUT_NAMES = names(GYRO_SENSOR_OUTPUTS)
_EXP = IMPERFECT_EXPERIMENT  # steps at 30 and 55 ms: the carrier loop's PLL phase has settled
#: the step part ends here; ramps and a sine follow up to the profile's end [s]
COMPARISON_STEPS_END_S = _EXP.t_end
#: the profile of the comparison (rad/s, s)
COMPARISON_PROFILE = RateProfile([
    Step(2, _EXP.t_first, _EXP.rate_step), Step(3, _EXP.t_second, _EXP.rate_step),
    Ramp(2, 0.080, 0.095, -0.5), Ramp(3, 0.085, 0.100, 0.8),
    Sine(2, 0.3, 60.0, 0.100), Sine(3, 0.2, 35.0, 0.095),
])
COMPARISON_END_S = 0.120
#: the comparison of the time series starts this long after the first step [s]
COMPARISON_MARGIN_S = 0.005


def run_sensor(fmu_path: str | os.PathLike, profile: RateProfile, t_end: float, step: float,
               parameters: dict[str, float] | None = None, instance_name: str = "sensor"
               ) -> SimResult:
    """Run GyroSensor.fmu on a rate profile with a fixed communication step.

    Parameters
    ----------
    fmu_path : path
        GyroSensor.fmu.
    profile : RateProfile
        The die rate [rad/s], sampled at each communication point and held over the step.
    t_end : float
        End time [s].
    step : float
        Communication step [s].
    parameters : dict, optional
        FMU parameters to set.
    instance_name : str
        FMI instance name.

    Returns
    -------
    SimResult
        The rates and the outputs at every communication point (the first at t = 0).
    """
    n = int(round(t_end / step))
    if not (n >= 1 and abs(n * step - t_end) <= 1e-9 * t_end):
        raise ValueError(f"t_end ({t_end!r} s) must be a whole number of steps ({step!r} s)")
    unit = FmuUnit(fmu_path, names(RATES), SENSOR_OUTPUT_NAMES, parameters=parameters,
                   instance_name=instance_name)
    time_ = np.arange(n + 1) * step
    rates = np.array([profile.rates(t) for t in time_])
    out = np.empty((n + 1, len(SENSOR_OUTPUT_NAMES)))
    try:
        out[0] = unit.get_outputs()
        t0 = time.perf_counter()
        for k in range(n):
            unit.set_inputs(rates[k])
            unit.do_step(time_[k], step)
            out[k + 1] = unit.get_outputs()
        wall = time.perf_counter() - t0
    finally:
        unit.close()
    data = {name: rates[:, i] for i, name in enumerate(names(RATES))}
    data.update({name: out[:, i] for i, name in enumerate(SENSOR_OUTPUT_NAMES)})
    return SimResult(time_, data, step, wall, {"profile": profile})


def carrier_drive_phase(carrier: SimResult, t: float, carrier_frequency: float) -> float:
    """The drive phase at t = 0 that puts GyroSensor's drive (at its lock frequency) in phase
    with a carrier-level run's NCO at the time ``t`` [rad].

    Parameters
    ----------
    carrier : SimResult
        The carrier-level run (``ref_cos``, ``ref_sin``).
    t : float
        A time after lock [s], e.g. the first rate step.
    carrier_frequency : float
        GyroSensor's drive circular frequency [rad/s]
        (:func:`reduced_order.models.sensor.lock_frequency` of the device).
    """
    k = int(np.searchsorted(carrier.time, t))
    phi = math.atan2(carrier["ref_sin"][k], carrier["ref_cos"][k])
    return math.remainder(phi - carrier_frequency * carrier.time[k], 2.0 * math.pi)


def sensor_parameters(used: dict[str, dict[str, float]],
                      imperfect: ImperfectSetup | None = None,
                      drive_phase: float = 0.0, design: Design | None = None
                      ) -> dict[str, float]:
    """GyroSensor.fmu parameters for the device and electronics of a carrier-level run.

    Parameters
    ----------
    used : dict
        ``{"drive": {...}, "sense": {...}}``: the electronics FMUs' parameters of the run
        (GyroSensor's of them: :func:`~reduced_order.models.sensor.gyro_sensor_parameters`).
    imperfect : ImperfectSetup, optional
        The imperfect device (its nominal design's fields and its tether deviations).
    drive_phase : float
        GyroSensor's drive phase at t = 0 [rad] (:func:`carrier_drive_phase`).
    design : Design, optional
        The symmetric device's design fields (without ``imperfect``; default: the FMU's
        defaults, preset ``paper``).
    """
    if imperfect is not None:
        device = imperfect.plant_parameters()
    else:
        device = design.parameter_values() if design is not None else {}
    return {
        "drive_phase": drive_phase,
        **device,
        **gyro_sensor_parameters(used["drive"], used["sense"]),
        "noise_enabled": False,
    }


@dataclass(frozen=True)
class SensorComparison(Result):
    """GyroSensor.fmu against the carrier-level loop on :data:`COMPARISON_PROFILE`.

    Attributes
    ----------
    mode : str
        ``"open_loop"`` or ``"force_rebalance"``.
    device : str
        ``"symmetric"`` or ``"imperfect"``.
    max_error_rad_s : dict of str to float
        Largest difference of ``rate_2_est`` and ``rate_3_est`` from 5 ms after the first step
        on [rad/s].
    rate_step_rad_s : float
        The step size [rad/s].
    carrier, sensor : dict
        :func:`~system_examples.loop_analysis.step_figures` of each (per axis).
    quadrature_rad_s : dict
        Zero-rate quadrature outputs ``{"carrier": {...}, "sensor": {...}}`` [rad/s].
    speed_sim_s_per_wall_s : dict of str to float
        ``carrier`` and ``sensor`` [1].
    """

    mode: str
    device: str
    max_error_rad_s: dict[str, float]
    rate_step_rad_s: float
    carrier: dict[str, dict[str, Any]]
    sensor: dict[str, dict[str, Any]]
    quadrature_rad_s: dict[str, dict[str, float]]
    speed_sim_s_per_wall_s: dict[str, float]


def rate_errors(carrier: SimResult, sensor: SimResult, profile: RateProfile
                ) -> dict[str, float]:
    """Largest difference of the rate estimates of a carrier-level run and a GyroSensor run of
    the same profile, from :data:`COMPARISON_MARGIN_S` after the first step on [rad/s].

    Parameters
    ----------
    carrier, sensor : SimResult
        The two runs (the sensor's outputs are interpolated to the carrier's points).
    profile : RateProfile
        Their rate profile (with steps).
    """
    t = carrier.time
    late = (t >= profile.steps()[0].t0 + COMPARISON_MARGIN_S) & (t <= sensor.time[-1])
    return {k: float(np.max(np.abs(carrier[k][late] - np.interp(t[late], sensor.time, sensor[k]))))
            for k in ("rate_2_est", "rate_3_est")}


def sensor_beside(carrier: SimResult, used: dict[str, dict[str, float]],
                  sensor_fmu: str | os.PathLike, model: ModalModel, settle_s: float,
                  lock_window_s: float, imperfect: ImperfectSetup | None = None,
                  design: Design | None = None) -> tuple[SimResult, dict[str, Any]]:
    """Run GyroSensor.fmu on the profile of a carrier-level run, with its device and electronics.

    GyroSensor takes the run's communication step, so that a rate step falls on the same
    instant, and so at the same drive phase, in both (it is exact for any step).

    Parameters
    ----------
    carrier : SimResult
        The carrier-level run (``meta["profile"]`` its rate profile, with steps).
    used : dict
        Its electronics parameters (``{"drive": ..., "sense": ...}``).
    sensor_fmu : path
        GyroSensor.fmu.
    model : ModalModel
        The device (its lock frequency aligns the drive phases, :func:`carrier_drive_phase`).
    settle_s, lock_window_s : float
        The step analysis windows of the run [s] (:func:`step_figures`).
    imperfect : ImperfectSetup, optional
        The imperfect device of the run.
    design : Design, optional
        The symmetric device of the run (its design fields; :func:`sensor_parameters`).

    Returns
    -------
    (SimResult, dict)
        The sensor's run, and ``{"max_error_rad_s", "axes", "step_s",
        "speed_sim_s_per_wall_s"}``.
    """
    profile = carrier.meta["profile"]
    step = carrier.step
    t_end = (len(carrier.time) - 1) * step
    fr = bool(used["sense"]["force_rebalance"])
    phase = carrier_drive_phase(carrier, profile.steps()[0].t0, lock_frequency(model, fr))
    sensor = run_sensor(sensor_fmu, profile, t_end, step,
                        sensor_parameters(used, imperfect, phase, design))
    axes = step_figures(sensor.time, sensor.data, profile.steps(), settle_s, lock_window_s)
    for figures in axes.values():
        figures.pop("window_s")
    return sensor, {"max_error_rad_s": rate_errors(carrier, sensor, profile), "axes": axes,
                    "step_s": step, "speed_sim_s_per_wall_s": sensor.speed}


def _zero_rate(result: SimResult, keys: tuple[str, ...]) -> dict[str, float]:
    t = result.time
    sel = (t >= _EXP.t_first - _EXP.lock_window_s) & (t < _EXP.t_first)
    return {k: float(np.mean(result[k][sel])) for k in keys}


def compare_with_carrier_loop(fmu_dir: str | os.PathLike, mode: str = "open_loop",
                              imperfect: ImperfectSetup | None = None,
                              design: Design | None = None) -> SensorComparison:
    """Run the carrier-level loop and GyroSensor.fmu on :data:`COMPARISON_PROFILE`.

    Parameters
    ----------
    fmu_dir : path
        Folder with every project FMU.
    mode : str
        ``"open_loop"`` or ``"force_rebalance"``.
    imperfect : ImperfectSetup, optional
        An imperfect device (:func:`system_examples.experiment.imperfect_setup`), with
        electronics designed for it; default the symmetric device ``design``.
    design : Design, optional
        The symmetric device (default: preset ``paper``); ignored with ``imperfect`` (its
        nominal design is used).

    Returns
    -------
    SensorComparison
    """
    if imperfect is None:
        model, loops = design_model(design, _EXP.steps_per_period)
    else:
        model, loops = imperfect.model, imperfect.design
    plant, drive, sense, f_drive, used = _units("fmu", mode, _EXP, model, loops, fmu_dir,
                                                imperfect, device=design)
    try:
        h = communication_step(f_drive, _EXP.steps_per_period)
        carrier = ClosedLoop(plant, drive, sense, COMPARISON_PROFILE, h).run(
            COMPARISON_END_S, label="carrier")
        carrier.meta["profile"] = COMPARISON_PROFILE
    finally:
        for u in (sense, drive, plant):
            u.close()
    sensor = sensor_beside(carrier, used, Path(fmu_dir) / "GyroSensor.fmu", model,
                           _EXP.settle_s, _EXP.lock_window_s, imperfect, design)[0]
    # the sensor at the carrier loop's communication points (both hold the rates over a step:
    # interpolate the smooth filtered outputs linearly)
    err = rate_errors(carrier, sensor, COMPARISON_PROFILE)

    def steps_part(r: SimResult) -> dict[str, dict[str, Any]]:
        keep = r.time <= COMPARISON_STEPS_END_S
        axes = step_figures(r.time[keep], {k: v[keep] for k, v in r.data.items()},
                            COMPARISON_PROFILE.steps(), _EXP.settle_s, _EXP.lock_window_s)
        for figures in axes.values():
            figures.pop("window_s")
        return axes

    quad = ("quadrature_2_est", "quadrature_3_est", "rate_2_est", "rate_3_est")
    return SensorComparison(
        mode=mode, device="symmetric" if imperfect is None else "imperfect",
        max_error_rad_s=err, rate_step_rad_s=_EXP.rate_step,
        carrier=steps_part(carrier), sensor=steps_part(sensor),
        quadrature_rad_s={"carrier": _zero_rate(carrier, quad),
                          "sensor": _zero_rate(sensor, quad)},
        speed_sim_s_per_wall_s={"carrier": carrier.speed, "sensor": sensor.speed})

