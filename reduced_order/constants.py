"""Physical and numerical constants and limits, declared once (SI units).

Standard library only: vendored into the FMUs.
"""

from __future__ import annotations

import math

__all__ = [
    "CLAMPED_CLAMPED_ROOT", "EPSILON_0", "ELECTRODE_GAP", "MAX_SKEW_RAD",
    "DRIVE_AMPLITUDE", "STEPS_PER_DRIVE_PERIOD", "MIN_STEPS_PER_DRIVE_PERIOD",
    "FMU_STOP_TIME", "FMU_STEP_SIZE", "BOLTZMANN", "ROOM_TEMPERATURE", "PICKOFF_NOISE",
    "ARW_TAU_MIN_S", "NOISE_MIN_RECORD_S", "FLICKER_CORNER", "SENSOR_STOP_TIME",
    "SENSOR_STEP_SIZE", "SENSOR_GROWTH_LIMIT", "SENSOR_TEMPERATURE_STEP", "CELSIUS_ZERO",
    "TEMPERATURE_RANGE_C", "TEMPERATURE_STEP_C",
]

#: first root ``beta L`` of ``cos(beta L) cosh(beta L) = 1``: the clamped-clamped
#: Euler-Bernoulli beam, ``omega_1 = (beta L)^2 / L^2 sqrt(EI / lambda)`` [1]
CLAMPED_CLAMPED_ROOT = 4.730040745
#: vacuum permittivity [F/m] (CODATA 2018)
EPSILON_0 = 8.8541878128e-12
#: operating gap between the rotor's underside and the substrate electrodes [m]
ELECTRODE_GAP = 2.0e-6
#: largest sidewall skew of a tether section: the skewed-section model needs ``|s| < 45 deg``
#: (the section degenerates at 45 deg) [rad]
MAX_SKEW_RAD = 0.25 * math.pi
#: drive amplitude: the AGC setpoint and the default of every analysis [rad]: a_1% of
#: the paper device (the amplitude at which the tethers' stretching raises the drive frequency by
#: 1 %, 2.297e-3 rad) rounded down to one significant digit, which
#: ``reduced_order.analysis.backbone.default_drive_amplitude(a_1pct(design))`` derives (a test
#: keeps the two equal)
DRIVE_AMPLITUDE = 0.002
#: communication steps per drive period of the carrier-level co-simulation [1]
STEPS_PER_DRIVE_PERIOD = 32
#: fewest steps per drive period the electronics' demodulation tolerates [1]
MIN_STEPS_PER_DRIVE_PERIOD = 8

#: DefaultExperiment of every FMU of the project: stop time [s] and communication step [s]
#: (about T_drive/34; ``FMU_STOP_TIME / FMU_STEP_SIZE`` is exactly the integer 5000)
FMU_STOP_TIME = 0.01
FMU_STEP_SIZE = 2e-6

#: Boltzmann constant [J/K] (exact in the SI since 2019)
BOLTZMANN = 1.380649e-23
#: default temperature of the noise analysis [K]
ROOM_TEMPERATURE = 300.0
#: 0 degrees Celsius in kelvin [K]
CELSIUS_ZERO = 273.15
#: the default range of the temperature study [degC] (the industrial range) and its step [degC]
TEMPERATURE_RANGE_C = (-40.0, 85.0)
TEMPERATURE_STEP_C = 5.0
#: default pickoff noise density [rad/sqrt(Hz)]: a capacitive readout of 1 fm/sqrt(Hz) at the
#: 250 um rotor rim (well below the thermomechanical floor of the paper device)
PICKOFF_NOISE = 4e-12
#: default 1/f corner of the sense readout [Hz]: with PICKOFF_NOISE a bias instability
#: B = sqrt(2 pi f_c) p / SF of about 10 deg/h for the paper device at 0.002 rad
FLICKER_CORNER = 1.0
#: shortest averaging time of an angle-random-walk read-off [s]: well above the sense low-pass
#: (250 Hz)
ARW_TAU_MIN_S = 0.008
#: shortest noise record [s]: the read-off runs from ARW_TAU_MIN_S to a tenth of the record,
#: two octaves at least
NOISE_MIN_RECORD_S = 40 * ARW_TAU_MIN_S

#: DefaultExperiment of GyroSensor.fmu, the baseband sensor for system simulators: stop time [s]
#: and communication step [s] (it is exact for any step from 1e-5 s to 0.1 s)
SENSOR_STOP_TIME = 1.0
SENSOR_STEP_SIZE = 1e-3
#: the fastest growth [1/s] of a closed loop of GyroSensor.fmu's model that it accepts: less
#: than a factor e over its default experiment (at a very high drive Q nothing but the drive
#: low-pass keeps the AGC from the drive mode's image at twice the carrier, which then grows
#: slowly: 0.024 1/s for the paper device at Q_drive 1e9)
SENSOR_GROWTH_LIMIT = 1.0 / SENSOR_STOP_TIME
#: GyroSensor.fmu follows its die_temperature input by rebuilding its model at the input's
#: temperature whenever the input has moved by more than this from the temperature of the model
#: in use [K] (in between the model is held: with the drive frequency's -31 ppm/K the scale
#: factor held over 0.1 K is off by a few ppm)
SENSOR_TEMPERATURE_STEP = 0.1

#: the refusal of the geometric nonlinearity for an elastic rotor (design field rotor_model = 1),
#: by the stretching terms, the electronics FMUs and GyroSensor.fmu alike (the C text in
#: fmu_src/native/native_model.h is the same): the tilt and bounce stiffening are those of the
#: rigid rotor's modes
RIGID_ROTOR_STRETCHING = ("the tethers' stretching terms are those of the rigid rotor: the "
                          "geometric nonlinearity cannot be combined with rotor_model = 1 "
                          "(elastic)")
