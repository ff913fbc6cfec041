"""The native FMUs on their two platforms: what the archives hold, a C host without Python,
the win64 binaries under wine, and a binary rebuilt from the FMU's own sources.

* The archive of each native FMU (``native_fmu_dir``: MemsGyro, DriveElectronics,
  SenseElectronics, GyroSensor) holds ``binaries/linux64/<id>.so`` (ELF x86-64) and
  ``binaries/win64/<id>.dll`` (PE32+ x86-64: the header bytes are read here), exactly the C
  files that ``<SourceFiles>`` lists under ``sources/``, no Python file; fmpy validates it.
* In the project's C host started with nothing but ``PATH=/usr/bin:/bin LD_DEBUG=libs`` no
  libpython is loaded (the dynamic loader's own trace says so), and the outputs of a plan
  that moves the model (MemsGyro: a drive torque at the drive frequency and changing rates at
  32 steps a drive period; the electronics: sine inputs; GyroSensor: a rate ramp at 1 ms)
  equal fmpy's on the same plan to 1e-12 of each output's full scale.
* The win64 binary run by the Windows build of that host under wine gives the linux64
  binary's outputs to 1e-12 of full scale, with the noise off and on (the same seed: the
  noise is the project's own xoshiro256** and polar method, not a platform's ``rand``).
* ``fmpy compile`` (:func:`fmpy.build.build_platform_binary`, CMake) rebuilds the linux64
  binary of a copy whose binary was removed from the archive, from ``sources/`` alone; the
  rebuilt FMU simulates its default experiment (:func:`fmpy.simulate_fmu`) as the original.

Without mingw-w64 or wine the wine tests skip, saying which is missing; under CI (``CI`` set)
a missing tool fails them instead, as CI installs both.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi_host import (
    EXIT_LOAD,
    WINDOWS_COMPILER,
    _run_to_files,
    compile_host,
    compile_windows_host,
    run_fmpy,
    run_host,
    stop_wine,
    windows_path,
    wine_environment,
    wine_prefix,
)

from fmu_src.native_build import NATIVE_FMUS

#: the native FMUs
FMU_NAMES = tuple(NATIVE_FMUS)

#: agreement of two runs: each output to this fraction of its largest magnitude (full scale)
RTOL = 1e-12

#: the environment of the C host: PATH alone, with the dynamic loader's trace of libraries
TRACED_ENVIRONMENT = {"PATH": "/usr/bin:/bin", "LD_DEBUG": "libs"}

#: the noise of a "noise on" run (parameters of every native FMU)
NOISE_ON = {"noise_enabled": 1, "noise_seed": 7}
NOISE_OFF = {"noise_enabled": 0}

#: the IMAGE_FILE_MACHINE_AMD64 machine type, the PE32+ optional header magic, IMAGE_FILE_DLL
PE_AMD64, PE32_PLUS, PE_DLL = 0x8664, 0x20B, 0x2000
#: ELF: 64-bit class, little endian, machine EM_X86_64
ELF_CLASS64, ELF_DATA_LSB, ELF_X86_64 = 2, 1, 62


def _missing(tool: str, install: str) -> None:
    """Skip (fail under CI) a test that needs ``tool``."""
    message = f"{tool} is not installed ({install})"
    if os.environ.get("CI"):
        pytest.fail(f"{message}: CI installs it, so the tests that need it must run",
                    pytrace=False)
    pytest.skip(message)


# ------------------------------------------------------------------------------------------------
# fixtures

@pytest.fixture(scope="session")
def native_host(tmp_path_factory) -> Path:
    """The Linux C host, compiled once."""
    return compile_host(tmp_path_factory.mktemp("native_host"))


@pytest.fixture(scope="session")
def windows_host(tmp_path_factory) -> Path:
    """The Windows C host (mingw-w64, static), compiled once."""
    if shutil.which(WINDOWS_COMPILER) is None:
        _missing(WINDOWS_COMPILER, "apt-get install gcc-mingw-w64-x86-64")
    return compile_windows_host(tmp_path_factory.mktemp("windows_host"))


@pytest.fixture(scope="session")
def wine(tmp_path_factory):
    """A private wine prefix for the session (set up once, about 6 s and 600 MB; removed at
    the end of the session after its wineserver has ended)."""
    for tool in ("wine", "wineserver"):
        if shutil.which(tool) is None:
            _missing(tool, "apt-get install wine wine64")
    folder = tmp_path_factory.mktemp("wine")
    started = time.perf_counter()
    prefix = wine_prefix(folder / "prefix")
    print(f"wine prefix set up in {time.perf_counter() - started:.1f} s", file=sys.stderr)
    yield prefix
    stop_wine(prefix)
    shutil.rmtree(prefix, ignore_errors=True)


@pytest.fixture(scope="session")
def f_drive(native_fmu_dir) -> float:
    """The drive frequency of the session's native MemsGyro [Hz] (its calculated parameter)."""
    _, y, _ = run_fmpy(native_fmu_dir / "MemsGyro.fmu", {}, {}, ["f_drive"], 1e-6, 0)
    return float(y["f_drive"][0])


# ------------------------------------------------------------------------------------------------
# helpers

def _md(fmu: Path):
    from fmpy import read_model_description

    return read_model_description(str(fmu))


def _outputs(md) -> list[str]:
    """The Real outputs of a model description."""
    return [v.name for v in md.modelVariables if v.type == "Real" and v.causality == "output"]


def _plan(name: str, f_drive: float) -> tuple[dict, dict, float, int]:
    """(params, inputs, h, n) of the experiment on the native FMU ``name``."""
    w = 2.0 * np.pi * f_drive
    if name == "MemsGyro":  # 32 steps a drive period, 16 periods
        h, n = 1.0 / (32.0 * f_drive), 512
        t = np.arange(n) * h
        k = np.arange(n)
        params = {"Q_drive": 2000.0}
        inputs = {"torque_1": 1e-10 * np.sin(w * t),
                  "rate_1": 0.5 * np.sin(2 * np.pi * f_drive / 40.0 * t),
                  "rate_2": np.where(k >= n // 6, 10.0, 0.0),
                  "rate_3": np.linspace(-3.0, 3.0, n),
                  "accel_1": 2.0 * np.where(k >= n // 2, 1.0, 0.0)}
    elif name == "DriveElectronics":
        h, n = 2e-6, 400
        t = np.arange(n) * h
        params = {"amplitude_setpoint": 0.008}
        inputs = {"theta_1": 0.01 * np.linspace(0.5, 1.0, n) * np.sin(0.997 * w * t + 0.2)}
    elif name == "SenseElectronics":
        h, n = 2e-6, 400
        t = np.arange(n) * h
        params = {"force_rebalance": 1, "fr_kp": 1e-9}
        inputs = {"theta_2": 1e-5 * np.cos(w * t) + 2e-6 * np.sin(w * t),
                  "theta_3": -3e-6 * np.linspace(0.5, 1.0, n) * np.cos(w * t + 0.3),
                  "ref_cos": np.cos(w * t),
                  "ref_sin": np.sin(w * t),
                  "f_est": f_drive + 5.0 * np.sin(2 * np.pi * 500.0 * t)}
    elif name == "GyroSensor":  # a rate ramp at 1 ms
        h, n = 1e-3, 300
        t = np.arange(n) * h
        params = {}
        inputs = {"rate_2": 0.2 * np.sin(2 * np.pi * 5.0 * t),
                  "rate_3": np.linspace(0.0, 10.0, n)}
    else:  # pragma: no cover - FMU_NAMES and this table go together
        raise KeyError(name)
    return params, inputs, h, n


def _differences(ref: dict, got: dict) -> dict[str, tuple[float, float]]:
    """Per output: (largest difference, full scale = largest magnitude of ``ref``)."""
    out = {}
    for key, y_ref in ref.items():
        y = got[key]
        assert y.shape == y_ref.shape, (key, y.shape, y_ref.shape)
        scale = float(np.max(np.abs(y_ref))) if y_ref.size else 0.0
        err = float(np.max(np.abs(y - y_ref))) if y_ref.size else 0.0
        out[key] = (err, scale)
    return out


def _assert_agree(ref: dict, got: dict, label: str) -> float:
    """Every output of ``got`` within RTOL of its full scale in ``ref``; returns the largest
    relative difference."""
    worst = 0.0
    for key, (err, scale) in _differences(ref, got).items():
        assert err <= RTOL * scale, (f"{label}: {key} differs by {err:.3g} "
                                     f"(full scale {scale:.3g}, {err / scale:.3g} of it)")
        worst = max(worst, err / scale if scale > 0 else 0.0)
    return worst


def _assert_ran(proc, label: str) -> None:
    assert proc.returncode == 0, (f"{label}: the host exited {proc.returncode}\n"
                                  f"stderr:\n{proc.stderr[-4000:]}")


def _loaded_libraries(stderr: str) -> list[str]:
    """The libraries the dynamic loader initialised, from its LD_DEBUG=libs trace."""
    return re.findall(r"^\s*\d+:\s+calling init: (\S+)", stderr, re.M)


def _pe_header(data: bytes) -> dict:
    """The fields of a PE image's headers that say what it is."""
    assert data[:2] == b"MZ", "no DOS header (MZ)"
    (e_lfanew,) = struct.unpack_from("<I", data, 0x3C)
    assert data[e_lfanew:e_lfanew + 4] == b"PE\0\0", "no PE signature"
    machine, _, _, _, _, optional_size, characteristics = struct.unpack_from(
        "<HHIIIHH", data, e_lfanew + 4)
    (magic,) = struct.unpack_from("<H", data, e_lfanew + 24)
    return {"machine": machine, "optional_header_size": optional_size,
            "characteristics": characteristics, "magic": magic}


# ------------------------------------------------------------------------------------------------
# the archives

@pytest.mark.parametrize("name", FMU_NAMES)
def test_archive_holds_both_binaries_and_its_sources(native_fmu_dir, name):
    from fmpy.validation import validate_fmu

    fmu = native_fmu_dir / f"{name}.fmu"
    md = _md(fmu)
    ident = md.coSimulation.modelIdentifier
    assert ident == name
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        so = z.read(f"binaries/linux64/{ident}.so")
        dll = z.read(f"binaries/win64/{ident}.dll")
    binaries = sorted(n for n in names if n.startswith("binaries/") and not n.endswith("/"))
    assert binaries == [f"binaries/linux64/{ident}.so", f"binaries/win64/{ident}.dll"], binaries

    # ELF64, little endian, x86-64, a shared object (ET_DYN)
    assert so[:4] == b"\x7fELF" and so[4] == ELF_CLASS64 and so[5] == ELF_DATA_LSB
    e_type, e_machine = struct.unpack_from("<HH", so, 16)
    assert (e_type, e_machine) == (3, ELF_X86_64), (e_type, e_machine)
    # PE32+ x86-64 DLL
    pe = _pe_header(dll)
    assert pe["machine"] == PE_AMD64, hex(pe["machine"])
    assert pe["magic"] == PE32_PLUS, hex(pe["magic"])
    assert pe["characteristics"] & PE_DLL, hex(pe["characteristics"])
    assert pe["optional_header_size"] >= 112, pe

    # sources/*.c: those that <SourceFiles> lists, and no other
    listed = [f for config in md.buildConfigurations if config.modelIdentifier == ident
              for file_set in config.sourceFileSets for f in file_set.sourceFiles]
    assert listed, "modelDescription.xml lists no source file"
    assert len(listed) == len(set(listed)), listed
    shipped = {n.removeprefix("sources/") for n in names
               if n.startswith("sources/") and n.endswith(".c")}
    assert set(listed) == shipped, (sorted(listed), sorted(shipped))
    # no Python at all
    python = sorted(n for n in names if n.endswith((".py", ".pyc", ".pyd", ".pth")))
    assert python == [], python
    assert validate_fmu(str(fmu)) == []


# ------------------------------------------------------------------------------------------------
# a C host without Python

@pytest.mark.parametrize("name", FMU_NAMES)
def test_c_host_loads_no_python_and_agrees_with_fmpy(native_host, native_fmu_dir, f_drive,
                                                      tmp_path, name):
    fmu = native_fmu_dir / f"{name}.fmu"
    md = _md(fmu)
    outputs = _outputs(md)
    params, inputs, h, n = _plan(name, f_drive)

    t_ref, y_ref, _ = run_fmpy(fmu, params, inputs, outputs, h, n)
    t, y, proc = run_host(native_host, fmu, params, inputs, outputs, h, n, tmp_path,
                          env=TRACED_ENVIRONMENT)
    _assert_ran(proc, name)
    libraries = _loaded_libraries(proc.stderr)
    # the trace is there and saw the FMU's binary
    assert any(Path(lib).name == f"{name}.so" for lib in libraries), libraries
    python = [line for line in proc.stderr.splitlines() if "libpython" in line]
    assert python == [], python[:5]

    assert len(t) == n + 1 and np.array_equal(t, t_ref), (t[:3], t_ref[:3])
    moving = [k for k, v in y_ref.items() if np.ptp(v) > 0]
    assert len(moving) >= min(3, len(outputs)), (name, moving)
    worst = _assert_agree(y_ref, y, f"{name}: host vs fmpy")
    bitwise = all(np.array_equal(y[k], y_ref[k]) for k in outputs)
    print(f"{name}: host vs fmpy, {n} steps of {h:.6g} s: largest difference {worst:.3g} of "
          f"full scale, bitwise {'equal' if bitwise else 'different'}; loaded "
          f"{[Path(lib).name for lib in libraries]}")


# ------------------------------------------------------------------------------------------------
# win64 under wine

@pytest.mark.parametrize("noise", ["off", "on"])
@pytest.mark.parametrize("name", FMU_NAMES)
def test_win64_binary_under_wine_agrees_with_linux64(native_host, windows_host, wine,
                                                     native_fmu_dir, f_drive, tmp_path, name,
                                                     noise):
    fmu = native_fmu_dir / f"{name}.fmu"
    outputs = _outputs(_md(fmu))
    params, inputs, h, n = _plan(name, f_drive)
    params = {**params, **(NOISE_ON if noise == "on" else NOISE_OFF)}

    t_lin, y_lin, proc = run_host(native_host, fmu, params, inputs, outputs, h, n,
                                  tmp_path / "linux64")
    _assert_ran(proc, f"{name} linux64")
    started = time.perf_counter()
    t_win, y_win, proc = run_host(windows_host, fmu, params, inputs, outputs, h, n,
                                  tmp_path / "win64", platform="win64", wine_prefix=wine)
    seconds = time.perf_counter() - started
    _assert_ran(proc, f"{name} win64 under wine")
    assert len(t_win) == n + 1 and np.array_equal(t_win, t_lin), (t_win[:3], t_lin[:3])
    moving = [k for k, v in y_lin.items() if np.ptp(v) > 0]
    assert len(moving) >= min(3, len(outputs)), (name, moving)
    worst = _assert_agree(y_lin, y_win, f"{name} (noise {noise}): win64 vs linux64")
    bitwise = all(np.array_equal(y_win[k], y_lin[k]) for k in outputs)
    if noise == "on":  # the noise is there: the same run without it differs
        quiet = {**params, **NOISE_OFF}
        _, y_quiet, proc = run_host(native_host, fmu, quiet, inputs, outputs, h, n,
                                    tmp_path / "quiet")
        _assert_ran(proc, f"{name} linux64 without noise")
        assert any(not np.array_equal(y_quiet[k], y_lin[k]) for k in outputs), name
    print(f"{name} (noise {noise}): win64 under wine vs linux64, {n} steps: largest difference "
          f"{worst:.3g} of full scale, bitwise {'equal' if bitwise else 'different'}; wine run "
          f"{seconds:.2f} s")


def test_windows_host_runs_from_a_non_ascii_folder(windows_host, wine, native_fmu_dir,
                                                   tmp_path):
    """The Windows host takes its arguments as UTF-16 and opens files with _wfopen."""
    fmu = native_fmu_dir / "DriveElectronics.fmu"
    outputs = _outputs(_md(fmu))
    params, inputs, h, n = _plan("DriveElectronics", 14.7e3)
    n = 50
    inputs = {k: v[:n] for k, v in inputs.items()}
    _, y_ref, proc = run_host(windows_host, fmu, params, inputs, outputs, h, n,
                              tmp_path / "plain", platform="win64", wine_prefix=wine)
    _assert_ran(proc, "ASCII folder")
    t, y, proc = run_host(windows_host, fmu, params, inputs, outputs, h, n,
                          tmp_path / "Kreisel-Größe µ, 角速度", platform="win64",
                          wine_prefix=wine)
    _assert_ran(proc, "non-ASCII folder")
    assert len(t) == n + 1
    assert all(np.array_equal(y[k], y_ref[k]) for k in outputs)


def test_windows_host_reports_a_missing_binary(windows_host, wine, tmp_path):
    """A DLL that cannot be loaded: exit status 3 and Windows' reason."""
    plan = tmp_path / "plan.csv"
    plan.write_text("step,1e-6,0\ninputs,\noutputs,\n", encoding="utf-8")
    proc = _run_to_files(["wine", str(windows_host), windows_path(tmp_path / "absent.dll"),
                          "guid", "file:///Z:/", windows_path(plan),
                          windows_path(tmp_path / "out.csv")],
                         wine_environment(wine), tmp_path, timeout=120)
    assert proc.returncode == EXIT_LOAD, proc
    assert re.search(r"^fmi_host: cannot load Z:\\.*absent\.dll: .+\(error \d+\)", proc.stderr,
                     re.M), proc.stderr


# ------------------------------------------------------------------------------------------------
# fmpy compile

#: start values of the default experiment of the rebuilt FMU (one that moves the model)
_START_VALUES = {
    "MemsGyro": {"initial_theta_1": 1e-3, "initial_theta_2": 1e-5, "initial_x_1": 1e-8},
    "DriveElectronics": {"noise_enabled": True, "noise_seed": 3},
    "SenseElectronics": {"noise_enabled": True, "noise_seed": 3},
    "GyroSensor": {"noise_seed": 3},
}


def _default_experiment_input(name: str):
    """The input signal of the default experiment (fmpy's structured array: ``time`` and the
    inputs), or None: the sense electronics see a Coriolis signal on a 14.7 kHz carrier."""
    if name != "SenseElectronics":
        return None
    w = 2.0 * np.pi * 14.7e3
    t = np.arange(0.0, 0.01 + 5e-7, 5e-7)
    signal = np.zeros(t.size, dtype=[("time", float), ("theta_2", float), ("theta_3", float),
                                     ("ref_cos", float), ("ref_sin", float), ("f_est", float)])
    signal["time"] = t
    signal["theta_2"] = 1e-5 * np.cos(w * t) + 2e-6 * np.sin(w * t)
    signal["theta_3"] = -3e-6 * np.cos(w * t + 0.3)
    signal["ref_cos"] = np.cos(w * t)
    signal["ref_sin"] = np.sin(w * t)
    signal["f_est"] = 14.7e3
    return signal


def _without(fmu: Path, member: str, target: Path) -> Path:
    """A copy of ``fmu`` without the archive member ``member``."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename != member:
                dst.writestr(info, src.read(info))
    return target


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_compile_rebuilds_the_linux64_binary(native_fmu_dir, tmp_path, name):
    if shutil.which("cmake") is None:
        _missing("cmake", "fmpy compile needs it: apt-get install cmake")
    from fmpy import extract, simulate_fmu
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive

    original = native_fmu_dir / f"{name}.fmu"
    member = f"binaries/linux64/{name}.so"
    stripped = _without(original, member, tmp_path / f"{name}.fmu")
    with zipfile.ZipFile(stripped) as z:
        assert member not in z.namelist()
    unzipdir = Path(extract(str(stripped), unzipdir=str(tmp_path / "unzipped")))
    build = tmp_path / "build"
    build.mkdir()
    build_platform_binary(unzipdir, build)  # fmpy compile: CMake, Release
    assert (unzipdir / member).is_file()
    rebuilt = tmp_path / "rebuilt" / f"{name}.fmu"
    rebuilt.parent.mkdir()
    create_zip_archive(str(rebuilt), str(unzipdir))
    with zipfile.ZipFile(rebuilt) as z:
        assert member in z.namelist()

    start, signal = _START_VALUES[name], _default_experiment_input(name)
    ref = simulate_fmu(str(original), start_values=start, input=signal)
    got = simulate_fmu(str(rebuilt), start_values=start, input=signal)
    assert ref.dtype.names == got.dtype.names
    assert np.array_equal(ref["time"], got["time"])
    outputs = [k for k in ref.dtype.names if k != "time"]
    moving = [k for k in outputs if np.ptp(ref[k]) > 0]
    assert moving, (name, "the default experiment moves no output")
    worst = _assert_agree({k: ref[k] for k in outputs}, {k: got[k] for k in outputs},
                          f"{name}: rebuilt vs original")
    bitwise = all(np.array_equal(ref[k], got[k]) for k in outputs)
    print(f"{name}: fmpy-compiled vs shipped binary, {len(ref)} rows: largest difference "
          f"{worst:.3g} of full scale, bitwise {'equal' if bitwise else 'different'}")
