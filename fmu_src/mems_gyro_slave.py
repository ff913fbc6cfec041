"""MemsGyro: the reduced-order dual-axis gyroscope as an FMI 2.0 co-simulation slave.

At initialisation the slave rebuilds the design from its parameters (validated: a value outside
its documented range, the variable's ``min`` and ``max``, or one that breaks a relation between
parameters fails initialisation with a log message naming the parameter), solves the exact modal
problem and assembles the modal equations with Coriolis coupling. Non-zero per-tether deviations
(``tether<j>_d_length`` ... ``tether<j>_skew``) switch to the six-degree-of-freedom model of the
imperfect device (:mod:`reduced_order.physics.imperfect_device`), whose elastic coupling
produces quadrature and cross-axis sensitivity. The die's ``temperature`` sets the material
(Young's modulus, thermal expansion and quality factors about the design's
``reference_temperature``, :mod:`reduced_order.physics.temperature`): the model is the device's
at the reference scaled by similarity
(:func:`reduced_order.models.temperature.modal_model_at_temperature`), and the calculated
parameters (``f_drive`` ...) are those of the device at ``temperature``; at the reference it is
the very model of the reference, and 0 (no Brownian forces) leaves the material there. Each
communication step is the exact zero-order-hold map of those equations for the held inputs and
rates (any step size, variable steps allowed). With ``noise_enabled`` the Brownian forces of the
damping (fluctuation-dissipation, at ``temperature``) add the exact noise increment of each
step, seeded by ``noise_seed`` (:class:`reduced_order.models.noise.ThermalNoise`). The state,
the held inputs and the rates live in one array that the FMU state saves (with the stepper's
decision state and the noise generator's), so a restore repeats the trajectory.

The die's angular acceleration ``W'`` acts on the rotation modes as the inertial torques
``-b W'`` (``b`` = :attr:`~reduced_order.models.modal_model.ModalModel.inertial_participation`).
By default the rate inputs are samples of a smooth motion
(:class:`reduced_order.models.rate_sampling.RateSampling`): the Coriolis terms use the held
sample and the acceleration over a step is the constant change from the previous sample over
the step, added to the held torques (exact for that motion); with input derivatives
(``fmi2SetRealInputDerivatives``, order 1, for the next step) the acceleration is the
derivative and the Coriolis terms use the linear rate's mean over the step (its mid-step value;
the step is a small fraction of a drive period, so the Coriolis terms' variation within it is
of second order). With ``rate_step_kick`` a change ``dW`` of the inputs is a true rate step: an
impulse of angular acceleration at the step boundary, so the modal velocities jump by
``-M^-1 b dW`` (:meth:`~reduced_order.models.modal_model.ModalModel.angular_acceleration_input`)
before the step, exact for zero-order-hold rates. The previous sample is part of the FMU state;
a discarded step undoes it. The first step has no previous sample, so no acceleration: the die
is taken to turn steadily at the first sample before the start time.

Geometric nonlinearity: with the Boolean parameter ``geometric_nonlinearity`` the
modal equations gain the tethers' stretching terms
(:mod:`reduced_order.models.geometric_nonlinearity`, computed at initialisation from the design
parameters by the nonlinear rod, about 15 ms; an imperfect device gets its nominal design's
terms; they are relative and angle-based, the same at every temperature), and each step is the
Lawson-Gauss collocation of
:class:`reduced_order.models.nonlinear_stepper.NonlinearStepper` (exact linear propagator, the
nonlinear and Coriolis torques integrated to order 12 on substeps of at most T_drive / 32). Its
result depends on the buffer and the step size only, so the FMU state is unchanged. Off (the
default) the FMU steps exactly as without the option.

Runs with numpy and scipy only: the build vendors the modules this file imports into
``resources/`` (:func:`fmu_src.fmu_builder.vendored_modules`), and the parameter defaults
(preset ``paper``, fitted at build time) are read from ``resources/memsgyro_defaults.json``. The
slave (a :class:`pythonfmu.Fmi2Slave`, :mod:`fmu_src.slave_base`) runs on the project's FMI
runtime or on pythonfmu's: the buffer ``_buf`` is a view of the FMU's Real variables.
"""

import math

import numpy as np

from fmu_src.slave_base import DefaultExperiment, GyroSlaveBase, build_defaults, declare
from reduced_order.constants import FMU_STEP_SIZE, FMU_STOP_TIME
from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity
from reduced_order.models.plant import BUFFER_INDEX, Plant
from reduced_order.models.reductors import device_modal_model
from reduced_order.models.temperature import device_at_temperature
from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import deviations_from_parameters
from reduced_order.physics.temperature import material_scaling
from reduced_order.signals import (
    INITIAL_CONDITIONS,
    MEMS_GYRO_CALCULATED,
    MEMS_GYRO_INPUTS,
    MEMS_GYRO_NOISE_PARAMETERS,
    MEMS_GYRO_OPTIONS,
    MEMS_GYRO_OUTPUTS,
    TETHER_DEVIATIONS,
)
from reduced_order.version import __version__

_DEFAULTS = build_defaults(__file__, "memsgyro_defaults.json")
_PARAMETERS = Design.parameters()
#: the largest displacement of each coordinate, that of its initial condition [rad, m]
_DISPLACEMENT_BOUND = {p.name.removeprefix("initial_"): p.maximum for p in INITIAL_CONDITIONS}


class MemsGyro(GyroSlaveBase):
    """Dual-axis MEMS gyroscope: drive, two tilt and bounce modes with Coriolis coupling."""

    description = ("Dual-axis MEMS gyroscope (rigid rotor on four Green-Naghdi rod tethers): "
                   "first drive, tilt and bounce modes with Coriolis coupling, exact ZOH stepping; "
                   "material and Brownian forces at the die temperature; optional geometric "
                   "(tether stretching) nonlinearity")
    version = __version__
    default_experiment = DefaultExperiment(0.0, FMU_STOP_TIME, FMU_STEP_SIZE)
    input_derivatives = tuple(p.name for p in MEMS_GYRO_INPUTS if p.name.startswith("rate_"))

    variables = (
        declare(_PARAMETERS, "parameter", start=_DEFAULTS)
        + declare(TETHER_DEVIATIONS, "parameter", start=0.0)
        + declare(INITIAL_CONDITIONS, "parameter", start=0.0)
        + declare(MEMS_GYRO_NOISE_PARAMETERS, "parameter",
                  start={"noise_enabled": 0})
        + declare(MEMS_GYRO_OPTIONS, "parameter", start={"geometric_nonlinearity": 0,
                                                         "rate_step_kick": 0})
        + declare(MEMS_GYRO_INPUTS, "input", start=0.0, array="_buf", index=BUFFER_INDEX)
        + declare(MEMS_GYRO_OUTPUTS, "output", array="_buf", index=BUFFER_INDEX, depends_on=())
        + declare(MEMS_GYRO_CALCULATED, "calculatedParameter")
    )

    def allocate(self) -> None:
        # self._buf: states, held inputs and rates (stepper.BUFFER), a view of the Real table
        self._plant = None

    def _design(self) -> Design:
        return Design(**{p.name: float(getattr(self, p.name)) for p in _PARAMETERS})

    def _deviations(self, design: Design) -> tuple:
        return deviations_from_parameters(  # ValueError names the parameter
            design, {p.name: float(getattr(self, p.name)) for p in TETHER_DEVIATIONS})

    def validate_parameters(self) -> None:
        # the ranges are checked; the relations between them: ValueError names the field
        design = self._design()
        self._deviations(design)
        if self.temperature:  # the material model at the temperature (0: no Brownian forces)
            material_scaling(design, self.temperature)

    def compute_initial(self) -> None:
        design = self._design()
        model = device_at_temperature(device_modal_model(design, self._deviations(design)),
                                      design, self.temperature)
        self._plant = Plant(
            model, geometric_nonlinearity(design) if self.geometric_nonlinearity else None,
            rate_step_kick=bool(self.rate_step_kick),
            noise_seed=self.noise_seed if self.noise_enabled else None,
            temperature=self.temperature, buffer=self._buf)
        offset = BUFFER_INDEX["rate_1"]
        self._rate_derivatives = self.derivative_view("_buf", offset, offset + 3)
        f = model.coupled_frequencies_hz()
        self.f_drive, self.f_tilt, self.f_bounce = float(f[0]), float(f[1]), float(f[3])
        self.tilt_split = float(f[2] - f[1])
        self.angular_gain = float(model.angular_gain)
        for p in MEMS_GYRO_OUTPUTS:
            self._buf[BUFFER_INDEX[p.name]] = 0.0
        for p in INITIAL_CONDITIONS:
            self._buf[BUFFER_INDEX[p.name.removeprefix("initial_")]] = float(getattr(self, p.name))

        # the range of the outputs (a step that leaves it is discarded, a state outside it
        # refused): displacements as the initial conditions, rates of change that times the
        # highest modal angular frequency
        omega = 2.0 * math.pi * float(np.max(f))
        for p in MEMS_GYRO_OUTPUTS:
            bound = _DISPLACEMENT_BOUND[p.name.removesuffix("_dot")]
            bound *= omega if p.name.endswith("_dot") else 1.0
            self._fmi_real_bounds[:, self._fmi_layout[p.name][1]] = (-bound, bound)

    def discard_step(self) -> None:
        self._plant.undo()  # the tables (and the jump) are restored

    def extra_state(self) -> dict:
        return self._plant.state()

    def restore_extra_state(self, values: dict) -> None:
        self._plant.restore(values)

    def advance(self, current_time: float, step_size: float) -> bool:
        self._plant.advance(step_size, tuple(self._rate_derivatives.tolist()))
        return True
