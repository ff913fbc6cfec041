"""SenseElectronics: demodulation, rate estimates and force rebalance as an FMI 2.0 slave.

The algorithm is :class:`reduced_order.models.electronics.SenseElectronics`, vendored into
``resources/`` with the signal declarations; the parameter defaults (scale factor from the modal
model, filter and force-rebalance gains from the python-control designs) are computed at build
time and read from ``resources/SenseElectronics_defaults.json``.

Geometric nonlinearity: with the Boolean parameter ``geometric_nonlinearity`` (default false),
for a plant with the tethers' stretching, a ``scale_factor`` or ``rebalance_scale_factor`` left
at its start value (the linear calibration) is the operating point's of the preset at the
default amplitude setpoint, computed at build time
(:func:`reduced_order.models.operating_point.operating_point`: the open-loop scale factor with
the stretching, ``g a w_D(a)``); an explicit value wins (:mod:`fmu_src.electronics_options`).
"""

from fmu_src.electronics_options import OperatingPointOption
from fmu_src.slave_base import AlgorithmSlave, GyroSlaveBase
from reduced_order.models.electronics import SenseElectronics as SenseAlgorithm
from reduced_order.models.readout import Readout
from reduced_order.signals import SENSE_ELECTRONICS_NOISE_PARAMETERS, SENSE_ELECTRONICS_OPTIONS


class SenseElectronics(AlgorithmSlave, OperatingPointOption, GyroSlaveBase):
    """Sense chain: synchronous demodulation, low-pass, calibrated rates, force rebalance."""

    algorithm_class = SenseAlgorithm
    noise_parameters = SENSE_ELECTRONICS_NOISE_PARAMETERS
    options = SENSE_ELECTRONICS_OPTIONS
    readout_class = Readout
