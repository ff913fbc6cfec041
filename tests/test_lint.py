"""The code base stays clean under the project's ruff configuration (``[tool.ruff]`` in
pyproject.toml: pycodestyle, pyflakes, isort, pyupgrade, bugbear; line length 100)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", str(ROOT)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-5000:] + out.stderr[-2000:]
