"""The native DriveElectronics.fmu and SenseElectronics.fmu against the Python FMUs.

The native electronics (``fmu_src/native/drive_electronics.c``, ``sense_electronics.c``,
``native_readout.c``) are C ports of the Python slaves' step. Both kinds of FMU are driven
through fmpy by the same input table, with the same parameter values (the build-time values of
:func:`fmu_src.native_build.native_values`, set explicitly on both):

* noise off, every output agrees within 1e-10 of its full scale (the largest magnitude in the
  Python FMU's record): the drive on a drive-frequency sine of slowly varying amplitude, the
  sense on carrier-modulated tilt tones with the Python drive's references, in open loop, force
  rebalance (clamped, anti-windup) and quadrature control, with changing step sizes, with the
  ADC; and in a closed loop with MemsGyro.fmu (slow);
* noise on, the statistics agree (not the realisation: the native streams are the core's): the
  demodulated standard deviation of the white pickoff noise (sense and drive) and the
  low-frequency excess of the flicker (slow);
* with ``geometric_nonlinearity`` a calibration left at its start value takes the operating
  point's value of the defaults (and reads it back), an explicit value wins, and the outputs
  agree as without it;
* a relation error of the parameters fails initialisation naming them, and an FMU state with
  the noise and the flicker on repeats the trajectory.
"""

from __future__ import annotations

import ctypes
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmu_slave import initialized_slave, logged_slave
from scipy.linalg import solve_discrete_lyapunov
from scipy.signal import welch

from fmu_src.native.electronics_data import DRIVE_ELECTRONICS, SENSE_ELECTRONICS
from fmu_src.native_build import native_values
from reduced_order.models.electronics import (
    DRIVE_OUTPUTS,
    SENSE_OUTPUTS,
    ZohFilter,
    butterworth_ss,
)
from reduced_order.signals import DRIVE_ELECTRONICS_INPUTS, SENSE_ELECTRONICS_INPUTS, names

DRIVE_INPUTS = names(DRIVE_ELECTRONICS_INPUTS)
SENSE_INPUTS = names(SENSE_ELECTRONICS_INPUTS)
#: the carrier-level communication step of the FMUs' default experiment [s]
H = 2e-6
#: agreement without noise, relative to each output's full scale
AGREEMENT = 1e-10


@pytest.fixture(scope="module")
def native_dir(native_fmu_dir) -> Path:
    """The native DriveElectronics.fmu and SenseElectronics.fmu of the paper device."""
    return native_fmu_dir


@pytest.fixture(scope="module")
def values() -> dict:
    """The build-time values of both FMUs' parameters that the native FMUs have, by FMU name."""
    return {s.name: {k: v for k, v in native_values(s).items()
                     if k not in s.removed and not k.startswith("_")}
            for s in (DRIVE_ELECTRONICS, SENSE_ELECTRONICS)}


#: the extracted FMUs of this module's runs, by FMU file
_UNZIPPED: dict[Path, str] = {}


@pytest.fixture(scope="module", autouse=True)
def _remove_extracted():
    yield
    for folder in _UNZIPPED.values():
        shutil.rmtree(folder, ignore_errors=True)
    _UNZIPPED.clear()


def _unzipped(path: Path) -> str:
    """One extraction per FMU file (removed after the module's tests)."""
    if path not in _UNZIPPED:
        _UNZIPPED[path] = extract(str(path))
    return _UNZIPPED[path]


def _pair(fmu_dir: Path, native_dir: Path, name: str) -> dict[str, Path]:
    return {"python": fmu_dir / f"{name}.fmu", "native": native_dir / f"{name}.fmu"}


def run_fmu(path: Path, start: dict, inputs: list[str], outputs: list[str],
            table: np.ndarray, steps: np.ndarray | float = H) -> np.ndarray:
    """The outputs at t = 0 and after each step of an FMU driven by ``table`` (one row of
    inputs per step, held over it), with the start values ``start``.

    The FMI calls go straight to the binary (ctypes, preallocated buffers): the Python FMU's
    steps are long records' cost.
    """
    n = table.shape[0]
    h = np.broadcast_to(np.asarray(steps, dtype=float), (n,))
    table = np.ascontiguousarray(table, dtype=float)
    out = np.empty((n + 1, len(outputs)))
    fmu, vr = initialized_slave(path, path.stem, start, _unzipped(path))
    try:
        lib = ctypes.CDLL(fmu.dll._name)  # own function objects: fmpy's keep their types
        set_real, do_step, get_real = lib.fmi2SetReal, lib.fmi2DoStep, lib.fmi2GetReal
        for f in (set_real, get_real):
            f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
            f.restype = ctypes.c_int
        do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        do_step.restype = ctypes.c_int
        comp = fmu.component
        vin = (ctypes.c_uint * len(inputs))(*(vr[k] for k in inputs))
        vout = (ctypes.c_uint * len(outputs))(*(vr[k] for k in outputs))
        n_in, n_out = len(inputs), len(outputs)
        row_in, row_out = 8 * n_in, 8 * n_out
        base_in, base_out = table.ctypes.data, out.ctypes.data
        assert get_real(comp, vout, n_out, base_out) == 0
        t = 0.0
        for k in range(n):
            set_real(comp, vin, n_in, base_in + k * row_in)
            status = do_step(comp, t, float(h[k]), 1)
            if status != 0:
                raise AssertionError(f"{path.name}: fmi2DoStep status {status} at step {k}")
            get_real(comp, vout, n_out, base_out + (k + 1) * row_out)
            t += float(h[k])
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return out


def assert_agree(names_: list[str], python: np.ndarray, native: np.ndarray) -> dict:
    """Every column within AGREEMENT of its full scale (exactly equal where the Python record
    is all zero); returns the relative deviations."""
    seen = {}
    for j, name in enumerate(names_):
        scale = float(np.max(np.abs(python[:, j])))
        err = float(np.max(np.abs(native[:, j] - python[:, j])))
        assert np.all(np.isfinite(native[:, j])), name
        assert err <= AGREEMENT * scale, (name, err, scale)
        seen[name] = err / scale if scale else 0.0
    return seen


def drive_table(values: dict, n: int, h: float = H) -> np.ndarray:
    """theta_1: a sine 0.1 % above the NCO's free-running frequency, amplitude 2 mrad
    +- 20 % at 40 Hz."""
    t = np.arange(n) * h
    f_in = values["f_center"] * 1.001
    return (2e-3 * (1.0 + 0.2 * np.sin(2 * np.pi * 40.0 * t))
            * np.sin(2 * np.pi * f_in * t))[:, None]


def sense_table(values: dict, references: np.ndarray, h: float = H) -> np.ndarray:
    """theta_2, theta_3: Coriolis-like (in phase) and quadrature tones on the carrier of
    :func:`drive_table`, with the references ``(ref_cos, ref_sin, f_est)`` of a drive run."""
    n = references.shape[0]
    t = np.arange(n) * h
    psi = 2 * np.pi * values["f_center"] * 1.001 * t
    c, s = np.cos(psi), np.sin(psi)
    theta_2 = 1e-7 * (1 + 0.5 * np.sin(2 * np.pi * 40 * t)) * c + 3e-7 * s
    theta_3 = (2e-7 * np.sin(2 * np.pi * 25 * t) * c
               - 1e-7 * (1 + 0.3 * np.cos(2 * np.pi * 10 * t)) * s)
    return np.column_stack([theta_2, theta_3, references])


@pytest.fixture(scope="module")
def drive_records(fmu_dir, native_dir, values) -> dict:
    """Both drive FMUs over 50 ms of :func:`drive_table` (noise off)."""
    v = values["DriveElectronics"]
    table = drive_table(v, 25_000)
    return {kind: run_fmu(path, v, DRIVE_INPUTS, DRIVE_OUTPUTS, table)
            for kind, path in _pair(fmu_dir, native_dir, "DriveElectronics").items()}


def test_native_drive_agrees_with_the_python_fmu(drive_records):
    python, native = drive_records["python"], drive_records["native"]
    assert_agree(DRIVE_OUTPUTS, python, native)
    # the loops did something: the PLL follows the input 0.1 % above f_center, the AGC runs
    f_est = python[-1, DRIVE_OUTPUTS.index("f_est")]
    assert np.ptp(python[:, DRIVE_OUTPUTS.index("f_est")]) > 1.0
    assert f_est == pytest.approx(1.001 * native_values(DRIVE_ELECTRONICS)["f_center"],
                                  rel=2e-4)


@pytest.mark.parametrize("mode", ["open_loop", "force_rebalance", "quadrature_control"])
def test_native_sense_agrees_with_the_python_fmu(fmu_dir, native_dir, values, drive_records,
                                                  mode):
    v = dict(values["SenseElectronics"])
    if mode == "force_rebalance":  # the open-loop tones wind the integrators into the clamp
        v.update(force_rebalance=1, fr_kp=1e-7)
    elif mode == "quadrature_control":
        v.update(quadrature_control=1)
    drive = drive_records["python"]
    refs = drive[:-1, [DRIVE_OUTPUTS.index(k) for k in ("ref_cos", "ref_sin", "f_est")]]
    table = sense_table(values["DriveElectronics"], refs)
    rec = {kind: run_fmu(path, v, SENSE_INPUTS, SENSE_OUTPUTS, table)
           for kind, path in _pair(fmu_dir, native_dir, "SenseElectronics").items()}
    assert_agree(SENSE_OUTPUTS, rec["python"], rec["native"])
    torque = rec["python"][:, SENSE_OUTPUTS.index("torque_2")]
    if mode == "open_loop":
        assert not np.any(torque)
    else:
        assert np.max(np.abs(torque)) > 0.0
    if mode == "force_rebalance":  # the clamp acted
        assert np.max(np.abs(torque)) > v["torque_limit"]


def test_changing_step_sizes_and_the_adc(fmu_dir, native_dir, values):
    """Ten step sizes in turn (more than the native memo keeps) and, on the sense, the ADC
    (noise on, pickoff noise 0: a deterministic quantiser)."""
    n = 6000
    steps = H * (0.75 + 0.05 * (np.arange(n) % 10))
    t = np.concatenate([[0.0], np.cumsum(steps)[:-1]])
    dv = values["DriveElectronics"]
    theta_1 = (2e-3 * np.sin(2 * np.pi * dv["f_center"] * t))[:, None]
    drive = {kind: run_fmu(path, dv, DRIVE_INPUTS, DRIVE_OUTPUTS, theta_1, steps)
             for kind, path in _pair(fmu_dir, native_dir, "DriveElectronics").items()}
    assert_agree(DRIVE_OUTPUTS, drive["python"], drive["native"])
    sv = {**values["SenseElectronics"], "noise_enabled": 1, "pickoff_noise": 0.0,
          "adc_lsb": 2e-8}
    psi = 2 * np.pi * dv["f_center"] * t
    table = np.column_stack([3e-7 * np.cos(psi), 1.1e-7 * np.sin(psi), np.cos(psi),
                             np.sin(psi), np.full(n, dv["f_center"])])
    sense = {kind: run_fmu(path, sv, SENSE_INPUTS, SENSE_OUTPUTS, table, steps)
             for kind, path in _pair(fmu_dir, native_dir, "SenseElectronics").items()}
    assert_agree(SENSE_OUTPUTS, sense["python"], sense["native"])
    # quantised: theta_3's 1.1e-7 amplitude reads as steps of 2e-8
    unquantised = run_fmu(native_dir / "SenseElectronics.fmu", values["SenseElectronics"],
                          SENSE_INPUTS, SENSE_OUTPUTS, table, steps)
    j = SENSE_OUTPUTS.index("theta_3_Q")
    assert abs(unquantised[-1, j] - sense["native"][-1, j]) > 1e-10


# ------------------------------------------------------------------- geometric_nonlinearity
@pytest.mark.parametrize("explicit", [False, True])
def test_drive_option_takes_the_operating_point_unless_set(fmu_dir, native_dir, values,
                                                           explicit):
    """DriveElectronics with geometric_nonlinearity: f_center left at its start value is the
    operating point's f_D(a) (read back), an explicit value wins; native and Python agree on a
    sine at that frequency (8 ms)."""
    v = {**values["DriveElectronics"], "geometric_nonlinearity": 1}
    point = native_values(DRIVE_ELECTRONICS)["_operating_point"]["f_center"]
    if explicit:
        v["f_center"] = 1.0005 * v["f_center"]
    want = v["f_center"] if explicit else point
    outputs = [*DRIVE_OUTPUTS, "f_center"]
    table = drive_table({"f_center": want}, 4000)
    rec = {kind: run_fmu(path, v, DRIVE_INPUTS, outputs, table)
           for kind, path in _pair(fmu_dir, native_dir, "DriveElectronics").items()}
    assert_agree(outputs, rec["python"], rec["native"])
    assert np.all(rec["native"][:, -1] == want) and np.all(rec["python"][:, -1] == want)
    assert point != values["DriveElectronics"]["f_center"]


@pytest.mark.parametrize("mode", ["open_loop", "force_rebalance"])
def test_sense_option_takes_the_operating_point_unless_set(fmu_dir, native_dir, values, mode):
    """SenseElectronics with geometric_nonlinearity: the calibrations left at their start
    values are the operating point's (read back); an explicit one wins (scale_factor in
    force rebalance, rebalance_scale_factor in open loop, each the calibration not in use);
    native and Python agree (6 ms of carrier tones)."""
    v = {**values["SenseElectronics"], "geometric_nonlinearity": 1}
    point = native_values(SENSE_ELECTRONICS)["_operating_point"]
    want = dict(point)
    explicit = "scale_factor" if mode == "force_rebalance" else "rebalance_scale_factor"
    v[explicit] = want[explicit] = 1.25 * v[explicit]
    if mode == "force_rebalance":
        v.update(force_rebalance=1, fr_kp=1e-7)
    f = values["DriveElectronics"]["f_center"]
    n = 3000
    psi = 2 * np.pi * f * np.arange(n) * H
    refs = np.column_stack([np.cos(psi), np.sin(psi), np.full(n, f)])
    table = sense_table(values["DriveElectronics"], refs)
    outputs = [*SENSE_OUTPUTS, "scale_factor", "rebalance_scale_factor"]
    rec = {kind: run_fmu(path, v, SENSE_INPUTS, outputs, table)
           for kind, path in _pair(fmu_dir, native_dir, "SenseElectronics").items()}
    assert_agree(outputs, rec["python"], rec["native"])
    for kind in rec:
        assert np.all(rec[kind][:, -2] == want["scale_factor"]), kind
        assert np.all(rec[kind][:, -1] == want["rebalance_scale_factor"]), kind
    rate = rec["native"][:, SENSE_OUTPUTS.index("rate_2_est")]
    assert np.max(np.abs(rate)) > 0.0


# ------------------------------------------------------------------------------- the noise
def _white_variance(values: dict, h: float, density: float) -> float:
    """The expected variance of a demodulated channel from white pickoff noise: the held
    samples 2 sigma z cos(phi) (mean square 2 sigma^2 = density^2 / h) through the exactly
    discretised low-pass."""
    A, B, C = butterworth_ss(values["lpf_order"], values["lpf_cutoff"])
    phiT, gamma = ZohFilter(A, B, C).matrices(h)
    sigma = solve_discrete_lyapunov(phiT.T, np.outer(gamma, gamma))
    return density ** 2 / h * float(C @ sigma @ C)


def test_pickoff_noise_has_the_python_fmus_demodulated_deviation(fmu_dir, native_dir, values):
    """SenseElectronics, white pickoff noise only (zero tilt, references at the drive
    frequency, low-pass widened to 5 kHz for many independent samples in 0.4 s): the standard
    deviation of the four demodulated channels, native against Python and against the
    expected (within 3 %: the statistical error of either is 0.6 %)."""
    v = {**values["SenseElectronics"], "noise_enabled": 1, "pickoff_noise": 1e-9,
         "flicker_corner": 0.0, "lpf_cutoff": 5000.0}
    f = values["DriveElectronics"]["f_center"]
    n = 200_000
    psi = 2 * np.pi * f * np.arange(n) * H
    table = np.column_stack([np.zeros(n), np.zeros(n), np.cos(psi), np.sin(psi),
                             np.full(n, f)])
    channels = [SENSE_OUTPUTS.index(k) for k in ("theta_2_I", "theta_2_Q", "theta_3_I",
                                                 "theta_3_Q")]
    std = {}
    for kind, path in _pair(fmu_dir, native_dir, "SenseElectronics").items():
        out = run_fmu(path, {**v, "noise_seed": 11}, SENSE_INPUTS, SENSE_OUTPUTS, table)
        std[kind] = float(np.sqrt(np.mean(out[1000:, channels] ** 2)))
    expected = math.sqrt(_white_variance(v, H, 1e-9))
    assert std["native"] / std["python"] == pytest.approx(1.0, abs=0.03), std
    assert std["native"] / expected == pytest.approx(1.0, abs=0.03), (std, expected)


@pytest.mark.slow
def test_drive_pickoff_noise_has_the_python_fmus_deviation(fmu_dir, native_dir, values):
    """DriveElectronics on a 2 mrad sine at f_center, pickoff noise 1e-8 rad/sqrt(Hz): the
    deviations of amplitude_est and of phase_error (times the amplitude) from the noise-free
    run of the same FMU, native against Python: pooled within 5 %, each within 8 % (the
    statistical error of each deviation of either is about 1.5 %)."""
    v = values["DriveElectronics"]
    n = 300_000
    table = (v["amplitude_setpoint"]
             * np.sin(2 * np.pi * v["f_center"] * np.arange(n) * H))[:, None]
    outputs = ["amplitude_est", "phase_error"]
    std = {}
    for kind, path in _pair(fmu_dir, native_dir, "DriveElectronics").items():
        clean = run_fmu(path, v, DRIVE_INPUTS, outputs, table)
        noisy = run_fmu(path, {**v, "noise_enabled": 1, "noise_seed": 3,
                               "pickoff_noise": 1e-8}, DRIVE_INPUTS, outputs, table)
        d = (noisy - clean)[5000:]
        d[:, 1] *= v["amplitude_setpoint"]
        std[kind] = np.sqrt(np.mean(d ** 2, axis=0))
    ratio = std["native"] / std["python"]
    assert np.sqrt(np.mean(std["native"] ** 2) / np.mean(std["python"] ** 2)) == pytest.approx(
        1.0, abs=0.05), std
    assert np.all(np.abs(ratio - 1.0) < 0.08), std


@pytest.mark.slow
def test_flicker_has_the_python_fmus_low_frequency_excess(fmu_dir, native_dir, values):
    """SenseElectronics with white and 1/f readout noise (corner 100 Hz), zero tilt, a 1 kHz
    carrier stepped at 8 kHz (the flicker's exact steps hold for any step). The excess is the
    demodulated channels' record minus that of the white-only run with the same seed (the same
    pickoff stream: the white noise cancels, the flicker has a stream of its own); its density
    times f over 2-100 Hz, in units of the nominal 2 p^2 f_c (one-sided p^2 f_c / f two-sided,
    the Gauss-Markov sum's ripple within 0.27 dB): native against Python within 5 % (the
    spread of either over seeds is 0.7 %), and each near 1 within 10 %."""
    h, f, p, fc = 1.0 / 8000.0, 1000.0, 1e-9, 100.0
    n = int(60.0 / h)
    psi = 2 * np.pi * f * np.arange(n) * h
    table = np.column_stack([np.zeros(n), np.zeros(n), np.cos(psi), np.sin(psi),
                             np.full(n, f)])
    channels = [SENSE_OUTPUTS.index(k) for k in ("theta_2_I", "theta_2_Q", "theta_3_I",
                                                 "theta_3_Q")]
    v = {**values["SenseElectronics"], "noise_enabled": 1, "pickoff_noise": p, "noise_seed": 21}
    excess = {}
    for kind, path in _pair(fmu_dir, native_dir, "SenseElectronics").items():
        with_flicker, white = (
            run_fmu(path, {**v, "flicker_corner": corner}, SENSE_INPUTS, SENSE_OUTPUTS, table,
                    h)[int(0.5 / h):, channels] for corner in (fc, 0.0))
        freq, psd = welch(with_flicker - white, fs=1.0 / h, nperseg=int(1.0 / h), axis=0)
        band = (freq >= 2.0) & (freq <= 100.0)  # one-sided density [rad^2/Hz]
        excess[kind] = float(np.mean(psd[band] * freq[band, None])) / (2.0 * p * p * fc)
    assert excess["native"] / excess["python"] == pytest.approx(1.0, abs=0.05), excess
    assert excess["native"] == pytest.approx(1.0, abs=0.10), excess
    assert excess["python"] == pytest.approx(1.0, abs=0.10), excess


# ------------------------------------------------------------------------------- the FMU
def test_a_zero_calibration_fails_initialisation_naming_it(native_dir, values):
    path = native_dir / "SenseElectronics.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for name in ("scale_factor", "rebalance_scale_factor"):
        fmu, messages = logged_slave(_unzipped(path), md.guid, md.coSimulation.modelIdentifier,
                                     name)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr[name]], [0.0])
        with pytest.raises(FMICallException):
            fmu.exitInitializationMode()
        assert any(f"'{name}' must not be 0" in m for _, _, m in messages), messages
        fmu.freeInstance()


def test_a_saved_state_with_noise_and_flicker_repeats_the_trajectory(native_dir, values):
    """The filters, integrators, flicker processes and streams are all in the FMU state: a
    restored state, also serialised into a fresh instance, repeats the steps bit for bit."""
    path = native_dir / "SenseElectronics.fmu"
    v = {**values["SenseElectronics"], "noise_enabled": 1, "pickoff_noise": 1e-9,
         "flicker_corner": 100.0, "adc_lsb": 1e-10, "force_rebalance": 1}
    f = values["DriveElectronics"]["f_center"]
    fmus = [initialized_slave(path, f"s{i}", v, _unzipped(path)) for i in range(2)]
    (a, vr), (b, _) = fmus
    vin = [vr[k] for k in SENSE_INPUTS]
    vout = [vr[k] for k in SENSE_OUTPUTS]

    def steps(fmu, k0, n):
        rows = []
        for k in range(k0, k0 + n):
            psi = 2 * math.pi * f * k * H
            fmu.setReal(vin, [1e-7 * math.cos(psi), 0.0, math.cos(psi), math.sin(psi), f])
            fmu.doStep(k * H, H)
            rows.append(fmu.getReal(vout))
        return np.array(rows)

    try:
        steps(a, 0, 300)
        state = a.getFMUState()
        blob = a.serializeFMUState(state)
        first = steps(a, 300, 300)
        a.setFMUState(state)
        again = steps(a, 300, 300)
        b.setFMUState(b.deserializeFMUState(blob))
        fresh = steps(b, 300, 300)
        a.freeFMUState(state)
    finally:
        for fmu, _ in fmus:
            fmu.terminate()
            fmu.freeInstance()
    assert np.array_equal(first, again) and np.array_equal(first, fresh)
    assert np.all(first[:, SENSE_OUTPUTS.index("theta_3_I")] != 0.0)  # the noise is on


@pytest.mark.slow
def test_closed_loop_with_native_electronics_agrees(fmu_dir, native_dir, tmp_path):
    """The demo's experiment shortened (force rebalance, rate steps at 10 ms and 35 ms, 60 ms)
    with MemsGyro.fmu and either the Python or the native electronics: every recorded signal
    within 1e-10 of its full scale."""
    from system_examples.experiment import Experiment, run_experiment

    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for name in ("MemsGyro", "GyroSensor"):
        shutil.copy2(fmu_dir / f"{name}.fmu", mixed)
    for name in ("DriveElectronics", "SenseElectronics"):
        shutil.copy2(native_dir / f"{name}.fmu", mixed)
    short = Experiment(t_first=0.010, t_second=0.035, t_end=0.060, settle_s=0.010,
                       lock_window_s=0.0025)
    python, _ = run_experiment("force_rebalance", "fmu", short, fmu_dir=fmu_dir)
    native, _ = run_experiment("force_rebalance", "fmu", short, fmu_dir=mixed)
    columns = list(python.data)
    assert columns == list(native.data)
    assert_agree(columns, np.column_stack([python.data[c] for c in columns]),
                 np.column_stack([native.data[c] for c in columns]))
