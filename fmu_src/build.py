"""Build the project's FMUs: ``MemsGyro.fmu`` (and the electronics FMUs, see :func:`build_all`).

Each FMU ships the code it needs in ``resources/`` under package names unique to it, so it runs
where only numpy and scipy (and the importer) are installed, and several of our FMUs load in one
Python process.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from reduced_order import preset

from .electronics_build import build_electronics
from .fmu_builder import FMU_SRC_DIR, REDUCED_ORDER_DIR, build_fmu, vendor_base, vendor_package

__all__ = ["MEMS_GYRO_MODEL_MODULES", "build_mems_gyro", "build_all"]

#: reduced_order modules vendored into MemsGyro.fmu (numpy/scipy only)
MEMS_GYRO_MODEL_MODULES = (
    "version", "signals", "constants", "results", "physics.design", "physics.tether",
    "physics.modes", "physics.coupling", "physics.imperfect_tethers", "physics.imperfect_device",
    "models.modal_model", "models.reductors", "models.stepper", "models.random_stream",
    "models.noise",
)


def build_mems_gyro(out_dir: str | os.PathLike, preset_name: str = "paper") -> Path:
    """Build ``MemsGyro.fmu`` with the parameter defaults of ``preset_name``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    preset_name : str
        Preset whose (fitted) design gives the parameters' start values.

    Returns
    -------
    pathlib.Path
        The FMU file.
    """
    design = preset(preset_name)
    with tempfile.TemporaryDirectory(prefix="memsgyro_build_") as tmp:
        base = vendor_base("memsgyro_base", tmp)
        model = vendor_package(REDUCED_ORDER_DIR, MEMS_GYRO_MODEL_MODULES, "memsgyro_model", tmp)
        defaults = Path(tmp) / "memsgyro_defaults.json"
        defaults.write_text(json.dumps(design.parameter_values(), indent=1))
        return build_fmu(FMU_SRC_DIR / "mems_gyro_slave.py", out_dir, packages=[base, model],
                         resources=[defaults])


def build_all(out_dir: str | os.PathLike = "out/fmus") -> list[Path]:
    """Build every FMU of the project into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).

    Returns
    -------
    list of pathlib.Path
        The FMU files: ``MemsGyro.fmu`` first, then the electronics FMUs.
    """
    return [build_mems_gyro(out_dir), *build_electronics(out_dir)]
