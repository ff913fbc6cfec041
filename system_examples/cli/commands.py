"""``gyro-fmu modes | montecarlo | build | demo``: argparse arguments to one library call each."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from reduced_order.constants import NOISE_MIN_RECORD_S

from .options import (
    CRITERION_FAILED,
    UserError,
    check_out_dir,
    design_from_args,
    integer_type,
    number_type,
    out_dir,
)
from .output import name_written, print_json

__all__ = ["cmd_fields", "cmd_modes", "cmd_montecarlo", "add_build_arguments", "cmd_build",
           "cmd_demo", "cmd_noise",
           "add_montecarlo_arguments", "add_demo_arguments", "add_noise_arguments", "MAX_SAMPLES",
           "TOLERANCE_OPTIONS", "check_fmu_dir"]

#: largest ``montecarlo --samples``: 1e6 devices keep about 80 MB of limit and summary columns in
#: memory and write 0.5 to 0.8 GB of CSV (reduced_order.studies.distributed); more is a typo
MAX_SAMPLES = 1_000_000
#: the ``montecarlo`` tolerance options: {Tolerances field: (option, SI value of one unit)}
TOLERANCE_OPTIONS = {"width": ("--width-um", 1e-6), "skew": ("--skew-deg", math.pi / 180.0),
                     "length": ("--length-um", 1e-6), "thickness": ("--thickness-um", 1e-6),
                     "angle": ("--angle-deg", math.pi / 180.0),
                     "damping_coupling": ("--damping-coupling", 1.0)}


# ------------------------------------------------------------------------------ fields
def cmd_fields(args: argparse.Namespace) -> int:
    """``gyro-fmu fields [--json]``: the design fields of ``--set`` with unit, range, the value
    in each preset and description."""
    from reduced_order.physics.design import Design
    from reduced_order.physics.presets import PRESETS, preset

    values = {name: preset(name).parameter_values() for name in PRESETS}
    rows = [{"name": p.name, "unit": p.unit, "minimum": p.minimum, "maximum": p.maximum,
             "presets": {name: values[name].get(p.name) for name in PRESETS},
             "description": p.description.rsplit(", in [", 1)[0]}
            for p in Design.parameters()]
    if args.json:
        print_json({"fields": rows})
        return 0
    width = max(len(r["name"]) for r in rows)
    columns = {name: max(11, len(name)) for name in PRESETS}
    print(f"{'field':<{width}}  {'unit':<5} {'range':<22} "
          + " ".join(f"{name:>{w}}" for name, w in columns.items()) + "  description")
    for r in rows:
        span = f"[{r['minimum']:.4g}, {r['maximum']:.4g}]"
        cells = " ".join(f"{'-' if v is None else format(v, '.5g'):>{columns[name]}}"
                         for name, v in r["presets"].items())
        print(f"{r['name']:<{width}}  {r['unit']:<5} {span:<22} {cells}  {r['description']}")
    return 0


# ------------------------------------------------------------------------------ modes
def cmd_modes(args: argparse.Namespace) -> int:
    """``gyro-fmu modes [--preset P] [--set FIELD=VALUE] [--json] [--out DIR]``.

    With ``--set rotor_model=elastic`` the tilt and bounce rows are the first modes of the
    elastic (plate) rotor, and g, the angular gain and the tilt's modal mass come from its
    deflection; the drive rows stay the rigid rotor's. The plate's other out-of-plane modes up
    to twice the bounce frequency, which the reduced-order model leaves out, follow (JSON:
    ``rotor.not_carried``), and ``--out`` adds their shapes beside the carried ones
    (``elastic_modes.png``).
    """
    from reduced_order.physics.coupling import gyroscopic_coefficients
    from reduced_order.physics.modes import ModalAnalysis, modal_analysis

    plot_dir = check_out_dir(args.out, "--out") if args.out is not None else None
    design = design_from_args(args.preset, args.overrides)
    analysis = modal_analysis(design)
    c = gyroscopic_coefficients(analysis)
    families = dict(analysis.families)
    g = c.g
    rotor = {"model": "rigid"}
    spectrum = None
    if design.elastic_rotor:
        from reduced_order.physics.elastic_modes import ElasticModalMode, elastic_coupling
        from reduced_order.physics.elastic_rotor import elastic_spectrum

        spectrum = elastic_spectrum(design)
        carried = {m.family: ElasticModalMode(m.rotor, m.shape()) for m in spectrum.carried}
        tilt, bounce = carried["tilt_e2"], carried["bounce"]
        g = elastic_coupling(tilt, bounce, analysis).g
        families.update(tilt=[tilt], bounce=[bounce])
        beta = design.rotor_bending
        rotor = {"model": "elastic",
                 "bending_factor": beta if beta is not None else design.rotor_fill_factor,
                 "not_carried_below_hz": spectrum.f_max_hz,
                 "not_carried": [m.to_dict() for m in spectrum.not_carried]}
    angular_gain = g / families["tilt"][0].modal_mass
    if args.json:
        print_json({"preset": args.preset, "design": design, "rotor": rotor,
                    "families": {k: list(v) for k, v in families.items()},
                    "coupling": g, "coupling_rigid": c.g_rigid,
                    "angular_gain": angular_gain})
    else:
        print(f"preset {args.preset}: Ro = {design.rotor_outer_radius * 1e6:.2f} um, "
              f"fill factor {design.rotor_fill_factor:.4f}")
        if design.elastic_rotor:
            source = "" if design.rotor_bending is not None else " (the fill factor)"
            print(f"elastic rotor (annular plate on the tethers), bending factor "
                  f"{rotor['bending_factor']:.4g}{source}: first tilt and bounce modes of the "
                  "plate; the drive is the rigid rotor's")
        print(f"{'family':<8}{'mode':>5}{'frequency [Hz]':>18}{'modal mass':>16}"
              f"{'modal stiffness':>18}")
        for name, modes in families.items():
            unit_m, unit_k = ("kg m^2", "N m/rad") if name != "bounce" else ("kg", "N/m")
            for index, m in enumerate(modes, start=1):
                print(f"{name:<8}{index:>5}{m.frequency_hz:>18.6g}{m.modal_mass:>16.5g}"
                      f"{m.modal_stiffness:>18.5g}   [{unit_m}, {unit_k}]")
        print(f"coupling g = {g:.6g} kg m^2 (rigid rotor J1+J2-J3 = {c.g_rigid:.6g}, "
              f"ratio {g / c.g_rigid:.5f}); angular gain g/M_T = {angular_gain:.5f}")
        if spectrum is not None:
            print(f"plate modes below {spectrum.f_max_hz:.6g} Hz not carried by the "
                  f"reduced-order model: {len(spectrum.not_carried) or 'none'}")
            if spectrum.not_carried:
                print(f"{'family':<14}{'mode':>5}{'frequency [Hz]':>18}{'multiplicity':>14}")
            for m in spectrum.not_carried:
                print(f"{m.family:<14}{m.index:>5}{m.frequency_hz:>18.6g}{m.multiplicity:>14}")
    if plot_dir is not None:
        from reduced_order.analysis.plots import plot_mode_shapes

        if design.elastic_rotor:  # the tether shapes of the rigid rotor's drive only
            analysis = ModalAnalysis(design, {"drive": analysis.families["drive"]})
        name_written(plot_mode_shapes(analysis, plot_dir))
        if spectrum is not None:
            from reduced_order.analysis.elastic_plots import plot_elastic_modes

            name_written(plot_elastic_modes(spectrum, plot_dir))
    return 0


# ------------------------------------------------------------------------------ montecarlo
def _scheduler(text: str) -> str:
    """argparse ``type=`` of ``--scheduler``: local, none or a scheduler address (checked by
    :func:`reduced_order.studies.distributed.check_scheduler_address`, nothing connected)."""
    s = str(text).strip()
    if s in ("local", "none"):
        return s
    if "://" in s and s.split("://", 1)[1]:
        from reduced_order.studies.distributed import check_scheduler_address

        try:
            check_scheduler_address(s)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return s
    raise argparse.ArgumentTypeError(f"{text!r} is not local, none or a scheduler address "
                                     "such as tcp://HOST:PORT")


_scheduler.__name__ = "scheduler"


def add_montecarlo_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``montecarlo``-only options (study, samples, seed, tolerances, scheduler, limits)."""
    from reduced_order.studies.montecarlo import NORMAL_REACH_SIGMA
    from reduced_order.studies.yield_limits import LIMIT_QUANTITIES, STUDY_QUANTITIES

    tol = number_type(0.0, 1e4)
    opt = {name: option for name, (option, _) in TOLERANCE_OPTIONS.items()}
    p.add_argument("--study", choices=tuple(STUDY_QUANTITIES), default="modal",
                   help="modal: modal figures of each device (vectorised exact solver); sensor: "
                        "also each device's reduced model on the rate profile (scale factor per "
                        "axis, bias, quadrature, cross-axis, scale-factor mismatch, ARW), "
                        "about 4 ms per device (default modal)")
    p.add_argument("--samples", type=integer_type(1, MAX_SAMPLES), default=1000, metavar="N",
                   help=f"number of devices, 1 to {MAX_SAMPLES:g} (default 1000)")
    p.add_argument("--seed", type=integer_type(0, 2**63 - 1), default=0,
                   help="random seed, >= 0: sample i draws its device from child i of "
                        "numpy.random.SeedSequence(seed), the same on any scheduler, worker "
                        "count and batch size (default 0)")
    p.add_argument(opt["width"], type=tol, default=0.1, help="width tolerance [um] (default 0.1)")
    p.add_argument(opt["skew"], type=tol, default=0.5,
                   help="sidewall skew tolerance [deg] (default 0.5)")
    p.add_argument(opt["length"], type=tol, default=0.0, help="length tolerance [um]")
    p.add_argument(opt["thickness"], type=tol, default=0.0, help="thickness tolerance [um]")
    p.add_argument(opt["angle"], type=tol, default=0.0, help="angular-position tolerance [deg]")
    p.add_argument(opt["damping_coupling"], type=number_type(0.0, 0.1), default=0.0,
                   metavar="SIGMA",
                   help="sensor study: each device draws its drive-tilt damping couplings "
                        "damping_coupling_2, damping_coupling_3 normal about the design's with "
                        "this standard deviation, 0 to 0.1 [1] (default 0); their bias C_1k / g "
                        "is in the bias figures")
    p.add_argument("--distribution", choices=("uniform", "normal"), default="uniform",
                   help="uniform in +-tolerance, or normal with the tolerance as sigma; a "
                        "length, width or thickness tolerance must not reach a tether of zero "
                        f"size within its range (uniform) or {NORMAL_REACH_SIGMA:g} sigma "
                        "(normal)")
    p.add_argument("--scheduler", type=_scheduler, default=None, metavar="SCHEDULER",
                   help="local: a dask LocalCluster on this machine; tcp://HOST:PORT: an "
                        "existing dask cluster's scheduler; none: in-process. Default: local "
                        "when dask.distributed is installed (in-process for a study of one "
                        "batch), else none")
    p.add_argument("--workers", type=integer_type(1, 1024), default=None, metavar="N",
                   help="worker processes of --scheduler local (default: one per core)")
    p.add_argument("--batch-size", type=integer_type(1, MAX_SAMPLES), default=None, metavar="N",
                   help="devices per batch [devices] (default 250 modal, 16 sensor, fewer when "
                        "that gives less than 4 batches per worker); results do not depend on it")
    p.add_argument("--limit", dest="limit_specs", action="append", default=[],
                   metavar="NAME=VALUE",
                   help="yield limit, an upper bound on the magnitude of a quantity "
                        "(repeatable), e.g. --limit tilt_split_hz=100. Quantities: "
                        + "; ".join(f"{k}: {v}" for k, v in LIMIT_QUANTITIES.items())
                        .replace("%", "%%"))
    p.add_argument("--limits", dest="limits_file", default=None, metavar="FILE",
                   help="JSON file of yield limits {\"NAME\": VALUE, ...} (--limit overrides)")
    p.add_argument("--confidence", type=number_type(0.0, 1.0, low_open=True), default=0.95,
                   help="confidence level of the yield interval, in (0, 1) (default 0.95)")
    p.add_argument("--results", default=None, metavar="PATH",
                   help="per-device results, streamed batch by batch: a .csv file, or a "
                        ".parquet folder of one part file per batch (needs pyarrow) "
                        "(default OUT/results.csv with --out, else none)")
    return p


def _results_file(path: str) -> Path:
    """The checked ``--results`` path: a ``.csv`` file (not a folder) or a ``.parquet`` folder
    (an earlier study's may exist), its parent folder usable (:func:`check_out_dir`)."""
    p = Path(path).expanduser()
    if not str(path).strip() or (p.is_dir() and p.suffix.lower() != ".parquet"):
        raise UserError(f"--results must name a .csv file or a .parquet folder, got {path!r}")
    check_out_dir(p.parent if str(p.parent) else ".", "--results folder")
    return p


def _tolerances(args: argparse.Namespace, design):
    """The :class:`~reduced_order.studies.montecarlo.Tolerances` of the options, refused when one
    reaches an impossible tether (:func:`~reduced_order.studies.montecarlo.tolerance_problems`).
    """
    from reduced_order.studies.montecarlo import Tolerances, tolerance_problems

    given = {name: getattr(args, option[2:].replace("-", "_"))
             for name, (option, _) in TOLERANCE_OPTIONS.items()}
    tol = Tolerances(**{name: given[name] * unit for name, (_, unit) in TOLERANCE_OPTIONS.items()},
                     distribution=args.distribution)
    problems = tolerance_problems(design, tol)
    if problems:
        name, reason = next(iter(problems.items()))
        raise UserError(f"{TOLERANCE_OPTIONS[name][0]} {given[name]:g}: {reason}")
    return tol


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """``gyro-fmu montecarlo``: print the table (or JSON) with the yield; with ``--out`` write
    results.csv, yield.json and the histograms there."""
    from reduced_order.studies.distributed import run_study
    from reduced_order.studies.montecarlo import summary_table
    from reduced_order.studies.yield_limits import Limits

    out = check_out_dir(args.out) if args.out is not None else None
    if args.workers is not None and args.scheduler not in (None, "local"):
        raise UserError("--workers applies to --scheduler local only")
    if args.confidence >= 1.0:
        raise UserError(f"--confidence must be < 1, got {args.confidence:g}")
    results = _results_file(args.results) if args.results is not None else (
        out / "results.csv" if out is not None else None)
    design = design_from_args(args.preset, args.overrides)
    limits = Limits.from_file(args.limits_file) if args.limits_file is not None else None
    limits = Limits.from_specs(args.limit_specs, limits)
    tol = _tolerances(args, design)
    if tol.damping_coupling and args.study != "sensor":
        raise UserError("--damping-coupling applies to --study sensor only")
    res = run_study(design, args.samples, tol, study=args.study, seed=args.seed,
                    scheduler=args.scheduler, n_workers=args.workers, batch_size=args.batch_size,
                    limits=limits, results_path=results, histogram_dir=out,
                    confidence=args.confidence, progress=sys.stderr)
    data = {"preset": args.preset, "overrides": dict(args.overrides), **res.to_dict()}
    if out is not None:
        from system_examples.jsonio import json_text, write_atomic

        path = write_atomic(out / "yield.json",
                            lambda tmp: tmp.write_text(json_text(data, indent=2) + "\n"))
        name_written([*([results] if results is not None else []), path, *res.histograms])
    elif results is not None:
        name_written([results])
    if args.json:
        print_json(data)
        return 0
    y = res.yield_estimate
    print(summary_table(res.summary))
    print(f"{res.n_samples} samples ({res.status_counts['ok']} ok, "
          f"{res.status_counts['fallback']} by the scalar fallback, "
          f"{res.status_counts['failed']} failed) in {res.wall_time_s:.2f} s "
          f"({res.devices_per_second:.0f} devices/s; {res.scheduler}, {res.n_workers} "
          f"worker(s), batches of {res.batch_size})")
    for reason, count in list(res.failure_reasons.items())[:5]:
        print(f"  failed x{count}: {reason}")
    bounds = ", ".join(f"{k} <= {v:g}" for k, v in limits.bounds.items()) or "no limits"
    print(f"yield {100 * y.fraction:.2f} % ({y.passed} of {y.total}; "
          f"{100 * y.confidence:g} % interval {100 * y.ci_low:.2f} to {100 * y.ci_high:.2f} %) "
          f"against {bounds}")
    return 0


# ------------------------------------------------------------------------------ build
def add_build_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``build``-only options."""
    from fmu_src.fmu_builder import RUNTIMES

    p.add_argument("--runtime", choices=RUNTIMES, default=None,
                   help="the Python FMUs' FMI binary: the project's runtime (default; finds a "
                        "Python at run time) or pythonfmu's builder and binary (linux64 and "
                        "win64; its limits: docs/importers.md)")
    p.add_argument("--native", action="store_true",
                   help="build native FMUs instead: the device designed now (--preset, --set, "
                        "--perturb), each step in C, no Python at run time (linux64, and win64 "
                        "when x86_64-w64-mingw32-gcc is installed)")
    p.add_argument("--perturb", nargs="+", action="extend", default=[], metavar="PERTURBATION",
                   help="with --native: tether deviations of the device, e.g. "
                        "tether1.width=-0.5%% tether2.angle=0.3deg (grammar of 'gyro-fmu "
                        "coupled')")
    return p


def cmd_build(args: argparse.Namespace) -> int:
    """``gyro-fmu build [--out DIR] [--runtime R | --native [--preset P] [--set F=V ...]
    [--perturb PERTURBATION ...]] [--json]``: the FMU paths, one per line (or as JSON)."""
    if args.native:
        paths = _build_native(args)
    else:
        if args.overrides or args.perturb or args.preset != "paper":
            raise UserError("--preset, --set and --perturb need --native (the Python FMUs take "
                            "the design as parameters at run time)")
        from fmu_src.build import build_all

        paths = build_all(out_dir(args, "out/fmus"),
                          log=lambda m: print(m, file=sys.stderr, flush=True),
                          runtime=args.runtime or "project")
    if args.json:
        print_json({"fmus": {p.stem: str(p) for p in paths}})
    else:
        for path in paths:
            print(path)
    return 0


def _build_native(args: argparse.Namespace) -> list[Path]:
    """The native FMUs of ``gyro-fmu build --native``."""
    from fmu_src.native_build import build_native_all
    from fmu_src.runtime import c_compiler
    from reduced_order.physics.imperfect_tethers import parse_perturbations

    if args.runtime is not None:
        raise UserError("--runtime is for the Python FMUs; --native FMUs run no Python")
    try:
        c_compiler()
    except RuntimeError as exc:
        raise UserError(f"--native: {exc}") from None
    design = design_from_args(args.preset, args.overrides)
    try:
        parse_perturbations(args.perturb, design)
    except ValueError as exc:
        raise UserError(f"--perturb: {exc}") from None
    return build_native_all(out_dir(args, "out/native-fmus"), args.preset,
                            dict(args.overrides), args.perturb,
                            log=lambda m: print(m, file=sys.stderr, flush=True))


# ------------------------------------------------------------------------------ demo
def add_demo_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``demo``-only options."""
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="folder of the FMUs (default OUT/fmus; built there if missing or built "
                        "from other sources)")
    p.add_argument("--perturb", nargs="+", action="extend", default=None, metavar="PERTURBATION",
                   help="tether deviations of the imperfect-device run, e.g. "
                        "tether1.width=-0.5%% tether2.angle=0.3deg tether3.skew=0.005deg "
                        "(grammar of 'gyro-fmu coupled'; default: the demo's set)")
    p.add_argument("--no-imperfect", action="store_true", help="skip the imperfect-device run")
    p.add_argument("--geometric-nonlinearity", action="store_true",
                   help="the tethers' stretching in MemsGyro.fmu and GyroSensor.fmu, with the "
                        "electronics designed and calibrated at the operating point of the drive "
                        "amplitude (the checks then hold there)")
    add_rebuild_argument(p)
    return p


def add_rebuild_argument(p: argparse.ArgumentParser) -> None:
    """``--rebuild``: build the FMUs even if they are current (FMUs built from other sources are
    rebuilt anyway)."""
    p.add_argument("--rebuild", action="store_true",
                   help="build the FMUs even if --fmu-dir holds current ones (FMUs built from "
                        "other sources are rebuilt anyway)")


def check_fmu_dir(path: str | Path, option: str) -> Path:
    """``path`` if it can be the FMU folder of ``demo`` or ``noise``: a folder holding every FMU
    (only read), or one they can be built into (:func:`check_out_dir`).

    Parameters
    ----------
    path : str or Path
        The folder.
    option : str
        The option that gave it, for the message.

    Returns
    -------
    Path

    Raises
    ------
    UserError
        Before anything is built or run.
    """
    from system_examples.experiment import fmu_paths

    p = Path(path).expanduser()
    if str(path).strip() and all(f.is_file() for f in fmu_paths(p).values()):
        return p
    return check_out_dir(path, option)


#: the failures of designing the electronics for an imperfect device that make it unusable
_SETUP_ERRORS = (ValueError, ArithmeticError, RuntimeError, IndexError)


def _design_text(preset_name: str, overrides: list[tuple[str, float]]) -> str:
    """``--preset NAME --set FIELD=VALUE ...`` for a message."""
    return " ".join([f"--preset {preset_name}", *(f"--set {k}={v:g}" for k, v in overrides)])


def cmd_demo(args: argparse.Namespace) -> int:
    """``gyro-fmu demo``: exit status 0 if every criterion passes, 1 if one fails."""
    from reduced_order.physics.imperfect_tethers import parse_perturbations
    from system_examples.demo import run_demo
    from system_examples.experiment import (
        DEFAULT_PERTURBATIONS,
        IMPERFECT_EXPERIMENT,
        Experiment,
        design_model,
        imperfect_setup,
    )
    from system_examples.report import results_table

    design = design_from_args(args.preset, args.overrides)  # before anything is built
    out = out_dir(args, "out/demo")
    fmu_dir = check_fmu_dir(args.fmu_dir if args.fmu_dir is not None else out / "fmus",
                            "--fmu-dir" if args.fmu_dir is not None else "--out")
    geometric = bool(args.geometric_nonlinearity)
    try:  # the device's model and its electronics (kept for the run)
        design_model(design, Experiment().steps_per_period, geometric)
    except _SETUP_ERRORS as exc:
        raise UserError(f"{_design_text(args.preset, args.overrides)}: no electronics can be "
                        f"designed for this device ({type(exc).__name__}: {exc})") from None
    if args.no_imperfect and args.perturb:
        raise UserError("--perturb and --no-imperfect exclude each other")
    if design.elastic_rotor and args.perturb:
        raise UserError("--perturb: the imperfect device's rotor is rigid; tether deviations "
                        "cannot be combined with rotor_model=elastic")
    if args.no_imperfect or design.elastic_rotor:
        if not args.no_imperfect:
            print("the imperfect-device run is skipped: its rotor is rigid, this device's is "
                  "elastic", file=sys.stderr)
        perturbations: tuple[str, ...] = ()
    else:
        perturbations = tuple(args.perturb) if args.perturb else tuple(DEFAULT_PERTURBATIONS)
        # bad specs fail before the (long) runs
        if all(d.is_zero() for d in parse_perturbations(perturbations, design)):
            raise UserError("--perturb: the deviations are all zero (use --no-imperfect)")
        try:  # the device and its electronics (kept for the run)
            imperfect_setup(perturbations, IMPERFECT_EXPERIMENT.steps_per_period, design,
                            geometric)
        except _SETUP_ERRORS as exc:
            raise UserError(f"--perturb {' '.join(perturbations)}: no electronics can be "
                            f"designed for this device ({type(exc).__name__}: {exc})") from None
    res = run_demo(out, fmu_dir=fmu_dir, progress=True, perturbations=perturbations,
                   rebuild=args.rebuild, design=design, preset_name=args.preset,
                   overrides=dict(args.overrides), geometric_nonlinearity=geometric)
    if args.json:
        print_json(res, indent=None)
    else:
        print(results_table(res))
        print("\nwrote " + ", ".join(res.files["csv"] + res.files["png"] + [res.files["json"]]))
    return 0 if res.passed else CRITERION_FAILED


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
                        "36000 s (default 1000; about 25 s of wall time per 1000 s); its bias "
                        "instability is read only from a record of 10 times the tau of the "
                        "predicted Allan minimum (5e3 s for the paper device)")
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="folder of the FMUs (default OUT/fmus; built there if missing or built "
                        "from other sources)")
    add_rebuild_argument(p)
    return p


def cmd_noise(args: argparse.Namespace) -> int:
    """``gyro-fmu noise``: the noise budget, predicted and simulated ARW and bias instability;
    the Allan plot."""
    from system_examples.demo import ensure_fmus
    from system_examples.noise_study import noise_study, plot_allan

    out = out_dir(args, "out/noise")
    fmu_dir = check_fmu_dir(args.fmu_dir if args.fmu_dir is not None else out / "fmus",
                            "--fmu-dir" if args.fmu_dir is not None else "--out")
    design = design_from_args(args.preset, args.overrides)
    ensure_fmus(fmu_dir, rebuild=args.rebuild, log=lambda m: print(m, file=sys.stderr))
    study = noise_study(design, fmu_dir, seconds=args.seconds, seed=args.seed,
                        temperature=args.temperature, sensor_seconds=args.sensor_seconds,
                        progress=True, log=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print_json({"preset": args.preset, "overrides": dict(args.overrides), **study.to_dict()})
    else:
        arw, bias = study.arw_deg_rt_h, study.bias_instability_deg_h
        print(f"drive amplitude {study.drive_amplitude_rad:g} rad, T = {study.temperature_K:g} K,"
              f" Q_tilt = {study.Q_tilt:g}")
        print(f"angle random walk [deg/sqrt(h)]: predicted {arw['predicted']:.4g}, carrier-level "
              f"loop {arw['simulated']:.4g} ({study.simulated_s:g} s), GyroSensor.fmu "
              f"{arw['simulated_sensor']:.4g} ({study.sensor_s:g} s)")
        simulated = (f"GyroSensor.fmu {bias['simulated']:.4g}" if bias["simulated"] is not None
                     else f"GyroSensor.fmu none: {bias['simulated_note']}")
        print(f"bias instability [deg/h] (IEEE 952, minimum of the Allan deviation / 0.664): "
              f"predicted {bias['predicted']:.4g} at tau = {study.bias_instability_tau_s:.4g} s; "
              f"{simulated}")
        print("budget (python-control):")
        for item in study.budget:
            extra = (f", bias instability {item['bias_instability_deg_h']:.4g} deg/h"
                     if "bias_instability_deg_h" in item else "")
            print(f"  {item['source']:<18}ARW {item['arw_deg_rt_h']:.4g} deg/sqrt(h){extra}")
    name_written([plot_allan(study, out / "allan.png")])
    return 0
