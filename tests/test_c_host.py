"""The project's FMUs run in a plain C host started with an empty environment.

``tests/fmi_host/fmi_host.c`` is an FMI 2.0 co-simulation host of our own (libc and libdl only).
Run as ``env -i fmi_host ...`` it shows that an FMU binary needs no ``LD_PRELOAD`` of libpython
and no ``PYTHONPATH``: each project FMU runs a few hundred steps of a non-trivial input profile
there and agrees with the same experiment run by fmpy in this process, also unpacked in a folder
whose name is not ASCII, and from a runtime configuration whose paths are not ASCII.
A bad parameter is reported through the host's logger and ends the run with fmi2Error;
``fmi2GetRealStatus(fmi2LastSuccessfulTime)`` follows the steps, and after a discarded step
names the last accepted one.

A Python runtime that cannot start (no libpython, a home that does not exist, a home without a
standard library, a standard library that fails to load) makes ``fmi2Instantiate`` return NULL
with a message in the host's logger; the host carries on and exits by itself, and a second
``fmi2Instantiate`` fails the same way. A failure found before Python is started leaves the
process as it was (a later ``fmi2Instantiate`` with a good configuration works); once Python
has failed part way through its start it cannot be started again in that process, and every
later ``fmi2Instantiate`` says so.

The Python of a C host is found at run time (``GYRO_FMU_PYTHON``, ``GYRO_FMU_PYTHON_CONFIG``, the
recorded interpreter if it still exists, ``python3`` on ``PATH``; each python probed first): an
FMU whose recorded interpreter is gone runs on a venv first on ``PATH`` as the unbroken one
does, ``GYRO_FMU_PYTHON`` is tried first, and with no Python that fits one message names every
candidate and why it was rejected.
"""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi_host import (
    EXIT_FMI_STATUS,
    LAST_SUCCESSFUL_TIME,
    compile_host,
    run_fmpy,
    run_host,
)

from fmu_src.runtime import (
    CONFIG_ENVIRONMENT_VARIABLE,
    CONFIG_FILE,
    PYTHON_ENVIRONMENT_VARIABLE,
    python_config_text,
)

#: relative agreement of host and fmpy (each output relative to its largest magnitude)
RTOL = 1e-12

#: drive frequency of the input profiles (the paper design's f_drive is 14.7 kHz)
F_DRIVE = 14.7e3


@pytest.fixture(scope="session")
def fmi_host(tmp_path_factory) -> Path:
    """The host, compiled once per session."""
    return compile_host(tmp_path_factory.mktemp("fmi_host"))


def _real_outputs(md) -> list[str]:
    """Names of the Real outputs and calculated parameters of a model description."""
    return [v.name for v in md.modelVariables
            if v.type == "Real" and v.causality in ("output", "calculatedParameter")]


def _assert_agree(ref: dict, got: dict, label: str) -> None:
    for name, y_ref in ref.items():
        y = got[name]
        assert y.shape == y_ref.shape, (label, name, y.shape, y_ref.shape)
        scale = float(np.max(np.abs(y_ref))) if y_ref.size else 0.0
        err = float(np.max(np.abs(y - y_ref))) if y_ref.size else 0.0
        assert err <= RTOL * scale, f"{label}: {name} differs from fmpy by {err:g} (max {scale:g})"


def _assert_ran(proc: subprocess.CompletedProcess, label: str) -> None:
    assert proc.returncode == 0, (f"{label}: fmi_host under env -i exited {proc.returncode}\n"
                                  f"stderr:\n{proc.stderr[-4000:]}")


# ------------------------------------------------------------------------------------------------
# the project's FMUs

def _profile(name: str, h: float, n: int) -> tuple[dict, dict]:
    """(params, inputs) of the experiment on FMU ``name``: n steps of size h."""
    t = np.arange(n) * h
    w = 2 * np.pi * F_DRIVE
    ramp = np.linspace(0.5, 1.0, n)
    if name == "MemsGyro":
        params = {"Q_drive": 2000.0}
        inputs = {"rate_2": np.where(np.arange(n) >= n // 6, 10.0, 0.0),
                  "rate_3": -3.0 * np.ones(n),
                  "torque_1": 1e-10 * np.sin(w * t)}
    elif name == "DriveElectronics":
        params = {"amplitude_setpoint": 0.008}
        inputs = {"theta_1": 0.01 * ramp * np.sin(0.997 * w * t + 0.2)}
    elif name == "SenseElectronics":
        params = {"force_rebalance": 1.0, "fr_kp": 1e-9}
        inputs = {"theta_2": 1e-5 * np.cos(w * t) + 2e-6 * np.sin(w * t),
                  "theta_3": -3e-6 * ramp * np.cos(w * t + 0.3),
                  "ref_cos": np.cos(w * t),
                  "ref_sin": np.sin(w * t),
                  "f_est": F_DRIVE + 5.0 * np.sin(2 * np.pi * 500.0 * t)}
    elif name == "GyroSensor":  # noise on (seeded): the host must draw the same noise
        params = {"noise_seed": 7.0}
        inputs = {"rate_2": np.where(np.arange(n) >= n // 6, 1.0, 0.0),
                  "rate_3": 0.3 * np.sin(2 * np.pi * 5.0 * t)}
    else:  # pragma: no cover - FMU_NAMES and this table go together
        raise KeyError(name)
    return params, inputs


@pytest.mark.parametrize("name,n", [("MemsGyro", 300), ("DriveElectronics", 400),
                                    ("SenseElectronics", 400), ("GyroSensor", 300)])
def test_project_fmu_runs_in_empty_environment(fmi_host, fmu_dir, tmp_path, name, n):
    from fmpy import read_model_description

    fmu = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(fmu))
    h = float(md.defaultExperiment.stepSize)  # fmpy keeps the attribute text
    outputs = _real_outputs(md)
    params, inputs = _profile(name, h, n)
    for var in inputs:  # the profile drives real inputs of the FMU
        assert any(v.name == var and v.causality == "input" for v in md.modelVariables), var

    t_ref, y_ref, _ = run_fmpy(fmu, params, inputs, outputs, h, n)
    t, y, proc = run_host(fmi_host, fmu, params, inputs, outputs, h, n, tmp_path)
    _assert_ran(proc, name)
    assert np.array_equal(t, t_ref), (t[:3], t_ref[:3])
    assert len(t) == n + 1
    # the experiment is not trivial: the outputs move
    moving = [k for k, v in y_ref.items() if np.ptp(v) > 0]
    assert len(moving) >= 3, (name, moving)
    _assert_agree(y_ref, y, name)


def test_failing_status_is_reported(fmi_host, fmu_dir, tmp_path):
    n = 5
    _, _, proc = run_host(fmi_host, fmu_dir / "MemsGyro.fmu", {"Q_drive": -1.0},
                          {"rate_2": np.zeros(n)}, ["theta_1"], 2e-6, n, tmp_path)
    assert proc.returncode == EXIT_FMI_STATUS, (proc.returncode, proc.stderr[-4000:])
    # the FMU's own log line (through the host's logger) names the parameter
    assert re.search(r"^\[MemsGyro\] fmi2\w+ .*Q_drive", proc.stderr, re.M), proc.stderr
    assert re.search(r"^fmi_host: fmi2ExitInitializationMode returned fmi2Error", proc.stderr,
                     re.M), proc.stderr


def test_last_successful_time_follows_the_steps(fmi_host, gyro_fmu, tmp_path):
    n, h = 20, 2e-6
    rate = np.full(n, 5.0)
    t, y, proc = run_host(fmi_host, gyro_fmu, {}, {"rate_3": rate}, ["theta_1"], h, n, tmp_path,
                          last_successful_time=True)
    _assert_ran(proc, "MemsGyro")
    # the FMU's time after step k is the host's k*h + h, to the bit
    assert np.array_equal(y[LAST_SUCCESSFUL_TIME], np.r_[0.0, np.arange(n) * h + h])

    # a non-finite input: the step is discarded, and the FMU still stands after step k - 1
    k = 12
    rate[k] = np.nan
    t, y, proc = run_host(fmi_host, gyro_fmu, {}, {"rate_3": rate}, ["theta_1"], h, n, tmp_path,
                          last_successful_time=True)
    assert proc.returncode == EXIT_FMI_STATUS, (proc.returncode, proc.stderr[-4000:])
    assert re.search(r"^fmi_host: fmi2DoStep returned fmi2Discard", proc.stderr, re.M)
    found = re.search(r"^fmi_host: fmi2GetRealStatus\(fmi2LastSuccessfulTime\) = (\S+)$",
                      proc.stderr, re.M)
    assert found, proc.stderr
    assert float(found.group(1)) == (k - 1) * h + h
    assert len(t) == k + 1 and y[LAST_SUCCESSFUL_TIME][-1] == float(found.group(1))


# ------------------------------------------------------------------------------------------------
# paths that are not ASCII, with an empty environment (no locale: the C locale)

#: a folder name that no ASCII encoding can hold
NON_ASCII = "gyrö_ü"


@pytest.mark.parametrize("name", ["MemsGyro", "DriveElectronics", "SenseElectronics",
                                  "GyroSensor"])
def test_project_fmu_runs_from_a_non_ascii_folder(fmi_host, fmu_dir, tmp_path, name):
    from fmpy import read_model_description

    n = 60
    fmu = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(fmu))
    h = float(md.defaultExperiment.stepSize)
    outputs = _real_outputs(md)
    params, inputs = _profile(name, h, n)
    t_ref, y_ref, _ = run_fmpy(fmu, params, inputs, outputs, h, n)
    t, y, proc = run_host(fmi_host, fmu, params, inputs, outputs, h, n, tmp_path / NON_ASCII)
    _assert_ran(proc, name)
    assert np.array_equal(t, t_ref)
    _assert_agree(y_ref, y, name)


def _config(**keys: str | list[str]) -> str:
    """This interpreter's runtime configuration with the lines of some keys replaced (a list
    gives one line per item: ``site``)."""
    lines, done = [], set()
    for line in python_config_text().splitlines():
        key = line.partition("=")[0]
        if key in keys and key not in done:
            value = keys[key]
            lines += [f"{key}={v}" for v in (value if isinstance(value, list) else [value])]
            done.add(key)
        elif key not in keys:
            lines.append(line)
    assert done == set(keys), (keys, done)
    return "\n".join(lines) + "\n"


def _config_value(key: str) -> list[str]:
    return [line.partition("=")[2] for line in python_config_text().splitlines()
            if line.partition("=")[0] == key]


def test_runtime_configuration_with_non_ascii_paths(fmi_host, gyro_fmu, tmp_path):
    """libpython, home and the site directories reached through folders named with 'ö' and 'ü'
    (symbolic links to this interpreter's)."""
    folder = tmp_path / NON_ASCII
    folder.mkdir()
    (libpython,) = _config_value("libpython")
    (folder / "lïb").mkdir()
    (folder / "lïb" / Path(libpython).name).symlink_to(libpython)
    (folder / "hömé").symlink_to(sys.base_prefix, target_is_directory=True)
    sites = []
    for i, site in enumerate(_config_value("site")):
        sites.append(folder / f"sïte_{i}")
        sites[-1].symlink_to(site, target_is_directory=True)
    assert sites, "this interpreter has no site directory"
    config = _config(libpython=str(folder / "lïb" / Path(libpython).name),
                     home=str(folder / "hömé"), site=[str(s) for s in sites])
    n, h = 30, 2e-6
    params, inputs = _profile("MemsGyro", h, n)
    t_ref, y_ref, _ = run_fmpy(gyro_fmu, params, inputs, ["theta_1", "theta_2"], h, n)
    t, y, proc = run_host(fmi_host, gyro_fmu, params, inputs, ["theta_1", "theta_2"], h, n,
                          tmp_path / "run", config=config)
    _assert_ran(proc, "MemsGyro")
    _assert_agree(y_ref, y, "MemsGyro")


# ------------------------------------------------------------------------------------------------
# a Python runtime that cannot start

def _broken_stdlib(home: Path) -> Path:
    """A home whose standard library is there but fails to load (its codecs raise)."""
    stdlib = home / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    (stdlib / "encodings").mkdir(parents=True)
    (stdlib / "os.py").write_text("")
    (stdlib / "encodings" / "__init__.py").write_text("raise ImportError('a broken stdlib')\n")
    return home


def _bad_start(case: str, tmp_path: Path) -> tuple[str, str, bool]:
    """(configuration, a text its message contains, whether a later start may work) of a case."""
    if case == "no libpython":
        path = "/nonexistent/libpython3.so"
        return _config(libpython=path), path, True
    if case == "home does not exist":
        return _config(home="/nonexistent"), "/nonexistent", True
    if case == "home without a standard library":
        home = tmp_path / "empty_home"
        home.mkdir()
        return _config(home=str(home)), str(home), True
    if case == "broken standard library":
        home = _broken_stdlib(tmp_path / "broken_home")
        return _config(home=str(home)), str(home), False
    raise KeyError(case)  # pragma: no cover


BAD_STARTS = ["no libpython", "home does not exist", "home without a standard library",
              "broken standard library"]


def _fmu_errors(stderr: str, instance: str = "MemsGyro") -> list[str]:
    """The error messages the FMU logged through the host's logger."""
    return re.findall(rf"^\[{instance}\] fmi2Error \w+: (.*)$", stderr, re.M)


@pytest.mark.parametrize("case", BAD_STARTS)
def test_python_that_cannot_start_fails_instantiate(fmi_host, gyro_fmu, tmp_path, case):
    """fmi2Instantiate returns NULL twice, each time with a message naming the problem, and the
    host goes on to unload the FMU and exit 0 by itself (the process is not ended inside the
    FMU)."""
    config, names, _ = _bad_start(case, tmp_path)
    own = tmp_path / "run" / gyro_fmu.stem / "resources"  # where run_host extracts to
    _, _, proc = run_host(fmi_host, gyro_fmu, {}, {"rate_3": np.zeros(3)}, ["theta_1"], 2e-6, 3,
                          tmp_path / "run", config=config, attempts=[own], expect_instance=False)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-4000:])
    assert re.search(r"^fmi_host: attempt 1 .*: fmi2Instantiate returned NULL$", proc.stderr,
                     re.M), proc.stderr
    assert re.search(r"^fmi_host: fmi2Instantiate returned NULL, as the plan expects$",
                     proc.stderr, re.M), proc.stderr
    assert "Fatal Python error" not in proc.stderr
    errors = _fmu_errors(proc.stderr)
    assert len(errors) == 2, proc.stderr
    assert names in errors[0] and "Python" in errors[0], errors
    assert CONFIG_FILE in errors[0], errors  # where the configuration came from
    assert "Python" in errors[1], errors
    if case == "broken standard library":  # Python's own words, and its exception
        assert "init_fs_encoding" in errors[0] and "a broken stdlib" in errors[0], errors


@pytest.mark.parametrize("case", BAD_STARTS)
def test_instantiate_after_a_failed_start(fmi_host, gyro_fmu, tmp_path, case):
    """After a failure found before Python starts, an fmi2Instantiate with a good configuration
    works; after one inside Python's start, it returns NULL with a message that says why."""
    config, names, retry_works = _bad_start(case, tmp_path)
    bad = tmp_path / "bad" / "resources"
    bad.mkdir(parents=True)
    (bad / CONFIG_FILE).write_text(config)
    n, h = 10, 2e-6
    params, inputs = _profile("MemsGyro", h, n)
    t, y, proc = run_host(fmi_host, gyro_fmu, params, inputs, ["theta_1"], h, n,
                          tmp_path / "run", attempts=[bad], expect_instance=retry_works)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-4000:])
    assert "Fatal Python error" not in proc.stderr
    errors = _fmu_errors(proc.stderr)
    assert names in errors[0], errors
    if retry_works:
        assert len(errors) == 1, proc.stderr
        assert len(t) == n + 1
        _, y_ref, _ = run_fmpy(gyro_fmu, params, inputs, ["theta_1"], h, n)
        _assert_agree(y_ref, y, "MemsGyro after a failed start")
    else:
        assert len(errors) == 2, proc.stderr
        assert "cannot be started again" in errors[1], errors
        assert names in errors[1], errors  # the first failure, repeated


def _other_python() -> Path | None:
    """A CPython 3.11 or later of another minor version than this one, with a shared libpython:
    an installation beside this one (e.g. pyenv's), or none."""
    candidates = sorted(Path(sys.base_prefix).parent.glob("*/bin/python3"))
    script = ("import sys, sysconfig; print(sys.version_info[1], "
              "sysconfig.get_config_var('Py_ENABLE_SHARED'))")
    for exe in candidates:
        try:
            out = subprocess.run([str(exe), "-c", script], capture_output=True, text=True,
                                 timeout=30)
        except (OSError, subprocess.SubprocessError):
            continue
        fields = out.stdout.split()
        if (out.returncode == 0 and len(fields) == 2 and int(fields[0]) >= 11
                and int(fields[0]) != sys.version_info[1] and fields[1] == "1"):
            return exe
    return None


def test_python_of_another_minor_version_starts(fmi_host, gyro_fmu, tmp_path):
    """A configuration naming another Python version (without numpy), given with
    GYRO_FMU_PYTHON_CONFIG (used as it is, not probed): that interpreter starts, in UTF-8 mode
    (the FMU is unpacked in a folder named with 'ü'), and the slave's import error is reported
    through the logger, saying what to install."""
    exe = _other_python()
    if exe is None:
        pytest.skip("no other CPython >= 3.11 with a shared libpython beside this one")
    runtime = Path(__file__).resolve().parents[1] / "fmu_src" / "runtime" / "__init__.py"
    script = ("import importlib.util as u, sys; s = u.spec_from_file_location('rt', sys.argv[1]);"
              " m = sys.modules['rt'] = u.module_from_spec(s); s.loader.exec_module(m);"
              " print(m.python_config_text(), end='')")
    config = subprocess.run([str(exe), "-c", script, str(runtime)], capture_output=True,
                            text=True, timeout=60, check=True).stdout
    cfg = tmp_path / "other.cfg"
    cfg.write_text(config, encoding="utf-8")
    _, _, proc = run_host(fmi_host, gyro_fmu, {}, {"rate_3": np.zeros(3)}, ["theta_1"], 2e-6, 3,
                          tmp_path / NON_ASCII, env={CONFIG_ENVIRONMENT_VARIABLE: str(cfg)},
                          expect_instance=False)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-4000:])
    errors = _fmu_errors(proc.stderr)
    assert len(errors) == 1 and "No module named 'numpy'" in errors[0], proc.stderr
    assert "numpy is not importable in this Python" in errors[0], errors
    assert "pip install numpy scipy" in errors[0], errors


# ------------------------------------------------------------------------------------------------
# the Python of a C host, found at run time

def _moved_away(fmu: Path, workdir: Path) -> Path:
    """A copy of ``fmu`` whose recorded interpreter is gone: ``executable``, ``home`` and
    ``libpython`` of its ``resources/gyrofmu_python.cfg`` name paths that do not exist."""
    text = zipfile.ZipFile(fmu).read(f"resources/{CONFIG_FILE}").decode()
    lines = []
    for line in text.splitlines():
        key, _, value = line.partition("=")
        if key in ("executable", "home", "libpython"):
            line = f"{key}=/nonexistent/gone{value}"
        lines.append(line)
    workdir.mkdir(parents=True, exist_ok=True)
    out = workdir / fmu.name
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == f"resources/{CONFIG_FILE}":
                data = ("\n".join(lines) + "\n").encode()
            dst.writestr(item, data)
    return out


def _path_env(bin_dir: str | Path, **extra: str) -> dict:
    """The environment of ``env -i PATH=<bin_dir>:/usr/bin:/bin`` (and ``extra``)."""
    return {"PATH": f"{bin_dir}:/usr/bin:/bin", **extra}


def _warnings(stderr: str, instance: str = "MemsGyro") -> list[str]:
    return re.findall(rf"^\[{instance}\] fmi2Warning \w+: (.*)$", stderr, re.M)


@pytest.fixture(scope="session")
def system_site_venv(tmp_path_factory) -> Path | None:
    """A venv made with ``--system-site-packages`` on this interpreter's base Python, if that
    base has numpy and scipy itself (None otherwise); nothing is installed into it."""
    base = Path(sys.base_prefix) / "bin" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    if not base.is_file():
        return None
    check = subprocess.run([str(base), "-I", "-c", "import numpy, scipy"], capture_output=True,
                           timeout=60)
    if check.returncode != 0:
        return None
    venv = tmp_path_factory.mktemp("venvs") / "system_site"
    subprocess.run([str(base), "-m", "venv", "--system-site-packages", "--without-pip",
                    str(venv)], check=True, capture_output=True, timeout=120)
    return venv


@pytest.fixture(scope="session")
def bare_venv(tmp_path_factory) -> Path:
    """A venv on this interpreter's base Python without numpy or scipy."""
    base = Path(sys.base_prefix) / "bin" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    venv = tmp_path_factory.mktemp("venvs") / "bare"
    subprocess.run([str(base), "-m", "venv", "--without-pip", str(venv)], check=True,
                   capture_output=True, timeout=120)
    return venv


def _experiment():
    n, h = 40, 2e-6
    params, inputs = _profile("MemsGyro", h, n)
    return params, inputs, ["theta_1", "theta_2", "theta_3"], h, n


@pytest.mark.parametrize("which", ["test venv", "system-site venv"])
def test_recorded_python_gone_uses_python3_on_path(fmi_host, gyro_fmu, tmp_path, which,
                                                   system_site_venv):
    """The recorded interpreter no longer exists: python3 on PATH is probed and runs the FMU,
    as the unbroken FMU runs; a warning names the recorded one and why it was skipped."""
    if which == "test venv":
        bin_dir = Path(sys.executable).parent
    elif system_site_venv is None:
        pytest.skip("this interpreter's base Python has no numpy/scipy of its own")
    else:
        bin_dir = system_site_venv / "bin"
    params, inputs, outputs, h, n = _experiment()
    t_ref, y_ref, proc = run_host(fmi_host, gyro_fmu, params, inputs, outputs, h, n,
                                  tmp_path / "unbroken")
    _assert_ran(proc, "unbroken MemsGyro")
    moved = _moved_away(gyro_fmu, tmp_path / "moved")
    t, y, proc = run_host(fmi_host, moved, params, inputs, outputs, h, n, tmp_path / "run",
                          env=_path_env(bin_dir))
    _assert_ran(proc, f"MemsGyro on {which}")
    assert np.array_equal(t, t_ref) and len(t) == n + 1
    _assert_agree(y_ref, y, f"MemsGyro on {which}")
    assert _fmu_errors(proc.stderr) == [], proc.stderr
    (warning,) = _warnings(proc.stderr)
    assert f"python3 on PATH ({bin_dir / 'python3'})" in warning, warning
    assert "recorded /nonexistent/gone" in warning and "not found" in warning, warning


def test_gyro_fmu_python_is_tried_first(fmi_host, gyro_fmu, tmp_path, bare_venv):
    """GYRO_FMU_PYTHON wins: a python without numpy there is probed and rejected (the warning
    says so), and the next candidate runs the FMU; a good one there is used although the
    recorded interpreter is gone and PATH holds none."""
    params, inputs, outputs, h, n = _experiment()
    t_ref, y_ref, _ = run_fmpy(gyro_fmu, params, inputs, outputs, h, n)
    bare = bare_venv / "bin" / "python"
    _, y, proc = run_host(fmi_host, gyro_fmu, params, inputs, outputs, h, n, tmp_path / "a",
                          env={PYTHON_ENVIRONMENT_VARIABLE: str(bare)})
    _assert_ran(proc, "MemsGyro, GYRO_FMU_PYTHON without numpy")
    _assert_agree(y_ref, y, "MemsGyro, GYRO_FMU_PYTHON without numpy")
    (warning,) = _warnings(proc.stderr)
    assert f"GYRO_FMU_PYTHON={bare}: numpy missing, scipy missing" in warning, warning
    assert "running on the recorded Python" in warning, warning

    moved = _moved_away(gyro_fmu, tmp_path / "moved")
    _, y, proc = run_host(fmi_host, moved, params, inputs, outputs, h, n, tmp_path / "b",
                          env={"PATH": "/nonexistent",
                               PYTHON_ENVIRONMENT_VARIABLE: sys.executable})
    _assert_ran(proc, "MemsGyro, GYRO_FMU_PYTHON")
    _assert_agree(y_ref, y, "MemsGyro, GYRO_FMU_PYTHON")
    assert _fmu_errors(proc.stderr) == [] and _warnings(proc.stderr) == [], proc.stderr


def test_no_suitable_python(fmi_host, gyro_fmu, tmp_path):
    """Nothing fits (recorded interpreter gone, no python3 on PATH, no GYRO_FMU_* variables):
    fmi2Instantiate returns NULL with one message naming each candidate and why it was
    rejected; the host carries on and exits 0."""
    moved = _moved_away(gyro_fmu, tmp_path / "moved")
    _, _, proc = run_host(fmi_host, moved, {}, {"rate_3": np.zeros(3)}, ["theta_1"], 2e-6, 3,
                          tmp_path / "run", env={"PATH": "/nonexistent"}, expect_instance=False)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-4000:])
    assert re.search(r"^fmi_host: fmi2Instantiate returned NULL, as the plan expects$",
                     proc.stderr, re.M), proc.stderr
    (error,) = _fmu_errors(proc.stderr)
    cfg = tmp_path / "run" / "MemsGyro" / "resources" / CONFIG_FILE
    recorded = _config_value("executable")[0]
    v = f"{sys.version_info[0]}.{sys.version_info[1]}"
    assert error == (
        f"no Python to run this FMU on: GYRO_FMU_PYTHON not set; GYRO_FMU_PYTHON_CONFIG not set; "
        f"recorded /nonexistent/gone{recorded} ({cfg}): not found; "
        f"python3 on PATH: not found (PATH=/nonexistent); set GYRO_FMU_PYTHON to the python "
        f"executable of an environment with Python {v} (a shared libpython), numpy and scipy"
    ), error
    print(error)


def test_probe_rejects_another_version(fmi_host, gyro_fmu, tmp_path):
    """A python of another minor version than the build's is rejected by the probe (the bridge
    is compiled for the build's), and so is a path that is not a python."""
    exe = _other_python()
    if exe is None:
        pytest.skip("no other CPython >= 3.11 with a shared libpython beside this one")
    _, _, proc = run_host(fmi_host, gyro_fmu, {}, {"rate_3": np.zeros(3)}, ["theta_1"], 2e-6, 3,
                          tmp_path / "run", env={PYTHON_ENVIRONMENT_VARIABLE: str(exe)})
    _assert_ran(proc, "MemsGyro")
    (warning,) = _warnings(proc.stderr)
    v = f"{sys.version_info[0]}.{sys.version_info[1]}"
    assert re.search(rf"GYRO_FMU_PYTHON={re.escape(str(exe))}: Python 3\.\d+, but this FMU's "
                     rf"runtime is built for Python {re.escape(v)}", warning), warning
