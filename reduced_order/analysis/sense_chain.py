"""What the sense electronics will read: the python-control prediction of the steady outputs of
the sense chain, for any (imperfect) reduced model.

:func:`imperfect_sense_prediction` predicts the open-loop (or force-rebalance) sense outputs of
the electronics for a coupled model (:func:`reduced_order.models.reductors.imperfect_modal_model`):
quadrature, in-phase zero-rate output (with the closed-form bias of the drive-tilt damping
coupling beside it, :func:`damping_coupling_outputs`), scale factors and cross-axis ratios, from
:func:`control.evalfr` of :func:`~reduced_order.models.statespace.gyro_lti` at the PLL's lock
frequency (:func:`drive_lock_frequency`) and the electronics' demodulation conventions
(:func:`sense_chain_outputs`). The results are typed (:class:`SenseChainOutputs`,
:class:`SensePrediction`), each with ``to_dict()`` for JSON.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.optimize

from ..constants import DRIVE_AMPLITUDE
from ..models.baseband import coriolis_response
from ..models.modal_model import ModalModel
from ..models.statespace import gyro_lti, modal_model
from ..results import Result
from ..signals import SENSE_ESTIMATES, names
from .responses import Model, quality_factor, rate_vector

__all__ = ["SenseChainOutputs", "StepFigures", "AnalyseFigures", "SensePrediction",
           "drive_lock_frequency", "open_loop_estimates", "sense_chain_outputs",
           "quadrature_controlled_outputs", "damping_coupling_outputs",
           "imperfect_sense_prediction"]

SENSE_ESTIMATE_NAMES = names(SENSE_ESTIMATES)
MODES = ("open_loop", "force_rebalance")


@dataclass(frozen=True)
class SenseChainOutputs(Result):
    """Steady outputs of the sense chain at one constant rate (:func:`sense_chain_outputs`).

    Attributes
    ----------
    rates : tuple of float
        The die rate (W1, W2, W3) [rad/s].
    frequency_hz : float
        Drive (lock) frequency [Hz].
    theta_2, theta_3 : complex
        Phasors ``A_k`` of the tilt pickoffs, ``theta_k = Re(A_k e^{j phi})`` [rad] (zero in
        force rebalance).
    torque_1 : complex
        Drive torque phasor ``U`` [N m].
    channels : dict of str to float
        ``theta_2_I``, ``theta_2_Q``, ``theta_3_I``, ``theta_3_Q`` [rad].
    outputs : dict of str to float
        The estimates ``rate_2_est``, ``rate_3_est``, ``quadrature_2_est``, ``quadrature_3_est``
        [rad/s].
    torques : dict of str to float or None
        Force rebalance: the rebalance channels ``u_2I, u_2Q, u_3I, u_3Q`` [N m].
    """

    rates: tuple[float, float, float]
    frequency_hz: float
    theta_2: complex
    theta_3: complex
    torque_1: complex
    channels: dict[str, float]
    outputs: dict[str, float]
    torques: dict[str, float] | None = None


@dataclass(frozen=True)
class StepFigures(Result):
    """What a rate step on one axis does to the sense outputs (per unit rate).

    Attributes
    ----------
    scale_factor : float
        Change of the stepped axis' estimate / step [1].
    cross_axis_ratio : float
        Change of the other axis' estimate / step [1].
    quadrature_change : float
        Change of the stepped axis' quadrature estimate / step [1].
    lock_frequency_hz : float or None
        Drive lock frequency after the step [Hz] (None for the small-signal derivative).
    """

    scale_factor: float
    cross_axis_ratio: float
    quadrature_change: float
    lock_frequency_hz: float | None = None


@dataclass(frozen=True)
class AnalyseFigures(Result):
    """The :func:`reduced_order.analysis.coupled.analyse` figures mapped onto the outputs.

    Attributes
    ----------
    drive_hz, tilt_split_hz : float
        Drive frequency and tilt split [Hz].
    tilt_axis_deg : float
        Principal-axis angle of the tilt pair [deg] (NaN when degenerate).
    quadrature_rad_s : dict of str to float
        ``quadrature_2_est``, ``quadrature_3_est`` [rad/s].
    zero_rate_output_rad_s : dict of str to float
        ``rate_2_est``, ``rate_3_est`` [rad/s].
    cross_axis : dict of str to float
        Per stepped axis ``rate_2``, ``rate_3``: the cross-axis of the channel that reads the
        other axis [1].
    """

    drive_hz: float
    tilt_split_hz: float
    tilt_axis_deg: float
    quadrature_rad_s: dict[str, float]
    zero_rate_output_rad_s: dict[str, float]
    cross_axis: dict[str, float]


@dataclass(frozen=True)
class SensePrediction(Result):
    """python-control prediction of the sense outputs of a rate-step experiment
    (:func:`imperfect_sense_prediction`).

    Attributes
    ----------
    mode : str
        ``"open_loop"`` or ``"force_rebalance"``.
    scale_factor : float
        The electronics' calibration [rad per rad/s].
    rebalance_scale_factor : float or None
        ``k`` of the force-rebalance estimates [N m s/rad].
    drive_amplitude : float
        Drive amplitude [rad].
    rate_step : float
        Size W of the rate steps [rad/s].
    lock_frequency_hz : float
        PLL lock frequency at zero rate [Hz].
    zero_rate : dict of str to float
        The estimates at zero rate [rad/s] (quadrature and in-phase zero-rate output).
    channels_zero_rate : dict of str to float
        The demodulated channels at zero rate [rad].
    axes : dict of str to StepFigures
        ``"rate_2"``: (0,0,0) -> (0,W,0); ``"rate_3"``: (0,W,0) -> (0,W,W).
    small_signal : dict of str to StepFigures
        The same from the central derivative at zero rate.
    states : dict of str to dict
        The estimates at each rate: ``"zero"``, ``"rate_2"``, ``"rate_2_3"`` [rad/s].
    imperfect_analyse : AnalyseFigures or None
        With ``device``: the :func:`~reduced_order.analysis.coupled.analyse` comparison.
    damping_coupling_bias : dict of str to float or None
        The drive-tilt damping coupling's part of ``zero_rate`` in closed form,
        ``rate_2_est = -C_13 / g``, ``rate_3_est = C_12 / g`` [rad/s]
        (:func:`damping_coupling_outputs`; the same in both modes).
    """

    mode: str
    scale_factor: float
    rebalance_scale_factor: float | None
    drive_amplitude: float
    rate_step: float
    lock_frequency_hz: float
    zero_rate: dict[str, float]
    channels_zero_rate: dict[str, float]
    axes: dict[str, StepFigures]
    small_signal: dict[str, StepFigures]
    states: dict[str, dict[str, float]]
    imperfect_analyse: AnalyseFigures | None = None
    damping_coupling_bias: dict[str, float] | None = None


def damping_coupling_outputs(model: Model) -> dict[str, float]:
    """Closed-form zero-rate outputs of the drive-tilt damping coupling [rad/s].

    The torque ``-C_k1 theta_1'`` on theta_k is in phase with the drive velocity, as the
    Coriolis torque of the rate theta_k measures, so it reads as that rate: ``rate_3_est =
    C_12 / g`` (theta_2 carries ``-g W3 theta_1'``) and ``rate_2_est = -C_13 / g`` (theta_3
    carries ``+g W2 theta_1'``), in open loop and in force rebalance
    (:func:`reduced_order.analysis.coupled.damping_coupling_bias`).

    Parameters
    ----------
    model : Design or ModalModel

    Returns
    -------
    dict of str to float
        ``rate_2_est``, ``rate_3_est`` [rad/s].
    """
    from .coupled import damping_coupling_bias

    mm = modal_model(model)
    on_theta_2, on_theta_3 = damping_coupling_bias(mm.damping_matrix, mm.g)
    return {"rate_2_est": on_theta_3, "rate_3_est": on_theta_2}


def drive_lock_frequency(model: Model, rates: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
    """Frequency at which the drive PLL locks: ``theta_1`` lags ``torque_1`` by 90 deg [Hz].

    The drive electronics hold the torque in phase with ``cos(phi)`` and lock the pickoff to
    ``theta_1 = a sin(phi)``; in steady state the NCO therefore runs where the phase of the
    carrier-domain response ``torque_1 -> theta_1`` of
    :func:`~reduced_order.models.statespace.gyro_lti` (all four coupled modes, the sense modes
    free) is -90 deg, i.e. ``Re H_11(j w) = 0``. For a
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
    sys = gyro_lti(mm, rate_vector(rates))[["theta_1"], ["torque_1"]]
    # H_11 ~ 1/(K - M w^2 + j w C): Re > 0 below, < 0 above the resonance
    w = _root_near_drive(lambda w: float(np.real(control.evalfr(sys, 1j * w))), mm,
                         2.0 * np.pi * float(mm.coupled_frequencies_hz()[0]),
                         "-90 deg point of torque_1 -> theta_1")
    return float(w / (2.0 * np.pi))


def _root_near_drive(func: Callable[[float], float], model: ModalModel, w0: float,
                     what: str) -> float:
    """The zero of ``func`` [rad/s] in the smallest interval ``w0 -+ d`` with a sign change,
    ``d`` doubling from half the drive's half-power bandwidth."""
    q = quality_factor(model, 0)
    half = w0 / (2.0 * q) if math.isfinite(q) else 1e-6 * w0
    lo, hi = w0 - half, w0 + half
    for _ in range(40):
        if func(lo) * func(hi) < 0.0:
            break
        lo, hi = w0 - 2.0 * (w0 - lo), w0 + 2.0 * (hi - w0)
    else:  # pragma: no cover - no drive resonance nearby
        raise RuntimeError(f"no {what} near the drive resonance")
    return scipy.optimize.brentq(func, lo, hi, xtol=1e-12 * w0, rtol=4 * np.finfo(float).eps)


def _drive_amplitude(value: float) -> float:
    """``value`` as a drive amplitude [rad]; ``ValueError`` unless finite and positive."""
    a = float(value)
    if not (math.isfinite(a) and a > 0.0):
        raise ValueError(f"drive_amplitude must be a finite positive number [rad], got {a!r}")
    return a


def _modulation(modulation) -> np.ndarray | None:
    """``modulation`` as the 4 stiffness amplitudes ``K_2`` [N m/rad, ..., N/m], or None."""
    if modulation is None:
        return None
    k2 = np.asarray(modulation, dtype=float).reshape(-1)
    if k2.shape != (4,) or not np.all(np.isfinite(k2)):
        raise ValueError(f"modulation must be four finite stiffness amplitudes, got {modulation!r}")
    return k2 if np.any(k2) else None


def _modulated_balance(model: ModalModel, rates: np.ndarray, w: float, drive: complex,
                       modulation: np.ndarray, controlled: bool
                       ) -> tuple[complex, np.ndarray, np.ndarray]:
    """Harmonic balance at the carrier with the ``2 f_D`` stiffness modulation.

    The stiffness ``K_mean - diag(K_2) cos(2 phi)`` (``theta_1 = a sin phi``) adds to the
    fundamental of a coordinate ``Re(A e^{j phi})`` the restoring force
    ``-K_2/2 Re(conj(A) e^{j phi})``
    (:func:`~reduced_order.models.operating_point.modulation_feedback`): with
    ``D = K - w^2 M + j w (C + G(W))`` the phasors obey the real-linear equations
    ``D A - diag(K_2/2) conj(A) = F``, ``A_1`` = ``drive`` (``-j a`` for
    ``theta_1 = a sin phi``; for ``-j a e^{j e}`` the modulation turns with it,
    ``K_2 e^{2 j e}``), ``F = (U, T_2, T_3, 0)``. Open loop:
    ``T_2 = T_3 = 0``; with quadrature control ``T_j = -j u_jQ`` (real ``u_jQ``) and
    ``Im A_2 = Im A_3 = 0``. Eight real equations for ``Re U, Im U`` and the remaining six.

    Returns
    -------
    (complex, ndarray, ndarray)
        ``U``, the four phasors ``A``, and ``(u_2Q, u_3Q)`` (zeros in open loop).
    """
    D = (model.stiffness_matrix - w * w * model.mass_matrix
         + 1j * w * (model.damping_matrix + model.gyroscopic(rates)))
    # the modulation follows the drive: cos(2 (phi + e)) for A_1 = -j a e^{j e}
    half = 0.5 * modulation * (1j * drive / abs(drive)) ** 2

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if controlled:
            A = np.array([drive, x[2], x[3], x[4] + 1j * x[5]])
            F = np.array([x[0] + 1j * x[1], -1j * x[6], -1j * x[7], 0.0])
        else:
            A = np.array([drive, x[2] + 1j * x[3], x[4] + 1j * x[5], x[6] + 1j * x[7]])
            F = np.array([x[0] + 1j * x[1], 0.0, 0.0, 0.0])
        return A, F

    def residual(x: np.ndarray) -> np.ndarray:
        A, F = unpack(x)
        r = D @ A - half * np.conj(A) - F
        return np.concatenate([r.real, r.imag])

    r0 = residual(np.zeros(8))
    J = np.column_stack([residual(e) - r0 for e in np.eye(8)])  # the equations are linear
    x = np.linalg.solve(J, -r0)
    A, F = unpack(x)
    return complex(F[0]), A, (x[6:8].copy() if controlled else np.zeros(2))


def _modulated_lock(model: ModalModel, rates: np.ndarray, drive: complex,
                    modulation: np.ndarray, controlled: bool) -> float:
    """Where the PLL locks with the modulation: the drive torque ``U`` real [rad/s]."""
    return _root_near_drive(
        lambda w: _modulated_balance(model, rates, w, drive, modulation, controlled)[0].imag,
        model, 2.0 * np.pi * drive_lock_frequency(model, rates), "modulated lock frequency")


def open_loop_estimates(theta_2: complex, theta_3: complex, scale_factor: float
                        ) -> tuple[dict[str, float], dict[str, float]]:
    """The demodulated channels and open-loop estimates of steady tilt phasors.

    ``theta_k = Re(A_k e^{j phi})`` demodulates to ``theta_k_I = Re A_k``,
    ``theta_k_Q = -Im A_k``; ``rate_2_est = theta_3_I / SF``, ``rate_3_est = -theta_2_I / SF``,
    ``quadrature_2_est = theta_3_Q / SF``, ``quadrature_3_est = -theta_2_Q / SF``
    (:class:`reduced_order.models.electronics.SenseElectronics`).

    Parameters
    ----------
    theta_2, theta_3 : complex
        Phasors ``A_2``, ``A_3`` [rad].
    scale_factor : float
        The electronics' calibration SF [rad per rad/s].

    Returns
    -------
    (dict, dict)
        ``theta_2_I ... theta_3_Q`` [rad] and ``rate_2_est ... quadrature_3_est`` [rad/s].
    """
    ch = {"theta_2_I": theta_2.real, "theta_2_Q": -theta_2.imag, "theta_3_I": theta_3.real,
          "theta_3_Q": -theta_3.imag}
    out = {"rate_2_est": ch["theta_3_I"] / scale_factor,
           "rate_3_est": -ch["theta_2_I"] / scale_factor,
           "quadrature_2_est": ch["theta_3_Q"] / scale_factor,
           "quadrature_3_est": -ch["theta_2_Q"] / scale_factor}
    return ch, out


def sense_chain_outputs(model: Model, drive_amplitude: float, scale_factor: float,
                        rates: Sequence[float] = (0.0, 0.0, 0.0),
                        frequency_hz: float | None = None, mode: str = "open_loop",
                        rebalance_scale_factor: float | None = None,
                        modulation: Sequence[float] | None = None) -> SenseChainOutputs:
    """Steady outputs of the open-loop sense chain at a constant rate, from python-control.

    The drive runs at the PLL's lock frequency (:func:`drive_lock_frequency`, or
    ``frequency_hz``) with ``theta_1 = a sin(phi)``. With the complex gains
    ``H_k1 = control.evalfr(gyro_lti(model, rates), j w)`` from ``torque_1`` to ``theta_k``, the
    torque ``Re(U e^{j phi})``, ``U = -j a / H_11``, gives ``theta_1 = a sin(phi)`` and the
    steady phasors ``theta_k = Re(A_k e^{j phi})``, ``A_k = -j a H_k1 / H_11`` (k = 2, 3). The
    demodulator of :class:`reduced_order.models.electronics.SenseElectronics`
    (``LPF[2 theta cos phi]``, ``LPF[2 theta sin phi]``) returns in steady state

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

    With the tethers' stretching (``modulation``, the model at its operating point) the tilt and
    bounce stiffness carries the ``2 f_D`` term ``-diag(K_2) cos(2 phi)``, which couples each
    phasor with its conjugate: the open-loop phasors are then those of the real-linear harmonic
    balance ``D A - diag(K_2/2) conj(A) = (U, 0, 0, 0)`` (``D = K - w^2 M + j w (C + G(W))``),
    the PLL locking where ``U`` is real. The in-phase channel sees the stiffness
    ``K_mean - K_2/2``, the quadrature one ``K_mean + K_2/2``: the quadrature motion, set by the
    detuning ``K_mean - M w^2`` of the tilts, changes to first order in ``K_2``, its leak into
    the in-phase channel through the tilt's phase to second order. In force rebalance the
    modulation is left out (the tilts are held at zero).

    Parameters
    ----------
    model : Design or ModalModel
        E.g. :func:`reduced_order.models.reductors.imperfect_modal_model` of an imperfect device.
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
    modulation : sequence of 4 floats, optional
        ``K_2`` per coordinate (:func:`~reduced_order.models.operating_point.modulation_stiffness`)
        [N m/rad, ..., N/m]: the ``2 f_D`` stiffness modulation of the tethers' stretching
        (open loop).

    Returns
    -------
    SenseChainOutputs
    """
    if mode == "force_rebalance":
        return _rebalanced_outputs(model, drive_amplitude, rebalance_scale_factor, rates,
                                   frequency_hz)
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    mm = modal_model(model)
    r = rate_vector(rates)
    a = _drive_amplitude(drive_amplitude)
    sf = float(scale_factor)
    if not (math.isfinite(sf) and sf != 0.0):
        raise ValueError(f"scale_factor must be a finite non-zero number, got {sf!r}")
    k2 = _modulation(modulation)
    if k2 is not None:
        w = (_modulated_lock(mm, r, -1j * a, k2, False) if frequency_hz is None
             else 2.0 * np.pi * float(frequency_hz))
        f = float(w / (2.0 * np.pi))
        U, A, _ = _modulated_balance(mm, r, w, -1j * a, k2, False)
        A2, A3 = complex(A[1]), complex(A[2])
    else:
        f = drive_lock_frequency(mm, r) if frequency_hz is None else float(frequency_hz)
        sys = gyro_lti(mm, r)[["theta_1", "theta_2", "theta_3"], ["torque_1"]]
        H = np.asarray(control.evalfr(sys, 2j * np.pi * f)).reshape(-1)
        U = -1j * a / H[0]
        A2, A3 = complex(U * H[1]), complex(U * H[2])
    ch, out = open_loop_estimates(A2, A3, sf)
    return SenseChainOutputs(rates=tuple(r.tolist()), frequency_hz=f, theta_2=A2, theta_3=A3,
                             torque_1=complex(U), channels=ch, outputs=out)


def quadrature_controlled_outputs(model: Model, drive_amplitude: float, scale_factor: float,
                                  frequency_hz: float | None = None,
                                  modulation: Sequence[float] | None = None,
                                  phase_error: float = 0.0) -> SenseChainOutputs:
    """Steady open-loop outputs at zero rate with quadrature control.

    The integrators null both quadrature channels with torques in phase with the drive
    displacement, ``torque_j = u_jQ sin phi`` (phasor ``-j u_jQ``, real ``u_jQ``), while the
    drive loop holds ``theta_1 = a sin phi``: with ``H`` the 3 x 3 gains from ``torque_1..3`` to
    ``theta_1..3`` at the lock frequency, ``[A_1, A_2, A_3] = H [U, -j u_2Q, -j u_3Q]`` with
    ``A_1 = -j a`` and ``Im A_2 = Im A_3 = 0``: four real equations for ``Re U, Im U, u_2Q,
    u_3Q``. The in-phase channels ``Re A_k`` then give the remaining bias (the quadrature no
    longer leaks through the tilt's phase). With ``modulation`` (the tethers' stretching, the
    model at its operating point) the same conditions on the real-linear harmonic balance of
    :func:`sense_chain_outputs`.

    ``phase_error`` ``e`` is the PLL's: the electronics' reference ``phi`` lags the drive's
    fundamental, ``theta_1 = a sin(phi + e)`` (``A_1 = -j a e^{j e}``, the drive
    electronics' phase detector output ``atan2(I, Q) = e``). In steady state it is zero; while
    the drive frequency drifts (the type-2 PLL lags a frequency ramp ``w'`` by
    ``e = w' / pll_ki``) the control, nulling the quadrature on the rotated reference, leaves
    the in-phase remainder ``e`` times the quadrature force: the bias gains ``e`` times the
    uncompensated quadrature output.

    Parameters
    ----------
    model : Design or ModalModel
    drive_amplitude : float
        Drive amplitude ``a`` [rad].
    scale_factor : float
        The electronics' calibration [rad per rad/s].
    frequency_hz : float, optional
        Drive frequency [Hz] (default: where the PLL locks with the control on, the drive
        torque real).
    modulation : sequence of 4 floats, optional
        ``K_2`` per coordinate [N m/rad, ..., N/m] (:func:`sense_chain_outputs`).
    phase_error : float
        The PLL's phase error ``e`` [rad] (above).

    Returns
    -------
    SenseChainOutputs
        ``torques``: ``u_2Q``, ``u_3Q`` [N m], the torque amplitudes the control needs.
    """
    mm = modal_model(model)
    a = _drive_amplitude(drive_amplitude)
    sf = float(scale_factor)
    e = float(phase_error)
    if not math.isfinite(e):
        raise ValueError(f"phase_error must be a finite angle [rad], got {phase_error!r}")
    A1 = -1j * a * complex(math.cos(e), math.sin(e))
    k2 = _modulation(modulation)
    if k2 is not None:
        zero = np.zeros(3)
        w = (_modulated_lock(mm, zero, A1, k2, True) if frequency_hz is None
             else 2.0 * np.pi * float(frequency_hz))
        U, A, u = _modulated_balance(mm, zero, w, A1, k2, True)
        ch, out = open_loop_estimates(complex(A[1]), complex(A[2]), sf)
        return SenseChainOutputs(rates=(0.0, 0.0, 0.0), frequency_hz=float(w / (2.0 * np.pi)),
                                 theta_2=complex(A[1]), theta_3=complex(A[2]), torque_1=U,
                                 channels=ch, outputs=out,
                                 torques={"u_2Q": float(u[0]), "u_3Q": float(u[1])})
    sys = gyro_lti(mm)[["theta_1", "theta_2", "theta_3"], ["torque_1", "torque_2", "torque_3"]]

    def solve(w: float) -> tuple[np.ndarray, np.ndarray]:
        H = np.asarray(control.evalfr(sys, 1j * w))
        # x = (Re U, Im U, u2, u3): A = H[:, 0] (x0 + j x1) - j (H[:, 1] x2 + H[:, 2] x3)
        cols = [H[:, 0], 1j * H[:, 0], -1j * H[:, 1], -1j * H[:, 2]]
        M = np.array([[c[0].real for c in cols], [c[0].imag for c in cols],
                      [c[1].imag for c in cols], [c[2].imag for c in cols]])
        x = np.linalg.solve(M, [A1.real, A1.imag, 0.0, 0.0])
        return x, H @ np.array([x[0] + 1j * x[1], -1j * x[2], -1j * x[3]])

    if frequency_hz is None:  # the PLL locks where the drive torque is real (Im U = 0)
        w = _root_near_drive(lambda w: float(solve(w)[0][1]), mm,
                             2.0 * np.pi * drive_lock_frequency(mm), "quadrature-control lock")
    else:
        w = 2.0 * np.pi * float(frequency_hz)
    f = float(w / (2.0 * np.pi))
    x, A = solve(w)
    A2, A3 = complex(A[1]), complex(A[2])
    ch, out = open_loop_estimates(A2, A3, sf)
    return SenseChainOutputs(rates=(0.0, 0.0, 0.0), frequency_hz=f, theta_2=A2, theta_3=A3,
                             torque_1=complex(x[0] + 1j * x[1]), channels=ch, outputs=out,
                             torques={"u_2Q": float(x[2]), "u_3Q": float(x[3])})


def _rebalanced_outputs(model: Model, drive_amplitude: float, k: float | None,
                        rates: Sequence[float], frequency_hz: float | None
                        ) -> SenseChainOutputs:
    """Force-rebalance branch of :func:`sense_chain_outputs`."""
    mm = modal_model(model)
    r = rate_vector(rates)
    a = _drive_amplitude(drive_amplitude)
    if k is None or not (math.isfinite(float(k)) and float(k) != 0.0):
        raise ValueError("force rebalance needs a finite non-zero rebalance_scale_factor, "
                         f"got {k!r}")
    k = float(k)
    sys = gyro_lti(mm, r)[["theta_1", "theta_2", "theta_3"], ["torque_1", "torque_2", "torque_3"]]

    def torques(w: float) -> np.ndarray:
        H = np.asarray(control.evalfr(sys, 1j * w))
        return np.linalg.solve(H, np.array([-1j * a, 0.0, 0.0]))

    if frequency_hz is None:  # the PLL locks where the drive torque is real
        w = _root_near_drive(lambda w: float(np.imag(torques(w)[0])), mm,
                             2.0 * np.pi * drive_lock_frequency(mm, r),  # a close start
                             "force-rebalance lock frequency")
    else:
        w = 2.0 * np.pi * float(frequency_hz)
    U, T2, T3 = (complex(v) for v in torques(w))
    u = {"u_2I": T2.real, "u_2Q": -T2.imag, "u_3I": T3.real, "u_3Q": -T3.imag}
    out = {"rate_2_est": -u["u_3I"] / k, "rate_3_est": u["u_2I"] / k,
           "quadrature_2_est": -u["u_3Q"] / k, "quadrature_3_est": u["u_2Q"] / k}
    return SenseChainOutputs(
        rates=tuple(r.tolist()), frequency_hz=float(w / (2.0 * np.pi)), theta_2=0j, theta_3=0j,
        torque_1=U, channels={"theta_2_I": 0.0, "theta_2_Q": 0.0, "theta_3_I": 0.0,
                              "theta_3_Q": 0.0}, outputs=out, torques=u)


def imperfect_sense_prediction(model: Model, drive_amplitude: float = DRIVE_AMPLITUDE,
                               scale_factor: float | None = None, rate_step: float = 1.0,
                               device=None, mode: str = "open_loop",
                               rebalance_scale_factor: float | None = None,
                               modulation: Sequence[float] | None = None) -> SensePrediction:
    """python-control prediction of the open-loop sense outputs of an (imperfect) device.

    The closed-loop experiment (:mod:`system_examples.experiment`) holds zero rate, steps
    ``rate_2`` to ``W`` and then ``rate_3`` to ``W`` (``rate_2`` stays on). With
    :func:`sense_chain_outputs` at the three constant rates ``(0, 0, 0)``, ``(0, W, 0)``,
    ``(0, W, W)`` (the PLL re-locks at each, :func:`drive_lock_frequency`) this predicts

    * at zero rate: the quadrature outputs ``quadrature_2_est``, ``quadrature_3_est`` and the
      in-phase zero-rate outputs (bias) ``rate_2_est``, ``rate_3_est`` [rad/s], the latter
      with the drive-tilt damping coupling's part in closed form beside them
      (``damping_coupling_bias``, :func:`damping_coupling_outputs`);
    * per step (``"rate_2"``: (0,0,0) -> (0,W,0); ``"rate_3"``: (0,W,0) -> (0,W,W)), with the
      same definitions as :func:`system_examples.loop_analysis.analyse`: ``scale_factor`` (change of
      the stepped axis' estimate / W), ``cross_axis_ratio`` (change of the other axis' estimate
      / W), ``quadrature_change`` (change of the stepped axis' quadrature estimate / W).

    The central derivative at zero rate (``+-W/1000``) is returned as ``small_signal`` (the
    steps differ from it only by the second-order gyroscopic terms). With ``device``
    (:class:`reduced_order.physics.imperfect_device.ImperfectDevice`) the figures of
    :func:`reduced_order.analysis.coupled.analyse` are returned alongside in ``imperfect_analyse``,
    mapped onto the same outputs (``analyse`` numbers the channels by pickoff: its
    theta_2 channel measures ``rate_3``, its theta_3 channel ``rate_2``). Definitions differ:
    ``analyse`` normalises by the complex direct response of the same channel (``cross / direct``
    and ``Re(i r_q / S)``), the electronics by the single real calibration ``scale_factor``; so
    ``quadrature_<k>_est`` ~ ``analyse`` quadrature x ``Re S_k / SF`` and
    ``cross_axis_ratio`` ~ ``analyse`` cross-axis x (scale factor of the other axis).

    Parameters
    ----------
    model : Design or ModalModel
        The reduced-order model (e.g. :func:`reduced_order.models.reductors.imperfect_modal_model`).
    drive_amplitude : float
        Drive amplitude setpoint ``a`` [rad].
    scale_factor : float, optional
        Calibration of the sense electronics [rad per rad/s]; default the in-phase mechanical
        scale factor the loop design uses
        (:func:`~reduced_order.models.baseband.coriolis_response`).
    rate_step : float
        W [rad/s].
    device : ImperfectDevice, optional
        Adds the :func:`reduced_order.analysis.coupled.analyse` comparison.
    mode : {"open_loop", "force_rebalance"}
        Sense mode (:func:`sense_chain_outputs`).
    rebalance_scale_factor : float, optional
        Force rebalance: ``k`` of the estimates [N m s/rad]; default ``g a w`` at the lock
        frequency (as :func:`reduced_order.analysis.loops.design_force_rebalance`, at the natural
        drive frequency).
    modulation : sequence of 4 floats, optional
        With the tethers' stretching (``model`` at its operating point): the ``2 f_D`` stiffness
        amplitudes ``K_2`` [N m/rad, ..., N/m] (:func:`sense_chain_outputs`).

    Returns
    -------
    SensePrediction
    """
    mm = modal_model(model)
    a = float(drive_amplitude)
    sf = float(np.real(coriolis_response(mm, a))) if scale_factor is None else float(scale_factor)
    W = float(rate_step)
    if not (math.isfinite(W) and W != 0.0):
        raise ValueError(f"rate_step must be a finite non-zero rate [rad/s], got {W!r}")
    if mode == "force_rebalance" and rebalance_scale_factor is None:
        rebalance_scale_factor = mm.coriolis_gain(a)
    out_at = lambda rates: sense_chain_outputs(  # noqa: E731
        mm, a, sf, rates, mode=mode, rebalance_scale_factor=rebalance_scale_factor,
        modulation=modulation)
    s0, s2, s23 = out_at((0.0, 0.0, 0.0)), out_at((0.0, W, 0.0)), out_at((0.0, W, W))

    def step_figures(before: SenseChainOutputs, after: SenseChainOutputs, axis: int, size: float,
                     lock: bool = True) -> StepFigures:
        own, other = f"rate_{axis}_est", f"rate_{5 - axis}_est"
        quad = f"quadrature_{axis}_est"
        d = {k: after.outputs[k] - before.outputs[k] for k in SENSE_ESTIMATE_NAMES}
        return StepFigures(scale_factor=d[own] / size, cross_axis_ratio=d[other] / size,
                           quadrature_change=d[quad] / size,
                           lock_frequency_hz=after.frequency_hz if lock else None)

    axes = {"rate_2": step_figures(s0, s2, 2, W), "rate_3": step_figures(s2, s23, 3, W)}
    dw = 1e-3 * W
    small = {}
    for axis, vec in ((2, (0.0, 1.0, 0.0)), (3, (0.0, 0.0, 1.0))):
        plus = out_at(tuple(dw * v for v in vec))
        minus = out_at(tuple(-dw * v for v in vec))
        small[f"rate_{axis}"] = step_figures(minus, plus, axis, 2.0 * dw, lock=False)
    figures = None
    if device is not None:
        from .coupled import analyse as imperfect_analyse

        an = imperfect_analyse(device)
        q2ch, q3ch = an.quadrature_rate  # theta_2 channel (rate_3), theta_3 channel (rate_2)
        c2ch, c3ch = an.cross_axis
        z2ch, z3ch = an.zero_rate_output
        figures = AnalyseFigures(
            drive_hz=an.drive_hz, tilt_split_hz=an.tilt_split_hz, tilt_axis_deg=an.tilt_axis_deg,
            quadrature_rad_s={"quadrature_2_est": q3ch, "quadrature_3_est": q2ch},
            zero_rate_output_rad_s={"rate_2_est": z3ch, "rate_3_est": z2ch},
            # cross_axis of the channel that reads the *other* axis' step
            cross_axis={"rate_2": c2ch, "rate_3": c3ch})
    return SensePrediction(
        mode=mode, scale_factor=sf, rebalance_scale_factor=rebalance_scale_factor,
        drive_amplitude=a, rate_step=W, lock_frequency_hz=s0.frequency_hz,
        zero_rate=dict(s0.outputs), channels_zero_rate=dict(s0.channels), axes=axes,
        small_signal=small, states={"zero": s0.outputs, "rate_2": s2.outputs,
                                    "rate_2_3": s23.outputs},
        imperfect_analyse=figures, damping_coupling_bias=damping_coupling_outputs(mm))
