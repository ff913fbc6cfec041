"""What the native build needs to know of one native FMU (:class:`NativeSpec`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

__all__ = ["NativeSpec", "NOT_NATIVE"]

#: parameters of the Python MemsGyro.fmu that the native MemsGyro.fmu does not have: its
#: ``geometric_nonlinearity`` (the tethers' stretching in the carrier-level equations of motion,
#: a nonlinear stepper) stays in the Python FMU. The native electronics and GyroSensor.fmu have
#: theirs (the operating point of the stretching).
NOT_NATIVE = frozenset({"geometric_nonlinearity"})


class NativeSpec(NamedTuple):
    """One native FMU.

    Attributes
    ----------
    name : str
        The FMU's model name and identifier (``"MemsGyro"``).
    slave : str
        ``"module:Class"`` of the Python FMU whose variables (names, units, ranges, defaults)
        the native FMU keeps.
    sources : tuple of str
        C files of :mod:`fmu_src.native` the model needs besides the FMI core and the linear
        algebra.
    constant_parameters : frozenset of str
        Parameters designed at build time: constants of the native FMU.
    removed : frozenset of str
        Variables of the Python FMU the native FMU does not have.
    data : callable
        ``data(values) -> {name: value}``: the device's baked data from the build-time value of
        every parameter; a float is a ``const double``, an int a ``const int``, an array a
        ``const double[]`` (row-major).
    """

    name: str
    slave: str
    sources: tuple[str, ...]
    constant_parameters: frozenset[str]
    removed: frozenset[str]
    data: Callable[[dict[str, Any]], dict[str, Any]]
