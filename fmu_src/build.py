"""Build the project's FMUs: ``MemsGyro.fmu``, ``GyroSensor.fmu`` (and the electronics FMUs, see
:func:`build_all`).

:func:`build_all` also writes :data:`BUILD_STAMP_FILE` beside the FMUs: the package version and
the digest of the sources they were built from (:func:`source_digest`), so that a folder of FMUs
older than the sources is found (:func:`fmus_are_current`) and rebuilt instead of reused.

Each FMU ships the code it needs in ``resources/`` under package names unique to it, so it runs
where only numpy and scipy (and the importer) are installed, and several of our FMUs load in one
Python process.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

from reduced_order import preset
from reduced_order.files import write_text
from reduced_order.models.sensor import gyro_sensor_parameters
from reduced_order.version import __version__

from .electronics_build import build_electronics, electronics_defaults
from .fmu_builder import FMU_SRC_DIR, REDUCED_ORDER_DIR, build_fmu

__all__ = ["BUILD_STAMP_FILE",
           "FMU_NAMES", "build_mems_gyro", "gyro_sensor_defaults", "build_gyro_sensor",
           "slave_defaults", "build_all", "source_digest", "fmus_are_current"]

#: the FMUs of :func:`build_all`, in its order
FMU_NAMES = ("MemsGyro", "DriveElectronics", "SenseElectronics", "GyroSensor")
#: the file beside the FMUs of :func:`build_all` naming the sources they were built from
BUILD_STAMP_FILE = "fmus-build.json"
#: the source files an FMU is built from, by suffix (the model code, the slaves, the runtime,
#: and the code that computes the parameters' defaults)
_SOURCE_SUFFIXES = (".py", ".c", ".h")

def build_mems_gyro(out_dir: str | os.PathLike, preset_name: str = "paper",
                    runtime: str = "project") -> Path:
    """Build ``MemsGyro.fmu`` with the parameter defaults of ``preset_name``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    preset_name : str
        Preset whose (fitted) design gives the parameters' start values.
    runtime : str
        The FMI binary (:func:`~fmu_src.fmu_builder.build_fmu`).

    Returns
    -------
    pathlib.Path
        The FMU file.
    """
    with tempfile.TemporaryDirectory(prefix="memsgyro_build_") as tmp:
        defaults = Path(tmp) / "memsgyro_defaults.json"
        defaults.write_text(json.dumps(slave_defaults(defaults.name, preset_name), indent=1))
        return build_fmu(FMU_SRC_DIR / "mems_gyro_slave.py", out_dir, [defaults],
                         alias="memsgyro", runtime=runtime)


def gyro_sensor_defaults(preset_name: str = "paper", electronics: tuple | None = None) -> dict:
    """Parameter start values of ``GyroSensor.fmu``: the preset's design and the electronics
    of the python-control loop designs (those of the electronics FMUs), noise on.

    Parameters
    ----------
    preset_name : str
        Preset whose (fitted) design gives the device parameters.
    electronics : tuple, optional
        :func:`~fmu_src.electronics_build.electronics_defaults` of the preset, if already
        computed.
    """
    drive, sense, _ = electronics or electronics_defaults(preset_name)
    return {
        **preset(preset_name).parameter_values(),
        **gyro_sensor_parameters(drive, sense), "force_rebalance": 0,
        "scale_factor": 0.0, "rebalance_scale_factor": 0.0,  # 0: the nominal calibration
        "drive_phase": 0.0, "rate_step_kick": 0,
        "noise_enabled": 1,  # the other noise parameters start at their signal defaults
    }


def build_gyro_sensor(out_dir: str | os.PathLike, preset_name: str = "paper",
                      electronics: tuple | None = None, runtime: str = "project") -> Path:
    """Build ``GyroSensor.fmu`` with the parameter defaults of ``preset_name``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    preset_name : str
        Preset of the device and of the loop designs.
    electronics : tuple, optional
        :func:`~fmu_src.electronics_build.electronics_defaults` of the preset, if already
        computed.
    runtime : str
        The FMI binary (:func:`~fmu_src.fmu_builder.build_fmu`).

    Returns
    -------
    pathlib.Path
        The FMU file.
    """
    with tempfile.TemporaryDirectory(prefix="gyrosensor_build_") as tmp:
        defaults = Path(tmp) / "gyrosensor_defaults.json"
        defaults.write_text(json.dumps(slave_defaults(defaults.name, preset_name, electronics),
                                       indent=1))
        return build_fmu(FMU_SRC_DIR / "gyro_sensor_slave.py", out_dir, [defaults],
                         alias="gyrosensor", runtime=runtime)


def slave_defaults(file_name: str, preset_name: str = "paper",
                   electronics: tuple | None = None) -> dict:
    """The start values a build writes to ``resources/<file_name>`` beside a slave module
    (read by :func:`fmu_src.slave_base.build_defaults`).

    Parameters
    ----------
    file_name : str
        ``memsgyro_defaults.json``, ``gyrosensor_defaults.json``,
        ``DriveElectronics_defaults.json`` or ``SenseElectronics_defaults.json``.
    preset_name : str
        Preset of the device and of the loop designs.
    electronics : tuple, optional
        :func:`~fmu_src.electronics_build.electronics_defaults` of the preset, if already
        computed.
    """
    if file_name == "memsgyro_defaults.json":
        return preset(preset_name).parameter_values()
    if file_name == "gyrosensor_defaults.json":
        return gyro_sensor_defaults(preset_name, electronics)
    drive, sense, _ = electronics or electronics_defaults(preset_name)
    by_file = {"DriveElectronics_defaults.json": drive, "SenseElectronics_defaults.json": sense}
    if file_name not in by_file:
        raise ValueError(f"no slave reads defaults from {file_name!r}")
    return by_file[file_name]


def source_digest() -> str:
    """SHA-256 (hex) of the package version and of every source an FMU is built from: the
    Python and C files of ``reduced_order`` and ``fmu_src``.

    Returns
    -------
    str
        64 hexadecimal digits; any change of those files changes it.
    """
    h = hashlib.sha256(f"mems-gyro-fmu {__version__}".encode())
    for top in (REDUCED_ORDER_DIR, FMU_SRC_DIR):
        for f in sorted(top.rglob("*")):
            if f.suffix in _SOURCE_SUFFIXES and f.is_file() and "__pycache__" not in f.parts:
                h.update(f"{top.name}/{f.relative_to(top).as_posix()}".encode() + b"\0"
                         + f.read_bytes() + b"\0")
    return h.hexdigest()


def _stamp(runtime: str) -> dict:
    return {"version": __version__, "source_digest": source_digest(), "runtime": runtime,
            "fmus": [f"{name}.fmu" for name in FMU_NAMES]}


def fmus_are_current(out_dir: str | os.PathLike, runtime: str = "project") -> bool:
    """Whether ``out_dir`` holds every FMU of :func:`build_all`, built from the sources as they
    are now with FMI binary ``runtime`` (its :data:`BUILD_STAMP_FILE` names this version,
    :func:`source_digest` and the runtime).

    Parameters
    ----------
    out_dir : path
        A folder of FMUs.
    runtime : str
        The FMI binary they must have (:func:`~fmu_src.fmu_builder.build_fmu`).

    Returns
    -------
    bool
        False when an FMU or the stamp is missing, unreadable or from other sources.
    """
    folder = Path(out_dir)
    try:
        stamp = json.loads((folder / BUILD_STAMP_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return stamp == _stamp(runtime) and all((folder / f"{n}.fmu").is_file() for n in FMU_NAMES)


def build_all(out_dir: str | os.PathLike = "out/fmus", log=None, runtime: str = "project"
              ) -> list[Path]:
    """Build every FMU of the project into ``out_dir``, and the stamp of their sources.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    log : callable, optional
        ``log(message)``: a line before each FMU (each takes seconds).
    runtime : str
        The FMI binary: ``"project"`` (the project's runtime, default) or ``"pythonfmu"``
        (pythonfmu's builder and binary; :func:`~fmu_src.fmu_builder.build_fmu`).

    Returns
    -------
    list of pathlib.Path
        The FMU files: ``MemsGyro.fmu`` first, then the electronics FMUs and
        ``GyroSensor.fmu`` (:data:`FMU_NAMES`).
    """
    say = log or (lambda message: None)
    say("designing the electronics for the FMUs' defaults ...")
    electronics = electronics_defaults()
    say("building MemsGyro.fmu ...")
    paths = [build_mems_gyro(out_dir, runtime=runtime)]
    say("building DriveElectronics.fmu and SenseElectronics.fmu ...")
    paths += build_electronics(out_dir, _defaults=electronics, runtime=runtime)
    say("building GyroSensor.fmu ...")
    paths.append(build_gyro_sensor(out_dir, electronics=electronics, runtime=runtime))
    write_text(Path(out_dir) / BUILD_STAMP_FILE, json.dumps(_stamp(runtime), indent=1) + "\n")
    return paths
