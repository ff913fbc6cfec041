"""Benchmark: GyroSensor.fmu in a system simulator's loop, and the one-hour Allan deviation.

* Speed: simulated seconds per wall second of the set/doStep/get cycle through fmpy's
  ``FMU2Slave`` (the way a system simulator calls it) at a 1 ms step, noise on, the rates
  changing every step (target: at least 50).
* One hour at 10 ms (GyroSensor is exact for any step, so the long record is cheap): the Allan
  deviation of the delta angles with its IEEE Std 952 read-off (ARW) against the python-control
  prediction from the spectrum. The bias instability is the minimum of the predicted Allan
  deviation / 0.664 (at 5e3 s for the paper device); the simulated one is read the same way
  only from a record of at least 10 times that tau, so an hour gives ``None`` and a note.

Run: ``python benchmarks/gyro_sensor_speed.py [--seconds S] [--hour-step H] [--fmu-dir DIR]
[--json] [--out DIR] [--smoke]`` (``--out`` writes ``allan_hour.png``; ``--smoke``: one speed run
of 0.3 s and a 20 s record instead of the hour, a check that the benchmark runs).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmu_src.build import build_gyro_sensor
from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.noise_budget import (
    allan_deviation,
    angle_random_walk,
    deg_per_hour,
    deg_per_root_hour,
    simulated_bias_instability,
)
from reduced_order.analysis.sensor import (
    gyro_sensor,
    noise_budget,
    predicted_allan,
    predicted_bias_instability,
)
from reduced_order.constants import FLICKER_CORNER, PICKOFF_NOISE
from reduced_order.models.sensor import SensorNoise

OUTPUTS = ["rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est", "drive_amplitude",
           "angle_2_increment", "angle_3_increment"]


def _instance(path: Path):
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="sensor")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, [vr[k] for k in ("rate_1", "rate_2", "rate_3")], [vr[k] for k in OUTPUTS]


def speed(path: Path, seconds: float, h: float = 1e-3) -> float:
    """Simulated seconds per wall second at the step ``h``, rates changing every step."""
    fmu, vin, vout = _instance(path)
    n = int(round(seconds / h))
    rates = [[0.0, 0.5 * np.sin(0.01 * k), 0.2] for k in range(n)]
    t = 0.0
    t0 = time.perf_counter()
    for u in rates:
        fmu.setReal(vin, u)
        fmu.doStep(t, h)
        fmu.getReal(vout)
        t += h
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return seconds / wall


def hour(path: Path, h: float = 1e-2, seconds: float = 3600.0) -> dict:
    """The Allan deviation of an hour at zero rate, and its read-off against the prediction."""
    fmu, vin, vout = _instance(path)
    n = int(round(seconds / h))
    inc = np.empty(n)
    t0 = time.perf_counter()
    for k in range(n):
        fmu.doStep(k * h, h)
        inc[k] = fmu.getReal(vout[5:6])[0]
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    tau, adev = allan_deviation(inc / h, 1.0 / h)
    model = symmetric_modal_model(preset("paper"))
    noise = SensorNoise(pickoff_noise=PICKOFF_NOISE, flicker_corner=FLICKER_CORNER)
    sensor = gyro_sensor(model, noise=noise)
    budget = noise_budget(sensor, noise)
    predicted = predicted_allan(sensor, tau)
    minimum = predicted_bias_instability(sensor)
    simulated, note = simulated_bias_instability(tau, adev, seconds, minimum.tau_min_s)
    bias = {"simulated": None if simulated is None else deg_per_hour(simulated),
            "predicted": deg_per_hour(minimum.bias_instability)}
    if note is not None:
        bias["simulated_note"] = note
    return {
        "record_s": seconds, "step_s": h, "wall_s": wall,
        "arw_deg_rt_h": {"simulated": deg_per_root_hour(angle_random_walk(tau, adev, (0.1, 10.0))),
                         "predicted": deg_per_root_hour(budget.total_arw)},
        "bias_instability_deg_h": bias, "bias_instability_tau_s": minimum.tau_min_s,
        "largest_allan_ratio_deviation": float(np.max(np.abs(
            adev[tau <= 0.1 * seconds] / predicted[tau <= 0.1 * seconds] - 1.0))),
        "allan": {"tau_s": tau.tolist(), "adev_rad_s": adev.tolist(),
                  "predicted_rad_s": predicted.tolist()},
    }


def main() -> None:
    """Command line."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0,
                    help="simulated time of the speed run [s] (default 60)")
    ap.add_argument("--hour-step", type=float, default=1e-2,
                    help="step of the one-hour run [s] (default 0.01)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--out", help="write allan_hour.png into this folder")
    ap.add_argument("--fmu-dir", default=None,
                    help="folder with a built GyroSensor.fmu (default: build one in a temporary "
                         "folder)")
    ap.add_argument("--smoke", action="store_true",
                    help="tiny run (one speed run of 0.3 s, a 20 s record instead of the hour) "
                         "to check that the benchmark runs")
    args = ap.parse_args()
    runs_count, record_s = 3, 3600.0
    if args.smoke:
        args.seconds, runs_count, record_s = 0.3, 1, 20.0
    if not args.seconds > 0 or not args.hour_step > 0:
        ap.error("--seconds and --hour-step must be > 0")
    with tempfile.TemporaryDirectory() as tmp:
        if args.fmu_dir:
            path = Path(args.fmu_dir) / "GyroSensor.fmu"
            if not path.is_file():
                ap.error(f"no {path}")
        else:
            path = build_gyro_sensor(tmp)
        runs = [speed(path, args.seconds) for _ in range(runs_count)]
        long = hour(path, args.hour_step, record_s)
    result = {"sim_s_per_wall_s_at_1ms": runs, "target": 50.0, "hour": long}
    if args.out:
        from reduced_order.analysis.plots import new_figure, save_figure

        fig, ax = new_figure(figsize=(7.0, 5.0))
        a = ax[0, 0]
        tau = np.array(long["allan"]["tau_s"])
        to_deg_h = np.degrees(1.0) * 3600.0
        a.loglog(tau, to_deg_h * np.array(long["allan"]["adev_rad_s"]), "o-",
                 label="GyroSensor.fmu, one hour at 10 ms (delta angles)")
        a.loglog(tau, to_deg_h * np.array(long["allan"]["predicted_rad_s"]), "--",
                 label="python-control, from the rate-noise spectrum")
        a.set_xlabel("averaging time tau [s]")
        a.set_ylabel("Allan deviation [deg/h]")
        a.grid(True, which="both", alpha=0.3)
        a.legend()
        save_figure(fig, Path(args.out) / "allan_hour.png")
    if args.json:
        print(json.dumps({k: v for k, v in result.items()}, indent=1))
        return
    print("GyroSensor.fmu, fmpy FMU2Slave loop at 1 ms, noise on:")
    print("  simulated s per wall s: " + ", ".join(f"{r:.1f}" for r in runs)
          + f" (target >= {result['target']:g})")
    print(f"{long['record_s']:g} s record at {long['step_s']:g} s: {long['wall_s']:.1f} s wall")
    for key in ("arw_deg_rt_h", "bias_instability_deg_h"):
        v = long[key]
        sim = (f"{v['simulated']:.4g}" if v["simulated"] is not None
               else f"none ({v['simulated_note']})")
        print(f"  {key}: simulated {sim}, predicted {v['predicted']:.4g}")
    print(f"  Allan deviation vs prediction (tau <= {0.1 * long['record_s']:g} s): largest "
          f"deviation "
          f"{100 * long['largest_allan_ratio_deviation']:.1f} %")


if __name__ == "__main__":
    main()
