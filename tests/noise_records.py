"""Seeded noise records of the models and the FMUs, written by a process of its own.

``python noise_records.py CASES.pkl FMU_DIR OUT.npz SEEDS [KERNELS]`` loads the devices and
electronics pickled in ``CASES.pkl`` (see :func:`write_cases`), runs every seeded path of
:data:`PATHS` for each seed of the comma-separated ``SEEDS`` and saves the records to
``OUT.npz`` (``<path>@<seed>``, one column per output, one row per step) with the OpenBLAS
kernels the process ran on (``architectures``). ``KERNELS`` (comma-separated) are the
acceptable names of the OpenBLAS architecture: the process fails (exit status 3) if any OpenBLAS
library it loaded reports another, so a forced ``OPENBLAS_CORETYPE`` is known to have acted.

The devices and the electronics are built once by the parent and pickled: this compares the
noise of given models, not the models themselves.
"""

from __future__ import annotations

import os
import pickle
import sys
from pathlib import Path

import numpy as np

#: number of steps of every record
STEPS = 240
#: exit status when the BLAS kernel is not the one asked for
EXIT_WRONG_KERNEL = 3

PATHS = ("ThermalNoise symmetric", "ThermalNoise imperfect", "SensorStepper open loop",
         "SensorStepper force rebalance", "SensorStepper imperfect", "GyroSensor.fmu",
         "MemsGyro.fmu")


def write_cases(path: str | os.PathLike) -> None:
    """Pickle the devices (the paper design, symmetric and with tether deviations) and the
    electronics designed for the symmetric one, for :func:`records`."""
    from reduced_order import preset, symmetric_modal_model
    from reduced_order.analysis.loops import design_electronics
    from reduced_order.analysis.sensor import adc_sampled, sensor_electronics
    from reduced_order.constants import FLICKER_CORNER, PICKOFF_NOISE, ROOM_TEMPERATURE
    from reduced_order.models.reductors import imperfect_modal_model
    from reduced_order.models.sensor import SensorNoise
    from reduced_order.physics.imperfect_device import ImperfectDevice
    from reduced_order.physics.imperfect_tethers import TetherDeviation

    design = preset("paper")
    symmetric = symmetric_modal_model(design)
    devs = (TetherDeviation(width=-0.01 * design.tether_width), TetherDeviation(angle=0.005),
            TetherDeviation(skew=2e-4), TetherDeviation())
    imperfect = imperfect_modal_model(ImperfectDevice(design, devs))
    loops = design_electronics(symmetric)
    cases = {"symmetric": symmetric, "imperfect": imperfect,
             "open_loop": sensor_electronics(loops, symmetric, False),
             "force_rebalance": sensor_electronics(loops, symmetric, True),
             "noise": adc_sampled(SensorNoise(ROOM_TEMPERATURE, PICKOFF_NOISE, FLICKER_CORNER),
                                  symmetric)}
    Path(path).write_bytes(pickle.dumps(cases))


def _thermal(model, seed: int) -> np.ndarray:
    """Brownian increments of the modal state: two steps, at rest (a symmetric device's two
    tilts then have equal frequencies and damping) and rotating."""
    from reduced_order.constants import ROOM_TEMPERATURE
    from reduced_order.models.noise import ThermalNoise

    noise = ThermalNoise(model, ROOM_TEMPERATURE, seed)
    period = 1.0 / float(model.natural_frequencies_hz[0])
    steps = (period / 32, period / 3.2)
    rates = ((0.0, 0.0, 0.0), (0.0, 2.0, 0.0), (1.0, -3.0, 2.0))
    return np.array([noise.increment(steps[k % 2], rates[(k // 2) % 3]) for k in range(STEPS)])


def _sensor(model, electronics, noise, seed: int) -> np.ndarray:
    """The outputs of the baseband sensor from its stationary initial state, over steps of
    0.1, 1 and 10 ms, with a rate step."""
    from reduced_order.models.sensor import SensorStepper, sensor_model

    sensor = sensor_model(model, electronics, noise)
    stepper = SensorStepper(sensor, seed)
    x = stepper.initial_state()
    y = [sensor.C @ x]
    t = 0.0
    for k in range(STEPS):
        h = (1e-3, 1e-2, 1e-4)[k % 3]
        y.append(stepper.step(x, (0.0, 0.5 if k >= STEPS // 4 else 0.0, 0.0), h, t).copy())
        t += h
    return np.array(y)


def _fmu(fmu_dir: str, name: str, seed: int) -> np.ndarray:
    """The Real outputs of a project FMU with its noise on, run by fmpy at its default step."""
    from fmi_host import run_fmpy
    from fmpy import read_model_description

    path = Path(fmu_dir) / f"{name}.fmu"
    md = read_model_description(str(path))
    outputs = [v.name for v in md.modelVariables
               if v.type == "Real" and v.causality == "output"]
    h = float(md.defaultExperiment.stepSize)
    t = np.arange(STEPS) * h
    if name == "GyroSensor":
        inputs = {"rate_2": np.where(np.arange(STEPS) >= STEPS // 6, 1.0, 0.0),
                  "rate_3": 0.3 * np.sin(2 * np.pi * 5.0 * t)}
    else:  # the Brownian motion alone, rotating (held from the start: no rate step)
        inputs = {"rate_2": np.full(STEPS, 2.0), "rate_3": np.full(STEPS, -1.0)}
    _, y, _ = run_fmpy(path, {"noise_enabled": 1, "noise_seed": seed}, inputs, outputs, h, STEPS)
    return np.column_stack([y[k] for k in outputs])


def records(cases: dict, fmu_dir: str, seed: int) -> dict[str, np.ndarray]:
    """``{path: record}`` for every entry of :data:`PATHS` with the noise seeded by ``seed``."""
    sym, imp, noise = cases["symmetric"], cases["imperfect"], cases["noise"]
    return {
        "ThermalNoise symmetric": _thermal(sym, seed),
        "ThermalNoise imperfect": _thermal(imp, seed),
        "SensorStepper open loop": _sensor(sym, cases["open_loop"], noise, seed),
        "SensorStepper force rebalance": _sensor(sym, cases["force_rebalance"], noise, seed),
        "SensorStepper imperfect": _sensor(imp, cases["open_loop"], noise, seed),
        "GyroSensor.fmu": _fmu(fmu_dir, "GyroSensor", seed),
        "MemsGyro.fmu": _fmu(fmu_dir, "MemsGyro", seed),
    }


def openblas_libraries() -> list[dict]:
    """threadpoolctl's description of every OpenBLAS library loaded in this process."""
    from threadpoolctl import threadpool_info

    return [i for i in threadpool_info() if i.get("internal_api") == "openblas"]


def main(argv: list[str]) -> int:
    cases_path, fmu_dir, out = argv[:3]
    seeds = [int(s) for s in argv[3].split(",")]
    kernels = argv[4].split(",") if len(argv) > 4 and argv[4] else None
    cases = pickle.loads(Path(cases_path).read_bytes())
    result = {}
    for seed in seeds:
        result.update({f"{k}@{seed}": v for k, v in records(cases, fmu_dir, seed).items()})
    libs = openblas_libraries()  # after the runs: every library the paths loaded
    archs = sorted({str(i.get("architecture")) for i in libs})
    threads = sorted({int(i.get("num_threads", 0)) for i in libs})
    if not libs or (kernels is not None and not set(archs) <= set(kernels)):
        print(f"OpenBLAS architectures {archs}, expected one of {kernels}", file=sys.stderr)
        return EXIT_WRONG_KERNEL
    np.savez(out, architectures=np.array(archs), threads=np.array(threads), **result)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # fmi_host
    sys.exit(main(sys.argv[1:]))
