"""``gyro-fmu backbone``: the drive backbone, tilt and bounce stiffening, the scale factor with
the stretching, a_1% and a_SF1%.

One library call, :func:`reduced_order.analysis.backbone.backbone`, printed as a table or strict
JSON; ``--out DIR`` writes ``backbone.png``
(:func:`reduced_order.analysis.backbone_plot.plot_backbone`).
"""

from __future__ import annotations

import argparse

from .options import add_plot_out_argument, check_out_dir, design_from_args, integer_type
from .output import name_written, print_design_result

__all__ = ["add_backbone_arguments", "cmd_backbone", "format_backbone_table", "MAX_FE_ELEMENTS"]

#: largest ``--fe-elements`` (the dense Hessian of 3 (n + 1) dofs: 1000 elements ~ 70 MB)
MAX_FE_ELEMENTS = 1000


def add_backbone_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``backbone``-only options (``--out``, ``--fe-elements``)."""
    add_plot_out_argument(p, "backbone.png")
    p.add_argument("--fe-elements", type=integer_type(0, MAX_FE_ELEMENTS), default=32,
                   metavar="N", help="elements per tether of the corotational FE check, "
                   f"0 (no check) to {MAX_FE_ELEMENTS} (default 32)")
    return p


def format_backbone_table(result: dict) -> str:
    """Readable text of a :class:`~reduced_order.analysis.backbone.Backbone` dictionary."""
    f0 = result["linear_hz"]
    lines = [
        f"Geometric nonlinearity (preset {result.get('preset', '?')})",
        f"  linear   drive {f0['drive']:.2f} Hz, tilt {f0['tilt']:.2f} Hz, "
        f"bounce {f0['bounce']:.2f} Hz",
        f"  K1 = {result['drive_linear_stiffness']:.6e} N m/rad, "
        f"K3 = {result['drive_cubic_stiffness']:.6e} N m/rad^3 "
        f"(3 K3 / (8 K1) = {result['duffing_shift_coefficient']:.1f} /rad^2); "
        f"tension N = E A c theta^2, c = {result['stretch_coefficient']:.4f}",
        f"  a_1% = {result['a_1pct_rad']:.6g} rad (drive +1 %); "
        f"default drive amplitude {result['default_drive_amplitude_rad']:g} rad",
        f"  a_SF1% = {result['a_sf_1pct_rad']:.6g} rad (open-loop scale factor +1 %); "
        f"d ln SF / d ln a = {result['scale_factor_sensitivity']:.4f} at the default amplitude",
        "",
        f"  {'a [rad]':>10}{'f_D [Hz]':>12}{'shift':>9}{'f_T [Hz]':>12}{'T 2f mod':>10}"
        f"{'f_B [Hz]':>12}{'B 2f mod':>10}{'N mean [N]':>12}{'SF ratio':>10}{'FR ratio':>10}",
    ]
    for p in result["backbone"]:
        sf = p["scale_factor_ratio"]
        sf_text = f"{sf:>10.5f}" if p["tilt_stable"] else f"{'(tilt)':>10}"
        lines.append(f"  {p['amplitude_rad']:>10.5g}{p['drive_hz']:>12.2f}"
                     f"{100 * p['drive_shift']:>8.3f}%{p['tilt_hz']:>12.2f}"
                     f"{100 * p['tilt_modulation']:>9.3f}%{p['bounce_hz']:>12.2f}"
                     f"{100 * p['bounce_modulation']:>9.3f}%{p['tension_mean_n']:>12.4g}"
                     f"{sf_text}{p['rebalance_scale_factor_ratio']:>10.5f}")
    lines.append("  SF ratio: open-loop scale factor over the linear model's; FR ratio: "
                 "force rebalance (f_D(a) / f_D(0)); (tilt): parametric resonance of the tilt")
    check = result.get("fe_check")
    if check:
        lines.append("")
        lines.append(f"  corotational FE check ({check['n_elements']} elements per tether), "
                     "drive frequency shift:")
        for a, r, f, d in zip(check["amplitudes_rad"], check["shift_rod"], check["shift_fe"],
                              check["relative_difference"]):
            lines.append(f"    a = {a:.5g} rad: rod {100 * r:.4f} %, FE {100 * f:.4f} % "
                         f"(FE / rod - 1 = {100 * d:+.3f} %)")
    return "\n".join(lines)


def cmd_backbone(args: argparse.Namespace) -> int:
    """``gyro-fmu backbone [--preset P] [--set FIELD=VALUE] [--json] [--out DIR]``."""
    from reduced_order.analysis.backbone import backbone

    plot_dir = check_out_dir(args.out, "--out") if args.out is not None else None
    design = design_from_args(args.preset, args.overrides)
    result = backbone(design, fe_elements=args.fe_elements or None)
    print_design_result(args, result, format_backbone_table)
    if plot_dir is not None:
        from reduced_order.analysis.backbone_plot import plot_backbone

        name_written(plot_backbone(design, result, plot_dir))
    return 0
