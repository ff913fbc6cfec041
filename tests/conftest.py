"""Session fixtures shared by the test modules.

* ``paper_design`` -- ``reduced_order.preset("paper")`` (a frozen dataclass: safe to share).
* ``paper_model`` -- ``reduced_order.symmetric_modal_model(paper_design)`` (frozen too).
* ``fmu_dir`` -- one build of every project FMU (``fmu_src.build.build_all``: MemsGyro,
  DriveElectronics, SenseElectronics, GyroSensor) per test session, in a session temporary
  folder. Tests must not write into it; tests that need a *different* FMU (infrastructure
  test slaves, NullGyro) build their own.
"""

from __future__ import annotations

import os
import sys

# one BLAS thread per process: the suite runs a test per core (``pytest -n auto``), and a BLAS
# that spins a second thread on the small matrices of these models only steals a core. The
# processes the tests start inherit it; the seeded records are also checked on OpenBLAS's own
# thread count (test_reproducible_noise).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if "numpy" in sys.modules:  # loaded before this file (a plugin): limit its BLAS directly
    from threadpoolctl import threadpool_limits

    threadpool_limits(int(os.environ["OPENBLAS_NUM_THREADS"]), user_api="blas")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from reduced_order import preset, symmetric_modal_model  # noqa: E402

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
