"""python-control analysis of the reduced-order gyroscope (SPEC 3.1): frequency responses, Bode
plots, mode split, mechanical scale factor and the open-loop rate bandwidth.

Paths and the models they use
-----------------------------
* drive path ``torque_1 -> theta_1``: the carrier-domain LTI
  :func:`~reduced_order.models.statespace.gyro_lti`;
* tilt (sense) path at the carrier ``torque_3 -> theta_3``: the same LTI;
* rate -> sense angle ``rate_2 -> theta_3_I``: the exact baseband model
  :func:`~reduced_order.models.baseband.sense_baseband` with the drive held at
  ``theta_1 = a sin(w_D t)`` (``a`` the drive amplitude, ``w_D`` the drive natural frequency).
  ``theta_3_I`` is the output of a synchronous demodulator referenced to the drive velocity
  (``LPF[2 theta_3 cos(w_D t)]``).

Closed forms used as predictions (and checked in ``tests/test_rom.py``)
-----------------------------------------------------------------------
* Mechanical scale factor (steady sense amplitude per rad/s of rate, drive at resonance)::

      S = (g / M_T) w_D a / (w_T^2 - w_D^2 + j w_D w_T / Q_T)        [rad / (rad/s)]

  (with ``C_T = w_T M_T / Q_T``), ``theta_3 = Re(S e^{j w_D t}) W2`` and
  ``theta_2 = -Re(S e^{j w_D t}) W3``.
* Drive and tilt about E2 coupled by a rate W3 (tilt about E3 by W2 likewise), undamped::

      (K_D - M_D w^2)(K_T - M_T w^2) = (g W3 w)^2,

  a quadratic in ``w^2`` (:func:`gyroscopic_pair_hz`); to second order in W3 the two frequencies
  repel by ``dw_D = -g^2 W3^2 w_D / (2 M_D M_T (w_T^2 - w_D^2))`` and
  ``dw_T = +g^2 W3^2 w_T / (2 M_D M_T (w_T^2 - w_D^2))`` (:func:`gyroscopic_shift_hz`).
* The baseband sense path has its lightly damped poles at ``+-j (w_T - w_D)``: the open-loop rate
  response peaks at a rate frequency equal to the mode split, so its -3 dB bandwidth
  (:func:`sense_bandwidth_hz`, python-control's definition: first frequency at which the gain is
  3 dB *below* the DC gain) lies *above* the split; the band over which the gain stays within
  +3 dB of its DC value (:func:`sense_flat_band_hz`) is about half the split.

Validity of the baseband model (measured in ``tests/test_rom.py``)
-----------------------------------------------------------------
* Its frequency response is what a demodulator measures in steady state for a sinusoidal rate,
  and ``y_I cos(w t) + y_Q sin(w t)`` rebuilds the full model's ``theta_3`` for any rate history
  (to ~1e-6, the drive back-reaction below).
* A demodulator (low-pass) output equals the baseband output for rates with no spectral content
  near ``f_T + f_D`` (~31 kHz). An *instantaneous* rate step has such content: through the
  Coriolis modulation it excites the counter-rotating image of the tilt transient, which
  demodulates onto the split frequency and makes the low-passed step ring ~2.5 % (about
  ``(f_T - f_D) / (2 (f_T + f_D))``) more or less than the baseband model's zero-state step.
  For a 0.5 ms rate ramp the two agree to ~3e-5.
* The baseband model holds the drive ideally. In the full model the reaction ``g W2 theta_3'``
  on the drive is the gyroscopic drive-frequency shift of :func:`gyroscopic_shift_hz`: a drive
  torque held at the zero-rate resonance lags by ``2 Q_D |df_D| / f_D`` (1.06e-6 W^2 rad with
  W in rad/s), which a PLL removes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.optimize
import scipy.signal

from ..constants import DRIVE_AMPLITUDE
from ..models.baseband import coriolis_response, sense_baseband
from ..models.modal_model import INPUT_NAMES, RATE_NAMES, STATE_NAMES, ModalModel
from ..models.statespace import gyro_lti, gyro_nonlinear, modal_model
from ..physics.design import Design

__all__ = [
    "Model", "ScaleFactor",
    "drive_frequency", "frequency_grid", "drive_response", "tilt_response", "sense_response",
    "mode_split_hz", "mechanical_scale_factor", "sense_bandwidth_hz", "sense_flat_band_hz",
    "gyroscopic_pair_hz", "gyroscopic_shift_hz", "held_drive_system", "demodulate",
    "rate_vector", "quality_factor",
]

#: what the analysis functions accept: a design (reduced here) or a ready reduced model
Model = Design | ModalModel


def rate_vector(rates: Sequence[float]) -> np.ndarray:
    """The die rate as a float array (W1, W2, W3) [rad/s]; ``ValueError`` unless 3 finite numbers.

    Parameters
    ----------
    rates : sequence of 3 floats
        Die angular rate about E1, E2, E3 [rad/s].
    """
    r = np.asarray(rates, dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise ValueError(f"rates must be three finite numbers (W1, W2, W3) [rad/s], got {rates!r}")
    return r


def drive_frequency(model: Model) -> float:
    """Drive natural (carrier) circular frequency ``w_D = sqrt(K_D / M_D)`` [rad/s].

    Parameters
    ----------
    model : Design or ModalModel
        The device.
    """
    return float(2.0 * np.pi * modal_model(model).natural_frequencies_hz[0])


def frequency_grid(centres_hz: Sequence[float], q: float, f_min_hz: float, f_max_hz: float,
                   n_log: int = 400, n_peak: int = 301) -> np.ndarray:
    """A frequency grid [rad/s] that resolves lightly damped resonances.

    A logarithmic grid from ``f_min_hz`` to ``f_max_hz`` merged with dense linear grids of
    ``+-20`` half-power bandwidths (``f / (2 Q)``) around each centre frequency (none for an
    undamped model, ``Q = inf``).

    Parameters
    ----------
    centres_hz : sequence of float
        Resonance frequencies to resolve [Hz].
    q : float
        Quality factor setting the width of the dense grids.
    f_min_hz, f_max_hz : float
        Range of the logarithmic grid [Hz].
    n_log, n_peak : int
        Number of points of the logarithmic grid and of each dense grid.

    Returns
    -------
    ndarray
        Sorted unique circular frequencies [rad/s].
    """
    parts = [np.geomspace(f_min_hz, f_max_hz, n_log)]
    for fc in centres_hz:
        if fc > 0.0 and math.isfinite(q):
            hw = 20.0 * fc / (2.0 * max(q, 1.0))
            parts.append(np.linspace(max(fc - hw, f_min_hz), min(fc + hw, f_max_hz), n_peak))
    f = np.unique(np.concatenate(parts))
    return 2.0 * np.pi * f[(f >= f_min_hz) & (f <= f_max_hz)]


def quality_factor(model: ModalModel, i: int) -> float:
    """Quality factor ``sqrt(K M) / C`` of coordinate ``i`` of ``model`` [1] (inf undamped).

    Parameters
    ----------
    model : ModalModel
        The reduced model.
    i : int
        Coordinate index (0 drive, 1 and 2 tilt, 3 bounce).
    """
    if model.damping[i] == 0.0:
        return math.inf
    return float(np.sqrt(model.stiffness[i] * model.mass[i]) / model.damping[i])


def drive_response(model: Model, omega: np.ndarray | None = None,
                   rates: Sequence[float] = (0.0, 0.0, 0.0)) -> control.FrequencyResponseData:
    """Frequency response of the drive path ``torque_1 -> theta_1`` [rad / (N m)].

    Parameters
    ----------
    model : Design or ModalModel
    omega : ndarray, optional
        Circular frequencies [rad/s]; default :func:`frequency_grid` around the drive resonance
        (1 kHz to 100 kHz).
    rates : sequence of 3 floats
        Constant die rate of the LTI model [rad/s].

    Returns
    -------
    control.FrequencyResponseData
        SISO response evaluated by :func:`control.frequency_response`.
    """
    mm = modal_model(model)
    if omega is None:
        omega = frequency_grid([mm.natural_frequencies_hz[0]], quality_factor(mm, 0), 1e3, 1e5)
    sys = gyro_lti(mm, rates)[["theta_1"], ["torque_1"]]
    return control.frequency_response(sys, omega)


def tilt_response(model: Model, omega: np.ndarray | None = None,
                  rates: Sequence[float] = (0.0, 0.0, 0.0)) -> control.FrequencyResponseData:
    """Carrier-domain frequency response of the sense mode ``torque_3 -> theta_3`` [rad / (N m)].

    Parameters
    ----------
    model : Design or ModalModel
    omega : ndarray, optional
        Circular frequencies [rad/s]; default :func:`frequency_grid` around the drive and tilt
        frequencies (1 kHz to 100 kHz).
    rates : sequence of 3 floats
        Constant die rate of the LTI model [rad/s].

    Returns
    -------
    control.FrequencyResponseData
    """
    mm = modal_model(model)
    if omega is None:
        f = mm.natural_frequencies_hz
        omega = frequency_grid([f[0], f[2]], quality_factor(mm, 2), 1e3, 1e5)
    sys = gyro_lti(mm, rates)[["theta_3"], ["torque_3"]]
    return control.frequency_response(sys, omega)


def _sense_path(model: ModalModel, drive_amplitude: float, output: str = "theta_3_I",
                rate: str = "rate_2") -> control.StateSpace:
    if not (math.isfinite(drive_amplitude) and drive_amplitude > 0.0):
        raise ValueError(f"drive_amplitude must be a finite positive number [rad], "
                         f"got {drive_amplitude!r}")
    return sense_baseband(model, drive_amplitude)[[output], [rate]]


def sense_response(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE,
                   omega: np.ndarray | None = None, output: str = "theta_3_I",
                   rate: str = "rate_2") -> control.FrequencyResponseData:
    """Baseband frequency response of the open-loop sense path, rate -> demodulated sense angle.

    Parameters
    ----------
    model : Design or ModalModel
    drive_amplitude : float
        Drive amplitude ``a`` [rad] (the drive is held at ``a sin(w_D t)``).
    omega : ndarray, optional
        Circular frequencies of the *rate* signal [rad/s]; default :func:`frequency_grid` from
        1 Hz to 50 kHz resolving the mode-split peak.
    output : str
        ``theta_3_I`` (in phase with the drive velocity: the Coriolis channel), ``theta_3_Q``,
        ``theta_2_I`` or ``theta_2_Q``.
    rate : {"rate_2", "rate_3"}
        The input rate.

    Returns
    -------
    control.FrequencyResponseData
        Gain in rad per rad/s; at zero frequency it equals the in-phase scale factor.
    """
    mm = modal_model(model)
    if omega is None:
        omega = frequency_grid([mode_split_hz(mm)], quality_factor(mm, 2), 1.0, 5e4)
    return control.frequency_response(_sense_path(mm, drive_amplitude, output, rate), omega)


def mode_split_hz(model: Model) -> float:
    """Mode split ``f_T - f_D`` between the (undamped) tilt and drive frequencies [Hz].

    Parameters
    ----------
    model : Design or ModalModel
        The device.
    """
    f = modal_model(model).natural_frequencies_hz
    return float(f[1] - f[0])


@dataclass(frozen=True)
class ScaleFactor:
    """Mechanical scale factor of the open-loop sense path at a drive amplitude.

    Attributes
    ----------
    complex_amplitude : complex
        ``S``: ``theta_3 = Re(S e^{j w_D t})`` per rad/s of ``rate_2`` [rad/(rad/s)].
    amplitude : float
        ``|S|``, the sense amplitude per rad/s [rad/(rad/s)].
    in_phase : float
        ``Re S``, the part in phase with the drive velocity (the demodulated Coriolis output
        ``theta_3_I`` per rad/s) [rad/(rad/s)].
    quadrature : float
        ``-Im S``, the part in phase with the drive displacement (``theta_3_Q`` per rad/s).
    phase_deg : float
        Phase of ``S`` relative to the drive velocity [deg].
    drive_amplitude : float
        The drive amplitude ``a`` [rad].
    """

    complex_amplitude: complex
    amplitude: float
    in_phase: float
    quadrature: float
    phase_deg: float
    drive_amplitude: float


def mechanical_scale_factor(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE
                            ) -> ScaleFactor:
    """Steady sense amplitude per rad/s of rate with the drive at resonance (SPEC 3.1).

    ``S = (g / M_T) w_D a / (w_T^2 - w_D^2 + j w_D w_T / Q_T)``; its real part is checked against
    the DC gain of the baseband sense path (python-control), which must be the same number.

    Parameters
    ----------
    model : Design or ModalModel
    drive_amplitude : float
        Drive amplitude ``a`` [rad] (default 0.01, the AGC setpoint).

    Returns
    -------
    ScaleFactor
    """
    mm = modal_model(model)
    S = coriolis_response(mm, drive_amplitude)
    dc = float(np.real(control.dcgain(_sense_path(mm, drive_amplitude))))
    if not math.isclose(dc, S.real, rel_tol=1e-6, abs_tol=1e-30):
        raise RuntimeError(f"baseband DC gain {dc!r} disagrees with the closed form {S.real!r}")
    return ScaleFactor(complex_amplitude=S, amplitude=abs(S), in_phase=S.real,
                       quadrature=-S.imag, phase_deg=math.degrees(np.angle(S)),
                       drive_amplitude=float(drive_amplitude))


def sense_bandwidth_hz(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE,
                       dbdrop: float = -3.0) -> float:
    """Open-loop rate bandwidth of the sense path [Hz].

    :func:`control.bandwidth` of the baseband path ``rate_2 -> theta_3_I``: the first rate
    frequency at which the gain has dropped ``|dbdrop|`` dB below its DC value (python-control
    returns rad/s; converted here). For a mode-split gyroscope the gain first *rises* to the
    resonance at the split, so this frequency lies above the split (see :func:`sense_flat_band_hz`).

    Parameters
    ----------
    model : Design or ModalModel
    drive_amplitude : float
        Drive amplitude [rad] (the bandwidth does not depend on it: the path is linear in it).
    dbdrop : float
        Negative gain drop [dB].

    Returns
    -------
    float
        Bandwidth [Hz].
    """
    mm = modal_model(model)
    return float(control.bandwidth(_sense_path(mm, drive_amplitude), dbdrop=dbdrop)) / (2 * np.pi)


def sense_flat_band_hz(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE,
                       dbrise: float = 3.0) -> float:
    """First rate frequency at which the open-loop sense gain has risen ``dbrise`` dB above DC [Hz].

    The mode-split resonance makes the open-loop rate response peak at ``f_T - f_D``; below this
    frequency the response is flat to within ``dbrise`` dB. For two well separated, lightly damped
    modes it is close to ``(f_T - f_D) sqrt(1 - 10^(-dbrise/20))`` (about 0.54 x split for 3 dB).

    Parameters
    ----------
    model : Design or ModalModel
        The device.
    drive_amplitude : float
        Drive amplitude [rad].
    dbrise : float
        Rise above the DC gain that ends the flat band [dB].

    Returns
    -------
    float
        Frequency [Hz], or ``inf`` if the gain never rises by ``dbrise`` below the split.
    """
    mm = modal_model(model)
    sys = _sense_path(mm, drive_amplitude)
    target = abs(float(np.real(control.dcgain(sys)))) * 10 ** (dbrise / 20)
    split = 2 * np.pi * abs(mode_split_hz(mm))
    w = np.linspace(split * 1e-4, split, 2001)
    mag = control.frequency_response(sys, w).magnitude.ravel()
    above = np.nonzero(mag >= target)[0]
    if above.size == 0:
        return math.inf
    i = int(above[0])
    if i == 0:
        return float(w[0] / (2 * np.pi))
    root = scipy.optimize.brentq(lambda x: abs(sys(1j * x)) - target, w[i - 1], w[i], xtol=1e-9)
    return float(root / (2 * np.pi))


def gyroscopic_pair_hz(model: Model, rate: float) -> tuple[float, float]:
    """Undamped frequencies of the drive and one tilt mode coupled by a rate about E3 (or E2).

    Closed form of ``(K_D - M_D w^2)(K_T - M_T w^2) = (g W w)^2``::

        M_D M_T w^4 - (K_D M_T + K_T M_D + g^2 W^2) w^2 + K_D K_T = 0.

    Parameters
    ----------
    model : Design or ModalModel
    rate : float
        Rate W about E3 (couples drive and tilt about E2) or E2 (drive and tilt about E3) [rad/s].

    Returns
    -------
    (float, float)
        The lower and the upper frequency [Hz] (drive-like and tilt-like when ``f_D < f_T``).
    """
    mm = modal_model(model)
    MD, MT = mm.mass[0], mm.mass[1]
    KD, KT = mm.stiffness[0], mm.stiffness[1]
    b = KD * MT + KT * MD + (mm.g * rate) ** 2
    disc = math.sqrt(b * b - 4.0 * MD * MT * KD * KT)
    lo = (2.0 * KD * KT) / (b + disc)  # small root without cancellation
    hi = (b + disc) / (2.0 * MD * MT)
    return math.sqrt(lo) / (2 * np.pi), math.sqrt(hi) / (2 * np.pi)


def gyroscopic_shift_hz(model: Model, rate: float) -> tuple[float, float]:
    """Second-order perturbation estimate of the drive and tilt frequency shifts [Hz].

    ``dw_D = -g^2 W^2 w_D / (2 M_D M_T (w_T^2 - w_D^2))``,
    ``dw_T = +g^2 W^2 w_T / (2 M_D M_T (w_T^2 - w_D^2))``: the coupled modes repel.

    Parameters
    ----------
    model : Design or ModalModel
        The device.
    rate : float
        Die rate W about the axis that couples drive and tilt [rad/s].

    Returns
    -------
    (float, float)
        ``(df_D, df_T)`` [Hz].
    """
    mm = modal_model(model)
    wD, wT = np.sqrt(mm.stiffness[:2] / mm.mass[:2])
    c = (mm.g * rate) ** 2 / (2.0 * mm.mass[0] * mm.mass[1] * (wT**2 - wD**2))
    return float(-c * wD / (2 * np.pi)), float(c * wT / (2 * np.pi))


def held_drive_system(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE,
                      rates: Sequence[float] | None = (0.0, 0.0, 0.0),
                      carrier: float | None = None
                      ) -> tuple[control.InputOutputSystem, np.ndarray]:
    """The full (carrier-domain) model with its drive forced at resonance, and its initial state.

    A harmonic oscillator ``(c, s)' = w (-s, c)`` (exact under any time step) supplies the torque
    ``torque_1 = C_D w a cos(w t) + torque_1_extra``, which holds ``theta_1 = a sin(w t)`` at the
    drive natural frequency ``w``. The returned initial state starts the drive on that steady
    orbit (``theta_1 = 0``, ``theta_1_dot = a w``, ``c = 1``) with the other modes at rest.

    Parameters
    ----------
    model : Design or ModalModel
    drive_amplitude : float
        Drive amplitude ``a`` [rad].
    rates : sequence of 3 floats or None
        Constant die rate [rad/s] for the LTI model; ``None`` builds the nonlinear model of
        :func:`~reduced_order.models.statespace.gyro_nonlinear` with ``rate_1..3`` as inputs.
    carrier : float, optional
        Drive circular frequency [rad/s] (default the drive natural frequency; away from it the
        drive is not on its steady orbit at t = 0).

    Returns
    -------
    sys : control.StateSpace or control.InterconnectedSystem
        Inputs (``rate_1..3`` if nonlinear,) ``torque_1_extra, torque_2, torque_3, force_1,
        accel_1``; outputs the eight states of the gyroscope; states the gyroscope's, then
        ``osc_c, osc_s``.
    x0 : ndarray
        Initial state.
    """
    mm = modal_model(model)
    w = drive_frequency(mm) if carrier is None else float(carrier)
    tau0 = float(mm.damping[0] * w * drive_amplitude)
    osc = control.ss([[0.0, -w], [w, 0.0]], np.zeros((2, 1)), [[tau0, 0.0]], [[1.0]],
                     inputs=["torque_1_extra"], outputs=["torque_1"], states=["c", "s"],
                     name="osc")
    others = list(INPUT_NAMES[1:])
    if rates is None:
        gyro = gyro_nonlinear(mm, name="gyro")
        inputs = list(RATE_NAMES) + ["torque_1_extra"] + others
    else:
        gyro = gyro_lti(mm, rate_vector(rates), name="gyro")
        inputs = ["torque_1_extra"] + others
    sys = control.interconnect([gyro, osc], inputs=inputs, outputs=list(STATE_NAMES),
                               name="gyro_held_drive")
    x0 = np.zeros(sys.nstates)
    labels = list(sys.state_labels)
    x0[labels.index("gyro_theta_1_dot")] = drive_amplitude * w
    x0[labels.index("osc_c")] = 1.0
    return sys, x0


def demodulate(t: np.ndarray, y: np.ndarray, carrier: float, cutoff_hz: float,
               order: int = 6) -> tuple[np.ndarray, np.ndarray, control.StateSpace]:
    """Synchronous demodulation ``y_I = LPF[2 y cos(w t)]``, ``y_Q = LPF[2 y sin(w t)]``.

    The low-pass is an analog Butterworth filter simulated by :func:`control.forced_response`
    (causal, zero initial state), so a model's prediction for the demodulator output is the
    baseband model in series with the same filter.

    Parameters
    ----------
    t : ndarray
        Equally spaced time points [s] (dense enough to sample ``2 w``).
    y : ndarray
        Carrier-domain signal.
    carrier : float
        Reference circular frequency w [rad/s].
    cutoff_hz : float
        Filter cut-off [Hz].
    order : int
        Filter order.

    Returns
    -------
    y_I, y_Q : ndarray
        Demodulated in-phase and quadrature components.
    lpf : control.StateSpace
        The filter (unit DC gain).
    """
    b, a = scipy.signal.butter(order, 2 * np.pi * cutoff_hz, analog=True)
    lpf = control.ss(control.tf(b, a), name="lpf")
    u = 2.0 * np.vstack([y * np.cos(carrier * t), y * np.sin(carrier * t)])
    lpf2 = control.append(lpf, lpf)
    out = control.forced_response(lpf2, t, u).outputs
    return out[0], out[1], lpf
