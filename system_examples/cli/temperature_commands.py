"""``gyro-fmu temperature``: the sensor's figures over temperature.

One library call, :func:`reduced_order.studies.temperature.temperature_study` (the electronics
calibrated at the design's ``reference_temperature``), printed as a table or strict JSON;
``--out DIR`` (alias ``--plot``) writes ``temperature.png``
(:func:`~reduced_order.studies.temperature.plot_temperature_study`).
"""

from __future__ import annotations

import argparse
import math

from reduced_order.constants import CELSIUS_ZERO, TEMPERATURE_RANGE_C, TEMPERATURE_STEP_C
from reduced_order.signals import DIE_TEMPERATURE

from .options import add_plot_out_argument, check_out_dir, design_from_args, number_type
from .output import name_written, print_design_result

__all__ = ["add_temperature_arguments", "cmd_temperature", "format_temperature_table"]

#: the temperatures the options take [degC]: the whole degrees within the die temperature's
#: range above 0 K (0 K is the switch "no Brownian forces", not a material temperature)
_LIMITS_C = (float(math.floor(DIE_TEMPERATURE.minimum - CELSIUS_ZERO) + 1),
             float(math.floor(DIE_TEMPERATURE.maximum - CELSIUS_ZERO)))


def add_temperature_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``temperature``-only options (``--from``, ``--to``, ``--step``, ``--out``)."""
    low, high = _LIMITS_C
    p.add_argument("--from", dest="start_c", type=number_type(low, high),
                   default=TEMPERATURE_RANGE_C[0], metavar="C",
                   help=f"first temperature [degC], {low:g} to {high:g} "
                   f"(default {TEMPERATURE_RANGE_C[0]:g})")
    p.add_argument("--to", dest="stop_c", type=number_type(low, high),
                   default=TEMPERATURE_RANGE_C[1], metavar="C",
                   help=f"last temperature [degC], {low:g} to {high:g} "
                   f"(default {TEMPERATURE_RANGE_C[1]:g})")
    p.add_argument("--step", dest="step_c", type=number_type(0.0, 1000.0, low_open=True),
                   default=TEMPERATURE_STEP_C, metavar="C",
                   help=f"temperature step [degC], > 0 (default {TEMPERATURE_STEP_C:g})")
    add_plot_out_argument(p, "temperature.png")
    return p


def format_temperature_table(result: dict) -> str:
    """Readable text of a :class:`~reduced_order.studies.temperature.TemperatureStudy`
    dictionary."""
    c, k = result["coefficients"], result["closed_form"]
    lines = [
        f"Sensor over temperature (preset {result.get('preset', '?')}), electronics calibrated "
        f"at {result['reference_temperature_k']:g} K",
        f"  frequency TCF {c['frequency_tcf_ppm_k']:+.2f} ppm/K (closed form "
        f"{k['frequency_tcf_ppm_k']:+.2f}); scale factor open loop "
        f"{c['scale_factor_open_loop_ppm_k']:+.2f} ppm/K ({k['scale_factor_open_loop_ppm_k']:+.2f}"
        f"), force rebalance {c['scale_factor_force_rebalance_ppm_k']:+.2f} ppm/K "
        f"({k['scale_factor_force_rebalance_ppm_k']:+.2f})",
        f"  bias drift {c['bias_2_deg_h_k']:+.3g} / {c['bias_3_deg_h_k']:+.3g} deg/h/K, "
        f"quadrature drift {c['quadrature_2_deg_h_k']:+.3g} / {c['quadrature_3_deg_h_k']:+.3g} "
        "deg/h/K (axes 2 / 3)",
        "",
        f"  {'T [C]':>7}{'f_D [Hz]':>12}{'f_T [Hz]':>12}{'f_B [Hz]':>12}{'split [Hz]':>11}"
        f"{'SF OL':>12}{'SF FR':>12}{'bias2 [d/h]':>13}{'quad2 [d/h]':>13}",
    ]
    for i, t in enumerate(result["temperature_c"]):
        lines.append(
            f"  {t:>7.2f}{result['f_drive_hz'][i]:>12.3f}{result['f_tilt_hz'][i]:>12.3f}"
            f"{result['f_bounce_hz'][i]:>12.3f}{result['tilt_split_hz'][i]:>11.4f}"
            f"{result['scale_factor_open_loop'][i]:>12.7f}"
            f"{result['scale_factor_force_rebalance'][i]:>12.7f}"
            f"{result['bias_2_deg_h'][i]:>13.4g}{result['quadrature_2_deg_h'][i]:>13.4g}")
    return "\n".join(lines)


def cmd_temperature(args: argparse.Namespace) -> int:
    """``gyro-fmu temperature [--preset P] [--set FIELD=VALUE] [--json] [--out DIR]
    [--from C --to C --step C]``."""
    from reduced_order.studies.temperature import plot_temperature_study, temperature_study

    plot_dir = check_out_dir(args.out, "--out") if args.out is not None else None
    design = design_from_args(args.preset, args.overrides)
    result = temperature_study(design, start_c=args.start_c, stop_c=args.stop_c,
                               step_c=args.step_c)
    print_design_result(args, result, format_temperature_table)
    if plot_dir is not None:
        name_written([plot_temperature_study(result, plot_dir)])
    return 0
