"""Every parameter of every project FMU against its documented range.

The range of a parameter is its ``min`` and ``max`` in the FMU's modelDescription (declared once,
in :mod:`reduced_order.signals` and the metadata of :class:`reduced_order.physics.design.Design`).
The parameters come from the modelDescriptions of the session build, so a parameter added later
is swept too. For each FMU:

* every Real and Integer parameter declares both ends of its range;
* **outside**: just below the minimum, far below it, just above the maximum, far above it (and
  NaN for a Real) give fmi2Error at fmi2ExitInitializationMode, with a log message that names
  the parameter and its range; these fail before any physics, so they are cheap;
* **edges**: each parameter at its minimum and at its maximum (a Boolean false and true), all
  others at their defaults, initialises and takes 20 steps of the default step size with
  fmi2OK and finite outputs. Where the edge breaks an order relation between design fields
  (:data:`~reduced_order.physics.design.FIELD_ORDER`, e.g. ``tether_length < attach_radius``)
  with the defaults, the partners are put at their edges on the same side, where the relation
  holds again. GyroSensor's loop gains are the loop designs of the default device: where an
  edge makes one of its closed loops unstable (the largest gains; the lightest rotors), the
  edge must fail initialisation with the message of that relation instead, and only there
  (:func:`reduced_order.models.sensor.SensorModel.unstable_loop` decides). Each edge builds
  the model, so the edges of MemsGyro and GyroSensor are marked slow.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    fmi2Error,
    fmi2OK,
)
from fmu_slave import logged_slave

from fmu_src.build import FMU_NAMES
from reduced_order.constants import SENSOR_GROWTH_LIMIT
from reduced_order.models.reductors import device_modal_model, symmetric_modal_model
from reduced_order.models.sensor import SensorElectronics, sensor_model
from reduced_order.physics.design import FIELD_ORDER, Design
from reduced_order.physics.imperfect_tethers import deviations_from_parameters
from reduced_order.signals import TETHER_DEVIATIONS

#: the FMUs whose initialisation builds a device model (tens of milliseconds per edge)
HEAVY = ("MemsGyro", "GyroSensor")
STEPS = 20
#: the message of GyroSensor's relation between its loop gains and the device
UNSTABLE = "loop is unstable for this device"
#: the ends of an Integer's value range (int32)
INT_MIN, INT_MAX = -2 ** 31, 2 ** 31 - 1
F_DRIVE = 14700.0  # about the default device's drive frequency [Hz]
W = 2.0 * math.pi * F_DRIVE


# ------------------------------------------------------------------------------ inputs
def _gyro_inputs(t: float) -> dict[str, float]:
    return {"rate_1": 0.01, "rate_2": 0.1, "rate_3": -0.05,
            "torque_1": 1e-12 * math.sin(W * t)}


def _drive_inputs(t: float) -> dict[str, float]:
    return {"theta_1": 0.002 * math.sin(W * t + 0.3)}


def _sense_inputs(t: float) -> dict[str, float]:
    return {"theta_2": 1e-5 * math.cos(W * t), "theta_3": 2e-5 * math.sin(W * t),
            "ref_cos": math.cos(W * t), "ref_sin": math.sin(W * t), "f_est": F_DRIVE}


def _sensor_inputs(t: float) -> dict[str, float]:
    return {"rate_1": 0.01, "rate_2": 0.1, "rate_3": -0.05}


INPUTS: dict[str, Callable[[float], dict[str, float]]] = {
    "MemsGyro": _gyro_inputs, "DriveElectronics": _drive_inputs,
    "SenseElectronics": _sense_inputs, "GyroSensor": _sensor_inputs}


# ------------------------------------------------------------------------------ the FMUs
@dataclass
class Unit:
    """One extraction of an FMU of the session build and its parameters."""

    name: str
    directory: Path
    md: object
    parameters: list
    variables: dict
    step_size: float


@pytest.fixture(scope="module")
def units(fmu_dir, tmp_path_factory) -> dict[str, Unit]:
    out = {}
    for name in FMU_NAMES:
        path = fmu_dir / f"{name}.fmu"
        md = read_model_description(str(path))
        directory = Path(extract(str(path), str(tmp_path_factory.mktemp(f"ranges_{name}"))))
        out[name] = Unit(name, directory, md,
                         [v for v in md.modelVariables if v.causality == "parameter"],
                         {v.name: v for v in md.modelVariables},
                         float(md.defaultExperiment.stepSize))
    return out


class Instance:
    """An fmpy FMU2Slave that collects its log messages ``(instance, status, message)``."""

    def __init__(self, unit: Unit) -> None:
        self.unit = unit
        self.fmu, self.messages = logged_slave(unit.directory, unit.md.guid, unit.name,
                                               f"ranges_{unit.name}")
        self.vr = {name: v.valueReference for name, v in unit.variables.items()}
        self.outputs = [v.valueReference for v in unit.md.modelVariables
                        if v.causality in ("output", "calculatedParameter")]

    def set(self, values: dict) -> None:
        for name, value in values.items():
            kind = self.unit.variables[name].type
            if kind == "Real":
                self.fmu.setReal([self.vr[name]], [float(value)])
            elif kind == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setBoolean([self.vr[name]], [bool(value)])

    def initialise(self, values: dict) -> int:
        """Reset, set ``values`` and initialise; the status of fmi2ExitInitializationMode."""
        self.fmu.reset()
        del self.messages[:]
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(values)
        return _status(self.fmu.exitInitializationMode)

    def errors(self) -> list[str]:
        return [m for _, s, m in self.messages if s >= fmi2Error]

    def free(self) -> None:
        _status(self.fmu.terminate)
        self.fmu.freeInstance()


def _status(call: Callable, *args) -> int:
    """The FMI status of a call through fmpy (which raises for anything worse than warning)."""
    try:
        call(*args)
    except FMICallException as e:
        return e.status
    return fmi2OK


def _number(text: str | None, kind: str) -> float | None:
    if text is None:
        return None
    return float(int(text)) if kind == "Integer" else float(text)


def _range(v) -> tuple[float | None, float | None]:
    """The documented ``(minimum, maximum)`` of a variable (``None``: not declared)."""
    if v.type == "Boolean":
        return 0.0, 1.0
    return _number(v.min, v.type), _number(v.max, v.type)


def _range_text(v) -> str:
    """The range as the FMU's messages give it, e.g. ``[0, 8]`` or ``[1e-06, 0.01] m``."""
    low, high = _range(v)
    unit = "" if v.type != "Real" or v.unit in (None, "1") else f" {v.unit}"
    return f"[{low:.6g}, {high:.6g}]{unit}"


def _outside(v) -> list[float]:
    """Values just and far outside the range of ``v`` that its type can hold."""
    low, high = _range(v)
    if v.type == "Integer":
        values = [low - 1, INT_MIN, high + 1, INT_MAX]
        return sorted({x for x in values if INT_MIN <= x <= INT_MAX and not low <= x <= high})
    return [math.nextafter(low, -math.inf), -1e300, math.nextafter(high, math.inf), 1e300,
            math.nan]


def _edge_values(unit: Unit, v, edge: float) -> dict:
    """The parameter ``v`` at ``edge``, with the partners of a broken order relation moved to
    their edges on the same side (see the module docstring)."""
    values = {v.name: edge}
    side = 0 if edge == _range(v)[0] else 1
    changed = True
    while changed:
        changed = False
        for small, large, _ in FIELD_ORDER:
            if small not in unit.variables or large not in unit.variables:
                continue
            a = values.get(small, float(unit.variables[small].start))
            b = values.get(large, float(unit.variables[large].start))
            if a < b:
                continue
            partner = large if side else small  # the one that did not move yet
            if partner in values:
                partner = small if side else large
            values[partner] = _range(unit.variables[partner])[side]
            changed = True
    return values


def _unstable_sensor(unit: Unit, values: dict) -> bool:
    """Whether GyroSensor's model with ``values`` (others at the defaults) has an unstable loop,
    from :mod:`reduced_order` (the code the FMU vendors)."""
    if unit.name != "GyroSensor":
        return False
    p = {name: v.start for name, v in unit.variables.items() if v.causality == "parameter"}
    p = {k: (float(x) if unit.variables[k].type == "Real" else
             int(x) if unit.variables[k].type == "Integer" else x == "true")
         for k, x in p.items()} | values
    design = Design(**{f.name: float(p[f.name]) for f in Design.parameters()})
    nominal = symmetric_modal_model(design)
    deviations = deviations_from_parameters(design, {s.name: p[s.name]
                                                     for s in TETHER_DEVIATIONS})
    model = device_modal_model(design, deviations)
    e = SensorElectronics.from_parameters(p, nominal)
    return sensor_model(model, e).unstable_loop(SENSOR_GROWTH_LIMIT) is not None


def _sweep_edges(unit: Unit) -> tuple[list[str], list[str]]:
    """Every parameter at both edges: the failures and the edges refused as unstable loops,
    one line each."""
    inst = Instance(unit)
    failures, unstable = [], []
    try:
        for v in unit.parameters:
            low, high = _range(v)
            for edge in (low, high):
                if edge is None:
                    failures.append(f"{v.name}: no documented range")
                    continue
                values = _edge_values(unit, v, edge)
                status = inst.initialise(values)
                if _unstable_sensor(unit, values):
                    if status != fmi2Error or not any(UNSTABLE in m for m in inst.errors()):
                        failures.append(f"{values}: an unstable loop, status {status}, "
                                        f"{inst.messages}")
                    unstable.append(str(values))
                    continue
                if status != fmi2OK:
                    failures.append(f"{values}: initialisation {status} {inst.errors()}")
                    continue
                h, t, bad = unit.step_size, 0.0, None
                for k in range(STEPS):
                    inst.set(INPUTS[unit.name](t))
                    status = _status(inst.fmu.doStep, t, h)
                    y = np.array(inst.fmu.getReal(inst.outputs))
                    if status != fmi2OK or not np.all(np.isfinite(y)):
                        bad = f"step {k}: status {status}, outputs {y} {inst.messages[-3:]}"
                        break
                    t += h
                if bad:
                    failures.append(f"{values}: {bad}")
    finally:
        inst.free()
    return failures, unstable


# ------------------------------------------------------------------------------ tests
@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_parameter_declares_its_range(units, name):
    missing = [v.name for v in units[name].parameters
               if v.type != "Boolean" and None in _range(v)]
    assert not missing, missing
    for v in units[name].parameters:
        low, high = _range(v)
        if v.type != "Boolean":
            assert low <= float(v.start) <= high, (v.name, v.start, low, high)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_values_outside_the_range_fail_initialisation_naming_parameter_and_range(units, name):
    unit = units[name]
    inst = Instance(unit)
    failures = []
    try:
        for v in unit.parameters:
            if v.type == "Boolean" or None in _range(v):
                continue
            text = _range_text(v)
            for value in _outside(v):
                status = inst.initialise({v.name: value})
                named = [m for m in inst.errors() if f"'{v.name}'" in m and text in m]
                if status != fmi2Error or not named:
                    failures.append(f"{v.name} = {value!r}: status {status}, {inst.messages}")
    finally:
        inst.free()
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.slow) if n in HEAVY else n for n in FMU_NAMES])
def test_values_at_the_edges_initialise_and_step(units, name):
    failures, _ = _sweep_edges(units[name])
    assert not failures, f"{len(failures)} edges fail:\n" + "\n".join(failures)


@pytest.mark.parametrize("name,values,needles", [
    ("MemsGyro", {"tether_length": 3e-4},
     ("tether_length (0.0003 m) must be smaller than attach_radius",)),
    ("MemsGyro", {"rotor_outer_radius": 2e-4},
     ("attach_radius (0.00025 m) must be smaller than rotor_outer_radius",)),
    ("MemsGyro", {"Q_tilt_2": 0.05}, ("Q_tilt_2 must be 0 (= Q_tilt) or at least 0.1",)),
    ("MemsGyro", {"tether_width": 1e-6, "tether2_d_width": -1e-6},
     ("'tether2_d_width' must be larger than -tether_width (-1e-06 m)",)),
    ("GyroSensor", {"tether_length": 2.4e-4, "tether3_d_length": 1e-5},
     ("'tether3_d_length' must be smaller than attach_radius - tether_length",)),
    ("GyroSensor", {"agc_kp": 1e-6},
     ("the drive loop is unstable for this device", "agc_kp = 1e-06")),
    ("GyroSensor", {"force_rebalance": True, "fr_ki": 1e-3},
     ("the force-rebalance loop is unstable for this device", "fr_ki = 0.001")),
])
def test_values_that_break_a_relation_fail_initialisation_naming_it(units, name, values,
                                                                     needles):
    inst = Instance(units[name])
    try:
        assert inst.initialise(values) == fmi2Error
        assert any(all(n in m for n in needles) for m in inst.errors()), inst.messages
    finally:
        inst.free()


def test_gyro_sensor_agc_without_integral_gain_holds_an_amplitude_below_the_setpoint(units):
    """``agc_ki = 0`` is proportional control: the drive settles below the setpoint, at
    ``a k / (1 + k)`` for the loop gain ``k`` at zero frequency."""
    unit = units["GyroSensor"]
    inst = Instance(unit)
    try:
        assert inst.initialise({"agc_ki": 0.0, "noise_enabled": False}) == fmi2OK
        h = unit.step_size
        for k in range(20):
            assert _status(inst.fmu.doStep, k * h, h) == fmi2OK
        amplitude = inst.fmu.getReal([inst.vr["drive_amplitude"]])[0]
        setpoint = float(unit.variables["drive_amplitude_setpoint"].start)
        assert 0.5 * setpoint < amplitude < 0.999 * setpoint
    finally:
        inst.free()


def test_shared_parameters_start_at_their_declared_default_in_every_fmu(units):
    """A parameter several FMUs share (the noise densities, corner, ADC step, temperature and
    seed) starts at the one default of its declaration in each of them."""
    from reduced_order import signals

    declared = {s.name: s for group in (signals.MEMS_GYRO_NOISE_PARAMETERS,
                                        signals.SENSE_ELECTRONICS_NOISE_PARAMETERS,
                                        signals.GYRO_SENSOR_NOISE_PARAMETERS)
                for s in group if s.default is not None}
    assert {"temperature", "pickoff_noise", "flicker_corner", "adc_lsb", "noise_seed"} <= set(
        declared)
    seen = 0
    for unit in units.values():
        for v in unit.parameters:
            if v.name in declared:
                assert _number(v.start, v.type) == float(declared[v.name].default), (
                    unit.name, v.name, v.start)
                seen += 1
    assert seen >= 12  # temperature and seed in MemsGyro; the readout in the other three
