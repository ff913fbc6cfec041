"""Closed-loop co-simulation of the gyroscope with its drive and sense electronics.

Three units are coupled by a fixed-step Jacobi master (:class:`ClosedLoop`):

* the plant, ``MemsGyro.fmu`` (:class:`~system_examples.units.FmuUnit`) or the same exact ZOH
  stepper in-process (:class:`~system_examples.units.PythonPlant`);
* the drive electronics, ``DriveElectronics.fmu`` or
  :class:`~system_examples.units.PythonElectronics` around
  :class:`reduced_order.models.electronics.DriveElectronics`;
* the sense electronics, ``SenseElectronics.fmu`` or a
  :class:`~system_examples.units.PythonElectronics` around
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

:func:`system_examples.experiment.run_experiment` runs one experiment and
:func:`system_examples.loop_analysis.analyse` turns its record into the figures (lock, settling,
scale factor, cross-axis, zero-rate output, bandwidth), next to the python-control predictions of
:mod:`reduced_order.analysis.loops`.
"""

from __future__ import annotations

import csv
import math
import operator
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reduced_order.files import write_whole
from reduced_order.progress import ProgressBar
from reduced_order.signals import RATES, names

from .profiles import RateProfile
from .units import Unit

__all__ = ["UNITS", "CONNECTIONS", "ClosedLoop", "SimResult", "Progress"]

#: the units of the loop in the order of a recorded row; "table" is the rate table (its outputs
#: are the rates)
UNITS = ("table", "plant", "drive", "sense")
#: (source unit, output) -> (destination unit, input): every input of every unit is fed by one
#: output, wired by name as :func:`control.interconnect` does; the one wiring of the loop
#: (the importer scripts in ``docs/importers``, which run without the project, write out the
#: same wires)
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


class Progress(ProgressBar):
    """The progress bar of a closed-loop run on stderr: percent, simulated and wall time.

    Parameters
    ----------
    total : int
        Number of steps of the run.
    label : str
        Text before the bar.
    stream : file, optional
        Where to write (default: stderr).
    """

    def __init__(self, total: int, label: str = "", stream=None) -> None:
        super().__init__(total, label, stream)
        self.t0 = time.perf_counter()

    def __call__(self, k: int, t_sim: float) -> None:
        """Show step ``k`` of the run, at the simulated time ``t_sim`` [s]."""
        self.update(k, f"{100 * min(k / self.total, 1.0):5.1f}% t = {1e3 * t_sim:7.2f} ms  "
                       f"wall {time.perf_counter() - self.t0:6.1f} s")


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

        The file is written whole and renamed into place
        (:func:`reduced_order.files.write_whole`): a symbolic link at ``path`` is replaced, never
        written through, and an interrupted write leaves the previous file.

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

        def write(f: Any) -> None:
            w = csv.writer(f)
            w.writerow(["time"] + cols)
            for row in table:
                w.writerow([repr(float(v)) for v in row])

        return write_whole(path, write, text=True, newline="")


class ClosedLoop:
    """Fixed-step Jacobi master over plant, drive and sense units (see the module docstring).

    Parameters
    ----------
    plant, drive, sense : Unit
        The units (:mod:`system_examples.units`): named inputs and outputs,
        ``set_inputs(values)``, ``do_step(t, h)``, ``get_outputs()``.
    profile : RateProfile
        The rate table.
    step : float
        Communication step [s].
    """

    def __init__(self, plant: Unit, drive: Unit, sense: Unit, profile: RateProfile,
                 step: float) -> None:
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
        # inside doStep (our FMU slaves run Python code on this interpreter) and the caller's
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
