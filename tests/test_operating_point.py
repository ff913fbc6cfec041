"""The operating point with the tethers' stretching: drive frequency, scale factor, calibration.

* the small-amplitude limit of the open-loop scale-factor ratio is ``1 + c a^2`` with ``c`` from
  the closed-form first-order terms (the rod's K3/K1, the tensioned tilt's geometric stiffness),
  the force-rebalance ratio is the backbone's ``f_D(A) / f_D(0)``;
* the harmonic balance of the operating point against two other routes: the baseband sensor
  model (GyroSensor's matrices, the modulation as an envelope-conjugate coupling) and the
  python-control sense path of the loop design (the modulation as a feedback);
* the carrier-level co-simulation (MemsGyro.fmu with ``geometric_nonlinearity`` and the
  electronics FMUs) reads the harmonic balance's scale factor at 1 and 2 mrad, and GyroSensor.fmu
  with the option reads what the carrier loop reads (linear calibration) and 1 (its own);
* the electronics FMUs' option: a calibration left at its start value is the operating point's.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmu_slave import initialized_slave

from reduced_order.analysis import backbone as bb
from reduced_order.analysis.loops import design_electronics
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.models.electronics import DRIVE_OUTPUTS, SENSE_OUTPUTS
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.modal_model import communication_step
from reduced_order.models.operating_point import harmonic_balance_scale_factor, operating_point
from reduced_order.models.sensor import (
    SensorElectronics,
    gyro_sensor_parameters,
    nominal_calibration,
    sensor_model,
)
from reduced_order.physics import nonlinear_tether as nt
from reduced_order.physics.design import section_properties
from system_examples.closed_loop import ClosedLoop
from system_examples.profiles import Ramp, RateProfile
from system_examples.sensor_study import run_sensor
from system_examples.units import (
    DRIVE_INPUTS,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    SENSE_INPUTS,
    FmuUnit,
)


@pytest.fixture(scope="module")
def terms(paper_design):
    return geometric_nonlinearity(paper_design)


@pytest.fixture(scope="module")
def loops(paper_model):
    """The default (linear) electronics design: the loop gains of the sensor models."""
    return design_electronics(paper_model)


def dc_rate_gain(sensor) -> float:
    """DC gain rate_2 -> rate_2_est of a baseband sensor model [1]."""
    live = sensor.live_states
    x = np.linalg.solve(sensor.A[np.ix_(live, live)], -sensor.B_u[live, 1])
    return float(sensor.C[0, live] @ x)


# ------------------------------------------------------------------------ closed forms
def test_small_amplitude_ratio_is_the_first_order_closed_form(paper_design, paper_model, terms):
    """a = 1e-5 rad: (SF / Re S - 1) / a^2 is the first-order coefficient from the closed-form
    terms within 1e-3 (measured 2e-5): d1 = K3 / K1 of the rod (drive f_D = f_D(0) (1 + 3 d1
    a^2 / 8)), t1 = E A c G_tilt / K_tilt (mean and 2 f_D parts t1 a^2 / 2 each), the in-phase
    tilt at K (1 + t1 a^2 / 4), the quadrature one at K (1 + 3 t1 a^2 / 4), damping exact; the
    force-rebalance ratio - 1 is 3 d1 a^2 / 8 to the same accuracy."""
    d = paper_design
    m = paper_model
    d1 = nt.drive_cubic_stiffness(d) / terms.torque_coefficients[0]
    sec = section_properties(d)
    R, L = d.attach_radius, d.tether_length
    b = nt._out_of_plane(d)
    geo_tilt = (2 * (2 * nt.tensioned_solution(b, 0.0, (-R, 1.0)).stretch - R)
                + 2 * (sec.I1 + sec.I2) / (sec.A * L))
    t1 = geo_tilt * d.youngs_modulus * sec.A * nt.drive_stretch_coefficient(d) \
        / nt.tilt_stiffness(d, 0.0)
    M, C, K = m.mass[2], m.damping[2], m.stiffness[2]
    w0 = 2 * np.pi * m.natural_frequencies_hz[0]
    D, cw = K - M * w0**2, C * w0
    dw = 3 * d1 / 8  # d ln w / d a^2
    d_dc = K * t1 / 4 - 2 * M * w0**2 * dw  # d (K_mean - K_2/2 - M w^2) / d a^2
    d_ds = 3 * K * t1 / 4 - 2 * M * w0**2 * dw
    c = dw + d_ds / D - (D * d_dc + D * d_ds + 2 * cw * cw * dw) / (D * D + cw * cw)
    a = 1e-5
    p = operating_point(m, terms, a)
    assert (p.scale_factor_ratio - 1) / a**2 == pytest.approx(c, rel=1e-3)
    assert (p.rebalance_scale_factor_ratio - 1) / a**2 == pytest.approx(dw, rel=1e-3)
    assert c > 1e4  # the scale factor moves seven times faster than the drive frequency


def test_force_rebalance_ratio_is_the_backbone_frequency_ratio(paper_model, terms):
    """g a w_D(a) / (g a w_D(0)) is f_D(A) / f_D(0) of the backbone's exact period at the
    orbit's peak A (1e-12); the peak is above the AGC's fundamental a by the third harmonic
    (6.3e-4 at 2 mrad) and is a itself with ``peak=True``."""
    rod = bb.DriveCurve("rod", terms.theta_max, terms.torque_coefficients, np.zeros(1), 0.0)
    for a in (0.001, DRIVE_AMPLITUDE, 0.005):
        p = operating_point(paper_model, terms, a)
        assert p.rebalance_scale_factor_ratio == pytest.approx(
            float(rod.frequency_ratio(p.peak_amplitude_rad)), rel=1e-12)
        assert p.drive_frequency_ratio == pytest.approx(p.rebalance_scale_factor_ratio,
                                                        rel=1e-12)
        q = operating_point(paper_model, terms, p.peak_amplitude_rad, peak=True)
        assert q.amplitude_rad == pytest.approx(a, rel=1e-13)
        assert q.scale_factor == pytest.approx(p.scale_factor, rel=1e-12)
    p = operating_point(paper_model, terms, DRIVE_AMPLITUDE)
    assert p.peak_amplitude_rad / DRIVE_AMPLITUDE - 1 == pytest.approx(6.3e-4, rel=0.02)


def test_harmonic_balance_without_stiffening_is_the_linear_calibration(paper_model):
    """No stiffening, no modulation: the 2 x 2 harmonic balance is Re[g a w H_T] (1e-14)."""
    m = paper_model
    w = 2 * np.pi * m.natural_frequencies_hz[0]
    sf = harmonic_balance_scale_factor(m.mass[2], m.damping[2], m.stiffness[2], 0.0, w,
                                       m.coriolis_gain(DRIVE_AMPLITUDE, w))
    assert sf == pytest.approx(nominal_calibration(m, DRIVE_AMPLITUDE)[0], rel=1e-14)


def test_the_tilt_is_parametrically_excited_near_the_tongue(paper_model, terms):
    """Up to a peak of 9.43 mrad the harmonic balance has a steady in-phase tilt; beyond it
    (the drive at 16.95 kHz, the tilt's mean 17.64 kHz and its 2 f_D modulation 15 %) the tilt is
    in the first parametric tongue, which has no steady scale factor (its calibration raises)."""
    assert operating_point(paper_model, terms, 0.0094, peak=True).tilt_stable
    p = operating_point(paper_model, terms, 0.0095, peak=True)
    assert not p.tilt_stable and np.isnan(p.scale_factor)
    with pytest.raises(ValueError, match="parametric resonance"):
        _ = p.calibration


# ----------------------------------------------------------------- three routes agree
def test_baseband_sensor_and_loop_design_reproduce_the_harmonic_balance(paper_model, terms,
                                                                       loops):
    """The baseband sensor model with the stretching (GyroSensor's mechanics: the drive at
    f_D(a), the envelope coupled with its conjugate) reads the harmonic balance's ratio with
    the linear calibration and 1 with the operating point's, open loop and force rebalance, at
    1 and 2 mrad (1e-12); the python-control loop design at the operating point (the
    modulation as a feedback of the demodulated tilt) predicts a calibrated DC scale factor of
    1 (1e-12)."""
    for amplitude in (0.001, DRIVE_AMPLITUDE):
        p = operating_point(paper_model, terms, amplitude)
        for fr, ratio in ((0, p.scale_factor_ratio), (1, p.rebalance_scale_factor_ratio)):
            reading_linear, reading_own = _sensor_readings(paper_model, terms, loops,
                                                           amplitude, fr)
            assert reading_linear == pytest.approx(ratio, rel=1e-12)
            assert reading_own == pytest.approx(1.0, rel=1e-12)
    at = design_electronics(paper_model, DRIVE_AMPLITUDE, nonlinearity=terms)
    p = operating_point(paper_model, terms, DRIVE_AMPLITUDE)
    assert at.operating_point.scale_factor == p.scale_factor
    assert at.sense_parameters()["scale_factor"] == p.scale_factor
    assert at.drive_parameters()["f_center"] == pytest.approx(p.drive_frequency_hz, rel=1e-12)
    for mode in ("open_loop", "force_rebalance"):
        assert at.sense_predictions(mode)["rate_2"]["scale_factor"] == pytest.approx(1.0,
                                                                                     rel=1e-12)


def _sensor_readings(model, terms, loops, amplitude: float, fr: int) -> tuple[float, float]:
    """DC rate readings of the baseband sensor with the stretching: linear calibration, own."""
    par = {**gyro_sensor_parameters(loops.drive_parameters(), loops.sense_parameters(fr)),
           "drive_amplitude_setpoint": amplitude, "scale_factor": 0.0,
           "rebalance_scale_factor": 0.0}
    linear = SensorElectronics.from_parameters(par, model)
    own = SensorElectronics.from_parameters(par, model, terms)
    return (dc_rate_gain(sensor_model(model, linear, nonlinearity=terms)),
            dc_rate_gain(sensor_model(model, own, nonlinearity=terms)))


# ---------------------------------------------------------------- the carrier-level loop
T_RAMP, RAMP_S, T_END, SETTLE_S = 0.015, 0.003, 0.035, 0.008


def carrier_run(fmu_dir, amplitude: float, drive: dict, sense: dict):
    """MemsGyro.fmu with the stretching and the electronics FMUs, rate_2 ramped to 1 rad/s."""
    plant = FmuUnit(fmu_dir / "MemsGyro.fmu", PLANT_INPUTS, PLANT_OUTPUTS,
                    {"geometric_nonlinearity": True}, instance_name=f"plant{amplitude}")
    units = [plant]
    try:
        units.append(FmuUnit(fmu_dir / "DriveElectronics.fmu", DRIVE_INPUTS, DRIVE_OUTPUTS,
                             {"amplitude_setpoint": amplitude, **drive},
                             instance_name=f"drive{amplitude}"))
        units.append(FmuUnit(fmu_dir / "SenseElectronics.fmu", SENSE_INPUTS, SENSE_OUTPUTS,
                             sense, instance_name=f"sense{amplitude}"))
        used = float(units[2].get(["scale_factor"])[0])
        h = communication_step(float(plant.get(["f_drive"])[0]))
        run = ClosedLoop(*units, PROFILE, h).run(T_END)
    finally:
        for u in units:
            u.close()
    return run, used


PROFILE = RateProfile([Ramp(2, T_RAMP, T_RAMP + RAMP_S, 1.0)])


def step_reading(run) -> float:
    """Change of rate_2_est per rad/s of rate_2 (window after the ramp minus before)."""
    t, y = run.time, run["rate_2_est"]
    before = (t >= T_RAMP - 0.003) & (t < T_RAMP)
    after = t >= T_RAMP + RAMP_S + SETTLE_S
    return float(np.mean(y[after]) - np.mean(y[before]))


def test_carrier_loop_and_gyro_sensor_read_the_operating_point(fmu_dir, paper_design,
                                                               paper_model, terms):
    """Open loop, MemsGyro.fmu with geometric_nonlinearity, 35 ms, rate_2 ramped to 1 rad/s
    over 3 ms at 15 ms, read 8 ms after the ramp (about 5 s):

    * 2 mrad, the electronics FMUs with geometric_nonlinearity at their defaults: they lock
      to f_D(a) of the operating point within 5e-6 (measured 2.0e-6) and read 1 within 0.5 %
      (measured 0.99996); the same run with the linear calibration (rate_2_est SF_used / Re S,
      what an open-loop sense chain calibrated with Re S reads) reads the harmonic balance's
      ratio, in 1.045-1.067 and within 0.5 % of it and of the backbone's row (measured 1.05600
      against 1.05604 and 1.05597);
    * 1 mrad, the electronics at the linear calibration set explicitly: in 1.010-1.018 and the
      harmonic balance's within 0.5 % (measured 1.01341 against 1.01352);
    * GyroSensor.fmu with geometric_nonlinearity on the same profile reads the carrier loop's
      ratio with the linear calibration within 0.5 % (measured 1.05595) and 1 with its default
      calibration (0) within 0.5 % (0.99992); off it reads 1 with the linear model (0.99992),
      bit for bit as when the option is not given."""
    sf_lin = nominal_calibration(paper_model, DRIVE_AMPLITUDE)[0]
    p = operating_point(paper_model, terms, DRIVE_AMPLITUDE)
    run, used = carrier_run(fmu_dir, DRIVE_AMPLITUDE, {"geometric_nonlinearity": True},
                            {"geometric_nonlinearity": True})
    assert used == pytest.approx(p.scale_factor, rel=1e-12)
    lock = run["f_est"][run.time >= T_RAMP - 0.003]
    assert np.mean(lock) / p.drive_frequency_hz - 1 == pytest.approx(0.0, abs=5e-6)
    reading = step_reading(run)
    assert reading == pytest.approx(1.0, abs=5e-3)
    ratio = reading * used / sf_lin  # what the linear calibration reads
    assert 1.045 <= ratio <= 1.067
    assert ratio == pytest.approx(p.scale_factor_ratio, rel=5e-3)
    row = next(q for q in bb.backbone(paper_design, fe_elements=None).backbone
               if q.amplitude_rad == DRIVE_AMPLITUDE)
    assert ratio == pytest.approx(row.scale_factor_ratio, rel=5e-3)

    a1 = 0.001
    run1, _ = carrier_run(fmu_dir, a1, {}, {"scale_factor": nominal_calibration(paper_model,
                                                                                 a1)[0]})
    ratio1 = step_reading(run1)
    assert 1.010 <= ratio1 <= 1.018
    assert ratio1 == pytest.approx(operating_point(paper_model, terms, a1).scale_factor_ratio,
                                   rel=5e-3)

    def sensor(parameters: dict, name: str) -> float:
        return step_reading(run_sensor(fmu_dir / "GyroSensor.fmu", PROFILE, T_END, 1e-4,
                                       {"noise_enabled": False, **parameters}, name))

    assert sensor({"geometric_nonlinearity": True, "scale_factor": sf_lin}, "nl_lin") \
        == pytest.approx(ratio, rel=5e-3)
    assert sensor({"geometric_nonlinearity": True}, "nl_own") == pytest.approx(1.0, abs=5e-3)
    off = run_sensor(fmu_dir / "GyroSensor.fmu", PROFILE, T_END, 1e-4,
                     {"noise_enabled": False, "geometric_nonlinearity": False}, "off")
    default = run_sensor(fmu_dir / "GyroSensor.fmu", PROFILE, T_END, 1e-4,
                         {"noise_enabled": False}, "default")
    for k in ("rate_2_est", "rate_3_est", "drive_amplitude"):
        np.testing.assert_array_equal(off[k], default[k])
    assert step_reading(off) == pytest.approx(1.0, abs=5e-3)


# ------------------------------------------------------------ the electronics' option
def test_electronics_option_takes_the_operating_point_unless_set(fmu_dir, paper_model, terms):
    """DriveElectronics.fmu and SenseElectronics.fmu: with geometric_nonlinearity a calibration
    left at its start value reads back the operating point's at the default setpoint (f_D(a),
    SF, g a w_D(a); 1e-12), an explicit value is kept, and off the start value is the linear
    calibration."""
    p = operating_point(paper_model, terms, DRIVE_AMPLITUDE)
    linear_sf, linear_k = nominal_calibration(paper_model, DRIVE_AMPLITUDE)
    cases = [("DriveElectronics", {"f_center": p.drive_frequency_hz},
              {"f_center": paper_model.natural_frequencies_hz[0]}),
             ("SenseElectronics", {"scale_factor": p.scale_factor,
                                   "rebalance_scale_factor": p.rebalance_scale_factor},
              {"scale_factor": linear_sf, "rebalance_scale_factor": linear_k})]
    for name, at_point, linear in cases:
        path = fmu_dir / f"{name}.fmu"
        for tag, start, expected in (("on", {"geometric_nonlinearity": True}, at_point),
                                     ("off", {}, linear)):
            slave, vr = initialized_slave(path, f"{name}{tag}", start)
            got = slave.getReal([vr[k] for k in expected])
            slave.terminate()
            slave.freeInstance()
            np.testing.assert_allclose(got, list(expected.values()), rtol=1e-12)
        explicit = {k: 1.5 * v for k, v in linear.items()}
        slave, vr = initialized_slave(path, f"{name}set", {"geometric_nonlinearity": True,
                                                           **explicit})
        got = slave.getReal([vr[k] for k in explicit])
        slave.terminate()
        slave.freeInstance()
        np.testing.assert_allclose(got, list(explicit.values()), rtol=1e-15)
