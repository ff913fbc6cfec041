"""The native DriveElectronics.fmu and SenseElectronics.fmu (:data:`DRIVE_ELECTRONICS`,
:data:`SENSE_ELECTRONICS`): the electronics of the Python slaves
(:mod:`fmu_src.drive_electronics_slave`, :mod:`fmu_src.sense_electronics_slave`) with their
per-step code in C (``drive_electronics.c``, ``sense_electronics.c`` and the readout they share,
``native_readout.c``).

Every parameter of the Python FMUs (the loop gains and limits, the low-pass order and cut-off,
the calibrations, the noise, ``geometric_nonlinearity``) stays a run-time parameter; the C
computes the Butterworth state space and its exact discretisation per step size at
initialisation and in the step. The build-time values are the variables' start values (the
loop designs of the device, :func:`fmu_src.native_build.native_values`) and the operating
point's calibration of the defaults (``"_operating_point"``,
:func:`fmu_src.electronics_build.electronics_defaults`), baked as ``DE_OP_F_CENTER``,
``SE_OP_SCALE_FACTOR`` and ``SE_OP_REBALANCE_SCALE_FACTOR``. With ``geometric_nonlinearity``
true, a calibration left at its start value takes the baked value at initialisation and reads
it back; an explicit value wins (:mod:`fmu_src.electronics_options`, the same rule in C). A
device without an operating point (an elastic rotor) bakes 0, and the C refuses the option.
"""

from __future__ import annotations

from typing import Any

from .spec import NativeSpec

__all__ = ["DRIVE_ELECTRONICS", "SENSE_ELECTRONICS"]


def _baked(value: float | None) -> float:
    """An operating point's calibration for C: 0 for none (an elastic rotor; no calibration is
    0), which the C refuses with ``geometric_nonlinearity`` true."""
    return 0.0 if value is None else float(value)


def _drive_data(values: dict[str, Any]) -> dict[str, float]:
    return {"DE_OP_F_CENTER": _baked(values["_operating_point"]["f_center"])}


def _sense_data(values: dict[str, Any]) -> dict[str, float]:
    point = values["_operating_point"]
    return {"SE_OP_SCALE_FACTOR": _baked(point["scale_factor"]),
            "SE_OP_REBALANCE_SCALE_FACTOR": _baked(point["rebalance_scale_factor"])}


DRIVE_ELECTRONICS = NativeSpec(
    name="DriveElectronics", slave="fmu_src.drive_electronics_slave:DriveElectronics",
    sources=("drive_electronics.c", "native_readout.c"), constant_parameters=frozenset(),
    removed=frozenset(), data=_drive_data)

SENSE_ELECTRONICS = NativeSpec(
    name="SenseElectronics", slave="fmu_src.sense_electronics_slave:SenseElectronics",
    sources=("sense_electronics.c", "native_readout.c"), constant_parameters=frozenset(),
    removed=frozenset(), data=_sense_data)
