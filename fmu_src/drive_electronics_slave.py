"""DriveElectronics: the drive loop (PLL + AGC) as an FMI 2.0 co-simulation slave.

The algorithm is :class:`reduced_order.models.electronics.DriveElectronics`, vendored into
``resources/`` with the signal declarations; the parameter defaults are the python-control loop
designs of the preset (:func:`reduced_order.analysis.loops.design_electronics`), computed at build
time and read from ``resources/DriveElectronics_defaults.json``.

Geometric nonlinearity: with the Boolean parameter ``geometric_nonlinearity`` (default false),
for a plant with the tethers' stretching, an ``f_center`` left at its start value (the linear
drive frequency) is the backbone's drive frequency ``f_D(a)`` of the preset at the default
amplitude setpoint, computed at build time
(:func:`reduced_order.models.operating_point.operating_point`); an explicit value wins
(:mod:`fmu_src.electronics_options`).
"""

from fmu_src.electronics_options import OperatingPointOption
from fmu_src.slave_base import AlgorithmSlave, GyroSlaveBase
from reduced_order.models.electronics import DriveElectronics as DriveAlgorithm
from reduced_order.models.readout import Readout
from reduced_order.signals import DRIVE_ELECTRONICS_NOISE_PARAMETERS, DRIVE_ELECTRONICS_OPTIONS


class DriveElectronics(AlgorithmSlave, OperatingPointOption, GyroSlaveBase):
    """Drive loop electronics: PLL locked onto the drive resonance, AGC on the amplitude."""

    algorithm_class = DriveAlgorithm
    noise_parameters = DRIVE_ELECTRONICS_NOISE_PARAMETERS
    options = DRIVE_ELECTRONICS_OPTIONS
    readout_class = Readout
