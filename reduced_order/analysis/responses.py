"""python-control analysis of the reduced-order gyroscope (SPEC 3.1): frequency responses, Bode
plots, mode split, mechanical scale factor and the open-loop rate bandwidth.

Paths and the models they use
-----------------------------
* drive path ``torque_1 -> theta_1``: the carrier-domain LTI
  :func:`~reduced_order.statespace.gyro_lti`;
* tilt (sense) path at the carrier ``torque_3 -> theta_3``: the same LTI;
* rate -> sense angle ``rate_2 -> theta_3_I``: the exact baseband model
  :func:`~reduced_order.baseband.sense_baseband` with the drive held at ``theta_1 = a sin(w_D t)``
  (``a`` the drive amplitude, ``w_D`` the drive natural frequency). ``theta_3_I`` is the output of a
  synchronous demodulator referenced to the drive velocity (``LPF[2 theta_3 cos(w_D t)]``).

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

Imperfect devices (issue 6)
---------------------------
:func:`imperfect_sense_prediction` predicts the open-loop (or force-rebalance) sense outputs of
the electronics for a coupled model (:func:`reduced_order.imperfect.imperfect_modal_model`):
quadrature, in-phase zero-rate output, scale factors and cross-axis ratios, from
:func:`control.evalfr` of :func:`~reduced_order.statespace.gyro_lti` at the PLL's lock frequency
(:func:`drive_lock_frequency`) and the electronics' demodulation conventions
(:func:`sense_chain_outputs`).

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
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import control
import numpy as np
import scipy.optimize
import scipy.signal

from ..models.baseband import coriolis_response, sense_baseband
from ..physics.design import Design
from ..models.modal_model import INPUT_NAMES, RATE_NAMES, STATE_NAMES, ModalModel
from ..models.statespace import gyro_lti, gyro_nonlinear, modal_model

__all__ = [
    "DEFAULT_DRIVE_AMPLITUDE", "ScaleFactor",
    "drive_frequency", "frequency_grid", "drive_response", "tilt_response", "sense_response",
    "mode_split_hz", "mechanical_scale_factor", "sense_bandwidth_hz", "sense_flat_band_hz",
    "gyroscopic_pair_hz", "gyroscopic_shift_hz", "held_drive_system", "demodulate",
    "rom_summary", "bode_plots",
    "SENSE_ESTIMATES", "drive_lock_frequency", "sense_chain_outputs", "imperfect_sense_prediction",
]

#: drive amplitude setpoint of the electronics (SPEC 4) [rad]
DEFAULT_DRIVE_AMPLITUDE = 0.01

Model = Design | ModalModel


def _rates(rates: Sequence[float]) -> np.ndarray:
    r = np.asarray(rates, dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise ValueError(f"rates must be three finite numbers (W1, W2, W3) [rad/s], got {rates!r}")
    return r


def drive_frequency(model: Model) -> float:
    """Drive natural (carrier) circular frequency ``w_D = sqrt(K_D / M_D)`` [rad/s]."""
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


def _q(model: ModalModel, i: int) -> float:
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
        omega = frequency_grid([mm.natural_frequencies_hz[0]], _q(mm, 0), 1e3, 1e5)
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
        omega = frequency_grid([f[0], f[2]], _q(mm, 2), 1e3, 1e5)
    sys = gyro_lti(mm, rates)[["theta_3"], ["torque_3"]]
    return control.frequency_response(sys, omega)


def _sense_path(model: ModalModel, drive_amplitude: float, output: str = "theta_3_I",
                rate: str = "rate_2") -> control.StateSpace:
    if not (math.isfinite(drive_amplitude) and drive_amplitude > 0.0):
        raise ValueError(f"drive_amplitude must be a finite positive number [rad], "
                         f"got {drive_amplitude!r}")
    return sense_baseband(model, drive_amplitude)[[output], [rate]]


def sense_response(model: Model, drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE,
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
        omega = frequency_grid([mode_split_hz(mm)], _q(mm, 2), 1.0, 5e4)
    return control.frequency_response(_sense_path(mm, drive_amplitude, output, rate), omega)


def mode_split_hz(model: Model) -> float:
    """Mode split ``f_T - f_D`` between the (undamped) tilt and drive frequencies [Hz]."""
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


def mechanical_scale_factor(model: Model, drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE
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


def sense_bandwidth_hz(model: Model, drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE,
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


def sense_flat_band_hz(model: Model, drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE,
                       dbrise: float = 3.0) -> float:
    """First rate frequency at which the open-loop sense gain has risen ``dbrise`` dB above DC [Hz].

    The mode-split resonance makes the open-loop rate response peak at ``f_T - f_D``; below this
    frequency the response is flat to within ``dbrise`` dB. For two well separated, lightly damped
    modes it is close to ``(f_T - f_D) sqrt(1 - 10^(-dbrise/20))`` (about 0.54 x split for 3 dB).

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

    Returns
    -------
    (float, float)
        ``(df_D, df_T)`` [Hz].
    """
    mm = modal_model(model)
    wD, wT = np.sqrt(mm.stiffness[:2] / mm.mass[:2])
    c = (mm.g * rate) ** 2 / (2.0 * mm.mass[0] * mm.mass[1] * (wT**2 - wD**2))
    return float(-c * wD / (2 * np.pi)), float(c * wT / (2 * np.pi))


def held_drive_system(model: Model, drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE,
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
        :func:`~reduced_order.statespace.gyro_nonlinear` with ``rate_1..3`` as inputs.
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
        gyro = gyro_lti(mm, _rates(rates), name="gyro")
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


def _pairs(z: np.ndarray) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in z]


def rom_summary(design: Model, rates: Sequence[float] = (0.0, 0.0, 0.0),
                drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE) -> dict:
    """The JSON of ``gyro-fmu rom``: the LTI model's signals and poles and the sense figures.

    Parameters
    ----------
    design : Design or ModalModel
    rates : sequence of 3 floats
        Constant die rate of the LTI model [rad/s] (affects the poles only: the scale factor,
        mode split and bandwidth are small-signal figures at zero rate).
    drive_amplitude : float
        Drive amplitude [rad] for the scale factor.

    Returns
    -------
    dict
        ``states``, ``inputs``, ``outputs`` (signal names), ``rates_rad_s``, ``poles_hz``
        (eigenvalues / 2 pi as ``[real, imag]`` pairs, sorted by imaginary part),
        ``natural_frequencies_hz`` (drive, tilt, tilt, bounce), ``coupling`` (g from the modal
        fields) and ``coupling_rigid`` (J1 + J2 - J3) [kg m^2], ``angular_gain`` (g / M_T),
        ``drive_amplitude_rad``, ``scale_factor_rad_per_rad_s`` (``|S|``),
        ``scale_factor_in_phase_rad_per_rad_s`` (``Re S``), ``mode_split_hz``, ``bandwidth_hz``
        (-3 dB, :func:`sense_bandwidth_hz`) and ``flat_band_hz`` (+3 dB,
        :func:`sense_flat_band_hz`).
    """
    mm = modal_model(design)
    r = _rates(rates)
    sys = gyro_lti(mm, r)
    poles = np.asarray(control.poles(sys)) / (2 * np.pi)
    poles = poles[np.lexsort((poles.real, poles.imag))]
    sf = mechanical_scale_factor(mm, drive_amplitude)
    return {
        "states": list(sys.state_labels),
        "inputs": list(sys.input_labels),
        "outputs": list(sys.output_labels),
        "rates_rad_s": r.tolist(),
        "poles_hz": _pairs(poles),
        "natural_frequencies_hz": mm.natural_frequencies_hz.tolist(),
        "coupling": float(mm.g),
        "coupling_rigid": float(mm.g_rigid),
        "angular_gain": float(mm.angular_gain),
        "drive_amplitude_rad": float(drive_amplitude),
        "scale_factor_rad_per_rad_s": sf.amplitude,
        "scale_factor_in_phase_rad_per_rad_s": sf.in_phase,
        "mode_split_hz": mode_split_hz(mm),
        "bandwidth_hz": sense_bandwidth_hz(mm, drive_amplitude),
        "flat_band_hz": sense_flat_band_hz(mm, drive_amplitude),
    }


def bode_plots(model: Model, out_dir: str | Path, rates: Sequence[float] = (0.0, 0.0, 0.0),
               drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE) -> list[Path]:
    """Write PNG Bode plots of the drive and sense paths (:func:`control.bode_plot`, Agg canvas).

    Files: ``bode_drive.png`` (``torque_1 -> theta_1``), ``bode_sense_carrier.png``
    (``torque_3 -> theta_3`` at the carrier) and ``bode_sense_baseband.png`` (``rate_2 ->
    theta_3_I``, the demodulated rate response, with the mode split and the -3 dB bandwidth
    marked).

    Parameters
    ----------
    model : Design or ModalModel
    out_dir : str or Path
        Output directory (created).
    rates : sequence of 3 floats
        Die rate of the carrier-domain LTI model [rad/s].
    drive_amplitude : float
        Drive amplitude for the baseband rate response [rad].

    Returns
    -------
    list of Path
        The written files.
    """
    from .plots import new_figure, save_figure

    mm = modal_model(model)
    out = Path(out_dir)
    f = mm.natural_frequencies_hz
    split = mode_split_hz(mm)
    bw = sense_bandwidth_hz(mm, drive_amplitude)
    jobs = [
        ("bode_drive.png", drive_response(mm, rates=rates),
         f"Drive path torque_1 -> theta_1 (f_D = {f[0] / 1e3:.3f} kHz)", "rad/(N m)", [f[0]]),
        ("bode_sense_carrier.png", tilt_response(mm, rates=rates),
         f"Sense mode torque_3 -> theta_3 (f_T = {f[2] / 1e3:.3f} kHz)", "rad/(N m)",
         [f[0], f[2]]),
        ("bode_sense_baseband.png", sense_response(mm, drive_amplitude),
         f"Rate -> demodulated sense angle rate_2 -> theta_3_I (a = {drive_amplitude:g} rad): "
         f"split {split:.0f} Hz, -3 dB bandwidth {bw:.0f} Hz", "rad/(rad/s)", [split, bw]),
    ]
    paths = []
    for fname, resp, title, unit, marks in jobs:
        fig, axs = new_figure(2, 1, sharex=True)
        control.bode_plot(resp, ax=axs, Hz=True, dB=True, deg=True, display_margins=False,
                          magnitude_label=f"Magnitude [dB {unit}]")
        fig.suptitle(title, fontsize=10)
        for ax in axs[:, 0]:
            for fm in marks:
                ax.axvline(fm, color="0.6", ls=":", lw=0.8)
        paths.append(save_figure(fig, out / fname))
    return paths



# --------------------------------------------------------------------------- imperfect devices
#: the open-loop estimates of the sense electronics (fmu_src.electronics.SenseElectronics)
SENSE_ESTIMATES = ("rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est")


def drive_lock_frequency(model: Model, rates: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
    """Frequency at which the drive PLL locks: ``theta_1`` lags ``torque_1`` by 90 deg [Hz].

    The drive electronics hold the torque in phase with ``cos(phi)`` and lock the pickoff to
    ``theta_1 = a sin(phi)``; in steady state the NCO therefore runs where the phase of the
    carrier-domain response ``torque_1 -> theta_1`` of :func:`~reduced_order.statespace.gyro_lti`
    (all four coupled modes, the sense modes free) is -90 deg, i.e. ``Re H_11(j w) = 0``. For a
    coupled (imperfect) device this is the coupled drive resonance (the sense modes' reaction
    through the elastic coupling and, with a rate, the gyroscopic terms shift it); for the
    symmetric device at zero rate it is the drive natural frequency.

    Parameters
    ----------
    model : Design or ModalModel
    rates : sequence of 3 floats
        Constant die rate [rad/s].

    Returns
    -------
    float
        Lock frequency [Hz].
    """
    mm = modal_model(model)
    sys = gyro_lti(mm, _rates(rates))[["theta_1"], ["torque_1"]]
    re = lambda w: float(np.real(control.evalfr(sys, 1j * w)))  # noqa: E731
    w0 = 2.0 * np.pi * float(mm.coupled_frequencies_hz()[0])
    q = _q(mm, 0)
    half = w0 / (2.0 * q) if math.isfinite(q) else 1e-6 * w0  # half the half-power bandwidth
    lo, hi = w0 - half, w0 + half
    for _ in range(40):  # H_11 ~ 1/(K - M w^2 + j w C): Re > 0 below, < 0 above the resonance
        if re(lo) > 0.0 > re(hi):
            break
        lo, hi = w0 - 2.0 * (w0 - lo), w0 + 2.0 * (hi - w0)
    else:  # pragma: no cover - no drive resonance nearby
        raise RuntimeError("no -90 deg point of torque_1 -> theta_1 near the drive resonance")
    w = scipy.optimize.brentq(re, lo, hi, xtol=1e-12 * w0, rtol=4 * np.finfo(float).eps)
    return float(w / (2.0 * np.pi))


def sense_chain_outputs(model: Model, drive_amplitude: float, scale_factor: float,
                        rates: Sequence[float] = (0.0, 0.0, 0.0),
                        frequency_hz: float | None = None, mode: str = "open_loop",
                        rebalance_scale_factor: float | None = None) -> dict:
    """Steady outputs of the open-loop sense chain at a constant rate, from python-control.

    The drive runs at the PLL's lock frequency (:func:`drive_lock_frequency`, or
    ``frequency_hz``) with ``theta_1 = a sin(phi)``. With the complex gains
    ``H_k1 = control.evalfr(gyro_lti(model, rates), j w)`` from ``torque_1`` to ``theta_k``, the
    torque ``Re(U e^{j phi})``, ``U = -j a / H_11``, gives ``theta_1 = a sin(phi)`` and the
    steady phasors ``theta_k = Re(A_k e^{j phi})``, ``A_k = -j a H_k1 / H_11`` (k = 2, 3). The
    demodulator of :class:`fmu_src.electronics.SenseElectronics` (``LPF[2 theta cos phi]``,
    ``LPF[2 theta sin phi]``) returns in steady state

        theta_k_I = Re A_k   (in phase with the drive velocity: Coriolis),
        theta_k_Q = -Im A_k  (in phase with the drive displacement: quadrature),

    and the open-loop estimates are ``rate_2_est = theta_3_I / SF``, ``rate_3_est = -theta_2_I /
    SF``, ``quadrature_2_est = theta_3_Q / SF``, ``quadrature_3_est = -theta_2_Q / SF``.

    Force rebalance (``mode="force_rebalance"``): the integrators null the four demodulated
    channels, so in steady state ``theta_2 = theta_3 = 0`` at the carrier. The torques
    ``[U, T_2, T_3] = H(j w)^-1 [-j a, 0, 0]`` (``H``: the 3 x 3 gains from ``torque_1..3`` to
    ``theta_1..3``) give the rebalance channels ``u_jI = Re T_j``, ``u_jQ = -Im T_j``
    (``torque_j = u_jI cos phi + u_jQ sin phi``) and the estimates ``rate_2_est = -u_3I / k``,
    ``rate_3_est = u_2I / k``, ``quadrature_2_est = -u_3Q / k``, ``quadrature_3_est = u_2Q / k``
    with ``k = rebalance_scale_factor``; the PLL locks where ``U`` is real (the drive torque in
    phase with ``cos phi``).

    Parameters
    ----------
    model : Design or ModalModel
        E.g. :func:`reduced_order.imperfect.imperfect_modal_model` of an imperfect device.
    drive_amplitude : float
        Drive amplitude ``a`` [rad].
    scale_factor : float
        The electronics' calibration ``scale_factor`` [rad per rad/s].
    rates : sequence of 3 floats
        Constant die rate [rad/s].
    frequency_hz : float, optional
        Drive frequency [Hz] (default: the lock frequency at ``rates``).
    mode : {"open_loop", "force_rebalance"}
        Sense mode of the electronics.
    rebalance_scale_factor : float, optional
        ``k`` of the force-rebalance estimates [N m s/rad] (needed for force rebalance).

    Returns
    -------
    dict
        ``rates``; ``frequency_hz``; ``theta_2``, ``theta_3`` (complex phasors ``A_k`` [rad]);
        ``torque_1`` (``U`` [N m], complex); ``channels`` (``theta_2_I``, ``theta_2_Q``,
        ``theta_3_I``, ``theta_3_Q`` [rad]); ``outputs`` (:data:`SENSE_ESTIMATES` [rad/s]);
        with force rebalance also ``torques`` (``u_2I, u_2Q, u_3I, u_3Q`` [N m]).
    """
    if mode == "force_rebalance":
        return _rebalanced_outputs(model, drive_amplitude, rebalance_scale_factor, rates,
                                   frequency_hz)
    if mode != "open_loop":
        raise ValueError(f"mode must be 'open_loop' or 'force_rebalance', got {mode!r}")
    mm = modal_model(model)
    r = _rates(rates)
    a = float(drive_amplitude)
    if not (math.isfinite(a) and a > 0.0):
        raise ValueError(f"drive_amplitude must be a finite positive number [rad], got {a!r}")
    sf = float(scale_factor)
    if not (math.isfinite(sf) and sf != 0.0):
        raise ValueError(f"scale_factor must be a finite non-zero number, got {sf!r}")
    f = drive_lock_frequency(mm, r) if frequency_hz is None else float(frequency_hz)
    sys = gyro_lti(mm, r)[["theta_1", "theta_2", "theta_3"], ["torque_1"]]
    H = np.asarray(control.evalfr(sys, 2j * np.pi * f)).reshape(-1)
    U = -1j * a / H[0]
    A2, A3 = complex(U * H[1]), complex(U * H[2])
    ch = {"theta_2_I": A2.real, "theta_2_Q": -A2.imag, "theta_3_I": A3.real, "theta_3_Q": -A3.imag}
    out = {"rate_2_est": ch["theta_3_I"] / sf, "rate_3_est": -ch["theta_2_I"] / sf,
           "quadrature_2_est": ch["theta_3_Q"] / sf, "quadrature_3_est": -ch["theta_2_Q"] / sf}
    return {"rates": r.tolist(), "frequency_hz": f, "theta_2": A2, "theta_3": A3,
            "torque_1": complex(U), "channels": ch, "outputs": out}


def _rebalanced_outputs(model: Model, drive_amplitude: float, k: float | None,
                        rates: Sequence[float], frequency_hz: float | None) -> dict:
    """Force-rebalance branch of :func:`sense_chain_outputs`."""
    mm = modal_model(model)
    r = _rates(rates)
    a = float(drive_amplitude)
    if not (math.isfinite(a) and a > 0.0):
        raise ValueError(f"drive_amplitude must be a finite positive number [rad], got {a!r}")
    if k is None or not (math.isfinite(float(k)) and float(k) != 0.0):
        raise ValueError("force rebalance needs a finite non-zero rebalance_scale_factor, "
                         f"got {k!r}")
    k = float(k)
    sys = gyro_lti(mm, r)[["theta_1", "theta_2", "theta_3"], ["torque_1", "torque_2", "torque_3"]]

    def torques(w: float) -> np.ndarray:
        H = np.asarray(control.evalfr(sys, 1j * w))
        return np.linalg.solve(H, np.array([-1j * a, 0.0, 0.0]))

    if frequency_hz is None:
        w0 = 2.0 * np.pi * drive_lock_frequency(mm, r)  # open-loop lock: a close start
        q = _q(mm, 0)
        half = w0 / (2.0 * q) if math.isfinite(q) else 1e-6 * w0
        im = lambda w: float(np.imag(torques(w)[0]))  # noqa: E731
        lo, hi = w0 - half, w0 + half
        for _ in range(40):
            if im(lo) * im(hi) < 0.0:
                break
            lo, hi = w0 - 2.0 * (w0 - lo), w0 + 2.0 * (hi - w0)
        else:  # pragma: no cover
            raise RuntimeError("no force-rebalance lock frequency near the drive resonance")
        w = scipy.optimize.brentq(im, lo, hi, xtol=1e-12 * w0, rtol=4 * np.finfo(float).eps)
    else:
        w = 2.0 * np.pi * float(frequency_hz)
    U, T2, T3 = (complex(v) for v in torques(w))
    u = {"u_2I": T2.real, "u_2Q": -T2.imag, "u_3I": T3.real, "u_3Q": -T3.imag}
    out = {"rate_2_est": -u["u_3I"] / k, "rate_3_est": u["u_2I"] / k,
           "quadrature_2_est": -u["u_3Q"] / k, "quadrature_3_est": u["u_2Q"] / k}
    return {"rates": r.tolist(), "frequency_hz": float(w / (2.0 * np.pi)), "theta_2": 0j,
            "theta_3": 0j, "torque_1": U, "torques": u,
            "channels": {"theta_2_I": 0.0, "theta_2_Q": 0.0, "theta_3_I": 0.0, "theta_3_Q": 0.0},
            "outputs": out}


def imperfect_sense_prediction(model: Model, drive_amplitude: float = DEFAULT_DRIVE_AMPLITUDE,
                               scale_factor: float | None = None, rate_step: float = 1.0,
                               device=None, mode: str = "open_loop",
                               rebalance_scale_factor: float | None = None) -> dict:
    """python-control prediction of the open-loop sense outputs of an (imperfect) device.

    The closed-loop experiment (:mod:`system_examples.experiment`) holds zero rate, steps
    ``rate_2`` to ``W`` and then ``rate_3`` to ``W`` (``rate_2`` stays on). With
    :func:`sense_chain_outputs` at the three constant rates ``(0, 0, 0)``, ``(0, W, 0)``,
    ``(0, W, W)`` (the PLL re-locks at each, :func:`drive_lock_frequency`) this predicts

    * at zero rate: the quadrature outputs ``quadrature_2_est``, ``quadrature_3_est`` and the
      in-phase zero-rate outputs (bias) ``rate_2_est``, ``rate_3_est`` [rad/s];
    * per step (``"rate_2"``: (0,0,0) -> (0,W,0); ``"rate_3"``: (0,W,0) -> (0,W,W)), with the
      same definitions as :func:`system_examples.closed_loop.analyse`: ``scale_factor`` (change of
      the stepped axis' estimate / W), ``cross_axis_ratio`` (change of the other axis' estimate
      / W), ``quadrature_change`` (change of the stepped axis' quadrature estimate / W).

    The central derivative at zero rate (``+-W/1000``) is returned as ``small_signal`` (the
    steps differ from it only by the second-order gyroscopic terms). With ``device``
    (:class:`reduced_order.imperfect.ImperfectDevice`) the figures of
    :func:`reduced_order.imperfect.analyse` are returned alongside in ``imperfect_analyse``,
    mapped onto the same outputs (``imperfect.analyse`` numbers the channels by pickoff: its
    theta_2 channel measures ``rate_3``, its theta_3 channel ``rate_2``). Definitions differ:
    ``analyse`` normalises by the complex direct response of the same channel (``cross / direct``
    and ``Re(i r_q / S)``), the electronics by the single real calibration ``scale_factor``; so
    ``quadrature_<k>_est`` ~ ``analyse`` quadrature x ``Re S_k / SF`` and
    ``cross_axis_ratio`` ~ ``analyse`` cross-axis x (scale factor of the other axis).

    Parameters
    ----------
    model : Design or ModalModel
        The reduced-order model (e.g. :func:`reduced_order.imperfect.imperfect_modal_model`).
    drive_amplitude : float
        Drive amplitude setpoint ``a`` [rad].
    scale_factor : float, optional
        Calibration of the sense electronics [rad per rad/s]; default the in-phase mechanical
        scale factor the loop design uses (:func:`~reduced_order.baseband.coriolis_response`).
    rate_step : float
        W [rad/s].
    device : ImperfectDevice, optional
        Adds the :func:`reduced_order.imperfect.analyse` comparison.
    mode : {"open_loop", "force_rebalance"}
        Sense mode (:func:`sense_chain_outputs`).
    rebalance_scale_factor : float, optional
        Force rebalance: ``k`` of the estimates [N m s/rad]; default ``g a w`` at the lock
        frequency (as :func:`reduced_order.loops.design_force_rebalance`, at the natural drive
        frequency).

    Returns
    -------
    dict
        ``mode``, ``scale_factor`` (the calibration used), ``rebalance_scale_factor``,
        ``drive_amplitude``, ``rate_step``,
        ``lock_frequency_hz`` (zero rate), ``zero_rate`` (:data:`SENSE_ESTIMATES` [rad/s]),
        ``channels_zero_rate`` [rad], ``axes`` (``"rate_2"``, ``"rate_3"``: ``scale_factor``,
        ``cross_axis_ratio``, ``quadrature_change``, ``lock_frequency_hz`` after the step),
        ``small_signal`` (the same per axis from the derivative), ``states`` (the outputs at each
        rate) and optionally ``imperfect_analyse``.
    """
    mm = modal_model(model)
    a = float(drive_amplitude)
    sf = float(np.real(coriolis_response(mm, a))) if scale_factor is None else float(scale_factor)
    W = float(rate_step)
    if not (math.isfinite(W) and W != 0.0):
        raise ValueError(f"rate_step must be a finite non-zero rate [rad/s], got {W!r}")
    if mode == "force_rebalance" and rebalance_scale_factor is None:
        rebalance_scale_factor = mm.g * a * 2.0 * np.pi * float(mm.natural_frequencies_hz[0])
    out_at = lambda rates: sense_chain_outputs(  # noqa: E731
        mm, a, sf, rates, mode=mode, rebalance_scale_factor=rebalance_scale_factor)
    s0, s2, s23 = out_at((0.0, 0.0, 0.0)), out_at((0.0, W, 0.0)), out_at((0.0, W, W))

    def step_figures(before: dict, after: dict, axis: int, size: float) -> dict:
        own, other = f"rate_{axis}_est", f"rate_{5 - axis}_est"
        quad = f"quadrature_{axis}_est"
        d = {k: after["outputs"][k] - before["outputs"][k] for k in SENSE_ESTIMATES}
        return {"scale_factor": d[own] / size, "cross_axis_ratio": d[other] / size,
                "quadrature_change": d[quad] / size, "lock_frequency_hz": after["frequency_hz"]}

    axes = {"rate_2": step_figures(s0, s2, 2, W), "rate_3": step_figures(s2, s23, 3, W)}
    dw = 1e-3 * W
    small = {}
    for axis, vec in ((2, (0.0, 1.0, 0.0)), (3, (0.0, 0.0, 1.0))):
        plus = out_at(tuple(dw * v for v in vec))
        minus = out_at(tuple(-dw * v for v in vec))
        small[f"rate_{axis}"] = step_figures(minus, plus, axis, 2.0 * dw)
        small[f"rate_{axis}"].pop("lock_frequency_hz")
    res = {"mode": mode, "scale_factor": sf, "rebalance_scale_factor": rebalance_scale_factor,
           "drive_amplitude": a, "rate_step": W,
           "lock_frequency_hz": s0["frequency_hz"], "zero_rate": dict(s0["outputs"]),
           "channels_zero_rate": dict(s0["channels"]), "axes": axes, "small_signal": small,
           "states": {"zero": s0["outputs"], "rate_2": s2["outputs"], "rate_2_3": s23["outputs"]}}
    if device is not None:
        from .coupled import analyse as imperfect_analyse

        an = imperfect_analyse(device)
        q2ch, q3ch = an.quadrature_rate  # theta_2 channel (rate_3), theta_3 channel (rate_2)
        c2ch, c3ch = an.cross_axis
        z2ch, z3ch = an.zero_rate_output
        res["imperfect_analyse"] = {
            "drive_hz": an.drive_hz, "tilt_split_hz": an.tilt_split_hz,
            "tilt_axis_deg": an.tilt_axis_deg,
            "quadrature_rad_s": {"quadrature_2_est": q3ch, "quadrature_3_est": q2ch},
            "zero_rate_output_rad_s": {"rate_2_est": z3ch, "rate_3_est": z2ch},
            # cross_axis of the channel that reads the *other* axis' step
            "cross_axis": {"rate_2": c2ch, "rate_3": c3ch},
        }
    return res
