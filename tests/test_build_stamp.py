"""A folder of FMUs knows what it was built from: FMUs older than the sources are rebuilt.

* :func:`fmu_src.build.build_all` writes the stamp (version and source digest) beside the FMUs;
* the digest changes with any source file, and only then;
* :func:`system_examples.demo.ensure_fmus` reuses current FMUs silently, rebuilds stale ones
  with a line saying so, and rebuilds current ones on request.
"""

from __future__ import annotations

import json
import shutil

import pytest

from fmu_src import build
from fmu_src.build import BUILD_STAMP_FILE, FMU_NAMES, fmus_are_current, source_digest
from system_examples.demo import ensure_fmus


def test_the_digest_follows_the_sources(tmp_path, monkeypatch):
    copy = tmp_path / "reduced_order"
    shutil.copytree(build.REDUCED_ORDER_DIR, copy,
                    ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(build, "REDUCED_ORDER_DIR", copy)
    before = source_digest()
    assert source_digest() == before  # deterministic
    (copy / "notes.txt").write_text("not a source\n")
    assert source_digest() == before
    constants = copy / "constants.py"
    constants.write_text(constants.read_text() + "\n# changed\n")
    assert source_digest() != before


def test_the_session_build_is_current(fmu_dir):
    stamp = json.loads((fmu_dir / BUILD_STAMP_FILE).read_text())
    assert stamp["source_digest"] == source_digest()
    assert stamp["fmus"] == [f"{name}.fmu" for name in FMU_NAMES]
    assert fmus_are_current(fmu_dir)


@pytest.mark.slow
def test_stale_fmus_are_rebuilt_and_current_ones_reused(fmu_dir, tmp_path):
    folder = tmp_path / "fmus"
    shutil.copytree(fmu_dir, folder)
    said: list[str] = []
    ensure_fmus(folder, log=said.append)
    assert said == []  # current: reused without a word

    stamp = json.loads((folder / BUILD_STAMP_FILE).read_text())
    stamp["source_digest"] = "0" * 64  # built from other sources
    (folder / BUILD_STAMP_FILE).write_text(json.dumps(stamp))
    assert not fmus_are_current(folder)
    ensure_fmus(folder, log=said.append)
    assert said[0] == f"the FMUs in {folder} were built from other sources: rebuilding them"
    assert "building GyroSensor.fmu ..." in said
    assert fmus_are_current(folder)

    (folder / BUILD_STAMP_FILE).unlink()  # no stamp: FMUs of unknown origin
    assert not fmus_are_current(folder)
