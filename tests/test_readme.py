"""The examples of the READMEs run as written and print the figures written beside them.

How it works
------------
* Every fenced block opened with exactly ```` ```python ```` or ```` ```bash ```` of a page is an
  example. In ``system_examples/README.md`` only the ``python`` blocks run (its shell lines
  are usage summaries); in the pages of ``EXECUTED_PAGES`` (README.md here, the tutorial pages
  in ``tests/test_docs.py``) the ``bash`` blocks run too.
* **Expected output:** a ```` ```text ```` block that is the next fenced block after an
  example is what the example prints. The test compares the printed text with it: the words
  must be the same, each number must agree within one unit of its last printed digit plus the
  page's relative tolerance for that block (``rtol``, below; default 0). A number is a token
  that is not part of a name (``rate_2_est`` holds none).
* **Annotations:** an HTML comment on the line before the opening fence,
  ``<!-- test: rtol=0.05 -->`` (a figure that varies more, e.g. a noise statistic) or
  ``<!-- test: skip=REASON -->`` (an example that needs what this environment cannot have:
  a fresh venv from PyPI, a tool that is not installable here). A skip needs its reason, and
  the reason is reported as a skipped test.
* The Python blocks of one page run in order in a fresh Python process (as a reader would run
  them, and so that a block cannot disturb the test process), in one temporary working
  directory (so a block may read a file that an earlier block wrote), each in a *fresh*
  namespace (``exec`` with only ``__name__ = "__readme__"``): a block must carry its own
  imports. The shell blocks run with ``bash -e -o pipefail`` in the same directory, with the
  test's Python first on ``PATH`` (``gyro-fmu``, ``fmpy``).
* **FMUs:** an example that needs the project's FMUs refers to them where ``gyro-fmu demo
  --out out/demo`` builds them, ``out/demo/fmus/<Name>.fmu``. If any example of the page
  mentions ``.fmu`` or ``out/demo``, the test creates ``out/demo/fmus`` in the temporary
  working directory as a symlink to the session's ``fmu_dir`` (tests/conftest.py: one
  ``build_all`` per session), so nothing is built twice and nothing is written into the
  checkout. (``out/fmus``, what ``gyro-fmu build`` writes by default, links there too.)
* Matplotlib runs with the ``Agg`` backend.
* A failing example fails the test: the message names each failing block by its line in the
  page and shows the exception or the differing output, so all broken blocks are listed at once.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
READMES = ("README.md", "system_examples/README.md")
#: pages whose bash blocks run too (the others: python blocks only)
EXECUTED_PAGES = ("README.md",)
FENCE = re.compile(r"^```([A-Za-z0-9_{}-]*)[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)
ANNOTATION = re.compile(r"<!--\s*test:\s*(.*?)\s*-->\s*\n\s*\Z", re.S)
NUMBER = re.compile(r"(?<![\w.])[-+−]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w])")


@dataclass
class Example:
    """One runnable block of a page."""

    line: int
    lang: str
    code: str
    expected: str | None = None
    rtol: float = 0.0
    skip: str | None = None


def page_examples(path: Path, languages: tuple[str, ...] = ("python", "bash")) -> list[Example]:
    """The examples of ``path`` (fenced ``languages`` blocks) with their expected output."""
    text = path.read_text(encoding="utf-8")
    fences = list(FENCE.finditer(text))
    out: list[Example] = []
    for i, m in enumerate(fences):
        if m.group(1) not in languages:
            continue
        ex = Example(text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2))
        note = ANNOTATION.search(text, fences[i - 1].end() if i else 0, m.start())
        if note:
            items = ([note.group(1)] if note.group(1).startswith("skip=")  # a reason may hold ";"
                     else note.group(1).split(";"))
            for item in items:
                key, _, value = item.strip().partition("=")
                if key == "rtol":
                    ex.rtol = float(value)
                elif key == "skip":
                    ex.skip = value.strip() or None
                    assert ex.skip, f"{path}:{ex.line}: a skip needs its reason"
                else:
                    raise AssertionError(f"{path}:{ex.line}: unknown annotation {key!r}")
        if i + 1 < len(fences) and fences[i + 1].group(1) == "text":
            ex.expected = fences[i + 1].group(2)
        out.append(ex)
    return out


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """``(line of the opening fence, code)`` of every ```python block of ``path``."""
    return [(e.line, e.code) for e in page_examples(path, ("python",))]


def _decimals_unit(token: str) -> float:
    """One unit of the last printed digit of ``token`` (``"0.195"`` -> 0.001)."""
    mantissa, _, exponent = token.lower().lstrip("+-−").partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (-decimals) * 10.0 ** int(exponent or 0)


def compare_output(expected: str, printed: str, rtol: float = 0.0) -> list[str]:
    """Differences between the expected and the printed text (empty: they agree)."""
    def split(text: str) -> tuple[str, list[str]]:
        words = " ".join(text.split())
        return NUMBER.sub("#", words), NUMBER.findall(words)

    (want_words, want), (got_words, got) = split(expected), split(printed)
    if want_words != got_words or len(want) != len(got):
        return [f"the text differs:\n  expected: {expected.strip()}\n  printed:  {printed.strip()}"]
    problems = []
    for e, g in zip(want, got):
        ve, vg = (float(s.replace("−", "-")) for s in (e, g))
        tol = _decimals_unit(e) + rtol * abs(ve)
        if not (math.isfinite(vg) and abs(vg - ve) <= tol * (1 + 1e-9)):
            problems.append(f"{g} printed where the page says {e} (tolerance {tol:.3g})")
    return problems


def test_block_extraction():
    text = ("x\n```python\na = 1\n```\n```bash\nls\n```\n\n<!-- test: rtol=0.1 -->\n"
            "```python\nb = 2\nc = 3\n```\nprints\n```text\n2 3\n```\n")
    path = ROOT / "tests" / "_extraction_probe.md"
    try:
        path.write_text(text)
        examples = page_examples(path)
    finally:
        path.unlink()
    assert [(e.line, e.lang, e.code) for e in examples] == [
        (2, "python", "a = 1\n"), (5, "bash", "ls\n"), (10, "python", "b = 2\nc = 3\n")]
    assert examples[2].rtol == 0.1 and examples[2].expected == "2 3\n"
    assert examples[0].expected is None


def test_output_comparison():
    assert compare_output("f 14700.00 Hz, rate_2_est 10.0000",
                          "f 14700.004 Hz, rate_2_est 10") == []
    assert compare_output("a 0.195 µrad", "a 0.196 µrad") == []  # one unit of the last digit
    assert compare_output("a 0.195 µrad", "a 0.197 µrad")
    assert compare_output("x 2.92", "x 3.0", rtol=0.05) == []
    assert compare_output("x 1.95e-07", "x 1.96e-07") == []
    assert compare_output("x 1 rad", "x 1 s")


def test_the_main_readme_has_examples():
    examples = page_examples(ROOT / "README.md")
    assert sum(e.lang == "python" for e in examples) >= 3
    assert sum(e.expected is not None for e in examples) >= 3


def test_main_readme_is_short_and_self_contained():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert text.count("\n") <= 250
    for pattern in (r"\bSPEC\b", r"\bissue\b", r"\bsession\b", r"\bcommit\b", r"\.\./",
                    r"out/fmus/"):
        assert not re.search(pattern, text, re.I), pattern
    for target in re.findall(r"\]\(([^)#]+)", text):
        assert "://" not in target, target
        assert (ROOT / target).exists(), target


def run_page(page: str, tmp_path: Path, request, languages: tuple[str, ...]) -> list[str]:
    """Run the examples of ``page`` in ``tmp_path``; the failures (empty: all passed)."""
    examples = page_examples(ROOT / page, languages)
    runnable = [e for e in examples if e.skip is None]
    if any(".fmu" in e.code or "out/demo" in e.code for e in runnable):
        fmu_dir = request.getfixturevalue("fmu_dir")
        (tmp_path / "out" / "demo").mkdir(parents=True, exist_ok=True)
        for link in (tmp_path / "out" / "demo" / "fmus", tmp_path / "out" / "fmus"):
            if not link.exists():
                os.symlink(fmu_dir, link, target_is_directory=True)
    if any("native-fmus" in e.code for e in runnable):
        link = tmp_path / "out" / "demo" / "native-fmus"
        link.parent.mkdir(parents=True, exist_ok=True)
        if not link.exists():
            os.symlink(request.getfixturevalue("native_fmu_dir"), link, target_is_directory=True)
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    failures: list[str] = []
    py = [e for e in runnable if e.lang == "python"]
    printed: dict[int, str] = {}
    if py:
        (tmp_path / "blocks.json").write_text(json.dumps([(e.line, e.code) for e in py]))
        out = subprocess.run([sys.executable, "-c", RUNNER, page], capture_output=True,
                             text=True, timeout=900, cwd=tmp_path, env=env)
        assert out.returncode == 0, out.stderr[-3000:]
        result = json.loads(out.stdout.splitlines()[-1])
        failures += result["failures"]
        printed = {int(k): v for k, v in result["printed"].items()}
    for e in runnable:
        if e.lang == "bash":
            out = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", e.code],
                                 capture_output=True, text=True, timeout=900, cwd=tmp_path,
                                 env=env)
            if out.returncode != 0:
                failures.append(f"--- {page}, block at line {e.line} exited with "
                                f"{out.returncode}:\n{e.code}\n{out.stderr[-2000:]}")
                continue
            printed[e.line] = out.stdout
        if e.expected is not None and e.line in printed:
            problems = compare_output(e.expected, printed[e.line], e.rtol)
            if problems:
                failures.append(f"--- {page}, block at line {e.line}:\n" + "\n".join(problems))
    return failures


@pytest.mark.parametrize("readme", [r for r in READMES if (ROOT / r).is_file()])
def test_readme_examples_run(readme, tmp_path, request):
    languages = ("python", "bash") if readme in EXECUTED_PAGES else ("python",)
    if not page_examples(ROOT / readme, languages):
        return  # nothing to run in this file (the main README is checked to have blocks above)
    failures = run_page(readme, tmp_path, request, languages)
    assert not failures, "\n".join(failures)


def test_readme_skips_have_reasons():
    skipped = [e for e in page_examples(ROOT / "README.md") if e.skip]
    assert all(len(e.skip) > 10 for e in skipped)


#: runs blocks.json's blocks in order, each in a fresh namespace; prints the failures and what
#: each block printed as JSON
RUNNER = """
import contextlib, io, json, sys, traceback
failures, printed = [], {}
for line, code in json.load(open("blocks.json")):
    namespace = {"__name__": "__readme__"}
    buffer = io.StringIO()
    try:
        with contextlib.redirect_stdout(buffer):
            exec(compile(code, f"{sys.argv[1]}:{line}", "exec"), namespace)
    except Exception:
        failures.append(f"--- {sys.argv[1]}, block at line {line}:\\n{code}\\n"
                        + traceback.format_exc(limit=-3))
    printed[line] = buffer.getvalue()
print(json.dumps({"failures": failures, "printed": printed}))
"""
