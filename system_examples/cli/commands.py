"""``gyro-fmu modes | montecarlo | build | demo``: argparse arguments to one library call each."""

from __future__ import annotations

import argparse
import math
import sys

from reduced_order.constants import NOISE_MIN_RECORD_S

from .options import UserError, check_out_dir, design_from_args, integer_type, number_type, out_dir
from .output import print_json

__all__ = ["cmd_modes", "cmd_montecarlo", "cmd_build", "cmd_demo", "cmd_noise",
           "add_montecarlo_arguments", "add_demo_arguments", "add_noise_arguments", "MAX_SAMPLES"]

#: largest ``montecarlo --samples``: 1e6 devices hold about 0.5 GB of sample and result arrays
#: and take minutes; more is a typo (``--samples 1000000000`` would need some 30 GiB)
MAX_SAMPLES = 1_000_000


# ------------------------------------------------------------------------------ modes
def cmd_modes(args: argparse.Namespace) -> int:
    """``gyro-fmu modes [--preset P] [--set FIELD=VALUE] [--json] [--plot DIR]``."""
    from reduced_order.physics.coupling import gyroscopic_coefficients
    from reduced_order.physics.modes import modal_analysis

    plot_dir = check_out_dir(args.plot, "--plot") if args.plot is not None else None
    design = design_from_args(args.preset, args.overrides)
    analysis = modal_analysis(design)
    c = gyroscopic_coefficients(analysis)
    angular_gain = c.g / analysis.first("tilt").modal_mass
    if args.json:
        print_json({"preset": args.preset, "design": design,
                    "families": {k: list(v) for k, v in analysis.families.items()},
                    "coupling": c.g, "coupling_rigid": c.g_rigid,
                    "angular_gain": angular_gain})
    else:
        print(f"preset {args.preset}: Ro = {design.rotor_outer_radius * 1e6:.2f} um, "
              f"fill factor {design.rotor_fill_factor:.4f}")
        print(f"{'family':<8}{'mode':>5}{'frequency [Hz]':>18}{'modal mass':>16}"
              f"{'modal stiffness':>18}")
        for name, modes in analysis.families.items():
            unit_m, unit_k = ("kg m^2", "N m/rad") if name != "bounce" else ("kg", "N/m")
            for m in modes:
                print(f"{name:<8}{m.index:>5}{m.frequency_hz:>18.6g}{m.modal_mass:>16.5g}"
                      f"{m.modal_stiffness:>18.5g}   [{unit_m}, {unit_k}]")
        print(f"coupling g = {c.g:.6g} kg m^2 (rigid rotor J1+J2-J3 = {c.g_rigid:.6g}, "
              f"ratio {c.ratio:.5f}); angular gain g/M_T = {angular_gain:.5f}")
    if plot_dir is not None:
        from reduced_order.analysis.plots import plot_mode_shapes

        _wrote(plot_mode_shapes(analysis, plot_dir))
    return 0


def _wrote(paths) -> None:
    """Name the written files on stderr (stdout keeps the table or JSON)."""
    for path in paths:
        print(f"wrote {path}", file=sys.stderr)


# ------------------------------------------------------------------------------ montecarlo
def add_montecarlo_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``montecarlo``-only options (samples, seed, tolerances, distribution)."""
    tol = number_type(0.0, 1e4)
    p.add_argument("--samples", type=integer_type(1, MAX_SAMPLES), default=1000, metavar="N",
                   help=f"number of devices, 1 to {MAX_SAMPLES:g} (default 1000)")
    p.add_argument("--seed", type=integer_type(0, 2**63 - 1), default=0,
                   help="random seed, >= 0 (default 0)")
    p.add_argument("--width-um", type=tol, default=0.1, help="width tolerance [um] (default 0.1)")
    p.add_argument("--skew-deg", type=tol, default=0.5,
                   help="sidewall skew tolerance [deg] (default 0.5)")
    p.add_argument("--length-um", type=tol, default=0.0, help="length tolerance [um]")
    p.add_argument("--thickness-um", type=tol, default=0.0, help="thickness tolerance [um]")
    p.add_argument("--angle-deg", type=tol, default=0.0, help="angular-position tolerance [deg]")
    p.add_argument("--distribution", choices=("uniform", "normal"), default="uniform",
                   help="uniform in +-tolerance, or normal with the tolerance as sigma")
    return p


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """``gyro-fmu montecarlo``: print the table (or JSON), write the histograms to ``--out``."""
    from reduced_order.studies.montecarlo import Tolerances, plot_histograms, run_monte_carlo

    out = check_out_dir(args.out) if args.out is not None else None
    design = design_from_args(args.preset, args.overrides)
    tol = Tolerances(width=args.width_um * 1e-6, skew=math.radians(args.skew_deg),
                     length=args.length_um * 1e-6, thickness=args.thickness_um * 1e-6,
                     angle=math.radians(args.angle_deg), distribution=args.distribution)
    res = run_monte_carlo(design, n_samples=args.samples, tolerances=tol, seed=args.seed,
                          progress=sys.stderr)
    if args.json:
        print_json({"preset": args.preset, "overrides": dict(args.overrides), **res.to_dict()})
    else:
        print(res.table())
        print(f"{res.n_samples} samples in {res.wall_time_s:.2f} s "
              f"({res.n_fallback} solved by the scalar fallback)")
    if out is not None:
        _wrote(plot_histograms(res, out))
    return 0


# ------------------------------------------------------------------------------ build
def cmd_build(args: argparse.Namespace) -> int:
    """``gyro-fmu build [--out DIR]``."""
    from fmu_src.build import build_all

    for path in build_all(out_dir(args, "out/fmus")):
        print(path)
    return 0


# ------------------------------------------------------------------------------ demo
def add_demo_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``demo``-only options."""
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="folder of the FMUs (default OUT/fmus; built there if missing)")
    p.add_argument("--perturb", nargs="+", action="extend", default=None, metavar="SPEC",
                   help="tether deviations of the imperfect-device run, e.g. "
                        "tether1.width=-0.5%% tether2.angle=0.3deg tether3.skew=0.005deg "
                        "(grammar of 'gyro-fmu coupled'; default: the demo's set)")
    p.add_argument("--no-imperfect", action="store_true", help="skip the imperfect-device run")
    return p


def cmd_demo(args: argparse.Namespace) -> int:
    """``gyro-fmu demo``: exit status 0 if every criterion passes, 1 if one fails."""
    from reduced_order.physics.imperfect_tethers import parse_perturbations
    from reduced_order.physics.presets import preset
    from system_examples.demo import run_demo
    from system_examples.experiment import DEFAULT_PERTURBATIONS
    from system_examples.report import results_table

    out = out_dir(args, "out/demo")
    fmu_dir = check_out_dir(args.fmu_dir, "--fmu-dir") if args.fmu_dir is not None else None
    if args.no_imperfect:
        if args.perturb:
            raise UserError("--perturb and --no-imperfect exclude each other")
        perturbations: tuple[str, ...] = ()
    else:
        perturbations = tuple(args.perturb) if args.perturb else tuple(DEFAULT_PERTURBATIONS)
        # bad specs fail before the (long) runs
        if all(d.is_zero() for d in parse_perturbations(perturbations, preset("paper"))):
            raise UserError("--perturb: the deviations are all zero (use --no-imperfect)")
    res = run_demo(out, fmu_dir=fmu_dir, progress=True, perturbations=perturbations)
    if args.json:
        print_json(res, indent=None)
    else:
        print(results_table(res))
        print("\nwrote " + ", ".join(res.files["csv"] + res.files["png"] + [res.files["json"]]))
    return 0 if res.passed else 1


# ------------------------------------------------------------------------------ noise
def add_noise_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``noise``-only options."""
    p.add_argument("--seconds", type=number_type(NOISE_MIN_RECORD_S, 100.0), default=1.0,
                   metavar="S",
                   help=f"simulated record after the drive loop settles, {NOISE_MIN_RECORD_S:g} to "
                        "100 s (default 1; about 30 s of wall time per simulated second)")
    p.add_argument("--seed", type=integer_type(0, 2**63 - 1), default=1,
                   help="noise seed of MemsGyro.fmu, >= 0 (default 1)")
    p.add_argument("--temperature", type=number_type(0.0, 2000.0), default=300.0, metavar="K",
                   help="temperature [K], 0 to 2000 (default 300)")
    p.add_argument("--sensor-seconds", type=number_type(20.0, 36000.0), default=1000.0,
                   metavar="S",
                   help="GyroSensor.fmu record at 10 ms for the long averaging times, 20 to "
                        "36000 s (default 1000; about 25 s of wall time per 1000 s)")
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="folder of the FMUs (default OUT/fmus; built there if missing)")
    return p


def cmd_noise(args: argparse.Namespace) -> int:
    """``gyro-fmu noise``: the noise budget, predicted and simulated ARW and bias instability;
    the Allan plot."""
    from system_examples.demo import ensure_fmus
    from system_examples.noise_study import noise_study, plot_allan

    out = out_dir(args, "out/noise")
    fmu_dir = check_out_dir(args.fmu_dir, "--fmu-dir") if args.fmu_dir is not None else out / "fmus"
    design = design_from_args(args.preset, args.overrides)
    ensure_fmus(fmu_dir, log=lambda m: print(m, file=sys.stderr))
    study = noise_study(design, fmu_dir, seconds=args.seconds, seed=args.seed,
                        temperature=args.temperature, sensor_seconds=args.sensor_seconds,
                        progress=True)
    if args.json:
        print_json({"preset": args.preset, "overrides": dict(args.overrides), **study.to_dict()})
    else:
        arw, bias = study.arw_deg_rt_h, study.bias_instability_deg_h
        print(f"drive amplitude {study.drive_amplitude_rad:g} rad, T = {study.temperature_K:g} K,"
              f" Q_tilt = {study.Q_tilt:g}")
        print(f"angle random walk [deg/sqrt(h)]: predicted {arw['predicted']:.4g}, carrier-level "
              f"loop {arw['simulated']:.4g} ({study.simulated_s:g} s), GyroSensor.fmu "
              f"{arw['simulated_sensor']:.4g} ({study.sensor_s:g} s)")
        print(f"bias instability [deg/h] (IEEE 952 read-off up to {0.1 * study.sensor_s:g} s): "
              f"predicted {bias['predicted']:.4g}, GyroSensor.fmu {bias['simulated']:.4g}")
        print("budget (python-control):")
        for item in study.budget:
            extra = (f", bias instability {item['bias_instability_deg_h']:.4g} deg/h"
                     if "bias_instability_deg_h" in item else "")
            print(f"  {item['source']:<18}ARW {item['arw_deg_rt_h']:.4g} deg/sqrt(h){extra}")
    _wrote([plot_allan(study, out / "allan.png")])
    return 0
