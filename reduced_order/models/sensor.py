"""The whole gyroscope as a sensor, at baseband: the linear model of GyroSensor.fmu.

Rate in, measured rate out. The carrier-level loop (MemsGyro.fmu with the drive and sense
electronics) resolves the drive carrier; here every carrier-modulated signal is replaced by its
complex envelope (:mod:`reduced_order.models.baseband`: ``y = y_I cos(phi) + y_Q sin(phi)``,
``theta_1 = a sin(phi)`` when locked), which leaves a linear time-invariant system whose
time constants are those of the envelopes (milliseconds), so it steps exactly at any step from
1e-5 s to 0.1 s. Its parts, each the baseband form of a part of the carrier-level loop:

* **mechanics**: all four modes with their elastic, inertial and damping coupling
  (``M, C, K`` of the :class:`~reduced_order.models.modal_model.ModalModel`, so an imperfect
  device's quadrature, cross-axis and bias are in it) at the drive carrier ``w``, the PLL's lock
  frequency at zero rate (:func:`lock_frequency`); the Coriolis torques of the nominal drive
  motion ``a w cos(phi)``, ``-g W3 a w`` on theta_2 and ``g W2 a w`` on theta_3 (I channel),
  enter as inputs;
* **drive loop**: the AGC (PI on the demodulated amplitude, through the drive demodulator
  filter) holds ``theta_1 = a sin(phi)``; the phase is held by the choice of ``w`` (a PLL about
  lock only corrects what the noise does to the drive phase, which does not reach the rate
  outputs to first order);
* **sense chain**: the four demodulator low-pass filters (Butterworth,
  :func:`~reduced_order.models.electronics.butterworth_ss`), the calibrated open-loop estimates
  (``rate_2_est = theta_3_I / SF`` ...) or the force-rebalance loop (PI per channel,
  ``rate_2_est = -u_3I / k`` ...), with the conventions of
  :class:`~reduced_order.models.electronics.SenseElectronics`;
* **delta angles**: the integrals of ``rate_2_est`` and ``rate_3_est`` over each step (an IMU's
  angle increments; their mean over the step is the rate a system simulator samples without
  aliasing the sense chain's 250 Hz noise at a coarse step);
* **noise** (unit white inputs ``w``, two-sided intensity 1): the Brownian torques of the damping
  (``4 k_B T C`` one-sided at the carrier: each envelope component has the two-sided intensity
  ``4 k_B T C``), the white pickoff noise of each readout (``pickoff_noise^2`` one-sided at the
  carrier: ``pickoff_noise`` per demodulated channel), the ADC quantisation as white noise of
  variance ``lsb^2 / 12`` at the carrier-level sample rate (one-sided ``lsb^2 h_e / 6``), and the
  1/f part of the sense readout as the Gauss–Markov processes of
  :mod:`reduced_order.models.flicker` (the same as in SenseElectronics.fmu).

The die's angular acceleration ``W'`` drives the modal velocities through ``J W'`` (``J`` =
:meth:`~reduced_order.models.modal_model.ModalModel.angular_acceleration_input`); by default it is
constant over each step (the change of the rate samples over the step), and with
``rate_step_kick`` a step ``dW`` of the held rates is an impulse that makes the modal velocities
jump by ``J dW``. Either way the tilt then rings at its own frequency, which the demodulators see
at the beat with the drive. With the
envelope ``z = 2 x e^{-j phi}`` of the carrier-level state ``x`` (its free motion is
``z' = (A - j w) z``, and the demodulators' filters receive ``Re C z`` and ``-Im C z``,
exactly), a jump ``dx`` at the drive phase ``phi`` is the envelope jump ``dz = 2 dx e^{-j phi}``.
It holds the beat at ``w_T - w`` and the image at ``-w_T - w``; the image's abrupt start passes
the filters as a pulse of about ``(w_T - w) / (w_T + w)``, 5 %, of the beat's, so it is kept.
The phase is the drive phase at the step, ``phi = w t + drive_phase``; a constant ``W'`` is the
forcing ``2 J W' e^{-j phi(t)}`` on the envelope (:class:`SensorStepper`).

Left out, all of second order in the rate: the Coriolis reaction on the drive, the tilt-tilt
term ``g23 W1`` (``rate_1`` enters only through the inertial forcing of the drive mode), the
centrifugal terms, the drive amplitude's noise times the rate, the PLL's phase noise and the
rebalance torque clamp.

:class:`SensorStepper` advances it exactly over a step from the rate samples
(:class:`~reduced_order.models.rate_sampling.RateSampling`) and adds the exact noise of the
step (Van Loan, :func:`~reduced_order.models.noise.step_covariance`), so the results do not
depend on the step. numpy and scipy only: vendored into GyroSensor.fmu.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from scipy.linalg import expm, matrix_balance, solve_continuous_lyapunov

from ..constants import BOLTZMANN, ROOM_TEMPERATURE
from ..signals import GYRO_SENSOR_OUTPUTS, names
from .covariance import covariance_factor, noise_support
from .electronics import butterworth_ss
from .flicker import flicker_gains, flicker_poles
from .geometric_nonlinearity import GeometricNonlinearity
from .modal_model import COORDINATE_NAMES, ModalModel
from .noise import step_covariance
from .operating_point import (
    ENVELOPE_CHANNELS,
    modulation_feedback,
    operating_calibration,
    operating_model,
    operating_point,
)
from .random_stream import NormalStream
from .rate_sampling import RateSampling

__all__ = ["SensorElectronics", "SensorNoise", "SensorModel", "SensorStepper", "SENSE_CHANNELS",
           "baseband_matrices", "lock_frequency", "nominal_calibration", "sensor_model",
           "gyro_sensor_parameters"]

#: the demodulated sense channels, in the order of the electronics
SENSE_CHANNELS = ("theta_2_I", "theta_2_Q", "theta_3_I", "theta_3_Q")
_OUTPUT_NAMES = names(GYRO_SENSOR_OUTPUTS)
TWO_PI = 2.0 * math.pi
#: GyroSensor.fmu's sense-chain parameters: those of SenseElectronics.fmu of the same name
_SENSE_PARAMETERS = ("scale_factor", "rebalance_scale_factor", "force_rebalance", "fr_kp", "fr_ki",
                     "lpf_cutoff", "lpf_order")
#: GyroSensor.fmu's options that SenseElectronics.fmu has too (taken when it has them)
_SENSE_OPTIONS = ("geometric_nonlinearity",)


def gyro_sensor_parameters(drive: Mapping[str, float], sense: Mapping[str, float]
                           ) -> dict[str, float]:
    """GyroSensor.fmu's electronics parameters from those of the electronics FMUs.

    The drive loop's are DriveElectronics.fmu's (``amplitude_setpoint`` becomes
    ``drive_amplitude_setpoint``, ``lpf_cutoff`` and ``lpf_order`` the ``drive_lpf_*``), the
    sense chain's are SenseElectronics.fmu's of the same name; a ``geometric_nonlinearity`` of
    the sense parameters (electronics at the operating point of the tethers' stretching) is
    GyroSensor.fmu's too.

    Parameters
    ----------
    drive : mapping
        DriveElectronics.fmu's parameters (SI), e.g.
        :meth:`~reduced_order.analysis.loops.ElectronicsDesign.drive_parameters`.
    sense : mapping
        SenseElectronics.fmu's parameters (SI), e.g.
        :meth:`~reduced_order.analysis.loops.ElectronicsDesign.sense_parameters`.

    Returns
    -------
    dict
        ``drive_amplitude_setpoint`` [rad], ``agc_kp`` [N m/rad], ``agc_ki`` [N m/(rad s)],
        ``drive_lpf_cutoff`` [Hz], ``drive_lpf_order`` [1], ``scale_factor`` [s],
        ``rebalance_scale_factor`` [N m s/rad], ``force_rebalance`` [1], ``fr_kp`` [N m/rad],
        ``fr_ki`` [N m/(rad s)], ``lpf_cutoff`` [Hz], ``lpf_order`` [1] (and
        ``geometric_nonlinearity`` [1] when the sense parameters have it).
    """
    return {"drive_amplitude_setpoint": drive["amplitude_setpoint"],
            "agc_kp": drive["agc_kp"], "agc_ki": drive["agc_ki"],
            "drive_lpf_cutoff": drive["lpf_cutoff"], "drive_lpf_order": drive["lpf_order"],
            **{name: sense[name] for name in _SENSE_PARAMETERS},
            **{name: sense[name] for name in _SENSE_OPTIONS if name in sense}}


@dataclass(frozen=True)
class SensorElectronics:
    """The electronics of the sensor model (the parameters of the drive and sense FMUs).

    Attributes
    ----------
    drive_amplitude : float
        AGC setpoint a [rad].
    scale_factor : float
        Open-loop calibration Re S [rad of tilt per rad/s].
    rebalance_scale_factor : float
        Force-rebalance calibration g a w_D [N m s/rad].
    force_rebalance : bool
        Sense mode.
    fr_kp, fr_ki : float
        Rebalance PI gains per channel [N m/rad, N m/(rad s)].
    lpf_cutoff, lpf_order : float, int
        Sense demodulator filter [Hz, 1].
    agc_kp, agc_ki : float
        AGC PI gains [N m/rad, N m/(rad s)].
    drive_lpf_cutoff, drive_lpf_order : float, int
        Drive demodulator filter [Hz, 1].
    """

    drive_amplitude: float
    scale_factor: float
    rebalance_scale_factor: float
    force_rebalance: bool
    fr_kp: float
    fr_ki: float
    lpf_cutoff: float
    lpf_order: int
    agc_kp: float
    agc_ki: float
    drive_lpf_cutoff: float
    drive_lpf_order: int

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, float], nominal: ModalModel,
                        nonlinearity: GeometricNonlinearity | None = None
                        ) -> SensorElectronics:
        """The electronics of GyroSensor.fmu's parameter values.

        Parameters
        ----------
        parameters : mapping
            At least the parameters of :func:`gyro_sensor_parameters` (SI); a ``scale_factor``
            or ``rebalance_scale_factor`` of 0 means the nominal device's calibration at the
            setpoint (:func:`nominal_calibration`, or with ``nonlinearity`` the operating
            point's, :func:`~reduced_order.models.operating_point.operating_calibration`).
        nominal : ModalModel
            The nominal (symmetric) device.
        nonlinearity : GeometricNonlinearity, optional
            The nominal device's stretching terms (GyroSensor.fmu's ``geometric_nonlinearity``).
        """
        p = parameters
        a = p["drive_amplitude_setpoint"]
        sf, k = (nominal_calibration(nominal, a) if nonlinearity is None
                 else operating_calibration(nominal, nonlinearity, a))
        return cls(drive_amplitude=a, scale_factor=p["scale_factor"] or sf,
                   rebalance_scale_factor=p["rebalance_scale_factor"] or k,
                   force_rebalance=bool(p["force_rebalance"]), fr_kp=p["fr_kp"],
                   fr_ki=p["fr_ki"], lpf_cutoff=p["lpf_cutoff"], lpf_order=int(p["lpf_order"]),
                   agc_kp=p["agc_kp"], agc_ki=p["agc_ki"], drive_lpf_cutoff=p["drive_lpf_cutoff"],
                   drive_lpf_order=int(p["drive_lpf_order"]))


@dataclass(frozen=True)
class SensorNoise:
    """The noise sources of the sensor model.

    Attributes
    ----------
    temperature : float
        Temperature of the Brownian forces [K].
    pickoff_noise : float
        White input-referred noise density of each readout [rad/sqrt(Hz)], one-sided.
    flicker_corner : float
        1/f corner of the sense readout [Hz] (0: none).
    adc_lsb : float
        Quantisation step of the readout ADC [rad] (0: none).
    adc_sample_interval : float
        Sample interval of that ADC [s] (the carrier-level electronics step, T_drive/32).
    """

    temperature: float = ROOM_TEMPERATURE
    pickoff_noise: float = 0.0
    flicker_corner: float = 0.0
    adc_lsb: float = 0.0
    adc_sample_interval: float = 0.0

    @property
    def readout_density(self) -> float:
        """White readout density with the quantisation folded in [rad/sqrt(Hz)], one-sided."""
        return math.sqrt(self.pickoff_noise ** 2
                         + self.adc_lsb ** 2 * self.adc_sample_interval / 6.0)


@dataclass(frozen=True, eq=False)
class SensorModel:
    """``x' = A x + B_u u + B_w w``, ``y = C x`` with ``u = (rate_1, rate_2, rate_3, 1)``.

    The last input column is the constant drive (the AGC setpoint and the drive's coupling into
    the sense modes); ``w`` are unit white noises (two-sided intensity 1). The last two states
    are the delta angles, the integrals of the rate estimates since the start of the step (a
    stepper sets them to zero at each step start).

    Attributes
    ----------
    A, B_u, B_w, C : ndarray
        Matrices [SI units of the states per s].
    carrier : float
        Drive carrier (lock) circular frequency [rad/s].
    state_names, noise_names : tuple of str
        Names of the states and of the noise inputs (``<source>:<detail>``).
    output_names : tuple of str
        ``rate_2_est, rate_3_est, quadrature_2_est, quadrature_3_est, drive_amplitude``.
    kick : ndarray, shape (8, 3)
        ``2 J``: a rate step ``dW`` at the drive phase ``phi`` moves the mechanical envelope by
        ``kick dW cos(phi)`` (real part, states ``mechanics``) and ``-kick dW sin(phi)``
        (imaginary part, the next 8 states) [SI per rad/s].
    mechanics : int
        Index of the first mechanical envelope state.
    steady_state : ndarray
        The state at zero rate without noise (the locked sensor; delta angles zero; an
        integrator of zero gain, which nothing drives, stays at its initial zero) [SI].
    """

    A: np.ndarray
    B_u: np.ndarray
    B_w: np.ndarray
    C: np.ndarray
    carrier: float
    state_names: tuple[str, ...]
    noise_names: tuple[str, ...]
    kick: np.ndarray
    mechanics: int
    output_names: tuple[str, ...] = _OUTPUT_NAMES
    steady_state: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.steady_state is None:
            live = self.live_states
            x = np.zeros(self.A.shape[0])
            x[live] = np.linalg.solve(self.A[np.ix_(live, live)], -self.B_u[live, 3])
            object.__setattr__(self, "steady_state", x)

    @property
    def dynamic_states(self) -> slice:
        """The states other than the two delta angles (they do not feed back)."""
        return slice(0, self.A.shape[0] - 2)

    @property
    def live_states(self) -> np.ndarray:
        """Indices of the dynamic states that move: all but the integrators of zero gain (an
        AGC or rebalance integrator with ``agc_ki`` or ``fr_ki`` 0, whose row of ``A`` and
        ``B_u`` is zero; it keeps its value, and nothing else feeds it)."""
        k = np.arange(self.A.shape[0] - 2)
        frozen = ~np.any(self.A[k], axis=1) & ~np.any(self.B_u[k], axis=1)
        return k[~frozen]

    def unstable_loop(self, growth: float = 0.0) -> tuple[str, float] | None:
        """The closed loop that makes the sensor unstable, or None if every loop is stable.

        Parameters
        ----------
        growth : float
            The fastest growth tolerated [1/s]: a loop is unstable if a pole's real part exceeds
            it (default 0: every pole in the open left half-plane).

        Returns
        -------
        tuple of (str, float) or None
            ``("drive", re)`` if the drive loop (mechanics, drive demodulator filter, AGC) has a
            pole of real part ``re > growth`` [1/s], else ``("force-rebalance", re)`` if the
            whole sensor has one (with force rebalance the only other loop), else None.
        """
        live = self.live_states
        names_ = np.array(self.state_names)[live]
        drive = live[[not n.startswith(("lpf_", "fr_", "flicker_")) for n in names_]]
        for loop, states in (("drive", drive), ("force-rebalance", live)):
            re = float(np.max(np.linalg.eigvals(self.A[np.ix_(states, states)]).real))
            if not re <= growth:
                return loop, re
        return None

    @property
    def increment_states(self) -> slice:
        """The two delta-angle states (``angle_2_increment``, ``angle_3_increment``)."""
        return slice(self.A.shape[0] - 2, self.A.shape[0])

    @property
    def steady_outputs(self) -> np.ndarray:
        """The outputs at zero rate without noise (bias, quadrature, amplitude) [rad/s, rad]."""
        return self.C @ self.steady_state

    def noise_columns(self, source: str) -> np.ndarray:
        """Indices of the noise inputs of one source.

        Parameters
        ----------
        source : str
            ``thermomechanical``, ``pickoff`` or ``flicker``.
        """
        return np.array([i for i, n in enumerate(self.noise_names)
                         if n.split(":")[0] == source], dtype=int)


def baseband_matrices(A: np.ndarray, B: np.ndarray, C: np.ndarray, carrier: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Real baseband form of ``(A, B, C)`` for inputs and outputs on the carrier ``carrier``.

    ``xr' = A xr + w xi + B u_I``, ``xi' = A xi - w xr - B u_Q``, ``y_I = C xr``,
    ``y_Q = -C xi`` (see :mod:`reduced_order.models.baseband`).

    Parameters
    ----------
    A, B, C : ndarray
        Continuous LTI system (n x n, n x m, p x n).
    carrier : float
        Circular frequency w [rad/s].

    Returns
    -------
    Ab : ndarray (2n, 2n)
        States ``(xr, xi)``.
    Bb : ndarray (2n, 2m)
        Inputs ``(u_1I, u_1Q, u_2I, ...)``.
    Cb : ndarray (2p, 2n)
        Outputs ``(y_1I, y_1Q, y_2I, ...)``.
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    n, m = B.shape
    p = C.shape[0]
    w = float(carrier)
    Ab = np.block([[A, w * np.eye(n)], [-w * np.eye(n), A]])
    Bb = np.zeros((2 * n, 2 * m))
    Bb[:n, 0::2] = B
    Bb[n:, 1::2] = -B
    Cb = np.zeros((2 * p, 2 * n))
    Cb[0::2, :n] = C
    Cb[1::2, n:] = -C
    return Ab, Bb, Cb


def _impedance(model: ModalModel, w: float) -> np.ndarray:
    """Dynamic stiffness ``K - w^2 M + j w C`` at zero rate (4 x 4, complex)."""
    return (model.stiffness_matrix - w * w * model.mass_matrix + 1j * w * model.damping_matrix)


def lock_frequency(model: ModalModel, force_rebalance: bool = False) -> float:
    """Circular frequency [rad/s] at which the drive PLL locks at zero rate.

    The drive torque is held in phase with the drive velocity, so the loop locks where the
    drive's effective dynamic stiffness is imaginary: in open loop the Schur complement
    ``Z_11 - Z_1s Z_ss^-1 Z_s1`` over the free modes: tilts and bounce in open loop, bounce
    only in force rebalance (the tilts held at zero). The same as
    :func:`reduced_order.analysis.sense_chain.drive_lock_frequency` (open loop).

    Parameters
    ----------
    model : ModalModel
        The device.
    force_rebalance : bool
        Sense mode.

    Returns
    -------
    float
        w [rad/s].
    """
    free = [3] if force_rebalance else [1, 2, 3]  # the rebalance holds the tilts, not bounce

    def re_z(w: float) -> float:
        Z = _impedance(model, w)
        zf = Z[np.ix_(free, free)]
        return float((Z[0, 0] - Z[0, free] @ np.linalg.solve(zf, Z[free, 0])).real)

    w0 = TWO_PI * float(model.natural_frequencies_hz[0])
    span = 1e-3 * w0
    for _ in range(60):  # the smallest bracket w0 -+ span with a sign change
        if re_z(w0 - span) * re_z(w0 + span) < 0.0:
            break
        span *= 1.5
    return float(scipy.optimize.brentq(re_z, w0 - span, w0 + span, xtol=1e-13 * w0,
                                       rtol=4 * np.finfo(float).eps))


def nominal_calibration(model: ModalModel, drive_amplitude: float) -> tuple[float, float]:
    """The electronics' calibration for a device: ``(Re S, g a w_D)`` at the drive natural
    frequency, as :func:`reduced_order.analysis.loops.design_electronics` sets them.

    Parameters
    ----------
    model : ModalModel
        The nominal (symmetric) device.
    drive_amplitude : float
        Drive amplitude a [rad].

    Returns
    -------
    tuple of float
        ``scale_factor`` [s], ``rebalance_scale_factor`` [N m s/rad].
    """
    w = TWO_PI * float(model.natural_frequencies_hz[0])
    h = 1.0 / (model.stiffness[2] - model.mass[2] * w * w + 1j * w * model.damping[2])
    k = model.coriolis_gain(drive_amplitude, w)
    return float((k * h).real), float(k)


class _Layout:
    """Named blocks of consecutive states."""

    def __init__(self) -> None:
        self.names: list[str] = []

    def add(self, names_: list[str]) -> slice:
        start = len(self.names)
        self.names.extend(names_)
        return slice(start, len(self.names))


def sensor_model(model: ModalModel, electronics: SensorElectronics,
                 noise: SensorNoise | None = None,
                 nonlinearity: GeometricNonlinearity | None = None) -> SensorModel:
    """The baseband sensor: mechanics, drive loop and sense chain as one linear system.

    With ``nonlinearity`` (the tethers' stretching, GyroSensor.fmu's ``geometric_nonlinearity``)
    the mechanics are those at the operating point of the setpoint
    (:mod:`reduced_order.models.operating_point`): the drive at the stiffness of its exact
    period, so the carrier is ``w_D(a)``; tilt and bounce with their cycle-mean stiffening; and
    their ``2 f_D`` modulation as the real-linear coupling of each envelope with its conjugate
    (:func:`~reduced_order.models.operating_point.modulation_feedback`), which makes it count
    half in the in-phase (Coriolis) channel.

    Parameters
    ----------
    model : ModalModel
        The device (symmetric or imperfect).
    electronics : SensorElectronics
        The drive and sense electronics (calibration, loop gains, filters).
    noise : SensorNoise, optional
        The noise sources (default: none; the noise inputs are then absent).
    nonlinearity : GeometricNonlinearity, optional
        The stretching terms (default: the linear model).

    Returns
    -------
    SensorModel

    Raises
    ------
    ValueError
        With ``nonlinearity``: a setpoint whose drive orbit leaves the terms' fitted range, or
        at which the tilt is in the parametric resonance of its modulation.
    """
    e = electronics
    a = float(e.drive_amplitude)
    fr = bool(e.force_rebalance)
    modulation = None
    if nonlinearity is not None:
        point = operating_point(model, nonlinearity, a)
        _ = point.calibration  # ValueError: the tilt in the parametric resonance
        modulation = modulation_feedback(model, point)
        model = operating_model(model, point)
    w = lock_frequency(model, fr)
    M, Cd, K = model.mass_matrix, model.damping_matrix, model.stiffness_matrix
    Minv = np.linalg.inv(M)
    Am = np.block([[np.zeros((4, 4)), np.eye(4)], [-Minv @ K, -Minv @ Cd]])
    Bm = np.vstack([np.zeros((4, 4)), Minv])       # generalised forces on q
    Cq = np.hstack([np.eye(4), np.zeros((4, 4))])  # q
    Ab, Bb, Cb = baseband_matrices(Am, Bm, Cq, w)  # inputs f_jI, f_jQ; outputs q_jI, q_jQ
    Fd = butterworth_ss(e.drive_lpf_order, e.drive_lpf_cutoff)
    Fs = butterworth_ss(e.lpf_order, e.lpf_cutoff)
    nd, ns = Fd[0].shape[0], Fs[0].shape[0]

    lay = _Layout()
    mech = lay.add([f"{s}_{c}" for c in ("re", "im")
                    for s in COORDINATE_NAMES + tuple(f"{q}_dot" for q in COORDINATE_NAMES)])
    dlpf = lay.add([f"drive_lpf_{k}" for k in range(nd)])
    agc = lay.add(["agc_integrator"])
    slpf = [lay.add([f"lpf_{ch}_{k}" for k in range(ns)]) for ch in SENSE_CHANNELS]
    frs = [lay.add([f"fr_integrator_{ch}"]) for ch in SENSE_CHANNELS] if fr else []
    flicker_w = (flicker_poles(noise.flicker_corner)
                 if noise is not None and noise.flicker_corner > 0.0
                 and noise.pickoff_noise > 0.0 else np.zeros(0))
    flk = [lay.add([f"flicker_{ch}_{k}" for k in range(flicker_w.size)]) for ch in SENSE_CHANNELS]
    angles = lay.add(["angle_2_increment", "angle_3_increment"])
    n = len(lay.names)
    A = np.zeros((n, n))
    Bu = np.zeros((n, 4))
    noise_cols: list[np.ndarray] = []
    noise_names: list[str] = []
    A[mech, mech] = Ab
    force_in = {(j, c): Bb[:, 2 * j + k] for j in range(4) for k, c in enumerate("IQ")}
    channel = {(j, c): Cb[2 * j + k] for j in range(4) for k, c in enumerate("IQ")}
    if modulation is not None:  # the 2 f_D stiffness: envelope forces from the envelopes
        for r, c in zip(*np.nonzero(modulation)):
            A[mech, mech] += modulation[r, c] * np.outer(force_in[ENVELOPE_CHANNELS[r]],
                                                         channel[ENVELOPE_CHANNELS[c]])

    # Coriolis torques of the nominal drive a w cos(phi): -g W3 a w on theta_2, g W2 a w on
    # theta_3 (I channel); -G(Omega)[:, 0] a w in general
    for r in range(3):
        W = np.zeros(3)
        W[r] = 1.0
        cor = -model.gyroscopic(W)[:, 0] * a * w
        for j in range(4):
            Bu[mech, r] += force_in[(j, "I")] * cor[j]

    # drive loop: demodulated theta_1_Q -> filter -> AGC PI -> torque_1_I
    Ad, Bdf, Cdf = Fd
    A[dlpf, dlpf] = Ad
    A[dlpf, mech] = np.outer(Bdf, channel[(0, "Q")])
    amp = np.zeros(n)  # drive_amplitude = the filtered theta_1_Q
    amp[dlpf] = Cdf
    A[agc, :] = -e.agc_ki * amp
    Bu[agc, 3] = e.agc_ki * a
    # torque_1_I = agc_kp (a - amplitude) + integrator
    A[mech, :] += np.outer(force_in[(0, "I")], -e.agc_kp * amp)
    A[mech, agc] += force_in[(0, "I")][:, None]
    Bu[mech, 3] += force_in[(0, "I")] * e.agc_kp * a

    # sense demodulators: channel theta_j_c -> Butterworth
    As, Bsf, Csf = Fs
    filtered = {}
    for sl, ch in zip(slpf, SENSE_CHANNELS):
        j, c = int(ch[6]) - 1, ch[-1]
        A[sl, sl] = As
        A[sl, mech] = np.outer(Bsf, channel[(j, c)])
        m = np.zeros(n)
        m[sl] = Csf
        filtered[ch] = m
    C = np.zeros((len(_OUTPUT_NAMES), n))
    if not fr:
        sf = float(e.scale_factor)
        C[0] = filtered["theta_3_I"] / sf
        C[1] = -filtered["theta_2_I"] / sf
        C[2] = filtered["theta_3_Q"] / sf
        C[3] = -filtered["theta_2_Q"] / sf
    else:  # u = -(kp m + integrator), integrator' = ki m; torque_j = u_jI cos + u_jQ sin
        u = {}
        for sl, ch in zip(frs, SENSE_CHANNELS):
            A[sl, :] = e.fr_ki * filtered[ch]
            row = -e.fr_kp * filtered[ch]
            row[sl] -= 1.0
            u[ch] = row
            j, c = int(ch[6]) - 1, ch[-1]
            A[mech, :] += np.outer(force_in[(j, c)], row)
        k = float(e.rebalance_scale_factor)
        C[0] = -u["theta_3_I"] / k
        C[1] = u["theta_2_I"] / k
        C[2] = -u["theta_3_Q"] / k
        C[3] = u["theta_2_Q"] / k
    C[4] = amp
    A[angles, :] = C[0:2]  # the delta angles integrate rate_2_est, rate_3_est
    C[5:7, angles] = np.eye(2)

    if noise is not None:
        # Brownian torques: each envelope component has the two-sided intensity 4 k_B T C
        s = 4.0 * BOLTZMANN * float(noise.temperature) * np.asarray(Cd)
        root = covariance_factor(s)  # lower triangular, unique (an eigenbasis of C is not)
        for c in "IQ":
            Bf = np.column_stack([force_in[(j, c)] for j in range(4)]) @ root
            for k in range(4):
                col = np.zeros(n)
                col[mech] = Bf[:, k]
                noise_cols.append(col)
                noise_names.append(f"thermomechanical:{c}{k}")
        # white readout (with quantisation): pickoff_noise on each demodulated channel
        p = noise.readout_density
        for sl, B_f, ch in [(dlpf, Bdf, "theta_1_Q")] + [(sl, Bsf, ch) for sl, ch
                                                          in zip(slpf, SENSE_CHANNELS)]:
            col = np.zeros(n)
            col[sl] = B_f * p
            noise_cols.append(col)
            noise_names.append(f"pickoff:{ch}")
        # 1/f: the Gauss-Markov processes of models.flicker, added to each channel
        if flicker_w.size:
            b = flicker_gains(noise.pickoff_noise, noise.flicker_corner, flicker_w)
            for fl, sl, ch in zip(flk, slpf, SENSE_CHANNELS):
                A[fl, fl] = np.diag(-flicker_w)
                A[sl, fl] = np.outer(Bsf, np.ones(flicker_w.size))
                for k, idx in enumerate(range(fl.start, fl.stop)):
                    col = np.zeros(n)
                    col[idx] = b[k]
                    noise_cols.append(col)
                    noise_names.append(f"flicker:{ch}:{k}")
    Bw = np.column_stack(noise_cols) if noise_cols else np.zeros((n, 0))
    # the rate step's impulse: dz = 2 J dW e^{-j phi} on the mechanical envelope
    return SensorModel(A=A, B_u=Bu, B_w=Bw, C=C, carrier=w, state_names=tuple(lay.names),
                       noise_names=tuple(noise_names),
                       kick=2.0 * model.angular_acceleration_input(), mechanics=mech.start)


class SensorStepper:
    """Exact steps of a :class:`SensorModel` for a host's rate samples, and its exact noise.

    Per step ``h``: ``x <- Phi x + Gamma u + Gamma_1 W' + K m + F z`` with ``Phi = e^{A h}``,
    ``Gamma`` the zero-order-hold input map, ``Gamma_1`` the map of a rate ramp in the Coriolis
    terms (first-order hold), ``K m`` the die's angular acceleration over the step (below),
    ``F F^T`` the covariance the noise adds over ``h`` and ``z`` unit normals from a seeded
    :class:`~reduced_order.models.random_stream.NormalStream`; the outputs ``C x`` come out of
    the same matrix product. How the samples become the rate and the acceleration over the step
    is :class:`~reduced_order.models.rate_sampling.RateSampling`'s rule (smooth motion by
    default, or true rate steps with ``rate_step_kick``).

    The angular acceleration ``W'`` of the die drives the modal velocities through ``J W'``
    (carrier level, constant in the die frame); on the envelope it is the forcing
    ``2 J W' e^{-j phi(t)}``, which turns with the drive phase ``phi(t) = w t + drive_phase``. Its
    exact response over a step with ``W'`` constant is ``K`` acting on ``(W' cos phi_k,
    W' sin phi_k)``, from one matrix exponential of the model augmented with that rotation. A
    true rate step ``dW`` (kick mode) is the limit of a short acceleration: the envelope jumps by
    ``2 J dW e^{-j phi_k}`` at the step start (module docstring), ``K = Phi kick``.

    The matrices are computed in balanced coordinates (:func:`scipy.linalg.matrix_balance`,
    powers of two) and kept for the last few step sizes.

    :meth:`retarget` adopts a rebuilt model of the same layout (GyroSensor.fmu's model at
    another die temperature) between two steps: the state vector carries over as it is, the rate
    sampling's memory and the noise stream continue, and the drive phase stays continuous (the
    carrier changes, the phase ``phi`` at the switch does not).

    Parameters
    ----------
    sensor : SensorModel
        The model.
    seed : int, optional
        Seed of the noise (None: no noise).
    drive_phase : float
        Drive phase at t = 0 [rad]: ``theta_1 = a sin(w t + drive_phase)`` (the phase of the
        inertial forcing and of a kicked ring).
    rate_step_kick : bool
        A change of the rate samples is a true rate step (default false: a smooth motion).

    Attributes
    ----------
    sampling : RateSampling
        The rule and memory (the previous sample) of the rate inputs.
    drive_phase : float
        The drive phase at t = 0 of the model in use [rad] (:meth:`retarget` moves it).
    """

    _MEMO = 8

    def __init__(self, sensor: SensorModel, seed: int | None = None,
                 drive_phase: float = 0.0, rate_step_kick: bool = False) -> None:
        self.sampling = RateSampling(rate_step_kick)
        n = sensor.A.shape[0]
        self._adopt(sensor, float(drive_phase))
        self._noisy = seed is not None and sensor.B_w.shape[1] > 0
        self._stream = NormalStream(seed, n) if self._noisy else None
        self._seed = seed
        self._pending = self._last = None  # the model in use before a retarget (for undo)
        # [x, rates, 1, rate ramp, inertial (W' cos phi, W' sin phi or dW ...), noise]
        z = self._work = np.zeros(n + 13 + (n if self._noisy else 0))
        z[n + 3] = 1.0
        self._z_state, self._z_rates, self._z_noise = z[:n], z[n:n + 3], z[n + 13:]
        self._z_ramp, self._z_inertial = z[n + 4:n + 7], z[n + 7:n + 13]
        out = self._out = np.empty(n + sensor.C.shape[0])  # [x, outputs]
        self._out_state, self._outputs = out[:n], out[n:]

    def _adopt(self, sensor: SensorModel, drive_phase: float,
               memo: dict[float, np.ndarray] | None = None, scale: np.ndarray | None = None
               ) -> None:
        """Make ``sensor`` the model in use (its balancing scale and an empty memo)."""
        self.sensor = sensor
        self.drive_phase = drive_phase
        if scale is None:
            n = sensor.A.shape[0]
            _, (balance, _) = matrix_balance(
                np.hstack([np.vstack([sensor.A, np.zeros((4, n))]),
                           np.vstack([sensor.B_u, np.zeros((4, 4))])]),
                permute=False, separate=True)
            scale = balance[:n]
        self._d = scale
        self._memo: dict[float, np.ndarray] = {} if memo is None else memo

    def _config(self) -> tuple:
        return (self.sensor, self.drive_phase, self._memo, self._d)

    def retarget(self, sensor: SensorModel, t: float) -> None:
        """Adopt ``sensor`` (a rebuilt model of the same layout) from time ``t`` on.

        The state vector, the rate sampling's memory and the noise stream carry over; the drive
        phase at t = 0 moves so that the phase ``phi(t) = w t + drive_phase`` is continuous at
        ``t``. The next :meth:`undo` takes back this retarget with the step after it.

        Parameters
        ----------
        sensor : SensorModel
            The new model: the same states, inputs, outputs and noise inputs.
        t : float
            Time of the switch, the start of the next step [s].

        Raises
        ------
        ValueError
            A model of another layout.
        """
        old = self.sensor
        if (sensor.A.shape != old.A.shape or sensor.B_w.shape != old.B_w.shape
                or sensor.state_names != old.state_names
                or sensor.noise_names != old.noise_names):
            raise ValueError("a rebuilt sensor model must keep the layout of the one in use")
        if self._pending is None:
            self._pending = self._config()
        self._adopt(sensor, self.drive_phase + (old.carrier - sensor.carrier) * float(t))

    def initial_state(self) -> np.ndarray:
        """The locked sensor at zero rate, with the noise states drawn from their stationary
        distribution (seeded by the stepper's seed) [SI].

        The stationary covariance ``P`` (``A P + P A^T + B_w B_w^T = 0``) is solved on the
        states the noise reaches (:func:`~reduced_order.models.covariance.noise_support`; the
        others are not drawn) in states scaled by their standard deviations (powers of two
        from a first solve): Bartels-Stewart is accurate relative to the largest variance of
        the states it is given, so in those states to the same relative accuracy for every
        variance and correlation, and two BLAS kernels agree on ``P`` to about 1e-12 of each
        correlation. The draw is ``P``'s unique lower-triangular factor
        (:func:`~reduced_order.models.covariance.covariance_factor`) times seeded unit
        normals."""
        x = self.sensor.steady_state.copy()
        if not self._noisy:
            return x
        k = self.sensor.dynamic_states
        d = self._d[k]
        A = self.sensor.A[k, k] / d[:, None] * d[None, :]
        Bw = self.sensor.B_w[k] / d[:, None]
        on = np.flatnonzero(noise_support(A, Bw))
        if on.size == 0:  # every noise source is off
            return x
        A, BBt = A[np.ix_(on, on)], Bw[on] @ Bw[on].T
        P = solve_continuous_lyapunov(A, -BBt)
        v = np.diag(P)
        e = 2.0 ** np.round(np.log2(np.sqrt(np.where(v > 0.0, v, 1.0))))
        P = solve_continuous_lyapunov(A / e[:, None] * e[None, :], -BBt / np.outer(e, e))
        F = np.zeros((d.size, d.size))
        F[np.ix_(on, on)] = e[:, None] * covariance_factor(P)
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([self._seed, 1])))
        x[k] += d * (F @ rng.standard_normal(d.size))
        return x

    def matrix(self, h: float) -> np.ndarray:
        """``[[Phi, Gamma, Gamma_1, K, F], [C (the same)]]`` for one step, with the delta
        angles' columns of ``Phi`` zero (they restart at each step), ``Gamma_1`` the response to
        a rate ramp (per rad/s^2) in the Coriolis terms and ``K`` the die's angular acceleration
        (per ``W' cos phi_k``, ``W' sin phi_k`` [rad/s^2]) or, in kick mode, a rate step (per
        ``dW cos phi_k``, ``dW sin phi_k`` [rad/s]).

        Parameters
        ----------
        h : float
            Step [s].
        """
        M = self._memo.get(h)
        if M is not None:
            return M
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step must be finite and > 0 s (got {h!r})")
        s, d = self.sensor, self._d
        n = s.A.shape[0]
        m = s.mechanics
        inertial = np.zeros((n, 6))  # J on the envelope: cos phi on Re, -sin phi on Im
        inertial[m:m + 8, :3] = s.kick
        inertial[m + 8:m + 16, 3:] = -s.kick
        # generator of (x, rates, 1, ramp, W' cos phi, W' sin phi), time in units of h
        w = s.carrier * h
        aug = np.zeros((n + 13, n + 13))
        aug[:n, :n] = s.A / d[:, None] * d[None, :] * h
        aug[:n, n:n + 4] = s.B_u / d[:, None] * h
        aug[n:n + 3, n + 4:n + 7] = np.eye(3) * h
        aug[:n, n + 7:] = inertial / d[:, None] * h
        aug[n + 7:n + 10, n + 10:] = -w * np.eye(3)
        aug[n + 10:, n + 7:n + 10] = w * np.eye(3)
        E = expm(aug)
        blocks = [E[:n, :n + 13]]
        if self._noisy:
            Bw = s.B_w / d[:, None]
            Q = _doubled_covariance(s.A / d[:, None] * d[None, :], Bw @ Bw.T, h)
            blocks.append(covariance_factor(Q))
        top = np.hstack(blocks)
        top[:, :n] *= d[:, None] / d[None, :]
        top[:, n:] *= d[:, None]
        if self.sampling.kick:
            top[:, n + 7:n + 13] = top[:, :n] @ inertial
        top[:, s.increment_states] = 0.0
        M = np.vstack([top, s.C @ top])
        if len(self._memo) >= self._MEMO:
            self._memo.clear()
        self._memo[h] = M
        return M

    def step(self, x: np.ndarray, rates, h: float, t: float,
             derivatives=None) -> np.ndarray:
        """Advance ``x`` in place over ``h`` from the rate sample ``rates``; return the outputs
        at its end.

        Parameters
        ----------
        x : ndarray
            The state (updated in place) [SI].
        rates : sequence of 3 floats
            ``rate_1..3`` sampled at the start of the step [rad/s].
        h : float
            Step [s].
        t : float
            Time at the start of the step [s] (the drive phase of the inertial forcing).
        derivatives : sequence of 3 floats, optional
            The host's time derivatives of the rates at the start of the step [rad/s^2]: the
            rate is then linear over the step.

        Returns
        -------
        ndarray
            The outputs (a view, valid until the next step) [rad/s, rad]; the delta angles are
            those of this step.
        """
        self._last, self._pending = self._pending, None
        M = self._memo.get(h)
        if M is None:
            M = self.matrix(h)
        now = tuple(rates.tolist()) if isinstance(rates, np.ndarray) else tuple(map(float, rates))
        if derivatives is not None:
            derivatives = (tuple(derivatives.tolist()) if isinstance(derivatives, np.ndarray)
                           else tuple(map(float, derivatives)))
        motion = self.sampling.step(now, h, derivatives)
        inertial = motion.jump if self.sampling.kick else motion.acceleration
        if any(inertial):
            phi = self.sensor.carrier * t + self.drive_phase
            c, s = math.cos(phi), math.sin(phi)
            d0, d1, d2 = inertial
            self._z_inertial[...] = (c * d0, c * d1, c * d2, s * d0, s * d1, s * d2)
        else:
            self._z_inertial[...] = 0.0
        self._z_state[...] = x
        self._z_rates[...] = now
        self._z_ramp[...] = motion.ramp
        if self._noisy:
            self._z_noise[...] = self._stream.draw()
        M.dot(self._work, self._out)
        x[...] = self._out_state
        return self._outputs

    def undo(self) -> None:
        """Take back the noise draw and the rate sample of the last step, and a
        :meth:`retarget` made just before it (a rejected step; the caller restores ``x``)."""
        self.sampling.undo()
        if self._noisy:
            self._stream.undo()
        if self._last is not None:
            self._adopt(*self._last)
            self._last = None

    def state(self) -> dict:
        """The stepper's state besides ``x``: the previous rate sample, the noise stream and the
        drive phase at t = 0 of the model in use."""
        return {"rates_before": self.sampling.state(),
                "noise": self._stream.state() if self._noisy else None,
                "drive_phase": self.drive_phase}

    def restore(self, state: dict, sensor: SensorModel | None = None) -> None:
        """Restore a :meth:`state`; ``ValueError`` (and no change) if it does not fit.

        Parameters
        ----------
        state : dict
            From :meth:`state`.
        sensor : SensorModel, optional
            The model that was in use in that state (same layout), when it is not the one in
            use now.
        """
        try:
            before, noise, phase = state["rates_before"], state["noise"], state["drive_phase"]
            if (set(state) != {"rates_before", "noise", "drive_phase"}
                    or (noise is None) != (not self._noisy)
                    or not (isinstance(phase, float) and math.isfinite(phase))):
                raise ValueError
            RateSampling().restore(before)  # validates
            if sensor is not None and (sensor.A.shape != self.sensor.A.shape
                                       or sensor.noise_names != self.sensor.noise_names):
                raise ValueError
        except (KeyError, TypeError, ValueError):
            raise ValueError("not a state of this sensor (previous rates, noise setting, "
                             "drive phase)") from None
        if self._noisy:
            self._stream.restore(noise)
        self.sampling.restore(before)
        if sensor is not None:
            self._adopt(sensor, phase)
        self.drive_phase = phase
        self._pending = self._last = None


def _doubled_covariance(A: np.ndarray, BBt: np.ndarray, h: float) -> np.ndarray:
    """The noise covariance of a step ``h`` for any ``h``: Van Loan's block exponential
    (:func:`~reduced_order.models.noise.step_covariance`) over ``h / 2^k`` with
    ``h / 2^k |lambda|_max <= 1`` (the block holds ``e^{-A h}``, which overflows for long steps),
    then ``k`` exact doublings ``Q(2 s) = Q(s) + Phi(s) Q(s) Phi(s)^T``."""
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    k = max(0, math.ceil(math.log2(h * rho))) if h * rho > 1.0 else 0
    s = h / 2.0 ** k
    Q = step_covariance(A, BBt, s)
    Phi = expm(A * s)
    for _ in range(k):
        Q = Q + Phi @ Q @ Phi.T
        Phi = Phi @ Phi
    return Q
