"""NullGyro: the MemsGyro interface (SPEC 3.2) with a step that does nothing.

Benchmark baseline for the per-step cost of the FMI/pythonfmu/base-class machinery: it has the
MemsGyro inputs and outputs (:data:`reduced_order.signals.MEMS_GYRO_INPUTS`, ``..._OUTPUTS``), goes
through the same :class:`GyroSlaveBase` checks, and its outputs stay at zero. Built by
:func:`fmu_src.fmu_builder.build_null_fmu`.
"""

import numpy as np
from nullgyro_base.slave_base import DefaultExperiment, GyroSlaveBase, declare
from nullgyro_model.signals import MEMS_GYRO_INPUTS, MEMS_GYRO_OUTPUTS
from nullgyro_model.version import __version__


class NullGyro(GyroSlaveBase):
    """Do-nothing slave with the MemsGyro inputs and outputs."""

    description = "Do-nothing FMU with the MemsGyro interface (benchmark baseline)"
    version = __version__
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1e-3, step_size=1e-6,
                                           tolerance=1e-8)

    variables = (declare(MEMS_GYRO_INPUTS, "input", start=0.0, array="_u")
                 + declare(MEMS_GYRO_OUTPUTS, "output", array="_x", depends_on=()))

    def allocate(self) -> None:
        self._u = np.zeros(len(MEMS_GYRO_INPUTS))
        self._x = np.zeros(len(MEMS_GYRO_OUTPUTS))

    def advance(self, current_time: float, step_size: float) -> bool:
        return True
