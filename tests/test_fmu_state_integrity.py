"""The FMU state under attack: more than a thousand mutated states per FMU, none accepted.

A state blob carries a checksum, so a flipped bit, a truncation or appended bytes are refused
whatever they hit; a state whose checksum is forged (what a tool that rewrites states can do) is
refused when a value lies outside its documented range: a variable's ``min``/``max`` (inputs,
parameters, the outputs' ranges), the runtime's limit on every other Real value, 0 or 1 for a
Boolean. Each refusal is fmi2Error and leaves the instance bit for bit as its twin that was never
touched; the genuine state still restores bit for bit afterwards.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Error
from fmu_state import CHECKSUM_SIZE, join_state, split_state

from fmu_src.build import FMU_NAMES
from fmu_src.slave_base import VALUE_LIMIT

N_MUTATIONS = 1000  # at least this many per FMU
#: the size of a typical input by its unit
SIGNAL_SCALE = {"rad/s": 0.5, "N.m": 1e-12, "N": 1e-9, "m/s2": 1.0, "rad": 1e-4, "1": 0.4,
                "Hz": 1.5e4, "K": 300.0}


class Instance:
    """An initialised instance of an extracted FMU, stepped with fixed, sane inputs."""

    def __init__(self, unzip: str, md, name: str, start: dict | None = None) -> None:
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.variables = md.modelVariables
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, instanceName=name,
                             modelIdentifier=md.coSimulation.modelIdentifier)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        for key, value in (start or {}).items():
            self.fmu.setReal([self.vr[key]], [value])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.h = float(md.defaultExperiment.stepSize)
        self.k = 0
        inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        self.inputs = [v.valueReference for v in inputs]
        self.scale = [SIGNAL_SCALE[v.unit] for v in inputs]
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]

    def run(self, n: int) -> np.ndarray:
        """``n`` steps with inputs of the size of typical signals; the last outputs."""
        for _ in range(n):
            self.fmu.setReal(self.inputs, [a * (1.0 + math.sin(0.1 * (self.k + j)))
                                           for j, a in enumerate(self.scale)])
            self.fmu.doStep(self.k * self.h, self.h)
            self.k += 1
        return np.array(self.fmu.getReal(self.outputs))

    def state(self) -> bytes:
        s = self.fmu.getFMUstate()
        try:
            return bytes(self.fmu.serializeFMUstate(s))
        finally:
            self.fmu.freeFMUstate(s)

    def set_state(self, blob: bytes) -> int:
        """The status of fmi2SetFMUstate for ``blob``."""
        s = self.fmu.deSerializeFMUstate(blob)
        try:
            self.fmu.setFMUstate(s)
            return 0
        except FMICallException as e:
            return e.status
        finally:
            self.fmu.freeFMUstate(s)

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture(scope="module")
def extracted(fmu_dir, tmp_path_factory) -> dict[str, tuple[str, object]]:
    root = tmp_path_factory.mktemp("state_integrity")
    return {name: (extract(str(fmu_dir / f"{name}.fmu"), unzipdir=str(root / name)),
                   read_model_description(str(fmu_dir / f"{name}.fmu")))
            for name in FMU_NAMES}


def _forged_outside_ranges(blob: bytes, md) -> dict[str, bytes]:
    """States with a valid checksum and one value outside its documented range."""
    magic, header, arrays = split_state(blob)
    names = [entry[0] for entry in header["arrays"]]
    by_vr = {v.valueReference: v for v in md.modelVariables}
    n_real = arrays[names.index("real")].size
    n_integer = arrays[names.index("integer")].size
    out: dict[str, bytes] = {}

    def forge(label: str, array: str, index: int, value: float) -> None:
        k = names.index(array)
        changed = arrays[k].copy()
        changed.flat[index] = value
        out[label] = join_state(magic, header, [*arrays[:k], changed, *arrays[k + 1:]])

    for slot in range(n_real):
        var = by_vr[slot]
        low = -VALUE_LIMIT if var.min is None else float(var.min)
        high = VALUE_LIMIT if var.max is None else float(var.max)
        forge(f"{var.name} above {high:g}", "real", slot, high + max(abs(high), 1.0) * 1e-6)
        forge(f"{var.name} below {low:g}", "real", slot, low - max(abs(low), 1.0) * 1e-6)
        forge(f"{var.name} NaN", "real", slot, math.nan)
    for slot in range(n_integer):
        var = by_vr[n_real + slot]
        # (a range that ends at the end of int32 cannot be left within the state's int32)
        if var.min is not None and int(var.min) > -2 ** 31:
            forge(f"{var.name} below {var.min}", "integer", slot, int(var.min) - 1)
        if var.max is not None and int(var.max) < 2 ** 31 - 1:
            forge(f"{var.name} above {var.max}", "integer", slot, int(var.max) + 1)
    for slot in range(arrays[names.index("boolean")].size):
        for value in (2, -1):
            forge(f"Boolean {slot} = {value}", "boolean", slot, value)
    for name, a in zip(names, arrays):
        if name in ("real", "integer", "boolean") or a.dtype.kind != "f":
            continue
        for index in range(a.size):  # the model's own arrays: the runtime's limit
            forge(f"{name}[{index}] beyond the limit", name, index,
                  (-1) ** index * 2.0 * VALUE_LIMIT)
        forge(f"{name}[0] inf", name, 0, math.inf)
    if header["extra"]:  # a float of the extra values beyond the limit
        extra = json.loads(json.dumps(header["extra"]))
        extra["injected"] = 1e300
        bad = dict(header, extra=extra)
        out["extra value beyond the limit"] = join_state(magic, bad, arrays)
    return out


def _byte_mutations(blob: bytes, rng: np.random.Generator, n: int) -> dict[str, bytes]:
    """Bit flips, random bytes, truncations, appended bytes (the checksum not forged)."""
    out: dict[str, bytes] = {}
    kinds = ("bit", "byte", "truncate", "append")
    for i in range(n):
        kind = kinds[i % len(kinds)]
        data = bytearray(blob)
        if kind == "bit":
            pos = int(rng.integers(len(data)))
            data[pos] ^= 1 << int(rng.integers(8))
            label = f"{i}: bit {pos}"
        elif kind == "byte":
            pos = int(rng.integers(len(data)))
            data[pos] = (data[pos] + 1 + int(rng.integers(255))) % 256
            label = f"{i}: byte {pos}"
        elif kind == "truncate":
            cut = int(rng.integers(len(data)))
            del data[cut:]
            label = f"{i}: truncated at {cut}"
        else:
            extra = rng.integers(256, size=int(rng.integers(1, 65)), dtype=np.uint8).tobytes()
            data += extra
            label = f"{i}: {len(extra)} bytes appended"
        out[label] = bytes(data)
    return out


@pytest.mark.parametrize("name", FMU_NAMES)
def test_mutated_states_are_all_refused_and_leave_the_instance_untouched(extracted, name):
    unzip, md = extracted[name]
    target, twin = Instance(unzip, md, "target"), Instance(unzip, md, "twin")
    for s in (target, twin):
        s.run(20)
    good = target.state()
    assert good == twin.state()

    mutated = _forged_outside_ranges(good, md)
    for other in FMU_NAMES:  # foreign states: another FMU's, and this FMU's own elsewhere
        if other != name:
            foreign = Instance(*extracted[other], "foreign")
            foreign.run(3)
            mutated[f"a {other} state"] = foreign.state()
            foreign.free()
    changed = next(v for v in md.modelVariables
                   if v.causality == "parameter" and v.type == "Real" and float(v.start) > 0)
    other = Instance(unzip, md, "other", {changed.name: float(changed.start) * 1.01})
    other.run(20)
    mutated[f"a state with another {changed.name}"] = other.state()
    other.free()
    n_forged = len(mutated)
    mutated.update(_byte_mutations(good, np.random.default_rng(2026),
                                   max(N_MUTATIONS - n_forged, 600)))
    assert len(mutated) >= N_MUTATIONS

    accepted = [label for label, blob in mutated.items() if target.set_state(blob) != fmi2Error]
    assert accepted == [], f"{len(accepted)} of {len(mutated)} accepted: {accepted[:10]}"
    assert target.state() == twin.state()  # bit for bit untouched
    assert np.array_equal(target.run(5), twin.run(5))  # and so is the trajectory

    # the genuine state restores bit for bit, also after all that
    assert target.set_state(good) == 0
    assert twin.set_state(good) == 0
    assert target.state() == good
    target.k = twin.k = 20  # the time of the genuine state
    assert np.array_equal(target.run(7), twin.run(7))
    target.free()
    twin.free()


def test_a_forged_state_within_the_ranges_is_accepted(extracted):
    """The control: a changed value inside its range, checksum forged, is a valid state (so the
    refusals above come from the checksum and the ranges, not from the forging)."""
    unzip, md = extracted["MemsGyro"]
    target = Instance(unzip, md, "target")
    target.run(5)
    magic, header, arrays = split_state(target.state())
    real = arrays[0].copy()
    rate = next(v for v in md.modelVariables if v.name == "rate_2")
    real[rate.valueReference] = float(rate.max)  # at the edge: inside
    assert target.set_state(join_state(magic, header, [real, *arrays[1:]])) == 0
    assert target.fmu.getReal([rate.valueReference]) == [float(rate.max)]
    target.free()


def test_the_checksum_covers_the_whole_state(extracted):
    unzip, md = extracted["DriveElectronics"]
    target = Instance(unzip, md, "target")
    target.run(3)
    blob = target.state()
    (size,) = struct.unpack_from("<Q", blob, blob.index(b'{"') - 8)
    assert len(blob) > size + CHECKSUM_SIZE
    for pos in (0, len(blob) // 2, len(blob) - CHECKSUM_SIZE - 1, len(blob) - 1):
        flipped = bytearray(blob)
        flipped[pos] ^= 0x01
        assert target.set_state(bytes(flipped)) == fmi2Error, pos
    target.free()
