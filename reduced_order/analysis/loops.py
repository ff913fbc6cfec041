"""Loop designs of the drive and sense electronics with python-control.

Every loop is designed on an averaged (envelope / baseband) model of the carrier-modulated
plant, with the demodulator low-pass filter and the co-simulation delay in the loop, and is
returned as a :class:`LoopDesign`: gains, loop transfer function, margins
(:func:`control.stability_margins` on a dense frequency response) and predictions that the
closed-loop co-simulation checks (:mod:`system_examples.closed_loop`).

Models
------
* **AGC** (drive amplitude): the averaged drive envelope ``torque_1_I -> theta_1_Q``
  (:func:`drive_envelope`: locked at the drive natural frequency the response
  ``theta_1 = a sin(phi)`` is all in the Q channel), the first-order lag ``K / (tau s + 1)``,
  ``tau = 2 Q_D / w_D``, that is the dominant part of the exact baseband model
  :func:`~reduced_order.models.baseband.drive_baseband`. PI controller with its zero on the envelope
  pole (``ki/kp = 1/tau``), so the loop is ``~ w_c / s`` below the filter: a well-damped
  first-order-like response whose 1 % settling time (:func:`control.step_info`) is the
  prediction.
* **PLL**: linearised about lock, the phase of the drive response relative to the NCO obeys
  ``e' = (w_r - w_nco) - e / tau`` (the drive envelope's complex pole at
  ``-1/tau + j(w_r - w_nco)``), i.e. ``P(s) = tau / (tau s + 1)`` [rad per rad/s] from NCO
  detuning to phase error; with the demodulator filter, the delay and a PI loop filter
  ``kp + ki/s`` acting on the NCO frequency.
* **Sense low-pass**: Butterworth (:func:`scipy.signal.butter`, analog); the open-loop sense path
  is the exact baseband model :func:`~reduced_order.models.baseband.sense_baseband`
  ``rate_2 -> theta_3_I``, the filter and the calibration ``1 / Re S``; its bandwidth is the
  open-loop prediction.
* **Force rebalance**: :func:`~reduced_order.models.baseband.sense_baseband` with the rebalance
  torques as inputs, the filter on each of the four channels (theta_2_I/Q, theta_3_I/Q), an integral
  (default) or PI controller per channel and the delay; margins with the loop broken at
  ``torque_3_I`` (all other loops closed); the bandwidth of ``rate_2 -> rate_2_est`` is the
  prediction.

Bandwidths are :func:`~reduced_order.analysis.responses.bandwidth_hz`: the first frequency at
which ``|T / T(0)|`` leaves +-3 dB. With the default designs none of these paths rises 3 dB
above its DC gain (the filtered open-loop path is 24 dB below its DC gain at the split peak; the
closed loops have 60 deg of phase margin or more), so each is also the first frequency 3 dB
below DC, :func:`control.bandwidth`.

Operating point: with the tethers' stretching (:func:`design_electronics` with
``nonlinearity``) every loop is designed on the mechanics at the operating point of the setpoint
(:func:`~reduced_order.models.operating_point.operating_model`: the drive at ``f_D(a)``, tilt and
bounce with their mean stiffening), the sense paths also with the ``2 f_D`` tilt stiffness
modulation (:func:`~reduced_order.models.operating_point.modulation_feedback`, a static feedback of
the demodulated tilt onto the baseband tilt torques), and the calibration is the operating
point's (:func:`~reduced_order.models.operating_point.operating_point`: ``scale_factor``,
``g a w_D(a)``, ``f_center = f_D(a)``).

Delay: the electronics see the plant outputs of the same communication point and their outputs
are held by the plant over the next step; with the carrier timing compensated in the
electronics (:mod:`reduced_order.models.electronics`) the envelope is delayed by about one step
``h``, included
as a first-order Padé approximant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
import scipy.signal

from ..constants import DRIVE_AMPLITUDE
from ..models.baseband import coriolis_response, drive_baseband, sense_baseband
from ..models.geometric_nonlinearity import GeometricNonlinearity
from ..models.modal_model import ModalModel
from ..models.operating_point import (
    ENVELOPE_CHANNELS,
    OperatingPoint,
    modulation_feedback,
    operating_model,
    operating_point,
)
from .responses import bandwidth_hz

__all__ = [
    "LoopDesign", "FilterDesign", "ElectronicsDesign",
    "butterworth_filter", "pade_delay", "margins", "drive_envelope",
    "design_agc", "design_pll", "design_sense_filter", "design_force_rebalance",
    "design_quadrature_control",
    "CARRIER_TO_CUTOFF", "design_electronics",
]

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- building blocks
def butterworth_filter(order: int, cutoff_hz: float) -> control.StateSpace:
    """Analog Butterworth low-pass of unit DC gain, ``-3 dB`` at ``cutoff_hz`` [Hz].

    The poles are those of :func:`scipy.signal.butter` (``analog=True``); the filter is returned
    as a state space cascade of first/second-order sections (well scaled, unlike the
    transfer-function coefficients ``w^n``).

    Parameters
    ----------
    order : int
        Filter order [1].
    cutoff_hz : float
        -3 dB frequency [Hz].
    """
    n = int(order)
    _, p, _ = scipy.signal.butter(n, TWO_PI * cutoff_hz, analog=True, output="zpk")
    w = TWO_PI * cutoff_hz
    sys = control.ss([], [], [], [[1.0]])
    for pole in p:
        if pole.imag > 1e-9 * w:  # one section per conjugate pair
            a1, a0 = -2.0 * pole.real, abs(pole) ** 2
            sec = control.ss([[0.0, w], [-a0 / w, -a1]], [[0.0], [a0 / w]], [[1.0, 0.0]], [[0.0]])
        elif abs(pole.imag) <= 1e-9 * w:
            sec = control.ss([[pole.real]], [[-pole.real]], [[1.0]], [[0.0]])
        else:
            continue
        sys = control.series(sys, sec)
    return sys


def pade_delay(delay: float) -> control.StateSpace:
    """First-order Padé approximant of ``exp(-s delay)`` (unity if ``delay == 0``).

    Parameters
    ----------
    delay : float
        Pure delay [s].
    """
    if delay <= 0.0:
        return control.ss([], [], [], [[1.0]])
    return control.ss([[-2.0 / delay]], [[1.0]], [[4.0 / delay]], [[-1.0]])


def _freq_grid(lo_hz: float = 0.1, hi_hz: float = 2e6, n: int = 3000) -> np.ndarray:
    return TWO_PI * np.logspace(math.log10(lo_hz), math.log10(hi_hz), n)


def margins(loop: control.LTI, omega: np.ndarray | None = None) -> dict[str, float]:
    """Gain and phase margins of a loop transfer function (negative feedback ``1 + L``).

    Computed by :func:`control.stability_margins` on a dense frequency response (robust for the
    stiff, high-order loops here, where the polynomial method loses accuracy).

    Parameters
    ----------
    loop : control.LTI
        Loop transfer function ``L``.
    omega : ndarray, optional
        Frequency grid [rad/s] (default: 3000 points, 0.1 Hz to 2 MHz).

    Returns
    -------
    dict
        ``gain_margin`` [1] (``inf`` if the phase never crosses -180 deg), ``gain_margin_db``,
        ``phase_margin_deg``, ``stability_margin`` (min ``|1 + L|``), ``crossover_hz`` (gain
        crossover), ``phase_crossover_hz``.
    """
    w = _freq_grid() if omega is None else omega
    resp = control.frequency_response(loop, w)
    H = np.asarray(resp.complex).reshape(-1)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(control.frd(H, w))
    sm = float(np.min(np.abs(1.0 + H)))
    gm = float(gm)
    return {
        "gain_margin": gm,
        "gain_margin_db": float(20 * math.log10(gm)) if math.isfinite(gm) and gm > 0 else math.inf,
        "phase_margin_deg": float(pm),
        "stability_margin": sm,
        "crossover_hz": float(wgc) / TWO_PI if math.isfinite(float(wgc)) else math.nan,
        "phase_crossover_hz": float(wpc) / TWO_PI if math.isfinite(float(wpc)) else math.nan,
    }


def _gain_at(sys: control.LTI, omega: float) -> complex:
    return complex(np.asarray(control.frequency_response(sys, [omega]).complex).reshape(-1)[0])


def _spring_sign(plant: control.LTI) -> float:
    """The sign of a baseband tilt plant's static gain: +1 with the tilt above the drive, -1
    below it (the tilt is then driven above its resonance, so its response is inverted). The
    sense loops' gains carry it to stay negative feedback."""
    return 1.0 if np.real(_gain_at(plant, 0.0)) >= 0.0 else -1.0


def _require_stable(closed_loop: control.LTI, loop: str, crossover_hz: float,
                    model: ModalModel) -> None:
    """ValueError if a sense loop's closed loop is unstable, naming the device's mode split."""
    if not _is_stable(closed_loop):
        f = model.natural_frequencies_hz
        raise ValueError(f"the {loop} loop of crossover {crossover_hz:g} Hz is unstable for this "
                         f"device (mode split {f[1] - f[0]:.4g} Hz): a split this close to the "
                         "crossover needs a lower crossover")


def _settling_time(sys: control.LTI, t_end: float, threshold: float = 0.01,
                   n: int = 20001) -> tuple[float, dict]:
    """1 % settling time via :func:`control.step_info` on a fine grid, and the step info."""
    T = np.linspace(0.0, t_end, n)
    info = control.step_info(sys, timepts=T, SettlingTimeThreshold=threshold)
    return float(info["SettlingTime"]), info


def _is_stable(sys: control.LTI) -> bool:
    return bool(np.all(np.real(control.poles(sys)) < 0.0))


@dataclass
class LoopDesign:
    """One designed loop.

    Attributes
    ----------
    name : str
    gains : dict
        Controller gains (SI; see the design function).
    plant : control.LTI
        The averaged plant the design uses.
    controller : control.LTI
        The loop filter.
    loop : control.LTI
        Loop transfer function ``L`` (closed loop ``L / (1 + L)``), with filter and delay.
    closed_loop : control.LTI
        The closed-loop map whose prediction is checked (see ``predictions``).
    margins : dict
        :func:`margins` of ``loop``.
    predictions : dict
        Figures the closed-loop simulation is compared against (SI units).
    parameters : dict
        Design inputs (crossover, filter, delay, ...).
    """

    name: str
    gains: dict[str, float]
    plant: control.LTI
    controller: control.LTI
    loop: control.LTI
    closed_loop: control.LTI
    margins: dict[str, float]
    predictions: dict[str, float]
    parameters: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (gains, margins, predictions, design inputs)."""
        return {"name": self.name, "gains": dict(self.gains), "margins": dict(self.margins),
                "predictions": dict(self.predictions), "parameters": dict(self.parameters),
                "closed_loop_stable": _is_stable(self.closed_loop)}


@dataclass
class FilterDesign:
    """The sense demodulator low-pass and the open-loop sense paths it defines.

    Attributes
    ----------
    order, cutoff_hz : int, float
        Butterworth order and -3 dB frequency [Hz].
    filter : control.StateSpace
    path : control.StateSpace
        ``rate_2 -> rate_2_est`` (open loop, calibrated).
    paths : dict
        ``{"rate_2": path, "rate_3": rate_3 -> rate_3_est}``.
    predictions : dict
        See :func:`design_sense_filter`.
    axes : dict
        Per axis ``{"scale_factor", "bandwidth_hz", "settling_time_s"}``.
    """

    order: int
    cutoff_hz: float
    filter: control.StateSpace
    path: control.LTI
    predictions: dict[str, float]
    paths: dict[str, control.LTI] = field(default_factory=dict)
    axes: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (filter, predictions, per-axis predictions)."""
        return {"name": "sense_lpf", "order": self.order, "cutoff_hz": self.cutoff_hz,
                "predictions": dict(self.predictions),
                "axes": {k: dict(v) for k, v in self.axes.items()}}


def _axis_predictions(path: control.LTI, t_end: float) -> dict[str, float]:
    dc = float(np.real(_gain_at(path, 0.0)))
    ts, _ = _settling_time(path * (1.0 / dc), t_end)
    return {"scale_factor": dc, "bandwidth_hz": bandwidth_hz(path), "settling_time_s": ts}


def _scale_pi(plant_f: control.LTI, crossover_hz: float, zero_hz: float) -> tuple[float, float]:
    """PI ``k (1 + w_z / s)`` whose loop ``C * plant_f`` has unit gain at ``crossover_hz``."""
    wc = TWO_PI * crossover_hz
    wz = TWO_PI * zero_hz
    g = abs(_gain_at(plant_f, wc)) * abs(1.0 + wz / (1j * wc))
    k = 1.0 / g
    return k, k * wz


# --------------------------------------------------------------------------- drive loops
def _drive_common(model: ModalModel, lpf_order: int, lpf_cutoff_hz: float, step: float | None):
    h = model.communication_step() if step is None else float(step)
    F = butterworth_filter(lpf_order, lpf_cutoff_hz)
    D = pade_delay(h)
    tau = 2.0 * model.mass[0] / model.damping[0]  # drive envelope time constant 2 Q / w_D
    return h, F, D, tau


def drive_envelope(model: ModalModel) -> control.StateSpace:
    """Averaged drive envelope ``torque_1_I -> theta_1_Q``: ``K / (tau s + 1)``.

    The dominant-pole part of the exact drive baseband model
    (:func:`~reduced_order.models.baseband.drive_baseband` at the drive natural frequency): its
    DC gain ``K = 1 / (w_D C_D)`` [rad/(N m)] and its slow pole ``-1/tau``
    (``tau = 2 M_D / C_D``). The
    baseband model's other pole pair, the image at ``-j 2 w_D``, only produces ``2 w_D`` terms
    in the unfiltered envelope that the demodulator removes; it is left out so that the
    predicted amplitude transient is the one a demodulator (or the true envelope) shows.

    Parameters
    ----------
    model : ModalModel
        The device.
    """
    exact = control.ss(drive_baseband(model)[["theta_1_Q"], ["torque_1_I"]])
    K = float(np.real(_gain_at(exact, 0.0)))
    slow = max(np.real(control.poles(exact)))
    tau = -1.0 / float(slow)
    return control.ss([[-1.0 / tau]], [[K / tau]], [[1.0]], [[0.0]], inputs=["torque_1_I"],
                      outputs=["theta_1_Q"], name="drive_envelope")


def design_agc(model: ModalModel, amplitude: float = DRIVE_AMPLITUDE, crossover_hz: float = 150.0,
               lpf_order: int = 4, lpf_cutoff_hz: float = 2500.0, step: float | None = None,
               torque_headroom: float = 100.0) -> LoopDesign:
    """AGC: PI on the demodulated drive amplitude, designed on the exact drive baseband model.

    Parameters
    ----------
    model : ModalModel
    amplitude : float
        Drive amplitude setpoint [rad].
    crossover_hz : float
        Target loop crossover [Hz].
    lpf_order, lpf_cutoff_hz : int, float
        Drive demodulator low-pass (Butterworth).
    step : float, optional
        Communication step [s] (default
        :meth:`~reduced_order.models.modal_model.ModalModel.communication_step`), the loop
        delay.
    torque_headroom : float
        ``torque_limit`` = this times the steady drive torque at the setpoint.

    Returns
    -------
    LoopDesign
        gains ``agc_kp`` [N m/rad], ``agc_ki`` [N m/(rad s)], ``torque_limit`` [N m];
        predictions ``settling_time_s`` (1 % band of the true drive amplitude after a setpoint
        step from rest, :func:`control.step_info`), ``overshoot_percent``,
        ``steady_torque`` [N m], ``initial_torque`` [N m], ``closed_loop_bandwidth_hz``.
    """
    h, F, D, tau = _drive_common(model, lpf_order, lpf_cutoff_hz, step)
    P = drive_envelope(model)
    k, ki = _scale_pi(P * F * D, crossover_hz, 1.0 / (TWO_PI * tau))
    C = control.ss([[0.0]], [[ki]], [[1.0]], [[k]])
    L = C * P * F * D
    # setpoint -> true amplitude (the plant output, before the demodulator filter)
    T_true = control.feedback(C * P, F * D)
    t_end = 20.0 / (TWO_PI * crossover_hz)
    ts, info = _settling_time(T_true, t_end)
    steady_torque = amplitude / float(np.real(_gain_at(P, 0.0)))
    gains = {"agc_kp": k, "agc_ki": ki, "torque_limit": torque_headroom * steady_torque}
    preds = {
        "settling_time_s": ts,
        "overshoot_percent": float(info["Overshoot"]),
        "rise_time_s": float(info["RiseTime"]),
        "steady_torque": steady_torque,
        "initial_torque": k * amplitude,
        "closed_loop_bandwidth_hz": bandwidth_hz(T_true),
        "envelope_time_constant_s": tau,
    }
    params = {"amplitude_setpoint": amplitude, "crossover_hz": crossover_hz,
              "lpf_order": lpf_order, "lpf_cutoff_hz": lpf_cutoff_hz, "step_s": h,
              "torque_headroom": torque_headroom}
    return LoopDesign("agc", gains, P, C, L, T_true, margins(L), preds, params)


def design_pll(model: ModalModel, crossover_hz: float = 300.0, zero_ratio: float = 0.2,
               lpf_order: int = 4, lpf_cutoff_hz: float = 2500.0, step: float | None = None
               ) -> LoopDesign:
    """PLL: PI loop filter on the NCO frequency, designed on the linearised phase model.

    Parameters
    ----------
    model : ModalModel
    crossover_hz : float
        Target loop crossover [Hz].
    zero_ratio : float
        PI zero as a fraction of the crossover.
    lpf_order, lpf_cutoff_hz, step
        As :func:`design_agc`.

    Returns
    -------
    LoopDesign
        gains ``pll_kp`` [1/s], ``pll_ki`` [1/s2]; closed loop: resonance frequency -> NCO
        frequency; predictions ``closed_loop_bandwidth_hz``, ``lock_time_s`` (NCO frequency
        within 1 % of an initial detuning, :func:`control.step_info`), ``static_phase_error``
        (0: type-1 loop).
    """
    h, F, D, tau = _drive_common(model, lpf_order, lpf_cutoff_hz, step)
    P = control.ss([[-1.0 / tau]], [[1.0]], [[1.0]], [[0.0]])
    k, ki = _scale_pi(P * F * D, crossover_hz, zero_ratio * crossover_hz)
    C = control.ss([[0.0]], [[ki]], [[1.0]], [[k]])
    L = C * P * F * D
    T = control.feedback(L, 1)  # w_r -> w_nco (unity: the NCO follows the resonance)
    ts, _ = _settling_time(T, 40.0 / (TWO_PI * zero_ratio * crossover_hz))
    preds = {"closed_loop_bandwidth_hz": bandwidth_hz(T), "lock_time_s": ts,
             "static_phase_error": 0.0, "envelope_time_constant_s": tau}
    params = {"crossover_hz": crossover_hz, "zero_ratio": zero_ratio, "lpf_order": lpf_order,
              "lpf_cutoff_hz": lpf_cutoff_hz, "step_s": h}
    return LoopDesign("pll", {"pll_kp": k, "pll_ki": ki}, P, C, L, T, margins(L), preds, params)


# --------------------------------------------------------------------------- sense
def _tilt_split_hz(model: ModalModel) -> float:
    f = model.natural_frequencies_hz
    return float(f[1] - f[0])


def _sense_baseband(model: ModalModel, amplitude: float, modulation: np.ndarray | None,
                    with_torque: bool = False) -> control.StateSpace:
    """:func:`~reduced_order.models.baseband.sense_baseband`, with the ``2 f_D`` tilt stiffness
    modulation closed around it when given (``modulation``:
    :func:`~reduced_order.models.operating_point.modulation_feedback`, the tilt rows and
    columns; a static feedback of ``theta_j_I, theta_j_Q`` onto ``torque_j_I, torque_j_Q``)."""
    sb = sense_baseband(model, amplitude, with_torque=True)
    if modulation is not None:
        tilt = [(j, c) for j in (1, 2) for c in "IQ"]
        keys = [ENVELOPE_CHANNELS.index(ch) for ch in tilt]
        ins = [sb.input_labels.index(f"torque_{j + 1}_{c}") for j, c in tilt]
        outs = [sb.output_labels.index(f"theta_{j + 1}_{c}") for j, c in tilt]
        if np.any(sb.D[np.ix_(outs, ins)]):
            raise ValueError("the sense baseband has a direct torque-to-tilt term")
        fb = np.asarray(sb.B)[:, ins] @ modulation[np.ix_(keys, keys)] @ np.asarray(sb.C)[outs]
        sb = control.ss(sb.A + fb, sb.B, sb.C, sb.D, inputs=sb.input_labels,
                        outputs=sb.output_labels, states=sb.state_labels, name=sb.name)
    return sb if with_torque else sb[:, ["rate_2", "rate_3"]]


def design_sense_filter(model: ModalModel, amplitude: float = DRIVE_AMPLITUDE, order: int = 4,
                        cutoff_hz: float = 250.0, *, point: OperatingPoint | None = None,
                        modulation: np.ndarray | None = None) -> FilterDesign:
    """Sense demodulator low-pass and the open-loop (calibrated) sense path.

    Parameters
    ----------
    model : ModalModel
        The device (at its operating point with ``point``).
    amplitude : float
        Drive amplitude [rad].
    order : int
        Order of the Butterworth demodulator filters [1].
    cutoff_hz : float
        Their -3 dB frequency [Hz].
    point : OperatingPoint, optional
        The operating point with the tethers' stretching: its ``scale_factor`` is the
        calibration ``Re S`` (the mechanical scale factor).
    modulation : ndarray, optional
        The ``2 f_D`` stiffness modulation at baseband
        (:func:`~reduced_order.models.operating_point.modulation_feedback`) in the sense path.

    Returns
    -------
    FilterDesign
        ``path``: ``rate_2 -> rate_2_est`` = baseband ``rate_2 -> theta_3_I``, the filter and
        ``1 / Re S``; predictions ``bandwidth_hz`` (:func:`.responses.bandwidth_hz`),
        ``scale_factor`` (DC gain of ``path``, 1 when calibrated), ``mechanical_scale_factor``
        (``Re S`` [rad per rad/s]), ``attenuation_2f_db`` (at twice the drive frequency, the
        demodulation ripple), ``attenuation_split_db`` and ``split_peak_gain`` (the filtered
        path's gain at the mode split, where the baseband tilt response peaks), ``settling_time_s``.
    """
    F = butterworth_filter(order, cutoff_hz)
    sb = _sense_baseband(model, amplitude, modulation)
    if point is None:
        S = coriolis_response(model, amplitude)
    else:  # the in-phase part of the operating point; its quadrature from the sense path
        S = complex(point.scale_factor,
                    -float(np.real(_gain_at(sb[["theta_3_Q"], ["rate_2"]], 0.0))))
    paths = {
        "rate_2": control.ss(control.series(control.ss(sb[["theta_3_I"], ["rate_2"]]), F))
        * (1.0 / S.real),
        "rate_3": control.ss(control.series(control.ss(sb[["theta_2_I"], ["rate_3"]]), F))
        * (-1.0 / S.real),
    }
    t_end = 30.0 / (TWO_PI * cutoff_hz)
    axes = {k: _axis_predictions(p, t_end) for k, p in paths.items()}
    path = paths["rate_2"]
    f2 = 2.0 * float(model.natural_frequencies_hz[0])
    fs = _tilt_split_hz(model)
    preds = {
        "bandwidth_hz": axes["rate_2"]["bandwidth_hz"],
        "filter_bandwidth_hz": float(cutoff_hz),
        "scale_factor": axes["rate_2"]["scale_factor"],
        "mechanical_scale_factor": S.real,
        "mechanical_quadrature": -S.imag,
        "attenuation_2f_db": float(20 * math.log10(abs(_gain_at(F, TWO_PI * f2)))),
        "attenuation_split_db": float(20 * math.log10(abs(_gain_at(F, TWO_PI * fs)))),
        "split_peak_gain": abs(_gain_at(path, TWO_PI * fs)) / abs(axes["rate_2"]["scale_factor"]),
        "settling_time_s": axes["rate_2"]["settling_time_s"],
    }
    return FilterDesign(order, float(cutoff_hz), F, path, preds, paths, axes)


def _fr_blocks(model: ModalModel, amplitude: float, F: control.StateSpace, h: float,
               kp: float, ki: float, open_at: str | None = None,
               chans: tuple[str, ...] = ("2_I", "2_Q", "3_I", "3_Q"),
               modulation: np.ndarray | None = None):
    """Force-rebalance interconnection blocks of the channels ``chans`` (the others have no
    torque); ``open_at`` names a channel (``"3_I"``) whose controller output is renamed
    ``c_<ch>`` and whose torque input becomes external ``u_<ch>``."""
    sb = _sense_baseband(model, amplitude, modulation, with_torque=True)
    Fs = control.ss(F)
    Ds = control.ss(pade_delay(h))
    C = control.ss([[0.0]], [[ki]], [[1.0]], [[kp]])
    Cs = C
    blocks = [sb]
    for ch in chans:
        blocks.append(control.ss(Fs.A, Fs.B, Fs.C, Fs.D, inputs=[f"theta_{ch}"],
                                 outputs=[f"m_{ch}"], name=f"F{ch}"))
        cout = f"c_{ch}" if ch == open_at else f"u_{ch}"
        blocks.append(control.ss(Cs.A, Cs.B, -Cs.C, -Cs.D, inputs=[f"m_{ch}"], outputs=[cout],
                                 name=f"K{ch}"))
        blocks.append(control.ss(Ds.A, Ds.B, Ds.C, Ds.D, inputs=[f"u_{ch}"],
                                 outputs=[f"torque_{ch}"], name=f"D{ch}"))
    return blocks, C


def design_force_rebalance(model: ModalModel, amplitude: float = DRIVE_AMPLITUDE,
                           crossover_hz: float = 40.0, zero_ratio: float = 0.0,
                           lpf_order: int = 4, lpf_cutoff_hz: float = 250.0,
                           step: float | None = None, rate_range: float = 10.0, *,
                           modulation: np.ndarray | None = None) -> LoopDesign:
    """Force rebalance: per-channel integral (or PI) control nulling the demodulated tilt.

    Parameters
    ----------
    model : ModalModel
    amplitude : float
        Drive amplitude [rad] (the Coriolis torque is ``g a w W``).
    crossover_hz : float
        Target crossover of each channel loop [Hz].
    zero_ratio : float
        PI zero as a fraction of the crossover; 0 (default) gives a pure integral controller.
        The baseband tilt plant is flat (a spring) below the mode split, so an integrator alone
        makes a type-1 loop with about -90 deg at crossover; a PI zero below the crossover
        would keep the loop gain flat up to the filter's phase crossover and cost gain margin.
    lpf_order, lpf_cutoff_hz : int, float
        The sense demodulator filter (in the loop).
    step : float, optional
        Communication step (loop delay) [s].
    rate_range : float
        Largest rate to rebalance [rad/s]; ``torque_limit = 1.5 g a w rate_range``.
    modulation : ndarray, optional
        The ``2 f_D`` stiffness modulation at baseband (:func:`design_sense_filter`).

    Returns
    -------
    LoopDesign
        gains ``fr_kp`` [N m/rad], ``fr_ki`` [N m/(rad s)], ``torque_limit`` [N m],
        ``rebalance_scale_factor`` [N m s/rad]; loop broken at ``torque_3_I`` with the other
        three channel loops closed; closed loop ``rate_2 -> rate_2_est``; predictions
        ``bandwidth_hz``, ``scale_factor`` (DC gain, 1), ``settling_time_s``.
    """
    h = model.communication_step() if step is None else float(step)
    F = butterworth_filter(lpf_order, lpf_cutoff_hz)
    w_d = TWO_PI * float(model.natural_frequencies_hz[0])
    k_fr = model.coriolis_gain(amplitude, w_d)
    # scale on the direct channel theta_3_I <- torque_3_I
    sb = _sense_baseband(model, amplitude, modulation, with_torque=True)
    P33 = control.ss(sb[["theta_3_I"], ["torque_3_I"]])
    wz = zero_ratio * crossover_hz
    if wz > 0:
        k, ki = _scale_pi(P33 * F * pade_delay(h), crossover_hz, wz)
    else:
        wc = TWO_PI * crossover_hz
        ki = wc / abs(_gain_at(P33 * F * pade_delay(h), wc))
        k = 0.0
    sign = _spring_sign(P33)
    k, ki = sign * k, sign * ki
    for _ in range(3):  # refine the gain on the true broken loop (other channels closed)
        blocks, C = _fr_blocks(model, amplitude, F, h, k, ki, open_at="3_I",
                               modulation=modulation)
        G = control.interconnect(blocks, inputs=["u_3_I"], outputs=["c_3_I"], check_unused=False)
        L = -control.ss(G)
        g = abs(_gain_at(L, TWO_PI * crossover_hz))
        k, ki = k / g, ki / g
    blocks, C = _fr_blocks(model, amplitude, F, h, k, ki, open_at="3_I", modulation=modulation)
    L = -control.ss(control.interconnect(blocks, inputs=["u_3_I"], outputs=["c_3_I"],
                                         check_unused=False))
    blocks, C = _fr_blocks(model, amplitude, F, h, k, ki, modulation=modulation)
    est = control.ss([], [], [], [[-1.0 / k_fr, 0.0], [0.0, 1.0 / k_fr]],
                     inputs=["u_3_I", "u_2_I"], outputs=["rate_2_est", "rate_3_est"], name="est")
    cl = control.ss(control.interconnect(blocks + [est], inputs=["rate_2", "rate_3"],
                                         outputs=["rate_2_est", "rate_3_est"]))
    _require_stable(cl, "force-rebalance", crossover_hz, model)
    T22 = cl[["rate_2_est"], ["rate_2"]]
    t_end = 30.0 / (TWO_PI * crossover_hz)
    axes = {"rate_2": _axis_predictions(T22, t_end),
            "rate_3": _axis_predictions(cl[["rate_3_est"], ["rate_3"]], t_end)}
    axes["rate_2"]["cross_axis_dc"] = float(np.real(_gain_at(cl[["rate_3_est"], ["rate_2"]], 0.0)))
    axes["rate_3"]["cross_axis_dc"] = float(np.real(_gain_at(cl[["rate_2_est"], ["rate_3"]], 0.0)))
    gains = {"fr_kp": k, "fr_ki": ki, "torque_limit": 1.5 * k_fr * rate_range,
             "rebalance_scale_factor": k_fr}
    preds = {"bandwidth_hz": axes["rate_2"]["bandwidth_hz"],
             "scale_factor": axes["rate_2"]["scale_factor"],
             "settling_time_s": axes["rate_2"]["settling_time_s"],
             "closed_loop_stable": float(_is_stable(cl))}
    params = {"amplitude": amplitude, "crossover_hz": crossover_hz, "zero_ratio": zero_ratio,
              "lpf_order": lpf_order, "lpf_cutoff_hz": lpf_cutoff_hz, "step_s": h,
              "rate_range": rate_range}
    design = LoopDesign("force_rebalance", gains, P33, C, L, T22, margins(L), preds, params)
    design.full_closed_loop = cl  # type: ignore[attr-defined]
    design.axes = axes  # type: ignore[attr-defined]
    return design


QUADRATURE_CHANNELS = ("2_Q", "3_Q")


def design_quadrature_control(model: ModalModel, amplitude: float = DRIVE_AMPLITUDE,
                              crossover_hz: float = 40.0, lpf_order: int = 4,
                              lpf_cutoff_hz: float = 250.0, step: float | None = None,
                              quadrature_range: float = 2000.0, *,
                              modulation: np.ndarray | None = None) -> LoopDesign:
    """Quadrature control: integral control of the two quadrature channels in open
    loop, the torque in phase with the drive displacement (``torque_j = u_jQ sin phi``).

    The plant of each channel is the baseband tilt ``theta_jQ <- torque_jQ`` (a spring below
    the mode split) with the demodulator filter and the one-step delay; the other quadrature
    loop is closed and the in-phase channels carry no torque, so the Coriolis (I) path keeps
    the open-loop scale factor.

    Parameters
    ----------
    model : ModalModel
    amplitude : float
        Drive amplitude [rad].
    crossover_hz : float
        Target crossover of each loop [Hz] (below the sense bandwidth).
    lpf_order, lpf_cutoff_hz : int, float
        The sense demodulator filter.
    step : float, optional
        Communication step (loop delay) [s].
    quadrature_range : float
        Largest quadrature to null, in rate units [rad/s]; ``qc_torque_limit = 1.5 g a w
        quadrature_range``.
    modulation : ndarray, optional
        The ``2 f_D`` stiffness modulation at baseband (:func:`design_sense_filter`).

    Returns
    -------
    LoopDesign
        gains ``qc_ki`` [N m/(rad s)], ``qc_torque_limit`` [N m]; loop broken at
        ``torque_3_Q``; closed loop: the quadrature channel's response to a quadrature torque
        disturbance at the plant input; predictions ``settling_time_s``,
        ``closed_loop_stable``.
    """
    h = model.communication_step() if step is None else float(step)
    F = butterworth_filter(lpf_order, lpf_cutoff_hz)
    wc = TWO_PI * crossover_hz
    sb = _sense_baseband(model, amplitude, modulation, with_torque=True)
    P33 = control.ss(sb[["theta_3_Q"], ["torque_3_Q"]])
    ki = _spring_sign(P33) * wc / abs(_gain_at(P33 * F * pade_delay(h), wc))
    for _ in range(3):  # refine on the true broken loop (the other quadrature loop closed)
        blocks, _ = _fr_blocks(model, amplitude, F, h, 0.0, ki, open_at="3_Q",
                               chans=QUADRATURE_CHANNELS, modulation=modulation)
        L = -control.ss(control.interconnect(blocks, inputs=["u_3_Q"], outputs=["c_3_Q"],
                                             check_unused=False))
        ki /= abs(_gain_at(L, wc))
    blocks, C = _fr_blocks(model, amplitude, F, h, 0.0, ki, open_at="3_Q",
                           chans=QUADRATURE_CHANNELS, modulation=modulation)
    L = -control.ss(control.interconnect(blocks, inputs=["u_3_Q"], outputs=["c_3_Q"],
                                         check_unused=False))
    T = control.feedback(L, 1.0)
    _require_stable(T, "quadrature-control", crossover_hz, model)
    k_fr = model.coriolis_gain(amplitude)
    gains = {"qc_ki": ki, "qc_torque_limit": 1.5 * k_fr * quadrature_range}
    preds = {"settling_time_s": _settling_time(T, 30.0 / wc)[0],
             "closed_loop_stable": float(_is_stable(T))}
    params = {"amplitude": amplitude, "crossover_hz": crossover_hz, "lpf_order": lpf_order,
              "lpf_cutoff_hz": lpf_cutoff_hz, "step_s": h, "quadrature_range": quadrature_range}
    return LoopDesign("quadrature_control", gains, P33, C, L, T, margins(L), preds, params)


# --------------------------------------------------------------------------- all together
@dataclass
class ElectronicsDesign:
    """The four designs and the electronics parameters they define.

    Parameters
    ----------
    model : ModalModel
        The device the loops are designed for.
    amplitude : float
        Drive amplitude setpoint [rad].
    pll, agc : LoopDesign
        Drive loops: phase lock and amplitude control.
    sense_filter : FilterDesign
        Sense demodulator low-pass (open loop).
    force_rebalance : LoopDesign
        Sense force-rebalance loop.
    drive_lpf : tuple of (int, float)
        Order and cut-off [Hz] of the drive demodulator filters.
    step : float
        Communication step the designs assume [s].
    quadrature_control : LoopDesign, optional
        Quadrature control (open loop).
    operating_point : OperatingPoint, optional
        With the tethers' stretching: the operating point the loops are designed at (``model``
        is then :func:`~reduced_order.models.operating_point.operating_model` of the device).
    """

    model: ModalModel
    amplitude: float
    pll: LoopDesign
    agc: LoopDesign
    sense_filter: FilterDesign
    force_rebalance: LoopDesign
    drive_lpf: tuple[int, float]
    step: float
    quadrature_control: LoopDesign | None = None
    operating_point: OperatingPoint | None = None

    def _option(self) -> dict[str, int]:
        """The electronics FMUs' ``geometric_nonlinearity`` of a design at the operating point."""
        return {} if self.operating_point is None else {"geometric_nonlinearity": 1}

    def drive_parameters(self) -> dict[str, float]:
        """Parameters of :class:`reduced_order.models.electronics.DriveElectronics` (SI); at the
        operating point also DriveElectronics.fmu's ``geometric_nonlinearity`` (1)."""
        f_d = float(self.model.natural_frequencies_hz[0])
        return {
            "f_center": f_d,
            "amplitude_setpoint": self.amplitude,
            "pll_kp": self.pll.gains["pll_kp"],
            "pll_ki": self.pll.gains["pll_ki"],
            "pll_range": 0.05 * f_d,
            "agc_kp": self.agc.gains["agc_kp"],
            "agc_ki": self.agc.gains["agc_ki"],
            "torque_limit": self.agc.gains["torque_limit"],
            "lpf_cutoff": self.drive_lpf[1],
            "lpf_order": self.drive_lpf[0],
            **self._option(),
        }

    def sense_parameters(self, force_rebalance: bool = False) -> dict[str, float]:
        """Parameters of :class:`reduced_order.models.electronics.SenseElectronics` (SI); at the
        operating point also SenseElectronics.fmu's ``geometric_nonlinearity`` (1).

        Parameters
        ----------
        force_rebalance : bool
            Sense mode: open loop (False) or force rebalance (True).
        """
        fr = self.force_rebalance.gains
        qc = self.quadrature_control.gains if self.quadrature_control else {}
        return {
            "quadrature_control": 0,
            "qc_ki": qc.get("qc_ki", 0.0),
            "qc_torque_limit": qc.get("qc_torque_limit", fr["torque_limit"]),
            "scale_factor": self.sense_filter.predictions["mechanical_scale_factor"],
            "rebalance_scale_factor": fr["rebalance_scale_factor"],
            "force_rebalance": int(bool(force_rebalance)),
            "fr_kp": fr["fr_kp"],
            "fr_ki": fr["fr_ki"],
            "torque_limit": fr["torque_limit"],
            "lpf_cutoff": self.sense_filter.cutoff_hz,
            "lpf_order": self.sense_filter.order,
            **self._option(),
        }

    def predictions(self) -> dict[str, float]:
        """The figures the closed-loop demo checks."""
        return {
            "f_drive_hz": float(self.model.natural_frequencies_hz[0]),
            "amplitude_setpoint_rad": self.amplitude,
            "settling_time_predicted_s": self.agc.predictions["settling_time_s"],
            "scale_factor_predicted_open_loop": self.sense_filter.predictions["scale_factor"],
            "scale_factor_predicted_force_rebalance":
                self.force_rebalance.predictions["scale_factor"],
            "mechanical_scale_factor_predicted":
                self.sense_filter.predictions["mechanical_scale_factor"],
            "bandwidth_hz_predicted_open_loop": self.sense_filter.predictions["bandwidth_hz"],
            "bandwidth_hz_predicted_force_rebalance":
                self.force_rebalance.predictions["bandwidth_hz"],
        }

    def sense_predictions(self, mode: str) -> dict[str, dict[str, float]]:
        """Per-axis predictions of a sense mode.

        ``{"rate_2": {"scale_factor", "bandwidth_hz", ...}, "rate_3": ...}``.

        Parameters
        ----------
        mode : {"open_loop", "force_rebalance"}
            Sense mode.
        """
        if mode == "open_loop":
            return {k: dict(v) for k, v in self.sense_filter.axes.items()}
        if mode == "force_rebalance":
            return {k: dict(v) for k, v in self.force_rebalance.axes.items()}
        raise ValueError(f"mode must be 'open_loop' or 'force_rebalance', got {mode!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready report of all designs."""
        return {"amplitude_setpoint": self.amplitude, "step_s": self.step,
                "drive_lpf": {"order": self.drive_lpf[0], "cutoff_hz": self.drive_lpf[1]},
                "pll": self.pll.to_dict(), "agc": self.agc.to_dict(),
                "sense_lpf": self.sense_filter.to_dict(),
                "force_rebalance": {**self.force_rebalance.to_dict(),
                                    "axes": self.sense_predictions("force_rebalance")},
                **({"quadrature_control": self.quadrature_control.to_dict()}
                   if self.quadrature_control else {}),
                **({"operating_point": self.operating_point.to_dict()}
                   if self.operating_point is not None else {}),
                "drive_parameters": self.drive_parameters(),
                "sense_parameters": self.sense_parameters()}


#: the least ratio of the drive resonance to the highest demodulator cut-off or loop
#: crossover of :func:`design_electronics` (the paper device: 14.7 kHz over 2.5 kHz, 5.9)
CARRIER_TO_CUTOFF = 2.0


def design_electronics(model: ModalModel, amplitude: float = DRIVE_AMPLITUDE,
                       step: float | None = None, *, pll_crossover_hz: float = 300.0,
                       agc_crossover_hz: float = 150.0, drive_lpf: tuple[int, float] = (4, 2500.0),
                       sense_lpf: tuple[int, float] = (4, 250.0),
                       fr_crossover_hz: float = 40.0,
                       qc_crossover_hz: float = 40.0,
                       nonlinearity: GeometricNonlinearity | None = None) -> ElectronicsDesign:
    """All four designs with the default choices (see the individual design functions).

    Parameters
    ----------
    model : ModalModel
        The device (linear).
    amplitude : float
        Drive amplitude setpoint [rad].
    step : float, optional
        Communication step [s] (default
        :meth:`~reduced_order.models.modal_model.ModalModel.communication_step`,
        ``T_drive / 32``).
    pll_crossover_hz, agc_crossover_hz, fr_crossover_hz, qc_crossover_hz : float
        Loop crossovers [Hz] (the last: quadrature control).
    drive_lpf, sense_lpf : (int, float)
        (order, cut-off [Hz]) of the demodulator low-pass filters.
    nonlinearity : GeometricNonlinearity, optional
        The device's stretching terms: design at the operating point of ``amplitude``
        (:func:`~reduced_order.models.operating_point.operating_point`; the module docstring),
        for a plant with ``geometric_nonlinearity``. The default step stays the linear
        model's (the co-simulation's step follows MemsGyro.fmu's ``f_drive``).

    Raises
    ------
    ValueError
        A drive resonance below :data:`CARRIER_TO_CUTOFF` times a demodulator low-pass
        cut-off or a loop crossover: the demodulators cannot separate the baseband from the
        carrier's harmonics there, and no loop of these choices can be designed; a force-rebalance
        or quadrature-control loop that is unstable at its crossover (a mode split close to
        it); with ``nonlinearity``, an amplitude outside the terms' fitted range or in the
        tilt's parametric resonance (no steady scale factor).
    """
    h = model.communication_step() if step is None else float(step)
    point = modulation = None
    if nonlinearity is not None:
        point = operating_point(model, nonlinearity, amplitude)
        _ = point.calibration  # ValueError: no steady scale factor there
        modulation = modulation_feedback(model, point)
        model = operating_model(model, point)
    f_drive = float(model.natural_frequencies_hz[0])
    limits = {"drive low-pass cut-off": drive_lpf[1], "sense low-pass cut-off": sense_lpf[1],
              "PLL crossover": pll_crossover_hz, "AGC crossover": agc_crossover_hz}
    name, highest = max(limits.items(), key=lambda item: item[1])
    if not f_drive >= CARRIER_TO_CUTOFF * highest:
        raise ValueError(f"the drive resonance ({f_drive:.4g} Hz) is too low for these "
                         f"electronics: it must be at least {CARRIER_TO_CUTOFF:g} times the "
                         f"{name} ({highest:g} Hz)")
    pll = design_pll(model, pll_crossover_hz, lpf_order=drive_lpf[0], lpf_cutoff_hz=drive_lpf[1],
                     step=h)
    agc = design_agc(model, amplitude, agc_crossover_hz, lpf_order=drive_lpf[0],
                     lpf_cutoff_hz=drive_lpf[1], step=h)
    sf = design_sense_filter(model, amplitude, sense_lpf[0], sense_lpf[1], point=point,
                             modulation=modulation)
    fr = design_force_rebalance(model, amplitude, fr_crossover_hz, lpf_order=sense_lpf[0],
                                lpf_cutoff_hz=sense_lpf[1], step=h, modulation=modulation)
    qc = design_quadrature_control(model, amplitude, qc_crossover_hz, lpf_order=sense_lpf[0],
                                   lpf_cutoff_hz=sense_lpf[1], step=h, modulation=modulation)
    return ElectronicsDesign(model, amplitude, pll, agc, sf, fr, (int(drive_lpf[0]),
                             float(drive_lpf[1])), h, qc, point)
