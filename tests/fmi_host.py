"""Compile and run the project's own FMI 2.0 co-simulation host (``tests/fmi_host/fmi_host.c``).

The host loads an FMU binary with ``dlopen`` (its Windows build: ``LoadLibraryExW``) and runs a
fixed experiment (a *plan*) from a process started with an empty environment (``env -i``): the
check that an FMU binary needs neither ``LD_PRELOAD`` nor ``PYTHONPATH``. :func:`run_fmpy` runs
the same experiment in this process with :class:`fmpy.fmi2.FMU2Slave`, the reference the host's
results are compared with.

* :func:`compile_host` -- build the host with the system C compiler (FMI headers from fmpy).
* :func:`compile_windows_host` -- build ``fmi_host.exe`` with mingw-w64 (static: it needs no
  mingw DLL), the host that runs an FMU's ``binaries/win64`` DLL under wine.
* :func:`run_host` -- extract an FMU, write the plan, run the host, parse its CSV output;
  ``platform="win64"`` runs the Windows host on the FMU's win64 binary under wine.
* :func:`run_fmpy` -- the same experiment with fmpy.
* :func:`wine_prefix`, :func:`stop_wine` -- a private wine prefix (never ``~/.wine``) and the
  end of its wineserver.

Both runs use one calling sequence: instantiate (co-simulation, not visible, logging on), setup
experiment (no tolerance, start 0, no stop time), enter initialisation mode, the parameters, exit
initialisation mode, the outputs at t = 0, then per step k: set the inputs of row k, ``doStep(k*h,
h)``, get the outputs; terminate, free the instance.

:func:`run_host` can also replace the FMU's Python runtime configuration
(``resources/gyrofmu_python.cfg``), let the host try ``fmi2Instantiate`` with other resource
folders first, expect the experiment's ``fmi2Instantiate`` to fail (the host then exits 0: it
carried on), and record ``fmi2GetRealStatus(fmi2LastSuccessfulTime)`` beside the outputs.

Under wine (``platform="win64"``) the host gets Windows paths: wine's drive ``Z:`` is the root
of the Unix file system (``/a/b`` is ``Z:\\a\\b``, as ``winepath -w`` says), the resource URI is
``file:///Z:/a/b/resources``; the environment is the empty one plus ``PATH=/usr/bin:/bin``,
``WINEPREFIX`` (a private prefix), ``WINEDEBUG=-all`` and ``LC_ALL=C.UTF-8`` (wine reads its
command line in the locale's character set). The host's output goes to files, not pipes:
wine's services inherit the descriptors of the first wine process of a prefix and keep running
a few seconds after it. A prefix's first run sets it up (about 6 s); a run while its
wineserver still runs (about 3 s after the last) starts in well under a second.
"""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path, PurePosixPath, PureWindowsPath

import numpy as np

from fmu_src.native_build import WINDOWS_COMPILER
from fmu_src.runtime import c_compiler, fmi_headers_dir

#: the host's C source
HOST_SOURCE = Path(__file__).resolve().parent / "fmi_host" / "fmi_host.c"

#: exit statuses of the host
EXIT_OK, EXIT_USAGE, EXIT_FMI_STATUS, EXIT_LOAD = 0, 1, 2, 3

#: the key of fmi2GetRealStatus(fmi2LastSuccessfulTime) in the outputs of :func:`run_host`
LAST_SUCCESSFUL_TIME = "lastSuccessfulTime"

#: the cross compiler of the Windows host, and the programs that run it
WINE, WINESERVER = "wine", "wineserver"

#: the platforms :func:`run_host` runs: the FMU binary folder and the binary's suffix
PLATFORMS = {"linux64": ".so", "win64": ".dll"}

__all__ = ["HOST_SOURCE", "EXIT_OK", "EXIT_USAGE", "EXIT_FMI_STATUS", "EXIT_LOAD",
           "LAST_SUCCESSFUL_TIME", "WINDOWS_COMPILER", "WINE", "WINESERVER", "PLATFORMS",
           "compile_host", "compile_windows_host", "windows_path", "wine_environment",
           "wine_prefix", "stop_wine", "run_host", "run_fmpy"]


def compile_host(build_dir: str | os.PathLike) -> Path:
    """Compile the host into ``build_dir`` and return the executable's path.

    Uses the compiler and the FMI headers the FMU build uses (:mod:`fmu_src.runtime`) with
    ``-std=c99 -O2 -Wall -Wextra -Werror``. Compiles on every call: callers cache the result (the
    tests use a session-scoped fixture).

    Raises
    ------
    RuntimeError
        No C compiler, or the compilation failed (with the compiler's messages).
    """
    return _compile_host(c_compiler().split(), Path(build_dir) / "fmi_host", ["-ldl"], "")


def _compile_host(compiler: list[str], exe: Path, tail: list[str], what: str) -> Path:
    """Compile :data:`HOST_SOURCE` into ``exe`` with ``-std=c99 -O2 -Wall -Wextra -Werror`` and
    fmpy's FMI headers; ``tail``: the options after the source (libraries)."""
    exe.parent.mkdir(parents=True, exist_ok=True)
    cmd = [*compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{fmi_headers_dir()}",
           str(HOST_SOURCE), *tail, "-o", str(exe)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        raise RuntimeError(f"compiling the {what}FMI host failed ({' '.join(cmd)}):\n"
                           f"{out.stdout}{out.stderr}")
    return exe


def compile_windows_host(build_dir: str | os.PathLike) -> Path:
    """Compile the Windows host ``build_dir/fmi_host.exe`` with mingw-w64 and return its path.

    ``x86_64-w64-mingw32-gcc -std=c99 -O2 -Wall -Wextra -Werror -static`` (the C runtime linked
    in: the executable needs no mingw DLL, only the system's), the FMI headers of fmpy,
    ``-lshell32`` (CommandLineToArgvW). Compiles on every call.

    Raises
    ------
    RuntimeError
        mingw-w64 is not installed, or the compilation failed (with the compiler's messages).
    """
    if shutil.which(WINDOWS_COMPILER) is None:
        raise RuntimeError(f"{WINDOWS_COMPILER} is not installed "
                           "(apt-get install gcc-mingw-w64-x86-64)")
    return _compile_host([WINDOWS_COMPILER, "-static"], Path(build_dir) / "fmi_host.exe",
                         ["-lshell32"], "Windows ")


# ------------------------------------------------------------------------------------------------
# wine

def windows_path(path: str | os.PathLike) -> str:
    """The path of a Unix file as a program under wine names it: ``Z:`` is the root (wine's
    default drive mapping; the answer of ``winepath -w`` for an absolute path)."""
    parts = PurePosixPath(os.path.abspath(path)).parts[1:]
    return str(PureWindowsPath("Z:\\", *parts))


def wine_environment(prefix: str | os.PathLike, base: dict | None = None) -> dict:
    """The environment of a wine process: ``base`` (default: ``PATH=/usr/bin:/bin`` alone)
    with ``WINEPREFIX=prefix``, and ``WINEDEBUG=-all`` and ``LC_ALL=C.UTF-8`` unless ``base``
    sets them (wine reads the Unix command line in the locale's character set: without a
    UTF-8 locale a path that is not ASCII reaches the program mangled)."""
    env = {"PATH": "/usr/bin:/bin"} if base is None else dict(base)
    env["WINEPREFIX"] = str(Path(prefix).resolve())
    env.setdefault("WINEDEBUG", "-all")
    if not any(env.get(k) for k in ("LC_ALL", "LC_CTYPE", "LANG")):
        env["LC_ALL"] = "C.UTF-8"
    return env


def stop_wine(prefix: str | os.PathLike, timeout: float = 60.0) -> None:
    """Wait for the wineserver of ``prefix`` (and so its services) to end by itself, a few
    seconds after the last wine process; ``wineserver -k`` if it has not by ``timeout``."""
    env = wine_environment(prefix)
    try:
        subprocess.run([WINESERVER, "-w"], env=env, stdin=subprocess.DEVNULL,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout,
                       check=False)
    except subprocess.TimeoutExpired:
        subprocess.run([WINESERVER, "-k"], env=env, stdin=subprocess.DEVNULL,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout,
                       check=False)


def wine_prefix(directory: str | os.PathLike, timeout: float = 300.0) -> Path:
    """Set up a wine prefix in ``directory`` (created; ``wineboot --init``, about 6 s and some
    600 MB) and return it. Its wineserver is still running on return (for the next seconds):
    :func:`stop_wine` waits for it.

    Raises
    ------
    RuntimeError
        wine is not installed, or ``wineboot`` failed.
    """
    if shutil.which(WINE) is None or shutil.which(WINESERVER) is None:
        raise RuntimeError("wine is not installed (apt-get install wine wine64)")
    prefix = Path(directory).resolve()
    prefix.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryFile() as log:
        done = subprocess.run([WINE, "wineboot", "--init"], env=wine_environment(prefix),
                              stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                              timeout=timeout, check=False)
        log.seek(0)
        text = log.read().decode("utf-8", "replace")
    if done.returncode != 0 or not (prefix / "drive_c" / "windows").is_dir():
        raise RuntimeError(f"wineboot --init in {prefix} failed ({done.returncode}):\n{text}")
    return prefix


_DEFAULT_PREFIX: list[Path] = []


def _default_wine_prefix() -> Path:
    """A wine prefix of this process (a temporary folder, removed at exit)."""
    if not _DEFAULT_PREFIX:
        folder = Path(tempfile.mkdtemp(prefix="fmi_host_wine_"))

        def remove() -> None:
            stop_wine(folder)
            shutil.rmtree(folder, ignore_errors=True)

        atexit.register(remove)
        _DEFAULT_PREFIX.append(wine_prefix(folder))
    return _DEFAULT_PREFIX[0]


def _run_to_files(args: list, env: dict | None, cwd: Path,
                  timeout: float) -> subprocess.CompletedProcess:
    """``subprocess.run`` with stdout and stderr in files (read back as text): the run ends
    when the process does, not when every inheritor of a pipe has closed it."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        done = subprocess.run(args, stdin=subprocess.DEVNULL, stdout=out, stderr=err, env=env,
                              cwd=cwd, timeout=timeout, check=False)
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(args, done.returncode,
                                           out.read().decode("utf-8", "replace"),
                                           err.read().decode("utf-8", "replace"))


# ------------------------------------------------------------------------------------------------
# the experiment

def _variables(md) -> dict:
    return {v.name: v for v in md.modelVariables}


def _lookup(variables: dict, name: str, what: str):
    try:
        return variables[name]
    except KeyError:
        raise KeyError(f"the FMU has no variable {name!r} (wanted as {what})") from None


def _check_real(var, what: str) -> None:
    if var.type != "Real":
        raise TypeError(f"{what} {var.name!r} is a {var.type}; only Real {what}s are supported")


def _input_matrix(inputs: dict, n: int) -> np.ndarray:
    """The inputs as an (n, len(inputs)) float array, one row per step."""
    cols = []
    for name, values in inputs.items():
        a = np.asarray(values, dtype=float)
        if a.shape != (n,):
            raise ValueError(f"input {name!r}: expected {n} values (one per step), "
                             f"got shape {a.shape}")
        cols.append(a)
    return np.column_stack(cols) if cols else np.zeros((n, 0))


def _plan_text(md, params: dict, inputs: dict, outputs: list, h: float, n: int) -> str:
    variables = _variables(md)
    lines = []
    for name, value in params.items():
        var = _lookup(variables, name, "a parameter")
        if var.type == "Real":
            lines.append(f"param,real,{var.valueReference},{float(value)!r}")
        elif var.type in ("Integer", "Enumeration"):
            lines.append(f"param,integer,{var.valueReference},{int(value)}")
        elif var.type == "Boolean":
            lines.append(f"param,boolean,{var.valueReference},{int(bool(value))}")
        else:
            raise TypeError(f"parameter {name!r}: the host cannot set a {var.type}")
    lines.append(f"step,{float(h)!r},{int(n)}")
    in_vars = [_lookup(variables, name, "an input") for name in inputs]
    out_vars = [_lookup(variables, name, "an output") for name in outputs]
    for var in in_vars:
        _check_real(var, "input")
    for var in out_vars:
        _check_real(var, "output")
    lines.append(",".join(["inputs", *(str(v.valueReference) for v in in_vars)]))
    lines.append(",".join(["outputs", *(str(v.valueReference) for v in out_vars)]))
    for row in _input_matrix(inputs, n):
        lines.append(",".join(["u", *(repr(float(x)) for x in row)]))
    return "\n".join(lines) + "\n"


def _parse_output(path: Path, outputs: list) -> tuple[np.ndarray, dict]:
    """Parse the host's CSV; whatever rows exist (a failed run may leave none)."""
    empty = np.zeros(0)
    text = path.read_text() if path.is_file() else ""
    rows = [line for line in text.splitlines() if line]
    if not rows:
        return empty, {name: empty.copy() for name in outputs}
    header = rows[0].split(",")
    if header[-1] == LAST_SUCCESSFUL_TIME:
        outputs = [*outputs, LAST_SUCCESSFUL_TIME]
    if header[0] != "time" or len(header) != len(outputs) + 1:
        raise ValueError(f"unexpected header in {path}: {rows[0]!r}")
    data = np.array([[float(x) for x in row.split(",")] for row in rows[1:]], dtype=float)
    data = data.reshape(len(rows) - 1, len(outputs) + 1)
    return data[:, 0].copy(), {name: data[:, i + 1].copy() for i, name in enumerate(outputs)}


def run_host(host: str | os.PathLike, fmu_path: str | os.PathLike, params: dict,
             inputs: dict, outputs: list, h: float, n: int, workdir: str | os.PathLike,
             env: dict | None = None, *, config: str | None = None,
             attempts: Sequence[str | os.PathLike] = (), expect_instance: bool = True,
             last_successful_time: bool = False, platform: str = "linux64",
             wine_prefix: str | os.PathLike | None = None,
             ) -> tuple[np.ndarray, dict, subprocess.CompletedProcess]:
    """Run an experiment on ``fmu_path`` with the compiled host.

    Parameters
    ----------
    host : path
        The host executable (:func:`compile_host`; :func:`compile_windows_host` for
        ``platform="win64"``).
    fmu_path : path
        The ``.fmu`` file; extracted into ``workdir/<name>``.
    params : dict
        Start values by variable name, set in initialisation mode (type from modelDescription).
    inputs : dict of str to numpy.ndarray
        Real inputs by name, ``n`` values each (row k is set before step k).
    outputs : list of str
        Real outputs (or calculated parameters) to record.
    h, n : float, int
        Communication step size [s] and number of steps.
    workdir : path
        Folder for the extracted FMU, ``plan.csv`` and ``out.csv``.
    env : dict, optional
        Environment of the host. Default (None): run it as ``env -i HOST ...``, an empty one
        (under wine: :func:`wine_environment`; a given ``env`` gets ``WINEPREFIX`` and
        ``WINEDEBUG`` added).
    config : str, optional
        Text that replaces the extracted FMU's ``resources/gyrofmu_python.cfg``.
    attempts : sequence of paths
        Resource folders: the host calls ``fmi2Instantiate`` with each (as a file URI) before
        the experiment's own, frees an instance it gets, and reports each outcome on stderr.
    expect_instance : bool
        False: the experiment's ``fmi2Instantiate`` is to return NULL; the host then exits 0
        (and 2 if it got an instance).
    last_successful_time : bool
        Record ``fmi2GetRealStatus(fmi2LastSuccessfulTime)`` at t = 0 and after each step, as
        the output :data:`LAST_SUCCESSFUL_TIME`.
    platform : str
        ``"linux64"``: the host runs ``binaries/linux64/<id>.so``. ``"win64"``: the Windows
        host runs ``binaries/win64/<id>.dll`` as ``wine HOST ...`` with Windows paths.
    wine_prefix : path, optional
        The wine prefix for ``"win64"`` (:func:`wine_prefix`); default: one of this process,
        set up on first use in a temporary folder and removed at exit.

    Returns
    -------
    time : numpy.ndarray
        ``n + 1`` times (0, h, ..., n*h); fewer (or none) if the run failed.
    outputs : dict of str to numpy.ndarray
        The outputs at those times (and :data:`LAST_SUCCESSFUL_TIME` if recorded).
    process : subprocess.CompletedProcess
        The host's exit status and its stdout/stderr (text); not checked here.
    """
    from fmpy import read_model_description

    fmu_path = Path(fmu_path)
    workdir = Path(workdir)
    unzipdir = workdir / fmu_path.stem
    if unzipdir.exists():
        shutil.rmtree(unzipdir)
    unzipdir.mkdir(parents=True)
    with zipfile.ZipFile(fmu_path) as z:
        z.extractall(unzipdir)
    md = read_model_description(str(unzipdir / "modelDescription.xml"))
    if md.coSimulation is None:
        raise ValueError(f"{fmu_path.name} has no CoSimulation interface")
    if platform not in PLATFORMS:
        raise ValueError(f"platform {platform!r}: expected one of {sorted(PLATFORMS)}")
    wine = platform == "win64"
    binary = (unzipdir / "binaries" / platform
              / f"{md.coSimulation.modelIdentifier}{PLATFORMS[platform]}")
    if not binary.is_file():
        raise FileNotFoundError(f"{fmu_path.name} has no binary {binary.relative_to(unzipdir)}")
    if wine:
        resource_uri = PureWindowsPath(windows_path(unzipdir / "resources")).as_uri()
    else:
        resource_uri = (unzipdir / "resources").resolve().as_uri()
    if config is not None:
        (unzipdir / "resources" / "gyrofmu_python.cfg").write_text(config, encoding="utf-8")

    plan = workdir / "plan.csv"
    out_csv = workdir / "out.csv"
    if wine:
        extra = [f"attempt,{PureWindowsPath(windows_path(a)).as_uri()}" for a in attempts]
    else:
        extra = [f"attempt,{Path(a).resolve().as_uri()}" for a in attempts]
    if not expect_instance:
        extra.append("expect,no-instance")
    if last_successful_time:
        extra.append(f"record,{LAST_SUCCESSFUL_TIME}")
    plan.write_text("".join(f"{line}\n" for line in extra)
                    + _plan_text(md, params, inputs, outputs, h, n), encoding="utf-8")
    if out_csv.exists():
        out_csv.unlink()
    if wine:
        prefix = _default_wine_prefix() if wine_prefix is None else Path(wine_prefix)
        args = [WINE, str(Path(host).resolve()), windows_path(binary), md.guid, resource_uri,
                windows_path(plan), windows_path(out_csv)]
        proc = _run_to_files(args, wine_environment(prefix, env), workdir, timeout=300)
    else:
        args = [str(Path(host).resolve()), str(binary.resolve()), md.guid, resource_uri,
                str(plan.resolve()), str(out_csv.resolve())]
        if env is None:
            args = ["env", "-i", *args]
        proc = subprocess.run(args, capture_output=True, text=True, timeout=300, env=env,
                              cwd=workdir)
    time, values = _parse_output(out_csv, outputs)
    return time, values, proc


def run_fmpy(fmu_path: str | os.PathLike, params: dict, inputs: dict, outputs: list,
             h: float, n: int) -> tuple[np.ndarray, dict, None]:
    """The experiment of :func:`run_host`, in this process with :class:`fmpy.fmi2.FMU2Slave`.

    Returns ``(time, outputs, None)``: the structure of :func:`run_host` (no process). An FMI
    call with a status worse than fmi2Warning raises fmpy's exception.
    """
    import tempfile

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    variables = _variables(md)
    in_vrs = [_lookup(variables, name, "an input").valueReference for name in inputs]
    out_vrs = [_lookup(variables, name, "an output").valueReference for name in outputs]
    u = _input_matrix(inputs, n)
    y = np.empty((n + 1, len(outputs)))
    with tempfile.TemporaryDirectory(prefix="fmpy_ref_") as tmp:
        unzipdir = extract(str(fmu_path), unzipdir=tmp)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                        modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=md.coSimulation.modelIdentifier)
        fmu.instantiate(visible=False, loggingOn=True)
        try:
            fmu.setupExperiment(tolerance=None, startTime=0.0, stopTime=None)
            fmu.enterInitializationMode()
            for name, value in params.items():
                var = _lookup(variables, name, "a parameter")
                if var.type == "Real":
                    fmu.setReal([var.valueReference], [float(value)])
                elif var.type in ("Integer", "Enumeration"):
                    fmu.setInteger([var.valueReference], [int(value)])
                elif var.type == "Boolean":
                    fmu.setBoolean([var.valueReference], [bool(value)])
                else:
                    raise TypeError(f"parameter {name!r}: cannot set a {var.type}")
            fmu.exitInitializationMode()
            if out_vrs:
                y[0] = fmu.getReal(out_vrs)
            for k in range(n):
                if in_vrs:
                    fmu.setReal(in_vrs, [float(x) for x in u[k]])
                fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
                if out_vrs:
                    y[k + 1] = fmu.getReal(out_vrs)
            fmu.terminate()
        finally:
            fmu.freeInstance()
    time = np.arange(n + 1) * float(h)
    return time, {name: y[:, i].copy() for i, name in enumerate(outputs)}, None
