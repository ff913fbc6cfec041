"""Tests of the project's own FMI 2.0 runtime on the three project FMUs.

The binary (``binaries/linux64/<id>.so`` + ``gyrofmu_python.so``, :mod:`fmu_src.runtime`) and the
slave base (:mod:`fmu_src.slave_base`) replace pythonfmu 0.7.0's prebuilt binary. Checked here:

* process health: 100 ``simulate_fmu`` calls in one process, then a clean exit (subprocess);
* memory and import hygiene over 100 instantiate/free cycles per FMU: RSS growth, ``sys.path``
  and ``sys.modules`` (subprocess);
* errors: a bad parameter is fmi2Error (not fatal) with a log line naming it, on the logger of
  that instance; writes to fixed parameters and outputs after initialisation are fmi2Error;
* FMU state: bit-identical restore into a fresh, only instantiated instance; crafted and foreign
  states are rejected with the instance unchanged;
* steps: non-finite inputs and results give fmi2Discard with the state unchanged, a huge step
  never gives non-finite outputs, a wrong ``currentCommunicationPoint`` is fmi2Error;
* modelDescription (needsExecutionTool, Integer/Boolean variables, DefaultExperiment) and the
  binary's symbols.

In-process tests use one extraction per FMU of the session build (``fmu_dir``).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import fmpy  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2Discard,
    fmi2Error,
    fmi2LastSuccessfulTime,
    fmi2OK,
    fmi2Warning,
)
from fmu_slave import STRAY, logged_slave  # noqa: E402
from fmu_state import join_state, split_state  # noqa: E402

from fmu_src.build import FMU_NAMES  # noqa: E402
from reduced_order.constants import FMU_STEP_SIZE, SENSOR_STEP_SIZE  # noqa: E402

H = FMU_STEP_SIZE  # the FMUs' DefaultExperiment step [s]
F_DRIVE = 14700.0  # about the paper device's drive frequency [Hz]
W = 2.0 * math.pi * F_DRIVE


# ------------------------------------------------------------------------------ input signals
def _gyro_inputs(k: int) -> dict[str, float]:
    """MemsGyro: rate_2 ramps, rate_3 changes every 2nd step, torque_1 a sine at the drive."""
    t = k * H
    return {"rate_2": 0.05 * k, "rate_3": 0.3 if (k // 2) % 2 == 0 else -0.2,
            "torque_1": 2e-12 * math.sin(W * t), "rate_1": 0.01}


def _drive_inputs(k: int) -> dict[str, float]:
    t = k * H
    return {"theta_1": 0.01 * (1.0 + 0.002 * k) * math.sin(W * t + 0.3)}


def _sense_inputs(k: int) -> dict[str, float]:
    t = k * H
    return {"theta_2": 1e-4 * math.cos(W * t) * (1.0 + 0.01 * k),
            "theta_3": 5e-5 * math.sin(W * t) + (2e-6 if (k // 2) % 2 else 0.0),
            "ref_cos": math.cos(W * t), "ref_sin": math.sin(W * t), "f_est": F_DRIVE + 0.1 * k}


def _sensor_inputs(k: int) -> dict[str, float]:
    """GyroSensor: rate_2 ramps, rate_3 changes every 2nd step (each change kicks the tilt)."""
    return {"rate_1": 0.01, "rate_2": 0.05 * k, "rate_3": 0.3 if (k // 2) % 2 == 0 else -0.2}


INPUTS: dict[str, Callable[[int], dict[str, float]]] = {
    "MemsGyro": _gyro_inputs, "DriveElectronics": _drive_inputs, "SenseElectronics": _sense_inputs,
    "GyroSensor": _sensor_inputs}
#: non-default parameters (of each type the FMU has) for the state-transfer test
NON_DEFAULT = {
    "MemsGyro": {"Q_drive": 2500.0, "initial_theta_2": 1e-6},
    "DriveElectronics": {"lpf_order": 3, "amplitude_setpoint": 0.012},
    "SenseElectronics": {"force_rebalance": True, "lpf_order": 3, "fr_kp": 1e-9},
    "GyroSensor": {"force_rebalance": True, "lpf_order": 3, "Q_tilt": 800.0},
}


# ------------------------------------------------------------------------------ helpers
@dataclass
class Unzipped:
    """One extraction of an FMU of the session build."""

    name: str
    path: Path
    directory: Path
    md: object
    vr: dict[str, int]
    types: dict[str, str]
    inputs: list[str]
    outputs: list[str]


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory) -> dict[str, Unzipped]:
    out = {}
    for name in FMU_NAMES:
        path = fmu_dir / f"{name}.fmu"
        md = read_model_description(str(path))
        directory = Path(extract(str(path), str(tmp_path_factory.mktemp(f"x_{name}"))))
        variables = md.modelVariables
        out[name] = Unzipped(
            name, path, directory, md, {v.name: v.valueReference for v in variables},
            {v.name: v.type for v in variables},
            [v.name for v in variables if v.causality == "input"],
            [v.name for v in variables if v.causality == "output"])
    return out


def _status(call: Callable, *args) -> int:
    """The FMI status of a call through fmpy (which raises for anything worse than warning)."""
    try:
        call(*args)
    except FMICallException as e:
        return e.status
    return fmi2OK


class Slave:
    """An fmpy FMU2Slave whose messages (``(instance, status, message)``) are collected through
    its own callbacks (their componentEnvironment)."""

    def __init__(self, fmu: Unzipped, name: str = "inst", logging_on: bool = False) -> None:
        self.u = fmu
        self.fmu, self.messages = logged_slave(fmu.directory, fmu.md.guid, fmu.name, name,
                                               logging_on)

    def errors(self) -> list[str]:
        return [m for _, s, m in self.messages if s >= fmi2Error]

    def set(self, **values) -> None:
        """Set variables of any type (by their declared type)."""
        for name, value in values.items():
            vr, kind = [self.u.vr[name]], self.u.types[name]
            if kind == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif kind == "Integer":
                self.fmu.setInteger(vr, [int(value)])
            else:
                self.fmu.setBoolean(vr, [bool(value)])

    def init(self, **params) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**params)
        self.fmu.exitInitializationMode()

    def get(self, *names: str) -> list:
        out = []
        for name in names:
            vr, kind = [self.u.vr[name]], self.u.types[name]
            get = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                   "Boolean": self.fmu.getBoolean}[kind]
            out.append(get(vr)[0])
        return out

    def outputs(self) -> np.ndarray:
        return np.array(self.fmu.getReal([self.u.vr[n] for n in self.u.outputs]))

    def run(self, k0: int, n: int) -> np.ndarray:
        """Steps k0 .. k0+n-1 of the FMU's input signals; the outputs after each step."""
        rows = []
        for k in range(k0, k0 + n):
            self.set(**INPUTS[self.u.name](k))
            self.fmu.doStep(k * H, H)
            rows.append(self.outputs())
        return np.array(rows)

    def state(self) -> bytes:
        s = self.fmu.getFMUstate()
        blob = self.fmu.serializeFMUstate(s)
        self.fmu.freeFMUstate(s)
        return blob

    def set_state(self, blob: bytes) -> int:
        """Deserialize ``blob`` and set it; the status of fmi2SetFMUstate."""
        s = self.fmu.deSerializeFMUstate(blob)
        try:
            return _status(self.fmu.setFMUstate, s)
        finally:
            self.fmu.freeFMUstate(s)

    def free(self) -> None:
        _status(self.fmu.terminate)
        self.fmu.freeInstance()


def _assert_same_state(got: bytes, want: bytes, label: str = "") -> None:
    """Two serialised FMU states are identical (header field by field, then every byte)."""
    _, h_got, a_got = split_state(got)
    _, h_want, a_want = split_state(want)
    differ = {k: (h_got[k], h_want.get(k)) for k in h_got if h_got[k] != h_want.get(k)}
    assert not differ, (label, differ)
    for (name, *_), x, y in zip(h_got["arrays"], a_got, a_want):
        assert np.array_equal(x, y), (label, name, np.flatnonzero(x != y))
    assert got == want, label



# ------------------------------------------------------------------------------ a. process health
SIMULATE_SCRIPT = '''
import sys
import numpy as np
import fmpy
paths = sys.argv[1:]
for k in range(100):
    path = paths[k % len(paths)]
    res = fmpy.simulate_fmu(path, stop_time=2e-4, output_interval=2e-6)  # GyroSensor: 1 ms
    assert len(res) == 101, (path, len(res))
    assert all(np.all(np.isfinite(res[n])) for n in res.dtype.names), path
print("RUNS", k + 1, flush=True)
'''


def test_hundred_simulations_in_one_process_then_clean_exit(fmu_dir, tmp_path):
    script = tmp_path / "simulate100.py"
    script.write_text(SIMULATE_SCRIPT)
    paths = [str(fmu_dir / f"{n}.fmu") for n in FMU_NAMES]
    proc = subprocess.run([sys.executable, str(script), *paths], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "RUNS 100" in proc.stdout
    for bad in ("Segmentation fault", "corrupted", "double free", "Traceback", "Fatal Python"):
        assert bad not in proc.stderr, proc.stderr


# ------------------------------------------------------------------------------ b. memory, imports
CYCLES_SCRIPT = '''
import gc, json, os, sys, sysconfig
from pathlib import Path
import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

report = {}
suffix = sys.argv[1]  # the vendored packages' version suffix (fmu_src.fmu_builder)
for path in sys.argv[2:]:
    md = read_model_description(path)
    unzip = extract(path)
    resources = Path(unzip, "resources")
    spec = json.loads((resources / "gyrofmu_slave.json").read_text())
    own = [spec["module"]] + sorted(p.name for p in resources.iterdir()
                                    if p.name.endswith(suffix) and (p / "__init__.py").is_file())
    def foreign(keys):
        return {k for k in keys if not any(k == o or k.startswith(o + ".") for o in own)}
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    r = {"own": own, "path_changed": [], "new_modules": [], "module_reloaded": [],
         "first_import_foreign": [], "own_not_from_fmu": []}
    module = None
    for cycle in range(100):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"c{cycle}")
        path0, modules0 = list(sys.path), set(sys.modules)
        fmu.instantiate()
        if sys.path != path0:
            r["path_changed"].append([cycle, sys.path])
        new = set(sys.modules) - modules0
        if cycle == 0:
            # the first import brings the FMU's own modules, from the FMU, and what they
            # import from the standard library, numpy and scipy
            import numpy, scipy
            roots = [Path(sysconfig.get_paths()[k]).resolve() for k in ("stdlib", "platstdlib")]
            roots += [Path(numpy.__file__).parent.resolve(), Path(scipy.__file__).parent.resolve()]
            for k in sorted(foreign(new)):
                f = getattr(sys.modules[k], "__file__", None)
                if f is not None and not any(Path(f).resolve().is_relative_to(x) for x in roots):
                    r["first_import_foreign"].append([k, f])
            for k in sorted(new - foreign(new)):
                f = getattr(sys.modules[k], "__file__", None)
                if f is None or not Path(f).resolve().is_relative_to(resources.resolve()):
                    r["own_not_from_fmu"].append([k, f])
            r["first_own"] = sorted(new - foreign(new))
            module = sys.modules.get(spec["module"])
        else:
            if new or set(sys.modules) != modules0:
                r["new_modules"].append([cycle, sorted(new)[:10]])
            if sys.modules.get(spec["module"]) is not module:
                r["module_reloaded"].append(cycle)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal(ins, [1e-9] * len(ins))  # small enough for every output's range
        for k in range(5):
            fmu.doStep(k * 2e-6, 2e-6)
        fmu.terminate()
        fmu.freeInstance()
        del fmu
        if cycle == 19:
            gc.collect()
            r["rss_warm"] = rss()
    gc.collect()
    r["rss_end"] = rss()
    r["growth_per_cycle"] = (r["rss_end"] - r["rss_warm"]) / 80
    report[md.coSimulation.modelIdentifier] = r
print("REPORT" + json.dumps(report))
'''


def test_instantiate_free_cycles_leak_no_memory_and_leave_imports_alone(fmu_dir, tmp_path):
    script = tmp_path / "cycles.py"
    script.write_text(CYCLES_SCRIPT)
    paths = [str(fmu_dir / f"{n}.fmu") for n in FMU_NAMES]
    from fmu_src.fmu_builder import fmu_package_name

    proc = subprocess.run([sys.executable, str(script), fmu_package_name(""), *paths], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads(proc.stdout.split("REPORT", 1)[1])
    assert sorted(report) == sorted(FMU_NAMES)
    for name, r in report.items():
        # the slave module and the vendored base, model and pythonfmu packages
        assert len(r["own"]) == 4, (name, r["own"])
        assert r["path_changed"] == [], (name, r["path_changed"])  # sys.path exactly as before
        # the FMU's modules, all loaded from the FMU; nothing else of a foreign origin
        assert {m.split(".")[0] for m in r["first_own"]} == set(r["own"]), (name, r["first_own"])
        assert r["own_not_from_fmu"] == [], (name, r["own_not_from_fmu"])
        assert r["first_import_foreign"] == [], (name, r["first_import_foreign"])
        # later instances: the module imported once, sys.modules unchanged
        assert r["new_modules"] == [], (name, r["new_modules"])
        assert r["module_reloaded"] == [], (name, r["module_reloaded"])
        assert r["growth_per_cycle"] < 10e3, (name, r["growth_per_cycle"])


# ------------------------------------------------------------------------------ c. errors, loggers
def test_bad_parameter_is_error_not_fatal_and_next_simulation_works(fmus):
    u = fmus["MemsGyro"]
    logged: list[tuple[str, int, str]] = []

    def logger(env, instance, status, category, message):
        logged.append((instance.decode(), status, message.decode()))

    with pytest.raises(FMICallException) as info:
        fmpy.simulate_fmu(str(u.path), stop_time=2e-4, start_values={"Q_drive": -5.0},
                          logger=logger)
    assert info.value.function == "fmi2ExitInitializationMode"
    assert info.value.status == fmi2Error
    assert any(s == fmi2Error and "'Q_drive' must lie in [0.1, 1e+09]" in m and "-5" in m
               for _, s, m in logged), logged
    res = fmpy.simulate_fmu(str(u.path), stop_time=2e-4)  # the next instance works
    assert len(res) == 101 and np.isfinite(res["theta_1"]).all()

    # FMU2Slave: the failed instance is still usable after fmi2Reset
    bad = Slave(u, "bad")
    with pytest.raises(FMICallException) as info:
        bad.init(rotor_fill_factor=1.5)
    assert info.value.status == fmi2Error
    assert any("'rotor_fill_factor' must lie in [0.01, 1]" in m for m in bad.errors()), \
        bad.messages
    assert bad.get("rotor_fill_factor") == [1.5]
    assert _status(bad.fmu.doStep, 0.0, H) == fmi2Error  # not initialised: no step
    bad.fmu.reset()
    bad.init()
    bad.run(0, 3)
    bad.free()


@pytest.mark.parametrize("name,parameter,value,allowed", [
    ("DriveElectronics", "lpf_order", 0, "must lie in [1, 8]"),
    ("SenseElectronics", "lpf_cutoff", -1.0, "must lie in [0.01, 1e+06] Hz"),
    ("SenseElectronics", "torque_limit", float("nan"), "must lie in [0, 0.1] N.m"),
    ("SenseElectronics", "scale_factor", 0.0, "must not be 0"),  # a relation, not the range
])
def test_bad_electronics_parameter_is_error_naming_it(fmus, name, parameter, value, allowed):
    s = Slave(fmus[name], "bad")
    with pytest.raises(FMICallException) as info:
        s.init(**{parameter: value})
    assert info.value.function == "fmi2ExitInitializationMode"
    assert info.value.status == fmi2Error
    assert any(f"'{parameter}' {allowed}" in m for m in s.errors()), s.messages
    s.free()
    ok = Slave(fmus[name], "ok")
    ok.init()
    assert np.isfinite(ok.run(0, 5)).all()
    ok.free()


def test_each_instance_keeps_its_own_logger(fmus):
    u = fmus["MemsGyro"]
    stray = len(STRAY)
    a = Slave(u, "alpha")
    b = Slave(u, "beta")  # created after alpha: its messages must not go to alpha's logger
    drive = Slave(fmus["DriveElectronics"], "gamma")
    for s, parameter in ((b, "Q_tilt"), (a, "Q_drive"), (drive, "lpf_order")):
        with pytest.raises(FMICallException) as info:
            s.init(**{parameter: -1})
        assert info.value.status == fmi2Error
    assert a.errors() and b.errors() and drive.errors()
    assert {i for i, _, _ in a.messages} == {"alpha"}
    assert {i for i, _, _ in b.messages} == {"beta"}
    assert {i for i, _, _ in drive.messages} == {"gamma"}
    assert all("Q_drive" in m and "Q_tilt" not in m for m in a.errors()), a.messages
    assert all("Q_tilt" in m and "Q_drive" not in m for m in b.errors()), b.messages
    assert all("lpf_order" in m for m in drive.errors()), drive.messages
    a.free()
    # a later instance, after the first one is gone, again gets its own messages
    c = Slave(u, "delta")
    assert _status(c.fmu.setReal, [u.vr["theta_1"]], [1.0]) == fmi2Error
    assert c.errors() and {i for i, _, _ in c.messages} == {"delta"}
    assert len(b.messages) == 1 and len(drive.messages) == 1
    assert STRAY[stray:] == []  # every message came with its instance's componentEnvironment
    for s in (b, c, drive):
        s.free()


# ------------------------------------------------------------------------------ d. access rules
def test_fixed_parameters_and_outputs_cannot_be_written_after_initialisation(fmus):
    u = fmus["MemsGyro"]
    s = Slave(u, "access")
    # an output is never writable, also before initialisation
    assert _status(s.fmu.setReal, [u.vr["theta_1"]], [0.1]) == fmi2Error
    s.init(Q_drive=1500.0)
    s.run(0, 3)
    before = s.outputs()
    assert _status(s.fmu.setReal, [u.vr["Q_drive"]], [900.0]) == fmi2Error
    assert any("Q_drive" in m for m in s.errors()), s.messages
    assert s.get("Q_drive") == [1500.0]  # unchanged
    assert _status(s.fmu.setReal, [u.vr["theta_2"]], [0.1]) == fmi2Error  # an output
    assert np.array_equal(s.outputs(), before)
    # a call with one forbidden value changes nothing
    assert _status(s.fmu.setReal, [u.vr["rate_1"], u.vr["Q_drive"]], [7.0, 900.0]) == fmi2Error
    assert s.get("rate_1", "Q_drive") == [0.01, 1500.0]
    # inputs are writable in step mode (the FMUs have no tunable parameters)
    assert _status(s.fmu.setReal, [u.vr["rate_1"]], [7.0]) == fmi2OK
    assert s.get("rate_1") == [7.0]
    s.fmu.doStep(3 * H, H)
    s.free()
    # Integer and Boolean fixed parameters likewise
    e = Slave(fmus["SenseElectronics"], "access_int")
    e.init()
    assert _status(e.fmu.setInteger, [e.u.vr["lpf_order"]], [2]) == fmi2Error
    assert _status(e.fmu.setBoolean, [e.u.vr["force_rebalance"]], [True]) == fmi2Error
    assert e.get("lpf_order", "force_rebalance") == [4, False]
    assert _status(e.fmu.setReal, [e.u.vr["theta_2"]], [1e-4]) == fmi2OK
    # a value reference of another type, or of no variable, is an error
    assert _status(e.fmu.setReal, [e.u.vr["lpf_order"]], [2.0]) == fmi2Error
    assert _status(e.fmu.setInteger, [e.u.vr["theta_2"]], [2]) == fmi2Error
    assert _status(e.fmu.getReal, [10_000]) == fmi2Error
    e.free()


def test_wrong_guid_is_refused_also_after_the_first_instance(fmus):
    u = fmus["DriveElectronics"]
    wrong = "{00000000-0000-0000-0000-000000000000}"

    def instantiate(guid: str, name: str) -> FMU2Slave | None:
        fmu = FMU2Slave(guid=guid, unzipDirectory=str(u.directory), modelIdentifier=u.name,
                        instanceName=name)
        try:
            fmu.instantiate()
        except Exception:
            fmu.freeLibrary()
            return None
        return fmu

    good = instantiate(u.md.guid, "good")  # the FMU's slave class is now loaded
    assert good is not None
    late = instantiate(wrong, "wrong_guid")
    if late is not None:
        late.freeInstance()
    good.freeInstance()
    assert late is None, "fmi2Instantiate accepted a GUID that is not the FMU's"


# ------------------------------------------------------------------------------ e. FMU state
@pytest.mark.parametrize("name", FMU_NAMES)
def test_state_restores_bit_for_bit_into_a_fresh_instance(fmus, name):
    u = fmus[name]
    a = Slave(u, "A")
    a.init(**NON_DEFAULT[name])
    a.run(0, 40)
    blob = a.state()
    expected = a.run(40, 60)
    after = a.state()
    b = Slave(u, "B")  # only instantiated: no setupExperiment, no initialisation
    assert b.set_state(blob) == fmi2OK, b.messages
    assert b.get(*NON_DEFAULT[name]) == list(NON_DEFAULT[name].values())  # from the state
    got = b.run(40, 60)
    assert np.array_equal(got, expected)
    assert np.abs(expected).max() > 0.0 and np.isfinite(expected).all()
    _assert_same_state(b.state(), after)  # the complete state, not only the outputs
    for s in (a, b):
        s.free()


@pytest.fixture()
def twins(fmus):
    """Two MemsGyro instances with Q_drive = 10, stepped identically: a target and its twin."""
    u = fmus["MemsGyro"]
    x, t = Slave(u, "target"), Slave(u, "twin")
    for s in (x, t):
        s.init(Q_drive=10.0)
        s.run(0, 30)
    yield x, t
    x.free()
    t.free()


def _crafted_states(fmus, blob: bytes) -> dict[str, bytes]:
    magic, header, arrays = split_state(blob)
    assert header["arrays"][0][0] == "real" and arrays[0].dtype == np.float64
    out = {}
    drive = Slave(fmus["DriveElectronics"], "foreign")
    drive.init()
    drive.run(0, 5)
    out["another FMU's state"] = drive.state()
    drive.free()
    flipped = bytearray(blob)
    flipped[0] ^= 0xFF
    out["flipped magic"] = bytes(flipped)
    out["truncated arrays"] = blob[:-8]
    out["truncated header"] = blob[:len(magic) + 20]
    out["empty"] = b""
    for label, value in (("NaN", math.nan), ("1e308", 1e308), ("-inf", -math.inf)):
        real = arrays[0].copy()
        real[fmus["MemsGyro"].vr["theta_1"]] = value  # in the stepper buffer
        out[f"{label} in the buffer"] = join_state(magic, header, [real, *arrays[1:]])
    as_int = json.loads(json.dumps(header))
    as_int["arrays"][0][1] = "<i4"
    ints = np.clip(arrays[0], -2**31, 2**31 - 1).astype("<i4")
    out["integer real table"] = join_state(magic, as_int, [ints, *arrays[1:]])
    bogus = json.loads(json.dumps(header))
    bogus["extra"] = {"bogus": 1}
    out["unknown extra values"] = join_state(magic, bogus, arrays)
    flipped_mode = json.loads(json.dumps(header))
    flipped_mode["mode"] = 7
    out["invalid mode"] = join_state(magic, flipped_mode, arrays)
    other = Slave(fmus["MemsGyro"], "Q1000")
    other.init(Q_drive=1000.0)
    other.run(0, 30)
    out["a Q_drive=1000 state"] = other.state()
    other.free()
    return out


def test_bad_states_are_rejected_and_leave_the_instance_unchanged(fmus, twins):
    x, t = twins
    crafted = _crafted_states(fmus, x.state())
    k = 30
    for label, blob in crafted.items():
        n_errors = len(x.errors())
        assert x.set_state(blob) == fmi2Error, label
        assert len(x.errors()) > n_errors, label  # with a log message
        assert np.array_equal(x.outputs(), t.outputs()), label
        assert x.get("Q_drive") == [10.0], label
        _assert_same_state(x.state(), t.state(), label)  # the full state is untouched
        assert np.array_equal(x.run(k, 3), t.run(k, 3)), label  # and so is the trajectory
        k += 3
    assert any("another FMU" in m for m in x.errors()), x.errors()
    assert any("Q_drive" in m for m in x.errors()), x.errors()


def test_bad_state_into_a_fresh_instance_leaves_it_usable(fmus):
    u = fmus["MemsGyro"]
    src = Slave(u, "src")
    src.init()
    src.run(0, 10)
    magic, header, arrays = split_state(src.state())
    src.free()
    fresh, twin = Slave(u, "fresh"), Slave(u, "twin")
    for name, value in (("theta_2", 1e308), ("Q_drive", -1.0), ("rotor_fill_factor", 2.0)):
        real = arrays[0].copy()
        real[u.vr[name]] = value  # implausible state; parameters the model rejects
        assert fresh.set_state(join_state(magic, header, [real, *arrays[1:]])) == fmi2Error
        assert any(name in m for m in fresh.errors()), (name, fresh.messages)
        _assert_same_state(fresh.state(), twin.state())  # still only instantiated
    for s in (fresh, twin):
        s.init()
    assert np.array_equal(fresh.run(0, 5), twin.run(0, 5))
    fresh.free()
    twin.free()


# ------------------------------------------------------------------------------ f. steps
def test_non_finite_input_discards_the_step_and_keeps_the_state(twins):
    x, t = twins
    before = x.outputs()
    good = x.get("rate_2")[0]
    for bad in (math.nan, math.inf, -math.inf):
        x.set(rate_2=bad)
        assert _status(x.fmu.doStep, 30 * H, H) == fmi2Discard
        assert np.array_equal(x.outputs(), before)
    assert any(s == fmi2Warning and "rate_2" in m for _, s, m in x.messages), x.messages
    x.set(rate_2=good)
    _assert_same_state(x.state(), t.state())
    assert np.array_equal(x.run(30, 5), t.run(30, 5))


@pytest.mark.parametrize("name", ["MemsGyro", "GyroSensor"])
def test_rate_beyond_its_range_discards_and_the_next_sane_step_works(fmus, name):
    u = fmus[name]
    x, t = Slave(u, "x"), Slave(u, "twin")
    for s in (x, t):
        s.init()
        s.run(0, 10)
    before = x.outputs()
    x.set(rate_2=1e308)
    assert _status(x.fmu.doStep, 10 * H, H) == fmi2Discard
    assert any(s == fmi2Warning and "'rate_2' = 1e+308 lies outside its range" in m
               for _, s, m in x.messages), x.messages
    assert np.array_equal(x.outputs(), before)
    assert x.fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(10 * H, rel=1e-12)
    x.set(rate_2=INPUTS[name](9)["rate_2"])  # the host goes back to sane values
    _assert_same_state(x.state(), t.state())
    assert np.array_equal(x.run(10, 5), t.run(10, 5))  # fmi2OK, the same trajectory
    for s in (x, t):
        s.free()


def test_non_finite_result_discards_the_step_and_keeps_the_state(twins):
    x, t = twins
    before = x.outputs()
    x.set(torque_1=1e308)  # finite, but the response overflows
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy's overflow warnings: see the next test
        assert _status(x.fmu.doStep, 30 * H, H) == fmi2Discard
    assert np.array_equal(x.outputs(), before) and np.isfinite(before).all()
    x.set(**_gyro_inputs(29))
    _assert_same_state(x.state(), t.state())
    assert np.array_equal(x.run(30, 5), t.run(30, 5))


def test_discarded_step_is_discard_whatever_the_hosts_warning_filters(twins):
    # a host may run with warnings as errors (python -W error, pytest filterwarnings=error);
    # numpy's overflow warnings inside the FMU must not turn a discarded step into fmi2Error
    x, t = twins
    before = x.outputs()
    x.set(torque_1=1e308)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        status = _status(x.fmu.doStep, 30 * H, H)
    assert status == fmi2Discard, x.errors()
    assert np.array_equal(x.outputs(), before)
    x.set(**_gyro_inputs(29))
    _assert_same_state(x.state(), t.state())


@pytest.mark.parametrize("name", FMU_NAMES)
def test_huge_step_never_gives_non_finite_outputs(fmus, name):
    s = Slave(fmus[name], "huge")
    s.init()
    s.run(0, 20)
    before, blob = s.outputs(), s.state()
    status = _status(s.fmu.doStep, 20 * H, 1e13)
    assert status in (fmi2OK, fmi2Discard), (status, s.messages)
    huge = s.outputs()
    assert np.isfinite(huge).all(), huge
    if status == fmi2Discard:
        assert np.array_equal(huge, before) and s.state() == blob
    elif name == "MemsGyro":
        # the exact ZOH step of the damped gyro: after 1e13 s it rests at the static
        # deflection, as after 10 s (thousands of decay times of every mode)
        assert s.set_state(blob) == fmi2OK
        s.fmu.doStep(20 * H, 10.0)
        np.testing.assert_allclose(huge, s.outputs(), rtol=1e-6,
                                   atol=1e-9 * np.abs(huge).max())
    elif name == "DriveElectronics":  # no ZOH compensation beyond Nyquist: torque bounded
        (limit,) = s.get("torque_limit")
        assert abs(huge[s.u.outputs.index("torque_1")]) <= 0.5 * np.pi * limit
    s.free()


def test_step_at_the_wrong_time_or_size_is_error(twins):
    x, t = twins
    before = x.outputs()
    for time, h in ((29 * H, H), (31 * H, H), (0.0, H), (30 * H, 0.0), (30 * H, -H),
                    (30 * H, math.nan), (30 * H, math.inf), (math.nan, H)):
        assert _status(x.fmu.doStep, time, h) == fmi2Error, (time, h)
        assert np.array_equal(x.outputs(), before)
    assert any("currentCommunicationPoint" in m for m in x.errors()), x.errors()
    _assert_same_state(x.state(), t.state())
    assert np.array_equal(x.run(30, 5), t.run(30, 5))  # a correct step works as before


# ------------------------------------------------------------------------------ g. modelDescription
@pytest.mark.parametrize("name", FMU_NAMES)
def test_model_description_execution_tool_and_default_experiment(fmus, name):
    u = fmus[name]
    with zipfile.ZipFile(u.path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    cs = root.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    assert cs.get("modelIdentifier") == name
    de = root.find("DefaultExperiment")
    start, stop, step = (de.get(k) for k in ("startTime", "stopTime", "stepSize"))
    # the carrier-level FMUs resolve the drive carrier; GyroSensor steps as a system simulator
    assert float(start) == 0.0 and float(step) == (SENSOR_STEP_SIZE if name == "GyroSensor" else H)
    ratio = Fraction(Decimal(stop)) / Fraction(Decimal(step))
    assert ratio.denominator == 1 and ratio > 0, (stop, step)  # the step divides the stop time
    n = round(float(stop) / float(step))
    assert float(stop) / float(step) == n and n * float(step) == float(stop)


def test_integer_and_boolean_variables(fmus):
    sense, drive = fmus["SenseElectronics"], fmus["DriveElectronics"]
    assert sense.types["lpf_order"] == "Integer" and sense.types["force_rebalance"] == "Boolean"
    assert drive.types["lpf_order"] == "Integer"
    starts = {v.name: v.start for v in sense.md.modelVariables}
    assert starts["lpf_order"] == "4" and starts["force_rebalance"] == "false"
    # set before initialisation, they change the behaviour
    runs = {}
    for key, params in (("open", {"force_rebalance": False}),
                        ("rebalance", {"force_rebalance": True}),
                        ("order2", {"lpf_order": 2})):
        s = Slave(sense, key)
        s.fmu.setupExperiment(startTime=0.0)
        s.set(**params)  # in Instantiated mode
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        assert s.get(*params) == list(params.values())
        runs[key] = s.run(0, 200)
        s.free()
    torques = [sense.outputs.index("torque_2"), sense.outputs.index("torque_3")]
    assert np.all(runs["open"][:, torques] == 0.0)
    assert np.abs(runs["rebalance"][:, torques]).max() > 0.0
    assert not np.array_equal(runs["open"], runs["rebalance"])
    assert not np.array_equal(runs["open"], runs["order2"])
    d2, d4 = Slave(drive, "d2"), Slave(drive, "d4")
    d2.set(lpf_order=2)
    d2.init()
    d4.init()
    assert d2.get("lpf_order") == [2] and d4.get("lpf_order") == [4]
    assert not np.array_equal(d2.run(0, 100), d4.run(0, 100))
    d2.free()
    d4.free()


# ------------------------------------------------------------------------------ h. the binary
@pytest.mark.parametrize("name", FMU_NAMES)
def test_binary_references_no_python_symbol(fmus, name):
    binaries = fmus[name].directory / "binaries" / "linux64"
    loader, bridge = binaries / f"{name}.so", binaries / "gyrofmu_python.so"
    assert loader.is_file() and bridge.is_file()

    def symbols(path: Path, *flags: str) -> set[str]:
        proc = subprocess.run(["nm", "-D", *flags, str(path)], capture_output=True, text=True,
                              check=True)
        return {line.split()[-1].split("@")[0] for line in proc.stdout.splitlines()
                if line.strip()}

    undefined = symbols(loader, "--undefined-only")
    assert undefined and not {s for s in undefined if s.startswith(("Py", "_Py"))}, undefined
    defined = symbols(loader, "--defined-only")
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2SetFMUstate", "fmi2GetVersion"} <= defined
    assert not {s for s in defined if s.startswith(("Py", "_Py"))}
    # the method sees Python symbols where there are some: the bridge needs them
    assert any(s.startswith("Py") for s in symbols(bridge, "--undefined-only"))
