"""The signal interfaces of the project, declared once: name, unit and meaning of every input,
output, state and parameter of the python-control systems and of the FMUs (SPEC 3.2, 4).

Everything else derives from these tables: the state and input names of
:class:`~reduced_order.models.modal_model.ModalModel` and of the python-control systems
(:mod:`reduced_order.models.statespace`), the variables of the FMU slaves in ``fmu_src/``
(``modelDescription.xml`` units and descriptions), the output order of the electronics
(:mod:`reduced_order.models.electronics`) and the wiring of the co-simulation master
(:mod:`system_examples.closed_loop`). Units are FMI unit strings (``N.m``, ``m/s2``).

Standard library only: vendored into every FMU.

>>> names(RATES)
('rate_1', 'rate_2', 'rate_3')
>>> signal("torque_1").unit
'N.m'
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

__all__ = [
    "Signal", "Interface", "names", "signal", "DRIVE_ELECTRONICS", "SENSE_ELECTRONICS",
    "RATES", "MECHANICAL_INPUTS", "COORDINATES", "STATES", "MEMS_GYRO_INPUTS",
    "MEMS_GYRO_OUTPUTS", "MEMS_GYRO_CALCULATED", "NOISE_SWITCHES", "MEMS_GYRO_NOISE_PARAMETERS",
    "DRIVE_ELECTRONICS_NOISE_PARAMETERS", "SENSE_ELECTRONICS_NOISE_PARAMETERS",
    "GYRO_SENSOR_INPUTS", "GYRO_SENSOR_OUTPUTS", "GYRO_SENSOR_PARAMETERS",
    "GYRO_SENSOR_NOISE_PARAMETERS",
    "INITIAL_CONDITIONS", "DEVIATION_KINDS",
    "TETHER_DEVIATIONS", "TETHER_DEVIATION_FIELDS",
    "DRIVE_ELECTRONICS_INPUTS", "DRIVE_ELECTRONICS_OUTPUTS", "DRIVE_ELECTRONICS_PARAMETERS",
    "SENSE_ELECTRONICS_INPUTS", "SENSE_ELECTRONICS_OUTPUTS", "SENSE_ELECTRONICS_PARAMETERS",
    "SENSE_ESTIMATES", "RATE_DERIVATIVES", "MEMS_GYRO_OPTIONS", "RATE_STEP_KICK",
]


@dataclass(frozen=True)
class Signal:
    """One named signal or parameter.

    Attributes
    ----------
    name : str
        Identifier used everywhere (python-control signal name, FMU variable name).
    unit : str
        SI unit as an FMI unit string (``"1"`` for dimensionless).
    description : str
        One line: what it is.
    type : str
        FMI base type of the value: ``"Real"`` (default), ``"Integer"`` or ``"Boolean"``.
    """

    name: str
    unit: str
    description: str
    type: str = "Real"


@dataclass(frozen=True)
class Interface:
    """The signals of one simulation unit (an FMU or a python-control system).

    Attributes
    ----------
    description : str
        One line: what the unit is (the FMU's description).
    parameters, inputs, outputs : tuple of Signal
        In value order (the unit's arrays follow it).
    """

    description: str
    parameters: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]


def names(signals: Iterable[Signal]) -> tuple[str, ...]:
    """The names of ``signals``, in order.

    Parameters
    ----------
    signals : iterable of Signal
        Declared signals.

    Returns
    -------
    tuple of str
        Their names.
    """
    return tuple(s.name for s in signals)


# ------------------------------------------------------------------------------- the device
#: angular rate of the die (SPEC 2.5), inputs of the nonlinear python-control model and the FMU
RATES = (
    Signal("rate_1", "rad/s", "angular rate of the die about E1"),
    Signal("rate_2", "rad/s", "angular rate of the die about E2"),
    Signal("rate_3", "rad/s", "angular rate of the die about E3"),
)
#: angular acceleration of the die (SPEC 9.2): optional inputs of the python-control systems
#: (the FMU takes it from the steps of its held rates)
RATE_DERIVATIVES = tuple(Signal(f"{r.name}_dot", "rad/s2", f"angular acceleration of the die "
                                f"about E{k}") for k, r in enumerate(RATES, start=1))
#: generalised forces on the four modes, the inputs ``u`` of the ModalModel
MECHANICAL_INPUTS = (
    Signal("torque_1", "N.m", "drive torque about E1"),
    Signal("torque_2", "N.m", "torque about E2 (force rebalance)"),
    Signal("torque_3", "N.m", "torque about E3 (force rebalance)"),
    Signal("force_1", "N", "force along E1"),
    Signal("accel_1", "m/s2", "die acceleration along E1"),
)
#: generalised coordinates ``q`` of the ModalModel: first modes at unit rotor motion
COORDINATES = (
    Signal("theta_1", "rad", "rotor rotation about E1 relative to the die (drive)"),
    Signal("theta_2", "rad", "rotor rotation about E2 relative to the die (tilt)"),
    Signal("theta_3", "rad", "rotor rotation about E3 relative to the die (tilt)"),
    Signal("x_1", "m", "bounce displacement of the rotor along E1"),
)
#: state vector ``x = (q, q')`` of the ModalModel and of the python-control systems
STATES = COORDINATES + (
    Signal("theta_1_dot", "rad/s", "rate of theta_1"),
    Signal("theta_2_dot", "rad/s", "rate of theta_2"),
    Signal("theta_3_dot", "rad/s", "rate of theta_3"),
    Signal("x_1_dot", "m/s", "bounce velocity along E1"),
)
MEMS_GYRO_INPUTS = RATES + MECHANICAL_INPUTS
#: outputs of MemsGyro.fmu, in the order of SPEC 3.2
MEMS_GYRO_OUTPUTS = STATES[0:3] + STATES[4:7] + (STATES[3], STATES[7])
MEMS_GYRO_CALCULATED = (
    Signal("f_drive", "Hz", "first drive natural frequency"),
    Signal("f_tilt", "Hz", "first tilt natural frequency"),
    Signal("f_bounce", "Hz", "first bounce natural frequency"),
    Signal("angular_gain", "1", "gyroscopic angular gain g / M_T"),
    Signal("tilt_split", "Hz",
           "frequency split of the two tilt modes (zero for a symmetric device)"),
)
#: per-tether fabrication deviations of MemsGyro.fmu: (parameter suffix, TetherDeviation field,
#: unit, meaning); parameter ``tether<j>_<suffix>`` for tether j = 1..4
DEVIATION_KINDS = (
    ("d_length", "length", "m", "change of the tether length"),
    ("d_width", "width", "m", "change of the tether width"),
    ("d_thickness", "thickness", "m", "change of the tether thickness"),
    ("angle", "angle", "rad", "error of the tether's angular position about E1"),
    ("skew", "skew", "rad", "sidewall skew of the tether section (parallelogram), below 45 deg"),
)
#: (parameter name, tether j, TetherDeviation field) of every deviation parameter
TETHER_DEVIATION_FIELDS = tuple((f"tether{j}_{suffix}", j, field)
                                for j in range(1, 5) for suffix, field, _, _ in DEVIATION_KINDS)
TETHER_DEVIATIONS = tuple(Signal(name, unit, f"tether {j}: {text}")
                          for (name, j, _), (_, _, unit, text)
                          in zip(TETHER_DEVIATION_FIELDS, DEVIATION_KINDS * 4))
#: parameters of MemsGyro.fmu for the initial state: ``initial_<coordinate>``
INITIAL_CONDITIONS = tuple(Signal(f"initial_{c.name}", c.unit, f"{c.name} at the start time")
                           for c in COORDINATES)

#: how a change of the rate inputs between two communication points acts (MemsGyro, GyroSensor)
RATE_STEP_KICK = Signal(
    "rate_step_kick", "1",
    "true: a change of the rate inputs is a true step of the die's rate, an impulse of angular "
    "acceleration that rings the tilt; false: the inputs are samples of a smooth motion (the "
    "angular acceleration over a step is the change from the previous sample over the step, or "
    "the input derivative)", "Boolean")
#: switches of MemsGyro.fmu's physics beyond the linear model (SPEC 9)
MEMS_GYRO_OPTIONS = (
    Signal("geometric_nonlinearity", "1",
           "true: the tethers' stretching nonlinearity (hardening drive, drive-induced tilt and "
           "bounce stiffening; SPEC 9.1); false: the linear model", "Boolean"),
    RATE_STEP_KICK,
)

#: the switch and the seed of every FMU's noise (SPEC 8)
NOISE_SWITCHES = (
    Signal("noise_enabled", "1", "true: the noise sources act", "Boolean"),
    Signal("noise_seed", "1", "seed of the noise (equal seeds give equal noise)", "Integer"),
)
#: noise parameters of MemsGyro.fmu
MEMS_GYRO_NOISE_PARAMETERS = (
    Signal("temperature", "K", "temperature of the Brownian (thermomechanical) forces"),
) + NOISE_SWITCHES
_PICKOFF_NOISE = Signal("pickoff_noise", "rad/sqrt(Hz)",
                        "input-referred angle noise density of each pickoff readout (white)")
_ADC_LSB = Signal("adc_lsb", "rad", "quantisation step of the angle inputs' ADC (0: off)")
_FLICKER_CORNER = Signal(
    "flicker_corner", "Hz",
    "1/f corner of the sense readout: about the carrier its noise density is pickoff_noise^2 "
    "(1 + flicker_corner/|f - f_drive|) (0: white only)")
#: noise parameters of the electronics FMUs: the readout of each angle input
DRIVE_ELECTRONICS_NOISE_PARAMETERS = (_PICKOFF_NOISE, _ADC_LSB) + NOISE_SWITCHES
SENSE_ELECTRONICS_NOISE_PARAMETERS = (_PICKOFF_NOISE, _FLICKER_CORNER, _ADC_LSB) + NOISE_SWITCHES

# ------------------------------------------------------------------------------- electronics
DRIVE_ELECTRONICS_INPUTS = (Signal("theta_1", "rad", "drive pickoff: rotor rotation about E1"),)
DRIVE_ELECTRONICS_OUTPUTS = (
    Signal("torque_1", "N.m",
           "drive torque about E1, in phase with the drive velocity when locked"),
    Signal("ref_cos", "1", "in-phase reference cos(phi) of the NCO (drive velocity phase)"),
    Signal("ref_sin", "1", "quadrature reference sin(phi) of the NCO (drive displacement phase)"),
    Signal("f_est", "Hz", "estimated drive frequency (NCO frequency)"),
    Signal("amplitude_est", "rad", "estimated drive amplitude (demodulated theta_1)"),
    Signal("phase_error", "rad", "PLL phase error (drive response phase minus NCO phase)"),
    Signal("torque_amplitude", "N.m", "drive torque amplitude commanded by the AGC"),
)
_LPF = (
    Signal("lpf_cutoff", "Hz", "cut-off of the demodulator low-pass filters (Butterworth)"),
    Signal("lpf_order", "1", "order of the demodulator low-pass filters (1..8)", "Integer"),
)
#: the loop gains and the sense-mode switch that the electronics FMUs and GyroSensor.fmu share
_AGC_GAINS = (
    Signal("agc_kp", "N.m/rad",
           "AGC proportional gain: torque amplitude per rad of amplitude error"),
    Signal("agc_ki", "N.m/(rad.s)", "AGC integral gain"),
)
_FR_GAINS = (
    Signal("fr_kp", "N.m/rad", "force-rebalance proportional gain per channel"),
    Signal("fr_ki", "N.m/(rad.s)", "force-rebalance integral gain per channel"),
)
_FORCE_REBALANCE = Signal("force_rebalance", "1",
                          "sense mode: false open loop, true force rebalance", "Boolean")
DRIVE_ELECTRONICS_PARAMETERS = (
    Signal("f_center", "Hz", "free-running NCO frequency (default: the drive natural frequency)"),
    Signal("amplitude_setpoint", "rad", "drive amplitude setpoint of the AGC"),
    Signal("pll_kp", "1/s",
           "PLL proportional gain: NCO frequency correction [rad/s] per rad of phase error"),
    Signal("pll_ki", "1/s2", "PLL integral gain [rad/s2 per rad of phase error]"),
    Signal("pll_range", "Hz", "largest NCO frequency correction"),
    *_AGC_GAINS,
    Signal("torque_limit", "N.m",
           "largest drive torque amplitude (AGC output clamp, with anti-windup)"),
) + _LPF
SENSE_ELECTRONICS_INPUTS = (
    Signal("theta_2", "rad", "tilt pickoff: rotor rotation about E2"),
    Signal("theta_3", "rad", "tilt pickoff: rotor rotation about E3"),
    Signal("ref_cos", "1", "in-phase drive reference cos(phi) (from DriveElectronics)"),
    Signal("ref_sin", "1", "quadrature drive reference sin(phi) (from DriveElectronics)"),
    Signal("f_est", "Hz", "drive (NCO) frequency (from DriveElectronics), for the torque timing"),
)
#: the calibrated outputs of the sense chain (rate units)
SENSE_ESTIMATES = (
    Signal("rate_2_est", "rad/s", "estimated angular rate about E2"),
    Signal("rate_3_est", "rad/s", "estimated angular rate about E3"),
    Signal("quadrature_2_est", "rad/s", "quadrature channel of the E2 rate, in rate units"),
    Signal("quadrature_3_est", "rad/s", "quadrature channel of the E3 rate, in rate units"),
)
SENSE_ELECTRONICS_OUTPUTS = SENSE_ESTIMATES + (
    Signal("torque_2", "N.m", "rebalance torque about E2 (zero in open loop)"),
    Signal("torque_3", "N.m", "rebalance torque about E3 (zero in open loop)"),
    Signal("theta_2_I", "rad", "demodulated theta_2, in phase with the drive velocity (Coriolis)"),
    Signal("theta_2_Q", "rad", "demodulated theta_2, quadrature"),
    Signal("theta_3_I", "rad", "demodulated theta_3, in phase with the drive velocity (Coriolis)"),
    Signal("theta_3_Q", "rad", "demodulated theta_3, quadrature"),
)
SENSE_ELECTRONICS_PARAMETERS = (
    Signal("scale_factor", "s",
           "in-phase mechanical scale factor Re S [rad of tilt per rad/s of rate]"),
    Signal("rebalance_scale_factor", "N.m.s/rad",
           "Coriolis torque amplitude per unit rate, g a w_D"),
    _FORCE_REBALANCE,
    *_FR_GAINS,
    Signal("torque_limit", "N.m",
           "largest rebalance torque amplitude per channel (anti-windup clamp)"),
    Signal("quadrature_control", "1",
           "open loop: null the quadrature channels with a torque in phase with the drive "
           "displacement", "Boolean"),
    Signal("qc_ki", "N.m/(rad.s)", "quadrature-control integral gain per axis"),
    Signal("qc_torque_limit", "N.m",
           "largest quadrature-control torque amplitude per axis (anti-windup clamp)"),
) + _LPF

# ------------------------------------------------------------------------------ the sensor
#: GyroSensor.fmu (SPEC 8): the whole sensor at baseband, rate in, measured rate out
GYRO_SENSOR_INPUTS = RATES
GYRO_SENSOR_OUTPUTS = SENSE_ESTIMATES + (
    Signal("drive_amplitude", "rad", "drive amplitude measured by the AGC"),
    Signal("angle_2_increment", "rad",
           "integral of rate_2_est over the last communication step (delta angle)"),
    Signal("angle_3_increment", "rad",
           "integral of rate_3_est over the last communication step (delta angle)"),
)
#: the electronics of GyroSensor.fmu (the device parameters are the design's and the deviations)
GYRO_SENSOR_PARAMETERS = (
    Signal("drive_amplitude_setpoint", "rad", "drive amplitude setpoint of the AGC"),
    _FORCE_REBALANCE,
    Signal("scale_factor", "s",
           "calibration Re S [rad of tilt per rad/s] (0: the nominal device's at the setpoint)"),
    Signal("rebalance_scale_factor", "N.m.s/rad",
           "force-rebalance calibration g a w_D (0: the nominal device's at the setpoint)"),
    *_FR_GAINS,
    *_AGC_GAINS,
    Signal("drive_lpf_cutoff", "Hz", "cut-off of the drive demodulator low-pass (Butterworth)"),
    Signal("drive_lpf_order", "1", "order of the drive demodulator low-pass (1..8)", "Integer"),
    Signal("drive_phase", "rad",
           "drive phase at t = 0, theta_1 = a sin(w t + drive_phase): the phase of the die's "
           "inertial forcing on the tilt"),
    RATE_STEP_KICK,
) + _LPF
GYRO_SENSOR_NOISE_PARAMETERS = (
    Signal("temperature", "K", "temperature of the Brownian (thermomechanical) forces"),
    _PICKOFF_NOISE, _FLICKER_CORNER, _ADC_LSB,
) + NOISE_SWITCHES

# later groups win: a device signal keeps its device meaning where an electronics unit reads it
DRIVE_ELECTRONICS = Interface(
    "Gyroscope drive electronics: PLL (phase detector, PI loop filter, NCO) locked onto the drive "
    "resonance and AGC holding the drive amplitude; loop gains from python-control designs",
    DRIVE_ELECTRONICS_PARAMETERS, DRIVE_ELECTRONICS_INPUTS, DRIVE_ELECTRONICS_OUTPUTS)
SENSE_ELECTRONICS = Interface(
    "Gyroscope sense electronics: synchronous demodulation of the tilt pickoffs into Coriolis and "
    "quadrature channels, low-pass filtering, calibrated rate estimates, optional force "
    "rebalance", SENSE_ELECTRONICS_PARAMETERS, SENSE_ELECTRONICS_INPUTS, SENSE_ELECTRONICS_OUTPUTS)

_ALL = {s.name: s for group in (DRIVE_ELECTRONICS_OUTPUTS, SENSE_ELECTRONICS_INPUTS,
                                SENSE_ELECTRONICS_OUTPUTS, GYRO_SENSOR_OUTPUTS,
                                MEMS_GYRO_CALCULATED, MEMS_GYRO_INPUTS, STATES) for s in group}


def signal(name: str) -> Signal:
    """The declared :class:`Signal` called ``name`` (inputs, outputs and states of any unit).

    Parameters
    ----------
    name : str
        Signal name, e.g. ``"theta_1"``.

    Returns
    -------
    Signal
        Its declaration (name, unit, description).

    Raises
    ------
    KeyError
        If no signal of that name is declared.
    """
    return _ALL[name]
