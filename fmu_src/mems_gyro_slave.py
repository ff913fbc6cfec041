"""MemsGyro: the reduced-order dual-axis gyroscope as an FMI 2.0 co-simulation slave (SPEC 3.2).

At initialisation the slave rebuilds the design from its parameters (validated: a bad value fails
initialisation with a log message naming the parameter), solves the exact modal problem and
assembles the modal equations with Coriolis coupling. Non-zero per-tether deviations
(``tether<j>_d_length`` ... ``tether<j>_skew``) switch to the six-degree-of-freedom model of the
imperfect device (:mod:`reduced_order.imperfect`), whose elastic coupling produces quadrature and
cross-axis sensitivity. Each communication step is the exact
zero-order-hold map of those equations for the held inputs and rates (any step size, variable
steps allowed). The state, the held inputs and the rates live in one array that the FMU state
saves, so a restore repeats the trajectory.

Runs with numpy and scipy only: the model code is vendored into ``resources/`` as
``memsgyro_model_0_1_0`` and the parameter defaults (preset ``paper``, fitted at build time) are
read from ``resources/memsgyro_defaults.json``.
"""

import json
from pathlib import Path

import numpy as np

from memsgyro_fmubase_0_1_0.slave_base import DefaultExperiment, GyroSlaveBase, ParameterError, Var
from memsgyro_model_0_1_0.design import Design
from memsgyro_model_0_1_0.imperfect import ImperfectDevice, TetherDeviation, imperfect_modal_model
from memsgyro_model_0_1_0.rom import ModalModel
from memsgyro_model_0_1_0.stepper import BUFFER, ExactStepper

_DEFAULTS = json.loads(Path(__file__).with_name("memsgyro_defaults.json").read_text())

_PARAMETERS = (
    ("attach_radius", "m", "radius R of the tether-rotor attachment"),
    ("tether_length", "m", "tether length L (anchors at radius R - L)"),
    ("thickness", "m", "tether and rotor thickness h"),
    ("tether_width", "m", "tether width w"),
    ("youngs_modulus", "Pa", "Young's modulus E"),
    ("poissons_ratio", "1", "Poisson's ratio nu, in (-1, 0.5)"),
    ("shear_modulus", "Pa", "shear modulus G"),
    ("density", "kg/m3", "density rho"),
    ("shear_factor", "1", "shear correction factor K"),
    ("rotor_outer_radius", "m", "outer radius Ro of the annular rotor"),
    ("rotor_fill_factor", "1", "areal fill factor of the perforated rotor, in (0, 1]"),
    ("Q_drive", "1", "quality factor of the drive mode"),
    ("Q_tilt", "1", "quality factor of the tilt modes"),
    ("Q_bounce", "1", "quality factor of the bounce mode"),
)
# per-tether fabrication deviations (issue 6): (suffix, TetherDeviation field, unit, description)
_DEVIATION_KINDS = (
    ("d_length", "length", "m", "change of the tether length"),
    ("d_width", "width", "m", "change of the tether width"),
    ("d_thickness", "thickness", "m", "change of the tether thickness"),
    ("angle", "angle", "rad", "error of the tether's angular position about E1"),
    ("skew", "skew", "rad", "sidewall skew of the tether section (parallelogram)"),
)
_DEVIATIONS = tuple((f"tether{j}_{suffix}", j, field, unit, f"tether {j}: {text}")
                    for j in range(1, 5) for suffix, field, unit, text in _DEVIATION_KINDS)
_INITIAL = (  # initial value of the buffer entry named without the prefix
    ("initial_theta_1", "rad", "theta_1 at the start time"),
    ("initial_theta_2", "rad", "theta_2 at the start time"),
    ("initial_theta_3", "rad", "theta_3 at the start time"),
    ("initial_x_1", "m", "x_1 at the start time"),
)
# inputs and outputs live in the stepper buffer under their own names (stepper.BUFFER)
_INPUTS = (
    ("rate_1", "rad/s", "angular rate of the die about E1"),
    ("rate_2", "rad/s", "angular rate of the die about E2"),
    ("rate_3", "rad/s", "angular rate of the die about E3"),
    ("torque_1", "N.m", "drive torque about E1"),
    ("torque_2", "N.m", "torque about E2 (force rebalance)"),
    ("torque_3", "N.m", "torque about E3 (force rebalance)"),
    ("force_1", "N", "force along E1"),
    ("accel_1", "m/s2", "die acceleration along E1"),
)
_OUTPUTS = (
    ("theta_1", "rad", "rotor rotation about E1 relative to the die (drive)"),
    ("theta_2", "rad", "rotor rotation about E2 relative to the die (tilt)"),
    ("theta_3", "rad", "rotor rotation about E3 relative to the die (tilt)"),
    ("theta_1_dot", "rad/s", "rate of theta_1"),
    ("theta_2_dot", "rad/s", "rate of theta_2"),
    ("theta_3_dot", "rad/s", "rate of theta_3"),
    ("x_1", "m", "bounce displacement of the rotor along E1"),
    ("x_1_dot", "m/s", "bounce velocity along E1"),
)
_CALCULATED = (
    ("f_drive", "Hz", "first drive natural frequency"),
    ("f_tilt", "Hz", "first tilt natural frequency"),
    ("f_bounce", "Hz", "first bounce natural frequency"),
    ("angular_gain", "1", "gyroscopic angular gain g / M_T"),
    ("tilt_split", "Hz", "frequency split of the two tilt modes (zero for a symmetric device)"),
)


class MemsGyro(GyroSlaveBase):
    """Dual-axis MEMS gyroscope: drive, two tilt and bounce modes with Coriolis coupling."""

    description = ("Dual-axis MEMS gyroscope (rigid rotor on four Green-Naghdi rod tethers): "
                   "first drive, tilt and bounce modes with Coriolis coupling, exact ZOH stepping")
    author = "mems-gyro-fmu"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.01, step_size=2e-6,
                                           tolerance=1e-8)

    variables = (
        tuple(Var(n, "parameter", u, d, start=float(_DEFAULTS[n])) for n, u, d in _PARAMETERS)
        + tuple(Var(n, "parameter", u, d, start=0.0) for n, _, _, u, d in _DEVIATIONS)
        + tuple(Var(n, "parameter", u, d, start=0.0) for n, u, d in _INITIAL)
        + tuple(Var(n, "input", u, d, start=0.0, array="_buf", index=BUFFER.index(n))
                for n, u, d in _INPUTS)
        + tuple(Var(n, "output", u, d, array="_buf", index=BUFFER.index(n), depends_on=())
                for n, u, d in _OUTPUTS)
        + tuple(Var(n, "calculatedParameter", u, d) for n, u, d in _CALCULATED)
    )

    def allocate(self) -> None:
        self._buf = np.zeros(len(BUFFER))  # states, held inputs and rates (stepper.BUFFER)
        self._stepper = None

    def _design(self) -> Design:
        return Design(**{name: float(getattr(self, name)) for name, _, _ in _PARAMETERS})

    def _deviations(self, design: Design) -> tuple:
        values = {j: {} for j in range(1, 5)}
        for name, j, field, _, _ in _DEVIATIONS:
            values[j][field] = float(getattr(self, name))
        for name, j, field, _, _ in _DEVIATIONS:
            if field in ("length", "width", "thickness"):
                nominal = getattr(design, "tether_" + field if field != "thickness" else field)
                if nominal + values[j][field] <= 0.0:
                    raise ParameterError(name, f"leaves a non-positive tether {field}",
                                         values[j][field])
            if field == "skew" and abs(values[j][field]) >= 0.7:
                raise ParameterError(name, "must be below 0.7 rad (40 deg)", values[j][field])
        return tuple(TetherDeviation(**values[j]) for j in range(1, 5))

    def validate_parameters(self) -> None:
        self._deviations(self._design())  # ValueError names the field (= the parameter)
        for name, _, _ in _INITIAL:
            value = float(getattr(self, name))
            if abs(value) > 0.5:
                raise ParameterError(name, "must be a small displacement (|value| <= 0.5)", value)

    def compute_initial(self) -> None:
        design = self._design()
        deviations = self._deviations(design)
        if all(d.is_zero() for d in deviations):
            model = ModalModel.from_design(design)
        else:
            model = imperfect_modal_model(ImperfectDevice(design, deviations))
        self._stepper = ExactStepper(model)
        f = model.coupled_frequencies_hz()
        self.f_drive, self.f_tilt, self.f_bounce = float(f[0]), float(f[1]), float(f[3])
        self.tilt_split = float(f[2] - f[1])
        self.angular_gain = float(model.angular_gain)
        for name, _, _ in _OUTPUTS:
            self._buf[BUFFER.index(name)] = 0.0
        for name, _, _ in _INITIAL:
            self._buf[BUFFER.index(name.removeprefix("initial_"))] = float(getattr(self, name))

    def on_state_restored(self) -> None:
        if self._stepper is None and self._initialized:
            self.compute_initial()

    def advance(self, current_time: float, step_size: float) -> bool:
        self._stepper.advance(self._buf, step_size)
        return True
