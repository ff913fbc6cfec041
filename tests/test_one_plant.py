"""One plant and one readout for every backend: the three-FMU loop and the same loop in-process
give the same noisy record for the same seeds."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from reduced_order import preset
from reduced_order.analysis.loops import design_electronics
from reduced_order.models.electronics import (
    DRIVE_OUTPUTS,
    SENSE_OUTPUTS,
    DriveElectronics,
    SenseElectronics,
)
from reduced_order.models.temperature import device_at_temperature
from system_examples.closed_loop import ClosedLoop
from system_examples.experiment import fmu_paths
from system_examples.profiles import RateProfile, Sine, Step
from system_examples.units import (
    DRIVE_INPUTS,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    SENSE_INPUTS,
    FmuUnit,
    PythonElectronics,
    PythonPlant,
)

#: every noise source on: the Brownian forces, white pickoff noise on both readouts, the sense
#: readout's flicker and an ADC
TEMPERATURE, PICKOFF, CORNER, LSB = 350.0, 3e-9, 50.0, 1e-9
SEEDS = {"plant": 11, "drive": 12, "sense": 13}
#: rates that change every step (a sine) and jump (a step)
PROFILE = RateProfile([Sine(2, 0.4, 300.0), Step(3, 0.002, 0.3)])
T_END = 0.006


#: the loop designs of a model, designed once (python-control, about 1.6 s)
_design = functools.cache(design_electronics)


def _loops(model):
    loops = _design(model)
    sense = {**loops.sense_parameters(False), "flicker_corner": CORNER, "adc_lsb": LSB}
    return loops.drive_parameters(), sense


def _python_units(model, seeds=SEEDS):
    drive, sense = _loops(model)
    noise = {"pickoff_noise": PICKOFF}
    # the plant at the die temperature: MemsGyro.fmu's material at TEMPERATURE
    hot = device_at_temperature(model, preset("paper"), TEMPERATURE)
    return (PythonPlant(hot, noise_seed=seeds["plant"], temperature=TEMPERATURE),
            PythonElectronics(DriveElectronics.from_parameters(drive),
                              noise_seed=seeds["drive"], **noise),
            PythonElectronics(SenseElectronics.from_parameters(
                {k: v for k, v in sense.items() if k in SenseElectronics.PARAMETERS}),
                noise_seed=seeds["sense"], flicker_corner=CORNER, adc_lsb=LSB, **noise))


def _fmu_units(fmu_dir, design, model):
    drive, sense = _loops(model)
    paths = fmu_paths(fmu_dir)
    on = {"noise_enabled": True}
    return (FmuUnit(paths["plant"], PLANT_INPUTS, PLANT_OUTPUTS, instance_name="plant",
                    parameters={**design.parameter_values(), **on, "noise_seed": SEEDS["plant"],
                                "temperature": TEMPERATURE}),
            FmuUnit(paths["drive"], DRIVE_INPUTS, DRIVE_OUTPUTS, instance_name="drive",
                    parameters={**drive, **on, "noise_seed": SEEDS["drive"],
                                "pickoff_noise": PICKOFF}),
            FmuUnit(paths["sense"], SENSE_INPUTS, SENSE_OUTPUTS, instance_name="sense",
                    parameters={**sense, **on, "noise_seed": SEEDS["sense"],
                                "pickoff_noise": PICKOFF}))


def _run(units, h):
    try:
        return ClosedLoop(*units, PROFILE, h).run(T_END)
    finally:
        for u in units:
            u.close()


@pytest.fixture(scope="module")
def records(fmu_dir, paper_design, paper_model):
    h = paper_model.communication_step()
    return (_run(_fmu_units(fmu_dir, paper_design, paper_model), h),
            _run(_python_units(paper_model), h))


def test_in_process_loop_reproduces_the_noisy_fmu_loop(records):
    """Same seeds, same record: every recorded signal within 1e-10 of its full scale."""
    fmu, py = records
    assert list(fmu.data) == list(py.data)
    for name in fmu.data:
        a, b = fmu[name], py[name]
        scale = np.max(np.abs(a))
        assert np.all(np.isfinite(b)), name
        assert np.max(np.abs(a - b)) <= 1e-10 * scale, (name, np.max(np.abs(a - b)) / scale)


@pytest.mark.parametrize("unit", sorted(SEEDS))
def test_each_units_noise_reaches_the_record(records, paper_model, unit):
    """Another seed for one unit alone moves the sense estimates by far more than the agreement
    above: each unit's noise is on and in the record."""
    fmu, _ = records
    h = fmu.time[1] - fmu.time[0]
    other = _run(_python_units(paper_model, {**SEEDS, unit: SEEDS[unit] + 100}), h)
    for name in ("theta_2_I", "rate_2_est"):
        scale = np.max(np.abs(fmu[name]))
        assert np.max(np.abs(fmu[name] - other[name])) > 1e-6 * scale, (unit, name)
