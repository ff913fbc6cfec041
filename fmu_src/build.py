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

from reduced_order import __version__, preset

from .fmu_builder import FMU_SRC_DIR, build_fmu, vendor_base, vendor_package

__all__ = ["MEMS_GYRO_MODEL_MODULES", "build_mems_gyro", "build_all"]

_REDUCED_ORDER_DIR = Path(__file__).resolve().parent.parent / "reduced_order"
_TAG = __version__.replace(".", "_")
#: reduced_order modules vendored into MemsGyro.fmu (numpy/scipy only)
MEMS_GYRO_MODEL_MODULES = ("design", "tether", "modes", "coupling", "rom", "stepper", "imperfect")
_DESIGN_PARAMETERS = ("attach_radius", "tether_length", "thickness", "tether_width",
                      "youngs_modulus", "poissons_ratio", "shear_modulus", "density",
                      "shear_factor", "rotor_outer_radius", "rotor_fill_factor", "Q_drive",
                      "Q_tilt", "Q_bounce")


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
        base = vendor_base(f"memsgyro_fmubase_{_TAG}", tmp)
        model = vendor_package(_REDUCED_ORDER_DIR, MEMS_GYRO_MODEL_MODULES,
                               f"memsgyro_model_{_TAG}", tmp)
        defaults = Path(tmp) / "memsgyro_defaults.json"
        defaults.write_text(json.dumps({k: getattr(design, k) for k in _DESIGN_PARAMETERS},
                                       indent=1))
        return build_fmu(FMU_SRC_DIR / "mems_gyro_slave.py", out_dir, packages=[base, model],
                         resources=[defaults])


def build_all(out_dir: str | os.PathLike = "out/fmus") -> list[Path]:
    """Build every FMU of the project into ``out_dir``; returns their paths."""
    paths = [build_mems_gyro(out_dir)]
    try:
        from .electronics_build import build_electronics
    except ImportError:  # pragma: no cover - electronics not present
        return paths
    return paths + list(build_electronics(out_dir))
