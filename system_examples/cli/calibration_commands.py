"""``gyro-fmu calibrate``: the model calibrated to the measured frequencies, rigid against
elastic rotor.

One library call, :func:`reduced_order.studies.calibration.calibration_choices` (the rows of
:data:`~reduced_order.studies.calibration.CHOICES`: which rotor model, which parameters fitted to
which measured families), printed as a table or strict JSON; progress on stderr.
"""

from __future__ import annotations

import argparse
import sys

from .options import design_from_args, integer_type
from .output import print_design_result

__all__ = ["add_calibration_arguments", "cmd_calibrate", "format_calibration_table"]

_FAMILIES = ("drive", "tilt", "bounce")


def _choice_keys(text: str) -> tuple[str, ...]:
    """argparse ``type=`` of ``--choices``: comma-separated keys of the table's rows."""
    from reduced_order.studies.calibration import CHOICES

    known = [c[0] for c in CHOICES]
    keys = tuple(k.strip() for k in str(text).split(","))
    if not keys or any(k not in known for k in keys) or len(set(keys)) != len(keys):
        raise argparse.ArgumentTypeError(f"expected distinct keys from {','.join(known)}, "
                                         f"got {text!r}")
    return keys


_choice_keys.__name__ = "choice list"


def add_calibration_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``calibrate``-only options (``--choices``, ``--harmonics``, ``--radial``)."""
    from reduced_order.studies.calibration import CHOICES, ELASTIC_RESOLUTION

    p.add_argument("--choices", type=_choice_keys, default=None, metavar="KEYS",
                   help="comma-separated rows to compute, from "
                   f"{','.join(c[0] for c in CHOICES)} (default all): "
                   + "; ".join(f"{c[0]} = {c[1]}" for c in CHOICES))
    p.add_argument("--harmonics", type=integer_type(1, 1024),
                   default=ELASTIC_RESOLUTION["n_harmonics"], metavar="N",
                   help="circumferential harmonics per family of the elastic rotor, 1 to 1024 "
                   f"(default {ELASTIC_RESOLUTION['n_harmonics']}; fewer run faster)")
    p.add_argument("--radial", type=integer_type(2, 64), default=ELASTIC_RESOLUTION["N"],
                   metavar="N", help="radial basis functions per harmonic of the elastic rotor, "
                   f"2 to 64 (default {ELASTIC_RESOLUTION['N']})")
    return p


def format_calibration_table(out: dict) -> str:
    """Readable text of a :class:`~reduced_order.studies.calibration.CalibrationChoices`
    dictionary."""
    m = out["measured_hz"]
    lo, hi = out["physical_ranges"]["over_etch_per_side"]
    b_lo, b_hi = out["physical_ranges"]["bias"]
    p_lo, p_hi = out["physical_ranges"]["bending_factor_phi_power"]
    phi = out["fill_factor"]
    lines = [
        f"Calibration to the measured drive {m['drive']:.0f} Hz, tilt {m['tilt']:.0f} Hz, bounce "
        f"{m['bounce']:.0f} Hz (preset {out.get('preset', '?')}; elastic rotor "
        f"{out['n_harmonics']} harmonics x {out['N']} radial functions, fill factor phi = "
        f"{phi:.4f})",
        f"  physical: over-etch {1e9 * lo:g} .. {1e9 * hi:g} nm per sidewall, bias {b_lo:g} .. "
        f"{b_hi:g} V, bending factor phi^{p_lo:g} .. phi^{p_hi:g} = {phi**p_lo:.3f} .. "
        f"{phi**p_hi:.3f}",
        "  model [Hz] (relative residual model/measured - 1); * not fitted (a prediction); "
        "beta in parentheses fixed",
        "",
        f"  {'':<3}{'over-etch':>10}{'bias':>8}{'beta':>10}{'drive':>19}{'tilt':>19}"
        f"{'bounce':>19}{'rms':>8}  physical",
        f"  {'':<3}{'[nm/side]':>10}{'[V]':>8}{'[1]':>10}",
    ]
    for c in out["choices"]:
        r = c["result"]
        etch = "-" if r["over_etch_per_side"] is None else f"{1e9 * r['over_etch_per_side']:.1f}"
        beta = "-"
        if r["rotor"]["model"] == "elastic":
            beta = (f"{r['rotor']['bending_factor']:.4g}" if "bending_factor" in r["values"]
                    else f"({r['rotor']['bending_factor']:.4g})")
        cells = []
        for k in _FAMILIES:
            mark = "*" if r["weights"][k] == 0.0 else " "
            cells.append(f"{r['model_hz'][k]:>9.1f} ({100 * r['residual_relative'][k]:+6.2f}%)"
                         f"{mark}")
        bias = f"{r['values']['bias']:.2f}" if "bias" in r["values"] else "-"
        lines.append(f"  {c['key']:<3}{etch:>10}{bias:>8}{beta:>10}"
                     f"{''.join(f'{x:>19}' for x in cells)}"
                     f"{100 * r['rms_relative']:>7.2f}%  {'yes' if c['physical'] else 'no'}")
    lines.append("")
    for c in out["choices"]:
        lines.append(f"  {c['key']}: {c['description']}: " + "; ".join(c["assessment"]))
    return "\n".join(lines)


def cmd_calibrate(args: argparse.Namespace) -> int:
    """``gyro-fmu calibrate [--preset P] [--set FIELD=VALUE] [--json] [--choices KEYS]
    [--harmonics N] [--radial N]``."""
    from reduced_order.studies.calibration import calibration_choices

    design = design_from_args(args.preset, args.overrides)
    result = calibration_choices(design, n_harmonics=args.harmonics, N=args.radial,
                                 progress=sys.stderr, keys=args.choices)
    print_design_result(args, result, format_calibration_table)
    return 0
