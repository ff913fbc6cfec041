"""DriveElectronics: the drive loop (PLL + AGC) as an FMI 2.0 co-simulation slave.

The algorithm is :class:`reduced_order.models.electronics.DriveElectronics`, vendored into
``resources/`` with the signal declarations; the parameter defaults are the python-control loop
designs of the preset (:func:`reduced_order.analysis.loops.design_electronics`), computed at build
time and read from ``resources/DriveElectronics_defaults.json``.
"""

from fmu_src.slave_base import AlgorithmSlave, GyroSlaveBase
from reduced_order.models.electronics import DriveElectronics as DriveAlgorithm
from reduced_order.models.readout import Readout
from reduced_order.signals import DRIVE_ELECTRONICS_NOISE_PARAMETERS


class DriveElectronics(AlgorithmSlave, GyroSlaveBase):
    """Drive loop electronics: PLL locked onto the drive resonance, AGC on the amplitude."""

    algorithm_class = DriveAlgorithm
    noise_parameters = DRIVE_ELECTRONICS_NOISE_PARAMETERS
    readout_class = Readout

