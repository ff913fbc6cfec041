"""The ``gyro-fmu`` command line.

``gyro-fmu fields | modes | rom | bode | coupled | backbone | modematch | temperature |
calibrate | montecarlo | build | noise | demo``, and ``gyro-fmu --version``; every command has
``--help`` and ``--json``. The
shared options (``--preset``, ``--set FIELD=VALUE``, ``--json``, ``--out DIR``) are defined once
in :mod:`system_examples.cli.options`; ``--json`` output is strict
JSON (:mod:`system_examples.cli.output`).

Exit status (:data:`system_examples.cli.options.EXIT_STATUS`): 0 success, 1 a criterion failed
(``demo``), 2 a bad argument or a design the solvers cannot handle (one line
``gyro-fmu: error: <message>`` on stderr, never a traceback), 3 an internal error (a bug: one
line, the traceback with ``GYRO_FMU_DEBUG=1``), 130 Ctrl-C (one line ``gyro-fmu: interrupted``),
141 stdout closed early (``gyro-fmu modes | head -1``).

:func:`run` is the process's entry point (``python -m system_examples.cli``): :func:`main`, then
the exit handlers under the same Ctrl-C handling, then the process leaves at once, so that a
Ctrl-C up to its very end gives 130.
"""

from __future__ import annotations

import argparse
import atexit
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from typing import NoReturn

import numpy as np

from reduced_order.version import __version__

from .backbone_commands import add_backbone_arguments, cmd_backbone
from .calibration_commands import add_calibration_arguments, cmd_calibrate
from .commands import (
    add_build_arguments,
    add_demo_arguments,
    add_montecarlo_arguments,
    add_noise_arguments,
    cmd_build,
    cmd_demo,
    cmd_fields,
    cmd_modes,
    cmd_montecarlo,
    cmd_noise,
)
from .coupled_commands import add_coupled_arguments, cmd_coupled
from .mode_matching_commands import add_mode_matching_arguments, cmd_modematch
from .options import (
    BROKEN_PIPE,
    DESIGN,
    EXIT_STATUS,
    INTERNAL_ERROR,
    INTERRUPTED,
    JSON,
    OUT,
    USAGE_ERROR,
    add_plot_out_argument,
)
from .rom_commands import add_rate_argument, cmd_bode, cmd_rom
from .temperature_commands import add_temperature_arguments, cmd_temperature

__all__ = ["main", "run", "build_parser"]

PROG = "gyro-fmu"
#: errors of a run on a design inside the bounds that the solvers cannot handle (exit 2)
SOLVER_ERRORS = (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError, OSError,
                 MemoryError)


#: environment variable that lets an internal error (a bug, exit status 3) show its traceback
DEBUG_VARIABLE = "GYRO_FMU_DEBUG"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not usage + traceback
        raise _UsageError(message)


class _UsageError(Exception):
    pass


class _LineTracker:
    """stderr, remembering whether the last character written ended a line (progress bars
    redraw with ``\\r``), so that an error message starts on a fresh line."""

    def __init__(self, stream) -> None:
        self._stream = stream
        self.at_line_start = True

    def write(self, text: str) -> int:
        if text:
            self.at_line_start = text.endswith("\n")
        return self._stream.write(text)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def build_parser() -> argparse.ArgumentParser:
    """The ``gyro-fmu`` argument parser."""
    p = _Parser(prog=PROG, description="Dual-axis MEMS gyroscope: modal analysis, "
                "reduced-order models and FMI 2.0 co-simulation units.",
                epilog="exit status: " + "; ".join(f"{k} {v}" for k, v in EXIT_STATUS.items()))
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def command(name: str, parents: list, func, help: str, description: str):
        c = sub.add_parser(name, parents=parents, help=help, description=description)
        c.set_defaults(func=func)
        return c

    command("fields", [JSON], cmd_fields, "the design fields of --set: units, ranges, defaults",
            "Every design field that --set FIELD=VALUE (and the FMUs' device parameters) take: "
            "its SI unit, its range (both ends included), its value in each preset and what it "
            "is.")
    m = command("modes", [DESIGN, JSON], cmd_modes,
                "natural frequencies, modal masses and mode shapes",
                "First three drive, tilt and bounce modes of a design.")
    add_plot_out_argument(m, "the mode-shape PNGs (paper Figs. 2-4)")

    add_rate_argument(command("rom", [DESIGN, JSON], cmd_rom,
                              "reduced-order state-space model and its analysis",
                              "LTI model at a constant rate: poles, coupling, scale factor."))
    add_rate_argument(command("bode", [DESIGN, JSON, OUT], cmd_bode,
                              "Bode plots of the drive and sense paths",
                              "PNG Bode plots of the drive and sense paths into --out "
                              "(default out/bode)."))
    add_coupled_arguments(command("coupled", [DESIGN, JSON], cmd_coupled,
                                  "coupled modes of an imperfect device",
                                  "First coupled modes of a device with tether deviations: "
                                  "tilt split, principal axes, quadrature, cross-axis."))
    add_backbone_arguments(command("backbone", [DESIGN, JSON], cmd_backbone,
                                   "drive backbone and tilt/bounce stiffening (geometric "
                                   "nonlinearity)",
                                   "Large-deflection tethers (membrane stretching with bending, "
                                   "both ends held axially): the drive cubic stiffness, the "
                                   "backbone f_D(a), the drive-induced tilt and bounce "
                                   "stiffening, a_1% and the default drive amplitude, checked "
                                   "against a corotational FE."))
    add_temperature_arguments(command("temperature", [DESIGN, JSON], cmd_temperature,
                                      "the sensor over temperature: frequencies, scale "
                                      "factor, bias and quadrature drift",
                                      "The device's material over temperature (Young's "
                                      "modulus, thermal expansion, Q) with the electronics "
                                      "calibrated at the reference temperature: the drive, "
                                      "tilt and bounce frequencies and their TCF, the split, "
                                      "the open-loop and force-rebalance scale-factor drift "
                                      "against their closed forms, bias and quadrature; "
                                      "temperature.png into --out."))
    add_calibration_arguments(command("calibrate", [DESIGN, JSON], cmd_calibrate,
                                      "the model calibrated to the measured drive, tilt and "
                                      "bounce frequencies: rigid against elastic rotor",
                                      "Fits over-etch, electrode bias and the elastic rotor's "
                                      "plate bending factor to the measured first drive, "
                                      "tilt and bounce frequencies, one row per choice of "
                                      "rotor model, parameters and fitted families: the model "
                                      "against the measurement per family, the residuals, "
                                      "their rms, the fitted values and whether they are "
                                      "physical. --set rotor_model is set per row; "
                                      "--set rotor_bending_factor fixes beta of the rows "
                                      "that do not fit it (0: the fill factor)."))
    add_mode_matching_arguments(command("modematch", [DESIGN, JSON], cmd_modematch,
                                        "mode matching: electrostatic tilt tuning and its "
                                        "bias loop",
                                        "A common DC bias on the quadrant electrodes softens "
                                        "the tilt towards the drive: the bias per target split "
                                        "(checked by the coupled six-dof solve), the open-loop "
                                        "scale factor and rate bandwidth against the untuned "
                                        "device, and a bias loop on V^2 (python-control "
                                        "margins, simulated acquisition and drift rejection)."))
    add_montecarlo_arguments(command("montecarlo", [DESIGN, JSON, OUT], cmd_montecarlo,
                                     "Monte Carlo and yield over fabrication tolerances",
                                     "Modal (tilt split, quadrature, cross-axis) or sensor-level "
                                     "(each device's GyroSensor model: scale factor per axis, "
                                     "bias, quadrature, ARW) Monte Carlo over tether tolerances, "
                                     "in-process or on dask.distributed, results streamed to "
                                     "disk; yield against limits with its confidence interval; "
                                     "histograms into --out."))
    add_build_arguments(command("build", [DESIGN, JSON, OUT], cmd_build, "build MemsGyro.fmu, "
                                "the electronics FMUs and GyroSensor.fmu",
                                "Build MemsGyro.fmu, DriveElectronics.fmu, SenseElectronics.fmu "
                                "and GyroSensor.fmu (the baseband sensor for system simulators) "
                                "into --out (default out/fmus): Python FMUs that take the design "
                                "as parameters, or with --native one device's FMUs with their "
                                "steps in C and no Python at run time (default out/native-fmus)."
                                ))
    add_noise_arguments(command("noise", [DESIGN, JSON, OUT], cmd_noise,
                                "rate noise: the budget, ARW and bias instability",
                                "The noise budget of the sensor (thermomechanical, pickoff, "
                                "flicker, quantisation; python-control) against the Allan "
                                "deviation of the carrier-level loop (short tau) and of "
                                "GyroSensor.fmu (long tau); allan.png into --out (default "
                                "out/noise)."))
    add_demo_arguments(command("demo", [DESIGN, JSON, OUT], cmd_demo,
                               "the main job: build the FMUs, run the closed loop, report",
                               "Build the FMUs if needed, run the closed-loop fmpy "
                               "co-simulation, print the results and write the plots and "
                               "results.json into --out (default out/demo)."))
    return p


def _fail(stderr: _LineTracker, message: str) -> None:
    if not stderr.at_line_start:
        stderr.write("\n")
    text = " ".join(str(message).split()) or "unknown error"
    stderr.write(f"{PROG}: {text}\n")
    stderr.flush()


def _quiet_broken_pipe() -> int:
    # Python docs (signal, "Note on SIGPIPE"): point stdout at devnull so that the interpreter's
    # final flush does not raise again
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout without a file descriptor (tests)
        pass
    return BROKEN_PIPE


class _CtrlC:
    """SIGINT raises KeyboardInterrupt as usual and is remembered: an FMU interrupted inside its
    own Python code (e.g. while instantiating) reports a failure, not KeyboardInterrupt, and that
    failure is then the interruption (exit 130), not an internal error."""

    def __init__(self) -> None:
        self.received = False
        self._previous = None

    def __enter__(self) -> _CtrlC:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: object) -> None:
        self.received = True
        raise KeyboardInterrupt

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gyro-fmu`` console script; returns the exit status."""
    stderr = _LineTracker(sys.stderr)
    saved = sys.stderr
    sys.stderr = stderr
    ctrl_c = _CtrlC()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                args = build_parser().parse_args(argv)
            except _UsageError as exc:
                _fail(stderr, f"error: {exc}")
                return USAGE_ERROR
            except SystemExit as exc:  # --help, --version
                return int(exc.code or 0)
            try:
                with ctrl_c:
                    status = int(args.func(args) or 0)
                sys.stdout.flush()
            except BrokenPipeError:
                return _quiet_broken_pipe()
            except KeyboardInterrupt:
                _fail(stderr, "interrupted")
                return INTERRUPTED
            except Exception as exc:
                if ctrl_c.received:  # the failure of an FMU interrupted in its own code
                    _fail(stderr, "interrupted")
                    return INTERRUPTED
                if isinstance(exc, SOLVER_ERRORS):
                    _fail(stderr, f"error: {exc}")
                    return USAGE_ERROR
                # a bug: one line, the traceback only on request
                if os.environ.get(DEBUG_VARIABLE):
                    raise
                _fail(stderr, f"error: internal error ({type(exc).__name__}: {exc}); "
                              f"{DEBUG_VARIABLE}=1 shows the traceback")
                return INTERNAL_ERROR
        # numerical warnings of a successful run, one line each (after the output)
        for w in {f"{w.category.__name__}: {w.message}" for w in caught}:
            _fail(stderr, f"warning: {w}")
        return status
    except KeyboardInterrupt:  # during the parse or the warnings
        _fail(stderr, "interrupted")
        return INTERRUPTED
    finally:
        sys.stderr = saved


def _flush_std_streams() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # closed, gone, or None
            pass


def run(argv: Sequence[str] | None = None) -> NoReturn:
    """Run :func:`main`, then the exit handlers, and end the process with the status.

    The exit handlers (:mod:`atexit`: dask closing a cluster that an interruption left open,
    multiprocessing ending its children and releasing their semaphores) run here with SIGINT
    caught, and then the process leaves by :func:`os._exit`. CPython's own teardown, which would
    follow, restores SIGINT's default action first: a Ctrl-C there (a second or so after a
    LocalCluster's study) would end the process by the signal (status -2, no message). Run with
    ``-m``, CPython (3.11-3.13) would also end an interrupted process by SIGINT, whatever its
    status, once a KeyboardInterrupt has left code that exec() or eval() ran from a string
    (dataclass, namedtuple and scipy.stats methods are made that way at import).

    A Ctrl-C during the exit handlers makes the status 130 (one line ``gyro-fmu: interrupted``);
    a second one, or one after an interrupted command, leaves at once.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).
    """
    status = main(argv)
    told = status == INTERRUPTED

    def interrupted(signum: int, frame: object) -> None:
        nonlocal status, told
        if not told:
            _fail(_LineTracker(sys.stderr), "interrupted")
            told = True
        if status == INTERRUPTED:  # interrupted before: leave now
            _flush_std_streams()
            os._exit(INTERRUPTED)
        status = INTERRUPTED

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, interrupted)
    _flush_std_streams()
    atexit._run_exitfuncs()  # the handlers CPython's exit would run
    _flush_std_streams()
    os._exit(status)


if __name__ == "__main__":
    run()
