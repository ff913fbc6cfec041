"""Inputs beyond the linear model in the closed loop: angular vibration of the die, anisodamping.

Both studies run the in-process co-simulation (:class:`~system_examples.closed_loop.ClosedLoop`
over :class:`~system_examples.units.PythonPlant` and the electronics of
:mod:`reduced_order.models.electronics`) and set it beside python-control.

Angular vibration (:func:`vibration_rectification`)
    The die vibrates about E2 (or E3) with the rate ``W = A sin(w (t - t_on))`` at the drive
    frequency ``w = w_D`` (:func:`~system_examples.profiles.angular_vibration`). Its angular
    acceleration ``A w cos(...)`` drives the tilt mode about the same axis through the inertial
    torque ``-b_T W'``, at the carrier. With ``theta_k = Re(A_k e^{j phi})`` (``phi``
    the drive phase, ``theta_1 = a sin phi``) and ``R`` the phasor of the rate in the same frame,

        A_k = H_k(j w) (j w) R_h,   R_h = R sinc^2(w h / 2) e^{-j w h},

    ``H_k`` the response of ``theta_k`` to ``rate_<axis>_dot``
    (``gyro_lti(model, angular_acceleration=True)``) and ``j w R_h`` the fundamental of the
    acceleration the plant takes from the rate samples of the master at the step ``h``: the
    change of each sample from the previous one over the step, ``(1 - e^{-j w h}) / (j w h)
    = sinc(w h / 2) e^{-j w h / 2}`` times ``j w R``, held over the next step (once more
    ``sinc(w h / 2) e^{-j w h / 2}``). The sense chain cannot tell this from a Coriolis
    signal: demodulated it is a constant output, the rectified output, on the channel of that
    tilt, i.e. a vibration about E2 reads as a rate about E3 (``rate_3_est``,
    ``quadrature_3_est``), how much of it in-phase depends on the vibration's phase to the drive.
    Per unit rate its size is ``b_T / (g a)`` (about ``1 / (2 a)``: 50 at a = 0.01 rad) times the
    Coriolis response to a steady rate of the same size. The Coriolis torques of the vibrating
    rate (``g W2 theta_1'`` on theta_3) lie at 0 and ``2 w_D`` and are filtered out.

Anisodamping (:func:`anisodamping_study`)
    The tilt pair's damping with its own principal axes,
    ``C_T = c I + (dc / 2) [[cos 2f, sin 2f], [sin 2f, -cos 2f]]``
    (:func:`reduced_order.models.reductors.tilt_damping`; ``c`` the mean, ``dc = c_2 - c_3``,
    ``f`` = ``damping_axis_angle``), acts on the tilt velocities only. At zero rate the symmetric
    device has no tilt motion, so anisodamping alone gives no output; it needs a force from the
    drive on the tilt pair. A real device has one: the elastic drive-tilt coupling of its
    fabrication errors, the quadrature force ``-K_k1 theta_1`` in phase with the drive
    displacement. The tilt pair below its resonance answers it mostly in phase,
    ``A ~ (I / D - j w C_T / D^2) F`` with ``D = M_T (w_T^2 - w_D^2)``: the damping turns a
    part ``w C_T / D`` of the quadrature into the phase of the drive velocity, the Coriolis
    channel. To first order (quadrature outputs ``q_2``, ``q_3`` as read by the electronics)

        rate_2_est = (w_D / D) (c_23 q_3 - c_33 q_2),   rate_3_est = (w_D / D) (c_23 q_2 - c_22 q_3)

    (:func:`anisodamping_bias_estimate`). The ``c I`` part is the ordinary quadrature leakage of
    an isotropically damped device; the anisodamping adds
    ``(w_D / D) (dc / 2) (sin 2f q_3 + cos 2f q_2)`` to ``rate_2_est`` and
    ``(w_D / D) (dc / 2) (sin 2f q_2 - cos 2f q_3)`` to ``rate_3_est``. At ``f = +-45 deg`` the
    diagonal equals the mean's and the anisodamping bias is the off-diagonal term alone: it
    changes sign with the angle. The python-control prediction
    (:func:`reduced_order.analysis.sense_chain.sense_chain_outputs`, exact for the full coupled
    model) and the co-simulation are compared with and without it. This is the open-loop
    bias: in force rebalance the tilt motion is nulled, the damping has no tilt velocity to act
    on and the anisodamping bias is zero (``run_loop(..., force_rebalance=True)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from reduced_order.analysis.sense_chain import open_loop_estimates, sense_chain_outputs
from reduced_order.constants import STEPS_PER_DRIVE_PERIOD
from reduced_order.models.electronics import DriveElectronics, SenseElectronics
from reduced_order.models.modal_model import ModalModel
from reduced_order.models.statespace import gyro_lti
from reduced_order.results import Result
from reduced_order.signals import SENSE_ESTIMATES, names

from .closed_loop import ClosedLoop, SimResult
from .experiment import DEFAULT_PERTURBATIONS, Experiment, paper_design
from .profiles import RateProfile, angular_vibration
from .units import PythonElectronics, PythonPlant

__all__ = ["run_loop", "VibrationRectification", "vibration_rectification",
           "anisodamping_bias_estimate", "AnisodampingCase", "AnisodampingStudy",
           "anisodamping_study"]

ESTIMATES = names(SENSE_ESTIMATES)


def run_loop(model: ModalModel, design: Any, profile: RateProfile, t_end: float,
             nco_offset: float = Experiment.nco_offset, force_rebalance: bool = False
             ) -> SimResult:
    """One co-simulation in-process: :class:`~system_examples.units.PythonPlant`
    of ``model`` (with the die's angular acceleration, as MemsGyro.fmu) and the
    electronics of ``design``, the drive's NCO started ``nco_offset`` off the drive frequency.

    Parameters
    ----------
    model : ModalModel
        The plant.
    design : reduced_order.analysis.loops.ElectronicsDesign
        The electronics (:func:`~reduced_order.analysis.loops.design_electronics`); its ``step``
        is the communication step.
    profile : RateProfile
        The rate table.
    t_end : float
        End time [s].
    nco_offset : float
        Relative detuning of the NCO at start [1].
    force_rebalance : bool
        Sense mode: open loop (default) or force rebalance.

    Returns
    -------
    SimResult
    """
    plant = PythonPlant(model)
    dp = design.drive_parameters()
    dp["f_center"] = plant.f_drive * (1.0 + nco_offset)
    drive = PythonElectronics(DriveElectronics.from_parameters(dp))
    sense = PythonElectronics(SenseElectronics.from_parameters(
        design.sense_parameters(force_rebalance)))
    return ClosedLoop(plant, drive, sense, profile, design.step).run(t_end)


def _window_means(result: SimResult, start: float, stop: float) -> dict[str, float]:
    sel = (result.time >= start) & (result.time < stop)
    if not sel.any():
        raise ValueError(f"empty analysis window [{start}, {stop}) s")
    return {k: float(np.mean(result[k][sel])) for k in ESTIMATES}


@dataclass(frozen=True)
class VibrationRectification(Result):
    """Rectified output of an angular vibration at the drive frequency
    (:func:`vibration_rectification`).

    Attributes
    ----------
    axis : int
        Vibration axis (2 or 3).
    amplitude_rad_s : float
        Rate amplitude of the vibration [rad/s].
    frequency_hz : float
        Vibration (= drive) frequency [Hz].
    drive_phase_rad : float
        Phase of the vibration's start relative to the drive, ``phi0 + w t_on`` [rad].
    measured, predicted : dict of str to float
        Shift of the four estimates' means from before the vibration to its steady window
        [rad/s]: the co-simulation and python-control.
    magnitude_measured, magnitude_predicted : float
        ``|(rate, quadrature)|`` of the channel that reads the vibrating tilt [rad/s].
    coriolis_ratio : float
        The predicted magnitude per unit vibration amplitude, over the Coriolis response to a
        steady rate of that size, ``|A_k| / (|S| W)`` [1] (about ``b_T / (g a)``).
    """

    axis: int
    amplitude_rad_s: float
    frequency_hz: float
    drive_phase_rad: float
    measured: dict[str, float]
    predicted: dict[str, float]
    magnitude_measured: float
    magnitude_predicted: float
    coriolis_ratio: float

    @property
    def error_relative(self) -> float:
        """``magnitude_measured / magnitude_predicted - 1`` [1]."""
        return self.magnitude_measured / self.magnitude_predicted - 1.0


def vibration_rectification(amplitude: float = 0.01, axis: int = 2, t_on: float = 0.015,
                            window: tuple[float, float] = (0.010, 0.020),
                            steps_per_period: int = STEPS_PER_DRIVE_PERIOD
                            ) -> VibrationRectification:
    """Angular vibration of the die at the drive frequency: the co-simulation's rectified output
    vs python-control (module docstring).

    The paper device with its designed electronics locks (no rate) until ``t_on``; then the die
    vibrates about ``axis`` at the drive frequency. The shift of the estimates' means from the
    last 5 ms before ``t_on`` to the window ``t_on + window`` is compared with the prediction at
    the drive phase the run locked to (from ``ref_cos``, ``ref_sin``).

    Parameters
    ----------
    amplitude : float
        Rate amplitude ``A`` [rad/s].
    axis : int
        2 or 3 (E2 or E3).
    t_on : float
        Start of the vibration [s] (after the drive lock).
    window : (float, float)
        Steady window after ``t_on`` [s].
    steps_per_period : int
        Communication steps per drive period.

    Returns
    -------
    VibrationRectification
    """
    if axis not in (2, 3):
        raise ValueError(f"axis must be 2 or 3 (a sense axis), got {axis!r}")
    if not (math.isfinite(amplitude) and amplitude != 0.0):
        raise ValueError(f"amplitude must be a finite non-zero rate [rad/s], got {amplitude!r}")
    model, design = paper_design(steps_per_period)
    f = float(model.natural_frequencies_hz[0])  # the drive lock frequency at zero rate
    w, h = 2.0 * math.pi * f, design.step
    result = run_loop(model, design, angular_vibration(axis, amplitude, f, t_on),
                      t_on + window[1])
    before = _window_means(result, t_on - 0.005, t_on)
    after = _window_means(result, t_on + window[0], t_on + window[1])
    measured = {k: after[k] - before[k] for k in ESTIMATES}
    # the drive phase phi = w t + phi0 of the window (the NCO locked at f)
    sel = result.time >= t_on + window[0]
    phi = np.unwrap(np.arctan2(result["ref_sin"][sel], result["ref_cos"][sel]))
    phi0 = float(np.mean(phi - w * result.time[sel]))
    psi = phi0 + w * t_on
    held = (math.sin(w * h / 2) / (w * h / 2)) ** 2 * np.exp(-1j * w * h)
    R = -1j * amplitude * np.exp(-1j * psi) * held  # A sin(phi - psi), as sampled by the master
    sys = gyro_lti(model, angular_acceleration=True)[["theta_2", "theta_3"], [f"rate_{axis}_dot"]]
    H = np.asarray(control.evalfr(sys, 1j * w)).reshape(-1)
    A2, A3 = (complex(v) for v in H * 1j * w * R)
    sf = design.sense_parameters()["scale_factor"]
    predicted = open_loop_estimates(A2, A3, sf)[1]
    k = 5 - axis  # the channel of the vibrating tilt reads the other axis
    pair = (f"rate_{k}_est", f"quadrature_{k}_est")
    coriolis = sense_chain_outputs(model, design.amplitude, sf, [0.0] + [
        1.0 if j == axis else 0.0 for j in (2, 3)])
    S = abs(coriolis.theta_3 if axis == 2 else coriolis.theta_2)  # |tilt| per rad/s of rate
    return VibrationRectification(
        axis=axis, amplitude_rad_s=float(amplitude), frequency_hz=f,
        drive_phase_rad=float(psi), measured=measured, predicted=predicted,
        magnitude_measured=float(math.hypot(*(measured[n] for n in pair))),
        magnitude_predicted=float(math.hypot(*(predicted[n] for n in pair))),
        coriolis_ratio=float(abs(A2 if axis == 2 else A3) / (S * abs(amplitude))))


def anisodamping_bias_estimate(model: ModalModel, frequency_hz: float,
                               quadrature: dict[str, float]) -> dict[str, float]:
    """First-order zero-rate outputs of the tilt damping (module docstring) [rad/s].

    ``rate_2_est = (w_D / D) (c_23 q_3 - c_33 q_2)``,
    ``rate_3_est = (w_D / D) (c_23 q_2 - c_22 q_3)``, ``D = M_T (w_T^2 - w_D^2)``: the quadrature
    force turned into the Coriolis phase by the damping (the tilt split and the coupling of the
    drive by the tilt are neglected).

    Parameters
    ----------
    model : ModalModel
        The device (its tilt damping block, ``M_T`` and ``w_T`` from the diagonal).
    frequency_hz : float
        Drive frequency [Hz].
    quadrature : dict of str to float
        ``quadrature_2_est``, ``quadrature_3_est`` [rad/s].

    Returns
    -------
    dict of str to float
        ``rate_2_est``, ``rate_3_est`` [rad/s].
    """
    w = 2.0 * math.pi * float(frequency_hz)
    D = model.stiffness[1] - model.mass[1] * w**2
    C = model.damping_matrix
    q2, q3 = quadrature["quadrature_2_est"], quadrature["quadrature_3_est"]
    return {"rate_2_est": float(w / D * (C[1, 2] * q3 - C[2, 2] * q2)),
            "rate_3_est": float(w / D * (C[1, 2] * q2 - C[1, 1] * q3))}


@dataclass(frozen=True)
class AnisodampingCase(Result):
    """Zero-rate outputs of one device of :func:`anisodamping_study`.

    Attributes
    ----------
    damping_axis_angle : float or None
        The angle [rad]; None for the isotropic reference.
    quality_factors : tuple of 2 floats
        ``(Q_tilt_2, Q_tilt_3)`` [1].
    predicted, measured : dict of str to float
        python-control and co-simulation zero-rate estimates [rad/s].
    estimate : dict of str to float
        :func:`anisodamping_bias_estimate` of ``rate_2_est``, ``rate_3_est`` [rad/s].
    """

    damping_axis_angle: float | None
    quality_factors: tuple[float, float]
    predicted: dict[str, float]
    measured: dict[str, float]
    estimate: dict[str, float]


@dataclass(frozen=True)
class AnisodampingStudy(Result):
    """The anisodamping bias by both routes (:func:`anisodamping_study`).

    Attributes
    ----------
    perturbations : tuple of str
        The tether deviations of the device (its quadrature source).
    isotropic : AnisodampingCase
        The device with the mean damping (``Q_tilt`` the harmonic mean of the two).
    cases : tuple of AnisodampingCase
        The device at ``+angle`` and ``-angle``.
    bias : dict of str to dict
        Per case (``"+"``, ``"-"``) the anisodamping bias, the zero-rate ``rate_2_est`` and
        ``rate_3_est`` minus the isotropic device's: ``predicted``, ``measured``, ``estimate``
        [rad/s] and ``error_relative`` (measured / predicted - 1, per output).
    """

    perturbations: tuple[str, ...]
    isotropic: AnisodampingCase
    cases: tuple[AnisodampingCase, ...]
    bias: dict[str, dict[str, dict[str, float]]]


def anisodamping_study(perturbations: Sequence[str] = DEFAULT_PERTURBATIONS,
                       quality_factors: tuple[float, float] = (2000.0, 500.0),
                       angle: float = math.pi / 4, t_end: float = 0.030,
                       window: float = 0.005,
                       steps_per_period: int = STEPS_PER_DRIVE_PERIOD) -> AnisodampingStudy:
    """The zero-rate bias of anisodamping: co-simulation and python-control (module docstring).

    Three devices with the tether deviations ``perturbations`` (their quadrature is the drive
    force the damping needs): the isotropic one with the mean damping (``1 / Q_tilt`` the mean of
    ``1 / Q_tilt_2`` and ``1 / Q_tilt_3``) and the anisodamped ones at ``+angle`` and
    ``-angle``. All run with the electronics designed for the isotropic device (the same
    calibration; at 45 deg their tilt damping has the same diagonal). The co-simulation holds
    zero rate to ``t_end`` and averages the estimates over the last ``window``.

    Parameters
    ----------
    perturbations : sequence of str
        Tether deviations (:func:`system_examples.experiment.imperfect_setup` grammar).
    quality_factors : (float, float)
        ``(Q_tilt_2, Q_tilt_3)`` [1].
    angle : float
        ``damping_axis_angle`` [rad].
    t_end, window : float
        Run length and averaging window [s].
    steps_per_period : int
        Communication steps per drive period.

    Returns
    -------
    AnisodampingStudy
    """
    from reduced_order import preset
    from reduced_order.analysis.loops import design_electronics
    from reduced_order.models.reductors import imperfect_modal_model
    from reduced_order.physics.imperfect_device import ImperfectDevice
    from reduced_order.physics.imperfect_tethers import parse_perturbations

    base = preset("paper")
    devs = parse_perturbations(tuple(perturbations), base)
    q2, q3 = (float(q) for q in quality_factors)
    q_mean = 2.0 / (1.0 / q2 + 1.0 / q3)
    designs = {"iso": base.replace(Q_tilt=q_mean),
               "+": base.replace(Q_tilt_2=q2, Q_tilt_3=q3, damping_axis_angle=angle),
               "-": base.replace(Q_tilt_2=q2, Q_tilt_3=q3, damping_axis_angle=-angle)}
    models = {k: imperfect_modal_model(ImperfectDevice(d, devs)) for k, d in designs.items()}
    electronics = design_electronics(models["iso"],
                                     step=models["iso"].communication_step(steps_per_period))
    sf = electronics.sense_parameters()["scale_factor"]
    cases = {}
    for key, model in models.items():
        pred = sense_chain_outputs(model, electronics.amplitude, sf)
        run = run_loop(model, electronics, RateProfile(), t_end)
        d = designs[key]
        cases[key] = AnisodampingCase(
            damping_axis_angle=None if key == "iso" else d.damping_axis_angle,
            quality_factors=d.tilt_quality_factors, predicted=dict(pred.outputs),
            measured=_window_means(run, t_end - window, t_end),
            estimate=anisodamping_bias_estimate(model, pred.frequency_hz, pred.outputs))
    iso = cases["iso"]
    bias = {}
    for key in ("+", "-"):
        c = cases[key]
        row = {src: {n: getattr(c, src)[n] - getattr(iso, src)[n]
                     for n in ("rate_2_est", "rate_3_est")}
               for src in ("predicted", "measured", "estimate")}
        row["error_relative"] = {n: row["measured"][n] / row["predicted"][n] - 1.0
                                 for n in row["predicted"]}
        bias[key] = row
    return AnisodampingStudy(perturbations=tuple(perturbations), isotropic=iso,
                             cases=(cases["+"], cases["-"]), bias=bias)
