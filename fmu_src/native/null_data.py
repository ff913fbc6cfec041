"""The native NullGyro: the MemsGyro interface, a step that does nothing (the native FMI
core's own cost per step)."""

from .spec import NativeSpec

__all__ = ["NULL_GYRO"]

NULL_GYRO = NativeSpec(name="NullGyro", slave="fmu_src.null_slave:NullGyro",
                       sources=("null_model.c",), constant_parameters=frozenset(),
                       removed=frozenset(), data=lambda values: {})
