"""``Result``: the ``to_dict()`` of the project's frozen result dataclasses, written once.

A result's JSON form is its fields, recursively: nested results and dataclasses as dicts, tuples
as lists, numpy arrays and scalars as Python lists and numbers, complex numbers (phasors, poles)
as ``[real, imag]``. Non-finite values stay as they are; the strict JSON writer
(:mod:`system_examples.jsonio`) turns them into ``null`` with a note.

numpy only: vendored into the FMUs.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Pole(Result):
...     s: complex
...     names: tuple
>>> Pole(-1 + 2j, ("a", "b")).to_dict()
{'s': [-1.0, 2.0], 'names': ['a', 'b']}
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ["plain", "Result"]


def plain(value: Any) -> Any:
    """``value`` as plain Python data (see the module docstring).

    Parameters
    ----------
    value : any
        A dataclass, dict, list, tuple, numpy array or scalar, complex or plain value.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value


class Result:
    """Mixin of the frozen result dataclasses: ``to_dict()`` from the fields."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary of the fields (SI units; complex as ``[real, imag]``)."""
        return plain(self)
