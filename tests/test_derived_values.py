"""The derived values with one home: the communication step at the drive frequency the drive
loop locks to, and GyroSensor.fmu's electronics parameters from the loop designs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reduced_order import preset, symmetric_modal_model
from reduced_order.analysis.loops import design_electronics
from reduced_order.constants import STEPS_PER_DRIVE_PERIOD
from reduced_order.models.modal_model import communication_step
from reduced_order.models.reductors import imperfect_modal_model
from reduced_order.models.sensor import (
    SensorElectronics,
    gyro_sensor_parameters,
    nominal_calibration,
)
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import parse_perturbations
from reduced_order.physics.presets import PRESETS
from reduced_order.signals import GYRO_SENSOR_PARAMETERS, names

IMPERFECTIONS = ("tether1.width=-0.5%", "tether2.angle=0.3deg", "tether3.skew=0.005deg")


@pytest.fixture(scope="module")
def imperfect_model():
    design = preset("paper")
    return imperfect_modal_model(ImperfectDevice(design, parse_perturbations(IMPERFECTIONS,
                                                                             design)))


@pytest.fixture(scope="module")
def design(paper_model):
    return design_electronics(paper_model)


def test_communication_step_is_one_over_steps_times_frequency():
    assert communication_step(1000.0, 4) == 1.0 / 4000.0
    assert communication_step(14700.0) == 1.0 / (STEPS_PER_DRIVE_PERIOD * 14700.0)
    assert communication_step(14700.0, 32.0) == communication_step(14700.0, 32)
    assert communication_step(14700.0, np.int64(8)) == 1.0 / (8 * 14700.0)


@pytest.mark.parametrize("f_drive", [0.0, -1.0, math.nan, math.inf, "fast", None])
def test_communication_step_refuses_a_frequency_that_is_not_positive_and_finite(f_drive):
    with pytest.raises(ValueError, match="^f_drive_hz must be a positive finite frequency"):
        communication_step(f_drive)


@pytest.mark.parametrize("steps", [0, -32, 3.2, True, math.nan, math.inf, "32", None])
def test_communication_step_refuses_steps_that_are_not_an_integer_of_at_least_one(steps):
    with pytest.raises(ValueError, match=r"^steps_per_period must be an integer >= 1"):
        communication_step(14700.0, steps)


@pytest.mark.parametrize("name", PRESETS)
def test_the_symmetric_drive_frequency_is_the_natural_one_and_the_coupled_one(name):
    """Without coupling the drive loop locks to the natural frequency; the coupled (M, K) gives
    the same to the last bits (MemsGyro.fmu reports the coupled one)."""
    model = symmetric_modal_model(preset(name))
    assert not model.is_coupled
    natural = float(model.natural_frequencies_hz[0])
    assert model.drive_frequency_hz == natural
    assert float(model.coupled_frequencies_hz()[0]) == pytest.approx(natural, rel=4e-16)
    assert model.communication_step() == 1.0 / (STEPS_PER_DRIVE_PERIOD * natural)


def test_an_imperfect_device_steps_at_its_coupled_drive_frequency(imperfect_model):
    assert imperfect_model.is_coupled
    coupled = float(imperfect_model.coupled_frequencies_hz()[0])
    assert imperfect_model.drive_frequency_hz == coupled
    # the coupling moves the drive frequency by more than the master's 1e-9 consistency check
    assert abs(coupled / imperfect_model.natural_frequencies_hz[0] - 1.0) > 1e-9
    assert imperfect_model.communication_step(16) == communication_step(coupled, 16)


def test_the_loop_designs_assume_the_models_communication_step(paper_model, imperfect_model,
                                                                design):
    assert design.step == paper_model.communication_step()
    assert design_electronics(imperfect_model).step == imperfect_model.communication_step()


def test_gyro_sensor_parameters_are_the_electronics_fmus_parameters(design):
    drive, sense = design.drive_parameters(), design.sense_parameters(True)
    p = gyro_sensor_parameters(drive, sense)
    assert set(p) <= set(names(GYRO_SENSOR_PARAMETERS))
    assert p["drive_amplitude_setpoint"] == drive["amplitude_setpoint"] == design.amplitude
    for name in ("lpf_cutoff", "lpf_order"):
        assert p[f"drive_{name}"] == drive[name]
        assert p[name] == sense[name]
    for name in ("agc_kp", "agc_ki"):
        assert p[name] == drive[name]
    for name in ("scale_factor", "rebalance_scale_factor", "force_rebalance", "fr_kp", "fr_ki"):
        assert p[name] == sense[name]
    assert p["force_rebalance"] == 1


def test_gyro_sensor_defaults_are_the_designs_with_the_nominal_calibration():
    from fmu_src.build import gyro_sensor_defaults
    from fmu_src.electronics_build import electronics_defaults

    electronics = electronics_defaults("paper")
    defaults = gyro_sensor_defaults("paper", electronics)
    expected = {**gyro_sensor_parameters(*electronics[:2]), "scale_factor": 0.0,
                "rebalance_scale_factor": 0.0, "force_rebalance": 0}
    assert {k: defaults[k] for k in expected} == expected


def test_the_sensor_electronics_of_gyro_sensor_parameters(paper_model, design):
    """A calibration of 0 is the nominal device's at the setpoint; any other is kept."""
    p = gyro_sensor_parameters(design.drive_parameters(), design.sense_parameters(False))
    sf, k = nominal_calibration(paper_model, design.amplitude)
    e = SensorElectronics.from_parameters({**p, "scale_factor": 0.0,
                                           "rebalance_scale_factor": 0.0}, paper_model)
    assert (e.scale_factor, e.rebalance_scale_factor) == (sf, k)
    assert e.drive_amplitude == design.amplitude and e.force_rebalance is False
    assert (e.drive_lpf_order, e.drive_lpf_cutoff) == design.drive_lpf
    e = SensorElectronics.from_parameters({**p, "scale_factor": 2.0 * sf}, paper_model)
    assert e.scale_factor == 2.0 * sf
