"""The one JSON writer of the ``gyro-fmu`` commands: strict JSON on stdout.

:func:`system_examples.jsonio.json_text` (also the writer of the demo's ``results.json``): objects
with ``to_dict()`` through it, numpy scalars and arrays converted, non-finite floats as ``null``
with a neighbouring ``"<key>_note": "not finite: ..."``, and ``allow_nan=False``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["print_json"]


def print_json(obj: Any, indent: int | None = 2) -> None:
    """Print ``obj`` as strict JSON on stdout."""
    from system_examples.jsonio import json_text

    print(json_text(obj, indent=indent))
