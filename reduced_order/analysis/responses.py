"""python-control analysis of the reduced-order gyroscope: frequency responses, Bode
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
  response peaks at a rate frequency equal to the mode split (+40 dB for the paper device). Its
  bandwidth (:func:`sense_bandwidth_hz`, the project's one definition, :func:`bandwidth_hz`: the
  first frequency at which ``|H / H(0)|`` leaves +-3 dB) is where the gain has risen 3 dB on the
  way to the peak, ``sqrt(1 - 1/sqrt 2) = 0.54`` x split for two well separated, lightly damped
  modes. python-control's :func:`control.bandwidth` (first frequency 3 dB *below* DC,
  :func:`sense_minus_3db_hz`) lies *above* the split, beyond the peak: 1.5 x split, a frequency
  at which the response has been far from flat over most of the band below it.

Validity of the baseband model (measured in ``tests/test_rom.py``)
------------------------------------------------------------------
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
from collections.abc import Callable, Sequence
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
    "mode_split_hz", "mechanical_scale_factor", "bandwidth_hz", "band_edge_hz", "minus_3db_hz",
    "sense_bandwidth_hz", "sense_minus_3db_hz",
    "gyroscopic_pair_hz", "gyroscopic_shift_hz", "held_drive_system", "demodulate",
    "rate_vector", "quality_factor",
]

#: what the analysis functions accept: a design (reduced here) or a ready reduced model
Model = Design | ModalModel

_TWO_PI = 2.0 * math.pi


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
    """Steady sense amplitude per rad/s of rate with the drive at resonance.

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


def band_edge_hz(gain: Callable[[np.ndarray], np.ndarray], f_hz: np.ndarray,
                 db: float = 3.0) -> float:
    """First frequency at which ``|gain(f) / gain(0)|`` leaves the band ``+-db`` dB [Hz].

    The grid ``f_hz`` brackets the first grid point outside the band; Brent's method refines
    the crossing between it and the point before.

    Parameters
    ----------
    gain : callable
        ``gain(f)``: complex gain at the frequencies ``f`` [Hz] (an array), ``gain(0)`` the DC
        gain.
    f_hz : ndarray
        Increasing search grid [Hz], starting well inside the band (far below any pole or zero).
    db : float
        Half-width of the band [dB], > 0.

    Returns
    -------
    float
        Frequency [Hz]; ``inf`` if the gain stays in the band over the grid, ``nan`` for a zero
        or non-finite DC gain.
    """
    g0 = abs(complex(np.ravel(gain(np.array([0.0])))[0]))
    if not (math.isfinite(g0) and g0 > 0.0):
        return math.nan
    f = np.asarray(f_hz, dtype=float)
    hi, lo = 10 ** (abs(db) / 20.0), 10 ** (-abs(db) / 20.0)
    r = np.abs(np.ravel(gain(f))) / g0
    out = np.nonzero((r > hi) | (r < lo))[0]
    if out.size == 0:
        return math.inf
    i = int(out[0])
    if i == 0:
        return float(f[0])
    level = hi if r[i] > hi else lo

    def excess(x: float) -> float:
        return abs(complex(np.ravel(gain(np.array([x])))[0])) / g0 - level

    return float(scipy.optimize.brentq(excess, f[i - 1], f[i], xtol=1e-12 * f[i], rtol=1e-12))


def _search_grid_hz(sys: control.LTI, per_decade: int = 200, n_peak: int = 201) -> np.ndarray:
    """A frequency grid [Hz] for :func:`bandwidth_hz`: logarithmic from 1e-3 of the slowest to
    1e3 times the fastest pole or zero, merged with dense linear grids of +-20 half-widths
    around each lightly damped complex pole."""
    p = np.asarray(control.poles(sys), dtype=complex)
    z = np.asarray(control.zeros(sys), dtype=complex)
    roots = np.concatenate([p, z[np.isfinite(z)]])
    scale = np.abs(roots[np.abs(roots) > 0.0]) / _TWO_PI
    if scale.size == 0:
        return np.geomspace(1e-3, 1e3, 6 * per_decade + 1)
    lo, hi = 1e-3 * float(np.min(scale)), 1e3 * float(np.max(scale))
    parts = [np.geomspace(lo, hi, int(per_decade * math.log10(hi / lo)) + 1)]
    for pole in p:
        fc, hw = abs(pole.imag) / _TWO_PI, 20.0 * abs(pole.real) / _TWO_PI
        if fc > 0.0 and hw < fc:
            parts.append(np.linspace(max(fc - hw, lo), fc + hw, n_peak))
    return np.unique(np.concatenate(parts))


def bandwidth_hz(sys: control.LTI, db: float = 3.0) -> float:
    """Bandwidth of a SISO system: the first frequency at which ``|H / H(0)|`` leaves +-``db``
    dB [Hz].

    The one definition of a bandwidth in this project, for open and closed loops alike, measured
    or predicted. For a response that never rises ``db`` above its DC gain it is python-control's
    :func:`control.bandwidth` (the first frequency ``db`` *below* DC, :func:`minus_3db_hz`); for
    a peaking response (the open-loop sense path's mode-split resonance) it ends where the gain
    has risen ``db``, below the peak: :func:`control.bandwidth` would report the frequency beyond
    the peak where the gain has come back down 3 dB below DC, across a band over which the
    response is not flat (at the split, +40 dB).

    Parameters
    ----------
    sys : control.LTI
        SISO, stable, finite non-zero DC gain.
    db : float
        Half-width of the band [dB].

    Returns
    -------
    float
        Bandwidth [Hz]; ``inf`` if the gain never leaves the band, ``nan`` for a zero or
        infinite DC gain.
    """
    ss = control.ss(sys)

    def gain(f: np.ndarray) -> np.ndarray:
        return np.ravel(control.frequency_response(ss, _TWO_PI * np.asarray(f)).complex)

    return band_edge_hz(gain, _search_grid_hz(ss), db)


def minus_3db_hz(sys: control.LTI, dbdrop: float = -3.0) -> float:
    """python-control's :func:`control.bandwidth`: first frequency ``|dbdrop|`` dB below DC [Hz].

    Beyond the peak of a peaking response (see :func:`bandwidth_hz`, the project's bandwidth).

    Parameters
    ----------
    sys : control.LTI
        SISO.
    dbdrop : float
        Negative gain drop [dB].

    Returns
    -------
    float
        Frequency [Hz] (``inf`` if the gain never drops that far).
    """
    return float(control.bandwidth(control.ss(sys), dbdrop=dbdrop)) / _TWO_PI


def sense_bandwidth_hz(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE,
                       db: float = 3.0) -> float:
    """Open-loop rate bandwidth of the sense path [Hz] (:func:`bandwidth_hz`).

    The first rate frequency at which the gain of the baseband path ``rate_2 -> theta_3_I``
    leaves ``+-db`` dB of its DC value. The mode-split resonance makes the response rise towards
    its peak at ``f_T - f_D``: the bandwidth ends where it has risen ``db``, close to
    ``(f_T - f_D) sqrt(1 - 10^(-db/20))`` for two well separated, lightly damped modes (about
    0.54 x split for 3 dB). :func:`sense_minus_3db_hz` is the frequency beyond the peak.

    Parameters
    ----------
    model : Design or ModalModel
        The device.
    drive_amplitude : float
        Drive amplitude [rad] (the bandwidth does not depend on it: the path is linear in it).
    db : float
        Half-width of the band [dB].

    Returns
    -------
    float
        Bandwidth [Hz]; ``inf`` if the gain never leaves the band.
    """
    return bandwidth_hz(_sense_path(modal_model(model), drive_amplitude), db)


def sense_minus_3db_hz(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE,
                       dbdrop: float = -3.0) -> float:
    """The open-loop sense path's -3 dB point [Hz]: :func:`minus_3db_hz` of ``rate_2 ->
    theta_3_I``, above the split for a mode-split gyroscope (beyond the resonance).

    Parameters
    ----------
    model : Design or ModalModel
        The device.
    drive_amplitude : float
        Drive amplitude [rad].
    dbdrop : float
        Negative gain drop [dB].

    Returns
    -------
    float
        Frequency [Hz]; ``inf`` when the response never falls ``|dbdrop|`` below its DC gain.
    """
    return minus_3db_hz(_sense_path(modal_model(model), drive_amplitude), dbdrop)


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
