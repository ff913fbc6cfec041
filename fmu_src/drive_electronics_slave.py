"""DriveElectronics: PLL and AGC of the gyroscope's drive loop as an FMI 2.0 co-simulation slave.

From the drive pickoff ``theta_1`` it produces the drive torque ``torque_1``: a PLL (phase
detector, PI loop filter, NCO) locks onto the drive resonance and an AGC (PI) holds the drive
amplitude at ``amplitude_setpoint``. It outputs the in-phase and quadrature references
``ref_cos = cos(phi)`` (in phase with the drive velocity when locked) and ``ref_sin = sin(phi)``
(in phase with ``theta_1``), the estimated drive frequency ``f_est`` and amplitude
``amplitude_est``. The algorithm is :class:`electronics.DriveElectronics` (vendored into
``resources/`` as ``driveelec_model_0_1_0``); the parameter defaults are the python-control
loop designs of ``reduced_order.loops`` for preset ``paper``, computed at build time and read
from ``resources/drive_electronics_defaults.json``.

Outputs have no direct feedthrough: the values after ``doStep(t, h)`` are those at ``t + h``,
computed from ``theta_1(t)``. The whole internal state (NCO phase, integrators, filter states)
is in the FMU state.
"""

import json
import math
from pathlib import Path

import numpy as np

from driveelec_fmubase_0_1_0.slave_base import DefaultExperiment, GyroSlaveBase, ParameterError, Var
from driveelec_model_0_1_0.electronics import DRIVE_OUTPUTS
from driveelec_model_0_1_0.electronics import DriveElectronics as _Drive

_DEFAULTS = json.loads(Path(__file__).with_name("drive_electronics_defaults.json").read_text())

_PARAMETERS = (
    ("f_center", "Hz", "free-running NCO frequency (default: the drive natural frequency)"),
    ("amplitude_setpoint", "rad", "drive amplitude setpoint of the AGC"),
    ("pll_kp", "1/s", "PLL proportional gain: NCO frequency correction [rad/s] per rad of phase error"),
    ("pll_ki", "1/s2", "PLL integral gain [rad/s2 per rad of phase error]"),
    ("pll_range", "Hz", "largest NCO frequency correction"),
    ("agc_kp", "N.m/rad", "AGC proportional gain: torque amplitude per rad of amplitude error"),
    ("agc_ki", "N.m/(rad.s)", "AGC integral gain"),
    ("torque_limit", "N.m", "largest drive torque amplitude (AGC output clamp, with anti-windup)"),
    ("lpf_cutoff", "Hz", "cut-off of the demodulator low-pass filters (Butterworth)"),
    ("lpf_order", "1", "order of the demodulator low-pass filters (integer 1..8)"),
)
_INPUTS = (("theta_1", "rad", "drive pickoff: rotor rotation about E1"),)
_OUTPUT_META = {
    "torque_1": ("N.m", "drive torque about E1, in phase with the drive velocity when locked"),
    "ref_cos": ("1", "in-phase reference cos(phi) of the NCO (drive velocity phase)"),
    "ref_sin": ("1", "quadrature reference sin(phi) of the NCO (drive displacement phase)"),
    "f_est": ("Hz", "estimated drive frequency (NCO frequency)"),
    "amplitude_est": ("rad", "estimated drive amplitude (demodulated theta_1)"),
    "phase_error": ("rad", "PLL phase error (drive response phase minus NCO phase)"),
    "torque_amplitude": ("N.m", "drive torque amplitude commanded by the AGC"),
}


class DriveElectronics(GyroSlaveBase):
    """Drive loop electronics: PLL locked onto the drive resonance, AGC on the amplitude."""

    description = ("Gyroscope drive electronics: PLL (phase detector, PI loop filter, NCO) locked "
                   "onto the drive resonance and AGC holding the drive amplitude; loop gains from "
                   "python-control designs")
    author = "mems-gyro-fmu"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.02,
                                           step_size=float(_DEFAULTS["_step_size"]), tolerance=1e-8)

    variables = (
        tuple(Var(n, "parameter", u, d, start=float(_DEFAULTS[n])) for n, u, d in _PARAMETERS)
        + tuple(Var(n, "input", u, d, start=0.0, array="_u", index=i)
                for i, (n, u, d) in enumerate(_INPUTS))
        + tuple(Var(n, "output", _OUTPUT_META[n][0], _OUTPUT_META[n][1], array="_y", index=i,
                    depends_on=())
                for i, n in enumerate(DRIVE_OUTPUTS))
    )
    state_attributes = ("_x",)

    def allocate(self) -> None:
        self._u = np.zeros(len(_INPUTS))
        self._y = np.zeros(len(DRIVE_OUTPUTS))
        self._x = np.zeros(0)
        self._elec = None

    def _params(self) -> dict:
        return {n: float(getattr(self, n)) for n, _, _ in _PARAMETERS}

    def _make(self) -> _Drive:
        p = self._params()
        order = p["lpf_order"]
        if not (order == int(order) and 1 <= order <= 8):
            raise ParameterError("lpf_order", "must be an integer in 1..8", order)
        p["lpf_order"] = int(order)
        return _Drive.from_parameters(p)  # ValueError names the parameter

    def validate_parameters(self) -> None:
        self._make()

    def _link(self) -> None:
        self._x = self._elec.state
        self._y = self._elec.outputs

    def compute_initial(self) -> None:
        self._elec = self._make()
        self._link()

    def on_state_restored(self) -> None:
        if not self._initialized:
            return
        x, y = np.array(self._x, dtype=float), np.array(self._y, dtype=float)
        if self._elec is None:
            self._elec = self._make()
        if x.shape != self._elec.state.shape:
            raise ValueError(f"FMU state has {x.size} internal states, expected {self._elec.state.size}")
        self._elec.state[...] = x
        self._elec.outputs[...] = y
        self._link()

    def advance(self, current_time: float, step_size: float) -> bool:
        x_save, y_save = self._x.copy(), self._y.copy()
        try:
            self._elec.step(step_size, self._u[0])
            ok = math.isfinite(float(self._y.sum()) + float(self._x.sum()))
        except Exception:
            self._x[...], self._y[...] = x_save, y_save
            raise
        if not ok:
            self._x[...], self._y[...] = x_save, y_save
            self._log_error(f"step at t={current_time!r} gave non-finite values; step rejected")
            return False
        return True
