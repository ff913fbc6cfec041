"""``loads``: :func:`json.loads` that fails on ``NaN``, ``Infinity`` and ``-Infinity``.

Every ``--json`` output and ``results.json`` the tests read goes through it: the project writes
strict JSON (a non-finite value is ``null`` with a ``<key>_note``).
"""

from __future__ import annotations

import json
from typing import Any


def _reject(constant: str) -> Any:
    raise AssertionError(f"non-strict JSON constant {constant}")


def loads(text: str) -> Any:
    """Parse ``text`` as strict JSON (``AssertionError`` on NaN or Infinity)."""
    return json.loads(text, parse_constant=_reject)
