"""Benchmark: the project's own FMI 2.0 runtime against pythonfmu 0.7.0's prebuilt binary.

What is timed (all in one run, the repeats interleaved so that drifts of the machine hit every
case alike; each figure is the median of ``--repeats`` runs, at least 5 by default):

* the set/doStep/get cycle of fmpy's :class:`fmpy.fmi2.FMU2Slave` (``setReal`` of the 8 inputs
  ``rate_1..3, torque_1..3, force_1, accel_1``, ``doStep``, ``getReal`` of the 8 outputs
  ``theta_1..3, theta_1_dot..theta_3_dot, x_1, x_1_dot``) in microseconds per cycle, for

  1. pythonfmu's own do-nothing FMU (``PyNull.fmu``: a plain pythonfmu ``Fmi2Slave`` with the
     same 8 Real inputs and outputs whose ``do_step`` returns True, built by
     ``pythonfmu.FmuBuilder.build_FMU`` into a temporary folder) -- the pythonfmu floor;
  2. ``NullGyro.fmu`` on the new runtime (:func:`fmu_src.fmu_builder.build_null_fmu`) -- the new
     floor (and, for reference, NullGyro built at revision 52dbf30 on pythonfmu's binary);
  3. ``MemsGyro.fmu`` on the new runtime with h = T_drive/32 (T_drive = 1/f_drive, f_drive the
     FMU's calculated parameter, about 14.7 kHz) and ``torque_1`` a 1e-10 N.m sine at f_drive,
     for constant rates (rate_2 = 10 rad/s), rates changing every step (rate_2 = 10 sin(2 pi 200 t),
     rate_3 a ramp to 100 rad/s), the same rates held for 2 and for 3 steps, and random variable
     step sizes (h uniform in [0.5, 1.5] T_drive/32, constant rates);

  each in two ways: ``api`` (``FMU2Slave.setReal/doStep/getReal`` with Python lists, the targets
  are judged on this) and ``raw`` (the ctypes functions ``fmi2SetReal/fmi2DoStep/fmi2GetReal``
  of the same ``FMU2Slave`` with preallocated buffers, as
  :class:`system_examples.units.FmuUnit` does; less fmpy overhead);
* one cycle of each electronics FMU alone (``DriveElectronics.fmu`` with a drive-amplitude sine
  on ``theta_1``; ``SenseElectronics.fmu`` in force rebalance with small sense sines and the
  drive references) on both runtimes;
* the three-FMU closed loop (MemsGyro + DriveElectronics + SenseElectronics in force rebalance,
  constant rate_2 = 1 rad/s, h = T_drive/32) driven by one small fixed-step Jacobi master written
  here on ``FMU2Slave`` (preallocated buffers), wired by variable name from
  :data:`system_examples.closed_loop.CONNECTIONS`, over the FMUs of the working tree (new runtime)
  and over the FMUs that revision 52dbf30 builds with its own build code (pythonfmu's binary);
  simulated seconds per wall second and microseconds per loop step, and, for reference, the
  project's master (:class:`system_examples.closed_loop.ClosedLoop` with
  :class:`~system_examples.units.FmuUnit`) on the new FMUs.

Everything that loads pythonfmu's binary (PyNull, the 52dbf30 FMUs) runs in a worker
subprocess of this script (pythonfmu 0.7.0's binary can crash when it is instantiated in a
process that also loaded the new runtime, and the FMUs of both commits vendor packages of the
same names); the worker times inside itself and answers with JSON on its stdout. The 52dbf30
FMUs are built from ``git archive 52dbf30`` in a temporary folder, in a subprocess with
``PYTHONPATH`` set to that folder, so that its own ``fmu_src`` and ``reduced_order`` are used.

Targets (of the issue; judged from the ``api`` figures and printed as PASS/FAIL, not asserted):

* MemsGyro with rates changing every step <= 1.0 x the pythonfmu do-nothing cycle;
* MemsGyro with rates changing every 2nd step, every 3rd step and with variable steps
  <= 1.5 x MemsGyro at constant rates;
* the closed loop on the new FMUs >= 3 x faster than on pythonfmu's binary.

With ``--skip-pythonfmu`` only the new runtime is timed and the targets against pythonfmu are
``n/a``; ``--smoke`` is 200 cycles, 200 loop steps and one repeat (a check that the benchmark
runs).

Run (takes a few minutes): ``python benchmarks/fmu_runtime_speed.py [--steps N]
[--closed-loop-steps N] [--repeats N] [--fmu-dir DIR] [--skip-pythonfmu] [--smoke] [--json]``.
"""

from __future__ import annotations

import argparse
import atexit
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
#: the last commit whose FMUs run on pythonfmu 0.7.0's prebuilt binary
PYTHONFMU_COMMIT = "52dbf30"
GYRO_INPUTS = ("rate_1", "rate_2", "rate_3", "torque_1", "torque_2", "torque_3", "force_1",
               "accel_1")
GYRO_OUTPUTS = ("theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot",
                "x_1", "x_1_dot")
#: MemsGyro input profiles of the cycle benchmark
GYRO_PROFILES = ("constant", "every_step", "every_2nd", "every_3rd", "variable_h")
#: constant rate of the closed loop [rad/s]
LOOP_RATE_2 = 1.0
#: prefix of the worker's answer lines on its stdout (anything else there is FMU chatter)
_MARK = "@@fmu_runtime_speed "

_PYNULL_SCRIPT = '''\
"""Do-nothing pythonfmu slave with the MemsGyro interface (benchmark baseline)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

INPUTS = {inputs!r}
OUTPUTS = {outputs!r}


class PyNull(Fmi2Slave):
    """8 Real inputs, 8 Real outputs, ``do_step`` does nothing."""

    author = "benchmarks/fmu_runtime_speed.py"
    description = "pythonfmu do-nothing FMU with the MemsGyro interface"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


# --------------------------------------------------------------------------------------------
# FMU driving (used by the main process and by the worker; stdlib, numpy and fmpy only)
# --------------------------------------------------------------------------------------------

_EXTRACTED: dict[str, str] = {}


def _extracted(path: str) -> str:
    """Extract an FMU once per process; the folder is removed at exit.

    Parameters
    ----------
    path : str
        The ``.fmu`` file.

    Returns
    -------
    str
        The folder of the extracted FMU (pythonfmu 0.7.0's binary must not see an extraction
        deleted while the process still instantiates the FMU, hence one per process).
    """
    from fmpy import extract

    key = str(Path(path).resolve())
    if key not in _EXTRACTED:
        _EXTRACTED[key] = extract(key)
        atexit.register(shutil.rmtree, _EXTRACTED[key], True)
    return _EXTRACTED[key]


class Instance:
    """One initialised FMU instance in fmpy's ``FMU2Slave``.

    Parameters
    ----------
    path : str
        The ``.fmu`` file.
    inputs, outputs : sequence of str
        The variables of a cycle, in order.
    name : str
        Instance name.
    parameters : dict, optional
        Start values set before initialisation, each with the setter of its variable's type
        (Real, Integer or Boolean: the two runtimes do not type every parameter alike).
    """

    def __init__(self, path: str, inputs, outputs, name: str, parameters: dict | None = None
                 ) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

        md = read_model_description(str(path))
        self.variables = {v.name: v for v in md.modelVariables}
        missing = [n for n in (*inputs, *outputs, *(parameters or {})) if n not in self.variables]
        if missing:
            raise ValueError(f"{Path(path).name} has no variable(s) {missing}")
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=_extracted(path),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.vin = [self.variables[n].valueReference for n in inputs]
        self.vout = [self.variables[n].valueReference for n in outputs]
        self.n_in, self.n_out = len(self.vin), len(self.vout)
        self.in_vr = (fmi2ValueReference * self.n_in)(*self.vin)
        self.in_buf = (fmi2Real * self.n_in)()
        self.out_vr = (fmi2ValueReference * self.n_out)(*self.vout)
        self.out_buf = (fmi2Real * self.n_out)()
        fmu = self.fmu
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        for name_, value in (parameters or {}).items():
            v = self.variables[name_]
            if v.type == "Boolean":
                fmu.setBoolean([v.valueReference], [bool(value)])
            elif v.type == "Integer":
                fmu.setInteger([v.valueReference], [int(value)])
            else:
                fmu.setReal([v.valueReference], [float(value)])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self.comp = fmu.component

    def real(self, name: str) -> float:
        """Current value of a Real variable.

        Parameters
        ----------
        name : str
            Variable name.
        """
        return float(self.fmu.getReal([self.variables[name].valueReference])[0])

    def close(self) -> None:
        """Terminate and free the instance."""
        self.fmu.terminate()
        self.fmu.freeInstance()


def profile(kind: str, n: int, h: float, f_drive: float, seed: int = 1
            ) -> tuple[list[list[float]], list[float]]:
    """Inputs and step sizes of ``n`` cycles.

    Parameters
    ----------
    kind : str
        One of :data:`GYRO_PROFILES` (the 8 MemsGyro inputs), ``"drive"`` (``theta_1``),
        ``"sense"`` (``theta_2, theta_3, ref_cos, ref_sin, f_est``) or ``"rates"`` (GyroSensor's
        ``rate_1..3``, changing every step: sines and a ramp).
    n : int
        Number of cycles.
    h : float
        Nominal communication step [s].
    f_drive : float
        Drive frequency [Hz].
    seed : int
        Seed of the step sizes of ``"variable_h"``.

    Returns
    -------
    rows : list of list of float
        The inputs of each cycle.
    steps : list of float
        The step size of each cycle [s].
    """
    if kind == "variable_h":
        hs = np.random.default_rng(seed).uniform(0.5, 1.5, n) * h
    else:
        hs = np.full(n, h)
    t = np.concatenate(([0.0], np.cumsum(hs)[:-1]))
    w = 2.0 * math.pi * f_drive
    if kind == "drive":
        u = (0.01 * np.sin(w * t))[:, None]
    elif kind == "sense":
        u = np.column_stack([1e-6 * np.cos(w * t), 1e-6 * np.sin(w * t), np.cos(w * t),
                             np.sin(w * t), np.full(n, f_drive)])
    elif kind == "rates":
        u = np.column_stack([0.1 * np.sin(2.0 * math.pi * 5.0 * t),
                             np.sin(2.0 * math.pi * 10.0 * t) + t / max(t[-1], h),
                             0.5 * np.cos(2.0 * math.pi * 3.0 * t)])
    elif kind in GYRO_PROFILES:
        u = np.zeros((n, len(GYRO_INPUTS)))
        u[:, 1] = 10.0
        u[:, 3] = 1e-10 * np.sin(w * t)
        hold = {"every_step": 1, "every_2nd": 2, "every_3rd": 3}.get(kind)
        if hold:
            th = t[(np.arange(n) // hold) * hold]  # the rates of the first step of each hold
            u[:, 1] = 10.0 * np.sin(2.0 * math.pi * 200.0 * th)
            u[:, 2] = 100.0 * th / max(t[-1], h)
    else:
        raise ValueError(f"unknown profile {kind!r}")
    return u.tolist(), hs.tolist()


def cycle_us(path: str, inputs, outputs, kind: str, n: int, h: float, f_drive: float,
             api: bool, name: str, parameters: dict | None = None, warm: int = 100) -> float:
    """Microseconds per set/doStep/get cycle of one fresh instance.

    Parameters
    ----------
    path : str
        The ``.fmu`` file.
    inputs, outputs : sequence of str
        Variables set and read each cycle.
    kind : str
        Input profile (:func:`profile`).
    n : int
        Timed cycles.
    h : float
        Nominal communication step [s].
    f_drive : float
        Drive frequency [Hz].
    api : bool
        True: ``FMU2Slave.setReal/doStep/getReal`` with lists; False: the ctypes functions with
        preallocated buffers.
    name : str
        Instance name.
    parameters : dict, optional
        Start values (:class:`Instance`).
    warm : int
        Untimed cycles before the timed ones (first-call costs).

    Returns
    -------
    float
        Wall time per timed cycle [us].
    """
    rows, hs = profile(kind, warm + n, h, f_drive)
    inst = Instance(path, inputs, outputs, name, parameters)
    try:
        fmu, vin, vout = inst.fmu, inst.vin, inst.vout
        set_, do, get = fmu.fmi2SetReal, fmu.fmi2DoStep, fmu.fmi2GetReal
        comp, in_vr, in_buf, n_in = inst.comp, inst.in_vr, inst.in_buf, inst.n_in
        out_vr, out_buf, n_out = inst.out_vr, inst.out_buf, inst.n_out
        t = 0.0
        t0 = 0.0
        for k, (u, dt) in enumerate(zip(rows, hs)):
            if k == warm:
                t0 = time.perf_counter()
            if api:
                fmu.setReal(vin, u)
                fmu.doStep(t, dt)
                fmu.getReal(vout)
            else:
                in_buf[:] = u
                set_(comp, in_vr, n_in, in_buf)
                do(comp, t, dt, 1)
                get(comp, out_vr, n_out, out_buf)
                out_buf[:]
            t += dt
        elapsed = time.perf_counter() - t0
    finally:
        inst.close()
    return 1e6 * elapsed / n


def closed_loop(paths: dict, io: dict, wiring: dict, parameters: dict, n: int, h: float,
                rate_2: float = LOOP_RATE_2) -> dict:
    """Time the fixed-step Jacobi loop of plant, drive and sense over ``n`` steps.

    At each communication point every unit's inputs are set from the outputs of the units at
    that point (and the constant rates), then every unit steps by ``h``, then every output is
    read: the scheme of :class:`system_examples.closed_loop.ClosedLoop`.

    Parameters
    ----------
    paths : dict
        ``{"plant": .fmu, "drive": .fmu, "sense": .fmu}``.
    io : dict
        ``{unit: [inputs, outputs]}`` variable names.
    wiring : dict
        ``{unit: [[source unit, source output], ...]}`` for each input of the unit, in order;
        source ``"table"`` is the rate table (outputs ``rate_1..3``).
    parameters : dict
        ``{unit: {name: start value}}``.
    n : int
        Number of steps.
    h : float
        Communication step [s].
    rate_2 : float
        Constant rate about E2 [rad/s].

    Returns
    -------
    dict
        ``wall_s``, ``us_per_step``, ``sim_s_per_wall_s`` (whole run),
        ``us_per_step_second_half`` (the last half of the steps: without the one-off costs of the
        start) and ``final`` (the last outputs of every unit, to check that both runtimes
        computed the same loop).
    """
    order = ("plant", "drive", "sense")
    insts = {}
    try:
        for u in order:
            insts[u] = Instance(paths[u], io[u][0], io[u][1], f"loop_{u}", parameters.get(u))
        index = {u: {name: i for i, name in enumerate(io[u][1])} for u in order}
        index["table"] = {"rate_1": 0, "rate_2": 1, "rate_3": 2}
        values = {"table": [0.0, rate_2, 0.0]}
        for u in order:
            inst = insts[u]
            inst.fmu.fmi2GetReal(inst.comp, inst.out_vr, inst.n_out, inst.out_buf)
            values[u] = inst.out_buf[:]
        plan = []
        for u in order:
            inst = insts[u]
            src = tuple((s, index[s][o]) for s, o in wiring[u])
            plan.append((u, src, inst.comp, inst.fmu.fmi2SetReal, inst.in_vr, inst.in_buf,
                         inst.n_in, inst.fmu.fmi2DoStep, inst.fmu.fmi2GetReal, inst.out_vr,
                         inst.out_buf, inst.n_out))
        half = n // 2
        marks = [time.perf_counter()]
        for k0, k1 in ((0, half), (half, n)):
            for k in range(k0, k1):
                t = k * h
                for _, src, comp, set_, in_vr, in_buf, n_in, *_rest in plan:
                    in_buf[:] = [values[s][i] for s, i in src]
                    set_(comp, in_vr, n_in, in_buf)
                for _, _, comp, _, _, _, _, do, *_rest in plan:
                    do(comp, t, h, 1)
                for u, _, comp, *_, get, out_vr, out_buf, n_out in plan:
                    get(comp, out_vr, n_out, out_buf)
                    values[u] = out_buf[:]
            marks.append(time.perf_counter())
        wall = marks[2] - marks[0]
    finally:
        for u in reversed(order):
            if u in insts:
                insts[u].close()
    return {"wall_s": wall, "us_per_step": 1e6 * wall / n, "sim_s_per_wall_s": n * h / wall,
            "us_per_step_second_half": 1e6 * (marks[2] - marks[1]) / max(n - half, 1),
            "final": {u: dict(zip(io[u][1], values[u])) for u in order}}


def _dispatch(cmd: dict):
    op = cmd.pop("op")
    if op == "cycle":
        return cycle_us(**cmd)
    if op == "loop":
        return closed_loop(**cmd)
    if op == "ping":
        return {"python": sys.version.split()[0], "pid": os.getpid()}
    raise ValueError(f"unknown op {op!r}")


def worker() -> None:
    """Serve JSON commands, one a line on stdin, answering ``_MARK + json`` on stdout."""
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            answer = {"ok": _dispatch(json.loads(line))}
        except Exception as exc:  # reported to the main process
            answer = {"error": f"{type(exc).__name__}: {exc}"}
        sys.stdout.write(_MARK + json.dumps(answer) + "\n")
        sys.stdout.flush()


class Worker:
    """A worker subprocess of this script for the FMUs on pythonfmu's binary.

    Parameters
    ----------
    cwd : path
        Working folder of the worker (not the repository, so that nothing of the working tree
        is imported by accident).
    """

    def __init__(self, cwd) -> None:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     cwd=str(cwd), env=env)

    def call(self, **cmd):
        """Run one command (see :func:`_dispatch`) in the worker and return its answer.

        Raises
        ------
        RuntimeError
            If the worker failed or died (e.g. a crash of pythonfmu's binary).
        """
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        for line in self.proc.stdout:
            at = line.find(_MARK)
            if at >= 0:
                answer = json.loads(line[at + len(_MARK):])
                if "error" in answer:
                    raise RuntimeError(f"worker ({cmd.get('op')}): {answer['error']}")
                return answer["ok"]
        rc = self.proc.wait()
        raise RuntimeError(f"worker died (exit status {rc}) during {cmd}")

    def close(self) -> None:
        """End the worker (closing its stdin ends its loop)."""
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


# --------------------------------------------------------------------------------------------
# building (main process)
# --------------------------------------------------------------------------------------------

def build_pythonfmu_null(dest: Path) -> Path:
    """Build ``PyNull.fmu`` with a plain ``pythonfmu`` build of :data:`_PYNULL_SCRIPT`.

    Parameters
    ----------
    dest : Path
        Folder for the script and the FMU.

    Returns
    -------
    Path
        The FMU.
    """
    from pythonfmu import FmuBuilder

    dest.mkdir(parents=True, exist_ok=True)
    script = dest / "PyNull.py"
    script.write_text(_PYNULL_SCRIPT.format(inputs=GYRO_INPUTS, outputs=GYRO_OUTPUTS))
    return Path(FmuBuilder.build_FMU(script, dest=dest))


#: role of each FMU of the working tree, by the file name ``fmu_src.build.build_all`` gives it
NEW_FMUS = {"plant": "MemsGyro.fmu", "drive": "DriveElectronics.fmu",
            "sense": "SenseElectronics.fmu"}


def build_new(dest: Path, fmu_dir: Path | None = None) -> dict[str, Path]:
    """Build the FMUs of the working tree (new runtime).

    Parameters
    ----------
    dest : Path
        Output folder.
    fmu_dir : Path, optional
        A folder with the FMUs already built (``build_all``'s output); only NullGyro.fmu is
        built (into ``dest``).

    Returns
    -------
    dict
        ``plant``, ``drive``, ``sense``, ``null`` FMU paths.
    """
    from fmu_src.build import build_all
    from fmu_src.fmu_builder import build_null_fmu

    if fmu_dir is None:  # picked by name: build_all returns more FMUs than these
        built = {Path(f).name: Path(f) for f in build_all(dest)}
    else:
        built = {name: Path(fmu_dir) / name for name in NEW_FMUS.values()}
    missing = [name for name in NEW_FMUS.values() if not built.get(name, Path()).is_file()]
    if missing:
        raise RuntimeError(f"no {missing} in {fmu_dir or dest}")
    paths = {role: built[name] for role, name in NEW_FMUS.items()}
    paths["null"] = Path(build_null_fmu(dest))
    return paths


def build_old(commit: str, tmp: Path) -> tuple[dict[str, Path], str]:
    """Build the FMUs of ``commit`` (pythonfmu's binary) with that commit's own build code.

    The commit is extracted with ``git archive`` into ``tmp/src`` and built in a subprocess
    whose ``PYTHONPATH`` (and working folder) is that tree.

    Parameters
    ----------
    commit : str
        Git commit.
    tmp : Path
        Scratch folder.

    Returns
    -------
    paths : dict
        ``plant``, ``drive``, ``sense`` and (if that commit has it) ``null`` FMU paths.
    revision : str
        The full commit hash.
    """
    src, out = tmp / "src", tmp / "fmus"
    src.mkdir(parents=True)
    rev = subprocess.run(["git", "-C", str(REPO), "rev-parse", commit], check=True,
                         capture_output=True, text=True).stdout.strip()
    archive = subprocess.Popen(["git", "-C", str(REPO), "archive", rev], stdout=subprocess.PIPE)
    subprocess.run(["tar", "-x", "-C", str(src)], stdin=archive.stdout, check=True)
    archive.stdout.close()
    if archive.wait():
        raise RuntimeError(f"git archive {commit} failed")
    code = (
        "import json, fmu_src, reduced_order\n"
        "from pathlib import Path\n"
        "from fmu_src.build import build_all\n"
        f"out = {str(out)!r}\n"
        "assert Path(fmu_src.__file__).resolve().is_relative_to(Path.cwd().resolve()), "
        "fmu_src.__file__\n"
        "assert Path(reduced_order.__file__).resolve().is_relative_to(Path.cwd().resolve())\n"
        "names = {'MemsGyro.fmu': 'plant', 'DriveElectronics.fmu': 'drive', "
        "'SenseElectronics.fmu': 'sense'}\n"
        "p = {names[Path(f).name]: str(f) for f in build_all(out) if Path(f).name in names}\n"
        "try:\n"
        "    from fmu_src.fmu_builder import build_null_fmu\n"
        "    p['null'] = str(build_null_fmu(out))\n"
        "except ImportError:\n"
        "    pass\n"
        f"print({_MARK!r} + json.dumps(p))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(src)}
    r = subprocess.run([sys.executable, "-c", code], cwd=str(src), env=env, capture_output=True,
                       text=True)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith(_MARK)]
    if r.returncode or not lines:
        raise RuntimeError(f"building the FMUs of {commit} failed:\n{r.stderr[-3000:]}")
    return {k: Path(v) for k, v in json.loads(lines[-1][len(_MARK):]).items()}, rev


# --------------------------------------------------------------------------------------------
# the benchmark
# --------------------------------------------------------------------------------------------

def _project_master_us(paths: dict[str, Path], n: int, h: float) -> dict:
    """The project's master (``ClosedLoop`` + ``FmuUnit``) on the new FMUs, same loop setup.

    Parameters
    ----------
    paths : dict
        New FMU paths.
    n : int
        Steps.
    h : float
        Communication step [s].

    Returns
    -------
    dict
        ``us_per_step``, ``sim_s_per_wall_s``, ``sense_mode`` (``force_rebalance``, or
        ``open_loop`` if ``FmuUnit`` cannot set the sense FMU's ``force_rebalance``) or ``error``.
    """
    from reduced_order.models.electronics import DRIVE_OUTPUTS, SENSE_OUTPUTS
    from system_examples.closed_loop import ClosedLoop
    from system_examples.profiles import RateProfile, Step
    from system_examples.units import (
        DRIVE_INPUTS,
        PLANT_INPUTS,
        PLANT_OUTPUTS,
        SENSE_INPUTS,
        FmuUnit,
    )

    units = []
    try:
        plant = FmuUnit(paths["plant"], PLANT_INPUTS, PLANT_OUTPUTS, instance_name="pm_gyro")
        units.append(plant)
        drive = FmuUnit(paths["drive"], DRIVE_INPUTS, DRIVE_OUTPUTS, instance_name="pm_drive")
        units.append(drive)
        mode = "force_rebalance"
        try:
            sense = FmuUnit(paths["sense"], SENSE_INPUTS, SENSE_OUTPUTS, instance_name="pm_sense",
                            parameters={"force_rebalance": 1.0})
        except RuntimeError:  # FmuUnit sets Real start values only
            mode = "open_loop"
            sense = FmuUnit(paths["sense"], SENSE_INPUTS, SENSE_OUTPUTS,
                            instance_name="pm_sense2")
        units.append(sense)
        r = ClosedLoop(plant, drive, sense, RateProfile([Step(2, 0.0, LOOP_RATE_2)]), h).run(n * h)
        steps = len(r.time) - 1
        return {"us_per_step": 1e6 * r.wall_time / steps, "sim_s_per_wall_s": r.speed,
                "sense_mode": mode}
    except Exception as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}
    finally:
        for u in reversed(units):
            u.close()


def _loop_setup() -> tuple[dict, dict]:
    """Unit inputs/outputs and the wiring by name from ``system_examples.closed_loop``.

    Returns
    -------
    io : dict
        ``{unit: [inputs, outputs]}``.
    wiring : dict
        ``{unit: [[source unit, source output], ...]}`` per input.
    """
    from reduced_order.models.electronics import DRIVE_OUTPUTS, SENSE_OUTPUTS
    from system_examples.closed_loop import CONNECTIONS
    from system_examples.units import DRIVE_INPUTS, PLANT_INPUTS, PLANT_OUTPUTS, SENSE_INPUTS

    io = {"plant": [list(PLANT_INPUTS), list(PLANT_OUTPUTS)],
          "drive": [list(DRIVE_INPUTS), list(DRIVE_OUTPUTS)],
          "sense": [list(SENSE_INPUTS), list(SENSE_OUTPUTS)]}
    feeds = {dst: src for src, dst in CONNECTIONS}
    wiring = {}
    for u, (ins, _) in io.items():
        missing = [i for i in ins if (u, i) not in feeds]
        if missing:
            raise RuntimeError(f"CONNECTIONS feed no {u} input {missing}")
        wiring[u] = [list(feeds[(u, i)]) for i in ins]
    return io, wiring


def run(steps: int = 5000, loop_steps: int = 3000, repeats: int = 5,
        commit: str = PYTHONFMU_COMMIT, log=None, fmu_dir: Path | None = None,
        with_pythonfmu: bool = True) -> dict:
    """Build everything, time every case interleaved, return the medians and the targets.

    Parameters
    ----------
    steps : int
        Timed cycles per cycle run.
    loop_steps : int
        Steps per closed-loop run.
    repeats : int
        Runs per case (the median is reported).
    commit : str
        Commit whose FMUs use pythonfmu's binary.
    log : callable, optional
        ``log(message)`` for progress lines.
    fmu_dir : Path, optional
        Folder with the working tree's FMUs already built (:func:`build_new`).
    with_pythonfmu : bool
        False: time the new runtime only (no PyNull, no FMUs of ``commit``, no worker); the
        targets against pythonfmu get ``value`` None.

    Returns
    -------
    dict
        ``meta``, ``cycles_us`` (``{case: {"api": us, "raw": us}}``), ``closed_loop``,
        ``targets`` and ``runs`` (every timed value).
    """
    log = log or (lambda _m: None)
    scratch = tempfile.TemporaryDirectory(prefix="fmu_runtime_speed_")
    tmp = Path(scratch.name)
    worker_proc = None
    try:
        log("building the new FMUs ..." if fmu_dir is None else "building NullGyro.fmu ...")
        new = build_new(tmp / "new", fmu_dir)
        old, rev, pynull = {}, None, None
        if with_pythonfmu:
            log("building pythonfmu's do-nothing FMU ...")
            pynull = build_pythonfmu_null(tmp / "pynull")
            log(f"building the FMUs of {commit} (pythonfmu binary) with its own build code ...")
            old, rev = build_old(commit, tmp / "old")
        io, wiring = _loop_setup()

        probe = Instance(str(new["plant"]), (), (), "probe")
        f_drive = probe.real("f_drive")
        probe.close()
        from reduced_order.models.modal_model import communication_step

        h = communication_step(f_drive)
        fr = {"sense": {"force_rebalance": 1}}

        worker_info = None
        if with_pythonfmu:
            worker_proc = Worker(tmp)
            worker_info = worker_proc.call(op="ping")

        def local(**cmd):
            return _dispatch(cmd)

        # case -> (runner, op arguments); runner "new" = this process, "pythonfmu" = the worker
        common = {"n": steps, "h": h, "f_drive": f_drive}
        gyro = {"inputs": GYRO_INPUTS, "outputs": GYRO_OUTPUTS}
        cases: dict[str, tuple] = {}
        if with_pythonfmu:
            cases["pythonfmu do-nothing (PyNull)"] = ("pythonfmu", {**gyro, "path": str(pynull),
                                                                    "kind": "constant"})
        if "null" in old:
            cases[f"NullGyro, pythonfmu binary ({commit})"] = (
                "pythonfmu", {**gyro, "path": str(old["null"]), "kind": "constant"})
        cases["NullGyro, new runtime"] = ("new", {**gyro, "path": str(new["null"]),
                                                  "kind": "constant"})
        for kind in GYRO_PROFILES:
            cases[f"MemsGyro new: {kind}"] = ("new", {**gyro, "path": str(new["plant"]),
                                                      "kind": kind})
        for kind in ("constant", "every_step") if with_pythonfmu else ():
            cases[f"MemsGyro {commit}: {kind}"] = ("pythonfmu", {**gyro, "path": str(old["plant"]),
                                                                 "kind": kind})
        runtimes = [("new", new, "new")] + ([("pythonfmu", old, commit)] if with_pythonfmu else [])
        for runner, paths, tag in runtimes:
            cases[f"DriveElectronics {tag}"] = (runner, {
                "path": str(paths["drive"]), "inputs": io["drive"][0], "outputs": io["drive"][1],
                "kind": "drive"})
            cases[f"SenseElectronics {tag}"] = (runner, {
                "path": str(paths["sense"]), "inputs": io["sense"][0], "outputs": io["sense"][1],
                "kind": "sense", "parameters": fr["sense"]})

        loop_args = {"io": io, "wiring": wiring, "parameters": fr, "n": loop_steps, "h": h}
        runs: dict = {c: {"api": [], "raw": []} for c in cases}
        loops: dict = {"new": [], "pythonfmu": [], "project_master_new": []}
        finals: dict = {}
        for rep in range(repeats):
            log(f"repeat {rep + 1}/{repeats} ...")
            for case, (runner, args) in cases.items():
                call = local if runner == "new" else worker_proc.call
                for variant in ("api", "raw"):
                    runs[case][variant].append(call(op="cycle", **common, **args,
                                                    api=variant == "api",
                                                    name=f"r{rep}{variant}"))
            r_new = local(op="loop", paths={k: str(new[k]) for k in io}, **loop_args)
            loops["new"].append(r_new)
            finals = {"new": r_new["final"]}
            if with_pythonfmu:
                r_old = worker_proc.call(op="loop", paths={k: str(old[k]) for k in io},
                                         **loop_args)
                loops["pythonfmu"].append(r_old)
                finals["pythonfmu"] = r_old["final"]
            loops["project_master_new"].append(_project_master_us(new, loop_steps, h))
    finally:
        if worker_proc is not None:
            worker_proc.close()
        scratch.cleanup()

    med = {c: {v: statistics.median(x) for v, x in r.items()} for c, r in runs.items()}
    loop_med = {}
    for k in ("new", "pythonfmu") if with_pythonfmu else ("new",):
        us = statistics.median(r["us_per_step"] for r in loops[k])
        loop_med[k] = {"us_per_step": us, "sim_s_per_wall_s": h / (1e-6 * us),
                       "us_per_step_second_half": statistics.median(
                           r["us_per_step_second_half"] for r in loops[k])}
    pm = [r for r in loops["project_master_new"] if "error" not in r]
    if pm:
        us = statistics.median(r["us_per_step"] for r in pm)
        loop_med["project_master_new"] = {"us_per_step": us, "sim_s_per_wall_s": h / (1e-6 * us),
                                          "sense_mode": pm[0]["sense_mode"]}
    else:
        loop_med["project_master_new"] = {"error": loops["project_master_new"][0]["error"]}
    loop_med["speedup"] = loop_med["speedup_second_half"] = None
    if with_pythonfmu:
        loop_med["speedup"] = (loop_med["pythonfmu"]["us_per_step"]
                               / loop_med["new"]["us_per_step"])
        loop_med["speedup_second_half"] = (loop_med["pythonfmu"]["us_per_step_second_half"]
                                           / loop_med["new"]["us_per_step_second_half"])
    loop_med["final_outputs"] = finals

    def api(case):
        return med[case]["api"]

    const = api("MemsGyro new: constant")
    targets = [
        {"target": "MemsGyro, rates change every step <= 1.0 x pythonfmu do-nothing",
         "value": (api("MemsGyro new: every_step") / api("pythonfmu do-nothing (PyNull)")
                   if with_pythonfmu else None),
         "limit": 1.0, "kind": "<="},
        *({"target": f"MemsGyro, {label} <= 1.5 x MemsGyro constant rates",
           "value": api(f"MemsGyro new: {kind}") / const, "limit": 1.5, "kind": "<="}
          for kind, label in (("every_2nd", "rates change every 2nd step"),
                              ("every_3rd", "rates change every 3rd step"),
                              ("variable_h", "variable step sizes"))),
        {"target": "closed loop, new FMUs >= 3 x faster than pythonfmu binary",
         "value": loop_med["speedup"], "limit": 3.0, "kind": ">="},
    ]
    for t in targets:
        if t["value"] is None:  # not measured (no pythonfmu)
            t["pass"] = None
            continue
        ok = t["value"] <= t["limit"] if t["kind"] == "<=" else t["value"] >= t["limit"]
        t["pass"] = bool(ok)
    import fmpy

    pythonfmu_version = None
    if with_pythonfmu:
        import pythonfmu

        pythonfmu_version = pythonfmu.__version__

    meta = {"steps_per_cycle_run": steps, "closed_loop_steps": loop_steps, "repeats": repeats,
            "f_drive_hz": f_drive, "step_s": h, "pythonfmu_commit": rev,
            "pythonfmu_version": pythonfmu_version, "fmpy_version": fmpy.__version__,
            "python": sys.version.split()[0], "worker": worker_info,
            "closed_loop_rate_2": LOOP_RATE_2, "sense_mode": "force_rebalance"}
    return {"meta": meta, "cycles_us": med, "closed_loop": loop_med, "targets": targets,
            "runs": {"cycles_us": runs, "closed_loop_us_per_step": {
                k: [r.get("us_per_step") for r in v] for k, v in loops.items()}}}


def print_report(r: dict) -> None:
    """Print the tables of a :func:`run` result.

    Parameters
    ----------
    r : dict
        The result.
    """
    m = r["meta"]
    binary = (f"pythonfmu {m['pythonfmu_version']} binary = commit {m['pythonfmu_commit'][:7]}"
              if m["pythonfmu_version"] else "no pythonfmu (new runtime only)")
    print(f"FMU runtime speed: f_drive = {m['f_drive_hz']:.2f} Hz, h = T_drive/32 = "
          f"{1e6 * m['step_s']:.4f} us; median of {m['repeats']} interleaved runs; "
          f"{binary}, fmpy {m['fmpy_version']}, Python {m['python']}")
    print(f"\nus per set/doStep/get cycle ({m['steps_per_cycle_run']} cycles per run; api = "
          "FMU2Slave.setReal/doStep/getReal, raw = preallocated ctypes buffers):")
    print(f"  {'case':<48s} {'api':>9s} {'raw':>9s}")
    for case, v in r["cycles_us"].items():
        print(f"  {case:<48s} {v['api']:9.2f} {v['raw']:9.2f}")
    c = r["closed_loop"]
    print(f"\nclosed loop (plant + drive + sense, force rebalance, rate_2 = "
          f"{m['closed_loop_rate_2']} rad/s, {m['closed_loop_steps']} steps per run, Jacobi "
          "master of this benchmark):")
    for k, label in (("new", "new runtime"), ("pythonfmu", "pythonfmu binary")):
        if k not in c:
            print(f"  {label:<36s} n/a (pythonfmu not timed)")
            continue
        print(f"  {label:<36s} {c[k]['us_per_step']:8.1f} us per step  "
              f"{c[k]['sim_s_per_wall_s']:.4f} simulated s per wall s  (second half "
              f"{c[k]['us_per_step_second_half']:.1f} us per step)")
    pm = c["project_master_new"]
    if "error" in pm:
        print(f"  {'project master (ClosedLoop), new':<36s} n/a: {pm['error']}")
    else:
        print(f"  {'project master (ClosedLoop), new':<36s} {pm['us_per_step']:8.1f} us per step  "
              f"{pm['sim_s_per_wall_s']:.4f} simulated s per wall s ({pm['sense_mode']})")
    fin = c["final_outputs"]
    shown = (("drive", "f_est"), ("drive", "amplitude_est"), ("sense", "rate_2_est"))
    if c["speedup"] is None:
        print("  speed-up new / pythonfmu binary: n/a")
        print("  last outputs (new):  " + ", ".join(
            f"{name} {fin['new'][u][name]:.6g}" for u, name in shown))
    else:
        print(f"  speed-up new / pythonfmu binary: {c['speedup']:.2f} x (whole run), "
              f"{c['speedup_second_half']:.2f} x (second half)")
        print("  last outputs (new | pythonfmu):  " + ", ".join(
            f"{name} {fin['new'][u][name]:.6g} | {fin['pythonfmu'][u][name]:.6g}"
            for u, name in shown))
    print("\ntargets:")
    print(f"  {'target':<72s} {'value':>7s} {'limit':>7s}  result")
    for t in r["targets"]:
        if t["value"] is None:
            print(f"  {t['target']:<72s} {'n/a':>7s} {t['kind']}{t['limit']:5.1f}  n/a")
            continue
        print(f"  {t['target']:<72s} {t['value']:7.2f} {t['kind']}{t['limit']:5.1f}  "
              f"{'PASS' if t['pass'] else 'FAIL'}")


def main() -> None:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=5000, help="timed cycles per cycle run")
    p.add_argument("--closed-loop-steps", type=int, default=3000, help="steps per closed-loop run")
    p.add_argument("--repeats", type=int, default=5, help="interleaved runs per case (median)")
    p.add_argument("--commit", default=PYTHONFMU_COMMIT,
                   help="commit whose FMUs use pythonfmu's binary")
    p.add_argument("--fmu-dir", default=None,
                   help="folder with the working tree's FMUs already built (default: build them "
                        "in a temporary folder)")
    p.add_argument("--skip-pythonfmu", action="store_true",
                   help="time the new runtime only (no pythonfmu, no FMUs of --commit)")
    p.add_argument("--smoke", action="store_true",
                   help="tiny run (200 cycles, 200 loop steps, 1 repeat) to check that the "
                        "benchmark runs")
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker()
        return
    if args.smoke:
        args.steps, args.closed_loop_steps, args.repeats = 200, 200, 1
    for name in ("steps", "closed_loop_steps", "repeats"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    with_pythonfmu = not args.skip_pythonfmu
    result = run(args.steps, args.closed_loop_steps, args.repeats, args.commit,
                 log=None if args.json else lambda s: print(s, file=sys.stderr, flush=True),
                 fmu_dir=Path(args.fmu_dir) if args.fmu_dir else None,
                 with_pythonfmu=with_pythonfmu)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_report(result)


if __name__ == "__main__":
    main()
