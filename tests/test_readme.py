"""The ```python blocks of the READMEs run as written.

How it works
------------
* Every fenced block opened with exactly ```` ```python ```` in each file of ``READMES`` is
  extracted (other languages -- ``bash``, plain fences -- are not run).
* The blocks of one file run in order in a fresh Python process (as a reader would run them,
  and so that a block cannot disturb the test process), in one
  temporary working directory (so a block may read a file that an earlier block wrote), each in
  a *fresh* namespace (``exec`` with only ``__name__ = "__readme__"``): a block must carry its
  own imports.
* **FMUs:** a block that needs the project's FMUs refers to them as the CLI writes them,
  ``out/fmus/<Name>.fmu`` (``MemsGyro.fmu``, ``DriveElectronics.fmu``,
  ``SenseElectronics.fmu``), relative to the working directory. If any block of the file
  contains ``.fmu``, the test creates ``out/fmus`` in the temporary working directory as a
  symlink to the session's ``fmu_dir`` (tests/conftest.py: one ``build_all`` per session), so
  nothing is built twice and nothing is written into the checkout.
* Matplotlib runs with the ``Agg`` backend; a block's stdout is captured.
* A failing block fails the test (no skip): the message names each failing block by its line in
  the README and shows the exception, so all broken blocks are listed at once.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
READMES = ("README.md", "system_examples/README.md")
FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """``(line of the opening fence, code)`` of every ```python block of ``path``."""
    text = path.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in FENCE.finditer(text)]


def test_block_extraction():
    text = "x\n```python\na = 1\n```\n```bash\nls\n```\n\n```python\nb = 2\nc = 3\n```\n"
    blocks = [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in FENCE.finditer(text)]
    assert blocks == [(2, "a = 1\n"), (9, "b = 2\nc = 3\n")]


def test_the_main_readme_has_python_blocks():
    assert len(python_blocks(ROOT / "README.md")) >= 2


@pytest.mark.parametrize("readme", [r for r in READMES if (ROOT / r).is_file()])
def test_readme_python_blocks_run(readme, tmp_path, monkeypatch, request):
    blocks = python_blocks(ROOT / readme)
    if not blocks:
        return  # nothing to run in this file (the main README is checked to have blocks above)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    if any(".fmu" in code for _, code in blocks):
        fmu_dir = request.getfixturevalue("fmu_dir")
        (tmp_path / "out").mkdir()
        os.symlink(fmu_dir, tmp_path / "out" / "fmus", target_is_directory=True)
    (tmp_path / "blocks.json").write_text(json.dumps(blocks))
    out = subprocess.run([sys.executable, "-c", RUNNER, readme], capture_output=True, text=True,
                         timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    failures = json.loads(out.stdout.splitlines()[-1])
    assert not failures, "\n".join(failures)


#: runs blocks.json's blocks in order, each in a fresh namespace; prints the failures as JSON
RUNNER = """
import contextlib, io, json, sys, traceback
failures = []
for line, code in json.load(open("blocks.json")):
    namespace = {"__name__": "__readme__"}
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            exec(compile(code, f"{sys.argv[1]}:{line}", "exec"), namespace)
    except Exception:
        failures.append(f"--- {sys.argv[1]}, block at line {line}:\\n{code}\\n"
                        + traceback.format_exc(limit=-3))
print(json.dumps(failures))
"""
