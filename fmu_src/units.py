"""SI unit strings and their FMI 2.0 ``<BaseUnit>`` exponents.

A unit string follows the Modelica/FMI convention: factors joined by ``.``, an integer exponent
written directly after a symbol (``m/s2``, ``kg.m2``, ``m-1``), at most one ``/`` whose
denominator may be parenthesised (``kg/(m.s2)``), and ``1`` for a dimensionless quantity.
Only coherent SI units are known (factor 1, offset 0): no prefixes, no degrees.

Used by the FMU builder only; it is not shipped inside an FMU.
"""

from __future__ import annotations

import re
from collections import Counter

__all__ = ["BASE_UNITS", "DERIVED_UNITS", "ROOT_UNITS", "base_exponents", "is_dimensionless"]

#: exponent attribute names of FMI 2.0 ``<BaseUnit>`` (``rad`` is an FMI base unit too)
BASE_UNITS: tuple[str, ...] = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

#: coherent SI derived units in base-unit exponents
DERIVED_UNITS: dict[str, dict[str, int]] = {
    "N": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "Hz": {"s": -1},
    "C": {"s": 1, "A": 1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "S": {"kg": -1, "m": -2, "s": 3, "A": 2},
    "F": {"kg": -1, "m": -2, "s": 4, "A": 2},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "Wb": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "T": {"kg": 1, "s": -2, "A": -1},
}

#: units whose SI form has half-integer exponents, which FMI 2.0's integer ``<BaseUnit>`` cannot
#: hold: declared by name only (noise densities)
ROOT_UNITS: frozenset[str] = frozenset({"rad/sqrt(Hz)"})

_FACTOR = re.compile(r"^([A-Za-z]+)([+-]?\d+)?$")


def _factor_exponents(factor: str, unit: str) -> Counter:
    if factor == "1":
        return Counter()
    match = _FACTOR.match(factor)
    if match is None:
        raise ValueError(f"cannot parse factor {factor!r} of unit {unit!r}")
    symbol, power = match.group(1), int(match.group(2) or 1)
    if symbol in BASE_UNITS:
        exps = {symbol: 1}
    elif symbol in DERIVED_UNITS:
        exps = DERIVED_UNITS[symbol]
    else:
        raise ValueError(f"unknown unit symbol {symbol!r} in unit {unit!r} (coherent SI only)")
    return Counter({k: v * power for k, v in exps.items()})


def _product_exponents(text: str, unit: str) -> Counter:
    if text.startswith("(") and text.endswith(")"):
        text = text[1:-1]
    if not text or "(" in text or ")" in text or "/" in text:
        raise ValueError(f"cannot parse unit {unit!r}")
    total: Counter = Counter()
    for factor in text.split("."):
        total.update(_factor_exponents(factor, unit))
    return total


def base_exponents(unit: str) -> dict[str, int]:
    """Exponents of the SI base units of a unit string.

    Parameters
    ----------
    unit : str
        Unit string, e.g. ``"rad/s"``, ``"N.m"``, ``"m/s2"``, ``"kg/m3"``, ``"1"``.

    Returns
    -------
    dict of str to int
        Non-zero exponents keyed by the ``<BaseUnit>`` attribute names of :data:`BASE_UNITS`,
        in that order; empty for a dimensionless unit.

    Raises
    ------
    ValueError
        If the string cannot be parsed or uses an unknown symbol.
    """
    if not isinstance(unit, str) or not unit.strip() or unit != unit.strip():
        raise ValueError(f"invalid unit string {unit!r}")
    if unit in ROOT_UNITS:
        raise ValueError(f"unit {unit!r} has half-integer SI exponents")
    numerator, slash, denominator = unit.partition("/")
    total = _product_exponents(numerator, unit)
    if slash:
        total.subtract(_product_exponents(denominator, unit))
    return {name: total[name] for name in BASE_UNITS if total[name] != 0}


def is_dimensionless(unit: str) -> bool:
    """Whether a unit string has all base-unit exponents zero (e.g. ``"1"``)."""
    return not base_exponents(unit)
