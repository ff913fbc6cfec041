"""The FMI behaviour every native FMU shares (its C core, ``fmu_src/native/native_fmu.c``).

Through fmpy's ``FMU2Slave``, for each native FMU: a saved FMU state repeats the trajectory bit
for bit, also restored into an instance that was only instantiated; a state with any byte
changed is refused with the instance unchanged; a parameter outside its range fails
initialisation naming it, a parameter written after initialisation and a write to an output are
fmi2Error; an input outside its range rejects the step (fmi2Discard) with the state unchanged,
and the next sane step goes on; a communication point that is not the instance's time is
fmi2Error; instantiating and freeing does not grow the process.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Discard, fmi2Error
from fmu_slave import logged_slave

from fmu_src.native.null_data import NULL_GYRO
from fmu_src.native_build import NATIVE_FMUS, build_native_fmu, native_values

NAMES = ["NullGyro", *NATIVE_FMUS]
LAST_SUCCESSFUL_TIME = 2  # fmi2StatusKind fmi2LastSuccessfulTime
#: the size of a typical input's variation by its unit (a die temperature [K] about room
#: temperature: the GyroSensor model is rebuilt every few steps)
SIGNAL_SCALE = {"rad/s": 0.5, "N.m": 1e-12, "N": 1e-9, "m/s2": 1.0, "rad": 1e-4, "1": 0.4,
                "Hz": 1.5e4, "K": 0.3}
#: the value a typical input varies about, by its unit (default 0)
SIGNAL_OFFSET = {"K": 300.0}


@pytest.fixture(scope="module")
def native_fmus(native_fmu_dir, tmp_path_factory) -> dict:
    """Name -> (extracted folder, modelDescription) of every native FMU and NullGyro."""
    null = build_native_fmu(NULL_GYRO, tmp_path_factory.mktemp("native_null"),
                            native_values(NULL_GYRO), windows=False)
    paths = {"NullGyro": null, **{n: native_fmu_dir / f"{n}.fmu" for n in NATIVE_FMUS}}
    return {n: (extract(str(p)), read_model_description(str(p))) for n, p in paths.items()}


class Stepper:
    """An initialised instance driven by inputs of the size of typical signals."""

    def __init__(self, unzip: str, md, start: dict | None = None, instantiate_only=False):
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, instanceName="native",
                             modelIdentifier=md.coSimulation.modelIdentifier)
        self.fmu.instantiate()
        self.h = float(md.defaultExperiment.stepSize)
        self.k = 0
        inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        self.inputs = [v.valueReference for v in inputs]
        self.scale = [SIGNAL_SCALE[v.unit] for v in inputs]
        self.offset = [SIGNAL_OFFSET.get(v.unit, 0.0) for v in inputs]
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        if instantiate_only:
            return
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in (start or {}).items():
            self.set(name, value)
        self.fmu.exitInitializationMode()

    def set(self, name: str, value) -> None:
        v = self.vars[name]
        setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                  "Boolean": self.fmu.setBoolean}[v.type]
        setter([v.valueReference], [value])

    def run(self, n: int) -> np.ndarray:
        """``n`` steps; the outputs after each."""
        out = []
        for _ in range(n):
            self.fmu.setReal(self.inputs, [b + a * (1.0 + math.sin(0.1 * (self.k + j)))
                                           for j, (a, b) in enumerate(zip(self.scale,
                                                                          self.offset))])
            self.fmu.doStep(self.k * self.h, self.h)
            self.k += 1
            out.append(self.fmu.getReal(self.outputs))
        return np.array(out)


def _noisy(md) -> dict:
    """Start values that switch the FMU's noise on (if it has any)."""
    names = {v.name for v in md.modelVariables}
    return {"noise_enabled": True, "noise_seed": 11} if "noise_enabled" in names else {}


@pytest.mark.parametrize("name", NAMES)
def test_state_restore_repeats_the_trajectory(native_fmus, name):
    unzip, md = native_fmus[name]
    a = Stepper(unzip, md, _noisy(md))
    a.run(20)
    state = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(state)
    first = a.run(30)
    a.fmu.setFMUstate(state)
    a.k -= 30
    again = a.run(30)
    assert np.array_equal(first, again)
    fresh = Stepper(unzip, md, instantiate_only=True)  # never initialised
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
    fresh.k = 20
    assert np.array_equal(fresh.run(30), first)
    if _noisy(md):  # the noise reaches the outputs: another seed, another record
        b = Stepper(unzip, md, {**_noisy(md), "noise_seed": 12})
        assert not np.array_equal(b.run(50)[20:], first)


@pytest.mark.parametrize("name", NAMES)
def test_a_changed_state_byte_is_refused(native_fmus, name):
    unzip, md = native_fmus[name]
    a = Stepper(unzip, md, _noisy(md))
    twin = Stepper(unzip, md, _noisy(md))
    a.run(5)
    twin.run(5)
    blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    rng = np.random.default_rng(3)
    positions = rng.choice(len(blob), size=min(len(blob), 300), replace=False)
    for pos in positions:
        bad = bytearray(blob)
        bad[pos] ^= 1 << int(rng.integers(8))
        with pytest.raises(FMICallException) as err:
            a.fmu.deSerializeFMUstate(bytes(bad))
        assert err.value.status == fmi2Error
    for cut in (bytes(blob[:-1]), bytes(blob) + b"\0", b""):
        with pytest.raises(FMICallException):
            a.fmu.deSerializeFMUstate(cut)
    assert np.array_equal(a.run(10), twin.run(10))  # untouched by the refusals


def _first_bounded_parameter(md):
    for v in md.modelVariables:
        if v.causality == "parameter" and v.type == "Real" and v.max is not None:
            return v
    return None


@pytest.mark.parametrize("name", NATIVE_FMUS)
def test_a_parameter_outside_its_range_is_named(native_fmus, name):
    unzip, md = native_fmus[name]
    v = _first_bounded_parameter(md)
    assert v is not None
    fmu, messages = logged_slave(unzip, md.guid, md.coSimulation.modelIdentifier, "bad")
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([v.valueReference], [2.0 * float(v.max) + 1.0])
    with pytest.raises(FMICallException) as err:
        fmu.exitInitializationMode()
    assert err.value.status == fmi2Error
    assert any(v.name in m and "range" in m for _, _, m in messages), messages
    fmu.freeInstance()


@pytest.mark.parametrize("name", NATIVE_FMUS)
def test_parameters_are_fixed_and_outputs_read_only(native_fmus, name):
    unzip, md = native_fmus[name]
    s = Stepper(unzip, md)
    v = _first_bounded_parameter(md)
    with pytest.raises(FMICallException) as err:
        s.fmu.setReal([v.valueReference], [float(v.start)])
    assert err.value.status == fmi2Error
    with pytest.raises(FMICallException):
        s.fmu.setReal([s.outputs[0]], [0.0])
    constants = [c for c in md.modelVariables if c.variability == "constant"]
    for c in constants[:3]:
        with pytest.raises(FMICallException):
            s.fmu.setReal([c.valueReference], [float(c.start)])


@pytest.mark.parametrize("name", NAMES)
def test_an_input_outside_its_range_is_discarded_then_the_next_step_works(native_fmus, name):
    unzip, md = native_fmus[name]
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.max is not None]
    if not inputs:
        pytest.fail(f"{name} documents no input range")
    a, twin = Stepper(unzip, md), Stepper(unzip, md)
    a.run(3)
    twin.run(3)
    v = inputs[0]
    a.fmu.setReal([v.valueReference], [1e308])
    with pytest.raises(FMICallException) as err:
        a.fmu.doStep(a.k * a.h, a.h)
    assert err.value.status == fmi2Discard
    assert a.fmu.getRealStatus(LAST_SUCCESSFUL_TIME) == pytest.approx(3 * a.h)
    assert np.array_equal(a.run(5), twin.run(5))


@pytest.mark.parametrize("name", NAMES)
def test_a_communication_point_off_the_instance_time_is_an_error(native_fmus, name):
    unzip, md = native_fmus[name]
    a = Stepper(unzip, md)
    a.run(2)
    with pytest.raises(FMICallException) as err:
        a.fmu.doStep(7.0 * a.h, a.h)
    assert err.value.status == fmi2Error
    a.fmu.doStep(2 * a.h, a.h)  # the instance's own time goes on
    assert a.fmu.getRealStatus(LAST_SUCCESSFUL_TIME) == pytest.approx(3 * a.h)


def _rss_kib() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4


@pytest.mark.parametrize("name", NATIVE_FMUS)
def test_instantiate_and_free_do_not_grow_the_process(native_fmus, name):
    unzip, md = native_fmus[name]

    def cycle():
        s = Stepper(unzip, md, _noisy(md))
        s.run(3)
        s.fmu.terminate()
        s.fmu.freeInstance()

    for _ in range(20):  # warm-up: fmpy's and the allocator's own first allocations
        cycle()
    before = _rss_kib()
    for _ in range(100):
        cycle()
    assert _rss_kib() - before < 512  # KiB over 100 cycles (one instance's memos: 10-100 KiB)
