"""GyroSensor: the whole gyroscope as a sensor for system simulators, an FMI 2.0 co-simulation
slave.

Rate in (``rate_1..3`` [rad/s]), measured rate out (``rate_2_est``, ``rate_3_est``, the
quadrature channels and the drive amplitude). At initialisation the slave rebuilds the device
from its parameters exactly as MemsGyro.fmu does (the design, and with non-zero tether
deviations the imperfect device), and the sensor model around it: the baseband model of
mechanics, drive loop and sense chain (:func:`reduced_order.models.sensor.sensor_model`) with
the electronics' parameters, whose defaults are the python-control loop designs of the preset
that also set the defaults of DriveElectronics.fmu and SenseElectronics.fmu. A ``scale_factor``
or ``rebalance_scale_factor`` of 0 means the nominal (symmetric) device's calibration at the
setpoint. A parameter outside its documented range (the variable's ``min`` and ``max``), a
device that breaks a relation between the design parameters, or loop parameters under which a
loop of the sensor model is unstable for the device (it grows faster than
``SENSOR_GROWTH_LIMIT``, a factor e over the default experiment) fail initialisation with a
message naming the parameters. It starts locked at zero rate (its noise states stationary) and
steps exactly for any step size (:class:`reduced_order.models.sensor.SensorStepper`);
``noise_enabled`` (default true) adds the exact noise of each step.

The rate inputs are samples of a smooth motion held over each step: the Coriolis terms use the
sample, and the die's angular acceleration over the step is the change from the previous sample
over the step, so a system simulator's sampling does not ring the tilt. With input derivatives
(``fmi2SetRealInputDerivatives``, order 1, for the next step) the rate is linear over the step.
With ``rate_step_kick`` a change of the inputs is a true rate step instead, whose impulse rings
the tilt with the phase set by ``drive_phase``
(:class:`reduced_order.models.rate_sampling.RateSampling`).

Runs with numpy and scipy only: the build vendors the modules this file imports into
``resources/``; the defaults are ``resources/gyrosensor_defaults.json``.
"""


import numpy as np

from fmu_src.slave_base import DefaultExperiment, GyroSlaveBase, build_defaults, declare
from reduced_order.constants import (
    SENSOR_GROWTH_LIMIT,
    SENSOR_STEP_SIZE,
    SENSOR_STOP_TIME,
)
from reduced_order.models.reductors import device_modal_model, symmetric_modal_model
from reduced_order.models.sensor import (
    SensorElectronics,
    SensorNoise,
    SensorStepper,
    sensor_model,
)
from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import deviations_from_parameters
from reduced_order.signals import (
    GYRO_SENSOR_INPUTS,
    GYRO_SENSOR_NOISE_PARAMETERS,
    GYRO_SENSOR_OUTPUTS,
    GYRO_SENSOR_PARAMETERS,
    TETHER_DEVIATIONS,
    names,
)
from reduced_order.version import __version__

_DEFAULTS = build_defaults(__file__, "gyrosensor_defaults.json")
_PARAMETERS = Design.parameters()
#: the parameters of each closed loop of the sensor model
_LOOP_PARAMETERS = {"drive": ("agc_kp", "agc_ki", "drive_lpf_cutoff", "drive_lpf_order"),
                    "force-rebalance": ("fr_kp", "fr_ki", "lpf_cutoff", "lpf_order")}


class GyroSensor(GyroSlaveBase):
    """Dual-axis MEMS gyroscope sensor at baseband: rate in, measured rate out."""

    description = ("Dual-axis MEMS gyroscope as a sensor (baseband model of mechanics, drive loop "
                   "and sense chain, with noise): rate in, measured rate out, exact for any step")
    version = __version__
    default_experiment = DefaultExperiment(0.0, SENSOR_STOP_TIME, SENSOR_STEP_SIZE)
    state_attributes = ("_x",)
    input_derivatives = names(GYRO_SENSOR_INPUTS)

    variables = (
        declare(_PARAMETERS, "parameter", start=_DEFAULTS)
        + declare(TETHER_DEVIATIONS, "parameter", start=0.0)
        + declare(GYRO_SENSOR_PARAMETERS, "parameter", start=_DEFAULTS)
        + declare(GYRO_SENSOR_NOISE_PARAMETERS, "parameter", start=_DEFAULTS)
        + declare(GYRO_SENSOR_INPUTS, "input", start=0.0, array="_u")
        + declare(GYRO_SENSOR_OUTPUTS, "output", array="_y", depends_on=())
    )

    def allocate(self) -> None:
        self._x = np.zeros(0)
        self._stepper = None

    def _device(self):
        design = Design(**{p.name: float(getattr(self, p.name)) for p in _PARAMETERS})
        deviations = deviations_from_parameters(
            design, {p.name: float(getattr(self, p.name)) for p in TETHER_DEVIATIONS})
        return design, deviations

    def _electronics(self, nominal) -> SensorElectronics:
        return SensorElectronics.from_parameters(
            {p.name: getattr(self, p.name) for p in GYRO_SENSOR_PARAMETERS}, nominal)

    def validate_parameters(self) -> None:
        # the ranges are checked; the relations between them: ValueError names the field
        self._device()

    def compute_initial(self) -> None:
        design, deviations = self._device()
        nominal = symmetric_modal_model(design)
        model = device_modal_model(design, deviations)
        noise = None
        if self.noise_enabled:
            # the ADC samples at the carrier-level electronics step, T_drive / 32
            h_adc = nominal.communication_step()
            noise = SensorNoise(self.temperature, self.pickoff_noise, self.flicker_corner,
                                self.adc_lsb, h_adc)
        sensor = sensor_model(model, self._electronics(nominal), noise)
        unstable = sensor.unstable_loop(SENSOR_GROWTH_LIMIT)
        if unstable is not None:  # a relation between the loop's parameters and the device
            loop, re = unstable
            gains = ", ".join(f"{n} = {getattr(self, n):g}" for n in _LOOP_PARAMETERS[loop])
            raise ValueError(f"the {loop} loop is unstable for this device (it grows at "
                             f"{re:.3g} 1/s, beyond {SENSOR_GROWTH_LIMIT:g} 1/s): its parameters "
                             f"({gains}) must suit the device's design parameters")
        self._stepper = SensorStepper(sensor, self.noise_seed if noise is not None else None,
                                      self.drive_phase, bool(self.rate_step_kick))
        self._du = self.derivative_view("_u", 0, len(GYRO_SENSOR_INPUTS))
        self._x = self._stepper.initial_state()
        self._x_saved = np.empty_like(self._x)
        self._y[...] = sensor.C @ self._x

    def on_state_restored(self) -> None:
        if self._x.shape != self._x_saved.shape:
            raise ValueError(f"the FMU state has {self._x.size} internal states, "
                             f"this instance {self._x_saved.size}")

    def advance(self, current_time: float, step_size: float) -> bool:
        np.copyto(self._x_saved, self._x)
        self._y[...] = self._stepper.step(self._x, self._u, step_size, current_time, self._du)
        return True

    def discard_step(self) -> None:
        np.copyto(self._x, self._x_saved)
        self._stepper.undo()

    def extra_state(self) -> dict:
        return {"stepper": self._stepper.state()}

    def restore_extra_state(self, values: dict) -> None:
        if set(values) != {"stepper"}:
            raise ValueError("not a GyroSensor state")
        self._stepper.restore(values["stepper"])
