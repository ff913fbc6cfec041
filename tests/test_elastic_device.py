"""The elastic rotor through the reduced-order model, the electronics, the FMUs and the demo.

The paper device with ``rotor_model = 1`` has its tilt at 13.4 kHz, below the 14.7 kHz drive: a
negative mode split. Below the drive the baseband tilt's static response to a torque is
inverted, so the sense loops (force rebalance, quadrature control) must carry negative gains to
stay negative feedback; the open-loop scale factor changes sign. The imperfect six-dof device
keeps a rigid rotor: combining it with the elastic rotor is refused.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmu_slave import refused_initialisation_log
from test_demo_design import SHORT
from test_native_memsgyro import compare

from fmu_src.native.electronics_data import SENSE_ELECTRONICS
from fmu_src.native.gyrosensor_data import GYRO_SENSOR
from fmu_src.native.memsgyro_data import MEMS_GYRO
from fmu_src.native_build import NATIVE_DIR, build_native_fmu, native_values
from reduced_order import preset
from reduced_order.analysis.loops import design_electronics
from reduced_order.constants import RIGID_ROTOR_STRETCHING
from reduced_order.models.reductors import symmetric_modal_model
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import TetherDeviation
from system_examples.cli import main
from system_examples.demo import run_demo

ELASTIC = {"rotor_model": 1.0}


@pytest.fixture(scope="module")
def elastic():
    """The paper device with the elastic rotor."""
    return preset("paper").replace(**ELASTIC)


def test_the_elastic_tilt_lies_below_the_drive(elastic):
    """The ROM of the elastic paper device: the drive is the rigid rotor's, the tilt pair
    13.4 kHz, the bounce 17.4 kHz."""
    f = symmetric_modal_model(elastic).natural_frequencies_hz
    rigid = symmetric_modal_model(preset("paper")).natural_frequencies_hz
    assert f[0] == rigid[0]
    assert f[1] == f[2] and 13.3e3 < f[1] < 13.5e3 < f[0]
    assert 17.3e3 < f[3] < 17.5e3


def test_sense_loops_below_the_drive_have_negative_gains_and_unit_scale_factor(elastic):
    """Electronics for a negative split: the force-rebalance and quadrature-control gains are
    negative (the inverted baseband spring), the closed loops are stable with DC scale factor 1
    and the same crossover and margins a positive split gets; the open-loop mechanical scale
    factor is negative."""
    loops = design_electronics(symmetric_modal_model(elastic))
    rigid = design_electronics(symmetric_modal_model(preset("paper")))
    fr, qc = loops.force_rebalance, loops.quadrature_control
    assert fr.gains["fr_ki"] < 0.0 and qc.gains["qc_ki"] < 0.0
    assert rigid.force_rebalance.gains["fr_ki"] > 0.0
    assert fr.predictions["closed_loop_stable"] == 1.0
    assert qc.predictions["closed_loop_stable"] == 1.0
    assert fr.predictions["scale_factor"] == pytest.approx(1.0, abs=1e-9)
    assert fr.margins["phase_margin_deg"] > 45.0 and fr.margins["gain_margin_db"] > 6.0
    assert loops.sense_filter.predictions["mechanical_scale_factor"] < 0.0
    assert rigid.sense_filter.predictions["mechanical_scale_factor"] > 0.0


def test_the_imperfect_device_refuses_the_elastic_rotor(elastic):
    with pytest.raises(ValueError, match="rotor is rigid"):
        ImperfectDevice(elastic, (TetherDeviation(width=-1e-8),) + (TetherDeviation(),) * 3)


def test_cli_refuses_tether_deviations_with_the_elastic_rotor(capsys, tmp_path):
    """``coupled`` and ``demo --perturb`` with the elastic rotor: one line, exit 2."""
    assert main(["coupled", "--set", "rotor_model=elastic"]) == 2
    assert main(["demo", "--set", "rotor_model=elastic", "--out", str(tmp_path),
                 "--perturb", "tether1.width=-1%"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("rigid" in line for line in err), err


def test_mems_gyro_refuses_deviations_with_the_elastic_rotor(gyro_fmu):
    log = refused_initialisation_log(gyro_fmu, {"rotor_model": 1, "tether1_d_width": -1e-8})
    assert "rotor is rigid" in log


@pytest.fixture(scope="module")
def elastic_native(tmp_path_factory):
    """``(native MemsGyro.fmu of the elastic paper device, its build-time values)``."""
    values = native_values(MEMS_GYRO, "paper", overrides=ELASTIC)
    path = build_native_fmu(MEMS_GYRO, tmp_path_factory.mktemp("native_elastic"), values,
                            windows=False)
    return path, values


def test_native_mems_gyro_of_the_elastic_rotor_agrees_with_the_python_fmu(gyro_fmu,
                                                                          elastic_native):
    """The elastic device baked into the native MemsGyro.fmu (its mass, stiffness, g and the
    critical damping of the elastic tilt and bounce) against the Python FMU given
    ``rotor_model = 1`` at run time: within 1e-10 of full scale."""
    assert np.max(compare(gyro_fmu, elastic_native,
                          python_start={"rotor_model": 1})) < 1e-10


def test_the_demo_on_the_elastic_rotor_passes(tmp_path, capsys, elastic):
    """The closed loop (python backend, short experiment, both sense modes) on the elastic
    paper device: every criterion passes with the electronics designed for its negative
    split; the imperfect run is skipped, and the report shows the split."""
    res = run_demo(tmp_path, backend="python", experiment=SHORT, progress=False, plots=False,
                   design=elastic, perturbations=None)
    assert res.passed, {k: v for k, v in res.checks.items() if not v.passed}
    fig = res.figures
    assert fig["mode_split_hz"] == pytest.approx(fig["f_tilt_hz"] - fig["f_drive_hz"])
    assert -1400.0 < fig["mode_split_hz"] < -1200.0
    assert res.imperfect is None
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["overrides"] == {"rotor_model": 1.0}


def test_the_c_refusal_is_the_python_text():
    """One refusal of the stretching for an elastic rotor: native_model.h spells the Python
    constant."""
    header = (NATIVE_DIR / "native_model.h").read_text()
    body = header.split("#define RIGID_ROTOR_STRETCHING", 1)[1].split("\n/*", 1)[0]
    assert "".join(re.findall(r'"([^"]*)"', body)) == RIGID_ROTOR_STRETCHING


@pytest.mark.parametrize("spec", [SENSE_ELECTRONICS,
                                  pytest.param(GYRO_SENSOR, marks=pytest.mark.slow)],
                         ids=lambda s: s.name)
def test_native_fmus_of_the_elastic_rotor_refuse_the_stretching(spec, tmp_path):
    """Built for the elastic device, the native SenseElectronics and GyroSensor have no
    operating point with the stretching: geometric_nonlinearity fails initialisation with the
    one refusal; without it they run (their default experiment)."""
    values = native_values(spec, "paper", overrides=ELASTIC)
    path = build_native_fmu(spec, tmp_path, values, windows=False)
    log = refused_initialisation_log(path, {"geometric_nonlinearity": 1})
    assert RIGID_ROTOR_STRETCHING in log
    record = simulate_fmu(str(path))
    assert all(np.all(np.isfinite(record[name])) for name in record.dtype.names)
