"""``gyro-fmu rom`` and ``gyro-fmu bode``: the reduced-order model and its Bode plots.

Both take the shared design options (``--preset``, ``--set``) and ``--rate W1,W2,W3`` [rad/s];
``rom`` prints the model summary (:func:`reduced_order.analysis.summary.rom_summary`) as a
table or strict JSON, ``bode`` writes the PNGs (:func:`reduced_order.analysis.plots.bode_plots`)
into ``--out``.
"""

from __future__ import annotations

import argparse
import math

from .options import UserError, design_from_args, number, out_dir
from .output import print_json

__all__ = ["parse_rates", "add_rate_argument", "cmd_rom", "cmd_bode", "format_rom_table"]

#: largest ``|rate|`` accepted by --rate [rad/s] (1e6 rad/s is far beyond any die's motion)
MAX_RATE = 1e6


def parse_rates(text: str | None) -> tuple[float, float, float]:
    """Parse ``--rate W1,W2,W3`` [rad/s]; ``None`` or empty means zero rate.

    Raises
    ------
    ValueError
        Unless the text is three comma-separated finite decimal numbers, each within
        ``+-MAX_RATE``.
    """
    if text is None or not str(text).strip():
        return (0.0, 0.0, 0.0)
    parts = str(text).split(",")
    msg = (f"--rate must be three comma-separated finite numbers W1,W2,W3 in rad/s "
           f"(|W| <= {MAX_RATE:g}), got {text!r}")
    if len(parts) != 3:
        raise UserError(msg)
    try:
        values = tuple(number(p, "--rate", -MAX_RATE, MAX_RATE) for p in parts)
    except UserError:
        raise UserError(msg) from None
    return values  # type: ignore[return-value]


def add_rate_argument(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``--rate W1,W2,W3`` (rom, bode)."""
    parser.add_argument("--rate", default="0,0,0", metavar="W1,W2,W3",
                        help=f"die rate about E1,E2,E3 [rad/s], each |W| <= {MAX_RATE:g} "
                             "(default 0,0,0)")
    return parser


def _q(re: float, im: float) -> float:
    return math.hypot(re, im) / (-2.0 * re) if re < 0.0 else math.inf


def format_rom_table(summary: dict) -> str:
    """Readable text of a :func:`~reduced_order.analysis.summary.rom_summary` dictionary."""
    f = summary["natural_frequencies_hz"]
    W = summary["rates_rad_s"]
    bw, m3 = summary["bandwidth_hz"], summary["minus_3db_hz"]
    if math.isclose(bw, m3, rel_tol=1e-9):
        beyond = ""
    elif math.isfinite(m3):
        beyond = f"; -3 dB below DC at {m3:.2f} Hz, beyond the split peak"
    else:
        beyond = "; never 3 dB below DC"
    lines = [
        f"Reduced-order model (preset {summary.get('preset', '?')}), "
        f"rate ({W[0]:g}, {W[1]:g}, {W[2]:g}) rad/s",
        f"  states   {', '.join(summary['states'])}",
        f"  inputs   {', '.join(summary['inputs'])}",
        f"  outputs  {', '.join(summary['outputs'])}",
        "",
        f"  natural frequencies  drive {f[0]:.3f} Hz, tilt {f[1]:.3f} Hz, bounce {f[3]:.3f} Hz",
        "  poles [Hz] (upper half-plane)        Q = |p| / (-2 Re p)",
        *(f"    {re:10.5f} + {im:12.5f}j   {_q(re, im):10.2f}"
          for re, im in summary["poles_hz"] if im >= 0),
        "",
        f"  coupling g             {summary['coupling']:.6e} kg m^2",
        f"  rigid J1 + J2 - J3     {summary['coupling_rigid']:.6e} kg m^2 "
        f"(g / rigid = {summary['coupling'] / summary['coupling_rigid']:.5f})",
        f"  angular gain g / M_T   {summary['angular_gain']:.6f}",
        f"  mode split f_T - f_D   {summary['mode_split_hz']:.3f} Hz",
        f"  scale factor |S|       {summary['scale_factor_rad_per_rad_s']:.6e} rad per rad/s "
        f"(in phase {summary['scale_factor_in_phase_rad_per_rad_s']:.6e}) "
        f"at drive amplitude {summary['drive_amplitude_rad']:g} rad",
        f"  open-loop bandwidth    {bw:.2f} Hz (gain within +-3 dB of DC){beyond}",
    ]
    return "\n".join(lines)


def cmd_rom(args: argparse.Namespace) -> int:
    """``gyro-fmu rom [--preset P] [--set FIELD=VALUE] [--rate W1,W2,W3] [--json]``."""
    from reduced_order.analysis.summary import rom_summary

    rates = parse_rates(args.rate)
    design = design_from_args(args.preset, args.overrides)
    summary = {"preset": args.preset, **rom_summary(design, rates).to_dict()}
    if args.overrides:
        summary["overrides"] = dict(args.overrides)
    if args.json:
        print_json(summary)
    else:
        print(format_rom_table(summary))
    return 0


def cmd_bode(args: argparse.Namespace) -> int:
    """``gyro-fmu bode [--out DIR] [--json] [--preset P] [--set FIELD=VALUE] [--rate W1,W2,W3]``.
    """
    from reduced_order.analysis.plots import bode_plots

    out = out_dir(args, "out/bode")
    rates = parse_rates(args.rate)
    design = design_from_args(args.preset, args.overrides)
    paths = bode_plots(design, out, rates=rates)
    if args.json:
        print_json({"preset": args.preset, "overrides": dict(args.overrides),
                    "written": [str(p) for p in paths]})
    else:
        for path in paths:
            print(path)
    return 0
