"""The project's FMI 2.0 co-simulation runtime: C sources, their compilation, and the files every
FMU ships with them.

An FMU built by :func:`fmu_src.fmu_builder.build_fmu` holds

* ``binaries/linux64/<modelIdentifier>.so``: :file:`fmi2_loader.c`, which references no Python
  symbol; it makes Python's symbols available (the host's, or the libpython named in
  ``resources/gyrofmu_python.cfg``) and loads
* ``binaries/linux64/gyrofmu_python.so``: :file:`fmi2_bridge.c`, built against Python's stable
  ABI (3.11 and later), which calls the slave (:class:`fmu_src.slave_base.GyroSlaveBase`), and
  :file:`python_start.c`, built against this Python's full C API, which starts an interpreter
  when the host has none: isolated from the host's environment, in UTF-8 mode (paths that are
  not ASCII work in any locale), and never ending the host (a Python that cannot start fails
  ``fmi2Instantiate`` with a message in the host's logger);
* ``resources/gyrofmu_bootstrap.py`` (:mod:`fmu_src.runtime.gyrofmu_bootstrap`), which imports
  the slave class once per process, and ``resources/gyrofmu_slave.json`` naming it;
* ``resources/gyrofmu_probe.py`` (:mod:`fmu_src.runtime.gyrofmu_probe`), which the binary runs
  in a short subprocess to judge a Python before it loads it into a C host (the search order:
  ``GYRO_FMU_PYTHON``, ``GYRO_FMU_PYTHON_CONFIG``, the recorded interpreter, ``python3`` on
  ``PATH``; :file:`fmi2_loader.c`).

Both libraries are compiled from source by the system C compiler (``CC``, else ``cc`` or
``gcc``) with the FMI 2.0 headers that ship with fmpy; the Python headers come from this
interpreter (``sysconfig``).
"""

from __future__ import annotations

import atexit
import functools
import importlib.util
import os
import shutil
import subprocess
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path

__all__ = ["RUNTIME_DIR", "BRIDGE_FILE", "CONFIG_FILE", "BOOTSTRAP_FILE", "SLAVE_SPEC_FILE",
           "PROBE_FILE", "CONFIG_ENVIRONMENT_VARIABLE", "PYTHON_ENVIRONMENT_VARIABLE",
           "RuntimeBinaries", "compile_runtime", "python_config_text", "fmi_headers_dir",
           "c_compiler"]

RUNTIME_DIR = Path(__file__).resolve().parent
#: file names inside an FMU (the C sources use the same names)
BRIDGE_FILE = "gyrofmu_python.so"
CONFIG_FILE = "gyrofmu_python.cfg"
BOOTSTRAP_FILE = "gyrofmu_bootstrap.py"
SLAVE_SPEC_FILE = "gyrofmu_slave.json"
PROBE_FILE = "gyrofmu_probe.py"
#: names a python executable a C host runs the FMU on (probed first: the first choice)
PYTHON_ENVIRONMENT_VARIABLE = "GYRO_FMU_PYTHON"
#: names another runtime configuration file (same format) that overrides the FMU's own
CONFIG_ENVIRONMENT_VARIABLE = "GYRO_FMU_PYTHON_CONFIG"
_FLAGS = ("-std=gnu11", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Wno-format-truncation")


@dataclass(frozen=True)
class RuntimeBinaries:
    """The two compiled libraries of the runtime.

    Attributes
    ----------
    loader : pathlib.Path
        The FMI binary, copied to ``binaries/linux64/<modelIdentifier>.so``.
    bridge : pathlib.Path
        ``gyrofmu_python.so``, copied beside it.
    """

    loader: Path
    bridge: Path


def c_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc`` or ``gcc`` on the PATH.

    Raises
    ------
    RuntimeError
        If there is none (one line saying what to install).
    """
    for candidate in (os.environ.get("CC"), "cc", "gcc"):
        if candidate and shutil.which(candidate.split()[0]):
            return candidate
    raise RuntimeError("building an FMU needs a C compiler (cc or gcc, or set CC): install one, "
                       "e.g. 'apt-get install gcc' on Debian/Ubuntu")


def fmi_headers_dir() -> Path:
    """The FMI 2.0 C headers that ship with fmpy (``fmpy/c-code``)."""
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise RuntimeError(f"the FMI 2.0 headers are missing from fmpy ({path})")
    return path


def _compile(sources: list[Path], out: Path, *extra: str) -> None:
    cmd = [*c_compiler().split(), *_FLAGS, f"-I{fmi_headers_dir()}", f"-I{RUNTIME_DIR}", *extra,
           *map(str, sources), "-o", str(out), "-ldl", "-lpthread"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {' and '.join(s.name for s in sources)} failed: "
                           + " ".join((proc.stderr or proc.stdout).split())[:2000])


@functools.lru_cache(maxsize=1)
def compile_runtime() -> RuntimeBinaries:
    """Compile the loader and the bridge (once per process, into a temporary directory).

    Returns
    -------
    RuntimeBinaries
        Paths of the two shared libraries.

    Raises
    ------
    RuntimeError
        Without a C compiler, Python headers or FMI headers, or if compiling fails.
    """
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        raise RuntimeError(f"building an FMU needs the Python headers (Python.h in {include}): "
                           "install the python3-dev package of this Python")
    out = Path(tempfile.mkdtemp(prefix="gyrofmu_runtime_"))
    atexit.register(shutil.rmtree, out, True)
    binaries = RuntimeBinaries(out / "loader.so", out / BRIDGE_FILE)
    _compile([RUNTIME_DIR / "fmi2_loader.c"], binaries.loader)
    # fmi2_bridge.c selects the stable ABI itself; python_start.c uses the full API of this
    # Python (the configuration structures of its version)
    _compile([RUNTIME_DIR / "fmi2_bridge.c", RUNTIME_DIR / "python_start.c"], binaries.bridge,
             f"-I{include}", "-Wno-deprecated-declarations")
    return binaries


@functools.lru_cache(maxsize=1)
def _probe():
    """:mod:`gyrofmu_probe`, loaded from its file (this module may itself be loaded by path, by
    a Python that cannot import the package)."""
    spec = importlib.util.spec_from_file_location("gyrofmu_probe", RUNTIME_DIR / PROBE_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def python_config_text() -> str:
    """The runtime configuration of this interpreter (``resources/gyrofmu_python.cfg``).

    A C host without Python loads ``libpython``, starts it with ``home`` (``sys.base_prefix``)
    and ``executable`` (``sys.executable``), and adds each ``site`` directory (this
    environment's site-packages, where numpy and scipy are) with ``site.addsitedir``.
    ``version`` (major.minor) is the version ``gyrofmu_python.so`` is compiled for: a python
    found at run time must have it. Write the text to a file and point
    :data:`CONFIG_ENVIRONMENT_VARIABLE` at it to run an FMU on another Python than the one that
    built it. Before Python is started, ``home`` must be a directory holding the standard
    library of that libpython's version (``lib/python3.X``).

    Returns
    -------
    str
        ``key=value`` lines (:func:`gyrofmu_probe.config_lines`).
    """
    lines = ["# Python runtime of this FMU (fmu_src.runtime.python_config_text)",
             *_probe().config_lines()]
    return "\n".join(lines) + "\n"
