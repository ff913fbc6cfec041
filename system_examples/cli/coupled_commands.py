"""``gyro-fmu coupled``: coupled modes of an imperfect device.

``gyro-fmu coupled [--preset P] [--set FIELD=VALUE ...] [--perturb PERTURBATION ...] [--modes N]
[--bias V] [--gap M] [--json]`` prints the first coupled modes (frequency and dominant motion),
the tilt split, the principal-axis angle of the tilt pair, the drive-tilt coupling, quadrature and
cross-axis figures (:func:`reduced_order.analysis.coupled.analyse`) as a table, or as JSON with
the reduced-order matrices.

PERTURBATION grammar (:func:`reduced_order.physics.imperfect_tethers.parse_perturbation`):
``tether<1-4>.<length|width|thickness|angle|skew>=<value><unit>``, e.g. ``tether1.width=-1%``,
``tether2.angle=0.5deg``, ``tether3.skew=0.2deg``, ``tether4.length=+0.3um``. Units: ``%`` (of
the nominal length, width or thickness), ``um``, ``nm`` for length, width and thickness;
``deg``, ``rad`` for angle and skew.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from reduced_order.constants import ELECTRODE_GAP
from reduced_order.physics.imperfect_tethers import SPEC_GRAMMAR, parse_perturbations

from .options import DESIGN, JSON, design_from_args, integer_type, number_type
from .output import print_json

__all__ = ["add_coupled_arguments", "cmd_coupled", "coupled_analysis", "format_coupled_table",
           "MAX_MODES"]

#: largest --modes (the coupled solver's cost grows with it; 4 are needed for the tilt pair)
MAX_MODES = 60
#: largest --gap [m] (a sense gap of a millimetre is far outside MEMS practice)
MAX_GAP = 1e-3
#: largest ``|--bias|`` [V]
MAX_BIAS = 1e3


def add_coupled_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``coupled``-only options to ``parser`` (the shared ones come from the parents
    :data:`~system_examples.cli.options.DESIGN` and :data:`~system_examples.cli.options.JSON`)."""
    parser.add_argument("--perturb", nargs="+", action="extend", default=[], metavar="PERTURBATION",
                        help="tether deviation (repeatable), "
                             + SPEC_GRAMMAR.replace("%", "%%")
                             + ", e.g. tether1.width=-1%% tether2.angle=0.5deg")
    parser.add_argument("--modes", type=integer_type(4, MAX_MODES), default=6, metavar="N",
                        help=f"number of coupled modes, 4 to {MAX_MODES} (default 6)")
    parser.add_argument("--bias", type=number_type(-MAX_BIAS, MAX_BIAS), default=0.0,
                        metavar="V", help="DC bias of the four quadrant sense electrodes [V] "
                                          f"(|V| <= {MAX_BIAS:g}; default 0)")
    parser.add_argument("--gap", type=number_type(0.0, MAX_GAP, low_open=True),
                        default=ELECTRODE_GAP, metavar="M",
                        help=f"electrode gap [m], > 0 and <= {MAX_GAP:g} "
                             f"(default {ELECTRODE_GAP:g})")
    return parser


def coupled_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """A stand-alone parser of the ``coupled`` options (shared parents included)."""
    p = parser or argparse.ArgumentParser(prog="gyro-fmu coupled", parents=[DESIGN, JSON])
    return add_coupled_arguments(p)


def format_coupled_table(result, specs: Sequence[str], preset_name: str) -> str:
    """Text table of a :class:`reduced_order.analysis.coupled.CoupledAnalysis`."""
    lines = [f"preset {preset_name}; perturbations: {', '.join(specs) if specs else 'none'}",
             f"{'mode':>4}  {'frequency [Hz]':>16}  dominant motion"]
    for m in result.modes:
        lines.append(f"{m.index:>4}  {m.frequency_hz:>16.6f}  {m.label}")
    axis = ("undefined (degenerate pair)" if math.isnan(result.tilt_axis_deg)
            else f"{result.tilt_axis_deg:+.4f} deg from E2 towards E3 (lower tilt mode)")
    q2, q3 = result.quadrature_rate
    c2, c3 = result.cross_axis
    k12, k13 = result.drive_tilt_coupling
    lines += [
        f"tilt split            {result.tilt_split_hz:.6g} Hz "
        f"({result.tilt_low_hz:.3f} / {result.tilt_high_hz:.3f} Hz)",
        f"tilt principal axis   {axis}",
        f"drive-tilt coupling   K12 = {k12:.5g} N m/rad, K13 = {k13:.5g} N m/rad "
        "(at the drive frequency)",
        f"quadrature            theta_2 channel {q2:+.5g} rad/s, theta_3 channel {q3:+.5g} rad/s "
        f"(g = {result.g:.5g} kg m^2)",
        f"cross-axis            theta_2 channel {100 * c2:+.4g} %, theta_3 channel "
        f"{100 * c3:+.4g} %",
        f"zero-rate output      theta_2 channel {result.zero_rate_output[0]:+.5g} rad/s, "
        f"theta_3 channel {result.zero_rate_output[1]:+.5g} rad/s (of it the damping coupling "
        f"C12/g = {result.damping_coupling_bias[0]:+.5g}, -C13/g = "
        f"{result.damping_coupling_bias[1]:+.5g} rad/s)",
    ]
    return "\n".join(lines)


def coupled_analysis(design, specs: Sequence[str], n_modes: int, bias: float, gap: float):
    """``(device, deviations, CoupledAnalysis)`` of ``design`` with the ``specs`` deviations,
    the electrodes' stiffness at ``bias`` [V] and ``gap`` [m] included when ``bias`` is not 0."""
    from reduced_order.analysis.coupled import analyse
    from reduced_order.physics.electrostatics import Electrodes, electrostatic_stiffness
    from reduced_order.physics.imperfect_device import ImperfectDevice

    devs = parse_perturbations(specs, design)
    extra = None
    if bias != 0.0:
        extra = electrostatic_stiffness(Electrodes(bias=bias, gap=gap), design)["K6"]
    device = ImperfectDevice(design, devs, extra_stiffness=extra)
    return device, devs, analyse(device, n_modes)


def cmd_coupled(args: argparse.Namespace) -> int:
    """Run ``gyro-fmu coupled``; returns the exit code (0).

    Raises
    ------
    ValueError
        Bad PERTURBATION or design values (one-line message).
    """
    from reduced_order.models.reductors import reduced_matrices

    design = design_from_args(args.preset, args.overrides)
    specs = list(args.perturb)
    device, devs, result = coupled_analysis(design, specs, n_modes=args.modes, bias=args.bias,
                                            gap=args.gap)
    if args.json:
        red = reduced_matrices(device, omega_ref=2 * math.pi * result.drive_hz)
        print_json({"preset": args.preset, "overrides": dict(args.overrides),
                    "perturbations": specs,
                    "deviations": [{"tether": j + 1, **d.to_dict()} for j, d in enumerate(devs)],
                    "electrode_bias": args.bias, "electrode_gap": args.gap, **result.to_dict(),
                    "reduced_matrices": red.to_dict()})
    else:
        print(format_coupled_table(result, specs, args.preset))
    return 0
