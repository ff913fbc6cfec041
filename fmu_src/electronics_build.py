"""Build ``DriveElectronics.fmu`` and ``SenseElectronics.fmu`` (called by
:func:`fmu_src.build.build_all`).

The parameter defaults of both FMUs are computed here, at build time, from the modal model of
the preset and the python-control loop designs
(:func:`reduced_order.analysis.loops.design_electronics`), and shipped as JSON in
``resources/``; the electronics code the slaves import (:mod:`reduced_order.models.electronics`,
numpy and scipy only) is vendored under package names unique to each FMU.

Beside the linear calibration each defaults file carries the operating point's
(``"_operating_point"``): the device with the tethers' stretching at the default amplitude
setpoint (:func:`reduced_order.models.operating_point.operating_point`), ``f_center = f_D(a)``
for the drive and ``scale_factor``, ``rebalance_scale_factor`` for the sense electronics,
which the FMUs' ``geometric_nonlinearity`` uses (:mod:`fmu_src.electronics_options`). A device
with an elastic rotor has no stretching terms and so no operating point: its calibrations there
are null, and the option is refused at initialisation.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.loops import design_electronics
from reduced_order.constants import FMU_STEP_SIZE, FMU_STOP_TIME
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.operating_point import operating_point
from reduced_order.physics.design import Design
from reduced_order.version import __version__

from .fmu_builder import FMU_SRC_DIR, build_fmu

__all__ = ["electronics_defaults", "build_drive_electronics", "build_sense_electronics",
           "build_electronics"]


def electronics_defaults(preset_name: str = "paper", design: Design | None = None
                         ) -> tuple[dict, dict, dict]:
    """(drive defaults, sense defaults, design report) from the loop designs for a preset, or
    for ``design`` (a preset with changed fields) when given; each defaults dict with the
    operating point's calibration at the setpoint (``"_operating_point"``)."""
    device = design or preset(preset_name)
    model = symmetric_modal_model(device)
    design = design_electronics(model)
    # an elastic rotor has no stretching terms: no operating point (null calibrations, which
    # the FMUs' geometric_nonlinearity refuses)
    point = (None if device.elastic_rotor else
             operating_point(model, geometric_nonlinearity(device), design.amplitude))
    step = {"_experiment": {"start_time": 0.0, "stop_time": FMU_STOP_TIME,
                            "step_size": FMU_STEP_SIZE}, "_preset": preset_name,
            "_version": __version__}
    noise = {"noise_enabled": 0}  # the other noise parameters start at their signal defaults
    return ({**design.drive_parameters(), **step, "_noise": noise,
             "_operating_point": {"f_center": point and point.drive_frequency_hz}},
            {**design.sense_parameters(False), **step, "_noise": noise,
             "_operating_point": {"scale_factor": point and point.scale_factor,
                                  "rebalance_scale_factor": point and
                                  point.rebalance_scale_factor}},
            {**design.to_dict(), "operating_point": point and point.to_dict()})


def _build(slave: str, stem: str, model_name: str, defaults: dict, report: dict, out_dir,
           runtime: str) -> Path:
    with tempfile.TemporaryDirectory(prefix=f"{stem}_build_") as tmp:
        # read by fmu_src.slave_base.AlgorithmSlave
        dfile = Path(tmp) / f"{model_name}_defaults.json"
        dfile.write_text(json.dumps(defaults, indent=1))
        rfile = Path(tmp) / f"{model_name}_design.json"
        rfile.write_text(json.dumps(report, indent=1, default=float))
        return build_fmu(FMU_SRC_DIR / slave, out_dir, [dfile, rfile], alias=stem,
                         runtime=runtime)


def build_drive_electronics(out_dir: str | os.PathLike, preset_name: str = "paper",
                            _defaults=None, runtime: str = "project") -> Path:
    """Build ``DriveElectronics.fmu`` into ``out_dir`` (FMI binary ``runtime``, see
    :func:`~fmu_src.fmu_builder.build_fmu`); returns its path."""
    drive, _, report = _defaults or electronics_defaults(preset_name)
    return _build("drive_electronics_slave.py", "driveelec", "DriveElectronics", drive, report,
                  out_dir, runtime)


def build_sense_electronics(out_dir: str | os.PathLike, preset_name: str = "paper",
                            _defaults=None, runtime: str = "project") -> Path:
    """Build ``SenseElectronics.fmu`` into ``out_dir`` (FMI binary ``runtime``, see
    :func:`~fmu_src.fmu_builder.build_fmu`); returns its path."""
    _, sense, report = _defaults or electronics_defaults(preset_name)
    return _build("sense_electronics_slave.py", "senseelec", "SenseElectronics", sense, report,
                  out_dir, runtime)


def build_electronics(out_dir: str | os.PathLike = "out/fmus", preset_name: str = "paper",
                      _defaults=None, runtime: str = "project") -> list[Path]:
    """Build both electronics FMUs (one design computation); returns their paths."""
    d = _defaults or electronics_defaults(preset_name)
    return [build_drive_electronics(out_dir, preset_name, d, runtime),
            build_sense_electronics(out_dir, preset_name, d, runtime)]
