"""``gyro-fmu modematch``: electrostatic mode matching and its bias loop.

``gyro-fmu modematch [--preset P] [--set FIELD=VALUE ...] [--split-hz LIST] [--loop-target-hz F]
[--drift D] [--json] [--out DIR]``: one library call,
:func:`reduced_order.analysis.mode_matching.mode_matching`, printed as a table (bias, tilt
frequency, split, scale factor and bandwidth relative to the untuned device, per target split)
with the bias loop's margins and simulated convergence, or as strict JSON; ``--out DIR`` writes
``modematch.png`` (:func:`reduced_order.analysis.mode_matching.plot_mode_matching`).
"""

from __future__ import annotations

import argparse
import math
import sys

from .options import (
    UserError,
    add_plot_out_argument,
    check_out_dir,
    design_from_args,
    number,
    number_type,
)
from .output import name_written, print_design_result

__all__ = ["add_mode_matching_arguments", "cmd_modematch", "format_mode_matching_table",
           "parse_splits", "MAX_SPLITS", "MAX_SPLIT_HZ", "MAX_DRIFT"]

#: most target splits in ``--split-hz``
MAX_SPLITS = 50
#: largest target split accepted by the parser [Hz] (reachability is checked by the library)
MAX_SPLIT_HZ = 1e6
#: largest ``|--drift|`` (relative tilt-stiffness step)
MAX_DRIFT = 0.05


def parse_splits(text: str | None) -> tuple[float, ...] | None:
    """Parse ``--split-hz F1,F2,...`` [Hz]; ``None`` means the default list.

    Raises
    ------
    UserError
        Unless 1 to :data:`MAX_SPLITS` comma-separated decimal numbers in ``[0, MAX_SPLIT_HZ]``.
    """
    if text is None:
        return None
    parts = str(text).split(",")
    if not str(text).strip() or len(parts) > MAX_SPLITS:
        raise UserError(f"--split-hz must be 1 to {MAX_SPLITS} comma-separated numbers of Hz, "
                        f"got {text!r}")
    return tuple(number(p, "--split-hz", 0.0, MAX_SPLIT_HZ) for p in parts)


def add_mode_matching_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``modematch``-only options."""
    p.add_argument("--split-hz", default=None, metavar="LIST",
                   help="target splits f_T - f_D [Hz], comma-separated, each from 0 (matched) "
                        "to the untuned split (default 800,400,200,100,50,20,10,5,1,0)")
    p.add_argument("--loop-target-hz", type=number_type(0.0, MAX_SPLIT_HZ), default=10.0,
                   metavar="F", help="setpoint of the bias loop [Hz] (default 10)")
    p.add_argument("--drift", type=number_type(-MAX_DRIFT, MAX_DRIFT), default=-1e-3,
                   metavar="D", help="relative step of the tilt's mechanical stiffness in the "
                                     f"bias loop's run, |D| <= {MAX_DRIFT:g} (default -1e-3)")
    add_plot_out_argument(p, "modematch.png")
    return p


def _fmt(value: float | None, spec: str, width: int) -> str:
    if value is None or not math.isfinite(value):
        return f"{'-':>{width}}"
    return f"{value:>{width}{spec}}"


def format_mode_matching_table(out: dict) -> str:
    """Readable text of the ``modematch`` result dictionary."""
    t = out["tuning"]
    lines = [
        f"Mode matching (preset {out.get('preset', '?')}): common bias V on the four quadrant "
        f"electrodes (gap {t['gap'] * 1e6:g} um)",
        f"  untuned drive {t['drive_hz']:.2f} Hz, tilt {t['tilt_hz']:.2f} Hz, split "
        f"{t['split_hz']:.2f} Hz; tilt softening {t['tilt_softening_per_v2']:.5g} N m/rad per "
        f"V^2; pull-in {t['pull_in_voltage']:.4g} V, tilt instability "
        f"{t['tilt_instability_voltage']:.4g} V",
        f"  scale factor |S| in rad of tilt per rad/s at drive amplitude "
        f"{out['drive_amplitude_rad']:g} rad; bandwidth: gain within +-3 dB of DC, phase-aligned "
        "output (in-phase channel theta_3_I in brackets)",
        "",
        f"  {'target':>7}{'bias [V]':>10}{'f_T [Hz]':>11}{'split':>10}{'coupled':>11}"
        f"{'|S|':>12}{'x untuned':>10}{'phase':>8}{'BW [Hz]':>9}{'(I ch.)':>9}{'x untuned':>10}"
        f"{'V/V_pi':>8}",
    ]
    for p in out["table"]:
        target = "untuned" if p["target_split_hz"] is None else f"{p['target_split_hz']:g}"
        lines.append(
            f"  {target:>7}{p['bias']:>10.4f}{p['tilt_hz']:>11.2f}{p['split_hz']:>10.3f}"
            f"{p['coupled_split_hz']:>11.4f}{p['scale_factor']:>12.4e}"
            f"{p['scale_factor_gain']:>10.2f}{p['scale_factor_phase_deg']:>8.1f}"
            + _fmt(p["bandwidth_hz"], ".2f", 9) + _fmt(p["bandwidth_in_phase_hz"], ".2f", 9)
            + f"{p['bandwidth_ratio']:>10.4f}{p['pull_in_margin']:>8.3f}")
    lp, run = out["bias_loop"], out["bias_loop_run"]
    lines += [
        "",
        f"  bias loop on u = V^2 (V = sqrt(u)): target {lp['target_split_hz']:g} Hz "
        f"(V = {lp['target_bias']:.4f} V), plant {lp['plant_gain_hz_per_v2']:.4g} Hz/V^2, "
        f"estimator lag {lp['estimator_time_constant']:g} s, update {lp['sample_period']:g} s, "
        f"K_i = {lp['integral_gain']:.4g} V^2/(Hz s)",
        f"    crossover {lp['crossover_hz']:.3f} Hz, phase margin {lp['phase_margin_deg']:.1f} "
        f"deg, gain margin {lp['gain_margin_db']:.1f} dB (phase crossover "
        f"{lp['phase_crossover_hz']:.2f} Hz)",
        f"    from zero bias: within {run['tolerance_hz']:g} Hz after {run['settling_time']:.2f} s"
        f" (overshoot: peak bias {run['peak_bias']:.4f} V, split down to "
        f"{run['acquisition_min_split_hz']:.1f} Hz);"
        f" drift {run['drift']:g} of K_T at {run['drift_time']:g} s "
        f"({run['drift_open_loop_hz']:+.3f} Hz open loop) back within "
        f"{run['tolerance_hz']:g} Hz after {run['drift_settling_time']:.2f} s; final error "
        f"{run['final_error_hz']:.2e} Hz",
    ]
    return "\n".join(lines)


def cmd_modematch(args: argparse.Namespace) -> int:
    """``gyro-fmu modematch [--preset P] [--set FIELD=VALUE] [--split-hz LIST] [--json]
    [--out DIR]``."""
    from reduced_order.analysis.mode_matching import (
        DEFAULT_SPLITS_HZ,
        bias_for_split,
        mode_matching,
    )

    splits = parse_splits(args.split_hz)
    plot_dir = check_out_dir(args.out, "--out") if args.out is not None else None
    design = design_from_args(args.preset, args.overrides)
    targets = DEFAULT_SPLITS_HZ if splits is None else splits
    for split in (*targets, args.loop_target_hz):  # a bad target fails before any progress line
        bias_for_split(design, split)
    print(f"modematch: the bias for {len(targets)} target splits (coupled solves) and the bias "
          "loop (python-control, a simulated acquisition) ...", file=sys.stderr, flush=True)
    result = mode_matching(design, targets,
                           loop_target_hz=args.loop_target_hz, drift=args.drift)
    print_design_result(args, result, format_mode_matching_table)
    if plot_dir is not None:
        from reduced_order.analysis.mode_matching import plot_mode_matching

        name_written(plot_mode_matching(design, result, plot_dir))
    return 0
