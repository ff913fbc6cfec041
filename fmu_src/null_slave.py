"""NullGyro: the MemsGyro interface (SPEC 3.2) with a step that does nothing.

Benchmark baseline for the per-step cost of the FMI/pythonfmu/base-class machinery: it has the
MemsGyro inputs and outputs, goes through the same :class:`GyroSlaveBase` checks, and its
outputs stay at zero. Built by :func:`fmu_src.fmu_builder.build_null_fmu`, which vendors the
base class as package ``nullgyro_fmubase_0_1_0``.
"""

import numpy as np

from nullgyro_fmubase_0_1_0.slave_base import DefaultExperiment, GyroSlaveBase, Var

_INPUTS = (
    ("rate_1", "rad/s", "angular rate of the die about E1"),
    ("rate_2", "rad/s", "angular rate of the die about E2"),
    ("rate_3", "rad/s", "angular rate of the die about E3"),
    ("torque_1", "N.m", "drive torque about E1"),
    ("torque_2", "N.m", "torque about E2 (force rebalance)"),
    ("torque_3", "N.m", "torque about E3 (force rebalance)"),
    ("force_1", "N", "force along E1"),
    ("accel_1", "m/s2", "die acceleration along E1"),
)
_OUTPUTS = (
    ("theta_1", "rad", "rotor rotation about E1 relative to the die"),
    ("theta_2", "rad", "rotor rotation about E2 relative to the die"),
    ("theta_3", "rad", "rotor rotation about E3 relative to the die"),
    ("theta_1_dot", "rad/s", "rate of theta_1"),
    ("theta_2_dot", "rad/s", "rate of theta_2"),
    ("theta_3_dot", "rad/s", "rate of theta_3"),
    ("x_1", "m", "bounce displacement along E1"),
    ("x_1_dot", "m/s", "bounce velocity along E1"),
)


class NullGyro(GyroSlaveBase):
    """Do-nothing slave with the MemsGyro inputs and outputs."""

    description = "Do-nothing FMU with the MemsGyro interface (benchmark baseline)"
    author = "mems-gyro-fmu"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1e-3, step_size=1e-6, tolerance=1e-8)

    variables = tuple(
        Var(name, "input", unit, desc, start=0.0, array="_u", index=i)
        for i, (name, unit, desc) in enumerate(_INPUTS)
    ) + tuple(
        Var(name, "output", unit, desc, array="_x", index=i, depends_on=())
        for i, (name, unit, desc) in enumerate(_OUTPUTS)
    )

    def allocate(self) -> None:
        self._u = np.zeros(len(_INPUTS))
        self._x = np.zeros(len(_OUTPUTS))

    def advance(self, current_time: float, step_size: float) -> bool:
        return True
