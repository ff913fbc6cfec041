"""SenseElectronics: demodulation, rate estimates and force rebalance as an FMI 2.0 slave.

The algorithm is :class:`reduced_order.models.electronics.SenseElectronics`, vendored into
``resources/`` with the signal declarations; the parameter defaults (scale factor from the modal
model, filter and force-rebalance gains from the python-control designs) are computed at build
time and read from ``resources/SenseElectronics_defaults.json``.
"""

from fmu_src.slave_base import AlgorithmSlave, GyroSlaveBase
from reduced_order.models.electronics import SenseElectronics as SenseAlgorithm
from reduced_order.models.readout import Readout
from reduced_order.signals import SENSE_ELECTRONICS_NOISE_PARAMETERS


class SenseElectronics(AlgorithmSlave, GyroSlaveBase):
    """Sense chain: synchronous demodulation, low-pass, calibrated rates, force rebalance."""

    algorithm_class = SenseAlgorithm
    noise_parameters = SENSE_ELECTRONICS_NOISE_PARAMETERS
    readout_class = Readout

