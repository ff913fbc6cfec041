"""The signal interfaces of the project, declared once: name, unit, meaning and documented range
of every input, output, state and parameter of the python-control systems and of the FMUs.

Everything else derives from these tables: the state and input names of
:class:`~reduced_order.models.modal_model.ModalModel` and of the python-control systems
(:mod:`reduced_order.models.statespace`), the variables of the FMU slaves in ``fmu_src/``
(``modelDescription.xml`` units and descriptions), the output order of the electronics
(:mod:`reduced_order.models.electronics`) and the wiring of the co-simulation master
(:mod:`system_examples.closed_loop`). Units are FMI unit strings (``N.m``, ``m/s2``). A range
(``minimum``, ``maximum``, both included) is the FMU variable's ``min`` and ``max``; every
parameter has one, physically meaningful and generous, so that a value outside it fails
initialisation naming the parameter and the range, and a value inside initialises and steps
(relations between parameters are checked where the model is built).

Standard library only: vendored into every FMU.

>>> names(RATES)
('rate_1', 'rate_2', 'rate_3')
>>> signal("torque_1").unit
'N.m'
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from .constants import FLICKER_CORNER, PICKOFF_NOISE, ROOM_TEMPERATURE

__all__ = [
    "interval_text",
    "Signal", "Interface", "names", "signal", "DRIVE_ELECTRONICS", "SENSE_ELECTRONICS",
    "RATES", "MECHANICAL_INPUTS", "COORDINATES", "STATES", "MEMS_GYRO_INPUTS",
    "MEMS_GYRO_OUTPUTS", "MEMS_GYRO_CALCULATED", "NOISE_SWITCHES", "MEMS_GYRO_NOISE_PARAMETERS",
    "DRIVE_ELECTRONICS_NOISE_PARAMETERS", "SENSE_ELECTRONICS_NOISE_PARAMETERS",
    "GYRO_SENSOR_INPUTS", "GYRO_SENSOR_OUTPUTS", "GYRO_SENSOR_PARAMETERS",
    "GYRO_SENSOR_NOISE_PARAMETERS", "DIE_TEMPERATURE",
    "INITIAL_CONDITIONS", "DEVIATION_KINDS",
    "TETHER_DEVIATIONS", "TETHER_DEVIATION_FIELDS",
    "DRIVE_ELECTRONICS_INPUTS", "DRIVE_ELECTRONICS_OUTPUTS", "DRIVE_ELECTRONICS_PARAMETERS",
    "SENSE_ELECTRONICS_INPUTS", "SENSE_ELECTRONICS_OUTPUTS", "SENSE_ELECTRONICS_PARAMETERS",
    "SENSE_ESTIMATES", "RATE_DERIVATIVES", "MEMS_GYRO_OPTIONS", "RATE_STEP_KICK",
    "DRIVE_ELECTRONICS_OPTIONS", "SENSE_ELECTRONICS_OPTIONS", "GYRO_SENSOR_OPTIONS",
]



def interval_text(low: float | None, high: float | None, unit: str = "1") -> str:
    """A closed range as text, the unit after it: ``"[-1e+06, 1e+06] rad/s"``.

    Parameters
    ----------
    low, high : float or None
        The ends (6 significant digits; None: infinite).
    unit : str
        The unit (``"1"``: none).

    >>> interval_text(0.0, 8.0), interval_text(1e-6, None, "m")
    ('[0, 8]', '[1e-06, inf] m')
    """
    lo = "-inf" if low is None else f"{low:.6g}"
    hi = "inf" if high is None else f"{high:.6g}"
    return f"[{lo}, {hi}]" + ("" if unit == "1" else f" {unit}")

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
    minimum, maximum : float or None
        The documented range of the value, both ends included, in ``unit`` (``None``: no
        bound). An FMU writes them as the variable's ``min`` and ``max``: a parameter outside
        fails initialisation, an input outside rejects the step.
    default : float or None
        The start value of a parameter in every FMU that has it, unless the FMU declares
        another (``None``: each FMU declares its own).
    """

    name: str
    unit: str
    description: str
    type: str = "Real"
    minimum: float | None = None
    maximum: float | None = None
    default: float | None = None

    def range_text(self) -> str:
        """The documented range as text, e.g. ``"[0, 1e+06] rad/s"`` (``""``: unbounded).

        >>> Signal("rate_1", "rad/s", "rate", minimum=-1e6, maximum=1e6).range_text()
        '[-1e+06, 1e+06] rad/s'
        """
        if self.minimum is None and self.maximum is None:
            return ""
        return interval_text(self.minimum, self.maximum, self.unit)

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the documented range (NaN never does; a Boolean is 0 or 1).

        Parameters
        ----------
        value : float
            The value, in ``unit``.

        Returns
        -------
        bool
            True inside the range, both ends included.

        >>> Signal("lpf_order", "1", "order", "Integer", minimum=1, maximum=8).contains(9)
        False
        """
        if self.type == "Boolean":
            return value in (0, 1)
        low = -math.inf if self.minimum is None else self.minimum
        high = math.inf if self.maximum is None else self.maximum
        return bool(low <= value <= high)

    def check(self, value: float) -> None:
        """Raise ``ValueError`` naming the parameter and its range unless ``value`` lies in it.

        Parameters
        ----------
        value : float
            The value, in ``unit``.

        Raises
        ------
        ValueError
            ``parameter '<name>' must lie in <range> (got <value>)``.
        """
        if not self.contains(value):
            allowed = "be 0 or 1" if self.type == "Boolean" else f"lie in {self.range_text()}"
            raise ValueError(f"parameter '{self.name}' must {allowed} (got {value!r})")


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
#: angular rate of the die, inputs of the nonlinear python-control model and the FMU
#: the largest angular rate an FMU accepts [rad/s]: far beyond any rate table, small enough
#: that no step can overflow
RATE_BOUND = 1e6
RATES = tuple(Signal(f"rate_{k}", "rad/s", f"angular rate of the die about E{k}",
                     minimum=-RATE_BOUND, maximum=RATE_BOUND) for k in (1, 2, 3))
#: angular acceleration of the die: optional inputs of the python-control systems
#: (the FMU takes it from the steps of its held rates)
RATE_DERIVATIVES = tuple(Signal(f"{r.name}_dot", "rad/s2", f"angular acceleration of the die "
                                f"about E{k}") for k, r in enumerate(RATES, start=1))
#: generalised forces on the four modes, the inputs ``u`` of the ModalModel
#: (torques [N.m] and force [N], acceleration [m/s2]): far beyond a MEMS device's (pN.m,
#: a 100 000 g shock), small enough that no step can overflow
MECHANICAL_BOUNDS = (1.0, 1e6)
MECHANICAL_INPUTS = (
    Signal("torque_1", "N.m", "drive torque about E1", minimum=-MECHANICAL_BOUNDS[0],
           maximum=MECHANICAL_BOUNDS[0]),
    Signal("torque_2", "N.m", "torque about E2 (force rebalance)",
           minimum=-MECHANICAL_BOUNDS[0], maximum=MECHANICAL_BOUNDS[0]),
    Signal("torque_3", "N.m", "torque about E3 (force rebalance)",
           minimum=-MECHANICAL_BOUNDS[0], maximum=MECHANICAL_BOUNDS[0]),
    Signal("force_1", "N", "force along E1", minimum=-MECHANICAL_BOUNDS[0],
           maximum=MECHANICAL_BOUNDS[0]),
    Signal("accel_1", "m/s2", "die acceleration along E1", minimum=-MECHANICAL_BOUNDS[1],
           maximum=MECHANICAL_BOUNDS[1]),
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
#: outputs of MemsGyro.fmu, in their interface order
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
#: unit, meaning, largest magnitude); parameter ``tether<j>_<suffix>`` for tether j = 1..4. The
#: magnitudes are far beyond any fabrication tolerance (line widths and film thicknesses vary by
#: tenths of a micrometre, alignment by milliradians, sidewalls by a few degrees); a dimension
#: must also stay positive, a relation to the nominal design that the device checks
DEVIATION_KINDS = (
    ("d_length", "length", "m", "change of the tether length", 1e-5),
    ("d_width", "width", "m", "change of the tether width", 1e-6),
    ("d_thickness", "thickness", "m", "change of the tether thickness", 1e-6),
    ("angle", "angle", "rad", "error of the tether's angular position about E1", 0.1),
    ("skew", "skew", "rad", "sidewall skew of the tether section (parallelogram)", 0.2),
)
#: (parameter name, tether j, TetherDeviation field) of every deviation parameter
TETHER_DEVIATION_FIELDS = tuple((f"tether{j}_{suffix}", j, field)
                                for j in range(1, 5) for suffix, field, *_ in DEVIATION_KINDS)
TETHER_DEVIATIONS = tuple(Signal(name, unit, f"tether {j}: {text}", minimum=-bound,
                                 maximum=bound)
                          for (name, j, _), (_, _, unit, text, bound)
                          in zip(TETHER_DEVIATION_FIELDS, DEVIATION_KINDS * 4))
#: the largest initial displacement of a coordinate [rad, m]: the small-displacement limit of
#: the linear model (MemsGyro.fmu's outputs stay within it too)
DISPLACEMENT_BOUND = 0.5
#: parameters of MemsGyro.fmu for the initial state: ``initial_<coordinate>``
INITIAL_CONDITIONS = tuple(Signal(f"initial_{c.name}", c.unit, f"{c.name} at the start time",
                                  minimum=-DISPLACEMENT_BOUND, maximum=DISPLACEMENT_BOUND)
                           for c in COORDINATES)

#: how a change of the rate inputs between two communication points acts (MemsGyro, GyroSensor)
RATE_STEP_KICK = Signal(
    "rate_step_kick", "1",
    "true: a change of the rate inputs is a true step of the die's rate, an impulse of angular "
    "acceleration that rings the tilt; false: the inputs are samples of a smooth motion (the "
    "angular acceleration over a step is the change from the previous sample over the step, or "
    "the input derivative)", "Boolean")
#: switches of MemsGyro.fmu's physics beyond the linear model
MEMS_GYRO_OPTIONS = (
    Signal("geometric_nonlinearity", "1",
           "true: the tethers' stretching nonlinearity (hardening drive, drive-induced tilt and "
           "bounce stiffening); false: the linear model", "Boolean"),
    RATE_STEP_KICK,
)
#: the electronics FMUs' switch for a plant with the tethers' stretching: the calibration at the
#: operating point of the default setpoint, baked at build time
DRIVE_ELECTRONICS_OPTIONS = (
    Signal("geometric_nonlinearity", "1",
           "true: for a plant with the tethers' stretching, f_center left at its start value "
           "is the drive frequency f_D(a) of the backbone at the default amplitude setpoint "
           "(an explicit value wins); false: the linear drive frequency", "Boolean", default=0),
)
SENSE_ELECTRONICS_OPTIONS = (
    Signal("geometric_nonlinearity", "1",
           "true: for a plant with the tethers' stretching, scale_factor and "
           "rebalance_scale_factor left at their start values are the operating point's at the "
           "default amplitude setpoint (open-loop scale factor with the stretching, g a "
           "w_D(a)); explicit values win; false: the linear calibration", "Boolean", default=0),
)
#: GyroSensor.fmu's switch of the tethers' stretching
GYRO_SENSOR_OPTIONS = (
    Signal("geometric_nonlinearity", "1",
           "true: the tethers' stretching at the operating point of the setpoint (drive at "
           "f_D(a), tilt and bounce stiffening and its 2 f_D modulation), and a scale_factor or "
           "rebalance_scale_factor of 0 is the operating point's calibration; false: the "
           "linear model", "Boolean", default=0),
)

#: the switch and the seed of every FMU's noise
NOISE_SWITCHES = (
    Signal("noise_enabled", "1", "true: the noise sources act", "Boolean"),
    Signal("noise_seed", "1", "seed of the noise (equal seeds give equal noise)", "Integer",
           minimum=0, maximum=2 ** 31 - 1, default=1),
)
#: the die's temperature [K]: up to well above silicon's operating range; 0 is the switch "no
#: Brownian forces" (the material then stays at the design's reference_temperature)
_TEMPERATURE_RANGE = (0.0, 1000.0)
_TEMPERATURE_TEXT = ("the material (Young's modulus, lengths, Q about reference_temperature) and "
                     "the Brownian (thermomechanical) forces (0: no Brownian forces, the material "
                     "at reference_temperature)")
_TEMPERATURE = Signal("temperature", "K", "temperature of the die: " + _TEMPERATURE_TEXT,
                      minimum=_TEMPERATURE_RANGE[0], maximum=_TEMPERATURE_RANGE[1],
                      default=ROOM_TEMPERATURE)
#: noise parameters of MemsGyro.fmu
MEMS_GYRO_NOISE_PARAMETERS = (_TEMPERATURE,) + NOISE_SWITCHES
#: the readout noise: densities up to a milliradian per root hertz (no readout at all), ADC
#: steps up to 10 mrad (a few steps over the drive amplitude), 1/f corners up to 10 kHz
_PICKOFF_NOISE = Signal("pickoff_noise", "rad/sqrt(Hz)",
                        "input-referred angle noise density of each pickoff readout (white)",
                        minimum=0.0, maximum=1e-3, default=PICKOFF_NOISE)
_ADC_LSB = Signal("adc_lsb", "rad", "quantisation step of the angle inputs' ADC (0: off)",
                  minimum=0.0, maximum=0.01, default=0.0)
_FLICKER_CORNER = Signal(
    "flicker_corner", "Hz",
    "1/f corner of the sense readout: about the carrier its noise density is pickoff_noise^2 "
    "(1 + flicker_corner/|f - f_drive|) (0: white only)", minimum=0.0, maximum=1e4,
    default=FLICKER_CORNER)
#: noise parameters of the electronics FMUs: the readout of each angle input
DRIVE_ELECTRONICS_NOISE_PARAMETERS = (_PICKOFF_NOISE, _ADC_LSB) + NOISE_SWITCHES
SENSE_ELECTRONICS_NOISE_PARAMETERS = (_PICKOFF_NOISE, _FLICKER_CORNER, _ADC_LSB) + NOISE_SWITCHES

# ------------------------------------------------------------------------------- electronics
#: the largest pickoff angle the electronics accept [rad]
ANGLE_BOUND = math.pi
DRIVE_ELECTRONICS_INPUTS = (Signal("theta_1", "rad", "drive pickoff: rotor rotation about E1",
                                   minimum=-ANGLE_BOUND, maximum=ANGLE_BOUND),)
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
#: the range of a demodulator low-pass cut-off [Hz]: from far below any rate bandwidth to
#: beyond the carrier of any MEMS drive
LPF_CUTOFF_RANGE = (0.01, 1e6)
#: the range of a Butterworth filter's order
LPF_ORDER_RANGE = (1, 8)
_LPF = (
    Signal("lpf_cutoff", "Hz", "cut-off of the demodulator low-pass filters (Butterworth)",
           minimum=LPF_CUTOFF_RANGE[0], maximum=LPF_CUTOFF_RANGE[1]),
    Signal("lpf_order", "1", "order of the demodulator low-pass filters", "Integer",
           minimum=LPF_ORDER_RANGE[0], maximum=LPF_ORDER_RANGE[1]),
)
#: the largest proportional gain of a torque loop [N.m/rad], MemsGyro's torque input range per
#: radian of error (far beyond the loop designs of any MEMS rotor, nN.m/rad for the paper
#: device), and the largest integral gain [N.m/(rad.s)], that gain per microsecond
TORQUE_GAIN_BOUNDS = (MECHANICAL_BOUNDS[0], 1e6 * MECHANICAL_BOUNDS[0])
#: the largest torque amplitude an electronics unit commands [N.m]: its held torque (at most
#: sqrt(2) pi/2 times it) stays within MemsGyro's torque inputs
TORQUE_LIMIT_BOUND = 0.1
#: the loop gains and the sense-mode switch that the electronics FMUs and GyroSensor.fmu share
_AGC_GAINS = (
    Signal("agc_kp", "N.m/rad",
           "AGC proportional gain: torque amplitude per rad of amplitude error",
           minimum=0.0, maximum=TORQUE_GAIN_BOUNDS[0]),
    Signal("agc_ki", "N.m/(rad.s)", "AGC integral gain (0: proportional control only)",
           minimum=0.0, maximum=TORQUE_GAIN_BOUNDS[1]),
)
#: the sense loops' gains are signed: negative for a tilt below the drive, whose baseband
#: response to a torque is inverted
_FR_GAINS = (
    Signal("fr_kp", "N.m/rad", "force-rebalance proportional gain per channel (negative "
           "for a tilt below the drive)",
           minimum=-TORQUE_GAIN_BOUNDS[0], maximum=TORQUE_GAIN_BOUNDS[0]),
    Signal("fr_ki", "N.m/(rad.s)", "force-rebalance integral gain per channel (negative "
           "for a tilt below the drive)",
           minimum=-TORQUE_GAIN_BOUNDS[1], maximum=TORQUE_GAIN_BOUNDS[1]),
)
#: the drive amplitude setpoint [rad]: a microradian up to the small-displacement limit
_AMPLITUDE_RANGE = (1e-6, DISPLACEMENT_BOUND)
_FORCE_REBALANCE = Signal("force_rebalance", "1",
                          "sense mode: false open loop, true force rebalance", "Boolean")
#: the NCO [Hz]: a free-running frequency from 1 Hz to 10 MHz (every MEMS drive), corrections
#: up to as much; PLL gains up to a loop bandwidth of that carrier (1e8 rad/s)
DRIVE_ELECTRONICS_PARAMETERS = (
    Signal("f_center", "Hz", "free-running NCO frequency (default: the drive natural frequency)",
           minimum=1.0, maximum=1e7),
    Signal("amplitude_setpoint", "rad", "drive amplitude setpoint of the AGC",
           minimum=_AMPLITUDE_RANGE[0], maximum=_AMPLITUDE_RANGE[1]),
    Signal("pll_kp", "1/s",
           "PLL proportional gain: NCO frequency correction [rad/s] per rad of phase error",
           minimum=0.0, maximum=1e8),
    Signal("pll_ki", "1/s2", "PLL integral gain [rad/s2 per rad of phase error]",
           minimum=0.0, maximum=1e16),
    Signal("pll_range", "Hz", "largest NCO frequency correction (0: the NCO runs at f_center)",
           minimum=0.0, maximum=1e7),
    *_AGC_GAINS,
    Signal("torque_limit", "N.m",
           "largest drive torque amplitude (AGC output clamp, with anti-windup)",
           minimum=0.0, maximum=TORQUE_LIMIT_BOUND),
) + _LPF
SENSE_ELECTRONICS_INPUTS = (
    Signal("theta_2", "rad", "tilt pickoff: rotor rotation about E2", minimum=-ANGLE_BOUND,
           maximum=ANGLE_BOUND),
    Signal("theta_3", "rad", "tilt pickoff: rotor rotation about E3", minimum=-ANGLE_BOUND,
           maximum=ANGLE_BOUND),
    Signal("ref_cos", "1", "in-phase drive reference cos(phi) (from DriveElectronics)",
           minimum=-1.0, maximum=1.0),
    Signal("ref_sin", "1", "quadrature drive reference sin(phi) (from DriveElectronics)",
           minimum=-1.0, maximum=1.0),
    Signal("f_est", "Hz", "drive (NCO) frequency (from DriveElectronics), for the torque timing",
           minimum=0.0, maximum=1e8),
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
#: the calibrations: a scale factor up to 1e6 s (a tilt of 1 rad per microradian per second)
#: and a rebalance scale factor up to 1 N.m per rad/s, both of either sign (a tilt mode below
#: the drive has Re S < 0) and not 0 (the rate estimates divide by them)
SCALE_FACTOR_BOUND = 1e6
REBALANCE_SCALE_FACTOR_BOUND = 1.0
SENSE_ELECTRONICS_PARAMETERS = (
    Signal("scale_factor", "s",
           "in-phase mechanical scale factor Re S [rad of tilt per rad/s of rate], not 0",
           minimum=-SCALE_FACTOR_BOUND, maximum=SCALE_FACTOR_BOUND),
    Signal("rebalance_scale_factor", "N.m.s/rad",
           "Coriolis torque amplitude per unit rate, g a w_D, not 0",
           minimum=-REBALANCE_SCALE_FACTOR_BOUND, maximum=REBALANCE_SCALE_FACTOR_BOUND),
    _FORCE_REBALANCE,
    *_FR_GAINS,
    Signal("torque_limit", "N.m",
           "largest rebalance torque amplitude per channel (anti-windup clamp)",
           minimum=0.0, maximum=TORQUE_LIMIT_BOUND),
    Signal("quadrature_control", "1",
           "open loop: null the quadrature channels with a torque in phase with the drive "
           "displacement", "Boolean"),
    Signal("qc_ki", "N.m/(rad.s)", "quadrature-control integral gain per axis (negative "
           "for a tilt below the drive)",
           minimum=-TORQUE_GAIN_BOUNDS[1], maximum=TORQUE_GAIN_BOUNDS[1]),
    Signal("qc_torque_limit", "N.m",
           "largest quadrature-control torque amplitude per axis (anti-windup clamp)",
           minimum=0.0, maximum=TORQUE_LIMIT_BOUND),
) + _LPF

# ------------------------------------------------------------------------------ the sensor
#: GyroSensor.fmu: the whole sensor at baseband, rate in, measured rate out
#: the die's temperature, sampled at the start of each step; the model follows it in steps of
#: SENSOR_TEMPERATURE_STEP (no input derivative: the model is held between rebuilds)
DIE_TEMPERATURE = Signal("die_temperature", "K",
                         "temperature of the die, sets " + _TEMPERATURE_TEXT,
                         minimum=_TEMPERATURE_RANGE[0], maximum=_TEMPERATURE_RANGE[1],
                         default=ROOM_TEMPERATURE)
GYRO_SENSOR_INPUTS = RATES + (DIE_TEMPERATURE,)
GYRO_SENSOR_OUTPUTS = SENSE_ESTIMATES + (
    Signal("drive_amplitude", "rad", "drive amplitude measured by the AGC"),
    Signal("angle_2_increment", "rad",
           "integral of rate_2_est over the last communication step (delta angle)"),
    Signal("angle_3_increment", "rad",
           "integral of rate_3_est over the last communication step (delta angle)"),
)
#: the electronics of GyroSensor.fmu (the device parameters are the design's and the deviations)
GYRO_SENSOR_PARAMETERS = (
    Signal("drive_amplitude_setpoint", "rad", "drive amplitude setpoint of the AGC",
           minimum=_AMPLITUDE_RANGE[0], maximum=_AMPLITUDE_RANGE[1]),
    _FORCE_REBALANCE,
    Signal("scale_factor", "s",
           "calibration Re S [rad of tilt per rad/s] (0: the nominal device's at the setpoint)",
           minimum=-SCALE_FACTOR_BOUND, maximum=SCALE_FACTOR_BOUND),
    Signal("rebalance_scale_factor", "N.m.s/rad",
           "force-rebalance calibration g a w_D (0: the nominal device's at the setpoint)",
           minimum=-REBALANCE_SCALE_FACTOR_BOUND, maximum=REBALANCE_SCALE_FACTOR_BOUND),
    *_FR_GAINS,
    *_AGC_GAINS,
    Signal("drive_lpf_cutoff", "Hz", "cut-off of the drive demodulator low-pass (Butterworth)",
           minimum=LPF_CUTOFF_RANGE[0], maximum=LPF_CUTOFF_RANGE[1]),
    Signal("drive_lpf_order", "1", "order of the drive demodulator low-pass", "Integer",
           minimum=LPF_ORDER_RANGE[0], maximum=LPF_ORDER_RANGE[1]),
    Signal("drive_phase", "rad",
           "drive phase at t = 0, theta_1 = a sin(w t + drive_phase): the phase of the die's "
           "inertial forcing on the tilt", minimum=-2.0 * math.pi, maximum=2.0 * math.pi),
    RATE_STEP_KICK,
) + _LPF
GYRO_SENSOR_NOISE_PARAMETERS = (_PICKOFF_NOISE, _FLICKER_CORNER, _ADC_LSB) + NOISE_SWITCHES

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
