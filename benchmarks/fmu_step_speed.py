"""Benchmark: cost of one set/doStep/get cycle of MemsGyro.fmu in fmpy's FMU2Slave loop.

Reported as microseconds per cycle and as a ratio to a do-nothing pythonfmu FMU with the same
interface (NullGyro.fmu), timed in the same run (target, issue 4: ratio <= 1.5), for constant
rates and for rates that change every step; and the accuracy against the communication step
(error of the FMU against a tight-tolerance integration for steps T_drive/64 ... T_drive/4).

Run: ``python benchmarks/fmu_step_speed.py [--steps N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from scipy.integrate import solve_ivp

from fmu_src.build import build_mems_gyro
from fmu_src.fmu_builder import build_null_fmu
from reduced_order import preset, symmetric_modal_model

INPUTS = ["rate_1", "rate_2", "rate_3", "torque_1", "torque_2", "torque_3", "force_1", "accel_1"]
OUTPUTS = ["theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot", "x_1",
           "x_1_dot"]


def _instance(path: Path, name: str, start: dict | None = None):
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if start:
        fmu.setReal([vr[k] for k in start], list(start.values()))
    fmu.exitInitializationMode()
    return fmu, [vr[k] for k in INPUTS], [vr[k] for k in OUTPUTS]


def _cycle_us(path: Path, inputs: np.ndarray, h: float, name: str) -> float:
    fmu, vin, vout = _instance(path, name)
    rows = [list(map(float, u)) for u in inputs]
    t = 0.0
    t0 = time.perf_counter()
    for u in rows:
        fmu.setReal(vin, u)
        fmu.doStep(t, h)
        fmu.getReal(vout)
        t += h
    elapsed = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return 1e6 * elapsed / len(rows)


def speed(gyro: Path, null: Path, n_steps: int, repeats: int = 5) -> dict:
    """Median us per cycle for NullGyro, MemsGyro at constant rates, MemsGyro with a new rate
    every step (a 200 Hz sine on rate_2 and a ramp on rate_3)."""
    model = symmetric_modal_model(preset("paper"))
    h = 1.0 / model.natural_frequencies_hz[0] / 32
    t = h * np.arange(n_steps)
    const = np.zeros((n_steps, 8))
    const[:, 1] = 10.0
    const[:, 3] = 1e-10 * np.sin(2 * np.pi * model.natural_frequencies_hz[0] * t)
    varying = const.copy()
    varying[:, 1] = 10.0 * np.sin(2 * np.pi * 200.0 * t)
    varying[:, 2] = 100.0 * t / t[-1]
    runs: dict[str, list[float]] = {"null": [], "constant": [], "varying": []}
    for k in range(repeats):  # interleaved, so drifts of the machine hit all three alike
        runs["null"].append(_cycle_us(null, const, h, f"n{k}"))
        runs["constant"].append(_cycle_us(gyro, const, h, f"c{k}"))
        runs["varying"].append(_cycle_us(gyro, varying, h, f"v{k}"))
    med = {k: statistics.median(v) for k, v in runs.items()}
    return {
        "steps_per_run": n_steps, "repeats": repeats, "step_s": h,
        "us_per_cycle_null": med["null"],
        "us_per_cycle_constant_rates": med["constant"],
        "us_per_cycle_varying_rates": med["varying"],
        "ratio_constant_rates": med["constant"] / med["null"],
        "ratio_varying_rates": med["varying"] / med["null"],
        "target_ratio": 1.5,
    }


def accuracy(gyro: Path) -> list[dict]:
    """Largest error of theta_1..3 against solve_ivp (DOP853, rtol 1e-12) after 40 drive periods
    with a torque and piecewise-constant rates on the T_drive/4 grid, relative to the amplitude."""
    model = symmetric_modal_model(preset("paper"))
    T = 1.0 / model.natural_frequencies_hz[0]
    coarse = T / 4
    n = 160
    u = np.zeros((n, 8))
    u[:, 3] = 2e-10
    u[n // 3:, 1] = 20.0
    u[2 * n // 3:, 2] = -30.0
    A0, B = model.state_matrices()
    x = np.r_[1e-3, np.zeros(7)]
    ref = [x]
    for row in u:
        A, _ = model.state_matrices(row[:3])
        x = solve_ivp(lambda _t, y: A @ y + B @ row[3:], (0, coarse), x, method="DOP853",
                      rtol=1e-12, atol=1e-22).y[:, -1]
        ref.append(x)
    ref = np.array(ref)[:, :3]
    out = []
    for k in (1, 2, 4, 8, 16):
        fmu, vin, vout = _instance(gyro, f"acc{k}", {"initial_theta_1": 1e-3})
        t, got = 0.0, [fmu.getReal(vout)[:3]]
        for row in u:
            for _ in range(k):
                fmu.setReal(vin, list(map(float, row)))
                fmu.doStep(t, coarse / k)
                t += coarse / k
            got.append(fmu.getReal(vout)[:3])
        fmu.terminate()
        fmu.freeInstance()
        err = np.max(np.abs(np.array(got) - ref) / np.max(np.abs(ref), axis=0))
        out.append({"step": f"T_drive/{4 * k}", "step_s": coarse / k, "max_rel_error": float(err)})
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000, help="cycles per timed run")
    p.add_argument("--repeats", type=int, default=5, help="timed runs per FMU")
    p.add_argument("--json", action="store_true", help="print JSON only")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        gyro = build_mems_gyro(Path(tmp) / "g")
        null = build_null_fmu(Path(tmp) / "n")
        result = {"speed": speed(gyro, null, args.steps, args.repeats), "accuracy": accuracy(gyro)}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    s = result["speed"]
    print(f"us per set/doStep/get cycle ({s['steps_per_run']} steps, median of {s['repeats']}):")
    print(f"  NullGyro (do nothing)        {s['us_per_cycle_null']:7.2f}")
    print(f"  MemsGyro, constant rates     {s['us_per_cycle_constant_rates']:7.2f}  "
          f"ratio {s['ratio_constant_rates']:.2f} (target <= {s['target_ratio']})")
    print(f"  MemsGyro, rates vary / step  {s['us_per_cycle_varying_rates']:7.2f}  "
          f"ratio {s['ratio_varying_rates']:.2f} (target <= {s['target_ratio']})")
    print("accuracy vs tight integration (theta_1..3, relative to amplitude):")
    for row in result["accuracy"]:
        print(f"  {row['step']:>12}  {row['max_rel_error']:.2e}")


if __name__ == "__main__":
    main()
