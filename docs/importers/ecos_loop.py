"""The three FMUs in Ecos (``pip install ecospy numpy scipy``; its C++ engine needs the TBB
runtime, ``apt-get install libtbb12``), wired as in ``system_examples.closed_loop.CONNECTIONS``
(open-loop sense), at a 2 µs step.

Run: ``python docs/importers/ecos_loop.py out/fmus 25000`` (50 ms).
"""

import sys

from ecospy import EcosSimulation, EcosSimulationStructure

STEP_S = 2e-6
#: source output -> destination input
WIRES = [("gyro::theta_1", "drive::theta_1"), ("drive::torque_1", "gyro::torque_1"),
         ("gyro::theta_2", "sense::theta_2"), ("gyro::theta_3", "sense::theta_3"),
         ("drive::ref_cos", "sense::ref_cos"), ("drive::ref_sin", "sense::ref_sin"),
         ("drive::f_est", "sense::f_est")]


def main(fmu_dir: str, steps: int) -> None:
    structure = EcosSimulationStructure()
    for unit, name in (("gyro", "MemsGyro"), ("drive", "DriveElectronics"),
                       ("sense", "SenseElectronics")):
        structure.add_model(unit, f"{fmu_dir}/{name}.fmu")
    for source, destination in WIRES:
        structure.make_real_connection(source, destination)
    structure.add_parameter_set("rate", {"gyro::rate_2": 10.0})  # rad/s
    sim = EcosSimulation(structure=structure, step_size=STEP_S)
    if not sim.init(parameter_set="rate"):
        raise SystemExit("Ecos could not initialise the FMUs")
    sim.step(steps)
    print(f"t = {sim.get_time():.4f} s: f_est {sim.get_real('drive::f_est'):.2f} Hz, drive "
          f"amplitude {sim.get_real('drive::amplitude_est'):.4e} rad, rate_2_est "
          f"{sim.get_real('sense::rate_2_est'):.4f} rad/s (input 10)")
    sim.terminate()
    sim.free()
    structure.free()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/fmus",
         int(sys.argv[2]) if len(sys.argv) > 2 else 25000)
