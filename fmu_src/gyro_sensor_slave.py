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

The input ``die_temperature`` [K] (start 300 K) sets the mechanics (the device scaled by
similarity to its material at that temperature,
:func:`reduced_order.models.temperature.device_at_temperature`), the temperature of the
Brownian forces and so the lock frequency (the PLL follows the drive); the electronics keep
their calibration of the device at its ``reference_temperature`` (they do not know the
temperature: a ``scale_factor`` of 0 is the nominal device's at the reference). The rule that
keeps a step cheap: whenever the input differs from the temperature of the model in use by more
than ``SENSOR_TEMPERATURE_STEP`` (0.1 K) at the start of a step, the model is rebuilt at the
input's temperature (the sensor model and the stepper's matrices, a few milliseconds); the
state vector carries over unchanged (same layout), the rate memory and the noise stream
continue and the drive phase stays continuous; in between the model is held, so the input
needs no derivative. A rebuilt model whose loop is unstable is refused like at
initialisation: the step is discarded with a one-line log. The temperature of the model in use
is part of the FMU state, and a discarded step takes back its rebuild.

The rate inputs are samples of a smooth motion held over each step: the Coriolis terms use the
sample, and the die's angular acceleration over the step is the change from the previous sample
over the step, so a system simulator's sampling does not ring the tilt. With input derivatives
(``fmi2SetRealInputDerivatives``, order 1, for the next step) the rate is linear over the step.
With ``rate_step_kick`` a change of the inputs is a true rate step instead, whose impulse rings
the tilt with the phase set by ``drive_phase``
(:class:`reduced_order.models.rate_sampling.RateSampling`).

Geometric nonlinearity: with the Boolean parameter ``geometric_nonlinearity`` (default false)
the sensor model has the tethers' stretching at the operating point of the setpoint
(:func:`reduced_order.models.sensor.sensor_model` with the nominal design's terms,
:mod:`reduced_order.models.geometric_nonlinearity`, computed at initialisation): the drive at
the backbone's ``f_D(a)`` (the lock frequency), tilt and bounce with their mean stiffening and
the ``2 f_D`` modulation of their stiffness, so it has MemsGyro.fmu's split and scale factor
with the same option; a ``scale_factor`` or ``rebalance_scale_factor`` of 0 is then the
operating point's calibration (:func:`reduced_order.models.operating_point.operating_point`). A
setpoint beyond the range of the stretching's fits fails initialisation. Off, the sensor is the
linear model as without the option.

Runs with numpy and scipy only: the build vendors the modules this file imports into
``resources/``; the defaults are ``resources/gyrosensor_defaults.json``.
"""


import numpy as np

from fmu_src.slave_base import DefaultExperiment, GyroSlaveBase, build_defaults, declare
from reduced_order.constants import (
    SENSOR_GROWTH_LIMIT,
    SENSOR_STEP_SIZE,
    SENSOR_STOP_TIME,
    SENSOR_TEMPERATURE_STEP,
)
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.reductors import device_modal_model, symmetric_modal_model
from reduced_order.models.sensor import (
    SensorElectronics,
    SensorNoise,
    SensorStepper,
    sensor_model,
)
from reduced_order.models.temperature import device_at_temperature
from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import deviations_from_parameters
from reduced_order.signals import (
    DIE_TEMPERATURE,
    GYRO_SENSOR_INPUTS,
    GYRO_SENSOR_NOISE_PARAMETERS,
    GYRO_SENSOR_OPTIONS,
    GYRO_SENSOR_OUTPUTS,
    GYRO_SENSOR_PARAMETERS,
    RATES,
    TETHER_DEVIATIONS,
    names,
)
from reduced_order.version import __version__

_DEFAULTS = build_defaults(__file__, "gyrosensor_defaults.json")
_PARAMETERS = Design.parameters()
#: the slot of the die temperature in the inputs (after the rates)
_DIE = names(GYRO_SENSOR_INPUTS).index(DIE_TEMPERATURE.name)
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
    # the rates only: the model is held at a die temperature between rebuilds
    input_derivatives = names(RATES)

    variables = (
        declare(_PARAMETERS, "parameter", start=_DEFAULTS)
        + declare(TETHER_DEVIATIONS, "parameter", start=0.0)
        + declare(GYRO_SENSOR_PARAMETERS, "parameter", start=_DEFAULTS)
        + declare(GYRO_SENSOR_NOISE_PARAMETERS, "parameter", start=_DEFAULTS)
        + declare(GYRO_SENSOR_OPTIONS, "parameter")
        + declare(GYRO_SENSOR_INPUTS, "input", start=dict.fromkeys(names(RATES), 0.0),
                  array="_u")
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
            {p.name: getattr(self, p.name) for p in GYRO_SENSOR_PARAMETERS}, nominal,
            self._terms)

    def validate_parameters(self) -> None:
        # the ranges are checked; the relations between them: ValueError names the field
        self._device()

    def _sensor_at(self, temperature: float):
        """The sensor model at a die temperature [K]; ``ValueError`` if a loop is unstable."""
        model = device_at_temperature(self._reference, self._nominal_design, temperature)
        noise = None
        if self.noise_enabled:
            noise = SensorNoise(temperature, self.pickoff_noise, self.flicker_corner,
                                self.adc_lsb, self._h_adc)
        sensor = sensor_model(model, self._calibrated, noise, self._terms)
        unstable = sensor.unstable_loop(SENSOR_GROWTH_LIMIT)
        if unstable is not None:  # a relation between the loop's parameters and the device
            loop, re = unstable
            gains = ", ".join(f"{n} = {getattr(self, n):g}" for n in _LOOP_PARAMETERS[loop])
            raise ValueError(f"the {loop} loop is unstable for this device at {temperature:g} K "
                             f"(it grows at {re:.3g} 1/s, beyond {SENSOR_GROWTH_LIMIT:g} 1/s): "
                             f"its parameters ({gains}) must suit the device's design "
                             "parameters")
        return sensor

    def compute_initial(self) -> None:
        design, deviations = self._device()
        nominal = symmetric_modal_model(design)
        self._nominal_design = design
        self._reference = device_modal_model(design, deviations)  # at reference_temperature
        # the tethers' stretching: the nominal design's terms (the calibration's too)
        self._terms = geometric_nonlinearity(design) if self.geometric_nonlinearity else None
        # the electronics' calibration and clock: the nominal device's at the reference; the
        # ADC samples at the carrier-level electronics step, T_drive / 32
        self._calibrated = self._electronics(nominal)
        self._h_adc = nominal.communication_step()
        temperature = float(self._u[_DIE])
        sensor = self._sensor_at(temperature)
        self._model_temperature = temperature
        self._rebuilt_from = None  # the model temperature before this step's rebuild
        self._stepped = False
        self._stepper = SensorStepper(sensor, self.noise_seed if self.noise_enabled else None,
                                      self.drive_phase, bool(self.rate_step_kick))
        self._rates = self._u[:len(RATES)]
        self._du = self.derivative_view("_u", 0, len(RATES))
        self._x = self._stepper.initial_state()
        self._x_saved = np.empty_like(self._x)
        self._y[...] = sensor.C @ self._x

    def on_state_restored(self) -> None:
        if self._x.shape != self._x_saved.shape:
            raise ValueError(f"the FMU state has {self._x.size} internal states, "
                             f"this instance {self._x_saved.size}")

    def advance(self, current_time: float, step_size: float) -> bool:
        self._stepped, self._rebuilt_from = False, None
        temperature = float(self._u[_DIE])
        if abs(temperature - self._model_temperature) > SENSOR_TEMPERATURE_STEP:
            try:
                sensor = self._sensor_at(temperature)
            except ValueError as exc:
                self.log(f"fmi2DoStep: die_temperature = {temperature:g} K at t = "
                         f"{current_time!r} s: {exc}", "warning", "logStatusWarning")
                return False
            self._stepper.retarget(sensor, current_time)
            self._rebuilt_from, self._model_temperature = self._model_temperature, temperature
        np.copyto(self._x_saved, self._x)
        self._stepped = True
        self._y[...] = self._stepper.step(self._x, self._rates, step_size, current_time,
                                          self._du)
        return True

    def discard_step(self) -> None:
        if self._stepped:  # the step and a rebuild before it
            np.copyto(self._x, self._x_saved)
            self._stepper.undo()
            if self._rebuilt_from is not None:
                self._model_temperature = self._rebuilt_from
        self._stepped, self._rebuilt_from = False, None

    def extra_state(self) -> dict:
        return {"stepper": self._stepper.state(), "model_temperature": self._model_temperature}

    def restore_extra_state(self, values: dict) -> None:
        if set(values) != {"stepper", "model_temperature"}:
            raise ValueError("not a GyroSensor state")
        temperature = values["model_temperature"]
        low, high = DIE_TEMPERATURE.minimum, DIE_TEMPERATURE.maximum
        if not (isinstance(temperature, float) and low <= temperature <= high):
            raise ValueError(f"not a GyroSensor state: model temperature {temperature!r}")
        sensor = (None if temperature == self._model_temperature
                  else self._sensor_at(temperature))
        self._stepper.restore(values["stepper"], sensor)
        self._model_temperature = temperature
        self._stepped, self._rebuilt_from = False, None
