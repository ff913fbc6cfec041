"""Figures of a closed-loop run: drive lock and settling, scale factor, cross-axis, zero-rate
output and rate-step bandwidth (:func:`analyse`, returning :class:`LoopAnalysis`), and the signal
processing they use (settling time, frequency response from a step, sine fit).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from reduced_order.results import Result

from .closed_loop import SimResult
from .profiles import RateProfile, Step

__all__ = ["true_amplitude", "settling_time", "step_frequency_response", "step_bandwidth",
           "sine_response", "step_figures", "LoopAnalysis", "analyse"]


def true_amplitude(result: SimResult, f_drive: float) -> np.ndarray:
    """Drive amplitude from the plant state, ``hypot(theta_1, theta_1_dot / w_D)`` [rad].

    Parameters
    ----------
    result : SimResult
        A run with ``theta_1`` and ``theta_1_dot``.
    f_drive : float
        Drive frequency [Hz].
    """
    return np.hypot(result["theta_1"], result["theta_1_dot"] / (2.0 * math.pi * f_drive))


def settling_time(t: np.ndarray, y: np.ndarray, target: float, tol: float = 0.01,
                  t_max: float | None = None) -> float:
    """First time after which ``|y / target - 1| <= tol`` up to ``t_max`` [s] (nan if never).

    Parameters
    ----------
    t, y : ndarray
        Time [s] and signal.
    target : float
        Final value (same unit as ``y``).
    tol : float
        Relative band [1].
    t_max : float, optional
        End of the window [s].
    """
    sel = np.ones_like(t, dtype=bool) if t_max is None else (t < t_max)
    tt, yy = t[sel], y[sel]
    out = np.abs(yy / target - 1.0) > tol
    if not out.any():
        return float(tt[0])
    last = int(np.nonzero(out)[0][-1])
    if last + 1 >= len(tt):
        return math.nan
    # interpolate the crossing of the band edge between the last outside and first inside point
    e0, e1 = abs(yy[last] / target - 1.0) - tol, abs(yy[last + 1] / target - 1.0) - tol
    frac = e0 / (e0 - e1) if e0 != e1 else 1.0
    return float(tt[last] + frac * (tt[last + 1] - tt[last]))


def step_frequency_response(t: np.ndarray, y: np.ndarray, amplitude: float
                            ) -> Callable[[np.ndarray], np.ndarray]:
    """Frequency response from a step response: ``H(f) = sum_n dy_n / A exp(-j 2 pi f t_n)``.

    ``dy_n`` are the increments of the sampled step response (the impulse response times the
    step), ``t`` relative to the step; exact for a record that has settled at its end.

    Parameters
    ----------
    t, y : ndarray
        Time [s] (from the step on) and the sampled step response.
    amplitude : float
        Size of the input step (unit of the input).

    Returns
    -------
    callable
        ``H(f)`` for frequencies ``f`` [Hz].
    """
    g = np.diff(y) / amplitude
    tn = t[1:] - t[0]

    def H(f: np.ndarray) -> np.ndarray:
        f = np.atleast_1d(np.asarray(f, dtype=float))
        out = np.empty(f.shape, dtype=complex)
        for i in range(0, f.size, 256):
            fi = f[i:i + 256]
            out[i:i + 256] = np.exp(-2j * np.pi * np.outer(fi, tn)) @ g
        return out

    return H


def step_bandwidth(t: np.ndarray, y: np.ndarray, amplitude: float, f_max: float | None = None
                   ) -> float:
    """Bandwidth [Hz] measured from a step response: the first frequency at which
    ``|H(f) / H(0)|`` leaves +-3 dB.

    ``H`` is :func:`step_frequency_response` of the record; the crossing is found by
    :func:`reduced_order.analysis.responses.band_edge_hz`, the definition of every predicted
    bandwidth (:func:`~reduced_order.analysis.responses.bandwidth_hz`), so measured and predicted
    figures are the same quantity (for the loops' responses, which do not peak 3 dB, also the
    first frequency 3 dB below DC).

    Parameters
    ----------
    t, y : ndarray
        The record from the step instant (``y[0]``: value before the response) to its end.
    amplitude : float
        Step size of the input.
    f_max : float, optional
        Upper end of the search (default a quarter of the sampling rate) [Hz].

    Returns
    -------
    float
        Bandwidth [Hz]; ``nan`` if the response stays within +-3 dB up to ``f_max``.
    """
    from reduced_order.analysis.responses import band_edge_hz

    H = step_frequency_response(t, y, amplitude)
    fs = 1.0 / (t[1] - t[0])
    f_max = fs / 4 if f_max is None else f_max
    bw = band_edge_hz(H, np.logspace(0.0, math.log10(f_max), 600))
    return bw if math.isfinite(bw) else math.nan


def sine_response(t: np.ndarray, y: np.ndarray, frequency_hz: float) -> complex:
    """Least-squares fit ``y = Re(G e^{j w t}) + c`` over the record: the complex amplitude ``G``
    (gain ``|G|`` per unit input amplitude if the input was ``sin``: divide by ``-1j``).

    Parameters
    ----------
    t, y : ndarray
        Time [s] and signal.
    frequency_hz : float
        Frequency of the sine [Hz].
    """
    w = 2.0 * math.pi * frequency_hz
    M = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(M, y, rcond=None)
    return complex(a, b)


def _window_mean(t: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    sel = (t >= a) & (t < b)
    if not sel.any():
        raise ValueError(f"empty analysis window [{a}, {b})")
    return float(np.mean(y[sel]))


def step_figures(t: np.ndarray, data: dict[str, np.ndarray], steps: list[Step],
                 settle_s: float, lock_window_s: float) -> dict[str, dict[str, Any]]:
    """Per stepped sense axis, what a rate step does to the estimates.

    Parameters
    ----------
    t : ndarray
        Communication points [s].
    data : dict of ndarray
        ``rate_2_est``, ``rate_3_est``, ``quadrature_2_est``, ``quadrature_3_est`` [rad/s].
    steps : list of Step
        The profile's steps, in time order; each is analysed up to the next (the last up to
        ``t[-1]``).
    settle_s : float
        Time after a step before its window [s].
    lock_window_s : float
        Length of the zero-rate (before-step) window [s].

    Returns
    -------
    dict
        ``{"rate_2": {...}, "rate_3": {...}}`` with ``step_time_s``, ``step_rad_s``,
        ``window_s``, ``scale_factor_measured``, ``cross_axis_ratio``, ``bias_rad_s``,
        ``bias_ratio``, ``bandwidth_hz_measured``, ``quadrature_rad_s``.
    """
    est = {2: data["rate_2_est"], 3: data["rate_3_est"]}
    first = steps[0].t0
    bias = {a: _window_mean(t, est[a], first - lock_window_s, first) for a in (2, 3)}
    axes: dict[str, dict[str, Any]] = {}
    bounds = [s.t0 for s in steps] + [float(t[-1])]
    for i, s in enumerate(steps):
        if s.axis not in (2, 3):
            continue
        other = 5 - s.axis
        a, b = s.t0, bounds[i + 1]
        win = (a + settle_s, b)
        before = (max(a - lock_window_s, 0.0), a)
        d_own = _window_mean(t, est[s.axis], *win) - _window_mean(t, est[s.axis], *before)
        d_other = _window_mean(t, est[other], *win) - _window_mean(t, est[other], *before)
        seg = (t >= a) & (t <= b)
        k0 = int(np.nonzero(seg)[0][0])
        tt, yy = t[k0:][: seg.sum()], est[s.axis][k0:][: seg.sum()]
        quad = data[f"quadrature_{s.axis}_est"]
        axes[f"rate_{s.axis}"] = {
            "step_time_s": a,
            "step_rad_s": s.amplitude,
            "window_s": win,
            "scale_factor_measured": d_own / s.amplitude,
            "cross_axis_ratio": d_other / s.amplitude,
            "bias_rad_s": bias[s.axis],
            "bias_ratio": bias[s.axis] / s.amplitude,
            "bandwidth_hz_measured": step_bandwidth(tt, yy, s.amplitude),
            "quadrature_rad_s": (_window_mean(t, quad, *win) - _window_mean(t, quad, *before)),
        }
    return axes


@dataclass(frozen=True)
class LoopAnalysis(Result):
    """Figures of one closed-loop run (:func:`analyse`), SI units.

    Attributes
    ----------
    drive : dict of str to float
        ``f_drive_hz``, ``drive_frequency_hz`` (PLL lock), ``lock_error_relative``,
        ``amplitude_setpoint_rad``, ``drive_amplitude_rad`` (plant), ``..._estimate_rad``
        (AGC), ``amplitude_error_relative``, ``settling_time_s`` (plant and estimate),
        ``lock_time_s``, ``nco_start_offset_hz``.
    axes : dict of str to dict
        Per stepped axis (``"rate_2"``, ``"rate_3"``): ``step_time_s``, ``step_rad_s``,
        ``scale_factor_measured``, ``cross_axis_ratio``, ``bias_rad_s``, ``bias_ratio``,
        ``bandwidth_hz_measured``, ``quadrature_rad_s``, ``mechanical_scale_factor_measured``.
    zero_rate : dict of str to float
        Means of the four estimates [rad/s] and the demodulated channels [rad] over the
        zero-rate window before the first step.
    wall_time_s, simulated_time_s : float
        Duration of the run [s].
    speed_sim_s_per_wall_s : float
        Simulated seconds per wall-clock second.
    steps : int
        Communication steps.
    communication_step_s : float
        The communication step [s].
    """

    drive: dict[str, float]
    axes: dict[str, dict[str, float]]
    zero_rate: dict[str, float]
    wall_time_s: float
    simulated_time_s: float
    speed_sim_s_per_wall_s: float
    steps: int
    communication_step_s: float


def analyse(result: SimResult, *, f_drive: float, amplitude_setpoint: float,
            settle_s: float = 0.010, lock_window_s: float = 0.005) -> LoopAnalysis:
    """Figures of one run whose rate profile is a sequence of steps (:func:`~.profiles.step_pair`).

    Parameters
    ----------
    result : SimResult
        The run; ``result.meta["profile"]`` is its :class:`RateProfile`.
    f_drive : float
        The plant's drive natural frequency [Hz].
    amplitude_setpoint : float
        Drive amplitude setpoint [rad].
    settle_s : float
        Time after each rate step before the scale-factor window starts [s].
    lock_window_s : float
        Length of the zero-rate window before the first step (lock, amplitude, bias) [s].

    Returns
    -------
    LoopAnalysis
    """
    t = result.time
    profile: RateProfile = result.meta["profile"]
    steps = profile.steps()
    if not steps:
        raise ValueError("analyse() needs a rate profile with steps")
    t_first = steps[0].t0
    t_end = float(t[-1])
    amp = true_amplitude(result, f_drive)
    lock_a, lock_b = t_first - lock_window_s, t_first
    f_lock = _window_mean(t, result["f_est"], lock_a, lock_b)
    a_true = _window_mean(t, amp, lock_a, lock_b)
    drive = {
        "f_drive_hz": f_drive,
        "drive_frequency_hz": f_lock,
        "lock_error_relative": (f_lock - f_drive) / f_drive,
        "amplitude_setpoint_rad": amplitude_setpoint,
        "drive_amplitude_rad": a_true,
        "drive_amplitude_estimate_rad": _window_mean(t, result["amplitude_est"], lock_a, lock_b),
        "amplitude_error_relative": a_true / amplitude_setpoint - 1.0,
        "settling_time_s": settling_time(t, amp, amplitude_setpoint, 0.01, t_max=t_first),
        "settling_time_estimate_s": settling_time(t, result["amplitude_est"], amplitude_setpoint,
                                                  0.01, t_max=t_first),
    }
    f0 = float(result["f_est"][0])
    if abs(f0 - f_drive) > 1e-9 * f_drive:
        err = np.abs(result["f_est"] - f_drive) / abs(f0 - f_drive)
        drive["lock_time_s"] = settling_time(t, 1.0 + err, 1.0, 0.01, t_max=t_first)
    else:
        drive["lock_time_s"] = 0.0
    drive["nco_start_offset_hz"] = f0 - f_drive
    zero_rate = {k: _window_mean(t, result[k], lock_a, lock_b)
                 for k in ("rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est",
                           "theta_2_I", "theta_2_Q", "theta_3_I", "theta_3_Q")}
    axes = step_figures(t, result.data, steps, settle_s, lock_window_s)
    for axis, figures in axes.items():
        # demodulated Coriolis tilt per unit rate (theta_3_I for rate_2, -theta_2_I for rate_3)
        ch, sign = ("theta_3_I", 1.0) if axis == "rate_2" else ("theta_2_I", -1.0)
        a, b = figures.pop("window_s")
        before = (max(figures["step_time_s"] - lock_window_s, 0.0), figures["step_time_s"])
        figures["mechanical_scale_factor_measured"] = sign * (
            _window_mean(t, result[ch], a, b) - _window_mean(t, result[ch], *before)
        ) / figures["step_rad_s"]
    return LoopAnalysis(drive=drive, axes=axes, zero_rate=zero_rate, wall_time_s=result.wall_time,
                        simulated_time_s=t_end, speed_sim_s_per_wall_s=result.speed,
                        steps=len(t) - 1, communication_step_s=result.step)
