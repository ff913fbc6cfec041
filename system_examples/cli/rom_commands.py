"""``gyro-fmu rom`` and ``gyro-fmu bode`` (SPEC 5): the reduced-order model and its Bode plots.

The functions take an :class:`argparse.Namespace` and return an exit code; the ``gyro-fmu``
argparse front end wires them in. Expected fields: ``preset`` (str, default ``paper``),
``rate`` (str ``"W1,W2,W3"`` in rad/s, or None), ``json`` (bool), ``out`` (str directory, bode),
and optionally ``overrides`` (the front end's ``--set FIELD=VALUE`` list).
Bad values raise :class:`ValueError` with a one-line message for the front end to print.
"""

from __future__ import annotations

import argparse
import json
import math

__all__ = ["parse_rates", "cmd_rom", "cmd_bode", "format_rom_table"]


def parse_rates(text: str | None) -> tuple[float, float, float]:
    """Parse ``--rate W1,W2,W3`` [rad/s]; ``None`` or empty means zero rate.

    Raises
    ------
    ValueError
        Unless the text is three comma-separated finite numbers.
    """
    if text is None or not str(text).strip():
        return (0.0, 0.0, 0.0)
    parts = [p.strip() for p in str(text).split(",")]
    msg = f"--rate must be three comma-separated finite numbers W1,W2,W3 in rad/s, got {text!r}"
    if len(parts) != 3:
        raise ValueError(msg)
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(msg) from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(msg)
    return values  # type: ignore[return-value]


def _design(args: argparse.Namespace):
    """The preset (and the front end's ``--set`` overrides, field ``overrides``, if present)."""
    from reduced_order.physics.presets import PRESETS, preset

    name = getattr(args, "preset", None) or "paper"
    if name not in PRESETS:
        raise ValueError(f"--preset must be one of {', '.join(PRESETS)}, got {name!r}")
    if getattr(args, "overrides", None):
        from system_examples.cli import design_from_args

        return name, design_from_args(args)
    return name, preset(name)


def _q(re: float, im: float) -> float:
    return math.hypot(re, im) / (-2.0 * re) if re < 0.0 else math.inf


def format_rom_table(summary: dict) -> str:
    """Readable text of a :func:`~reduced_order.analysis.rom_summary` dictionary."""
    f = summary["natural_frequencies_hz"]
    W = summary["rates_rad_s"]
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
        f"  open-loop bandwidth    {summary['bandwidth_hz']:.2f} Hz (-3 dB), "
        f"flat to +3 dB up to {summary['flat_band_hz']:.2f} Hz",
    ]
    return "\n".join(lines)


def cmd_rom(args: argparse.Namespace) -> int:
    """``gyro-fmu rom [--preset P] [--rate W1,W2,W3] [--json]``: print the model summary.

    Returns
    -------
    int
        0 on success (bad arguments raise ValueError).
    """
    rates = parse_rates(getattr(args, "rate", None))
    name, design = _design(args)
    from reduced_order.analysis.responses import rom_summary

    summary = {"preset": name, **rom_summary(design, rates)}
    if getattr(args, "overrides", None):
        summary["overrides"] = list(args.overrides)
    if getattr(args, "json", False):
        print(json.dumps(summary, indent=2))
    else:
        print(format_rom_table(summary))
    return 0


def cmd_bode(args: argparse.Namespace) -> int:
    """``gyro-fmu bode --out DIR [--preset P] [--rate W1,W2,W3]``: write the Bode plots (PNG).

    Returns
    -------
    int
        0 on success (bad arguments raise ValueError).
    """
    rates = parse_rates(getattr(args, "rate", None))
    out = getattr(args, "out", None)
    if not out:
        raise ValueError("--out DIR is required for the Bode plots")
    name, design = _design(args)
    from reduced_order.analysis.responses import bode_plots

    for path in bode_plots(design, out, rates=rates):
        print(path)
    return 0
