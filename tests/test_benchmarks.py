"""Every ``benchmarks/*.py`` runs in its ``--smoke`` mode, so that the hand-run benchmarks cannot
rot unnoticed: exit status 0 and, where a benchmark checks its accuracy, the figure it prints on
its ``accuracy check: ... <value> (target <= <limit>)`` line below the target of this file.

The scripts are found with a glob (a new benchmark is covered without editing this file); those
that take ``--fmu-dir`` get the session's prebuilt FMUs (``fmu_dir``), so that no benchmark
builds them again. About 40 s on 2 shared cores, hence ``slow``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((REPO / "benchmarks").glob("*.py"))
#: the accuracy target of each benchmark that checks one (its printed limit may only be tighter)
ACCURACY_TARGETS = {"fmu_step_speed.py": 1e-6, "montecarlo_speed.py": 1e-8}
_NUMBER = r"[-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|nan|inf)"
ACCURACY_LINE = re.compile(rf"^accuracy check: .*?({_NUMBER}) \(target <= ({_NUMBER})\)",
                           re.MULTILINE)

pytestmark = pytest.mark.slow


def test_benchmarks_found():
    assert len(SCRIPTS) >= 9, SCRIPTS
    assert set(ACCURACY_TARGETS) <= {p.name for p in SCRIPTS}


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_smoke(script: Path, request):
    source = script.read_text()
    assert "--smoke" in source, f"{script.name} has no --smoke mode"
    cmd = [sys.executable, str(script), "--smoke"]
    if "--fmu-dir" in source:
        cmd += ["--fmu-dir", str(request.getfixturevalue("fmu_dir"))]
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
    r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    report = f"{' '.join(cmd[1:])}\nstdout:\n{r.stdout[-4000:]}\nstderr:\n{r.stderr[-4000:]}"
    assert r.returncode == 0, report
    assert r.stdout.strip(), report
    checks = [(float(v), float(limit)) for v, limit in ACCURACY_LINE.findall(r.stdout)]
    target = ACCURACY_TARGETS.get(script.name)
    if target is None:
        return
    assert checks, f"no 'accuracy check:' line\n{report}"
    for value, limit in checks:
        assert limit <= target, f"printed target {limit:g} looser than {target:g}\n{report}"
        assert value < target, report
