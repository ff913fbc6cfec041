"""The documentation site: its examples run, it builds with warnings as errors, and its
generated FMU tables are the built FMUs' modelDescription.

* Every ```python and ```bash example of the pages in ``PAGES`` runs and prints the figures
  written beside it (the machinery and its conventions: ``tests/test_readme.py``).
* The Sphinx site builds with ``-W`` into a temporary folder (``slow``: it builds the FMUs for
  the generated tables and imports every module for the API reference).
* The variable tables that ``docs/_ext/gyro_docs.py`` generates from the slave classes'
  declarations equal the modelDescription.xml of the session's FMUs (``fmu_dir``), variable by
  variable: name, causality, variability, type, unit, start, min, max and description.
* The pages are self-contained: no links out of the repository, no internal references.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys

import pytest
from test_readme import ROOT, page_examples, run_page

DOCS = ROOT / "docs"
PAGES = ("docs/getting_started.md", "docs/tutorials/fmu_import.md",
         "docs/tutorials/python_control.md", "docs/tutorials/closed_loop.md",
         "docs/scale_out.md", "docs/importers.md")


def _gyro_docs():
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import gyro_docs
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    return gyro_docs


@pytest.mark.parametrize("page", PAGES)
def test_page_examples_run(page, tmp_path, request):
    examples = page_examples(ROOT / page)
    assert examples, f"{page} has no examples"
    failures = run_page(page, tmp_path, request, ("python", "bash"))
    assert not failures, "\n".join(failures)


def test_tutorials_state_their_output():
    for page in PAGES[1:4]:
        examples = [e for e in page_examples(ROOT / page) if e.skip is None]
        assert all(e.expected is not None for e in examples if e.lang == "python"), page


def test_pages_are_self_contained():
    for path in [ROOT / "README.md", *DOCS.rglob("*.md")]:
        if path.is_relative_to(DOCS) and path.relative_to(DOCS).parts[0] in ("_build", "api"):
            continue
        text = path.read_text(encoding="utf-8")
        for pattern in (r"\bSPEC\b", r"\bissues?\s+#?\d", r"\bsession", r"\bcommit\b",
                        r"\.\./shared", r"\bout/fmus/"):
            assert not re.search(pattern, text), (path, pattern)
        for target in re.findall(r"\]\(([^)#\s]+)", text):
            assert "://" not in target, (path, target)
            assert (path.parent / target).exists(), (path, target)


def _as_number(text: str, kind: str):
    if text == "":
        return None
    if kind == "Boolean":
        return text == "true"
    return float(text)


def test_generated_fmu_tables_equal_the_model_descriptions(fmu_dir):
    from fmpy import read_model_description

    gyro_docs = _gyro_docs()
    for name in gyro_docs.FMU_NAMES:
        md = read_model_description(str(fmu_dir / f"{name}.fmu"))
        rows = gyro_docs.fmu_variable_rows(name)
        assert [r["name"] for r in rows] == [v.name for v in md.modelVariables], name
        for row, var in zip(rows, md.modelVariables):
            where = f"{name}.{var.name}"
            assert row["causality"] == var.causality, where
            assert row["variability"] == var.variability, where
            assert row["type"] == var.type, where
            assert row["description"] == var.description, where
            assert row["unit"] == (var.unit or "" if var.type == "Real" else ""), where
            for key, value in (("start", var.start), ("min", var.min), ("max", var.max)):
                want = _as_number(value, var.type) if isinstance(value, str) else value
                got = _as_number(row[key], row["type"])
                if want is None or got is None:
                    assert want is None and got is None, (where, key, want, got)
                elif isinstance(want, bool) or isinstance(got, bool):
                    assert bool(want) == bool(got), (where, key)
                else:
                    assert math.isclose(float(got), float(want), rel_tol=1e-9), (where, key)


def test_cli_reference_covers_every_command():
    from system_examples.cli import build_parser

    texts = _gyro_docs().cli_help_texts()
    parser = build_parser()
    commands = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"][0]
    assert set(texts) == {"gyro-fmu", *(f"gyro-fmu {c}" for c in commands.choices)}
    assert all(t.startswith("usage: gyro-fmu") for t in texts.values())


@pytest.mark.slow
def test_sphinx_builds_with_warnings_as_errors(tmp_path):
    out = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-j", "auto", "-b", "html",
                          "-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")],
                         capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-5000:]
    html = (tmp_path / "html" / "fmu_reference.html").read_text(encoding="utf-8")
    assert "rate_2_est" in html and "GyroSensor" in html
    assert "gyro-fmu montecarlo" in (tmp_path / "html" / "cli.html").read_text(encoding="utf-8")
