"""Tests of the FMU infrastructure in fmu_src/: builder, vendoring, model description, checks and
the slave base class on the project's own FMI 2.0 runtime.

The tests build their own small FMUs: ``Lag`` (a first-order lag whose state ``_x`` is a view of
the FMU's Real table, ``array="_x"``) in two variants that share the script name, and the
do-nothing ``NullGyro``. The runtime tests of the project's FMUs are in test_fmu_runtime.py.
"""

from __future__ import annotations

import gc
import json
import math
import subprocess
import sys
import textwrap
import warnings
import xml.etree.ElementTree as ET
import zipfile
from ctypes import byref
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
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
    fmi2Error,
    fmi2Warning,
)
from fmpy.logging import addLoggerProxy  # noqa: E402
from fmu_state import state_arrays  # noqa: E402

from fmu_src.checks import fmpy_validate, fmutool_check  # noqa: E402
from fmu_src.fmu_builder import (  # noqa: E402
    build_fmu,
    build_null_fmu,
    fmu_package_name,
    vendor_package,
    vendored_modules,
)
from fmu_src.slave_base import GyroSlaveBase, ParameterError, Var, check_range  # noqa: E402
from fmu_src.units import base_exponents  # noqa: E402

#: the test FMUs' short name: their vendored packages are lagtest_base_<version>, ...
LAG_ALIAS = "lagtest"

LAG_SOURCE = '''
"""First-order lag y' = (gain u - y) / tau, exact zero-order-hold step (test slave)."""
import math

import numpy as np

from fmu_src.slave_base import DefaultExperiment, GyroSlaveBase, Var, check_positive


class Lag(GyroSlaveBase):
    description = "first-order lag (infrastructure test slave)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.2, step_size=1e-3,
                                           tolerance=1e-8)
    variables = (
        Var("tau", "parameter", "s", "time constant", start=0.05),
        Var("gain", "parameter", "m/N", "static compliance", start={gain}),
        Var("u", "input", "N", "applied force", start=1.0, minimum=-1e308, maximum=1e308),
        Var("y", "output", "m", "lagged displacement", array="_x", index=0, depends_on=()),
        Var("f_corner", "calculatedParameter", "Hz", "corner frequency 1/(2 pi tau)"),
    )
    state_attributes = ("_steps",)

    def allocate(self):
        # self._x (the output y) is a view of the Real table; _steps is internal state
        self._steps = np.zeros(1, dtype=np.int64)

    def validate_parameters(self):
        check_positive("tau", self.tau)

    def compute_initial(self):
        self.f_corner = 1.0 / (2.0 * math.pi * self.tau)

    def advance(self, current_time, step_size):
        a = math.exp(-step_size / self.tau)
        self._x[0] = a * self._x[0] + (1.0 - a) * self.gain * self.u
        self._steps[0] += 1
        return True

    def discard_step(self):
        self._steps[0] -= 1
'''

# run in a child process: bad initialisations must never crash the importer (-X dev: strict)
STRESS_SCRIPT = '''
import gc, sys
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
unzip = extract(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
for k in range(8):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="Lag",
                    instanceName=f"bad{k}")
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["tau"]], [-1.0])
    try:
        fmu.exitInitializationMode()
        raise SystemExit("exitInitializationMode did not fail")
    except FMICallException as e:
        assert e.status == 3, e.status
    gc.collect()
    fmu.getReal([vr["y"], vr["tau"]])
    try:
        fmu.doStep(0.0, 1e-3)
        raise SystemExit("doStep after a failed initialisation did not fail")
    except FMICallException as e:
        assert e.status == 3, e.status
    fmu.freeInstance()
    gc.collect()
try:
    simulate_fmu(path, start_values={"tau": 0.0})
    raise SystemExit("simulate_fmu did not fail")
except FMICallException as e:
    assert e.status == 3, e.status
gc.collect()
res = simulate_fmu(path)
print("SURVIVED", res["y"][-1])
'''


# ------------------------------------------------------------------------------------ fixtures
def _write_lag(directory: Path, gain: float) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    script = directory / "lag_slave.py"
    script.write_text(LAG_SOURCE.format(gain=repr(gain)))
    return script


@pytest.fixture(scope="module")
def lag_fmu(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("lag_a")
    return build_fmu(_write_lag(d / "src", 2.0), d / "out", alias=LAG_ALIAS)


@pytest.fixture(scope="module")
def lag_fmu_b(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("lag_b")
    return build_fmu(_write_lag(d / "src", 3.0), d / "out", alias=LAG_ALIAS)


@pytest.fixture(scope="module")
def null_fmu(tmp_path_factory) -> Path:
    return build_null_fmu(tmp_path_factory.mktemp("null"))


def _slave_module(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return json.loads(z.read("resources/gyrofmu_slave.json"))["module"]


_CALLBACKS: list = []


class Instance:
    """An fmpy FMU2Slave whose own logger collects ``(status, message)`` of this instance."""

    def __init__(self, path: Path, name: str = "inst", logging_on: bool = True) -> None:
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        addLoggerProxy(byref(cb))  # formats the variadic message for Python
        # fmpy's proxy keeps the last registered logger for the whole process (README, known
        # importer behaviour): the callbacks must outlive this instance
        _CALLBACKS.append(cb)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)

    def _log(self, env, instance, status, category, message) -> None:
        self.messages.append((status, message.decode("utf-8")))

    def init(self, **params: float) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in params.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.exitInitializationMode()

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])

    def set(self, **values: float) -> None:
        for name, value in values.items():
            self.fmu.setReal([self.vr[name]], [value])

    def state(self) -> bytes:
        s = self.fmu.getFMUstate()
        blob = self.fmu.serializeFMUstate(s)
        self.fmu.freeFMUstate(s)
        return blob

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


# ------------------------------------------------------------------------------------ checks
@pytest.mark.parametrize("which", ["lag_fmu", "null_fmu"])
def test_fmpy_validate_and_fmutool_check_pass(which, request):
    path = request.getfixturevalue(which)
    assert fmpy_validate(path) == []
    ok, report = fmutool_check(path)
    assert ok, report
    assert "compliant with FMI-2.0" in report


def test_checks_detect_problems(tmp_path, lag_fmu):
    # an FMU without InitialUnknowns/UnitDefinitions must be flagged by fmpy
    broken = tmp_path / "Lag.fmu"
    with zipfile.ZipFile(lag_fmu) as zin, zipfile.ZipFile(broken, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                root = ET.fromstring(data)
                root.remove(root.find("UnitDefinitions"))
                root.find("ModelStructure").remove(root.find("ModelStructure/InitialUnknowns"))
                data = ET.tostring(root)
            zout.writestr(info, data)
    problems = " ".join(fmpy_validate(broken))
    assert "InitialUnknowns" in problems and "not defined" in problems


# ------------------------------------------------------------------------------------ XML
def test_model_description_units_structure_experiment(lag_fmu):
    md = read_model_description(str(lag_fmu))
    by_name = {v.name: v for v in md.modelVariables}
    assert {n: v.unit for n, v in by_name.items()} == {
        "tau": "s", "gain": "m/N", "u": "N", "y": "m", "f_corner": "Hz"}
    assert all(v.description for v in md.modelVariables)
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert set(units) == {"s", "m/N", "N", "m", "Hz"}
    assert (units["m/N"].kg, units["m/N"].m, units["m/N"].s) == (-1, 0, 2)
    assert (units["N"].kg, units["N"].m, units["N"].s) == (1, 1, -2)
    assert units["Hz"].s == -1
    assert [u.variable.name for u in md.outputs] == ["y"]
    assert md.outputs[0].dependencies == []  # no direct feedthrough
    assert {u.variable.name for u in md.initialUnknowns} == {"y", "f_corner"}
    de = md.defaultExperiment
    assert ([float(x) for x in (de.startTime, de.stopTime, de.stepSize, de.tolerance)]
            == [0.0, 0.2, 1e-3, 1e-8])
    cs = md.coSimulation
    assert (cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate
            and cs.canSerializeFMUstate)
    assert not cs.needsExecutionTool
    assert by_name["gain"].start == "2.0"
    # value references: the Real table in slot order (the array first), unique
    assert sorted(v.valueReference for v in md.modelVariables) == [0, 1, 2, 3, 4]
    assert by_name["y"].valueReference == 0


def test_module_names_unique_and_self_contained(lag_fmu, lag_fmu_b):
    names = []
    for path in (lag_fmu, lag_fmu_b):
        with zipfile.ZipFile(path) as z:
            spec = json.loads(z.read("resources/gyrofmu_slave.json"))
            files = z.namelist()
        module = spec["module"]
        assert spec["class"] == "Lag"
        assert spec["guid"] == read_model_description(str(path)).guid
        assert module.startswith("lag_slave_") and f"resources/{module}.py" in files
        assert f"resources/{fmu_package_name(LAG_ALIAS + '_base')}/slave_base.py" in files
        assert {"binaries/linux64/Lag.so", "binaries/linux64/gyrofmu_python.so",
                "resources/gyrofmu_bootstrap.py", "resources/gyrofmu_python.cfg"} <= set(files)
        assert not any("fmu_src" in f or "__pycache__" in f for f in files)
        names.append(module)
    assert names[0] != names[1]
    assert not any(n in sys.modules for n in names)  # the build left sys.modules clean


def test_two_fmus_from_same_script_name_run_their_own_code(lag_fmu, lag_fmu_b):
    a = fmpy.simulate_fmu(str(lag_fmu))
    b = fmpy.simulate_fmu(str(lag_fmu_b))
    assert b["y"][-1] / a["y"][-1] == pytest.approx(1.5, rel=1e-12)


# ------------------------------------------------------------------------------------ running
def test_runs_without_the_project_on_the_path(lag_fmu, tmp_path):
    code = ("import sys, fmpy\n"
            f"res = fmpy.simulate_fmu({str(lag_fmu)!r})\n"
            "assert not any(m.split('.')[0] in ('fmu_src', 'reduced_order') for m in sys.modules)\n"
            "print('Y', res['y'][-1])\n")
    proc = subprocess.run([sys.executable, "-I", "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout.split("Y")[-1]) == pytest.approx(2.0 * (1.0 - math.exp(-0.2 / 0.05)))


def test_simulate_default_experiment_exact(lag_fmu):
    res = fmpy.simulate_fmu(str(lag_fmu))
    assert res["time"][0] == 0.0 and res["time"][-1] == pytest.approx(0.2)
    expected = 2.0 * 1.0 * (1.0 - np.exp(-res["time"] / 0.05))
    np.testing.assert_allclose(res["y"], expected, rtol=1e-12, atol=1e-15)
    module = _slave_module(lag_fmu)
    assert REPO not in Path(sys.modules[module].__file__).parents  # loaded from the FMU


def test_variable_step_and_calculated_parameter(lag_fmu):
    inst = Instance(lag_fmu)
    inst.init(tau=0.1)
    assert inst.get("f_corner")[0] == pytest.approx(1.0 / (2.0 * math.pi * 0.1))
    t = 0.0
    for h in (1e-3, 0.05, 0.3, 2e-4):
        inst.fmu.doStep(t, h)
        t += h
    assert inst.get("y")[0] == pytest.approx(2.0 * (1.0 - math.exp(-t / 0.1)), rel=1e-12)
    inst.free()


def test_fmu_state_roundtrip_repeats_trajectory(lag_fmu):
    inst = Instance(lag_fmu)
    inst.init()
    fmu, h = inst.fmu, 1e-3
    for k in range(10):
        fmu.doStep(k * h, h)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)

    def run(u_values):
        out = []
        for k, u in enumerate(u_values):
            inst.set(u=u)
            fmu.doStep((10 + k) * h, h)
            out.append(inst.get("y", "u")[0])
        return out

    us = [0.5, -1.0, 2.0, 0.0, 3.0]
    first = run(us)
    fmu.setFMUstate(state)
    assert inst.get("u") == [1.0]  # inputs are part of the state
    assert run(us) == first
    restored = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(restored)
    assert run(us) == first
    arrays = state_arrays(blob)
    assert arrays["_steps"].tolist() == [10]  # declared internal arrays are saved too
    assert arrays["real"][inst.vr["y"]] == pytest.approx(2.0 * (1.0 - math.exp(-10 * h / 0.05)),
                                                         rel=1e-12)  # the table, raw float64
    assert arrays["real"].dtype == np.float64 and arrays["real"].shape == (5,)
    fmu.freeFMUstate(state)
    fmu.freeFMUstate(restored)
    inst.free()


def test_bad_parameter_fails_initialisation_with_error_and_names_it(lag_fmu):
    inst = Instance(lag_fmu, name="bad", logging_on=False)
    with pytest.raises(FMICallException) as info:
        inst.init(tau=-0.5)
    assert info.value.function == "fmi2ExitInitializationMode"
    assert info.value.status == fmi2Error  # an error, not fmi2Fatal: the instance can go on
    errors = [m for s, m in inst.messages if s == fmi2Error]
    assert any("'tau'" in m and "-0.5" in m for m in errors), inst.messages
    with pytest.raises(FMICallException) as info:
        inst.fmu.doStep(0.0, 1e-3)  # never runs after a failed initialisation
    assert info.value.status == fmi2Error
    assert inst.get("tau") == [-0.5]
    # the same instance is usable again after fmi2Reset
    inst.fmu.reset()
    assert inst.get("tau") == [0.05]
    inst.init(tau=0.1)
    inst.fmu.doStep(0.0, 1e-3)
    assert inst.get("y")[0] == pytest.approx(2.0 * (1.0 - math.exp(-1e-3 / 0.1)), rel=1e-12)
    inst.free()
    gc.collect()
    ok = Instance(lag_fmu, name="after")  # the process and the FMU still work
    ok.init()
    ok.fmu.doStep(0.0, 1e-3)
    assert ok.messages == [] or all(s < fmi2Warning for s, _ in ok.messages)
    ok.free()


def test_bad_parameters_never_crash_the_importer(lag_fmu, tmp_path):
    script = tmp_path / "stress.py"
    script.write_text(textwrap.dedent(STRESS_SCRIPT))
    proc = subprocess.run([sys.executable, "-X", "dev", str(script), str(lag_fmu)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "SURVIVED" in proc.stdout


def test_nan_input_rejects_step_and_keeps_state(lag_fmu):
    inst = Instance(lag_fmu, logging_on=False)
    inst.init()
    fmu, h = inst.fmu, 1e-3
    for k in range(5):
        fmu.doStep(k * h, h)
    y5 = inst.get("y")
    blob = inst.state()
    for bad in (float("nan"), float("inf"), -1e308 * 10):
        inst.set(u=bad)
        with pytest.raises(FMICallException) as info:
            fmu.doStep(5 * h, h)
        assert info.value.status == fmi2Discard
        assert inst.get("y") == y5
    assert any(s == fmi2Warning and "input 'u' = inf lies outside its range" in m
               for s, m in inst.messages), inst.messages
    inst.set(u=1.0)
    assert inst.state() == blob  # the full internal state is untouched
    fmu.doStep(5 * h, h)
    assert inst.get("y")[0] == pytest.approx(2.0 * (1.0 - math.exp(-6 * h / 0.05)), rel=1e-12)
    inst.free()


def test_non_finite_result_discards_step_and_restores_internal_state(lag_fmu):
    inst = Instance(lag_fmu, logging_on=False)
    inst.init()
    for k in range(3):
        inst.fmu.doStep(k * 1e-3, 1e-3)
    blob = inst.state()
    inst.set(u=9e29)  # within the input's range, but y = 2 u (1 - exp(-h / tau)) is not
    with pytest.raises(FMICallException) as info:  # within the output's (1e30)
        inst.fmu.doStep(3e-3, 1.0)
    assert info.value.status == fmi2Discard
    assert any("left the range of 'y'" in m for _, m in inst.messages), inst.messages
    inst.set(u=1.0)
    assert inst.state() == blob  # the tables and _steps (discard_step) as before the step
    assert state_arrays(blob)["_steps"].tolist() == [3]
    inst.free()


def test_null_fmu_has_memsgyro_interface(null_fmu):
    md = read_model_description(str(null_fmu))
    ins = [v.name for v in md.modelVariables if v.causality == "input"]
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert ins == ["rate_1", "rate_2", "rate_3", "torque_1", "torque_2", "torque_3", "force_1",
                   "accel_1"]
    assert outs == ["theta_1", "theta_2", "theta_3", "theta_1_dot", "theta_2_dot", "theta_3_dot",
                    "x_1", "x_1_dot"]
    inst = Instance(null_fmu)
    inst.init()
    inst.set(**{n: 0.25 for n in ins})
    inst.fmu.doStep(0.0, 1e-6)
    assert inst.get(*outs) == [0.0] * 8
    inst.free()


# ------------------------------------------------------------------------------------ units
def test_unit_exponents():
    assert base_exponents("rad/s") == {"s": -1, "rad": 1}
    assert base_exponents("N.m") == {"kg": 1, "m": 2, "s": -2}
    assert base_exponents("m/s2") == {"m": 1, "s": -2}
    assert base_exponents("kg/m3") == {"kg": 1, "m": -3}
    assert base_exponents("Pa") == {"kg": 1, "m": -1, "s": -2}
    assert base_exponents("kg/(m.s2)") == base_exponents("Pa")
    assert base_exponents("1") == {} and base_exponents("Hz") == {"s": -1}
    for bad in ("", "furlong", "m//s", "mm", "deg"):
        with pytest.raises(ValueError):
            base_exponents(bad)


# ------------------------------------------------------------------------------------ guards
def test_var_declarations_are_checked():
    with pytest.raises(ValueError, match="start value is required"):
        type("P", (GyroSlaveBase,), {"variables": (Var("k", "parameter", "1", "gain"),)})
    with pytest.raises(ValueError, match="not allowed"):
        type("P", (GyroSlaveBase,), {"variables": (Var("y", "output", "1", "out", start=0.0),)})
    with pytest.raises(ValueError, match="duplicate"):
        type("P", (GyroSlaveBase,), {"variables": (Var("a", "input", "1", "x", start=0.0),) * 2})
    with pytest.raises(ValueError, match="not an input"):
        type("P", (GyroSlaveBase,),
             {"variables": (Var("y", "output", "1", "out", depends_on=("q",)),)})
    with pytest.raises(ParameterError, match="'nu'"):
        check_range("nu", 0.5, -1.0, 0.5)


def test_array_variables_are_views_of_the_real_table():
    # an array is an attribute name (no dotted paths) whose slots 0..n-1 are a table view
    with pytest.raises(ValueError, match="attribute name"):
        type("P", (GyroSlaveBase,),
             {"variables": (Var("y", "output", "1", "out", array="_core.x", index=0),)})
    with pytest.raises(ValueError, match="without gaps"):
        type("P", (GyroSlaveBase,),
             {"variables": (Var("y", "output", "1", "out", array="_x", index=1),)})
    cls = type("P", (GyroSlaveBase,), {"variables": (
        Var("k", "parameter", "1", "gain", start=2.0),
        Var("y0", "output", "1", "out 0", array="_x", index=0),
        Var("y1", "output", "1", "out 1", array="_x", index=1),
    )})
    slave = cls()
    reals = slave._fmi_tables[0]
    assert reals.tolist() == [0.0, 0.0, 2.0]  # the array slots first, then the rest
    slave._x[1] = 5.0
    assert reals[cls.value_reference("y1")] == 5.0
    slave.k = 3.0  # a plain variable is a property on its slot
    assert reals[cls.value_reference("k")] == 3.0


def test_vendoring_and_build_reject_foreign_imports(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "a.py").write_text("from .b import f\n")
    (src / "b.py").write_text("import numpy as np\n\ndef f():\n    return np.pi\n")
    (src / "c.py").write_text("import reduced_order.design\n")
    pkg = vendor_package(src, ["a", "b"], "vendortest_pkg_1", tmp_path / "v1")
    assert sorted(p.name for p in pkg.iterdir()) == ["__init__.py", "a.py", "b.py"]
    with pytest.raises(ValueError, match="not among the vendored"):
        vendor_package(src, ["a"], "vendortest_pkg_2", tmp_path / "v2")
    with pytest.raises(ValueError, match="reduced_order"):
        vendor_package(src, ["c"], "vendortest_pkg_3", tmp_path / "v3")
    script = tmp_path / "uses_the_master.py"
    script.write_text("from system_examples.closed_loop import ClosedLoop\n")
    with pytest.raises(ValueError, match="system_examples"):
        build_fmu(script, tmp_path / "out", alias="vendortest")
    script = tmp_path / "imports_a_package.py"
    script.write_text("from reduced_order import models\n")
    with pytest.raises(ValueError, match="not a module file"):
        vendored_modules(script)


def test_the_vendored_modules_are_the_imports_and_theirs(tmp_path):
    """A slave importing one model module gets that module and what it imports, relatively or
    through another vendored package (the slave base's signal declarations), and nothing
    else."""
    script = tmp_path / "slave.py"
    script.write_text("from fmu_src.slave_base import GyroSlaveBase\n"
                      "from reduced_order.models.rate_sampling import RateSampling\n")
    found = vendored_modules(script)
    # rate_sampling imports only the standard library; slave_base imports the signals, and
    # they the constants
    assert found["reduced_order"] == ("constants", "models.rate_sampling", "signals")
    assert found["fmu_src"] == ("slave_base",)
    assert "fmi2slave" in found["pythonfmu"] and "builder" not in found["pythonfmu"]


def test_discarded_step_is_discard_whatever_the_hosts_warning_filters(lag_fmu):
    # the FMU runs in the host's interpreter: a host with warnings as errors (python -W error,
    # pytest filterwarnings=error) must still get fmi2Discard and an unchanged state
    inst = Instance(lag_fmu, logging_on=False)
    inst.init()
    inst.fmu.doStep(0.0, 1e-3)
    blob = inst.state()
    inst.set(u=1e308)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            inst.fmu.doStep(1e-3, 1.0)
            status = 0
        except FMICallException as e:
            status = e.status
    inst.set(u=1.0)
    assert (status, inst.state() == blob) == (fmi2Discard, True), inst.messages
    inst.free()


def test_every_c_source_the_builds_compile_is_installed():
    """The C sources and headers of the runtime and of the native FMUs are package data: an
    installed package (not only the source tree) builds the FMUs."""
    import fnmatch
    import tomllib

    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]
    for f in sorted((REPO / "fmu_src").rglob("*")):
        if f.suffix in (".c", ".h"):
            package = ".".join(f.parent.relative_to(REPO).parts)
            assert any(fnmatch.fnmatch(f.name, pattern) for pattern in data.get(package, ())), f
