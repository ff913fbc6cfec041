"""Benchmark: cost of one set/doStep/get cycle of MemsGyro.fmu in fmpy's FMU2Slave loop.

Reported as microseconds per cycle and as a ratio to a do-nothing pythonfmu FMU with the same
interface (NullGyro.fmu), timed in the same run (target: ratio <= 1.5), for constant
rates and for rates that change every step; and the accuracy against the communication step
(error of the FMU against a tight-tolerance integration for steps T_drive/64 ... T_drive/4).

The accuracy runs hold rates that are piecewise constant on the T_drive/4 grid, two ways: as
true rate steps (``rate_step_kick`` on: each change jumps the modal velocities by
``ModalModel.angular_acceleration_input() @ dW`` at the step boundary, the same motion for
every communication step) and as the FMU's default reading of the inputs, samples of a smooth
motion (the change of the held rate is a constant angular acceleration over the first
communication step after it: inertial torques ``-b dW / h``). The reference integrates the
same motion (solve_ivp, DOP853, rtol 1e-12) segment by segment; the run fails (exit status 1)
if any error exceeds ``TARGET_ERROR`` (the line ``accuracy check: ...``).

Run: ``python benchmarks/fmu_step_speed.py [--steps N] [--repeats R] [--fmu-dir DIR] [--json]
[--smoke]`` (``--smoke``: 300 cycles, one repeat, a check that the code still runs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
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
#: largest accepted error of the accuracy runs (relative to each angle's amplitude)
TARGET_ERROR = 1e-6


def _instance(path: Path, name: str, start: dict | None = None):
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for k, value in (start or {}).items():
        if k == "rate_step_kick":  # the FMU's Boolean switch
            fmu.setBoolean([vr[k]], [bool(value)])
        else:
            fmu.setReal([vr[k]], [float(value)])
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
    h = model.communication_step()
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


def _reference(model, u: np.ndarray, coarse: float, k: int, kick: bool,
               x0: np.ndarray) -> np.ndarray:
    """theta_1..3 at the T_drive/4 grid points of the motion the FMU integrates with
    communication step ``coarse / k`` (tight solve_ivp, segment by segment).

    ``kick``: a change ``dW`` of the held rates is a true rate step, the velocities jump by
    ``angular_acceleration_input() @ dW`` at its start (the same for every ``k``). Otherwise the
    rates are samples of a smooth motion: the change is a constant angular acceleration
    ``dW / (coarse / k)`` over the first communication step after it, the inertial torques
    ``-b dW / (coarse / k)`` added to the held torques (no change before the first step)."""
    _, B = model.state_matrices()
    jump = model.angular_acceleration_input()
    b = np.asarray(model.inertial_participation, dtype=float)
    x = np.asarray(x0, dtype=float)
    ref = [x]
    before = None
    for row in u:
        rates, held = row[:3], np.array(row[3:], dtype=float)
        A, _ = model.state_matrices(rates)
        pieces = [(coarse, held)]
        if before is not None and np.any(rates != before):
            if kick:
                x = x + jump @ (rates - before)
            else:
                h1 = coarse / k
                accelerated = held.copy()
                accelerated[:3] -= b * (rates - before) / h1
                pieces = [(h1, accelerated)] + ([(coarse - h1, held)] if k > 1 else [])
        before = rates
        for dt, f in pieces:
            x = solve_ivp(lambda _t, y: A @ y + B @ f, (0, dt), x, method="DOP853",
                          rtol=1e-12, atol=1e-22).y[:, -1]
        ref.append(x)
    return np.array(ref)[:, :3]


def accuracy(gyro: Path, divisions: tuple[int, ...] = (1, 2, 4, 8, 16)) -> list[dict]:
    """Largest error of theta_1..3 against solve_ivp (DOP853, rtol 1e-12) after 40 drive periods
    with a torque and piecewise-constant rates on the T_drive/4 grid, relative to the amplitude,
    for true rate steps (``rate_step_kick``) and for the default smooth-motion samples
    (:func:`_reference`), at communication steps ``T_drive / (4 k)`` for ``k`` in
    ``divisions``."""
    model = symmetric_modal_model(preset("paper"))
    T = 1.0 / model.natural_frequencies_hz[0]
    coarse = T / 4
    n = 160
    u = np.zeros((n, 8))
    u[:, 3] = 2e-10
    u[n // 3:, 1] = 20.0
    u[2 * n // 3:, 2] = -30.0
    x0 = np.r_[1e-3, np.zeros(7)]
    steps_ref = _reference(model, u, coarse, 1, True, x0)  # the same for every k
    out = []
    for k in divisions:
        row_out = {"step": f"T_drive/{4 * k}", "step_s": coarse / k}
        for kick in (True, False):
            ref = steps_ref if kick else _reference(model, u, coarse, k, False, x0)
            fmu, vin, vout = _instance(gyro, f"acc{k}{int(kick)}",
                                       {"initial_theta_1": 1e-3, "rate_step_kick": kick})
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
            row_out["max_rel_error_rate_steps" if kick else "max_rel_error_smooth_samples"] = \
                float(err)
        row_out["max_rel_error"] = max(row_out["max_rel_error_rate_steps"],
                                       row_out["max_rel_error_smooth_samples"])
        out.append(row_out)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000, help="cycles per timed run")
    p.add_argument("--repeats", type=int, default=5, help="timed runs per FMU")
    p.add_argument("--fmu-dir", default=None,
                   help="folder with a built MemsGyro.fmu (default: build one in a temporary "
                        "folder); NullGyro.fmu is always built in a temporary folder")
    p.add_argument("--smoke", action="store_true",
                   help="tiny run (300 cycles, 1 repeat, steps T_drive/4 and T_drive/8) to check "
                        "that the benchmark runs; the accuracy check still applies")
    p.add_argument("--json", action="store_true", help="print JSON only")
    args = p.parse_args()
    if args.smoke:
        args.steps, args.repeats = 300, 1
    if args.steps < 2 or args.repeats < 1:
        p.error("--steps must be >= 2 and --repeats >= 1")
    divisions = (1, 2) if args.smoke else (1, 2, 4, 8, 16)
    with tempfile.TemporaryDirectory() as tmp:
        if args.fmu_dir:
            gyro = Path(args.fmu_dir) / "MemsGyro.fmu"
            if not gyro.is_file():
                p.error(f"no {gyro}")
        else:
            gyro = build_mems_gyro(Path(tmp) / "g")
        null = build_null_fmu(Path(tmp) / "n")
        result = {"speed": speed(gyro, null, args.steps, args.repeats),
                  "accuracy": accuracy(gyro, divisions), "target_error": TARGET_ERROR}
    worst = max(row["max_rel_error"] for row in result["accuracy"])
    result["accuracy_pass"] = bool(worst <= TARGET_ERROR)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0 if result["accuracy_pass"] else 1
    s = result["speed"]
    print(f"us per set/doStep/get cycle ({s['steps_per_run']} steps, median of {s['repeats']}):")
    print(f"  NullGyro (do nothing)        {s['us_per_cycle_null']:7.2f}")
    print(f"  MemsGyro, constant rates     {s['us_per_cycle_constant_rates']:7.2f}  "
          f"ratio {s['ratio_constant_rates']:.2f} (target <= {s['target_ratio']})")
    print(f"  MemsGyro, rates vary / step  {s['us_per_cycle_varying_rates']:7.2f}  "
          f"ratio {s['ratio_varying_rates']:.2f} (target <= {s['target_ratio']})")
    print("accuracy vs tight integration (theta_1..3, relative to amplitude; rates piecewise "
          "constant on T_drive/4):")
    print(f"  {'step':>12}  {'rate steps':>10}  {'smooth samples':>14}")
    for row in result["accuracy"]:
        print(f"  {row['step']:>12}  {row['max_rel_error_rate_steps']:10.2e}  "
              f"{row['max_rel_error_smooth_samples']:14.2e}")
    print(f"accuracy check: largest error {worst:.2e} (target <= {TARGET_ERROR:g}) "
          f"{'PASS' if result['accuracy_pass'] else 'FAIL'}")
    return 0 if result["accuracy_pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
