"""The options shared by the ``gyro-fmu`` commands, defined once as argparse parent parsers.

* :data:`DESIGN` -- ``--preset NAME`` and ``--set FIELD=VALUE`` (repeatable; the fields, units and
  ranges come from :meth:`reduced_order.physics.design.Design.parameters`);
* :data:`JSON` -- ``--json``;
* :data:`OUT` -- ``--out DIR`` (each command states its default, see :func:`out_dir`);
  :func:`add_plot_out_argument` -- ``--out DIR`` (alias ``--plot DIR``) of the commands that
  write plots only when asked.

Numbers are parsed strictly (:func:`number`): a decimal literal such as ``2.1e-6``, never
``1_000``, ``nan``, ``inf`` or ``0x10``, which Python's ``float()``/``int()`` alone would accept.
Bad values raise :class:`argparse.ArgumentTypeError` (inside argparse) or :class:`UserError`.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import tempfile
from pathlib import Path

from reduced_order.physics.design import Design
from reduced_order.physics.presets import PRESETS

__all__ = ["EXIT_STATUS", "CRITERION_FAILED", "USAGE_ERROR", "INTERNAL_ERROR", "INTERRUPTED",
           "BROKEN_PIPE", "UserError", "number", "integer", "number_type", "integer_type",
           "DESIGN", "JSON", "OUT", "add_plot_out_argument", "design_from_args", "out_dir",
           "check_out_dir"]

#: the exit statuses besides 0: a criterion failed (demo), a bad argument, an internal error
#: (a bug), Ctrl-C and a closed stdout
CRITERION_FAILED, USAGE_ERROR, INTERNAL_ERROR, INTERRUPTED, BROKEN_PIPE = 1, 2, 3, 130, 141
#: the exit statuses of every command {status: meaning}
EXIT_STATUS = {0: "success", CRITERION_FAILED: "a criterion failed",
               USAGE_ERROR: "a bad argument (usage)", INTERNAL_ERROR: "an internal error",
               INTERRUPTED: "interrupted (Ctrl-C)", BROKEN_PIPE: "stdout closed early"}

_FLOAT = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_INT = re.compile(r"[+-]?[0-9]+")


class UserError(ValueError):
    """A bad command-line value (printed as one line, exit status 2)."""


def number(text: str, what: str, low: float | None = None, high: float | None = None,
           low_open: bool = False) -> float:
    """``text`` as a finite float (decimal literal only) in ``[low, high]``.

    ``low_open`` excludes ``low`` itself (e.g. a gap must be > 0).
    """
    s = str(text).strip()
    if not _FLOAT.fullmatch(s):
        raise UserError(f"{what}: {text!r} is not a decimal number (e.g. 2.1e-6)")
    value = float(s)
    if not math.isfinite(value):
        raise UserError(f"{what}: {text!r} is out of the floating-point range")
    if low is not None and (value < low or (low_open and value == low)):
        raise UserError(f"{what} must be {'>' if low_open else '>='} {low:g}, got {text}")
    if high is not None and value > high:
        raise UserError(f"{what} must be <= {high:g}, got {text}")
    return value


def integer(text: str, what: str, low: int | None = None, high: int | None = None) -> int:
    """``text`` as an int (decimal digits only) in ``[low, high]``."""
    s = str(text).strip()
    if not _INT.fullmatch(s):
        raise UserError(f"{what}: {text!r} is not a whole number")
    value = int(s)
    if low is not None and value < low:
        raise UserError(f"{what} must be at least {low}, got {value}")
    if high is not None and value > high:
        raise UserError(f"{what} must be at most {high:g}, got {value}")
    return value


def _argparse_type(parse, *bounds, **kw):
    def convert(text: str):
        try:
            return parse(text, "value", *bounds, **kw)
        except UserError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    convert.__name__ = parse.__name__  # argparse names the type in its messages
    return convert


def number_type(low: float | None = None, high: float | None = None, low_open: bool = False):
    """An argparse ``type=`` for :func:`number`."""
    return _argparse_type(number, low, high, low_open=low_open)


def integer_type(low: int | None = None, high: int | None = None):
    """An argparse ``type=`` for :func:`integer`."""
    return _argparse_type(integer, low, high)


_FIELDS = {p.name: p for p in Design.parameters()}
#: named values of numeric fields (``--set rotor_model=elastic``)
_KEYWORDS = {"rotor_model": {"rigid": 0.0, "elastic": 1.0}}


def _override(text: str) -> tuple[str, float]:
    """``FIELD=VALUE`` of ``--set`` as ``(field, float)``."""
    key, sep, value = str(text).partition("=")
    key = key.strip()
    if not sep or key not in _FIELDS:
        raise argparse.ArgumentTypeError(
            f"expected FIELD=VALUE with FIELD one of {', '.join(_FIELDS)}; got {text!r}")
    keyword = _KEYWORDS.get(key, {}).get(value.strip().lower())
    if keyword is not None:
        return key, keyword
    try:
        return key, number(value, key)
    except UserError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


_override.__name__ = "FIELD=VALUE"


def _set_help() -> str:
    return ("override a design field in SI units (repeatable), e.g. --set tether_width=2.0e-6; "
            "'gyro-fmu fields' lists the fields with their units, ranges and defaults")


def _parent() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(add_help=False)


#: ``--preset`` and ``--set`` (every command that takes a design)
DESIGN = _parent()
DESIGN.add_argument("--preset", default="paper", choices=PRESETS,
                    help="named design (default: paper)")
DESIGN.add_argument("--set", dest="overrides", action="append", default=[], type=_override,
                    metavar="FIELD=VALUE", help=_set_help())

#: ``--json``
JSON = _parent()
JSON.add_argument("--json", action="store_true",
                  help="print one strict JSON object (non-finite numbers as null, with a note)")

#: ``--out DIR`` (default None: the command's own default, see :func:`out_dir`)
OUT = _parent()
OUT.add_argument("--out", default=None, metavar="DIR",
                 help="output folder (created; must not be a file or lie under one)")


def add_plot_out_argument(p: argparse.ArgumentParser, what: str) -> None:
    """``--out DIR`` (alias ``--plot DIR``) of a command that writes files only when asked.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    what : str
        What is written, for the help text (e.g. ``"backbone.png"``).
    """
    p.add_argument("--out", "--plot", dest="out", default=None, metavar="DIR",
                   help=f"write {what} into DIR (created; --plot is the same option)")


def design_from_args(preset_name: str, overrides: list[tuple[str, float]]) -> Design:
    """The preset with the ``--set`` overrides applied (validated by :class:`Design`).

    Raises
    ------
    ValueError
        A value outside its range (the message names the field) or a field given twice.
    """
    from reduced_order.physics.presets import preset

    changes: dict[str, float] = {}
    for key, value in overrides:
        if key in changes:
            raise UserError(f"--set {key} is given twice")
        changes[key] = value
    design = preset(preset_name)
    return design.replace(**changes) if changes else design


def check_out_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """``path`` if it can be an output folder: not empty, not an existing non-directory
    (``/dev/null``, a file), not under a file, no name longer than its file system allows, and a
    folder can be made in its nearest existing parent (tried: a temporary folder is made there
    and removed at once, which finds file systems that refuse, e.g. ``/proc``, even to root).

    Parameters
    ----------
    path : str or PathLike
        The folder (need not exist).
    option : str
        The option that gave it, for the message.

    Returns
    -------
    Path

    Raises
    ------
    UserError
        Before any work is done.
    """
    text = os.fspath(path)
    if not str(text).strip():
        raise UserError(f"{option} must name a folder, got {text!r}")
    p = Path(text).expanduser()
    try:
        if p.exists() and not p.is_dir():
            raise UserError(f"{option} {text!r} exists and is not a folder")
        parent = p.absolute()
        while not parent.exists():
            parent = parent.parent
    except OSError as exc:  # a name too long to look up
        raise UserError(f"{option} {text!r}: {exc.strerror or exc}") from None
    if not parent.is_dir():
        raise UserError(f"{option} {text!r} lies under {str(parent)!r}, which is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{option} {text!r}: {str(parent)!r} is not writable")
    try:
        longest = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):  # no such limit here
        longest = None
    new = p.absolute().relative_to(parent).parts
    if longest is not None and any(len(os.fsencode(name)) > longest for name in new):
        raise UserError(f"{option} {text!r}: a name is longer than {longest} bytes")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".gyro-fmu-", dir=parent))
    except OSError as exc:
        raise UserError(f"{option} {text!r}: no folder can be made in {str(parent)!r} "
                        f"({exc.strerror or exc})") from None
    return p


def out_dir(args: argparse.Namespace, default: str) -> Path:
    """The checked ``--out`` folder of a command, or its ``default``."""
    return check_out_dir(default if args.out is None else args.out)
