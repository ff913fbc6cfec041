"""The electronics FMUs' ``geometric_nonlinearity``: their calibration at the operating point.

A plant with the tethers' stretching (MemsGyro.fmu's ``geometric_nonlinearity``) drives at
``f_D(a)`` and has another open-loop scale factor
(:mod:`reduced_order.models.operating_point`). The build computes that operating point for the
preset at the default amplitude setpoint and ships it in the defaults file beside the linear
calibration (``"_operating_point"``: ``f_center`` of DriveElectronics.fmu, ``scale_factor``
and ``rebalance_scale_factor`` of SenseElectronics.fmu). The rule, at initialisation: with the
Boolean parameter ``geometric_nonlinearity`` true, each of those parameters whose value is its
start value (the linear calibration) takes the operating point's value, which the parameter
then reads back; a parameter set to any other value keeps it (explicit values win). Off (the
default) nothing changes. An FMU built for a device with an elastic rotor has no operating point
(null calibrations) and refuses the option at initialisation
(:data:`~reduced_order.constants.RIGID_ROTOR_STRETCHING`).
"""

from __future__ import annotations

from typing import Any, ClassVar

from fmu_src.slave_base import declare
from reduced_order.constants import RIGID_ROTOR_STRETCHING

__all__ = ["OperatingPointOption"]


class OperatingPointOption:
    """Mixin of an :class:`~fmu_src.slave_base.AlgorithmSlave` for the option (module docstring).

    Put it between ``AlgorithmSlave`` and ``GyroSlaveBase`` in the bases: after the algorithm's
    variables are declared it adds :attr:`options` (the parameter ``geometric_nonlinearity``)
    and makes the slave build its algorithm from :meth:`algorithm_parameters`.
    """

    #: the option's declaration (``reduced_order.signals.DRIVE_ELECTRONICS_OPTIONS`` ...)
    options: ClassVar[tuple[Any, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        if cls.options:
            cls.variables = tuple(cls.variables) + declare(cls.options, "parameter")
            cls._make = OperatingPointOption._make_calibrated
        super().__init_subclass__(**kwargs)

    def algorithm_parameters(self) -> dict[str, Any]:
        """The algorithm's parameters: the FMU's values, with the operating point's calibration
        for those left at their start values when ``geometric_nonlinearity`` is true."""
        p = {name: getattr(self, name) for name in self.algorithm_class.PARAMETERS}
        if self.geometric_nonlinearity:
            if None in self.defaults["_operating_point"].values():
                raise ValueError(RIGID_ROTOR_STRETCHING)
            for name, value in self.defaults["_operating_point"].items():
                if p[name] == float(self.defaults[name]):
                    p[name] = float(value)
        return p

    def _make_calibrated(self) -> Any:
        p = self.algorithm_parameters()
        algorithm = self.algorithm_class.from_parameters(p)  # ValueError names the parameter
        for name in self.defaults["_operating_point"] if self.geometric_nonlinearity else ():
            setattr(self, name, p[name])  # the value in use
        return algorithm
