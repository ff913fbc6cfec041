"""Benchmark: the native FMUs (C steps, no Python at run time) against the Python FMUs and
pythonfmu's do-nothing FMU.

What is timed, in one run (the repeats interleaved, each figure the median of ``--repeats``):

* the set/doStep/get cycle of fmpy's :class:`fmpy.fmi2.FMU2Slave` (``setReal`` of the inputs,
  ``doStep``, ``getReal`` of the outputs, with Python lists), noise on, inputs changing every
  step, constant step, in microseconds per cycle, for

  1. pythonfmu's own do-nothing FMU with the MemsGyro interface (``PyNull.fmu``, built in this
     run by ``pythonfmu.FmuBuilder``; run in a worker subprocess, as in
     ``benchmarks/fmu_runtime_speed.py``): the floor of a Python FMU;
  2. the native GyroSensor at 1 ms (``rate_1..3`` sines and a ramp; its 7 outputs), and the
     Python GyroSensor for reference;
  3. the native MemsGyro at T_drive/32 (a drive torque at f_drive, ``rate_2`` a 200 Hz sine,
     ``rate_3`` a ramp; its 8 outputs), and the Python MemsGyro for reference;

* the same native FMUs in a minimal C host (``benchmarks/native_step_loop.c``, compiled here
  with ``cc -O2``): the outputs read every step but not written, rates changing every step,
  noise on, the first tenth of the steps untimed (a new step size's one-off work): GyroSensor
  in simulated seconds per wall second at 1 ms, MemsGyro in steps per second at T_drive/32;
* the three-FMU closed loop (MemsGyro + DriveElectronics + SenseElectronics in force rebalance,
  ``rate_2`` = 1 rad/s, T_drive/32; the fixed-step Jacobi loop of
  ``benchmarks/fmu_runtime_speed.py`` on ``FMU2Slave``) of the native FMUs against the Python
  FMUs.

Targets (printed as PASS/FAIL, not asserted): native GyroSensor <= 0.8 x and native MemsGyro
<= 0.7 x the pythonfmu do-nothing cycle; in the C host GyroSensor >= 500 simulated s per wall s
and MemsGyro >= 1e6 steps/s; the native closed loop >= 1.5 x the Python FMUs' loop.

Run (about a minute): ``python benchmarks/native_fmu_speed.py [--steps N] [--loop-steps N]
[--repeats N] [--fmu-dir DIR] [--json]``; ``--smoke`` runs every case once, briefly.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fmu_runtime_speed as frs  # noqa: E402  (the sibling benchmark's FMU drivers)

from fmu_src.build import build_all  # noqa: E402
from fmu_src.native_build import build_native_all  # noqa: E402
from fmu_src.runtime import c_compiler, fmi_headers_dir  # noqa: E402
from reduced_order.constants import SENSOR_STEP_SIZE  # noqa: E402
from reduced_order.models.modal_model import communication_step  # noqa: E402

SENSOR_INPUTS = ("rate_1", "rate_2", "rate_3")
SENSOR_OUTPUTS = ("rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est",
                  "drive_amplitude", "angle_2_increment", "angle_3_increment")
NOISE_ON = {"noise_enabled": 1, "noise_seed": 5}
TARGETS = {"GyroSensor cycle / PyNull": 0.8, "MemsGyro cycle / PyNull": 0.7,
           "GyroSensor C host [sim s / wall s]": 500.0, "MemsGyro C host [steps/s]": 1e6,
           "closed loop native / Python [speed-up]": 1.5}


def compile_step_loop(dest: Path) -> Path:
    """``benchmarks/native_step_loop.c`` compiled with ``-O2`` into ``dest`` (the FMUs' C
    compiler and FMI headers)."""
    exe = dest / "native_step_loop"
    subprocess.run([*c_compiler().split(), "-std=c99", "-O2", f"-I{fmi_headers_dir()}",
                    str(Path(__file__).resolve().parent / "native_step_loop.c"), "-ldl", "-lm",
                    "-o", str(exe)], check=True)
    return exe


def c_host_run(exe: Path, fmu: Path, h: float, n: int, parameters: dict, inputs: dict,
               outputs, scratch: Path) -> dict:
    """One timed run of the C host on ``fmu``: ``inputs`` maps a name to (amplitude,
    frequency [Hz]) of its changing value."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    var = {v.name: v for v in md.modelVariables}
    unzip = scratch / fmu.stem
    if not unzip.exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(unzip)
    specs = []
    for name, value in parameters.items():
        kind = {"Real": "r", "Integer": "i", "Boolean": "b"}[var[name].type]
        specs.append(f"{kind}:{var[name].valueReference}={value!r}")
    specs += [f"u:{var[k].valueReference}:{a!r}:{f!r}" for k, (a, f) in inputs.items()]
    specs += [f"y:{var[k].valueReference}" for k in outputs]
    binary = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    done = subprocess.run([str(exe), str(binary), md.guid, (unzip / "resources").as_uri(),
                           repr(h), str(n), str(max(n // 10, 100)), *specs],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def run(steps: int = 20000, loop_steps: int = 20000, host_seconds: float = 2.0,
        repeats: int = 5, log=print, fmu_dir: Path | None = None) -> dict:
    """Build, time every case ``repeats`` times interleaved, return the medians and targets
    (the Python FMUs from ``fmu_dir`` when given, else built here)."""
    scratch = tempfile.TemporaryDirectory(prefix="native_fmu_speed_")
    tmp = Path(scratch.name)
    worker = None
    try:
        log("building the native FMUs ...")
        native = {p.stem: p for p in build_native_all(tmp / "native")}
        if fmu_dir is None:
            log("building the Python FMUs ...")
            python = {p.stem: p for p in build_all(tmp / "python")}
        else:
            python = {n: Path(fmu_dir) / f"{n}.fmu" for n in native}
        log("building pythonfmu's do-nothing FMU ...")
        pynull = frs.build_pythonfmu_null(tmp / "pynull")
        exe = compile_step_loop(tmp)
        probe = frs.Instance(str(native["MemsGyro"]), (), (), "probe")
        f_drive = probe.real("f_drive")
        probe.close()
        h = communication_step(f_drive)
        worker = frs.Worker(tmp)
        io, wiring = frs._loop_setup()
        gyro = {"inputs": frs.GYRO_INPUTS, "outputs": frs.GYRO_OUTPUTS, "kind": "every_step",
                "h": h, "f_drive": f_drive, "api": True, "parameters": NOISE_ON}
        sensor = {"inputs": SENSOR_INPUTS, "outputs": SENSOR_OUTPUTS, "kind": "rates",
                  "h": SENSOR_STEP_SIZE, "f_drive": f_drive, "api": True,
                  "parameters": NOISE_ON}
        cycles = {
            "PyNull": lambda: worker.call(op="cycle", path=str(pynull), n=steps, name="pynull",
                                          **{**gyro, "kind": "constant", "parameters": None}),
            "GyroSensor native": lambda: frs.cycle_us(str(native["GyroSensor"]), n=steps,
                                                      name="gs_n", **sensor),
            "GyroSensor Python": lambda: frs.cycle_us(str(python["GyroSensor"]), n=steps,
                                                      name="gs_p", **sensor),
            "MemsGyro native": lambda: frs.cycle_us(str(native["MemsGyro"]), n=steps,
                                                    name="mg_n", **gyro),
            "MemsGyro Python": lambda: frs.cycle_us(str(python["MemsGyro"]), n=steps,
                                                    name="mg_p", **gyro),
        }
        n_sensor = max(int(host_seconds * 5e5), 1000)  # about host_seconds at the targets
        n_gyro = max(int(host_seconds * 1e6), 10000)
        hosts = {
            "GyroSensor C host": lambda: c_host_run(
                exe, native["GyroSensor"], SENSOR_STEP_SIZE, n_sensor, NOISE_ON,
                {"rate_1": (0.1, 5.0), "rate_2": (1.0, 10.0), "rate_3": (0.5, 3.0)},
                SENSOR_OUTPUTS, tmp / "host"),
            "MemsGyro C host": lambda: c_host_run(
                exe, native["MemsGyro"], h, n_gyro, NOISE_ON,
                {"torque_1": (1e-10, f_drive), "rate_2": (10.0, 200.0), "rate_3": (1.0, 0.0)},
                frs.GYRO_OUTPUTS, tmp / "host"),
        }
        fr = {"sense": {"force_rebalance": 1}}
        loops = {
            label: (lambda paths=paths: frs.closed_loop(
                {"plant": str(paths["MemsGyro"]), "drive": str(paths["DriveElectronics"]),
                 "sense": str(paths["SenseElectronics"])}, io, wiring, fr, loop_steps, h))
            for label, paths in (("native", native), ("Python", python))
        }
        runs: dict[str, list] = {}
        for r in range(repeats):
            log(f"repeat {r + 1} of {repeats} ...")
            for label, case in {**cycles, **hosts}.items():
                runs.setdefault(label, []).append(case())
            for label, case in loops.items():
                runs.setdefault(f"closed loop {label}", []).append(case())
        med = {k: statistics.median(v) for k, v in runs.items() if k in cycles}
        host = {k: {q: statistics.median(x[q] for x in v) for q in
                    ("steps_per_s", "simulated_s_per_wall_s")}
                for k, v in runs.items() if k in hosts}
        loop = {k: statistics.median(x["sim_s_per_wall_s"] for x in v)
                for k, v in runs.items() if k.startswith("closed loop")}
        values = {
            "GyroSensor cycle / PyNull": med["GyroSensor native"] / med["PyNull"],
            "MemsGyro cycle / PyNull": med["MemsGyro native"] / med["PyNull"],
            "GyroSensor C host [sim s / wall s]":
                host["GyroSensor C host"]["simulated_s_per_wall_s"],
            "MemsGyro C host [steps/s]": host["MemsGyro C host"]["steps_per_s"],
            "closed loop native / Python [speed-up]":
                loop["closed loop native"] / loop["closed loop Python"],
        }
        targets = {}
        for k, v in values.items():
            upper = "/ PyNull" in k
            passed = v <= TARGETS[k] if upper else v >= TARGETS[k]
            targets[k] = {"value": v, "target": ("<= " if upper else ">= ") + f"{TARGETS[k]:g}",
                          "pass": bool(passed)}
        return {"meta": {"steps": steps, "loop_steps": loop_steps, "repeats": repeats,
                         "h_drive_s": h, "f_drive_hz": f_drive,
                         "python": sys.version.split()[0]},
                "cycles_us": med, "c_host": host, "closed_loop_sim_s_per_wall_s": loop,
                "targets": targets}
    finally:
        if worker is not None:
            worker.close()
        scratch.cleanup()


def print_report(r: dict) -> None:
    """The result as a table."""
    print("fmpy FMU2Slave cycle [us] (noise on, inputs changing every step):")
    for k, v in r["cycles_us"].items():
        print(f"  {k:<22} {v:8.2f}")
    print("C host:")
    for k, v in r["c_host"].items():
        print(f"  {k:<22} {v['steps_per_s']:12.4g} steps/s {v['simulated_s_per_wall_s']:10.4g} "
              "simulated s per wall s")
    print("closed loop (simulated s per wall s):")
    for k, v in r["closed_loop_sim_s_per_wall_s"].items():
        print(f"  {k:<22} {v:10.4g}")
    print("targets:")
    for k, t in r["targets"].items():
        print(f"  {k:<40} {t['value']:10.4g}  {t['target']:>10}  "
              f"{'PASS' if t['pass'] else 'FAIL'}")


def main() -> None:
    """Command line: see the module docstring."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=20000, help="timed cycles per cycle run")
    p.add_argument("--loop-steps", type=int, default=20000, help="steps per closed-loop run")
    p.add_argument("--repeats", type=int, default=5, help="runs per case (median reported)")
    p.add_argument("--fmu-dir", type=Path, default=None, metavar="DIR",
                   help="the Python FMUs, already built (default: built in this run)")
    p.add_argument("--smoke", action="store_true", help="every case once, briefly")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    args = p.parse_args()
    t0 = time.perf_counter()
    if args.smoke:
        r = run(500, 500, 0.05, 1, log=lambda m: print(m, file=sys.stderr),
                fmu_dir=args.fmu_dir)
    else:
        r = run(args.steps, args.loop_steps, 2.0, args.repeats,
                log=lambda m: print(m, file=sys.stderr), fmu_dir=args.fmu_dir)
    r["meta"]["wall_s"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(r, indent=1, default=lambda x: None if not math.isfinite(x) else x))
    else:
        print_report(r)


if __name__ == "__main__":
    main()
