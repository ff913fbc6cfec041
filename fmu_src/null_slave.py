"""NullGyro: the MemsGyro interface with a step that does nothing.

Benchmark baseline for the per-step cost of the FMI runtime and the slave base class: it has the
MemsGyro inputs and outputs (:data:`reduced_order.signals.MEMS_GYRO_INPUTS`, ``..._OUTPUTS``), goes
through the same :class:`GyroSlaveBase` runtime, and its outputs stay at zero. Built by
:func:`fmu_src.fmu_builder.build_null_fmu`.
"""

from fmu_src.slave_base import DefaultExperiment, GyroSlaveBase, declare
from reduced_order.constants import FMU_STEP_SIZE, FMU_STOP_TIME
from reduced_order.signals import MEMS_GYRO_INPUTS, MEMS_GYRO_OUTPUTS
from reduced_order.version import __version__


class NullGyro(GyroSlaveBase):
    """Do-nothing slave with the MemsGyro inputs and outputs."""

    description = "Do-nothing FMU with the MemsGyro interface (benchmark baseline)"
    version = __version__
    default_experiment = DefaultExperiment(0.0, FMU_STOP_TIME, FMU_STEP_SIZE)

    variables = (declare(MEMS_GYRO_INPUTS, "input", start=0.0, array="_u")
                 + declare(MEMS_GYRO_OUTPUTS, "output", array="_x", depends_on=()))

    def advance(self, current_time: float, step_size: float) -> bool:
        return True
