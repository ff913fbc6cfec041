"""SenseElectronics: demodulation, rate estimates and force rebalance as an FMI 2.0 slave.

From the tilt pickoffs ``theta_2``, ``theta_3`` and the drive references ``ref_cos``, ``ref_sin``
(and the NCO frequency ``f_est``) of DriveElectronics.fmu it demodulates the Coriolis (in phase
with the drive velocity, I) and quadrature (Q) components, low-pass filters them and outputs the
rate estimates ``rate_2_est``, ``rate_3_est`` [rad/s] with the scale factor computed from the
model. With ``force_rebalance = 1`` PI controllers null the four demodulated channels through
``torque_2``, ``torque_3`` and the rates follow from the rebalance torques.

The algorithm is :class:`electronics.SenseElectronics` (vendored as ``senseelec_model_0_1_0``);
the parameter defaults (scale factors of preset ``paper`` at the default drive amplitude,
filter and rebalance gains from the python-control designs of ``reduced_order.loops``) are
computed at build time and read from ``resources/sense_electronics_defaults.json``.

Outputs have no direct feedthrough (the values after ``doStep(t, h)`` are those at ``t + h``);
the whole internal state is in the FMU state.
"""

import json
import math
from pathlib import Path

import numpy as np

from senseelec_fmubase_0_1_0.slave_base import DefaultExperiment, GyroSlaveBase, ParameterError, Var
from senseelec_model_0_1_0.electronics import SENSE_OUTPUTS
from senseelec_model_0_1_0.electronics import SenseElectronics as _Sense

_DEFAULTS = json.loads(Path(__file__).with_name("sense_electronics_defaults.json").read_text())

_PARAMETERS = (
    ("scale_factor", "s", "in-phase mechanical scale factor Re S [rad of tilt per rad/s of rate]"),
    ("rebalance_scale_factor", "N.m.s/rad", "Coriolis torque amplitude per unit rate, g a w_D"),
    ("force_rebalance", "1", "sense mode: 0 open loop, 1 force rebalance"),
    ("fr_kp", "N.m/rad", "force-rebalance proportional gain per channel"),
    ("fr_ki", "N.m/(rad.s)", "force-rebalance integral gain per channel"),
    ("torque_limit", "N.m", "largest rebalance torque amplitude per channel (anti-windup clamp)"),
    ("lpf_cutoff", "Hz", "cut-off of the demodulator low-pass filters (Butterworth)"),
    ("lpf_order", "1", "order of the demodulator low-pass filters (integer 1..8)"),
)
_INPUTS = (
    ("theta_2", "rad", "tilt pickoff: rotor rotation about E2"),
    ("theta_3", "rad", "tilt pickoff: rotor rotation about E3"),
    ("ref_cos", "1", "in-phase drive reference cos(phi) (from DriveElectronics)"),
    ("ref_sin", "1", "quadrature drive reference sin(phi) (from DriveElectronics)"),
    ("f_est", "Hz", "drive (NCO) frequency (from DriveElectronics), for the torque timing"),
)
_OUTPUT_META = {
    "rate_2_est": ("rad/s", "estimated angular rate about E2"),
    "rate_3_est": ("rad/s", "estimated angular rate about E3"),
    "quadrature_2_est": ("rad/s", "quadrature channel of the E2 rate, in rate units"),
    "quadrature_3_est": ("rad/s", "quadrature channel of the E3 rate, in rate units"),
    "torque_2": ("N.m", "rebalance torque about E2 (zero in open loop)"),
    "torque_3": ("N.m", "rebalance torque about E3 (zero in open loop)"),
    "theta_2_I": ("rad", "demodulated theta_2, in phase with the drive velocity (Coriolis)"),
    "theta_2_Q": ("rad", "demodulated theta_2, quadrature"),
    "theta_3_I": ("rad", "demodulated theta_3, in phase with the drive velocity (Coriolis)"),
    "theta_3_Q": ("rad", "demodulated theta_3, quadrature"),
}


class SenseElectronics(GyroSlaveBase):
    """Sense chain: synchronous demodulation, low-pass, calibrated rates, force rebalance."""

    description = ("Gyroscope sense electronics: synchronous demodulation of the tilt pickoffs "
                   "into Coriolis and quadrature channels, low-pass filtering, calibrated rate "
                   "estimates, optional force rebalance")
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
                for i, n in enumerate(SENSE_OUTPUTS))
    )
    state_attributes = ("_x",)

    def allocate(self) -> None:
        self._u = np.zeros(len(_INPUTS))
        self._y = np.zeros(len(SENSE_OUTPUTS))
        self._x = np.zeros(0)
        self._elec = None

    def _params(self) -> dict:
        return {n: float(getattr(self, n)) for n, _, _ in _PARAMETERS}

    def _make(self) -> _Sense:
        p = self._params()
        order = p["lpf_order"]
        if not (order == int(order) and 1 <= order <= 8):
            raise ParameterError("lpf_order", "must be an integer in 1..8", order)
        if p["force_rebalance"] not in (0.0, 1.0):
            raise ParameterError("force_rebalance", "must be 0 or 1", p["force_rebalance"])
        p["lpf_order"] = int(order)
        p["force_rebalance"] = int(p["force_rebalance"])
        return _Sense.from_parameters(p)  # ValueError names the parameter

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
        u = self._u
        try:
            self._elec.step(step_size, u[0], u[1], u[2], u[3], u[4])
            ok = math.isfinite(float(self._y.sum()) + float(self._x.sum()))
        except Exception:
            self._x[...], self._y[...] = x_save, y_save
            raise
        if not ok:
            self._x[...], self._y[...] = x_save, y_save
            self._log_error(f"step at t={current_time!r} gave non-finite values; step rejected")
            return False
        return True
