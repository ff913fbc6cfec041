"""Mode matching: electrostatic tuning of the tilt frequency towards the
drive with a DC bias, its effect on the open-loop scale factor and bandwidth, and a bias loop.

Physics
-------
A common DC bias ``V`` on the four quadrant electrodes under the rotor
(:mod:`reduced_order.physics.electrostatics`) adds the negative stiffness
``K_e(V) = V^2 K_e(1 V)`` on the ROM coordinates (parallel plates, linear in ``V^2``). It
softens the tilt pair (and the bounce) and leaves the drive (rotation about E1, which does not
change the gap) untouched, so the tilt eigenvalue is affine in ``u = V^2``::

    w_T^2(u) = (K_T + u k_e) / M_T,      k_e = K_e(1 V)[theta_2, theta_2] < 0   [N m/rad/V^2],

and the bias that puts the tilt at ``f_D + split`` is, in closed form,

    V^2 = (K_T - M_T (2 pi (f_D + split))^2) / (-k_e).

The tuned reduced model is the symmetric device's :class:`~reduced_order.models.modal_model.
ModalModel` with ``K + V^2 K_e(1 V)`` (:func:`tuned_modal_model`); the damping matrix ``C`` is
kept (the bias changes a stiffness, not the dissipation), so the tuned tilt's quality factor is
``Q_T w_T / w_T0`` and its half-power half-width ``sigma = C_T / (2 M_T)`` stays
``w_T0 / (2 Q_T)`` (8.13 Hz for the paper device with ``Q_T = 1000``). The independent route is
the six-dof coupled solve of :class:`~reduced_order.physics.imperfect_device.ImperfectDevice`
with the electrodes' ``K6`` (rigid rotor on the exact tether dynamic stiffness, Wittrick-
Williams); for the paper device the two tilt frequencies agree to ~4e-9 relative.

Scale factor and bandwidth (conventions of :mod:`reduced_order.analysis.responses`)
-----------------------------------------------------------------------------------
Scale factor: sense amplitude of ``theta_3`` per rad/s of ``rate_2`` with the drive held at
``a sin(w_D t)``::

    S = g a w_D / (M_T (w_T^2 - w_D^2 + j w_D C_T / M_T))                [rad / (rad/s)]

(:func:`scale_factor_closed_form`; ``C_T / M_T = w_T / Q_T'`` with the tuned ``Q_T'``). Far
from match ``|S| ~ g a w_D / (M_T 2 w 2 pi split)`` grows as ``1 / split``; at exact match it is
``g a / C_T``, limited by the damping, and ``S`` is in quadrature with the drive velocity: the
in-phase (``theta_3_I``) channel of :func:`~reduced_order.analysis.responses.sense_response`
vanishes and all the Coriolis signal is in ``theta_3_Q``. A mode-matched readout must demodulate
with the phase of ``S`` (:func:`aligned_sense_path`).

Bandwidth (the definition of :func:`~reduced_order.analysis.responses.bandwidth_hz`: the first
rate frequency at which ``|G / G(0)|`` leaves +-3 dB): of the phase-aligned output, and of the
in-phase channel (:func:`~reduced_order.analysis.responses.sense_bandwidth_hz`). Keeping the two
resonant terms of the baseband path (poles ``-sigma +- j Delta``, ``Delta = w_T - w_D``,
``p = Delta^2 + sigma^2``), the aligned output is ``G / G(0) = p (1 + sigma s / p) / ((s +
sigma)^2 + Delta^2)`` and the in-phase channel the plain second-order ``p / ((s + sigma)^2 +
Delta^2)``. Where the response peaks by more than 3 dB the band ends on the rise (+3 dB; the
forms below take 3 dB as a power ratio of 2, :func:`two_pole_bandwidth_hz` any level)::

    aligned:   w_bw^2 = ((4 p - 7 sigma^2) - sqrt((4 p - 7 sigma^2)^2 - 8 p^2)) / 4
    in-phase:  w_bw^2 = (Delta^2 - sigma^2) - sqrt((Delta^2 - sigma^2)^2 - p^2 / 2)

and otherwise at the -3 dB point (``w^2 = Delta^2 + sqrt(Delta^4 + p^2)`` aligned,
``(Delta^2 - sigma^2) + sqrt((Delta^2 - sigma^2)^2 + p^2)`` in phase). So the bandwidth is
``sqrt(1 - 1/sqrt 2) = 0.54`` times the split far from match and ``sigma`` (aligned,
``f_T0 / (2 Q_T)``) at match: the gain-bandwidth trade. Below a split of about ``2.2 sigma``
(18 Hz for the paper device) the peak falls below 3 dB and the band jumps from the +3 dB point
on the rise to the -3 dB point (15.2 Hz at a 20 Hz split, 17.1 Hz at 10 Hz). The -3 dB point
beyond a peak (``minus_3db_hz``, :func:`control.bandwidth`: ``sqrt(1 + sqrt 2) = 1.554`` x split
far from match) is reported beside it. The two-pole approximation drops the sum-frequency
poles ``-sigma +- j (w_T + w_D)``; it is within 1 % for splits up to 800 Hz (1.7 % at the
untuned 1550 Hz). The exact rational transfer function of the baseband path, evaluated in closed
form (:func:`bandwidth_closed_form_hz`), agrees with python-control on the state-space model to
~1e-12.

Bias loop
---------
A slow loop sets ``u = V^2`` so that the measured split reaches its target and holds it against
a drift of the tilt stiffness (:func:`design_bias_loop`, :func:`simulate_bias_loop`):

* plant: the quasi-static split ``split(u, d) = sqrt((K_T (1 + d) + u k_e) / M_T) / 2 pi - f_D``
  (:class:`SplitPlant`; the stiffness follows the bias instantly), affine in ``u`` for the
  eigenvalue and linearised at the target as ``G0 = d split / d u`` [Hz/V^2];
* split estimator: a first-order lag ``1 / (tau s + 1)`` (a pilot-tone split demodulator's
  low-pass; default ``tau = 0.1 s``, about five sense ring-down times ``2 Q_T / w_T`` so that
  the response it demodulates has settled), sampled every ``T`` (default 10 ms);
* controller: discrete integrator on ``u``, ``u[k+1] = u[k] + K_i T (y[k] - target)`` (one sample
  of computation delay), clamped to ``[0, u_max]`` (``u_max``: 0.9 times the smaller of the
  bounce pull-in and the tilt-instability voltage, squared); the actuation is linearised by
  commanding ``V = sqrt(u)``;
* design: crossover ``w_c = 0.5 / tau`` on the continuous loop ``K_i |G0| / (s (tau s + 1))``,
  margins of the exact sampled loop ``L(z) = K_i T |G0| (1 - a) / ((z - 1)(z - a))``,
  ``a = exp(-T / tau)``, by :func:`control.margin`. The phase reaches -180 deg where
  ``cos(w T) = (1 + a) / 2`` (the hold and the one-sample computation delay), and there
  ``|L| = K_i T |G0|``: the gain margin is ``GM = 1 / (K_i T |G0|)`` in closed form.

Assumptions: linear parallel-plate electrostatics about the operating gap (the static sag of the
rotor under the common bias, reported, would soften the tilt further; a loop that measures the
split absorbs it); the drive is held at its natural frequency; the tilt pair stays degenerate
(symmetric quadrant pads).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np

from ..constants import DRIVE_AMPLITUDE
from ..models.baseband import coriolis_response, sense_baseband
from ..models.modal_model import ModalModel
from ..models.reductors import symmetric_modal_model
from ..physics.design import Design
from ..physics.electrostatics import Electrodes, electrostatic_stiffness
from ..physics.imperfect_device import ImperfectDevice, analyse_frequencies
from ..results import Result
from .responses import (
    band_edge_hz,
    bandwidth_hz,
    mechanical_scale_factor,
    minus_3db_hz,
    sense_bandwidth_hz,
)

__all__ = [
    "DEFAULT_SPLITS_HZ", "MODE_MATCHING_PNG", "TiltTuning", "BiasSolution", "TuningPoint",
    "SplitPlant", "BiasLoopDesign", "BiasLoopRun", "ModeMatching",
    "tilt_tuning", "bias_for_split", "tuned_modal_model", "coupled_frequencies_hz",
    "scale_factor_closed_form", "aligned_sense_path", "bandwidth_closed_form_hz",
    "two_pole_bandwidth_hz", "tuning_point", "mode_matching_table", "split_plant",
    "design_bias_loop", "simulate_bias_loop", "mode_matching", "plot_mode_matching",
]

TWO_PI = 2.0 * math.pi
#: target splits of the default table [Hz] (the untuned device is always the first row)
DEFAULT_SPLITS_HZ = (800.0, 400.0, 200.0, 100.0, 50.0, 20.0, 10.0, 5.0, 1.0, 0.0)
#: file name of the figure
MODE_MATCHING_PNG = "modematch.png"
#: relative |Re S| / |S| below which the in-phase channel counts as vanished (exact match)
_IN_PHASE_FLOOR = 1e-9
#: largest safe bias as a fraction of the smaller instability voltage
_BIAS_SAFETY = 0.9


# ------------------------------------------------------------------------------ the tuning
@dataclass(frozen=True)
class TiltTuning(Result):
    """The electrostatic tuning coefficients of a design and electrode geometry (SI).

    Attributes
    ----------
    drive_hz, tilt_hz : float
        Untuned drive and tilt natural frequencies of the reduced model [Hz].
    split_hz : float
        Untuned split ``f_T - f_D`` [Hz].
    tilt_mass : float
        ``M_T`` [kg m^2].
    tilt_stiffness : float
        Untuned ``K_T`` [N m/rad].
    tilt_softening_per_v2 : float
        ``k_e``, the tilt stiffness added per V^2 of common bias (negative) [N m/rad/V^2].
    bounce_softening_per_v2 : float
        The same on the bounce [N/m/V^2].
    pull_in_voltage : float
        Parallel-plate bounce pull-in of the common bias on the tethers (rest gap) [V].
    tilt_instability_voltage : float
        Bias at which the linear tilt stiffness vanishes, ``sqrt(K_T / -k_e)`` [V].
    static_sag_per_v2 : float
        Static bounce sag of the rotor per V^2 [m/V^2].
    gap : float
        Electrode gap [m].
    """

    drive_hz: float
    tilt_hz: float
    split_hz: float
    tilt_mass: float
    tilt_stiffness: float
    tilt_softening_per_v2: float
    bounce_softening_per_v2: float
    pull_in_voltage: float
    tilt_instability_voltage: float
    static_sag_per_v2: float
    gap: float

    @property
    def bias_limit(self) -> float:
        """The smaller of the pull-in and tilt-instability voltages [V]."""
        return min(self.pull_in_voltage, self.tilt_instability_voltage)


def _unit_bias(electrodes: Electrodes | None) -> Electrodes:
    el = electrodes or Electrodes()
    return el.replace(bias=1.0)


def tilt_tuning(design: Design, electrodes: Electrodes | None = None) -> TiltTuning:
    """Electrostatic tilt softening per V^2 and the instability voltages of a design.

    Parameters
    ----------
    design : Design
        The device.
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` (): four 80-degree quadrant pads, gap
        2 um); its bias is ignored (a common bias is applied).

    Returns
    -------
    TiltTuning

    Raises
    ------
    ValueError
        When the electrodes soften the two tilt axes differently (the common bias would split
        the tilt pair, which this analysis does not treat) or not at all.
    """
    el = _unit_bias(electrodes)
    es = electrostatic_stiffness(el, design)
    mm = symmetric_modal_model(design)
    k2, k3 = es["k_tilt"]
    if not (k2 < 0.0 and k3 < 0.0):
        raise ValueError("the electrodes do not soften the tilt modes (no facing area)")
    if abs(k2 - k3) > 1e-9 * abs(k2):
        raise ValueError(f"the electrodes soften the two tilt axes differently ({k2:.6g} vs "
                         f"{k3:.6g} N m/rad per V^2): a common bias would split the tilt pair")
    f = mm.natural_frequencies_hz
    KT = float(mm.stiffness[1])
    return TiltTuning(drive_hz=float(f[0]), tilt_hz=float(f[1]), split_hz=float(f[1] - f[0]),
                      tilt_mass=float(mm.mass[1]), tilt_stiffness=KT,
                      tilt_softening_per_v2=float(k2),
                      bounce_softening_per_v2=float(es["k_bounce"]),
                      pull_in_voltage=float(es["pull_in_voltage"]),
                      tilt_instability_voltage=math.sqrt(KT / -k2),
                      static_sag_per_v2=float(es["static_sag"]), gap=float(el.gap))


@dataclass(frozen=True)
class BiasSolution(Result):
    """The common bias that puts the tilt at a target split (closed form).

    Attributes
    ----------
    target_split_hz : float
        Requested ``f_T - f_D`` [Hz].
    bias : float
        Common bias ``V`` [V].
    bias_squared : float
        ``u = V^2`` [V^2].
    tilt_hz : float
        Tuned tilt frequency of the reduced model [Hz].
    pull_in_margin : float
        ``V / V_pull-in`` (bounce parallel-plate pull-in) [1].
    tilt_instability_margin : float
        ``V / V_tilt`` (linear tilt stiffness zero) [1].
    static_sag : float
        Static bounce sag under the bias [m].
    static_sag_fraction : float
        ``static_sag / gap`` [1] (the linear model takes the gap as the operating gap).
    tuning : TiltTuning
        The coefficients used.
    """

    target_split_hz: float
    bias: float
    bias_squared: float
    tilt_hz: float
    pull_in_margin: float
    tilt_instability_margin: float
    static_sag: float
    static_sag_fraction: float
    tuning: TiltTuning


def bias_for_split(design: Design, target_split_hz: float,
                   electrodes: Electrodes | None = None) -> BiasSolution:
    """The common bias that tunes the tilt to ``f_D + target_split_hz`` (module docstring).

    ``V^2 = (K_T - M_T (2 pi (f_D + split))^2) / (-k_e)`` with ``k_e`` the tilt softening per
    V^2 (:func:`tilt_tuning`).

    Parameters
    ----------
    design : Design
        The device.
    target_split_hz : float
        Target ``f_T - f_D`` [Hz], from 0 (matched) to the untuned split.
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).

    Returns
    -------
    BiasSolution

    Raises
    ------
    ValueError
        A target that is not finite, negative (the tilt below the drive), above the untuned split
        (a bias only softens), an untuned tilt already below the drive, or a bias at or beyond
        pull-in (or the tilt instability); the message reports the pull-in margin.
    """
    target = float(target_split_hz)
    if not math.isfinite(target):
        raise ValueError(f"target split must be a finite number of Hz, got {target_split_hz!r}")
    t = tilt_tuning(design, electrodes)
    if t.split_hz < 0.0:
        raise ValueError(f"the untuned tilt ({t.tilt_hz:.2f} Hz) already lies below the drive "
                         f"({t.drive_hz:.2f} Hz): an electrostatic bias only softens the tilt "
                         "further, it cannot match the modes")
    if target < 0.0:
        raise ValueError(f"target split {target:g} Hz is negative: the tilt would fall below the "
                         f"drive ({t.drive_hz:.2f} Hz); mode matching stops at 0 Hz")
    # the untuned split itself (to rounding of the frequencies) is the zero bias
    if target > t.split_hz * (1.0 + 1e-12) + 1e-9:
        raise ValueError(f"target split {target:g} Hz is above the untuned split "
                         f"{t.split_hz:.4f} Hz: an electrostatic bias only softens the tilt")
    w_target = TWO_PI * (t.drive_hz + target)
    u = max(0.0, (t.tilt_stiffness - t.tilt_mass * w_target**2) / -t.tilt_softening_per_v2)
    V = math.sqrt(u)
    margin = V / t.pull_in_voltage
    if V >= t.pull_in_voltage or V >= t.tilt_instability_voltage:
        raise ValueError(f"target split {target:g} Hz needs a bias of {V:.4g} V, beyond the "
                         f"pull-in voltage {t.pull_in_voltage:.4g} V (pull-in margin V/V_pi = "
                         f"{margin:.3f}; tilt instability at {t.tilt_instability_voltage:.4g} V)")
    tilt_hz = math.sqrt((t.tilt_stiffness + u * t.tilt_softening_per_v2) / t.tilt_mass) / TWO_PI
    sag = u * t.static_sag_per_v2
    return BiasSolution(target_split_hz=target, bias=V, bias_squared=u, tilt_hz=tilt_hz,
                        pull_in_margin=margin,
                        tilt_instability_margin=V / t.tilt_instability_voltage,
                        static_sag=sag, static_sag_fraction=sag / t.gap, tuning=t)


def tuned_modal_model(design: Design, bias: float,
                      electrodes: Electrodes | None = None) -> ModalModel:
    """The symmetric device's reduced model with the electrodes' stiffness at a common bias.

    ``K = K_0 + V^2 K_e(1 V)`` on the ROM coordinates; mass, damping (the damping coefficient is
    not changed by the bias) and couplings as the untuned model.

    Parameters
    ----------
    design : Design
        The device.
    bias : float
        Common DC bias of the electrodes [V].
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).

    Returns
    -------
    ModalModel
    """
    nominal = symmetric_modal_model(design)
    if bias == 0.0:
        return nominal
    K4 = electrostatic_stiffness(_unit_bias(electrodes), design)["K4"]
    return dataclasses.replace(nominal,
                               stiffness_matrix=nominal.stiffness_matrix + bias**2 * K4)


def coupled_frequencies_hz(design: Design, bias: float,
                           electrodes: Electrodes | None = None) -> dict[str, float]:
    """Drive, tilt pair and bounce frequencies of the six-dof coupled device at a bias [Hz].

    The independent route: :class:`~reduced_order.physics.imperfect_device.ImperfectDevice`
    with the electrodes' ``K6`` (:func:`~reduced_order.physics.imperfect_device.
    analyse_frequencies`).

    Parameters
    ----------
    design : Design
        The device.
    bias : float
        Common DC bias [V].
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).

    Returns
    -------
    dict
        ``drive``, ``tilt_low``, ``tilt_high``, ``bounce`` [Hz].
    """
    el = (electrodes or Electrodes()).replace(bias=float(bias))
    K6 = electrostatic_stiffness(el, design)["K6"]
    f = analyse_frequencies(ImperfectDevice(design, extra_stiffness=K6))
    return {k: float(v) / TWO_PI for k, v in f.items()}


# ------------------------------------------------------------------------------ responses
def scale_factor_closed_form(model: ModalModel, drive_amplitude: float = DRIVE_AMPLITUDE
                             ) -> complex:
    """``S = g a w_D / (M_T (w_T^2 - w_D^2 + j w_D C_T / M_T))`` from the model's diagonals.

    Parameters
    ----------
    model : ModalModel
        The (tuned) reduced model.
    drive_amplitude : float
        Drive amplitude ``a`` [rad].

    Returns
    -------
    complex
        ``S``, ``theta_3 = Re(S e^{j w_D t})`` per rad/s of ``rate_2`` [rad/(rad/s)].
    """
    M, K, C = model.mass, model.stiffness, model.damping
    wD = math.sqrt(K[0] / M[0])
    wT2 = K[2] / M[2]
    return complex(model.coriolis_gain(drive_amplitude, wD)
                   / (M[2] * (wT2 - wD**2 + 1j * wD * C[2] / M[2])))


def aligned_sense_path(model: ModalModel, drive_amplitude: float = DRIVE_AMPLITUDE
                       ) -> control.StateSpace:
    """The baseband sense path ``rate_2 -> theta_3`` demodulated with the phase of ``S``.

    ``y = theta_3_I cos(phi) - theta_3_Q sin(phi) = Re(z e^{-j phi})``, ``phi = arg S``: its DC
    gain is ``|S|`` (the in-phase channel's is ``Re S``, zero at match).

    Parameters
    ----------
    model : ModalModel
        The (tuned) reduced model.
    drive_amplitude : float
        Drive amplitude [rad].

    Returns
    -------
    control.StateSpace
        SISO, rad per rad/s.
    """
    S = coriolis_response(model, drive_amplitude)
    phi = math.atan2(S.imag, S.real)
    path = sense_baseband(model, drive_amplitude)[["theta_3_I", "theta_3_Q"], ["rate_2"]]
    return control.ss([], [], [], [[math.cos(phi), -math.sin(phi)]]) * path


def bandwidth_closed_form_hz(model: ModalModel, aligned: bool = True, db: float = 3.0) -> float:
    """Rate bandwidth from the exact baseband transfer function written out [Hz].

    With ``H(s) = 1 / (M_T s^2 + C_T s + K_T)`` and ``Z(s) = g a w_D H(s + j w_D)`` (the complex
    envelope of the sense angle), the demodulated output with reference phase ``phi`` has the
    transfer function ``G(s) = (e^{-j phi} Z(s) + e^{j phi} g a w_D H(s - j w_D)) / 2``;
    ``phi = arg S`` (aligned) or 0 (in-phase channel ``theta_3_I``). The first frequency at which
    ``|G(j w) / G(0)|`` leaves ``+-db`` dB (the definition of
    :func:`~reduced_order.analysis.responses.bandwidth_hz`) is bracketed on a dense grid and
    refined by Brent's method
    (:func:`~reduced_order.analysis.responses.band_edge_hz`). Independent of python-control's
    state space.

    Parameters
    ----------
    model : ModalModel
        The (tuned) reduced model.
    aligned : bool
        Phase-aligned output (True) or the in-phase channel (False).
    db : float
        Half-width of the band [dB].

    Returns
    -------
    float
        Bandwidth [Hz]; ``nan`` when the in-phase DC gain vanishes (exact match).
    """
    M, K, C = model.mass[2], model.stiffness[2], model.damping[2]
    wD = math.sqrt(model.stiffness[0] / model.mass[0])

    def H(s: np.ndarray) -> np.ndarray:
        return 1.0 / (M * s * s + C * s + K)

    S0 = complex(H(np.array(1j * wD)))
    phi = math.atan2(S0.imag, S0.real) if aligned else 0.0
    rot = complex(math.cos(phi), -math.sin(phi))

    def G(f_hz: np.ndarray) -> np.ndarray:
        s = 1j * TWO_PI * np.asarray(f_hz, dtype=float)
        return 0.5 * (rot * H(s + 1j * wD) + rot.conjugate() * H(s - 1j * wD))

    if abs(complex(G(np.array(0.0)))) <= _IN_PHASE_FLOOR * abs(S0):
        return math.nan
    delta = abs(math.sqrt(K / M) - wD)
    sigma = C / (2.0 * M)
    w = np.geomspace(1e-4 * (delta + sigma), 20.0 * (delta + sigma) + 1.0, 20001)
    return band_edge_hz(G, w / TWO_PI, db)


def two_pole_bandwidth_hz(split_hz: float, sigma_hz: float, aligned: bool = True,
                          db: float = 3.0) -> float:
    """Bandwidth (gain within ``+-db`` dB of DC) of the two resonant baseband poles
    ``-sigma +- j Delta`` [Hz].

    With ``p = Delta^2 + sigma^2`` and the power ratio ``c = 10^(db/10)`` (``c = 2`` in the
    module docstring's forms): where the response peaks by more than ``db``, the ``+db`` point on
    the rise, aligned ``w^2 = (b - sqrt(b^2 - 4 c (c - 1) p^2)) / (2 c)``,
    ``b = 2 c p - (4 c - 1) sigma^2``, in-phase channel
    ``w^2 = (Delta^2 - sigma^2) - sqrt((Delta^2 - sigma^2)^2 - (1 - 1/c) p^2)``
    (``sqrt(1 - 1/sqrt c) Delta = 0.540 Delta`` far from match); otherwise the ``-db`` point,
    aligned ``w^2 = (b' + sqrt(b'^2 + 4 (c - 1) p^2)) / 2``, ``b' = 2 p - (4 - c) sigma^2``
    (``sigma`` at match), in-phase ``w^2 = (Delta^2 - sigma^2) + sqrt((Delta^2 - sigma^2)^2 +
    (c - 1) p^2)``.

    Parameters
    ----------
    split_hz : float
        ``Delta / 2 pi`` [Hz].
    sigma_hz : float
        ``sigma / 2 pi = C_T / (4 pi M_T)`` [Hz].
    aligned : bool
        Phase-aligned output or the in-phase channel.
    db : float
        Half-width of the band [dB].

    Returns
    -------
    float
        Bandwidth [Hz].
    """
    d2, s2 = split_hz**2, sigma_hz**2
    p = d2 + s2
    c = 10 ** (abs(db) / 10.0)
    if aligned:
        b = 2.0 * c * p - (4.0 * c - 1.0) * s2
        disc = b * b - 4.0 * c * (c - 1.0) * p * p
        if b > 0.0 and disc >= 0.0:
            return math.sqrt((b - math.sqrt(disc)) / (2.0 * c))
        b = 2.0 * p - (4.0 - c) * s2
        return math.sqrt((b + math.sqrt(b * b + 4.0 * (c - 1.0) * p * p)) / 2.0)
    b = d2 - s2
    disc = b * b - (1.0 - 1.0 / c) * p * p
    if b > 0.0 and disc >= 0.0:
        return math.sqrt(b - math.sqrt(disc))
    return math.sqrt(b + math.sqrt(b * b + (c - 1.0) * p * p))


@dataclass(frozen=True)
class TuningPoint(Result):
    """One row of the mode-matching table (SI; scale factors in rad of tilt per rad/s).

    Attributes
    ----------
    target_split_hz : float or None
        Requested split (None: the untuned device) [Hz].
    bias : float
        Common bias [V].
    tilt_hz : float
        Tuned tilt frequency, reduced model (closed form) [Hz].
    split_hz : float
        ``f_T - f_D`` of the reduced model [Hz].
    coupled_drive_hz, coupled_tilt_hz : float
        Drive and mean tilt frequency of the six-dof coupled route [Hz].
    coupled_split_hz : float
        Their difference [Hz].
    route_difference : float
        ``coupled tilt / closed-form tilt - 1`` [1].
    scale_factor : float
        ``|S|`` [rad/(rad/s)].
    scale_factor_in_phase : float
        ``Re S`` (the ``theta_3_I`` channel) [rad/(rad/s)].
    scale_factor_phase_deg : float
        ``arg S`` relative to the drive velocity [deg].
    scale_factor_gain : float
        ``|S| / |S_untuned|`` [1].
    scale_factor_closed_form : float
        ``|S|`` of :func:`scale_factor_closed_form` [rad/(rad/s)].
    bandwidth_hz : float
        Rate bandwidth of the phase-aligned output
        (:func:`~reduced_order.analysis.responses.bandwidth_hz`, python-control: the gain within
        +-3 dB of DC) [Hz].
    minus_3db_hz : float
        The aligned output's -3 dB point (:func:`control.bandwidth`), beyond the split peak
        while the response peaks [Hz].
    bandwidth_in_phase_hz : float
        :func:`~reduced_order.analysis.responses.sense_bandwidth_hz` (``theta_3_I``); ``nan``
        at exact match, where that channel's DC gain vanishes [Hz].
    bandwidth_ratio : float
        ``bandwidth_hz`` / untuned [1].
    bandwidth_closed_form_hz : float
        :func:`bandwidth_closed_form_hz` (aligned) [Hz].
    bandwidth_two_pole_hz : float
        :func:`two_pole_bandwidth_hz` (aligned) [Hz].
    tilt_quality_factor : float
        ``sqrt(K_T M_T) / C_T`` of the tuned tilt [1].
    pull_in_margin : float
        ``V / V_pull-in`` [1].
    static_sag_fraction : float
        Static sag / gap [1].
    """

    target_split_hz: float | None
    bias: float
    tilt_hz: float
    split_hz: float
    coupled_drive_hz: float
    coupled_tilt_hz: float
    coupled_split_hz: float
    route_difference: float
    scale_factor: float
    scale_factor_in_phase: float
    scale_factor_phase_deg: float
    scale_factor_gain: float
    scale_factor_closed_form: float
    bandwidth_hz: float
    minus_3db_hz: float
    bandwidth_in_phase_hz: float
    bandwidth_ratio: float
    bandwidth_closed_form_hz: float
    bandwidth_two_pole_hz: float
    tilt_quality_factor: float
    pull_in_margin: float
    static_sag_fraction: float


def _responses(model: ModalModel, drive_amplitude: float
               ) -> tuple[complex, float, float, float]:
    """``(S, aligned bandwidth, aligned -3 dB point, in-phase bandwidth)``: responses.py where
    the in-phase channel exists, the same closed form (coriolis_response) and the aligned path
    at exact match."""
    S = coriolis_response(model, drive_amplitude)
    if abs(S.real) > _IN_PHASE_FLOOR * abs(S):
        S = mechanical_scale_factor(model, drive_amplitude).complex_amplitude
        bw_in = sense_bandwidth_hz(model, drive_amplitude)
    else:
        bw_in = math.nan
    path = aligned_sense_path(model, drive_amplitude)
    return S, bandwidth_hz(path), minus_3db_hz(path), bw_in


def tuning_point(design: Design, target_split_hz: float | None,
                 electrodes: Electrodes | None = None,
                 drive_amplitude: float = DRIVE_AMPLITUDE,
                 reference: tuple[float, float] | None = None) -> TuningPoint:
    """Bias, frequencies (two routes), scale factor and bandwidth at one target split.

    Parameters
    ----------
    design : Design
        The device.
    target_split_hz : float or None
        Target split [Hz]; None: the untuned device (zero bias).
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    drive_amplitude : float
        Drive amplitude [rad].
    reference : (float, float), optional
        Untuned ``(|S|, bandwidth_hz)`` for the ratios (default: computed).

    Returns
    -------
    TuningPoint
    """
    if target_split_hz is None:
        tilt_tuning(design, electrodes)  # validates the electrodes
        V, margin, sag = 0.0, 0.0, 0.0
    else:
        sol = bias_for_split(design, target_split_hz, electrodes)
        V, margin, sag = sol.bias, sol.pull_in_margin, sol.static_sag_fraction
    mm = tuned_modal_model(design, V, electrodes)
    f = mm.natural_frequencies_hz
    fc = coupled_frequencies_hz(design, V, electrodes)
    tilt_c = 0.5 * (fc["tilt_low"] + fc["tilt_high"])
    S, bw, m3, bw_in = _responses(mm, drive_amplitude)
    if reference is None:
        if target_split_hz is None:
            reference = (abs(S), bw)
        else:
            S0, bw0, _, _ = _responses(symmetric_modal_model(design), drive_amplitude)
            reference = (abs(S0), bw0)
    sigma_hz = mm.damping[2] / (2.0 * mm.mass[2]) / TWO_PI
    return TuningPoint(
        target_split_hz=None if target_split_hz is None else float(target_split_hz), bias=V,
        tilt_hz=float(f[2]), split_hz=float(f[2] - f[0]), coupled_drive_hz=fc["drive"],
        coupled_tilt_hz=tilt_c, coupled_split_hz=tilt_c - fc["drive"],
        route_difference=tilt_c / float(f[2]) - 1.0, scale_factor=abs(S),
        scale_factor_in_phase=S.real, scale_factor_phase_deg=math.degrees(math.atan2(S.imag,
                                                                                     S.real)),
        scale_factor_gain=abs(S) / reference[0],
        scale_factor_closed_form=abs(scale_factor_closed_form(mm, drive_amplitude)),
        bandwidth_hz=bw, minus_3db_hz=m3, bandwidth_in_phase_hz=bw_in,
        bandwidth_ratio=bw / reference[1],
        bandwidth_closed_form_hz=bandwidth_closed_form_hz(mm, aligned=True),
        bandwidth_two_pole_hz=two_pole_bandwidth_hz(float(f[2] - f[0]), sigma_hz, aligned=True),
        tilt_quality_factor=float(math.sqrt(mm.stiffness[2] * mm.mass[2]) / mm.damping[2]),
        pull_in_margin=margin, static_sag_fraction=sag)


def mode_matching_table(design: Design, splits_hz: Sequence[float] = DEFAULT_SPLITS_HZ,
                        electrodes: Electrodes | None = None,
                        drive_amplitude: float = DRIVE_AMPLITUDE) -> list[TuningPoint]:
    """The untuned device and one :func:`tuning_point` per target split.

    Parameters
    ----------
    design : Design
        The device.
    splits_hz : sequence of float
        Target splits [Hz] (each from 0 to the untuned split).
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    drive_amplitude : float
        Drive amplitude [rad].

    Returns
    -------
    list of TuningPoint
        The untuned row first.
    """
    untuned = tuning_point(design, None, electrodes, drive_amplitude)
    ref = (untuned.scale_factor, untuned.bandwidth_hz)
    return [untuned] + [tuning_point(design, float(s), electrodes, drive_amplitude, ref)
                        for s in splits_hz]


# ------------------------------------------------------------------------------ bias loop
@dataclass(frozen=True)
class SplitPlant(Result):
    """Quasi-static split as a function of ``u = V^2`` and a relative tilt-stiffness drift.

    Attributes
    ----------
    drive_hz : float
        Drive frequency (unchanged by the bias) [Hz].
    tilt_mass : float
        ``M_T`` [kg m^2].
    tilt_stiffness : float
        Untuned mechanical ``K_T`` [N m/rad].
    tilt_softening_per_v2 : float
        ``k_e`` [N m/rad/V^2].
    """

    drive_hz: float
    tilt_mass: float
    tilt_stiffness: float
    tilt_softening_per_v2: float

    def split_hz(self, u: float | np.ndarray, drift: float | np.ndarray = 0.0
                 ) -> float | np.ndarray:
        """``sqrt((K_T (1 + drift) + u k_e) / M_T) / 2 pi - f_D`` [Hz].

        Parameters
        ----------
        u : float or ndarray
            ``V^2`` [V^2].
        drift : float or ndarray
            Relative change of the mechanical tilt stiffness [1].
        """
        lam = (self.tilt_stiffness * (1.0 + drift) + u * self.tilt_softening_per_v2) \
            / self.tilt_mass
        return np.sqrt(lam) / TWO_PI - self.drive_hz

    def gain_hz_per_v2(self, u: float) -> float:
        """``d split / d u = k_e / (4 pi M_T w_T(u))`` [Hz/V^2].

        Parameters
        ----------
        u : float
            ``V^2`` [V^2].
        """
        wT = TWO_PI * (float(self.split_hz(u)) + self.drive_hz)
        return self.tilt_softening_per_v2 / (2.0 * TWO_PI * self.tilt_mass * wT)

    def u_for_split(self, split_hz: float, drift: float = 0.0) -> float:
        """The ``u`` that gives ``split_hz`` at a drift [V^2].

        Parameters
        ----------
        split_hz : float
            Target split [Hz].
        drift : float
            Relative change of the mechanical tilt stiffness [1].
        """
        w = TWO_PI * (self.drive_hz + split_hz)
        return (self.tilt_stiffness * (1.0 + drift) - self.tilt_mass * w * w) \
            / -self.tilt_softening_per_v2


def split_plant(design: Design, electrodes: Electrodes | None = None) -> SplitPlant:
    """The :class:`SplitPlant` of a design and electrode geometry.

    Parameters
    ----------
    design : Design
        The device.
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    """
    t = tilt_tuning(design, electrodes)
    return SplitPlant(t.drive_hz, t.tilt_mass, t.tilt_stiffness, t.tilt_softening_per_v2)


@dataclass(frozen=True, eq=False)
class BiasLoopDesign(Result):
    """The bias loop's design (module docstring, "Bias loop").

    Attributes
    ----------
    plant : SplitPlant
        Quasi-static split.
    target_split_hz : float
        Setpoint [Hz].
    target_bias : float
        Bias at the setpoint (no drift) [V].
    plant_gain_hz_per_v2 : float
        ``G0 = d split / d u`` at the setpoint [Hz/V^2].
    estimator_time_constant : float
        ``tau`` of the split estimator [s].
    sample_period : float
        ``T`` [s].
    integral_gain : float
        ``K_i`` [V^2 / (Hz s)].
    design_crossover_hz : float
        Continuous-loop crossover the gain was chosen for [Hz].
    u_max : float
        Upper clamp of ``V^2`` [V^2].
    loop : control.TransferFunction
        Sampled loop ``L(z)`` (negative feedback ``1 + L``).
    gain_margin : float
        :func:`control.margin` [1].
    gain_margin_db : float
        [dB].
    gain_margin_closed_form : float
        ``1 / (K_i T |G0|)`` [1].
    phase_margin_deg : float
        :func:`control.margin` [deg].
    crossover_hz : float
        Gain crossover of ``L`` [Hz].
    phase_crossover_hz : float
        Phase crossover of ``L`` [Hz] (closed form ``arccos((1 + a) / 2) / (2 pi T)``).
    """

    plant: SplitPlant
    target_split_hz: float
    target_bias: float
    plant_gain_hz_per_v2: float
    estimator_time_constant: float
    sample_period: float
    integral_gain: float
    design_crossover_hz: float
    u_max: float
    loop: control.TransferFunction = field(repr=False)
    gain_margin: float
    gain_margin_db: float
    gain_margin_closed_form: float
    phase_margin_deg: float
    crossover_hz: float
    phase_crossover_hz: float

    def to_dict(self) -> dict:
        """JSON-ready summary (without the transfer function)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name not in ("loop", "plant")}
        out["plant"] = self.plant.to_dict()
        return out


def design_bias_loop(design: Design, target_split_hz: float = 10.0,
                     electrodes: Electrodes | None = None,
                     estimator_time_constant: float = 0.1, sample_period: float = 0.01,
                     crossover_ratio: float = 0.5) -> BiasLoopDesign:
    """Integral bias loop on ``u = V^2`` for a target split, with its margins.

    Parameters
    ----------
    design : Design
        The device.
    target_split_hz : float
        Setpoint [Hz] (reachable: :func:`bias_for_split`).
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    estimator_time_constant : float
        Split estimator lag ``tau`` [s].
    sample_period : float
        Bias update period ``T`` [s].
    crossover_ratio : float
        Design crossover ``w_c tau`` of the continuous loop [1].

    Returns
    -------
    BiasLoopDesign
    """
    for name, v in (("estimator_time_constant", estimator_time_constant),
                    ("sample_period", sample_period), ("crossover_ratio", crossover_ratio)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be a finite positive number, got {v!r}")
    sol = bias_for_split(design, target_split_hz, electrodes)
    plant = split_plant(design, electrodes)
    tau, T = float(estimator_time_constant), float(sample_period)
    G0 = plant.gain_hz_per_v2(sol.bias_squared)
    wc = crossover_ratio / tau
    Ki = wc * math.sqrt(1.0 + (wc * tau) ** 2) / abs(G0)
    a = math.exp(-T / tau)
    k = Ki * T * abs(G0) * (1.0 - a)
    L = control.tf([k], [1.0, -(1.0 + a), a], T)
    # control.margin on a dense response up to the Nyquist frequency (its polynomial method
    # warns about the accuracy of this lightly damped discrete loop)
    nyquist = math.pi / T
    w = np.unique(np.concatenate([np.geomspace(1e-3 * wc, nyquist, 1500),
                                  np.linspace(0.5 * wc, min(20.0 * wc, nyquist), 1500)]))
    resp = control.frequency_response(L, w)
    mag = np.abs(np.asarray(resp.complex).ravel())
    phase = np.degrees(np.unwrap(np.angle(np.asarray(resp.complex).ravel())))
    gm, pm, wpc, wgc = control.margin(mag, phase, w)
    gm, pm = float(gm), float(pm)
    return BiasLoopDesign(
        plant=plant, target_split_hz=float(target_split_hz), target_bias=sol.bias,
        plant_gain_hz_per_v2=G0, estimator_time_constant=tau, sample_period=T, integral_gain=Ki,
        design_crossover_hz=wc / TWO_PI,
        u_max=(_BIAS_SAFETY * sol.tuning.bias_limit) ** 2, loop=L, gain_margin=gm,
        gain_margin_db=20.0 * math.log10(gm) if math.isfinite(gm) and gm > 0 else math.inf,
        gain_margin_closed_form=1.0 / (Ki * T * abs(G0)), phase_margin_deg=pm,
        crossover_hz=float(wgc) / TWO_PI, phase_crossover_hz=float(wpc) / TWO_PI)


@dataclass(frozen=True, eq=False)
class BiasLoopRun(Result):
    """A simulated run of the bias loop: acquisition from zero bias, then a drift step.

    Attributes
    ----------
    time : ndarray
        Sample instants ``k T`` [s].
    split_hz : ndarray
        True split held over each sample [Hz].
    measured_split_hz : ndarray
        Estimator output [Hz].
    bias : ndarray
        Commanded bias ``sqrt(u)`` [V].
    drift : float
        Relative tilt-stiffness step [1].
    drift_time : float
        Instant of the step [s].
    tolerance_hz : float
        Band around the target for the settling times [Hz].
    settling_time : float
        Last entry into the band before the drift, from t = 0 [s] (inf: never).
    drift_settling_time : float
        Last entry into the band after the drift, from the drift [s] (inf: never).
    drift_peak_hz : float
        Largest ``|split - target|`` after the drift [Hz].
    drift_open_loop_hz : float
        Split change the drift would cause at a fixed bias [Hz].
    final_error_hz : float
        ``split - target`` at the end [Hz].
    linear_drift_difference : float
        Largest ``|simulated - linear|`` error after the drift, relative to
        ``|drift_open_loop_hz|`` [1] (linear: the sampled closed loop's sensitivity,
        :func:`control.forced_response`).
    saturated : bool
        Whether the clamp on ``u`` was ever active.
    peak_bias : float
        Largest commanded bias (the acquisition overshoot) [V].
    acquisition_min_split_hz : float
        Smallest true split before the drift (negative: the tilt swung below the drive while
        the loop acquired from zero bias) [Hz].
    """

    time: np.ndarray = field(repr=False)
    split_hz: np.ndarray = field(repr=False)
    measured_split_hz: np.ndarray = field(repr=False)
    bias: np.ndarray = field(repr=False)
    drift: float
    drift_time: float
    tolerance_hz: float
    settling_time: float
    drift_settling_time: float
    drift_peak_hz: float
    drift_open_loop_hz: float
    final_error_hz: float
    linear_drift_difference: float
    saturated: bool
    peak_bias: float
    acquisition_min_split_hz: float

    def summary(self) -> dict:
        """The scalar figures (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in ("time", "split_hz", "measured_split_hz", "bias")}


def _last_entry(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    outside = np.nonzero(np.abs(err) > tol)[0]
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    return math.inf if i + 1 >= t.size else float(t[i + 1])


def simulate_bias_loop(loop: BiasLoopDesign, duration: float = 6.0, drift: float = -1e-3,
                       drift_time: float = 3.0, tolerance_hz: float = 0.1) -> BiasLoopRun:
    """Run the sampled bias loop on the quasi-static (nonlinear) split plant.

    Exact for the sampled-data loop: over each period the bias is held, the true split is
    constant and the first-order estimator is integrated exactly,
    ``y[k+1] = a y[k] + (1 - a) split[k]``; ``u[k+1] = clip(u[k] + K_i T (y[k] - target))``.
    Starts at zero bias with the estimator settled on the untuned split.

    Parameters
    ----------
    loop : BiasLoopDesign
        The design.
    duration : float
        Simulated time [s].
    drift : float
        Relative step of the mechanical tilt stiffness at ``drift_time`` [1].
    drift_time : float
        Instant of the step [s].
    tolerance_hz : float
        Band around the target for the settling times [Hz].

    Returns
    -------
    BiasLoopRun
    """
    T, tau = loop.sample_period, loop.estimator_time_constant
    n = int(round(duration / T)) + 1
    if n < 2 or not 0.0 < drift_time < duration:
        raise ValueError("duration must span several samples and contain drift_time")
    a = math.exp(-T / tau)
    t = np.arange(n) * T
    d = np.where(t >= drift_time, drift, 0.0)
    p = loop.plant
    u = np.zeros(n)
    s = np.zeros(n)
    y = np.zeros(n)
    y[0] = float(p.split_hz(0.0))
    saturated = False
    for k in range(n):
        s[k] = float(p.split_hz(u[k], d[k]))
        if k + 1 < n:
            y[k + 1] = a * y[k] + (1.0 - a) * s[k]
            un = u[k] + loop.integral_gain * T * (y[k] - loop.target_split_hz)
            if un < 0.0 or un > loop.u_max:
                saturated = True
            u[k + 1] = min(max(un, 0.0), loop.u_max)
    err = s - loop.target_split_hz
    before = t < drift_time
    after = ~before
    u_star = p.u_for_split(loop.target_split_hz)
    step_hz = float(p.split_hz(u_star, drift) - p.split_hz(u_star, 0.0))
    # linear prediction: the drift enters the true split, which obeys 1 / (1 + L)
    sens = control.feedback(control.tf([1.0], [1.0], T), loop.loop)
    t_after = t[after] - drift_time
    lin = control.forced_response(sens, t_after, np.full(t_after.size, step_hz)).outputs
    # the simulated error just before the drift is the acquisition's residue: remove it
    residue = err[after][0] - step_hz
    diff = float(np.max(np.abs(err[after] - residue - np.ravel(lin)))) / abs(step_hz) \
        if step_hz != 0.0 else 0.0
    return BiasLoopRun(
        time=t, split_hz=s, measured_split_hz=y, bias=np.sqrt(u), drift=float(drift),
        drift_time=float(drift_time), tolerance_hz=float(tolerance_hz),
        settling_time=_last_entry(t[before], err[before], tolerance_hz),
        drift_settling_time=_last_entry(t_after, err[after], tolerance_hz),
        drift_peak_hz=float(np.max(np.abs(err[after]))), drift_open_loop_hz=step_hz,
        final_error_hz=float(err[-1]), linear_drift_difference=diff, saturated=saturated,
        peak_bias=float(np.sqrt(np.max(u))), acquisition_min_split_hz=float(np.min(s[before])))


# ------------------------------------------------------------------------------ all together
@dataclass(frozen=True, eq=False)
class ModeMatching(Result):
    """Mode-matching study of a design (:func:`mode_matching`).

    Attributes
    ----------
    tuning : TiltTuning
        Coefficients and instability voltages.
    drive_amplitude : float
        Drive amplitude of the scale factors [rad].
    table : list of TuningPoint
        Untuned row first.
    loop : BiasLoopDesign
        The bias loop.
    run : BiasLoopRun
        Its simulation.
    """

    tuning: TiltTuning
    drive_amplitude: float
    table: list[TuningPoint]
    loop: BiasLoopDesign
    run: BiasLoopRun

    def to_dict(self) -> dict:
        """JSON-ready dictionary (the run's time series left out)."""
        return {"tuning": self.tuning.to_dict(), "drive_amplitude_rad": self.drive_amplitude,
                "table": [p.to_dict() for p in self.table], "bias_loop": self.loop.to_dict(),
                "bias_loop_run": self.run.summary()}


def mode_matching(design: Design, splits_hz: Sequence[float] = DEFAULT_SPLITS_HZ,
                  electrodes: Electrodes | None = None,
                  drive_amplitude: float = DRIVE_AMPLITUDE, loop_target_hz: float = 10.0,
                  drift: float = -1e-3) -> ModeMatching:
    """The table over ``splits_hz``, the bias loop for ``loop_target_hz`` and its run.

    Parameters
    ----------
    design : Design
        The device.
    splits_hz : sequence of float
        Target splits of the table [Hz].
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    drive_amplitude : float
        Drive amplitude [rad].
    loop_target_hz : float
        Setpoint of the bias loop [Hz].
    drift : float
        Relative tilt-stiffness step of the loop's run [1].

    Returns
    -------
    ModeMatching
    """
    table = mode_matching_table(design, splits_hz, electrodes, drive_amplitude)
    try:
        loop = design_bias_loop(design, loop_target_hz, electrodes)
    except ValueError as exc:
        raise ValueError(f"bias loop: {exc}") from None
    return ModeMatching(tuning=tilt_tuning(design, electrodes),
                        drive_amplitude=float(drive_amplitude), table=table, loop=loop,
                        run=simulate_bias_loop(loop, drift=drift))


def plot_mode_matching(design: Design, result: ModeMatching, out_dir: str | Path,
                       electrodes: Electrodes | None = None) -> list[Path]:
    """Write ``modematch.png``: scale factor and bandwidth vs split, the bias loop's run.

    Top: the scale-factor gain ``|S| / |S_0|`` and the bandwidth ratio vs split (table points,
    with the closed forms as lines). Bottom: the true and measured split and the bias of the
    loop's run.

    Parameters
    ----------
    design : Design
        The device of ``result``.
    result : ModeMatching
        Result of :func:`mode_matching`.
    out_dir : str or Path
        Folder (created).
    electrodes : Electrodes, optional
        Electrode geometry of ``result`` (default :class:`Electrodes` ()).

    Returns
    -------
    list of Path
        The written file.
    """
    from .plots import new_figure, save_figure

    tab = result.table
    S0, bw0 = tab[0].scale_factor, tab[0].bandwidth_hz
    floor = 0.5
    split = np.array([max(p.split_hz, floor) for p in tab])
    grid = np.geomspace(floor, tab[0].split_hz, 120)
    curve_S, curve_bw = [], []
    for s in grid:
        mm = tuned_modal_model(design, bias_for_split(design, float(s), electrodes).bias,
                               electrodes)
        curve_S.append(abs(scale_factor_closed_form(mm, result.drive_amplitude)) / S0)
        curve_bw.append(bandwidth_closed_form_hz(mm) / bw0)
    fig, axes = new_figure(2, 2, figsize=(11.0, 8.0))
    ax = axes[0, 0]
    ax.loglog(grid, curve_S, "-", label="closed form")
    ax.loglog(split, [p.scale_factor_gain for p in tab], "o", label="python-control (table)")
    ax.loglog(grid, tab[0].split_hz / grid, ":", label="1 / split")
    ax.set_xlabel(f"split f_T - f_D [Hz] (0 plotted at {floor} Hz)")
    ax.set_ylabel("scale factor |S| / untuned")
    ax.set_title("Scale-factor gain vs mode split", fontsize=9)
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    ax = axes[0, 1]
    ax.loglog(grid, curve_bw, "-", label="closed form (aligned)")
    ax.loglog(split, [p.bandwidth_ratio for p in tab], "o", label="python-control (aligned)")
    ax.set_xlabel("split f_T - f_D [Hz]")
    ax.set_ylabel("rate bandwidth (+-3 dB) / untuned")
    ax.set_title("Rate bandwidth vs mode split", fontsize=9)
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    run, lp = result.run, result.loop
    ax = axes[1, 0]
    ax.plot(run.time, run.split_hz, label="true split")
    ax.plot(run.time, run.measured_split_hz, "--", label="estimated split")
    target = f"target split {lp.target_split_hz:g} Hz"
    drift = f"drift: K_T {100.0 * run.drift:+.2g} % at {run.drift_time:g} s"
    ax.axhline(lp.target_split_hz, color="k", lw=0.8, label=target)
    ax.axvline(run.drift_time, color="grey", lw=0.8, ls=":", label=drift)
    ax.set_ylim(lp.target_split_hz - 4.0 * abs(run.drift_open_loop_hz) - 5.0,
                lp.target_split_hz + 4.0 * abs(run.drift_open_loop_hz) + 5.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("split [Hz]")
    ax.set_title(f"Bias loop, split: PM {lp.phase_margin_deg:.1f} deg, GM "
                 f"{lp.gain_margin_db:.1f} dB, crossover {lp.crossover_hz:.2f} Hz", fontsize=9)
    ax.legend()
    ax = axes[1, 1]
    ax.plot(run.time, run.bias, label="commanded bias")
    ax.axvline(run.drift_time, color="grey", lw=0.8, ls=":", label=drift)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("bias V [V]")
    ax.set_title(f"Bias loop, tuning bias: peak {run.peak_bias:.3f} V, final "
                 f"{run.bias[-1]:.3f} V", fontsize=9)
    ax.legend(loc="lower right")
    return [save_figure(fig, Path(out_dir) / MODE_MATCHING_PNG)]
