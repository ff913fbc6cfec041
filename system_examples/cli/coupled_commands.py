"""``gyro-fmu coupled``: coupled modes of an imperfect device (issue #6).

``gyro-fmu coupled [--preset P] [--perturb SPEC ...] [--json]`` prints the first six coupled
modes (frequency and dominant motion), the tilt split, the principal-axis angle of the tilt pair,
the drive-tilt coupling, quadrature and cross-axis figures (:func:`reduced_order.imperfect.analyse`)
as a table, or as JSON with the reduced-order matrices.

SPEC grammar: ``tether<1-4>.<length|width|thickness|angle|skew>=<value><unit>``, e.g.
``tether1.width=-1%``, ``tether2.angle=0.5deg``, ``tether3.skew=0.2deg``,
``tether4.length=+0.3um``. Units: ``%`` (of the nominal length, width or thickness), ``um``,
``nm`` for length, width and thickness; ``deg``, ``rad`` for angle and skew.

:func:`cmd_coupled` takes an :class:`argparse.Namespace` (fields ``preset``, ``perturb``, ``json``;
optional ``modes``, ``bias``, ``gap``) and returns an exit code; bad values raise
:class:`ValueError` with a one-line message for the front end to print.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from typing import Sequence

from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import DEVIATION_FIELDS, TetherDeviation

__all__ = ["parse_perturbation", "parse_perturbations", "add_coupled_arguments", "cmd_coupled",
           "format_coupled_table"]

_SPEC = re.compile(
    r"^\s*tether(?P<j>\d+)\.(?P<field>[a-z]+)\s*=\s*"
    r"(?P<value>[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*"
    r"(?P<unit>%|um|µm|nm|deg|rad)?\s*$")
_LENGTH_UNITS = {"um": 1e-6, "µm": 1e-6, "nm": 1e-9}
_ANGLE_UNITS = {"deg": math.pi / 180.0, "rad": 1.0}
_GRAMMAR = ("tether<1-4>.<length|width|thickness|angle|skew>=<value><unit> with unit %, um or nm "
            "(length, width, thickness) or deg, rad (angle, skew)")


def parse_perturbation(spec: str, design: Design) -> tuple[int, str, float]:
    """Parse one SPEC into ``(tether index 1..4, field, SI value)``.

    Parameters
    ----------
    spec : str
        E.g. ``"tether1.width=-1%"``.
    design : Design
        Nominal design (for ``%`` of the nominal dimension).

    Raises
    ------
    ValueError
        One-line message naming the bad part.
    """
    m = _SPEC.match(str(spec))
    if m is None:
        raise ValueError(f"bad --perturb {spec!r}: expected {_GRAMMAR}")
    j, name, unit = int(m["j"]), m["field"], m["unit"]
    if not 1 <= j <= 4:
        raise ValueError(f"bad --perturb {spec!r}: the tether index must be 1 to 4")
    if name not in DEVIATION_FIELDS:
        raise ValueError(f"bad --perturb {spec!r}: the field must be one of "
                         f"{', '.join(DEVIATION_FIELDS)}")
    value = float(m["value"])
    if not math.isfinite(value):
        raise ValueError(f"bad --perturb {spec!r}: the value must be finite")
    if unit is None:
        raise ValueError(f"bad --perturb {spec!r}: a unit is required ({_GRAMMAR})")
    if name in ("angle", "skew"):
        if unit not in _ANGLE_UNITS:
            raise ValueError(f"bad --perturb {spec!r}: {name} takes deg or rad, not {unit}")
        return j, name, value * _ANGLE_UNITS[unit]
    if unit in _ANGLE_UNITS:
        raise ValueError(f"bad --perturb {spec!r}: {name} takes %, um or nm, not {unit}")
    if unit == "%":
        nominal = {"length": design.tether_length, "width": design.tether_width,
                   "thickness": design.thickness}[name]
        return j, name, 0.01 * value * nominal
    return j, name, value * _LENGTH_UNITS[unit]


def parse_perturbations(specs: Sequence[str] | None, design: Design
                        ) -> tuple[TetherDeviation, ...]:
    """The four tethers' deviations from a list of SPEC strings (each field at most once).

    Raises
    ------
    ValueError
        For a bad SPEC, a field given twice, or a deviation that makes a tether invalid.
    """
    values: list[dict[str, float]] = [{} for _ in range(4)]
    for spec in specs or ():
        j, name, v = parse_perturbation(spec, design)
        if name in values[j - 1]:
            raise ValueError(f"bad --perturb {spec!r}: tether{j}.{name} is given twice")
        values[j - 1][name] = v
    devs = tuple(TetherDeviation(**v) for v in values)
    for j, d in enumerate(devs, start=1):
        for name, nominal in (("length", design.tether_length), ("width", design.tether_width),
                              ("thickness", design.thickness)):
            if nominal + getattr(d, name) <= 0.0:
                raise ValueError(f"--perturb: tether{j}.{name} would not be positive")
        if design.tether_length + d.length >= design.attach_radius:
            raise ValueError(f"--perturb: tether{j}.length would reach the rotor centre")
    return devs


def add_coupled_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``coupled`` options to ``parser`` (its ``--preset`` choices are the presets)."""
    from reduced_order.physics.presets import PRESETS

    parser.add_argument("--preset", default="paper", choices=PRESETS,
                        help="named design (default: paper)")
    parser.add_argument("--perturb", nargs="+", action="extend", default=[], metavar="SPEC",
                        help="tether deviation, e.g. tether1.width=-1%% tether2.angle=0.5deg "
                             "tether3.skew=0.2deg (units %%, um, nm, deg, rad; repeatable)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--modes", type=int, default=6, metavar="N",
                        help="number of coupled modes (default 6, at least 4)")
    parser.add_argument("--bias", type=float, default=0.0, metavar="V",
                        help="DC bias of the four quadrant sense electrodes [V] (default 0)")
    parser.add_argument("--gap", type=float, default=2.0e-6, metavar="M",
                        help="electrode gap [m] (default 2e-6)")
    return parser


def format_coupled_table(result, specs: Sequence[str], preset_name: str) -> str:
    """Text table of a :class:`reduced_order.imperfect.CoupledAnalysis`."""
    lines = [f"preset {preset_name}; perturbations: {', '.join(specs) if specs else 'none'}",
             f"{'mode':>4}  {'frequency [Hz]':>16}  dominant motion"]
    for m in result.modes:
        lines.append(f"{m.index:>4}  {m.frequency_hz:>16.6f}  {m.label}")
    axis = ("undefined (degenerate pair)" if math.isnan(result.tilt_axis_deg)
            else f"{result.tilt_axis_deg:+.4f} deg from E2 towards E3 (lower tilt mode)")
    q2, q3 = (math.degrees(v) for v in result.quadrature_rate)
    c2, c3 = result.cross_axis
    k12, k13 = result.drive_tilt_coupling
    lines += [
        f"tilt split            {result.tilt_split_hz:.6g} Hz "
        f"({result.tilt_low_hz:.3f} / {result.tilt_high_hz:.3f} Hz)",
        f"tilt principal axis   {axis}",
        f"drive-tilt coupling   K12 = {k12:.5g} N m/rad, K13 = {k13:.5g} N m/rad "
        "(at the drive frequency)",
        f"quadrature            theta_2 channel {q2:+.5g} deg/s, theta_3 channel {q3:+.5g} deg/s "
        f"(g = {result.g:.5g} kg m^2)",
        f"cross-axis            theta_2 channel {100 * c2:+.4g} %, theta_3 channel "
        f"{100 * c3:+.4g} %",
    ]
    return "\n".join(lines)


def _json_safe(obj):
    """NaN and infinities become null (strict JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def cmd_coupled(args: argparse.Namespace) -> int:
    """Run ``gyro-fmu coupled``; returns the exit code (0).

    Raises
    ------
    ValueError
        Bad preset, SPEC or electrode values (one-line message).
    """
    from reduced_order.physics.electrostatics import Electrodes, electrostatic_stiffness
    from reduced_order.physics.imperfect_device import ImperfectDevice
    from reduced_order.analysis.coupled import analyse
    from reduced_order.models.reductors import reduced_matrices
    from reduced_order.physics.presets import PRESETS, preset

    name = getattr(args, "preset", None) or "paper"
    if name not in PRESETS:
        raise ValueError(f"--preset must be one of {', '.join(PRESETS)}, got {name!r}")
    design = preset(name)
    specs = list(getattr(args, "perturb", None) or [])
    devs = parse_perturbations(specs, design)
    n_modes = int(getattr(args, "modes", 6) or 6)
    if n_modes < 4:
        raise ValueError(f"--modes must be at least 4, got {n_modes}")
    bias = float(getattr(args, "bias", 0.0) or 0.0)
    extra = None
    if bias:
        el = Electrodes(bias=bias, gap=float(getattr(args, "gap", 2.0e-6) or 2.0e-6))
        extra = electrostatic_stiffness(el, design)["K6"]
    device = ImperfectDevice(design, devs, extra_stiffness=extra)
    result = analyse(device, n_modes)
    if getattr(args, "json", False):
        red = reduced_matrices(device, omega_ref=2 * math.pi * result.drive_hz)
        out = {"preset": name, "perturbations": specs,
               "deviations": [{"tether": j + 1, **d.to_dict()} for j, d in enumerate(devs)],
               "electrode_bias": bias, **result.to_dict(),
               "reduced_matrices": {"coordinates": list(red["coordinates"]),
                                    "omega_ref": red["omega_ref"], "M": red["M"].tolist(),
                                    "K": red["K"].tolist(), "C": red["C"].tolist()}}
        print(json.dumps(_json_safe(out), indent=2))
    else:
        print(format_coupled_table(result, specs, name))
    return 0
