"""Benchmark: closed-loop simulation speed of MemsGyro.fmu + DriveElectronics.fmu +
SenseElectronics.fmu.

Run: ``python benchmarks/closed_loop_speed.py [--sim-ms 20] [--fmu-dir out/fmus] [--json]
[--smoke]`` (``--smoke``: 0.5 ms simulated, 300 cycles per FMU, a check that the benchmark runs).

Reports simulated seconds per wall-clock second and microseconds per communication step of the
fmpy Jacobi master (``system_examples.closed_loop.ClosedLoop``, h = T_drive / 32) for both sense
modes, the same loop with the in-process Python units, and the cost of one
set/doStep/get cycle of each FMU alone and of the do-nothing FMU (NullGyro, the floor of
the FMU runtime), all measured in the same run. (The comparison with pythonfmu's binary is
``benchmarks/fmu_runtime_speed.py``.)
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from fmu_src.fmu_builder import build_null_fmu
from reduced_order.models.electronics import DRIVE_OUTPUTS, SENSE_OUTPUTS
from system_examples.closed_loop import ClosedLoop
from system_examples.demo import ensure_fmus
from system_examples.experiment import fmu_paths, paper_design
from system_examples.profiles import step_pair
from system_examples.units import (
    DRIVE_INPUTS,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    SENSE_INPUTS,
    FmuUnit,
    PythonElectronics,
    PythonPlant,
)


def _cycle_us(unit, n: int, h: float, warm: int = 200) -> float:
    """us per set/doStep/get cycle over ``n`` cycles after ``warm`` untimed ones (one time axis:
    the FMUs check that each doStep starts where the previous one ended)."""
    vals = [0.0] * len(unit.inputs)
    t0 = 0.0
    for k in range(warm + n):
        if k == warm:
            t0 = time.perf_counter()
        unit.set_inputs(vals)
        unit.do_step(k * h, h)
        unit.get_outputs()
    return 1e6 * (time.perf_counter() - t0) / n


def run(sim_ms: float = 20.0, fmu_dir: str | None = None, cycles: int = 5000) -> dict:
    """Time the closed loop and its parts; returns the figures (see the module docstring)."""
    from reduced_order.models.electronics import DriveElectronics, SenseElectronics

    model, design = paper_design()
    h = model.communication_step()
    t_end = 1e-3 * sim_ms
    profile = step_pair(0.4 * t_end, 0.7 * t_end, 1.0)
    tmp = tempfile.TemporaryDirectory(prefix="bench_fmus_")
    fmu_dir = Path(fmu_dir) if fmu_dir else Path(tmp.name)
    paths = ensure_fmus(fmu_dir)
    out: dict = {"communication_step_s": h, "simulated_s": t_end, "steps": int(round(t_end / h))}
    loops = {}
    for mode, fr in (("open_loop", 0.0), ("force_rebalance", 1.0)):
        plant = FmuUnit(paths["plant"], PLANT_INPUTS, PLANT_OUTPUTS, instance_name="gyro")
        drive = FmuUnit(paths["drive"], DRIVE_INPUTS, DRIVE_OUTPUTS, instance_name="drive")
        sense = FmuUnit(paths["sense"], SENSE_INPUTS, SENSE_OUTPUTS, instance_name="sense",
                        parameters={"force_rebalance": fr})
        try:
            r = ClosedLoop(plant, drive, sense, profile, h).run(t_end)
        finally:
            for u in (sense, drive, plant):
                u.close()
        loops[f"fmu_{mode}"] = {"wall_s": r.wall_time, "speed_sim_s_per_wall_s": r.speed,
                                "us_per_step": 1e6 * r.wall_time / (len(r.time) - 1)}
    for mode, fr in (("open_loop", 0), ("force_rebalance", 1)):
        r = ClosedLoop(PythonPlant(model),
                       PythonElectronics(DriveElectronics.from_parameters(design.drive_parameters())),
                       PythonElectronics(SenseElectronics.from_parameters(design.sense_parameters(fr))),
                       profile, h).run(t_end)
        loops[f"python_{mode}"] = {"wall_s": r.wall_time, "speed_sim_s_per_wall_s": r.speed,
                                   "us_per_step": 1e6 * r.wall_time / (len(r.time) - 1)}
    out["closed_loop"] = loops
    parts = {}
    for role, ins, outs in (("plant", PLANT_INPUTS, PLANT_OUTPUTS),
                            ("drive", DRIVE_INPUTS, DRIVE_OUTPUTS),
                            ("sense", SENSE_INPUTS, SENSE_OUTPUTS)):
        u = FmuUnit(paths[role], ins, outs, instance_name=f"bench_{role}")
        try:
            parts[fmu_paths(fmu_dir)[role].name] = _cycle_us(u, cycles, h)
        finally:
            u.close()
    null = build_null_fmu(tmp.name)
    u = FmuUnit(null, PLANT_INPUTS, PLANT_OUTPUTS, instance_name="null")
    try:
        parts["NullGyro.fmu (do-nothing baseline)"] = _cycle_us(u, cycles, h)
    finally:
        u.close()
    out["us_per_cycle"] = parts
    out["sum_of_parts_us"] = sum(v for k, v in parts.items() if not k.startswith("NullGyro"))
    tmp.cleanup()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sim-ms", type=float, default=20.0, help="simulated time per run [ms]")
    p.add_argument("--fmu-dir", default=None, help="folder with the FMUs (built if missing; "
                   "default: a temporary folder)")
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--smoke", action="store_true",
                   help="tiny run (0.5 ms simulated, 300 cycles per FMU) to check that the "
                        "benchmark runs")
    args = p.parse_args()
    cycles = 5000
    if args.smoke:
        args.sim_ms, cycles = 0.5, 300
    if not args.sim_ms > 0:
        p.error("--sim-ms must be > 0")
    r = run(args.sim_ms, args.fmu_dir, cycles)
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"closed loop, h = {1e6 * r['communication_step_s']:.4f} us (T_drive/32), "
          f"{1e3 * r['simulated_s']:g} ms simulated ({r['steps']} steps):")
    for k, v in r["closed_loop"].items():
        print(f"  {k:<24s} {v['speed_sim_s_per_wall_s']:.4f} simulated s per wall s, "
              f"{v['us_per_step']:6.1f} us per step")
    print("one set/doStep/get cycle per FMU (fmpy FMU2Slave, preallocated buffers):")
    for k, v in r["us_per_cycle"].items():
        print(f"  {k:<36s} {v:6.1f} us")
    print(f"  {'sum of the three':<36s} {r['sum_of_parts_us']:6.1f} us")


if __name__ == "__main__":
    main()
