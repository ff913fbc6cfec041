"""The product's own text is self-contained: it never refers to the process that built it.

The text files of the product -- ``README.md``, ``system_examples/README.md``, the Markdown,
reStructuredText and Python files under ``docs/``, every ``.py`` under ``reduced_order/``,
``fmu_src/``, ``system_examples/`` and ``benchmarks/``, and the comments and string literals of
the C runtime (``fmu_src/runtime/*.c``, ``*.h``) -- may not contain

* a specification-section reference: the word ``SPEC`` (``SPEC 3.2``, ``SPEC.md``; an
  identifier such as ``SLAVE_SPEC_FILE`` is not the word);
* an issue reference: ``issue 4``, ``issues #12`` (any case);
* a commit reference: ``commit 1a2b3c4`` or ``1a2b3c4 commit`` (a third-party tool's commit,
  named as its version, is allowed: :data:`THIRD_PARTY_COMMITS`);
* a path or link leaving the repository: ``../shared`` anywhere, or a relative link target
  (Markdown ``[text](target)``, ``[ref]: target``, HTML ``href``/``src``, reStructuredText
  ```text <target>`_`` and ``.. include::``-like directives) that resolves outside the
  repository root;
* the word ``session`` (the build process), except pytest's ``scope="session"``.

The files are those git knows (tracked, or new and not ignored), so build outputs and virtual
environments are never walked; tests are not product text and are not walked. Each check lists
every offending ``file:line`` at once.
"""

from __future__ import annotations

import os
import re
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path, PurePosixPath

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: the product's text files, as patterns over paths relative to the repository root
PRODUCT_FILES = re.compile(
    r"^(README\.md|system_examples/README\.md"
    r"|docs/.+\.(md|py|rst)"
    r"|(reduced_order|fmu_src|system_examples|benchmarks)/.+\.py"
    r"|fmu_src/runtime/[^/]+\.[ch])$")

SPEC_REF = re.compile(r"\bSPEC\b")
ISSUE_REF = re.compile(r"\bissues?\s*#?\d+", re.I)
COMMIT_REF = re.compile(
    r"\bcommits?\s+(?P<a>[0-9a-f]{7,40})\b|\b(?P<b>[0-9a-f]{7,40})\s+commits?\b", re.I)
#: commits of third-party tools, named as their version (not the history of this project)
THIRD_PARTY_COMMITS = frozenset({"c704b98"})  # the FMU Compliance Checker built from source
SHARED_PATH = re.compile(r"\.\./+shared\b")
SESSION = re.compile(r"\bsessions?\b", re.I)
PYTEST_SESSION = re.compile(r"""scope\s*=\s*["']session["']""")

#: relative link targets: Markdown inline links and images, reference definitions, HTML
#: attributes, reStructuredText hyperlinks and file directives (group "target")
LINK_TARGETS = (
    re.compile(r"\]\(\s*<?(?P<target>[^)\s>]+)>?(?:\s+[\"'(][^)]*)?\)"),
    re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(?P<target>[^\s>]+)", re.M),
    re.compile(r"""\b(?:href|src)\s*=\s*["'](?P<target>[^"']+)["']"""),
    re.compile(r"`[^`<]*<(?P<target>[^`>]+)>`__?"),
    re.compile(r"^\s*\.\.\s+(?:include|literalinclude|image|figure|csv-table)::\s*"
               r"(?P<target>\S+)", re.M),
)
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def product_files() -> list[str]:
    """Paths (relative, POSIX) of the product's text files that git knows."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT, capture_output=True, text=True, check=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        pytest.skip("not a git checkout: the product's files are those git tracks")
    names = sorted({n for n in out.split("\0") if n and PRODUCT_FILES.match(n)})
    return [n for n in names if (ROOT / n).is_file()]


def c_text(source: str) -> str:
    """The comments and string literals of C ``source``, everything else blanked, with the line
    breaks kept (so that line numbers stay those of the file).

    >>> c_text('int a; /* see SPEC 7 */ f("x"); // y').split()
    ['see', 'SPEC', '7', 'x', 'y']
    """
    token = re.compile(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'', re.S)
    kept: list[str] = []
    last = 0
    for m in token.finditer(source):
        kept.append(re.sub(r"[^\n]", " ", source[last:m.start()]))
        text = m.group(0)
        if text.startswith("/*"):
            text = "  " + text[2:-2] + "  "
        elif text.startswith("//"):
            text = "  " + text[2:]
        elif text.startswith('"'):
            text = " " + text[1:-1] + " "
        else:
            text = re.sub(r"[^\n]", " ", text)  # a character constant carries no words
        kept.append(text)
        last = m.end()
    kept.append(re.sub(r"[^\n]", " ", source[last:]))
    return "".join(kept)


def product_text(name: str) -> str:
    """The text of ``name`` that the checks read: the C runtime's comments and strings, else all."""
    text = (ROOT / name).read_text(encoding="utf-8")
    return c_text(text) if name.endswith((".c", ".h")) else text


def leaves_repository(name: str, target: str) -> bool:
    """Whether the link ``target`` written in the file ``name`` resolves outside the repository.

    >>> leaves_repository("docs/a.md", "../README.md"), leaves_repository("docs/a.md", "../../x")
    (False, True)
    >>> leaves_repository("README.md", "https://example.org/../x"), leaves_repository("a.md", "#s")
    (False, False)
    """
    target = target.split("#", 1)[0].split("?", 1)[0]
    if not target or SCHEME.match(target) or target.startswith("/"):
        return False  # an anchor, a URL or a path from the repository root
    resolved = os.path.normpath(PurePosixPath(name).parent / target)
    return resolved == ".." or resolved.startswith("../")


def line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def spec_refs(name: str, text: str) -> Iterator[int]:
    for m in SPEC_REF.finditer(text):
        yield line_of(text, m.start())


def issue_refs(name: str, text: str) -> Iterator[int]:
    for m in ISSUE_REF.finditer(text):
        yield line_of(text, m.start())


def commit_refs(name: str, text: str) -> Iterator[int]:
    for m in COMMIT_REF.finditer(text):
        if (m.group("a") or m.group("b")).lower() not in THIRD_PARTY_COMMITS:
            yield line_of(text, m.start())


def outside_paths(name: str, text: str) -> Iterator[int]:
    for m in SHARED_PATH.finditer(text):
        yield line_of(text, m.start())
    if name.endswith((".md", ".rst")):
        for pattern in LINK_TARGETS:
            for m in pattern.finditer(text):
                if leaves_repository(name, m.group("target")):
                    yield line_of(text, m.start("target"))


def session_words(name: str, text: str) -> Iterator[int]:
    for m in SESSION.finditer(text):
        line_start = text.rfind("\n", 0, m.start()) + 1
        line_end = text.find("\n", m.end())
        line = text[line_start:line_end if line_end >= 0 else len(text)]
        if not PYTEST_SESSION.search(line):
            yield line_of(text, m.start())


CHECKS: dict[str, Callable[[str, str], Iterator[int]]] = {
    "a specification-section reference (SPEC)": spec_refs,
    "an issue reference": issue_refs,
    "a commit reference": commit_refs,
    "a path or link leaving the repository": outside_paths,
    "the word 'session' (the build process)": session_words,
}


def offences(check: Callable[[str, str], Iterator[int]], files: list[str]) -> list[str]:
    """``file:line: text`` of every line of ``files`` that ``check`` flags."""
    found = []
    for name in files:
        text = product_text(name)
        original = (ROOT / name).read_text(encoding="utf-8").splitlines()
        for n in sorted(set(check(name, text))):
            found.append(f"{name}:{n}: {original[n - 1].strip()[:120]}")
    return found


@pytest.fixture(scope="module")
def files() -> list[str]:
    return product_files()


def test_the_product_files_are_found(files):
    assert "README.md" in files
    assert any(f.startswith("reduced_order/") for f in files)
    assert any(f.startswith("fmu_src/runtime/") and f.endswith(".c") for f in files)


@pytest.mark.parametrize("what", list(CHECKS))
def test_product_text_is_self_contained(what, files):
    found = offences(CHECKS[what], files)
    assert not found, f"{len(found)} line(s) with {what}:\n" + "\n".join(found)


# ------------------------------------------------------------------- the checks themselves
@pytest.mark.parametrize("text", [
    "the FMU parameters of SPEC 3.2", "(SPEC 9.1)", "see SPEC.md", "SPEC 8's JSON rows",
])
def test_spec_references_are_found(text):
    assert list(spec_refs("x.py", text)) == [1]


@pytest.mark.parametrize("text", [
    "SLAVE_SPEC_FILE = 'x'", "SPEC_GRAMMAR", "_SPEC.match(s)", "a specification", "spec = 1",
])
def test_spec_identifiers_are_not_references(text):
    assert not list(spec_refs("x.py", text))


@pytest.mark.parametrize("text", ["(issue 4)", "issue #6", "Issues 12", "issue12", "issues #3, #4"])
def test_issue_references_are_found(text):
    assert list(issue_refs("x.py", text)) == [1]


@pytest.mark.parametrize("text", ["known issues", "an issue of the importer", "issues: none"])
def test_issue_words_without_a_number_are_not_references(text):
    assert not list(issue_refs("x.py", text))


@pytest.mark.parametrize(("text", "flagged"), [
    ("built at commit 52dbf30", True), ("1a2b3c4d commit", True), ("Commit ABCDEF0", True),
    ("commit the FMU", False), ("a digest 1a2b3c4d5e", False),
    ("FMU Compliance Checker (commit c704b98)", False),
])
def test_commit_references(text, flagged):
    assert bool(list(commit_refs("x.py", text))) is flagged


@pytest.mark.parametrize(("name", "text", "flagged"), [
    ("README.md", "[`SPEC.md`](../shared/SPEC.md)", True),
    ("x.py", "see ../shared/paper/gyro.pdf", True),
    ("README.md", "[a](../elsewhere/a.md)", True),
    ("docs/a.md", "![fig](../../img/a.png)", True),
    ("docs/a.md", "[b]: ../../b.md", True),
    ("docs/a.rst", "`b <../../b.html>`_", True),
    ("docs/a.rst", ".. include:: ../../x.md", True),
    ("docs/a.md", '<img src="../../a.png">', True),
    ("docs/a.md", "[readme](../README.md) and [api](api.md#top)", False),
    ("docs/a.rst", ".. include:: ../README.md", False),
    ("README.md", "[docs](docs/index.md), [w](https://example.org/../a), [s](#sec)", False),
    ("x.py", "[a](../../a.md) in Python is not a link", False),
])
def test_paths_leaving_the_repository(name, text, flagged):
    assert bool(list(outside_paths(name, text))) is flagged


@pytest.mark.parametrize(("text", "flagged"), [
    ("measured in this session", True),
    ("from earlier Sessions", True),
    ('@pytest.fixture(scope="session")', False),
    ("@pytest.fixture(scope='session')", False),
    ("sessional", False),
])
def test_session_words(text, flagged):
    assert bool(list(session_words("x.py", text))) is flagged


def test_c_text_keeps_comments_strings_and_lines():
    source = 'int spec = 1; /* line 1\n SPEC 7 */\nchar c = \'"\'; puts("issue 4"); // end\n'
    text = c_text(source)
    assert text.count("\n") == source.count("\n")
    assert list(spec_refs("a.c", text)) == [2]
    assert list(issue_refs("a.c", text)) == [3]
    assert "spec" not in text and "puts" not in text
