"""DriveElectronics: the drive loop (PLL + AGC) as an FMI 2.0 co-simulation slave (SPEC 4).

The algorithm is :class:`reduced_order.models.electronics.DriveElectronics`, vendored into
``resources/`` with the signal declarations; the parameter defaults are the python-control loop
designs of the preset (:func:`reduced_order.analysis.loops.design_electronics`), computed at build
time and read from ``resources/drive_electronics_defaults.json``.
"""

import json
from pathlib import Path

from driveelec_base.slave_base import AlgorithmSlave, GyroSlaveBase
from driveelec_model.models.electronics import DriveElectronics as DriveAlgorithm
from driveelec_model.signals import (DRIVE_ELECTRONICS_INPUTS, DRIVE_ELECTRONICS_OUTPUTS,
                                     DRIVE_ELECTRONICS_PARAMETERS)
from driveelec_model.version import __version__


class DriveElectronics(AlgorithmSlave, GyroSlaveBase):
    """Drive loop electronics: PLL locked onto the drive resonance, AGC on the amplitude."""

    description = ("Gyroscope drive electronics: PLL (phase detector, PI loop filter, NCO) locked "
                   "onto the drive resonance and AGC holding the drive amplitude; loop gains from "
                   "python-control designs")
    author = "mems-gyro-fmu"
    version = __version__
    parameter_signals = DRIVE_ELECTRONICS_PARAMETERS
    input_signals = DRIVE_ELECTRONICS_INPUTS
    output_signals = DRIVE_ELECTRONICS_OUTPUTS
    integer_parameters = ("lpf_order",)
    defaults = json.loads(Path(__file__).with_name("drive_electronics_defaults.json").read_text())

    def make_algorithm(self, parameters: dict) -> DriveAlgorithm:
        return DriveAlgorithm.from_parameters(parameters)
