"""Closed loop: electronics FMUs, fmpy co-simulation, the demo's criteria (shortened)."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
import strict_json
from fmpy.fmi1 import FMICallException

from fmu_src.checks import fmpy_validate, fmutool_check
from fmu_src.electronics_build import electronics_defaults
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.models.electronics import (
    DRIVE_OUTPUTS,
    SENSE_OUTPUTS,
    DriveElectronics,
    SenseElectronics,
)
from system_examples.demo import CRITERIA, run_demo
from system_examples.experiment import Experiment, paper_design, run_experiment
from system_examples.loop_analysis import settling_time, sine_response, step_bandwidth
from system_examples.profiles import Ramp, RateProfile, Sine, Step, parse_profile
from system_examples.report import results_table
from system_examples.units import DRIVE_INPUTS, SENSE_INPUTS, FmuUnit

#: the demo's experiment, shortened: lock for 10 ms, rate_2 steps at 10 ms, rate_3 at 35 ms, end
#: at 60 ms, each step's window 10 ms after it. At the default 2 mrad drive a rate step's
#: angular-acceleration kick rings the tilt with 50 times the Coriolis tilt per rad/s,
#: so the steps keep the demo's 25 ms apart (the ring decays as exp(-t / 19.6 ms); 15 ms apart its
#: residue raised the next step's measured bandwidth by 2.2 %) and the windows start after the
#: force-rebalance transient it leaves on the other axis (2.7 % of the step 7.5 ms after it, 8e-4
#: from 10 ms on)
SHORT = Experiment(t_first=0.010, t_second=0.035, t_end=0.060, settle_s=0.010,
                   lock_window_s=0.0025)
ELECTRONICS = ("DriveElectronics", "SenseElectronics")


def assert_criteria(res: dict) -> None:
    # Note: the demo's "zero_rate_symmetry" criterion (|zero-rate output / step| < 0.1 %)
    # is, for the symmetric device, zero by construction (no quadrature or coupling source):
    # it is a symmetry check of the co-simulation, not a bias measurement. The imperfect
    # device's zero-rate output is compared with its prediction in test_imperfect_closed_loop.
    failed = {k: v for k, v in res["checks"].items() if not v["passed"]}
    assert not failed, failed
    assert res["passed"]


# ----------------------------------------------------------------------------- analysis helpers
def test_profiles_and_parser():
    p = parse_profile("step:2:0.01:1.5+ramp:3:0:0.01:2+sine:1:0.5:100:0.002")
    assert p.rates(0.005) == pytest.approx((0.5 * math.sin(2 * math.pi * 100 * 0.003), 0.0, 1.0))
    assert p.rates(0.02) == pytest.approx((0.5 * math.sin(2 * math.pi * 100 * 0.018), 1.5, 2.0))
    assert not p.piecewise_constant and RateProfile([Step(2, 0.0, 1.0)]).piecewise_constant
    assert parse_profile(p.describe()).rates(0.0123) == pytest.approx(p.rates(0.0123))
    assert parse_profile("zero").rates(1.0) == (0.0, 0.0, 0.0)
    for bad in ("step:4:0:1", "ramp:2:0.1:0.05:1", "sine:2:1:-5", "spin:2:1", "step:2:x:1"):
        with pytest.raises(ValueError):
            parse_profile(bad)
    assert [s.axis for s in (p + RateProfile([Step(3, 0.0, 1.0)])).steps()] == [3, 2]
    assert Ramp(2, 0.0, 1.0, 2.0).value(0.25) == 0.5 and Sine(3, 1.0, 1.0).value(0.25) == 1.0


def test_step_bandwidth_and_settling_of_known_systems():
    # first order 1/(tau s + 1), sampled: |H| = 10^(-3/20) at sqrt(10^0.3 - 1) / (2 pi tau), the
    # -3 dB point of control.bandwidth (0.24 % below the half-power 1 / (2 pi tau))
    tau, h = 1e-3, 2e-6
    t = np.arange(0, 0.02, h)
    y = 2.0 * (1 - np.exp(-t / tau))
    assert step_bandwidth(t, y, 2.0) == pytest.approx(math.sqrt(10**0.3 - 1) / (2 * math.pi * tau),
                                                      rel=1e-3)
    assert settling_time(t, y, 2.0, 0.01) == pytest.approx(tau * math.log(100), rel=1e-3)
    g = sine_response(t, 3.0 * np.sin(2 * math.pi * 200 * t + 0.4) + 1.0, 200.0)
    assert abs(g) == pytest.approx(3.0) and np.angle(g / -1j) == pytest.approx(0.4)
    # second order with a +6 dB peak (zeta = 0.25): the gain leaves +-3 dB on the rise, where
    # (1 - x)^2 + 4 zeta^2 x = 10^(-3/10), x = (f / f_n)^2
    wn, zeta = 2 * math.pi * 200.0, 0.25
    wd = wn * math.sqrt(1 - zeta**2)
    t2 = np.arange(0, 0.1, 1e-5)  # settled: 31 decay times
    y2 = 1.0 - np.exp(-zeta * wn * t2) * (np.cos(wd * t2) + zeta * wn / wd * np.sin(wd * t2))
    b = 1 - 2 * zeta**2
    x = b - math.sqrt(b * b - (1 - 10 ** (-3 / 10)))
    assert step_bandwidth(t2, y2, 1.0) == pytest.approx(200.0 * math.sqrt(x), rel=1e-3)


# ----------------------------------------------------------------------------- pure python loop
def test_python_closed_loop_meets_criteria(tmp_path):
    result = run_demo(tmp_path, backend="python", experiment=SHORT, progress=False, plots=False)
    res = result.to_dict()  # the JSON of results.json
    assert_criteria(res)
    assert abs(res["lock_error_relative"]) < 1e-4
    assert res["settling_time_s"] == pytest.approx(res["settling_time_predicted_s"], rel=0.05)
    for mode in ("open_loop", "force_rebalance"):
        for ax in ("rate_2", "rate_3"):
            assert res["bandwidth_hz_measured"][mode][ax] == pytest.approx(
                res["bandwidth_hz_predicted"][mode][ax], rel=0.02)
    assert "PASS" in results_table(result) and result.passed


def test_python_loop_follows_the_linear_prediction():
    """The sampled loop tracks the python-control step responses of the designs."""
    import control

    _, design = paper_design()
    for mode in ("open_loop", "force_rebalance"):
        r, _ = run_experiment(mode, "python", SHORT)
        t0 = SHORT.t_first
        sel = (r.time >= t0) & (r.time < SHORT.t_second)
        tt = r.time[sel] - t0
        sysp = (design.sense_filter.paths["rate_2"] if mode == "open_loop" else
                design.force_rebalance.full_closed_loop[["rate_2_est"], ["rate_2"]])
        yp = np.asarray(control.step_response(sysp, tt).outputs).ravel() * SHORT.rate_step
        assert np.max(np.abs(r["rate_2_est"][sel] - yp)) < 3e-3 * SHORT.rate_step, mode


# ----------------------------------------------------------------------------- the FMUs
@pytest.mark.parametrize("name", ELECTRONICS)
def test_electronics_fmus_pass_checks(fmu_dir, name):
    path = fmu_dir / f"{name}.fmu"
    assert fmpy_validate(path) == []
    ok, report = fmutool_check(path)
    assert ok, report


@pytest.mark.parametrize("name", ELECTRONICS)
def test_model_description_contract(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        names = z.namelist()
    svs = root.find("ModelVariables")
    variables = {sv.get("name"): sv for sv in svs}
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    for sv in svs:
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in units, sv.get("name")
        else:  # FMI 2.0 Integer and Boolean carry no unit: the switches and the filter order
            assert sv.get("name") in ("lpf_order", "force_rebalance", "quadrature_control",
                                      "noise_enabled", "noise_seed",
                                      "geometric_nonlinearity"), sv.get("name")
    inputs, outputs = ((DRIVE_INPUTS, DRIVE_OUTPUTS) if name.startswith("Drive")
                       else (SENSE_INPUTS, SENSE_OUTPUTS))
    assert [n for n, sv in variables.items() if sv.get("causality") == "input"] == list(inputs)
    assert [n for n, sv in variables.items() if sv.get("causality") == "output"] == list(outputs)
    ms = root.find("ModelStructure")
    outs = ms.find("Outputs")
    assert len(outs) == len(outputs)
    for u in outs:  # no direct feedthrough
        assert u.get("dependencies") == ""
    assert ms.find("InitialUnknowns") is not None
    assert root.find("DefaultExperiment") is not None
    # parameter defaults are the python-control designs; the FMU ships its model code
    drive, sense, _ = electronics_defaults()
    defaults = drive if name.startswith("Drive") else sense
    cls = DriveElectronics if name.startswith("Drive") else SenseElectronics
    for p in cls.PARAMETERS:
        start = variables[p][0].get("start")  # Real, Integer or Boolean
        value = {"true": 1.0, "false": 0.0}[start] if start in ("true", "false") else float(start)
        assert value == pytest.approx(float(defaults[p]), rel=1e-15), p
    assert any(n.endswith("/electronics.py") and "_model_" in n for n in names)


@pytest.mark.slow
def test_fmu_closed_loop_meets_criteria_and_matches_python(tmp_path, fmu_dir):
    res = run_demo(tmp_path / "demo", backend="fmu", fmu_dir=fmu_dir, experiment=SHORT,
                   progress=False, plots=True).to_dict()
    assert_criteria(res)
    for key in ("f_drive_hz", "drive_frequency_hz", "amplitude_setpoint_rad", "drive_amplitude_rad",
                "settling_time_s", "settling_time_predicted_s"):
        assert isinstance(res[key], float) and math.isfinite(res[key]), key
    for key in ("scale_factor_measured", "scale_factor_predicted", "cross_axis_ratio",
                "bias_rad_s", "bandwidth_hz_measured", "bandwidth_hz_predicted"):
        assert set(res[key]) == {"open_loop", "force_rebalance"}, key
        for mode in res[key].values():
            assert set(mode) == {"rate_2", "rate_3"}, key
    files = [Path(p) for p in res["files"]["csv"] + res["files"]["png"] + [res["files"]["json"]]]
    assert all(p.is_file() and p.stat().st_size > 1000 for p in files)
    assert strict_json.loads(Path(res["files"]["json"]).read_text())["passed"] is True
    py = run_demo(tmp_path / "py", backend="python", experiment=SHORT, progress=False,
                  plots=False).to_dict()
    for mode in ("open_loop", "force_rebalance"):
        for ax in ("rate_2", "rate_3"):
            assert res["scale_factor_measured"][mode][ax] == pytest.approx(
                py["scale_factor_measured"][mode][ax], rel=1e-9)
    assert res["settling_time_s"] == pytest.approx(py["settling_time_s"], rel=1e-9)


def _drive_unit(fmu_dir, **params):
    return FmuUnit(fmu_dir / "DriveElectronics.fmu", DRIVE_INPUTS, DRIVE_OUTPUTS,
                   parameters=params or None, instance_name="drive_test")


def _sense_unit(fmu_dir, **params):
    return FmuUnit(fmu_dir / "SenseElectronics.fmu", SENSE_INPUTS, SENSE_OUTPUTS,
                   parameters=params or None, instance_name="sense_test")


def _synthetic(k: int, h: float, f: float) -> tuple[float, float, float]:
    phi = 2 * math.pi * f * k * h
    return 0.01 * math.sin(phi + 0.05), 1e-6 * math.cos(phi), math.cos(phi)


def test_fmu_state_restore_repeats_trajectory(fmu_dir):
    f = float(paper_design()[0].natural_frequencies_hz[0])
    h = 1 / (32 * f)
    for make, inputs in ((_drive_unit, lambda k: [_synthetic(k, h, f)[0]]),
                         (lambda d: _sense_unit(d, force_rebalance=1.0),
                          lambda k: [0.0, _synthetic(k, h, f)[1], _synthetic(k, h, f)[2],
                                     math.sin(2 * math.pi * f * k * h), f])):
        u = make(fmu_dir)
        try:
            for k in range(300):
                u.set_inputs(inputs(k))
                u.do_step(k * h, h)
            state = u.fmu.getFMUState()
            blob = u.fmu.serializeFMUState(state)
            run = []
            for k in range(300, 500):
                u.set_inputs(inputs(k))
                u.do_step(k * h, h)
                run.append(u.get_outputs())
            for restore in (lambda: u.fmu.setFMUState(state),
                            lambda: u.fmu.setFMUState(u.fmu.deserializeFMUState(blob))):
                restore()
                again = []
                for k in range(300, 500):
                    u.set_inputs(inputs(k))
                    u.do_step(k * h, h)
                    again.append(u.get_outputs())
                assert np.array_equal(np.array(again), np.array(run))
            assert np.ptp(np.array(run), axis=0).max() > 0
            u.fmu.freeFMUState(state)
        finally:
            u.close()


def test_nan_input_rejected_and_state_unchanged(fmu_dir):
    for u, good in ((_drive_unit(fmu_dir), [1e-3]),
                    (_sense_unit(fmu_dir), [1e-7, 1e-7, 1.0, 0.0, 14700.0])):
        try:
            for k in range(20):
                u.set_inputs(good)
                u.do_step(k * 1e-6, 1e-6)
            before = u.get_outputs()
            bad = list(good)
            bad[0] = float("nan")
            u.set_inputs(bad)
            with pytest.raises(FMICallException):
                u.do_step(20e-6, 1e-6)
            assert u.get_outputs() == before
            u.set_inputs(good)
            u.do_step(20e-6, 1e-6)
            assert u.get_outputs() != before
        finally:
            u.close()


def test_two_drive_instances_with_different_parameters_are_independent(fmu_dir):
    a = _drive_unit(fmu_dir, f_center=14000.0)
    b = _drive_unit(fmu_dir, f_center=15000.0)
    try:
        for k in range(10):
            for u in (a, b):
                u.set_inputs([0.0])
                u.do_step(k * 1e-6, 1e-6)
        i = list(DRIVE_OUTPUTS).index("f_est")
        assert a.get_outputs()[i] == 14000.0 and b.get_outputs()[i] == 15000.0
    finally:
        a.close()
        b.close()


BAD = [("DriveElectronics", "amplitude_setpoint", -0.01), ("DriveElectronics", "lpf_order", 9),
       ("DriveElectronics", "torque_limit", 0.2), ("SenseElectronics", "lpf_order", 0),
       ("SenseElectronics", "scale_factor", float("inf")), ("SenseElectronics", "lpf_cutoff", -1.0)]


def test_bad_parameter_fails_initialisation_naming_it(fmu_dir):
    # fmi2Error, a log line naming the parameter (fmpy's default logger prints it), and the
    # next instance in the process works
    script = textwrap.dedent(f"""
        from fmpy import simulate_fmu
        for fmu, name, value in {BAD!r}:
            try:
                simulate_fmu({str(fmu_dir)!r} + "/" + fmu + ".fmu", start_values={{name: value}},
                             debug_logging=True, stop_time=1e-4)
                print("NO-ERROR", name)
            except Exception as exc:
                print("RAISED", name, exc)
        print("ALIVE")
    """).replace("inf)", "float('inf'))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[-1] == "ALIVE" and not any(ln.startswith("NO-ERROR") for ln in lines), lines
    for _, name, _ in BAD:
        assert any(ln.startswith(f"RAISED {name} fmi2ExitInitializationMode failed with status 3")
                   for ln in lines), name
        assert any(ln.startswith("[ERROR] fmi2ExitInitializationMode:") and f"'{name}'" in ln
                   for ln in lines), name


def test_fmus_run_without_the_project(fmu_dir, paper_model, tmp_path):
    """All three FMUs co-simulate in a process where the project cannot be imported."""
    script = textwrap.dedent(f"""
        import importlib.abc, sys, tempfile
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("reduced_order", "fmu_src", "system_examples", "control",
                                           "matplotlib", "pythonfmu"):
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        sys.path = [p for p in sys.path if "work/main" not in p]
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        units = {{}}
        for name in ("MemsGyro", "DriveElectronics", "SenseElectronics"):
            path = {str(fmu_dir)!r} + "/" + name + ".fmu"
            md = read_model_description(path)
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            fmu.instantiate(); fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode(); fmu.exitInitializationMode()
            units[name] = (fmu, {{v.name: v.valueReference for v in md.modelVariables}})
        (g, gv), (d, dv), (s, sv) = units.values()
        h = 1.0 / (32 * g.getReal([gv["f_drive"]])[0])
        for k in range(4000):
            th = g.getReal([gv["theta_1"], gv["theta_2"], gv["theta_3"]])
            dy = d.getReal([dv["torque_1"], dv["ref_cos"], dv["ref_sin"], dv["f_est"]])
            g.setReal([gv["torque_1"], gv["rate_2"]], [dy[0], 1.0])
            d.setReal([dv["theta_1"]], [th[0]])
            s.setReal([sv["theta_2"], sv["theta_3"], sv["ref_cos"], sv["ref_sin"], sv["f_est"]],
                      [th[1], th[2], dy[1], dy[2], dy[3]])
            for f in (g, d, s):
                f.doStep(k * h, h)
        amp = d.getReal([dv["amplitude_est"]])[0]
        print("OK", amp, s.getReal([sv["theta_3_I"]])[0])
        assert "reduced_order" not in sys.modules and "fmu_src" not in sys.modules
        assert "pythonfmu" not in sys.modules
        for f in (g, d, s):
            f.terminate()
            f.freeInstance()
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    tag, amp, th3 = out.stdout.split()
    assert tag == "OK"
    # the same 4000 steps (8.5 ms) in-process with the Python electronics and the exact
    # stepper. The FMUs run the same code on the same parameter
    # defaults (written with repr, exact), so only floating-point reassociation can differ: 1e-9
    ref_amp, ref_th3 = _python_reference_of_the_fmu_loop(paper_model, 4000)
    assert float(amp) == pytest.approx(ref_amp, rel=1e-9)
    assert float(th3) == pytest.approx(ref_th3, rel=1e-9)
    # and the AGC has settled to its set point within its 1 % band by then
    assert ref_amp == pytest.approx(DRIVE_AMPLITUDE, rel=0.01)


def _python_reference_of_the_fmu_loop(model, n_steps: int) -> tuple[float, float]:
    """amplitude_est and theta_3_I after the loop of test_fmus_run_without_the_project."""
    from reduced_order.models.stepper import ExactStepper

    dp, sp, _ = electronics_defaults()
    drive = DriveElectronics.from_parameters({k: v for k, v in dp.items() if k[0] != "_"})
    sense = SenseElectronics.from_parameters({k: v for k, v in sp.items() if k[0] != "_"})
    stepper, x, u = ExactStepper(model), np.zeros(8), np.zeros(5)
    h = 1.0 / (32 * float(model.natural_frequencies_hz[0]))
    D = {n: i for i, n in enumerate(DRIVE_OUTPUTS)}
    for _ in range(n_steps):
        th, dy = x[:3].copy(), drive.outputs.copy()
        u[0] = dy[D["torque_1"]]
        drive.step(h, th[0])
        sense.step(h, th[1], th[2], dy[D["ref_cos"]], dy[D["ref_sin"]], dy[D["f_est"]])
        x = stepper.step(x, h, (0.0, 1.0, 0.0), u)
    return (float(drive.outputs[D["amplitude_est"]]),
            float(sense.outputs[list(SENSE_OUTPUTS).index("theta_3_I")]))


@pytest.mark.slow
def test_gyro_fmu_demo_json(tmp_path):
    """The full demo through the console entry point: JSON with the criteria's keys, all passing."""
    out = subprocess.run([sys.executable, "-m", "system_examples.cli", "demo", "--out",
                          str(tmp_path / "demo"), "--json"], capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    res = strict_json.loads(out.stdout)
    for key in ("f_drive_hz", "drive_frequency_hz", "amplitude_setpoint_rad", "drive_amplitude_rad",
                "settling_time_s", "settling_time_predicted_s", "scale_factor_measured",
                "scale_factor_predicted", "cross_axis_ratio", "bias_rad_s",
                "bandwidth_hz_measured", "bandwidth_hz_predicted"):
        assert key in res, key
    assert_criteria(res)
    assert set(k.split(".")[0] for k in res["checks"]) == set(CRITERIA)
    assert "%" in out.stderr  # the progress bar
    for f in ("drive.png", "sense_channels.png", "rate_estimates.png", "results.json",
              "closed_loop_open_loop.csv", "closed_loop_force_rebalance.csv", "sensor.png"):
        assert (tmp_path / "demo" / f).is_file(), f


class _Reordered:
    """A unit whose outputs are presented in reverse order (same values, other layout)."""

    def __init__(self, unit) -> None:
        self.unit, self.inputs, self.outputs = unit, unit.inputs, tuple(reversed(unit.outputs))

    def set_inputs(self, values):
        self.unit.set_inputs(values)

    def do_step(self, t, h):
        self.unit.do_step(t, h)

    def get_outputs(self):
        return list(reversed(self.unit.get_outputs()))


def test_closed_loop_wires_units_by_signal_name():
    """The master connects outputs to inputs by name (CONNECTIONS), like control.interconnect:
    electronics that list their outputs in another order give the same trajectory, bit for bit;
    a unit that lacks a connected output is refused."""
    from system_examples.closed_loop import ClosedLoop
    from system_examples.units import PythonElectronics, PythonPlant

    model, design = paper_design()
    profile = RateProfile((Step(2, 1e-4, 1.0),))

    def loop(wrap):
        drive = PythonElectronics(DriveElectronics.from_parameters(design.drive_parameters()))
        sense = PythonElectronics(SenseElectronics.from_parameters(design.sense_parameters()))
        return ClosedLoop(PythonPlant(model), wrap(drive), wrap(sense), profile, design.step)

    a = loop(lambda u: u).run(400 * design.step)
    b = loop(_Reordered).run(400 * design.step)
    for name in ("theta_2", "torque_1", "rate_2_est", "f_est"):
        assert np.array_equal(a[name], b[name]), name
    assert np.max(np.abs(a["theta_1"])) > 1e-4  # the drive loop really ran

    class NoRefs(_Reordered):
        def __init__(self, unit):
            super().__init__(unit)
            self.outputs = tuple(n for n in self.outputs if n != "ref_cos")

    with pytest.raises(ValueError, match="ref_cos"):
        loop(NoRefs)
