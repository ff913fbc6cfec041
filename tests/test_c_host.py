"""The project's FMUs run in a plain C host started with an empty environment.

``tests/fmi_host/fmi_host.c`` is an FMI 2.0 co-simulation host of our own (libc and libdl only).
Run as ``env -i fmi_host ...`` it shows that an FMU binary needs no ``LD_PRELOAD`` of libpython
and no ``PYTHONPATH``: each project FMU runs a few hundred steps of a non-trivial input profile
there and agrees with the same experiment run by fmpy in this process.
A bad parameter is reported through the host's logger and ends the run with fmi2Error.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmi_host import (
    EXIT_FMI_STATUS,
    compile_host,
    run_fmpy,
    run_host,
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
