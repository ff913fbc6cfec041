"""Closed-loop co-simulation of the gyroscope with its drive and sense electronics.

Three units are coupled by a fixed-step Jacobi master (:class:`ClosedLoop`):

* the plant, ``MemsGyro.fmu`` (:class:`FmuUnit`) or the same exact ZOH stepper in-process
  (:class:`PythonPlant`);
* the drive electronics, ``DriveElectronics.fmu`` or :class:`PythonElectronics` around
  :class:`reduced_order.models.electronics.DriveElectronics`;
* the sense electronics, ``SenseElectronics.fmu`` or :class:`PythonElectronics` around
  :class:`reduced_order.models.electronics.SenseElectronics`.

Connections (:data:`CONNECTIONS`)::

    rate table -> plant.rate_1..3
    drive.torque_1 -> plant.torque_1        sense.torque_2/3 -> plant.torque_2/3
    plant.theta_1 -> drive.theta_1
    plant.theta_2/3, drive.ref_cos/ref_sin/f_est -> sense

At each communication point ``t_k`` the master reads every unit's outputs (their values at
``t_k``), sets every input from them and the rate table, then calls ``doStep(t_k, h)`` on every
unit (Jacobi: no unit sees another's output of the same step). The FMUs are driven through
fmpy's :class:`fmpy.fmi2.FMU2Slave` with preallocated ctypes buffers.

:func:`run_closed_loop` runs one experiment and :func:`analyse` turns its record into the figures
the issue asks for (lock, settling, scale factor, cross-axis, bias, bandwidth), next to the
python-control predictions of :mod:`reduced_order.analysis.loops`.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import operator
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.models.electronics import (
    DRIVE_OUTPUTS,
    SENSE_OUTPUTS,
    DriveElectronics,
    SenseElectronics,
)
from reduced_order.models.modal_model import STATE_NAMES
from reduced_order.signals import (
    DRIVE_ELECTRONICS_INPUTS,
    MECHANICAL_INPUTS,
    MEMS_GYRO_OUTPUTS,
    RATES,
    SENSE_ELECTRONICS_INPUTS,
    names,
)

from .profiles import RateProfile

__all__ = [
    "PLANT_INPUTS", "PLANT_OUTPUTS", "DRIVE_INPUTS", "SENSE_INPUTS", "CONNECTIONS",
    "Unit", "PythonPlant", "PythonElectronics", "FmuUnit", "ClosedLoop", "SimResult", "Progress",
    "true_amplitude", "settling_time", "step_frequency_response", "step_bandwidth",
    "sine_response", "LoopAnalysis", "analyse",
]

#: the MemsGyro inputs and outputs the loop uses (rates, drive and rebalance torques; pickoffs)
PLANT_INPUTS = names(RATES + MECHANICAL_INPUTS[:3])
PLANT_OUTPUTS = names(MEMS_GYRO_OUTPUTS[:6])
DRIVE_INPUTS = names(DRIVE_ELECTRONICS_INPUTS)
SENSE_INPUTS = names(SENSE_ELECTRONICS_INPUTS)
#: the units of the loop in the order of a recorded row; "table" is the rate table (its outputs
#: are the rates)
UNITS = ("table", "plant", "drive", "sense")
#: (source unit, output) -> (destination unit, input): every input of every unit is fed by one
#: output, wired by name as :func:`control.interconnect` does
CONNECTIONS = (
    *((("table", r), ("plant", r)) for r in names(RATES)),
    (("drive", "torque_1"), ("plant", "torque_1")),
    (("sense", "torque_2"), ("plant", "torque_2")),
    (("sense", "torque_3"), ("plant", "torque_3")),
    (("plant", "theta_1"), ("drive", "theta_1")),
    (("plant", "theta_2"), ("sense", "theta_2")),
    (("plant", "theta_3"), ("sense", "theta_3")),
    (("drive", "ref_cos"), ("sense", "ref_cos")),
    (("drive", "ref_sin"), ("sense", "ref_sin")),
    (("drive", "f_est"), ("sense", "f_est")),
)


def _row_getter(positions: Sequence[int]) -> Callable[[Sequence[float]], tuple[float, ...]]:
    """A fast ``row -> tuple(row[i] for i in positions)``."""
    if len(positions) == 1:
        i = positions[0]
        return lambda row: (row[i],)
    return operator.itemgetter(*positions)


# --------------------------------------------------------------------------- units
class Unit:
    """What the master steps: named inputs and outputs, set, step, get, close.

    Attributes
    ----------
    inputs, outputs : tuple of str
        Signal names, in the order of :meth:`set_inputs` and :meth:`get_outputs`.
    """

    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    def set_inputs(self, values: Sequence[float]) -> None:
        """Hold ``values`` (ordered as :attr:`inputs`, SI units) over the next step.

        Parameters
        ----------
        values : sequence of float
            One value per input.
        """
        raise NotImplementedError

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h``.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step [s].
        """
        raise NotImplementedError

    def get_outputs(self) -> list[float]:
        """The outputs at the current communication point, ordered as :attr:`outputs`."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the unit (an FMU instance is terminated and freed); idempotent."""


class PythonPlant(Unit):
    """The reduced-order model stepped exactly in-process (the MemsGyro FMU's integrator).

    Parameters
    ----------
    model : reduced_order.ModalModel
        The reduced model (symmetric or imperfect device).
    """

    inputs = PLANT_INPUTS
    outputs = PLANT_OUTPUTS
    _OUTPUT_STATES = [STATE_NAMES.index(n) for n in PLANT_OUTPUTS]

    def __init__(self, model) -> None:
        from reduced_order.models.stepper import ExactStepper

        self.model = model
        coupled = model.is_coupled
        # the MemsGyro FMU's f_drive: the coupled drive frequency of an imperfect device
        self.f_drive = float(model.coupled_frequencies_hz()[0] if coupled
                             else model.natural_frequencies_hz[0])
        self._stepper = ExactStepper(model)
        self._x = np.zeros(8)
        self._u = np.zeros(5)
        self._rates = (0.0, 0.0, 0.0)

    def set_inputs(self, values: Sequence[float]) -> None:
        self._rates = (values[0], values[1], values[2])
        self._u[0] = values[3]
        self._u[1] = values[4]
        self._u[2] = values[5]

    def do_step(self, t: float, h: float) -> None:
        self._x = self._stepper.step(self._x, h, self._rates, self._u)

    def get_outputs(self) -> list[float]:
        return self._x[self._OUTPUT_STATES].tolist()


class PythonElectronics(Unit):
    """The discrete-time drive or sense electronics run in-process as a unit.

    Parameters
    ----------
    electronics : DriveElectronics or SenseElectronics
        The algorithm (:mod:`reduced_order.models.electronics`).
    """

    def __init__(self, electronics: DriveElectronics | SenseElectronics) -> None:
        self.electronics = electronics
        if isinstance(electronics, DriveElectronics):
            self.inputs, self.outputs = DRIVE_INPUTS, DRIVE_OUTPUTS
        else:
            self.inputs, self.outputs = SENSE_INPUTS, SENSE_OUTPUTS
        self._u: Sequence[float] = (0.0,) * len(self.inputs)
        self._step = electronics.step

    def set_inputs(self, values: Sequence[float]) -> None:
        self._u = values

    def do_step(self, t: float, h: float) -> None:
        self._step(h, *self._u)

    def get_outputs(self) -> list[float]:
        return self.electronics.outputs.tolist()


_EXTRACTED: dict[tuple[str, int, int], str] = {}


def _extracted(path: Path) -> str:
    """Extract an FMU once per process and reuse the folder (removed at exit).

    pythonfmu 0.7.0 FMUs crash the process (segfault in ``fmi2Instantiate``) when an FMU is
    instantiated after an earlier extraction of it was deleted, so extracted folders live as
    long as the process.
    """
    import atexit
    import shutil

    from fmpy import extract

    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    d = _EXTRACTED.get(key)
    if d is None or not Path(d).is_dir():
        d = _EXTRACTED[key] = extract(str(path))
        atexit.register(shutil.rmtree, d, True)
    return d


class FmuUnit(Unit):
    """An FMI 2.0 co-simulation FMU driven through fmpy's ``FMU2Slave``.

    Parameters
    ----------
    path : path
        The ``.fmu`` file.
    inputs, outputs : sequence of str
        The variables the master sets / reads each step, in that order.
    parameters : mapping, optional
        Start values to set before initialisation ``{name: value}``.
    instance_name : str, optional
    unzip_dir : path, optional
        An extracted copy of the FMU to use (default: extracted once per process into a
        temporary folder that is removed at exit, see :func:`_extracted`).
    """

    def __init__(self, path: str | os.PathLike, inputs: Sequence[str], outputs: Sequence[str],
                 parameters: Mapping[str, float] | None = None, instance_name: str | None = None,
                 unzip_dir: str | os.PathLike | None = None) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        missing = [n for n in (*inputs, *outputs, *(parameters or {})) if n not in self.vr]
        if missing:
            raise ValueError(f"{self.path.name} has no variable(s) {missing}")
        self.unzip_dir = str(unzip_dir) if unzip_dir is not None else _extracted(self.path)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name or self.path.stem)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self._in_vr = (fmi2ValueReference * len(inputs))(*(self.vr[n] for n in inputs))
        self._in_val = (fmi2Real * len(inputs))()
        self._out_vr = (fmi2ValueReference * len(outputs))(*(self.vr[n] for n in outputs))
        self._out_val = (fmi2Real * len(outputs))()
        self._n_in, self._n_out = len(inputs), len(outputs)
        fmu = self.fmu
        fmu.instantiate(loggingOn=False)
        self._alive = True
        try:
            fmu.setupExperiment(startTime=0.0)
            if parameters:
                names = list(parameters)
                fmu.setReal([self.vr[n] for n in names], [float(parameters[n]) for n in names])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        except Exception as exc:
            self._alive = False
            try:
                fmu.freeInstance()
            except Exception:  # pragma: no cover - best effort
                pass
            raise RuntimeError(f"{self.path.name}: initialisation failed ({exc})") from exc
        self._comp = fmu.component
        self._set = fmu.fmi2SetReal
        self._get = fmu.fmi2GetReal
        self._do = fmu.fmi2DoStep

    def get(self, names: Sequence[str]) -> list[float]:
        """Current values of any variables (parameters, calculated parameters, outputs).

        Parameters
        ----------
        names : sequence of str
            FMU variable names.
        """
        return self.fmu.getReal([self.vr[n] for n in names])

    def set_inputs(self, values: Sequence[float]) -> None:
        self._in_val[:] = values
        self._set(self._comp, self._in_vr, self._n_in, self._in_val)

    def do_step(self, t: float, h: float) -> None:
        self._do(self._comp, t, h, 1)

    def get_outputs(self) -> list[float]:
        self._get(self._comp, self._out_vr, self._n_out, self._out_val)
        return self._out_val[:]

    def close(self) -> None:
        """Terminate and free the instance (the extracted folder stays, see :func:`_extracted`)."""
        if self._alive:
            self._alive = False
            try:
                self.fmu.terminate()
            finally:
                self.fmu.freeInstance()


# --------------------------------------------------------------------------- master
class Progress:
    """A plain-text progress bar on stderr (no dependency).

    On a terminal the bar is redrawn in place about 100 times; otherwise one line is written
    every 10 %.

    Parameters
    ----------
    total : int
        Number of steps of the run.
    label : str
        Text before the bar.
    stream : file, optional
        Where to write (default: stderr).
    width : int
        Bar width [characters].
    """

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self._last = -1
        self.t0 = time.perf_counter()

    def __call__(self, k: int, t_sim: float) -> None:
        frac = min(k / self.total, 1.0)
        pct = int(100 * frac)
        if not self.tty and pct // 10 == self._last // 10 and k < self.total:
            return
        if pct == self._last and k < self.total:
            return
        self._last = pct
        n = int(round(frac * self.width))
        wall = time.perf_counter() - self.t0
        line = (f"{self.label} [{'#' * n}{'.' * (self.width - n)}] {100 * frac:5.1f}% "
                f"t = {1e3 * t_sim:7.2f} ms  wall {wall:6.1f} s")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if k >= self.total else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


@dataclass
class SimResult:
    """Time series of one closed-loop run.

    Attributes
    ----------
    time : ndarray
        Communication points [s].
    data : dict of ndarray
        Every exchanged signal by name (rates, plant, drive and sense outputs).
    step : float
        Communication step [s].
    wall_time : float
        Wall-clock time of the stepping loop [s].
    meta : dict
        Run description (mode, f_drive, parameters, ...).
    """

    time: np.ndarray
    data: dict[str, np.ndarray]
    step: float
    wall_time: float
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def speed(self) -> float:
        """Simulated seconds per wall-clock second."""
        return (float(self.time[-1] - self.time[0]) / self.wall_time if self.wall_time > 0
                else math.inf)

    def to_csv(self, path: str | os.PathLike, every: int = 1,
               columns: Sequence[str] | None = None) -> Path:
        """Write the time series (every ``every``-th point) as CSV with a unit-less header.

        Parameters
        ----------
        path : str or Path
            The CSV file.
        every : int
            Keep every ``every``-th communication point.
        columns : sequence of str, optional
            Signals to write (default: all).
        """
        path = Path(path)
        cols = list(columns) if columns is not None else list(self.data)
        sel = slice(None, None, max(int(every), 1))
        table = np.column_stack([self.time[sel]] + [self.data[c][sel] for c in cols])
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["time"] + cols)
            for row in table:
                w.writerow([repr(float(v)) for v in row])
        return path


class ClosedLoop:
    """Fixed-step Jacobi master over plant, drive and sense units (see the module docstring).

    Parameters
    ----------
    plant, drive, sense : unit
        Objects with ``inputs``, ``outputs``, ``set_inputs(values)``, ``do_step(t, h)``,
        ``get_outputs()`` (:class:`FmuUnit`, :class:`PythonPlant`, :class:`PythonElectronics`).
    profile : RateProfile
        The rate table.
    step : float
        Communication step [s].
    """

    def __init__(self, plant, drive, sense, profile: RateProfile, step: float) -> None:
        if not (step > 0 and math.isfinite(step)):
            raise ValueError(f"communication step must be > 0, got {step!r}")
        self.plant, self.drive, self.sense = plant, drive, sense
        self.profile = profile
        self.step = float(step)
        outputs = {"table": names(RATES), "plant": tuple(plant.outputs),
                   "drive": tuple(drive.outputs), "sense": tuple(sense.outputs)}
        self.columns = [name for u in UNITS for name in outputs[u]]
        if len(set(self.columns)) != len(self.columns):
            raise ValueError(f"signal names are not unique: {self.columns}")
        # position in a recorded row of each unit's output
        offset = dict(zip(UNITS, np.cumsum([0] + [len(outputs[u]) for u in UNITS])))
        source = {dst: src for src, dst in CONNECTIONS}
        self._inputs_from_row = {}
        for role, unit in (("plant", plant), ("drive", drive), ("sense", sense)):
            positions = []
            for name in unit.inputs:
                if (role, name) not in source:
                    raise ValueError(f"{role} input {name!r} is not connected (CONNECTIONS)")
                src_unit, src_name = source[(role, name)]
                if src_name not in outputs[src_unit]:
                    raise ValueError(f"{role} input {name!r} needs {src_unit} output "
                                     f"{src_name!r}, which it does not have")
                positions.append(int(offset[src_unit]) + outputs[src_unit].index(src_name))
            self._inputs_from_row[role] = _row_getter(positions)

    def run(self, t_end: float, progress: Callable[[int, float], None] | bool | None = None,
            label: str = "") -> SimResult:
        """Simulate from 0 to ``t_end`` [s]; record every communication point.

        Parameters
        ----------
        t_end : float
            End time [s] (rounded to a whole number of steps).
        progress : callable or bool, optional
            ``progress(k, t)`` called about 100 times; ``True`` for a :class:`Progress` bar.
        label : str
            Label of the progress bar.
        """
        h = self.step
        n = int(round(t_end / h))
        if n < 1:
            raise ValueError(f"t_end={t_end!r} is shorter than one step")
        if progress is True:
            progress = Progress(n, label)
        every = max(n // 100, 1)
        plant, drive, sense = self.plant, self.drive, self.sense
        to_plant, to_drive, to_sense = (self._inputs_from_row[u] for u in ("plant", "drive",
                                                                           "sense"))
        rates = self.profile.rates
        rec = np.empty((n + 1, len(self.columns)))
        p_set, p_step, p_get = plant.set_inputs, plant.do_step, plant.get_outputs
        d_set, d_step, d_get = drive.set_inputs, drive.do_step, drive.get_outputs
        s_set, s_step, s_get = sense.set_inputs, sense.do_step, sense.get_outputs
        # Ctrl-C (SIGINT) while stepping: the handler only records it, and the loop stops
        # between two communication steps with KeyboardInterrupt, so that no FMU is interrupted
        # inside doStep (pythonfmu slaves run Python code on this interpreter) and the caller's
        # ``finally`` frees the units in a consistent state.
        interrupted: list[int] = []
        installed = threading.current_thread() is threading.main_thread()
        if installed:
            previous = signal.signal(signal.SIGINT,
                                     lambda signum, frame: interrupted.append(signum))
        t0 = time.perf_counter()
        try:
            for k in range(n + 1):
                t = k * h
                yp = p_get()
                yd = d_get()
                ys = s_get()
                r = rates(t)
                row = (*r, *yp, *yd, *ys)
                rec[k] = row
                if k == n:
                    break
                if interrupted:
                    raise KeyboardInterrupt(f"interrupted at t = {t!r} s (step {k} of {n})")
                p_set(to_plant(row))
                d_set(to_drive(row))
                s_set(to_sense(row))
                p_step(t, h)
                d_step(t, h)
                s_step(t, h)
                if progress and k % every == 0:
                    progress(k, t)
        finally:
            if installed:
                signal.signal(signal.SIGINT, signal.default_int_handler if previous is None
                              else previous)
        if interrupted:  # arrived during the last step
            raise KeyboardInterrupt(f"interrupted at t = {n * h!r} s (end of the run)")
        wall = time.perf_counter() - t0
        if progress:
            progress(n, n * h)
        data = {c: rec[:, j].copy() for j, c in enumerate(self.columns)}
        return SimResult(np.arange(n + 1) * h, data, h, wall)


# --------------------------------------------------------------------------- analysis
def true_amplitude(result: SimResult, f_drive: float) -> np.ndarray:
    """Drive amplitude from the plant state, ``hypot(theta_1, theta_1_dot / w_D)`` [rad].

    Parameters
    ----------
    result : SimResult
        A run with ``theta_1`` and ``theta_1_dot``.
    f_drive : float
        Drive frequency [Hz].
    """
    return np.hypot(result["theta_1"], result["theta_1_dot"] / (2.0 * math.pi * f_drive))


def settling_time(t: np.ndarray, y: np.ndarray, target: float, tol: float = 0.01,
                  t_max: float | None = None) -> float:
    """First time after which ``|y / target - 1| <= tol`` up to ``t_max`` [s] (nan if never).

    Parameters
    ----------
    t, y : ndarray
        Time [s] and signal.
    target : float
        Final value (same unit as ``y``).
    tol : float
        Relative band [1].
    t_max : float, optional
        End of the window [s].
    """
    sel = np.ones_like(t, dtype=bool) if t_max is None else (t < t_max)
    tt, yy = t[sel], y[sel]
    out = np.abs(yy / target - 1.0) > tol
    if not out.any():
        return float(tt[0])
    last = int(np.nonzero(out)[0][-1])
    if last + 1 >= len(tt):
        return math.nan
    # interpolate the crossing of the band edge between the last outside and first inside point
    e0, e1 = abs(yy[last] / target - 1.0) - tol, abs(yy[last + 1] / target - 1.0) - tol
    frac = e0 / (e0 - e1) if e0 != e1 else 1.0
    return float(tt[last] + frac * (tt[last + 1] - tt[last]))


def step_frequency_response(t: np.ndarray, y: np.ndarray, amplitude: float
                            ) -> Callable[[np.ndarray], np.ndarray]:
    """Frequency response from a step response: ``H(f) = sum_n dy_n / A exp(-j 2 pi f t_n)``.

    ``dy_n`` are the increments of the sampled step response (the impulse response times the
    step), ``t`` relative to the step; exact for a record that has settled at its end.

    Parameters
    ----------
    t, y : ndarray
        Time [s] (from the step on) and the sampled step response.
    amplitude : float
        Size of the input step (unit of the input).

    Returns
    -------
    callable
        ``H(f)`` for frequencies ``f`` [Hz].
    """
    g = np.diff(y) / amplitude
    tn = t[1:] - t[0]

    def H(f: np.ndarray) -> np.ndarray:
        f = np.atleast_1d(np.asarray(f, dtype=float))
        out = np.empty(f.shape, dtype=complex)
        for i in range(0, f.size, 256):
            fi = f[i:i + 256]
            out[i:i + 256] = np.exp(-2j * np.pi * np.outer(fi, tn)) @ g
        return out

    return H


def step_bandwidth(t: np.ndarray, y: np.ndarray, amplitude: float, f_max: float | None = None
                   ) -> float:
    """-3 dB bandwidth [Hz] (first frequency 3 dB below the DC gain) from a step response.

    Parameters
    ----------
    t, y : ndarray
        The record from the step instant (``y[0]``: value before the response) to its end.
    amplitude : float
        Step size of the input.
    f_max : float, optional
        Upper end of the search (default a quarter of the sampling rate).
    """
    import scipy.optimize

    H = step_frequency_response(t, y, amplitude)
    h0 = abs(H(0.0)[0])
    fs = 1.0 / (t[1] - t[0])
    f_max = fs / 4 if f_max is None else f_max
    grid = np.logspace(0.0, math.log10(f_max), 600)
    mag = np.abs(H(grid)) / h0
    below = np.nonzero(mag < 1 / math.sqrt(2))[0]
    if below.size == 0:
        return math.nan
    j = int(below[0])
    if j == 0:
        return float(grid[0])
    fn = lambda f: abs(H(f)[0]) / h0 - 1 / math.sqrt(2)  # noqa: E731
    return float(scipy.optimize.brentq(fn, grid[j - 1], grid[j], xtol=1e-6))


def sine_response(t: np.ndarray, y: np.ndarray, frequency_hz: float) -> complex:
    """Least-squares fit ``y = Re(G e^{j w t}) + c`` over the record: the complex amplitude ``G``
    (gain ``|G|`` per unit input amplitude if the input was ``sin``: divide by ``-1j``).

    Parameters
    ----------
    t, y : ndarray
        Time [s] and signal.
    frequency_hz : float
        Frequency of the sine [Hz].
    """
    w = 2.0 * math.pi * frequency_hz
    M = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(M, y, rcond=None)
    return complex(a, b)


def _window_mean(t: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    sel = (t >= a) & (t < b)
    if not sel.any():
        raise ValueError(f"empty analysis window [{a}, {b})")
    return float(np.mean(y[sel]))


@dataclass(frozen=True)
class LoopAnalysis:
    """Figures of one closed-loop run (:func:`analyse`), SI units.

    Attributes
    ----------
    drive : dict of str to float
        ``f_drive_hz``, ``drive_frequency_hz`` (PLL lock), ``lock_error_relative``,
        ``amplitude_setpoint_rad``, ``drive_amplitude_rad`` (plant), ``..._estimate_rad``
        (AGC), ``amplitude_error_relative``, ``settling_time_s`` (plant and estimate),
        ``lock_time_s``, ``nco_start_offset_hz``.
    axes : dict of str to dict
        Per stepped axis (``"rate_2"``, ``"rate_3"``): ``step_time_s``, ``step_rad_s``,
        ``scale_factor_measured``, ``cross_axis_ratio``, ``bias_rad_s``, ``bias_ratio``,
        ``bandwidth_hz_measured``, ``quadrature_rad_s``, ``mechanical_scale_factor_measured``.
    zero_rate : dict of str to float
        Means of the four estimates [rad/s] and the demodulated channels [rad] over the
        zero-rate window before the first step.
    wall_time_s, simulated_time_s : float
        Duration of the run [s].
    speed_sim_s_per_wall_s : float
        Simulated seconds per wall-clock second.
    steps : int
        Communication steps.
    communication_step_s : float
        The communication step [s].
    """

    drive: dict[str, float]
    axes: dict[str, dict[str, float]]
    zero_rate: dict[str, float]
    wall_time_s: float
    simulated_time_s: float
    speed_sim_s_per_wall_s: float
    steps: int
    communication_step_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (copies of the figure dictionaries)."""
        return {f.name: (dict(v) if isinstance(v, dict) else v)
                for f in dataclasses.fields(self) for v in (getattr(self, f.name),)}


def analyse(result: SimResult, *, f_drive: float, amplitude_setpoint: float,
            settle_s: float = 0.010, lock_window_s: float = 0.005) -> LoopAnalysis:
    """Figures of one run whose rate profile is a sequence of steps (:func:`~.profiles.step_pair`).

    Parameters
    ----------
    result : SimResult
        The run; ``result.meta["profile"]`` is its :class:`RateProfile`.
    f_drive : float
        The plant's drive natural frequency [Hz].
    amplitude_setpoint : float
        Drive amplitude setpoint [rad].
    settle_s : float
        Time after each rate step before the scale-factor window starts [s].
    lock_window_s : float
        Length of the zero-rate window before the first step (lock, amplitude, bias) [s].

    Returns
    -------
    LoopAnalysis
    """
    t = result.time
    profile: RateProfile = result.meta["profile"]
    steps = profile.steps()
    if not steps:
        raise ValueError("analyse() needs a rate profile with steps")
    t_first = steps[0].t0
    t_end = float(t[-1])
    amp = true_amplitude(result, f_drive)
    lock_a, lock_b = t_first - lock_window_s, t_first
    f_lock = _window_mean(t, result["f_est"], lock_a, lock_b)
    a_true = _window_mean(t, amp, lock_a, lock_b)
    drive = {
        "f_drive_hz": f_drive,
        "drive_frequency_hz": f_lock,
        "lock_error_relative": (f_lock - f_drive) / f_drive,
        "amplitude_setpoint_rad": amplitude_setpoint,
        "drive_amplitude_rad": a_true,
        "drive_amplitude_estimate_rad": _window_mean(t, result["amplitude_est"], lock_a, lock_b),
        "amplitude_error_relative": a_true / amplitude_setpoint - 1.0,
        "settling_time_s": settling_time(t, amp, amplitude_setpoint, 0.01, t_max=t_first),
        "settling_time_estimate_s": settling_time(t, result["amplitude_est"], amplitude_setpoint,
                                                  0.01, t_max=t_first),
    }
    f0 = float(result["f_est"][0])
    if abs(f0 - f_drive) > 1e-9 * f_drive:
        err = np.abs(result["f_est"] - f_drive) / abs(f0 - f_drive)
        drive["lock_time_s"] = settling_time(t, 1.0 + err, 1.0, 0.01, t_max=t_first)
    else:
        drive["lock_time_s"] = 0.0
    drive["nco_start_offset_hz"] = f0 - f_drive
    est = {2: result["rate_2_est"], 3: result["rate_3_est"]}
    bias = {a: _window_mean(t, est[a], lock_a, lock_b) for a in (2, 3)}
    zero_rate = {k: _window_mean(t, result[k], lock_a, lock_b)
                 for k in ("rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est",
                           "theta_2_I", "theta_2_Q", "theta_3_I", "theta_3_Q")}
    axes: dict[str, dict[str, float]] = {}
    bounds = [s.t0 for s in steps] + [t_end]
    for i, s in enumerate(steps):
        if s.axis not in (2, 3):
            continue
        other = 5 - s.axis
        a, b = s.t0, bounds[i + 1]
        win = (a + settle_s, b)
        before = (max(a - lock_window_s, 0.0), a)
        d_own = _window_mean(t, est[s.axis], *win) - _window_mean(t, est[s.axis], *before)
        d_other = _window_mean(t, est[other], *win) - _window_mean(t, est[other], *before)
        seg = (t >= a) & (t <= b)
        k0 = int(np.nonzero(seg)[0][0])
        tt, yy = t[k0:][: seg.sum()], est[s.axis][k0:][: seg.sum()]
        axes[f"rate_{s.axis}"] = {
            "step_time_s": a,
            "step_rad_s": s.amplitude,
            "scale_factor_measured": d_own / s.amplitude,
            "cross_axis_ratio": d_other / s.amplitude,
            "bias_rad_s": bias[s.axis],
            "bias_ratio": bias[s.axis] / s.amplitude,
            "bandwidth_hz_measured": step_bandwidth(tt, yy, s.amplitude),
            "quadrature_rad_s": (_window_mean(t, result[f"quadrature_{s.axis}_est"], *win)
                                 - _window_mean(t, result[f"quadrature_{s.axis}_est"], *before)),
        }
        # demodulated Coriolis tilt per unit rate (theta_3_I for rate_2, -theta_2_I for rate_3)
        ch, sign = ("theta_3_I", 1.0) if s.axis == 2 else ("theta_2_I", -1.0)
        axes[f"rate_{s.axis}"]["mechanical_scale_factor_measured"] = sign * (
            _window_mean(t, result[ch], *win) - _window_mean(t, result[ch], *before)) / s.amplitude
    return LoopAnalysis(drive=drive, axes=axes, zero_rate=zero_rate, wall_time_s=result.wall_time,
                        simulated_time_s=t_end, speed_sim_s_per_wall_s=result.speed,
                        steps=len(t) - 1, communication_step_s=result.step)
