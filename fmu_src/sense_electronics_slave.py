"""SenseElectronics: demodulation, rate estimates and force rebalance as an FMI 2.0 slave (SPEC 4).

The algorithm is :class:`reduced_order.models.electronics.SenseElectronics`, vendored into
``resources/`` with the signal declarations; the parameter defaults (scale factor from the modal
model, filter and force-rebalance gains from the python-control designs) are computed at build
time and read from ``resources/sense_electronics_defaults.json``.
"""

import json
from pathlib import Path

from senseelec_base.slave_base import AlgorithmSlave, GyroSlaveBase
from senseelec_model.models.electronics import SenseElectronics as SenseAlgorithm
from senseelec_model.version import __version__


class SenseElectronics(AlgorithmSlave, GyroSlaveBase):
    """Sense chain: synchronous demodulation, low-pass, calibrated rates, force rebalance."""

    version = __version__
    algorithm_class = SenseAlgorithm
    defaults = json.loads(Path(__file__).with_name("sense_electronics_defaults.json").read_text())
