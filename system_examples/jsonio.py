"""Strict JSON and atomic files: the one JSON writer of the demo's results and of the commands.

It writes the demo's ``results.json`` and the output of every ``gyro-fmu ... --json``.

Objects with ``to_dict()`` are written through it, numpy scalars and arrays converted, and every
non-finite float written as ``null`` with a neighbouring ``"<key>_note"`` saying why, so that any
strict parser (``json.loads(..., parse_constant=...)`` rejecting ``NaN``/``Infinity``) reads it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.files import write_whole_path

__all__ = ["json_ready", "json_text", "write_atomic"]


def json_ready(obj: Any, notes: bool = True) -> Any:
    """``obj`` as plain JSON types: objects with ``to_dict()`` through it, numpy scalars and
    arrays as numbers and lists, tuples as lists, paths as strings, and every non-finite float as
    ``None``; with ``notes``, a dictionary entry ``key`` that became (or holds) null gets a
    neighbour ``key_note`` saying why (``"not finite: nan"``).

    Parameters
    ----------
    obj : any
        Dictionaries, sequences, numbers, strings, numpy values, paths, dataclasses and objects
        with ``to_dict()``.
    notes : bool
        Add the ``key_note`` entries.

    Raises
    ------
    TypeError
        For any other type.
    """
    if hasattr(obj, "to_dict") and callable(obj.to_dict):
        return json_ready(obj.to_dict(), notes)
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist(), notes)
    if isinstance(obj, np.generic):
        return json_ready(obj.item(), notes)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, dict):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out[str(k)] = json_ready(v, notes)
            why = _non_finite(v) if notes else None
            if why and f"{k}_note" not in obj:
                out[f"{k}_note"] = why
        return out
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [json_ready(v, notes) for v in obj]
    if isinstance(obj, complex):
        return json_ready([obj.real, obj.imag], notes)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return json_ready(asdict(obj), notes)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def _non_finite(v: Any) -> str | None:
    """Why ``v`` (a number or a flat sequence of numbers) is written with nulls, or None."""
    if isinstance(v, (float, np.floating)) and not math.isfinite(v):
        return f"not finite: {float(v)!r}"
    if isinstance(v, (list, tuple, np.ndarray)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            return None
        bad = int(a.size - np.count_nonzero(np.isfinite(a)))
        if bad:
            return f"{bad} of {a.size} values not finite (written as null)"
    return None


def json_text(obj: Any, indent: int | None = None) -> str:
    """Strict JSON text of ``obj`` (:func:`json_ready`; never ``NaN`` or ``Infinity``).

    Parameters
    ----------
    obj : any
        See :func:`json_ready`.
    indent : int or None
        As :func:`json.dumps`.
    """
    return json.dumps(json_ready(obj), indent=indent, allow_nan=False)


def write_atomic(path: str | os.PathLike, write: Callable[[Path], Any]) -> Path:
    """Create ``path`` through ``write(tmp_path)`` and ``os.replace``: an interrupted run leaves
    either the previous file or the complete new one, never a truncated one.

    ``tmp_path`` has ``path``'s name inside a new private folder next to it
    (:func:`reduced_order.files.write_whole_path`), so no planted link is ever written through,
    and a symbolic link at ``path`` is replaced by the new file.

    Parameters
    ----------
    path : path
        The file to create or replace.
    write : callable
        ``write(tmp)`` writes the complete content to the path ``tmp`` (a :class:`Path`).

    Returns
    -------
    Path
        ``path``.
    """
    return write_whole_path(path, write)
