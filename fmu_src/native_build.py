"""Build the native FMUs: the device designed in Python, each step in the project's C.

``gyro-fmu build --native`` (:func:`build_native_all`) builds, for one device (a preset with
``--set`` overrides and ``--perturb`` tether deviations), ``MemsGyro.fmu`` (the linear model),
``DriveElectronics.fmu``, ``SenseElectronics.fmu`` and ``GyroSensor.fmu`` whose binaries load no
Python. For each FMU (a :class:`~fmu_src.native.spec.NativeSpec`):

1. the build-time value of every parameter (:func:`native_values`): the Python FMU's defaults
   for the device, with the python-control loop designs of that device;
2. the variables: those of the Python FMU of the same name (names, units, ranges, defaults),
   the parameters designed at build time as constants;
3. the data file ``<ModelIdentifier>_data.c``: the variable table, the GUID and the device's
   baked data (:attr:`NativeSpec.data`);
4. ``sources/``: the FMI core (``native_fmu.c``), the linear algebra, the model's C and the data
   file, the headers, listed in ``modelDescription.xml``'s ``<SourceFiles>`` (so ``fmpy
   compile`` and any importer can build them);
5. ``binaries/linux64/<id>.so`` with the C compiler of the Python FMUs' runtime (``$CC``, else
   ``cc`` or ``gcc``), and ``binaries/win64/<id>.dll``
   with ``x86_64-w64-mingw32-gcc`` when that is installed (otherwise a warning).

The compiler flags keep IEEE double arithmetic (``-ffp-contract=off``, no fast-math), so the
linux64 and win64 binaries compute the same numbers.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import math
import os
import shutil
import subprocess
import tempfile
import uuid
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.files import write_whole
from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import parse_perturbations
from reduced_order.physics.presets import preset
from reduced_order.signals import TETHER_DEVIATION_FIELDS

from .build import FMU_NAMES, gyro_sensor_defaults
from .model_description import model_description
from .native.spec import NativeSpec
from .runtime import c_compiler, fmi_headers_dir
from .slave_base import VALUE_LIMIT

__all__ = ["NATIVE_DIR", "CORE_SOURCES", "NATIVE_FMUS", "WINDOWS_COMPILER",
           "native_values", "native_variables", "data_source", "build_native_fmu",
           "build_native_all", "native_spec"]

#: the C sources of the native FMUs
NATIVE_DIR = Path(__file__).resolve().parent / "native"
#: the C files every native FMU is compiled from, besides its model's and its data file
CORE_SOURCES = ("native_fmu.c", "native_linalg.c")
#: the FMI 2.0 headers (the standard's, as fmpy ships them) copied into ``sources/``
_FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: the C compiler of the win64 binaries (the linux64 one: :func:`fmu_src.runtime.c_compiler`)
WINDOWS_COMPILER = "x86_64-w64-mingw32-gcc"
_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra")
#: the native FMUs, in build order: every FMU of the project
NATIVE_FMUS = FMU_NAMES
#: ``module:attribute`` of each native FMU's NativeSpec
_SPECS = {
    "MemsGyro": "fmu_src.native.memsgyro_data:MEMS_GYRO",
    "DriveElectronics": "fmu_src.native.electronics_data:DRIVE_ELECTRONICS",
    "SenseElectronics": "fmu_src.native.electronics_data:SENSE_ELECTRONICS",
    "GyroSensor": "fmu_src.native.gyrosensor_data:GYRO_SENSOR",
}
_NV = {"Real": "NV_REAL", "Integer": "NV_INTEGER", "Boolean": "NV_BOOLEAN"}
_CAUSALITY = {"parameter": "NV_PARAMETER", "calculatedParameter": "NV_CALCULATED",
              "input": "NV_INPUT", "output": "NV_OUTPUT", "local": "NV_LOCAL"}
_VARIABILITY = {"constant": "NV_CONSTANT", "fixed": "NV_FIXED", "tunable": "NV_TUNABLE",
                "discrete": "NV_DISCRETE", "continuous": "NV_CONTINUOUS"}


def _load(target: str) -> Any:
    module, _, attribute = target.partition(":")
    return getattr(importlib.import_module(module), attribute)


def native_spec(name: str) -> NativeSpec:
    """The :class:`NativeSpec` of the native FMU ``name`` (one of :data:`NATIVE_FMUS`)."""
    return _load(_SPECS[name])


def native_values(spec: NativeSpec, preset_name: str = "paper",
                  overrides: Mapping[str, float] | None = None,
                  perturbations: Sequence[str] | None = None, *,
                  design: Design | None = None) -> dict[str, Any]:
    """The build-time value of every parameter of the Python FMU ``spec.slave`` for one device.

    Parameters
    ----------
    spec : NativeSpec
        The native FMU.
    preset_name : str
        The preset of the device and of the loop designs.
    overrides : mapping, optional
        Design fields to change (``--set``), SI units.
    perturbations : sequence of str, optional
        Tether deviations (``--perturb``, e.g. ``tether1.width=-1%``).
    design : Design, optional
        The device's design, instead of the preset with ``overrides``.

    Returns
    -------
    dict
        Parameter name to value (SI units; Integer and Boolean values as int); for the
        electronics also ``"_operating_point"``: the operating point's calibration of the
        defaults file (:func:`~fmu_src.electronics_build.electronics_defaults`), which their
        ``geometric_nonlinearity`` bakes (not a parameter).
    """
    if design is None:
        design = preset(preset_name)
        if overrides:
            design = design.replace(**dict(overrides))
    slave = _load(spec.slave)
    values = {v.name: v.start for v in slave.variables if v.causality == "parameter"}
    names = set(values)
    extra = {}
    if {"agc_kp", "fr_kp", "pll_kp"} & names:  # the loops are designed for this device
        drive, sense, report = _loop_defaults(preset_name, design)
        if spec.name == "GyroSensor":
            values.update(gyro_sensor_defaults(preset_name, (drive, sense, report)))
        else:
            chosen = drive if "pll_kp" in names else sense
            values.update(chosen)
            extra["_operating_point"] = dict(chosen["_operating_point"])
    values.update({k: v for k, v in design.parameter_values().items() if k in names})
    deviations = parse_perturbations(perturbations, design)
    for name, j, kind in TETHER_DEVIATION_FIELDS:
        if name in names:
            values[name] = float(getattr(deviations[j - 1], kind))
    return {**{k: v for k, v in values.items() if k in names}, **extra}


@functools.lru_cache(maxsize=4)
def _loop_defaults(preset_name: str, design: Design) -> tuple[dict, dict, dict]:
    """The loop designs of a device, once per build of its FMUs."""
    from .electronics_build import electronics_defaults

    return electronics_defaults(preset_name, design)


def native_variables(spec: NativeSpec, values: Mapping[str, Any]) -> list:
    """The native FMU's variables: the Python FMU's, with the build-time values as starts and
    the parameters designed at build time as constants (``causality="local"``)."""
    slave = _load(spec.slave)
    out = []
    for var in slave.variables:
        if var.name in spec.removed:
            continue
        if var.name in spec.constant_parameters:
            var = dataclasses.replace(var, causality="local", variability="constant",
                                      initial="exact", start=float(values[var.name]))
        elif var.causality == "parameter":
            var = dataclasses.replace(var, start=float(values[var.name]))
        out.append(var)
    return out


def _c_number(x: float) -> str:
    x = float(x)
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    if not math.isfinite(x):
        raise ValueError("baked data must be finite")
    return repr(x)


def _c_name(name: str) -> str:
    if not (name.isidentifier() and name.isascii()):
        raise ValueError(f"{name!r} is not a C identifier")
    return name


def data_source(variables: Sequence[Any], input_derivatives: Sequence[str], guid: str,
                data: Mapping[str, Any]) -> str:
    """The text of ``<ModelIdentifier>_data.c``: the GUID, the variable table in value
    reference order and the baked data (a float is a ``const double``, an int a ``const int``,
    an array a ``const double[]`` in row-major order)."""
    lines = ["/* Written by the native build: this FMU's variables and its device's data. */",
             "#include <math.h>", '#include "native_model.h"', "",
             f'const char NATIVE_GUID[] = "{guid}";',
             f"const int NATIVE_N_VARIABLES = {len(variables)};",
             f"const double NATIVE_VALUE_LIMIT = {_c_number(VALUE_LIMIT)};",
             "const NvVariable NATIVE_VARIABLES[] = {"]
    for v in variables:
        low, high = v.bounds
        start = 0.0 if v.start is None else v.start
        lines.append(f'    {{"{_c_name(v.name)}", {_NV[v.type]}, {_CAUSALITY[v.causality]}, '
                     f"{_VARIABILITY[v.fmi_variability]}, {_c_number(start)}, "
                     f"{_c_number(low)}, {_c_number(high)}, "
                     f"{int(v.name in input_derivatives)}}},")
    lines.append("};")
    for name, value in data.items():
        name = _c_name(name)
        if isinstance(value, (bool, int, np.integer)):
            lines.append(f"const int {name} = {int(value)};")
        elif isinstance(value, (float, np.floating)):
            lines.append(f"const double {name} = {_c_number(value)};")
        else:
            flat = np.asarray(value, dtype=float).ravel()
            if flat.size == 0:
                flat = np.zeros(1)
            body = ",\n    ".join(", ".join(_c_number(x) for x in flat[i:i + 4])
                                  for i in range(0, flat.size, 4))
            lines.append(f"const double {name}[{flat.size}] = {{\n    {body}\n}};")
    return "\n".join(lines) + "\n"


def _description_class(spec: NativeSpec, variables: Sequence[Any]) -> type:
    """What :func:`~fmu_src.model_description.model_description` reads of a slave class, for
    the native variables (value reference = position in the table)."""
    slave = _load(spec.slave)
    index = {v.name: i for i, v in enumerate(variables)}
    return type(slave.__name__, (), {
        "variables": tuple(variables),
        "description": f"{slave.description} (native C, no Python at run time)",
        "author": slave.author, "version": slave.version,
        "default_experiment": slave.default_experiment,
        "input_derivatives": tuple(n for n in slave.input_derivatives if n in index),
        "value_reference": classmethod(lambda cls, name: index[name]),
    })


def _compile(compiler: str, sources: Path, files: Sequence[str], target: Path,
             windows: bool) -> None:
    """Compile the shared library ``target`` from ``files`` in ``sources``."""
    flags = [*_FLAGS, "-shared", f"-I{sources}"]
    flags += ["-static-libgcc"] if windows else ["-fPIC", "-fvisibility=hidden"]
    command = [*compiler.split(), *flags, "-o", str(target), *(str(sources / f) for f in files)]
    if not windows:
        command.append("-lm")
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{compiler} failed to build {target.name}:\n{done.stderr.strip()}")


def build_native_fmu(spec: NativeSpec, out_dir: str | os.PathLike,
                     values: Mapping[str, Any], *, windows: bool | None = None) -> Path:
    """Build one native FMU.

    Parameters
    ----------
    spec : NativeSpec
        The FMU.
    out_dir : path
        Output folder (created).
    values : mapping
        The build-time value of every parameter (:func:`native_values`).
    windows : bool, optional
        Build ``binaries/win64`` too; default: when ``x86_64-w64-mingw32-gcc`` is installed
        (without it a warning says that the FMU has no win64 binary).

    Returns
    -------
    pathlib.Path
        ``<out_dir>/<name>.fmu``.

    Raises
    ------
    RuntimeError
        If a compiler fails or there is none (:func:`~fmu_src.runtime.c_compiler`).
    """
    linux_compiler = c_compiler()
    if windows is None:
        windows = shutil.which(WINDOWS_COMPILER) is not None
        if not windows:
            warnings.warn(f"{WINDOWS_COMPILER} is not installed: the native FMUs get no win64 "
                          "binary (apt-get install gcc-mingw-w64-x86-64)", stacklevel=2)
    variables = native_variables(spec, values)
    description = _description_class(spec, variables)
    data = spec.data(dict(values))
    draft = data_source(variables, description.input_derivatives, "", data)
    files = [*CORE_SOURCES, *spec.sources, f"{spec.name}_data.c"]
    digest = hashlib.sha256(draft.encode())
    for name in files[:-1]:
        digest.update((NATIVE_DIR / name).read_bytes())
    guid = str(uuid.UUID(digest.hexdigest()[:32]))
    xml = model_description(description, spec.name, guid, source_files=files)
    with tempfile.TemporaryDirectory(prefix=f"native_{spec.name}_") as tmp:
        stage = Path(tmp)
        sources = stage / "sources"
        sources.mkdir()
        for name in [*files[:-1], *(p.name for p in NATIVE_DIR.glob("*.h"))]:
            shutil.copy2(NATIVE_DIR / name, sources / name)
        for name in _FMI_HEADERS:
            shutil.copy2(fmi_headers_dir() / name, sources / name)
        (sources / files[-1]).write_text(data_source(variables, description.input_derivatives,
                                                     guid, data), encoding="utf-8")
        platforms = [("linux64", linux_compiler, ".so")]
        if windows:
            platforms.append(("win64", WINDOWS_COMPILER, ".dll"))
        for platform, compiler, suffix in platforms:
            (stage / "binaries" / platform).mkdir(parents=True)
            _compile(compiler, sources, files,
                     stage / "binaries" / platform / f"{spec.name}{suffix}",
                     windows=platform == "win64")
        members = sorted(p for p in stage.rglob("*") if p.is_file())

        def pack(f: Any) -> None:
            with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", xml)
                for path in members:
                    z.write(path, path.relative_to(stage).as_posix())

        return write_whole(Path(out_dir) / f"{spec.name}.fmu", pack)


def build_native_all(out_dir: str | os.PathLike, preset_name: str = "paper",
                     overrides: Mapping[str, float] | None = None,
                     perturbations: Sequence[str] | None = None, log=None) -> list[Path]:
    """Build the four native FMUs of one device (:data:`NATIVE_FMUS`).

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    preset_name, overrides, perturbations
        The device (:func:`native_values`).
    log : callable, optional
        ``log(message)`` before each FMU.

    Returns
    -------
    list of pathlib.Path
        The FMU files, in :data:`NATIVE_FMUS` order.
    """
    say = log or (lambda message: None)
    paths = []
    for name in NATIVE_FMUS:
        spec = native_spec(name)
        say(f"building native {name}.fmu ...")
        paths.append(build_native_fmu(spec, out_dir, native_values(spec, preset_name, overrides,
                                                                  perturbations)))
    return paths
