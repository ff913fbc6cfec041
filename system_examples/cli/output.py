"""The one JSON writer of the ``gyro-fmu`` commands: strict JSON on stdout.

:func:`print_design_result` prints a design study's result (``backbone``, ``modematch``) as JSON
or as its table.

:func:`system_examples.jsonio.json_text` (also the writer of the demo's ``results.json``): objects
with ``to_dict()`` through it, numpy scalars and arrays converted, non-finite floats as ``null``
with a neighbouring ``"<key>_note": "not finite: ..."``, and ``allow_nan=False``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

__all__ = ["print_json", "print_design_result", "name_written"]


def print_json(obj: Any, indent: int | None = 2) -> None:
    """Print ``obj`` as strict JSON on stdout."""
    from system_examples.jsonio import json_text

    print(json_text(obj, indent=indent))


def print_design_result(args: argparse.Namespace, result: Any,
                        format_table: Callable[[dict], str]) -> None:
    """Print a design study's ``result`` (with ``to_dict()``): strict JSON with ``--json``, its
    table otherwise; the preset and any ``--set`` overrides are part of it."""
    out = {"preset": args.preset, **result.to_dict()}
    if args.overrides:
        out["overrides"] = dict(args.overrides)
    if args.json:
        print_json(out)
    else:
        print(format_table(out))


def name_written(paths: Iterable[str | Path]) -> None:
    """Name the written files on stderr (stdout keeps the table or JSON)."""
    for path in paths:
        print(f"wrote {path}", file=sys.stderr)
