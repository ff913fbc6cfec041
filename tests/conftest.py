"""Session fixtures shared by the test modules.

* ``paper_design`` -- ``reduced_order.preset("paper")`` (a frozen dataclass: safe to share).
* ``paper_model`` -- ``reduced_order.symmetric_modal_model(paper_design)`` (frozen too).
* ``fmu_dir`` -- one build of every project FMU (``fmu_src.build.build_all``: MemsGyro,
  DriveElectronics, SenseElectronics, GyroSensor) per test session, in a session temporary
  folder. Tests must not write into it; tests that need a *different* FMU (infrastructure
  test slaves, NullGyro) build their own.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from reduced_order import preset, symmetric_modal_model

FMU_NAMES = ("MemsGyro", "DriveElectronics", "SenseElectronics", "GyroSensor")


@pytest.fixture(scope="session")
def paper_design():
    """The paper preset design."""
    return preset("paper")


@pytest.fixture(scope="session")
def paper_model(paper_design):
    """Modal model of the symmetric paper device."""
    return symmetric_modal_model(paper_design)


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder holding every project FMU (built once)."""
    from fmu_src.build import build_all

    d = tmp_path_factory.mktemp("fmus")
    paths = build_all(d)
    assert sorted(p.name for p in paths) == sorted(f"{n}.fmu" for n in FMU_NAMES), paths
    return d


@pytest.fixture(scope="session")
def gyro_fmu(fmu_dir) -> Path:
    """The session's MemsGyro.fmu."""
    return fmu_dir / "MemsGyro.fmu"


@pytest.fixture(scope="session")
def sensor_fmu(fmu_dir) -> Path:
    """The session's GyroSensor.fmu."""
    return fmu_dir / "GyroSensor.fmu"


@pytest.fixture(scope="session")
def native_fmu_dir(tmp_path_factory) -> Path:
    """Folder holding the four native FMUs of the paper device (built once, by the command
    line: ``gyro-fmu build --native``)."""
    import contextlib
    import io
    import json

    from fmu_src.native_build import NATIVE_FMUS
    from system_examples.cli import main

    d = tmp_path_factory.mktemp("native_fmus")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["build", "--native", "--out", str(d), "--json"]) == 0
    assert list(json.loads(out.getvalue())["fmus"]) == list(NATIVE_FMUS)
    return d
