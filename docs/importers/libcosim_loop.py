"""The three FMUs in OSP libcosim (``pip install libcosimpy numpy scipy``), wired as in
``system_examples.closed_loop.CONNECTIONS`` (open-loop sense), at a 2 µs step.

Run: ``python docs/importers/libcosim_loop.py out/fmus 25000`` (50 ms: the drive loop locks and
``rate_2_est`` settles at the 10 rad/s input). libcosim loads the FMUs through FMI Library; the
FMUs run on this Python (which needs numpy and scipy), with no environment variables set.
"""

import sys

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

STEP_S = 2e-6
#: (source unit, output) -> (destination unit, input)
WIRES = [(("gyro", "theta_1"), ("drive", "theta_1")), (("drive", "torque_1"), ("gyro", "torque_1")),
         (("gyro", "theta_2"), ("sense", "theta_2")), (("gyro", "theta_3"), ("sense", "theta_3")),
         (("drive", "ref_cos"), ("sense", "ref_cos")), (("drive", "ref_sin"), ("sense", "ref_sin")),
         (("drive", "f_est"), ("sense", "f_est"))]


def main(fmu_dir: str, steps: int) -> None:
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(round(STEP_S * 1e9))  # nanoseconds
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    index, refs = {}, {}
    for unit, name in (("gyro", "MemsGyro"), ("drive", "DriveElectronics"),
                       ("sense", "SenseElectronics")):
        index[unit] = ex.add_local_slave(CosimLocalSlave(fmu_path=f"{fmu_dir}/{name}.fmu",
                                                         instance_name=unit))
        refs[unit] = {v.name.decode(): v.reference for v in ex.slave_variables(index[unit])}
    ex.real_initial_value(index["gyro"], refs["gyro"]["rate_2"], 10.0)  # rad/s
    for (su, so), (du, di) in WIRES:
        ex.connect_real_variables(index[su], refs[su][so], index[du], refs[du][di])
    if not ex.step(steps):
        raise SystemExit(f"libcosim stopped: {ex.status()}")

    def last(unit, *names):
        return observer.last_real_values(index[unit], [refs[unit][n] for n in names])

    f_est, amplitude = last("drive", "f_est", "amplitude_est")
    (rate_2,) = last("sense", "rate_2_est")
    print(f"t = {steps * STEP_S:.4f} s: f_est {f_est:.2f} Hz, drive amplitude {amplitude:.4e} rad,"
          f" rate_2_est {rate_2:.4f} rad/s (input 10)")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/fmus",
         int(sys.argv[2]) if len(sys.argv) > 2 else 25000)
