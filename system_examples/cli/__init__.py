"""The ``gyro-fmu`` command line (SPEC 5).

``gyro-fmu modes | rom | bode | coupled | montecarlo | build | demo``; every command has ``--help``. Bad arguments or a
bad design print one line ``gyro-fmu: error: ...`` and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from reduced_order.physics.design import Design
from reduced_order.physics.presets import PRESETS, preset

__all__ = ["main", "design_from_args"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not usage + traceback
        self.exit(2, f"gyro-fmu: error: {message}\n")


def _design_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="paper", choices=PRESETS,
                   help="named design (default: paper)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a design field in SI units, e.g. --set tether_width=2.0e-6 "
                        "(repeatable)")


def design_from_args(args: argparse.Namespace) -> Design:
    """The preset named by ``--preset`` with the ``--set`` overrides applied (validated)."""
    design = preset(args.preset)
    changes: dict[str, float] = {}
    names = set(Design.field_names()) - {"rotor"}
    for item in args.overrides:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in names:
            raise ValueError(f"--set expects FIELD=VALUE with FIELD one of {', '.join(sorted(names))}; "
                             f"got {item!r}")
        try:
            changes[key] = float(value)
        except ValueError:
            raise ValueError(f"--set {key}: {value!r} is not a number") from None
    return design.replace(**changes) if changes else design


def _cmd_modes(args: argparse.Namespace) -> int:
    from reduced_order.physics.coupling import gyroscopic_coefficients
    from reduced_order.physics.modes import modal_analysis

    design = design_from_args(args)
    analysis = modal_analysis(design)
    c = gyroscopic_coefficients(analysis)
    angular_gain = c["g"] / analysis.first("tilt").modal_mass
    if args.json:
        out = {"preset": args.preset, "design": design.to_dict(),
               "families": {k: [m.to_dict() for m in v] for k, v in analysis.families.items()},
               "coupling": c["g"], "coupling_rigid": c["g_rigid"], "angular_gain": angular_gain}
        print(json.dumps(out, indent=2))
    else:
        print(f"preset {args.preset}: Ro = {design.rotor_outer_radius * 1e6:.2f} um, "
              f"fill factor {design.rotor_fill_factor:.4f}")
        print(f"{'family':<8}{'mode':>5}{'frequency [Hz]':>18}{'modal mass':>16}{'modal stiffness':>18}")
        for name, modes in analysis.families.items():
            unit_m, unit_k = ("kg m^2", "N m/rad") if name != "bounce" else ("kg", "N/m")
            for m in modes:
                print(f"{name:<8}{m.index:>5}{m.frequency_hz:>18.6g}{m.modal_mass:>16.5g}"
                      f"{m.modal_stiffness:>18.5g}   [{unit_m}, {unit_k}]")
        print(f"coupling g = {c['g']:.6g} kg m^2 (rigid rotor J1+J2-J3 = {c['g_rigid']:.6g}, "
              f"ratio {c['g_ratio']:.5f}); angular gain g/M_T = {angular_gain:.5f}")
    if args.plot:
        from reduced_order.analysis.plots import plot_mode_shapes

        for path in plot_mode_shapes(analysis, args.plot):
            print(f"wrote {path}", file=sys.stderr)
    return 0


def _cmd_rom(args: argparse.Namespace) -> int:
    from system_examples.cli.rom_commands import cmd_rom

    return cmd_rom(args)


def _cmd_bode(args: argparse.Namespace) -> int:
    from system_examples.cli.rom_commands import cmd_bode

    return cmd_bode(args)


def _cmd_coupled(args: argparse.Namespace) -> int:
    from system_examples.cli.coupled_commands import cmd_coupled

    return cmd_coupled(args)


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from reduced_order.studies.montecarlo import cmd_montecarlo

    return cmd_montecarlo(args)


def _cmd_build(args: argparse.Namespace) -> int:
    from fmu_src.build import build_all

    for path in build_all(args.out):
        print(path)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from system_examples.demo import run_demo_cli

    return run_demo_cli(args)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gyro-fmu", description="Dual-axis MEMS gyroscope: modal analysis, "
                "reduced-order models and FMI 2.0 co-simulation units.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    m = sub.add_parser("modes", help="natural frequencies, modal masses and mode shapes",
                       description="First three drive, tilt and bounce modes of a design.")
    _design_option(m)
    m.add_argument("--json", action="store_true", help="print JSON (SPEC 5 schema)")
    m.add_argument("--plot", metavar="DIR", help="write mode-shape PNGs (paper Figs. 2-4) to DIR")
    m.set_defaults(func=_cmd_modes)

    r = sub.add_parser("rom", help="reduced-order state-space model and its analysis",
                       description="LTI model at a constant rate: poles, coupling, scale factor.")
    _design_option(r)
    r.add_argument("--rate", default="0,0,0", metavar="W1,W2,W3",
                   help="die rate about E1,E2,E3 [rad/s] (default 0,0,0)")
    r.add_argument("--json", action="store_true", help="print JSON")
    r.set_defaults(func=_cmd_rom)

    b = sub.add_parser("bode", help="Bode plots of the drive and sense paths",
                       description="PNG Bode plots of the drive and sense paths.")
    _design_option(b)
    b.add_argument("--out", default="out/bode", metavar="DIR", help="output folder")
    b.set_defaults(func=_cmd_bode)

    from system_examples.cli.coupled_commands import add_coupled_arguments

    c = sub.add_parser("coupled", help="coupled modes of an imperfect device",
                       description="First coupled modes of a device with tether deviations: "
                                   "tilt split, principal axes, quadrature, cross-axis.")
    add_coupled_arguments(c)
    c.set_defaults(func=_cmd_coupled)

    from reduced_order.studies.montecarlo import add_montecarlo_arguments

    mc = sub.add_parser("montecarlo", help="Monte Carlo over fabrication tolerances",
                        description="Distributions of tilt split, quadrature and cross-axis "
                                    "sensitivity over tether tolerances (vectorised), with "
                                    "histograms.")
    add_montecarlo_arguments(mc)
    mc.set_defaults(func=_cmd_montecarlo)

    f = sub.add_parser("build", help="build MemsGyro.fmu and the electronics FMUs",
                       description="Build MemsGyro.fmu, DriveElectronics.fmu, SenseElectronics.fmu.")
    f.add_argument("--out", default="out/fmus", metavar="DIR", help="output folder")
    f.set_defaults(func=_cmd_build)

    d = sub.add_parser("demo", help="the main job: build the FMUs, run the closed loop, report",
                       description="Build the FMUs if needed, run the closed-loop fmpy "
                                   "co-simulation, print the results and write the plots.")
    d.add_argument("--out", default="out/demo", metavar="DIR", help="output folder")
    d.add_argument("--json", action="store_true", help="print the results as one JSON object")
    d.add_argument("--perturb", nargs="+", action="extend", default=None, metavar="SPEC",
                   help="tether deviations of the imperfect-device run, e.g. tether1.width=-0.5%% "
                        "tether2.angle=0.3deg tether3.skew=0.005deg (grammar of 'gyro-fmu "
                        "coupled'; default: the demo's set)")
    d.add_argument("--no-imperfect", action="store_true",
                   help="skip the imperfect-device run")
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gyro-fmu`` console script; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a bad argument (2, message already printed)
        return int(exc.code or 0)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:
        print(f"gyro-fmu: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
