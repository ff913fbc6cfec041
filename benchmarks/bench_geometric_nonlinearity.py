"""Benchmark: MemsGyro.fmu with ``geometric_nonlinearity`` on against off.

The FMU's default experiment (10 ms in steps of 2 us, fmpy's FMU2Slave loop: set the inputs,
doStep, get the eight outputs) with the drive ringing freely from ``initial_theta_1`` = each
amplitude and a held rate of 1 rad/s about E3 (Coriolis on), timed with the option off (the exact
linear stepper) and on (the Lawson-Gauss collocation of
:class:`reduced_order.models.nonlinear_stepper.NonlinearStepper`). Printed: simulated seconds
per wall second, microseconds per cycle, and the mean fixed-point sweeps per step of the
in-process stepper.

Run by hand: ``python benchmarks/bench_geometric_nonlinearity.py [--amplitudes 0.002 0.01]
[--repeat 3] [--fmu-dir DIR] [--json] [--smoke]`` (``--smoke``: one amplitude, one run of the
first 300 steps of the experiment, a check that the benchmark runs).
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

from fmu_src.build import build_mems_gyro
from reduced_order import preset, symmetric_modal_model
from reduced_order.constants import FMU_STEP_SIZE, FMU_STOP_TIME
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.nonlinear_stepper import NonlinearStepper

INPUTS = ["rate_1", "rate_2", "rate_3", "torque_1", "torque_2", "torque_3", "force_1", "accel_1"]
OUTPUTS = ["theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot", "x_1",
           "x_1_dot"]
RATE = (0.0, 0.0, 1.0)  # held die rate [rad/s]


def run(path: Path, unzipped: str, amplitude: float, on: bool, name: str,
        n: int | None = None) -> float:
    """Wall time [s] of the default experiment (10 ms; its first ``n`` steps if given) through
    FMU2Slave."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["initial_theta_1"]], [amplitude])
    fmu.setBoolean([vr["geometric_nonlinearity"]], [on])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vin, vout = [vr[k] for k in INPUTS], [vr[k] for k in OUTPUTS]
    u = [*RATE, 0.0, 0.0, 0.0, 0.0, 0.0]
    n = int(round(FMU_STOP_TIME / FMU_STEP_SIZE)) if n is None else n
    t0 = time.perf_counter()
    for k in range(n):
        fmu.setReal(vin, u)
        fmu.doStep(k * FMU_STEP_SIZE, FMU_STEP_SIZE)
        fmu.getReal(vout)
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return wall


def sweeps(amplitude: float, steps: int = 2000) -> float:
    """Mean fixed-point sweeps per step of the in-process stepper on the same experiment."""
    design = preset("paper")
    stepper = NonlinearStepper(symmetric_modal_model(design), geometric_nonlinearity(design))
    x = np.zeros(8)
    x[0] = amplitude
    count = 0
    for _ in range(steps):
        x = stepper.step(x, FMU_STEP_SIZE, RATE, np.zeros(5))
        count += stepper.last_iterations
    return count / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--amplitudes", type=float, nargs="+", default=[0.002, 0.01],
                        help="drive amplitudes [rad] (initial_theta_1)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is kept)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--fmu-dir", default=None,
                        help="folder with a built MemsGyro.fmu (default: build one in a "
                             "temporary folder)")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny run (one amplitude, one run of 300 steps) to check that the "
                             "benchmark runs")
    args = parser.parse_args()
    n = int(round(FMU_STOP_TIME / FMU_STEP_SIZE))
    n_sweeps = 2000
    if args.smoke:
        args.amplitudes, args.repeat, n, n_sweeps = args.amplitudes[:1], 1, 300, 300
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    stop = n * FMU_STEP_SIZE
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_gn_") as tmp:
        if args.fmu_dir:
            path = Path(args.fmu_dir) / "MemsGyro.fmu"
            if not path.is_file():
                parser.error(f"no {path}")
        else:
            path = build_mems_gyro(tmp)
        unzipped = extract(str(path), unzipdir=str(Path(tmp) / "unzipped"))
        for a in args.amplitudes:
            row = {"amplitude_rad": a}
            for on in (False, True):
                wall = min(run(path, unzipped, a, on, f"b{a}{on}{r}", n)
                           for r in range(args.repeat))
                key = "on" if on else "off"
                row[f"{key}_sim_s_per_wall_s"] = stop / wall
                row[f"{key}_us_per_cycle"] = wall / n * 1e6
            row["slowdown"] = row["on_us_per_cycle"] / row["off_us_per_cycle"]
            row["sweeps_per_step"] = sweeps(a, n_sweeps)
            rows.append(row)
    if args.json:
        print(json.dumps({"stop_time_s": stop, "step_s": FMU_STEP_SIZE, "rows": rows},
                         indent=1))
        return
    print(f"MemsGyro.fmu default experiment: {stop * 1e3:g} ms in steps of "
          f"{FMU_STEP_SIZE * 1e6:g} us, free drive, rate_3 = {RATE[2]:g} rad/s")
    print(f"{'amplitude':>10} {'off sim-s/s':>12} {'on sim-s/s':>11} {'off us':>8} {'on us':>8} "
          f"{'on/off':>7} {'sweeps':>7}")
    for r in rows:
        print(f"{r['amplitude_rad']:>10g} {r['off_sim_s_per_wall_s']:>12.4f} "
              f"{r['on_sim_s_per_wall_s']:>11.4f} {r['off_us_per_cycle']:>8.1f} "
              f"{r['on_us_per_cycle']:>8.1f} {r['slowdown']:>7.2f} {r['sweeps_per_step']:>7.2f}")


if __name__ == "__main__":
    main()
