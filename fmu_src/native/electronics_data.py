"""The native DriveElectronics.fmu and SenseElectronics.fmu (:data:`DRIVE_ELECTRONICS`,
:data:`SENSE_ELECTRONICS`): the electronics of the Python slaves
(:mod:`fmu_src.drive_electronics_slave`, :mod:`fmu_src.sense_electronics_slave`) with their
per-step code in C (``drive_electronics.c``, ``sense_electronics.c`` and the readout they share,
``native_readout.c``).

These FMUs have no baked device data: every parameter of the Python FMUs (the loop gains and
limits, the low-pass order and cut-off, the calibrations, the noise) stays a run-time
parameter, except the geometric nonlinearity of the drive, which the native FMUs do not have
(:data:`~fmu_src.native.spec.NOT_NATIVE`); the C computes the Butterworth state space and its
exact discretisation per step size at initialisation and in the step. The build-time values
are only the variables' start values (the loop designs of the device,
:func:`fmu_src.native_build.native_values`).
"""

from __future__ import annotations

from .spec import NOT_NATIVE, NativeSpec

__all__ = ["DRIVE_ELECTRONICS", "SENSE_ELECTRONICS"]


DRIVE_ELECTRONICS = NativeSpec(
    name="DriveElectronics", slave="fmu_src.drive_electronics_slave:DriveElectronics",
    sources=("drive_electronics.c", "native_readout.c"), constant_parameters=frozenset(),
    removed=NOT_NATIVE, data=lambda values: {})

SENSE_ELECTRONICS = NativeSpec(
    name="SenseElectronics", slave="fmu_src.sense_electronics_slave:SenseElectronics",
    sources=("sense_electronics.c", "native_readout.c"), constant_parameters=frozenset(),
    removed=NOT_NATIVE, data=lambda values: {})
