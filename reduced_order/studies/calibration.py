"""Calibration of the model against the measured device (13.7 / 15.0 / 17.4 kHz).

A few physical parameters are fitted with :func:`scipy.optimize.least_squares` to the measured
first drive, tilt and bounce frequencies (:data:`reduced_order.physics.presets.MEASURED_HZ`),
minimising the relative residuals ``f_model / f_measured - 1``:

* ``width``: a uniform change of all four tethers' width [m] (an over-etch of ``-width / 2`` per
  sidewall; the rotor is left unchanged);
* ``thickness``: a uniform change of the tethers' thickness [m] (rigid rotor only: the elastic
  rotor's plate has the design's thickness too);
* ``bias``: the DC bias of the sense electrodes [V] (:mod:`reduced_order.physics.electrostatics`);
* ``gap``: the electrode gap [m];
* ``bending_factor``: the elastic rotor's plate bending factor ``beta`` [1]
  (:func:`reduced_order.physics.elastic_rotor.rotor_plate`; elastic rotor only).

Two rotor models (the design's ``rotor_model``):

* rigid (0): the six-dof :class:`~reduced_order.physics.imperfect_device.ImperfectDevice` with the
  uniform tether deviation and the electrodes' parallel-plate stiffness ``K6``; exact;
* elastic (1): the drive is the rigid rotor's first drive mode of the design with the changed
  tether width (the rigid device's drive to 1e-11); tilt and bounce are the first modes of the
  annular plate on the four exact tethers
  (:func:`~reduced_order.physics.elastic_modes.elastic_mode`) with the electrodes' stiffness on
  the plate's deflection
  (:func:`~reduced_order.physics.electrostatics.modal_electrostatic_stiffness`) added by
  Rayleigh-Ritz on the three modes (tilt about E2 and E3, bounce): for equal biases
  ``omega^2 = omega_0^2 + k_es / M`` per mode, the shape stationary. Against the plate with the
  electrodes' stiffness assembled into all its harmonics, at ``beta = phi`` and 3.88 V (tilt
  softened by 38 %), the correction is high by 7e-5 (tilt) and 2e-5 (bounce); in the rigid limit
  it adds 4e-5 to the plate model's own 1e-4 and 2e-4 difference from the exact six-dof device
  (``tests/test_elastic_calibration.py``). A fit evaluates the plate's modes once per width and
  bending factor, and starts from the fit of a coarse model (:data:`COARSE_RESOLUTION`).

In the linear parallel-plate model the electrostatic stiffness depends on bias and gap only
through ``V^2 / g0^3``: the two cannot both be identified from frequencies, and asking for both
is refused. Electrostatics does not touch the drive mode, so the drive frequency fixes the
tethers' in-plane stiffness (width, or width and thickness together) and the electrodes then have
one degree of freedom for both the tilt and the bounce shifts.

What the fits show (preset ``paper``, default electrodes: four 80-degree quadrant pads under the
whole rotor annulus, gap 2 um; the elastic rotor at 256 harmonics x 32 radial functions;
:func:`calibration_choices` computes the table, ``gyro-fmu calibrate`` prints it):

* rigid rotor: electrodes under the annular rotor soften the tilt *more*, relative to its
  mechanical value, than the bounce (the ratio of the relative softenings is
  ``<X3^2>_electrodes m w_B^2 / (J2 w_T^2)`` = 2.4 here), whereas the measurement has the bounce
  shifted far more (-31 % from the rigid model) than the tilt (-8 %) and the drive (-7 %).
  ``width`` + ``bias``: over-etch 108 nm per sidewall, 3.88 V, residuals drive -8.8 %, tilt
  -14.1 %, bounce +28.5 % (rms 19 %): the rigid rotor does not explain the bounce frequency;
* elastic rotor, ``beta = phi``: the plate's bending explains the bounce. ``width`` + ``bias``:
  over-etch 30 nm per sidewall and no bias (the fit drives it to 0), drive +2.7 %, tilt -11.7 %,
  bounce -0.7 % (rms 6.9 %); the width alone on drive and bounce (47 nm per sidewall): +0.2 %
  and -1.2 %, the tilt predicted -12.2 %. The plate's tilt is too low, and the electrodes, which
  soften the plate's tilt 1.7 times as much as its bounce (relative), only lower it further;
* elastic rotor, ``beta`` fitted: ``beta = 0.50 = phi^0.74`` (a little stiffer than the
  perforated plate can be), over-etch 40 nm, no bias: drive +1.3 %, tilt -9.2 %, bounce +4.5 %
  (rms 6.0 %). Drive and tilt are fitted exactly only with ``beta = 1.66``, stiffer than the
  solid plate, and the bounce is then +26 %; tilt and bounce together need tethers wider by more
  than the 0.8 um bound. The model's bounce/tilt ratio falls with ``beta`` (1.55 rigid, 1.30 at
  phi) and reaches the measured 1.16 only at ``beta ~ phi^2`` or below, with tilt and bounce then
  ~25 % low: neither rotor model explains the measured tilt together with the bounce.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import TextIO

import numpy as np
from scipy.optimize import least_squares

from ..constants import ELECTRODE_GAP
from ..physics.design import Design
from ..physics.elastic_modes import ElasticModalMode, elastic_mode
from ..physics.elastic_rotor import ElasticRotor
from ..physics.electrostatics import (
    Electrodes,
    electrostatic_stiffness,
    modal_electrostatic_stiffness,
)
from ..physics.imperfect_device import ImperfectDevice, analyse_frequencies
from ..physics.imperfect_tethers import TetherDeviation
from ..physics.modes import modal_analysis
from ..physics.presets import MEASURED_HZ, preset
from ..progress import ProgressBar
from ..results import Result

__all__ = ["CALIBRATION_PARAMETERS", "ELASTIC_RESOLUTION", "PHYSICAL_RANGES", "CHOICES",
           "CalibrationResult", "CalibrationChoice", "CalibrationChoices", "calibrated_device",
           "model_frequencies_hz", "calibrate", "physical_assessment", "calibration_choices"]

#: fit parameters: (unit, scale used by the optimiser, default initial value, default bounds);
#: ``bending_factor`` is fitted on a log scale and its default initial value 0 stands for the
#: design's bending factor (the fill factor unless ``rotor_bending_factor`` is set); ``bias`` is
#: fitted as ``V^2`` (bounds below 0 act as 0)
CALIBRATION_PARAMETERS: dict[str, tuple[str, float, float, tuple[float, float]]] = {
    "width": ("m", 1e-7, 0.0, (-0.8e-6, 0.8e-6)),
    "thickness": ("m", 1e-7, 0.0, (-0.8e-6, 0.8e-6)),
    "bias": ("V", 1.0, 3.0, (0.0, 100.0)),
    "gap": ("m", 1e-7, ELECTRODE_GAP, (0.3e-6, 10e-6)),
    "bending_factor": ("1", 1.0, 0.0, (0.05, 1000.0)),
}
_LOG_PARAMETERS = frozenset({"bending_factor"})
#: fitted as their square: the bias enters the stiffness as V^2 (a bias fitted to 0 then has a
#: non-zero derivative there, and the sign of V is immaterial)
_SQUARE_PARAMETERS = frozenset({"bias"})
#: the elastic rotor's fits start from the fit of this coarser model (harmonics, radial basis):
#: an eighth of the cost per model evaluation, frequencies within 0.5 % of the full model's
COARSE_RESOLUTION = (64, 20)
#: the optimiser's tolerances (xtol, ftol, gtol) for the elastic rotor
ELASTIC_TOLERANCE = 1e-9
_FAMILIES = ("drive", "tilt", "bounce")
#: the elastic rotor's default resolution: ``n_harmonics`` per family and the radial basis size
#: ``N`` (:class:`~reduced_order.physics.elastic_rotor.ElasticRotor`)
ELASTIC_RESOLUTION: dict[str, int] = {f.name: f.default for f in fields(ElasticRotor)
                                      if f.name in ("n_harmonics", "N")}

#: what a fitted value may physically be: the over-etch per sidewall [m] (tens of nm, up to
#: ~150 nm, for a deep-etched and released device layer), the electrode bias [V] (a few volts,
#: below the tilt's electrostatic instability) and the bending factor as powers of the fill
#: factor phi, ``phi^2 <= beta <= phi``: a perforated plate of the solid plate's thickness loses
#: bending stiffness at least as fast as mass (beta <= phi; beta >= 1 would be stiffer than the
#: solid plate), and square holes on a square pitch, ligament efficiency
#: ``mu = 1 - sqrt(1 - phi)``, bend along their ligaments with ``beta ~ mu`` (phi^1.6 for the
#: paper's phi = 0.388), above phi^2; a beta outside the range is a fudge, not a plate property
PHYSICAL_RANGES: dict[str, tuple[float, float]] = {
    "over_etch_per_side": (0.0, 150e-9),
    "bias": (0.0, 10.0),
    "bending_factor_phi_power": (2.0, 1.0),
}


# ------------------------------------------------------------------------------ the model
def _check_values(elastic: bool, names: Sequence[str]) -> None:
    """One-line refusals of parameters the rotor model (elastic or rigid) does not have."""
    unknown = set(names) - set(CALIBRATION_PARAMETERS)
    if unknown:
        raise ValueError(f"unknown calibration parameter(s) {sorted(unknown)}; choose from "
                         f"{', '.join(CALIBRATION_PARAMETERS)}")
    if "bending_factor" in names and not elastic:
        raise ValueError("bending_factor is a parameter of the elastic rotor: set rotor_model = 1 "
                         "(elastic)")
    if "thickness" in names and elastic:
        raise ValueError("thickness with the elastic rotor would change the plate's thickness "
                         "with the tethers'; fit width, bias (or gap) and bending_factor")


def _biased(electrodes: Electrodes | None, values: Mapping[str, float]) -> Electrodes:
    """The electrodes with the fitted bias and gap."""
    el = electrodes or Electrodes()
    changes = {k: float(values[k]) for k in ("bias", "gap") if k in values}
    return el.replace(**changes) if changes else el


def _bending_factor(design: Design, values: Mapping[str, float]) -> float:
    """The plate's bending factor of a calibration [1]: fitted, the design's, or the fill
    factor."""
    if "bending_factor" in values:
        return float(values["bending_factor"])
    beta = design.rotor_bending
    return float(design.rotor_fill_factor if beta is None else beta)


def _resolution(n_harmonics: int | None, N: int | None) -> tuple[int, int]:
    return (ELASTIC_RESOLUTION["n_harmonics"] if n_harmonics is None else n_harmonics,
            ELASTIC_RESOLUTION["N"] if N is None else N)


def calibrated_device(design: Design, values: Mapping[str, float],
                      electrodes: Electrodes | None = None) -> ImperfectDevice:
    """The symmetric rigid-rotor device with uniform tether changes and biased electrodes.

    Parameters
    ----------
    design : Design
        Nominal design (its rotor is taken as rigid, whatever its ``rotor_model``).
    values : mapping
        Any of ``width``, ``thickness`` [m], ``bias`` [V], ``gap`` [m] (missing: nominal tethers,
        the electrodes' own bias and gap).
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    """
    _check_values(False, list(values))
    el = _biased(electrodes, values)
    dev = TetherDeviation(width=float(values.get("width", 0.0)),
                          thickness=float(values.get("thickness", 0.0)))
    K6 = electrostatic_stiffness(el, design)["K6"]
    return ImperfectDevice(design, (dev,) * 4, extra_stiffness=K6)


@dataclass(frozen=True)
class _ElasticState:
    """The mechanical modes of an elastic-rotor calibration point (no electrostatics)."""

    drive_omega: float
    tilt: ElasticModalMode
    tilt_turned: ElasticModalMode
    bounce: ElasticModalMode


def _elastic_state(design: Design, width: float, bending_factor: float, n_harmonics: int,
                   N: int) -> _ElasticState:
    """Drive (rigid rotor), tilt and bounce (plate) of the design with the tether width
    ``design.tether_width + width``."""
    dev = design.replace(tether_width=design.tether_width + width)
    drive = modal_analysis(dev, n_modes=1).first("drive").omega
    tilt = elastic_mode(dev, "tilt_e2", n_harmonics, N, bending_factor)
    bounce = elastic_mode(dev, "bounce", n_harmonics, N, bending_factor)
    return _ElasticState(drive, tilt, tilt.turned(), bounce)


def _elastic_frequencies(state: _ElasticState, electrodes: Electrodes) -> dict[str, float]:
    """Frequencies of the biased elastic device [rad/s] by Rayleigh-Ritz on its three mechanical
    modes (tilt about E2, about E3, bounce), and the modal electrostatic stiffnesses.

    The three modes are mass- and stiffness-orthogonal (different symmetry families of the
    symmetric device, the two tilts with the same modal mass); the electrodes add the 3 x 3
    stiffness ``k_ab`` (:func:`modal_electrostatic_stiffness`), so that
    ``omega^2 = eig(diag(omega_a^2) + k_ab / sqrt(M_a M_b))``: for equal biases the matrix is
    diagonal and each mode has ``omega_0^2 + k / M`` (Rayleigh); unequal ones couple the tilts
    with each other and with the bounce.
    """
    t2, t3, b = state.tilt, state.tilt_turned, state.bounce
    modes = (t2, t3, b)
    K = np.array([[modal_electrostatic_stiffness(electrodes, x, y) for y in modes]
                  for x in modes])
    K = 0.5 * (K + K.T)
    s = 1.0 / np.sqrt([t2.modal_mass, t2.modal_mass, b.modal_mass])
    w2, vectors = np.linalg.eigh(np.diag([t2.omega**2, t2.omega**2, b.omega**2])
                                 + s[:, None] * K * s[None, :])
    if np.any(w2 <= 0.0):
        raise ValueError("the electrostatic stiffness exceeds the elastic rotor's mechanical "
                         "stiffness (pull-in)")
    bounce = int(np.argmax(vectors[2] ** 2))  # the mode with the largest bounce share
    tilt = sorted(i for i in range(3) if i != bounce)
    return {"drive": state.drive_omega, "tilt_low": float(math.sqrt(w2[tilt[0]])),
            "tilt_high": float(math.sqrt(w2[tilt[1]])), "bounce": float(math.sqrt(w2[bounce])),
            "k_tilt_modal": (float(K[0, 0]), float(K[1, 1])), "k_tilt23_modal": float(K[0, 1]),
            "k_bounce_modal": float(K[2, 2]),
            "k_bounce_tilt_modal": (float(K[2, 0]), float(K[2, 1])),
            "tilt_softening": float(K[0, 0] / t2.modal_stiffness),
            "bounce_softening": float(K[2, 2] / b.modal_stiffness)}


def _hz(f: Mapping[str, float]) -> dict[str, float]:
    return {"drive": f["drive"] / (2 * math.pi),
            "tilt": 0.5 * (f["tilt_low"] + f["tilt_high"]) / (2 * math.pi),
            "bounce": f["bounce"] / (2 * math.pi)}


def model_frequencies_hz(design: Design, values: Mapping[str, float],
                         electrodes: Electrodes | None = None, *, n_harmonics: int | None = None,
                         N: int | None = None) -> dict[str, float]:
    """First drive, tilt (mean of the pair) and bounce frequencies of the calibrated device [Hz].

    Rigid rotor (``design.rotor_model = 0``): the exact six-dof device of
    :func:`calibrated_device`. Elastic rotor (1): the rigid rotor's drive of the design with the
    tether width changed, and the plate's first tilt and bounce modes with the electrodes'
    first-order (Rayleigh) softening (module docstring).

    Parameters
    ----------
    design : Design
        Nominal design.
    values : mapping
        Calibration parameters (``width``, ``thickness`` [m], ``bias`` [V], ``gap`` [m],
        ``bending_factor`` [1]; see :data:`CALIBRATION_PARAMETERS`).
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    n_harmonics, N : int, optional
        Resolution of the elastic rotor (harmonics per family, radial basis size; default the
        elastic model's, 256 and 32); not used by the rigid rotor.

    Returns
    -------
    dict
        ``drive``, ``tilt``, ``bounce`` [Hz].
    """
    _check_values(design.elastic_rotor, list(values))
    el = _biased(electrodes, values)
    if not design.elastic_rotor:
        return _hz(analyse_frequencies(calibrated_device(design, values, electrodes)))
    state = _elastic_state(design, float(values.get("width", 0.0)),
                           _bending_factor(design, values), *_resolution(n_harmonics, N))
    return _hz(_elastic_frequencies(state, el))


# ------------------------------------------------------------------------------ the fit
@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Attributes
    ----------
    parameters : tuple of str
        Fitted parameter names.
    values : dict
        Fitted values (SI: m, V; the bending factor [1]).
    over_etch_per_side : float or None
        ``-width / 2`` [m] when the width is fitted.
    measured_hz, model_hz, residual_hz : dict
        Per family (drive, tilt, bounce) [Hz]; residual = model - measured.
    residual_relative : dict
        ``model / measured - 1`` [1].
    rms_relative : float
        Root mean square of the relative residuals of all three families (fitted or not) [1].
    nominal_hz : dict
        The uncalibrated model's frequencies [Hz] (no bias, nominal tethers, the design's bending
        factor).
    weights : dict
        Weights of the families' relative residuals in the fit (0: a prediction).
    success : bool
        Optimiser status.
    message : str
        Optimiser message.
    nfev : int
        Model evaluations.
    jacobian_singular_values : tuple of float
        Of the scaled Jacobian at the solution (identifiability).
    electrostatics : dict
        Electrostatic stiffness at the fit (:func:`electrostatic_stiffness`, without matrices; for
        the elastic rotor also the modal stiffnesses ``k_tilt_modal`` (E2, E3),
        ``k_tilt23_modal`` [N m/rad], ``k_bounce_modal`` [N/m], ``k_bounce_tilt_modal`` [N/rad],
        the relative softenings ``tilt_softening``, ``bounce_softening`` [1] (modal
        electrostatic over mechanical stiffness) and the same at a uniform 1 V,
        ``tilt_softening_per_V2``, ``bounce_softening_per_V2`` [1/V^2]).
    notes : tuple of str
        Caveats.
    rotor : dict
        ``model`` (``"rigid"`` or ``"elastic"``); for the elastic rotor ``bending_factor`` [1]
        (fitted or fixed), ``fill_factor`` [1], ``n_harmonics`` and ``N``.
    """

    parameters: tuple[str, ...]
    values: dict[str, float]
    over_etch_per_side: float | None
    measured_hz: dict[str, float]
    model_hz: dict[str, float]
    residual_hz: dict[str, float]
    residual_relative: dict[str, float]
    rms_relative: float
    weights: dict[str, float]
    nominal_hz: dict[str, float]
    success: bool
    message: str
    nfev: int
    jacobian_singular_values: tuple[float, ...]
    electrostatics: dict = field(repr=False)
    notes: tuple[str, ...] = ()
    rotor: dict = field(default_factory=lambda: {"model": "rigid"})

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        out = dict(self.__dict__)
        out["jacobian_singular_values"] = list(self.jacobian_singular_values)
        out["notes"] = list(self.notes)
        return out

    def table(self) -> str:
        """Text table of the fit."""
        lines = [f"{'family':<8}{'measured':>11}{'nominal':>11}{'fitted':>11}{'residual':>11}"
                 f"{'rel.':>9}"]
        for k in _FAMILIES:
            lines.append(f"{k:<8}{self.measured_hz[k]:>11.1f}{self.nominal_hz[k]:>11.1f}"
                         f"{self.model_hz[k]:>11.1f}{self.residual_hz[k]:>+11.1f}"
                         f"{100 * self.residual_relative[k]:>+8.2f}%"
                         + ("  (not fitted: prediction)" if self.weights.get(k, 1.0) == 0.0
                            else ""))
        units = {"width": 1e6, "thickness": 1e6, "gap": 1e6, "bias": 1.0, "bending_factor": 1.0}
        names = {"width": "um", "thickness": "um", "gap": "um", "bias": "V", "bending_factor": ""}
        fitted = ", ".join(f"{k} = {v * units[k]:+.4g} {names[k]}".rstrip()
                           for k, v in self.values.items())
        rotor = self.rotor.get("model", "rigid")
        if rotor == "elastic" and "bending_factor" not in self.values:
            rotor += f", bending factor {self.rotor['bending_factor']:.4g} (fixed)"
        lines.append(f"{rotor} rotor; fitted: {fitted}; rms relative residual "
                     f"{100 * self.rms_relative:.2f} %")
        return "\n".join(lines)


def _notes(design: Design, rel: Mapping[str, float], values: Mapping[str, float],
           model: Mapping[str, float], measured: Mapping[str, float],
           electrostatics: Mapping[str, float]) -> list[str]:
    """The caveats of a fit, true for its rotor model."""
    notes = ["electrostatics leaves the drive mode unchanged: the drive frequency fixes the "
             "tethers' in-plane stiffness",
             "bias and gap enter only as V^2/g^3 (linear parallel plate): one of them is fitted, "
             "the other is assumed"]
    off = any(abs(r) > 0.01 for r in rel.values())
    if not design.elastic_rotor:
        if off:
            notes.append("residuals above 1 %: a parallel-plate softening under the rigid rotor "
                         "annulus softens the tilt relatively more than the bounce, the "
                         "measurement shows the opposite; the rigid rotor does not explain the "
                         "measured bounce frequency")
        return notes
    notes.append("elastic rotor: tilt and bounce are the plate's first modes with the electrodes' "
                 "softening to first order (Rayleigh-Ritz); the drive keeps the rigid rotor")
    if off:
        ratio = electrostatics["tilt_softening_per_V2"] / electrostatics["bounce_softening_per_V2"]
        notes.append(f"residuals above 1 %: the model's bounce/tilt frequency ratio is "
                     f"{model['bounce'] / model['tilt']:.3f}, the measured "
                     f"{measured['bounce'] / measured['tilt']:.3f}; the electrodes soften the "
                     f"plate's tilt {ratio:.2f} times as much as its bounce, relative to their "
                     "mechanical stiffnesses, so a bias raises the ratio, and a softer plate "
                     "lowers it only with both frequencies")
    beta, phi = _bending_factor(design, values), float(design.rotor_fill_factor)
    p_lo, p_hi = PHYSICAL_RANGES["bending_factor_phi_power"]
    if not phi**p_lo <= beta <= phi**p_hi:
        notes.append(f"bending factor {beta:.3g} outside the perforated plate's phi^{p_lo:g} .. "
                     f"phi^{p_hi:g} = {phi**p_lo:.3g} .. {phi**p_hi:.3g}: a fudge, not a plate "
                     "property")
    return notes


def calibrate(design: Design | None = None, measured: Mapping[str, float] = MEASURED_HZ,
              parameters: Sequence[str] = ("width", "bias"),
              electrodes: Electrodes | None = None,
              initial: Mapping[str, float] | None = None,
              bounds: Mapping[str, tuple[float, float]] | None = None,
              weights: Mapping[str, float] | None = None, *, n_harmonics: int | None = None,
              N: int | None = None) -> CalibrationResult:
    """Fit physical parameters to the measured drive, tilt and bounce frequencies.

    Parameters
    ----------
    design : Design, optional
        Nominal design (default preset ``paper``); its ``rotor_model`` selects the rigid or the
        elastic rotor (module docstring).
    measured : mapping
        Measured first drive, tilt, bounce frequencies [Hz] (default the paper's 13.7, 15.0,
        17.4 kHz).
    parameters : sequence of str
        Names from :data:`CALIBRATION_PARAMETERS`; not both ``bias`` and ``gap``;
        ``bending_factor`` only, and ``thickness`` not, with the elastic rotor.
    electrodes : Electrodes, optional
        Electrode geometry and the values of bias/gap that are not fitted (default
        :class:`Electrodes` (): four 80-degree quadrant pads under the whole rotor annulus, gap
        2 um, no bias).
    initial, bounds : mapping, optional
        Initial values and bounds per parameter (SI); defaults in
        :data:`CALIBRATION_PARAMETERS` (the bending factor's initial value: the design's).
    weights : mapping, optional
        Weight of each family's relative residual (default 1 each). A zero weight leaves that
        frequency out of the fit: it becomes a prediction (e.g. ``{"tilt": 0}`` fits the drive and
        bounce exactly with width and bias and predicts the tilt).
    n_harmonics, N : int, optional
        Resolution of the elastic rotor (default the elastic model's, 256 and 32).

    Returns
    -------
    CalibrationResult
    """
    design = design or preset("paper")
    parameters = tuple(parameters)
    if not parameters or len(set(parameters)) != len(parameters):
        raise ValueError("parameters must be a non-empty list of distinct names")
    _check_values(design.elastic_rotor, parameters)
    if "bias" in parameters and "gap" in parameters:
        raise ValueError("bias and gap enter the parallel-plate stiffness only as V^2 / g^3: "
                         "fit one of them")
    if len(parameters) > len(_FAMILIES):
        raise ValueError("at most three parameters for three measured frequencies")
    meas = {k: float(measured[k]) for k in _FAMILIES}
    el = electrodes or Electrodes()
    if "gap" in parameters and not any(el.voltages):
        raise ValueError("fitting the gap needs a non-zero electrode bias (Electrodes(bias=...))")
    initial = dict(initial or {})
    bounds = dict(bounds or {})
    if "bending_factor" not in initial or not initial["bending_factor"]:
        initial["bending_factor"] = _bending_factor(design, {})
    resolution = _resolution(n_harmonics, N)
    coarse = tuple(min(a, b) for a, b in zip(resolution, COARSE_RESOLUTION))
    if design.elastic_rotor and coarse != resolution:  # start from the coarse model's fit
        initial.update(calibrate(design, measured, parameters, electrodes, initial, bounds,
                                 weights, n_harmonics=coarse[0], N=coarse[1]).values)

    def to_x(p: str, v: float) -> float:  # the optimiser's variable of a parameter
        if p in _LOG_PARAMETERS:
            return math.log(v)
        if p in _SQUARE_PARAMETERS:
            return (max(v, 0.0) / CALIBRATION_PARAMETERS[p][1]) ** 2
        return v / CALIBRATION_PARAMETERS[p][1]

    def from_x(p: str, x: float) -> float:
        if p in _LOG_PARAMETERS:
            return math.exp(x)
        if p in _SQUARE_PARAMETERS:
            return math.sqrt(max(x, 0.0)) * CALIBRATION_PARAMETERS[p][1]
        return x * CALIBRATION_PARAMETERS[p][1]

    x0 = np.array([to_x(p, initial.get(p, CALIBRATION_PARAMETERS[p][2])) for p in parameters])
    lb = np.array([to_x(p, bounds.get(p, CALIBRATION_PARAMETERS[p][3])[0]) for p in parameters])
    ub = np.array([to_x(p, bounds.get(p, CALIBRATION_PARAMETERS[p][3])[1]) for p in parameters])
    x0 = np.clip(x0, lb + 1e-9 * (ub - lb), ub - 1e-9 * (ub - lb))
    target = np.array([meas[k] for k in _FAMILIES])
    wts = np.array([float((weights or {}).get(k, 1.0)) for k in _FAMILIES])
    if not np.all(np.isfinite(wts)) or np.any(wts < 0.0) or not np.any(wts > 0.0):
        raise ValueError(f"weights must be finite, non-negative and not all zero, got {weights!r}")

    # the plate's modes depend on width and bending factor only: one solve per pair
    state = lru_cache(maxsize=64)(lambda w, b: _elastic_state(design, w, b, *resolution))

    def frequencies(values: Mapping[str, float], el_: Electrodes) -> dict[str, float]:
        if not design.elastic_rotor:
            return analyse_frequencies(calibrated_device(design, values, el_))
        s = state(float(values.get("width", 0.0)), _bending_factor(design, values))
        return _elastic_frequencies(s, _biased(el_, values))

    def values_of(x: np.ndarray) -> dict[str, float]:
        return {p: float(from_x(p, v)) for p, v in zip(parameters, x)}

    def residual(x: np.ndarray) -> np.ndarray:
        try:
            f = _hz(frequencies(values_of(x), el))
        except (ValueError, RuntimeError):  # pull-in or invalid geometry: steer away
            return np.full(3, 10.0) * wts
        return (np.array([f[k] for k in _FAMILIES]) / target - 1.0) * wts

    tol = ELASTIC_TOLERANCE if design.elastic_rotor else 1e-12
    sol = least_squares(residual, x0, bounds=(lb, ub), x_scale="jac", diff_step=1e-6,
                        xtol=tol, ftol=tol, gtol=tol)
    vals = values_of(sol.x)
    at_fit = frequencies(vals, el)
    fit = _hz(at_fit)
    nominal = _hz(frequencies({}, el.replace(bias=0.0)))
    rel = {k: fit[k] / meas[k] - 1.0 for k in _FAMILIES}
    sv = tuple(float(s) for s in np.linalg.svd(sol.jac, compute_uv=False))
    es = electrostatic_stiffness(_biased(el, vals), design)
    es = {k: v for k, v in es.items() if k not in ("K6", "K4")}
    rotor: dict = {"model": "rigid"}
    if design.elastic_rotor:
        es.update({k: v for k, v in at_fit.items() if k not in ("drive", "tilt_low", "tilt_high",
                                                                "bounce")})
        unit = _elastic_frequencies(state(float(vals.get("width", 0.0)),
                                          _bending_factor(design, vals)),
                                    _biased(el, vals).replace(bias=1.0))
        es["tilt_softening_per_V2"] = unit["tilt_softening"]
        es["bounce_softening_per_V2"] = unit["bounce_softening"]
        rotor = {"model": "elastic", "bending_factor": _bending_factor(design, vals),
                 "fill_factor": float(design.rotor_fill_factor),
                 "n_harmonics": resolution[0], "N": resolution[1]}
    return CalibrationResult(
        parameters=parameters, values=vals,
        over_etch_per_side=(-0.5 * vals["width"] if "width" in vals else None),
        measured_hz=meas, model_hz=fit,
        residual_hz={k: fit[k] - meas[k] for k in _FAMILIES}, residual_relative=rel,
        rms_relative=float(np.sqrt(np.mean(np.square(list(rel.values()))))),
        weights=dict(zip(_FAMILIES, map(float, wts))),
        nominal_hz=nominal, success=bool(sol.success), message=str(sol.message),
        nfev=int(sol.nfev), jacobian_singular_values=sv, electrostatics=es,
        notes=tuple(_notes(design, rel, vals, fit, meas, es)), rotor=rotor)


# ------------------------------------------------------------------------------ the choices
def physical_assessment(result: CalibrationResult) -> tuple[bool, tuple[str, ...]]:
    """Whether a fit's values are physical (:data:`PHYSICAL_RANGES`), with the reasons.

    Parameters
    ----------
    result : CalibrationResult
        A fit.

    Returns
    -------
    physical : bool
        Every fitted value inside its physical range.
    reasons : tuple of str
        One line per fitted value (over-etch per sidewall, bias, bending factor).
    """
    reasons, ok = [], True
    lo, hi = PHYSICAL_RANGES["over_etch_per_side"]
    if result.over_etch_per_side is not None:
        inside = lo <= result.over_etch_per_side <= hi
        ok &= inside
        reasons.append(f"over-etch {1e9 * result.over_etch_per_side:+.1f} nm per sidewall "
                       f"{'within' if inside else 'outside'} {1e9 * lo:g} .. {1e9 * hi:g} nm")
    if "bias" in result.values:
        lo, hi = PHYSICAL_RANGES["bias"]
        v = result.values["bias"]
        inside = lo <= v <= hi
        ok &= inside
        reasons.append(f"bias {v:.3g} V {'within' if inside else 'outside'} {lo:g} .. {hi:g} V")
    if result.rotor.get("model") == "elastic":
        beta, phi = result.rotor["bending_factor"], result.rotor["fill_factor"]
        p_lo, p_hi = PHYSICAL_RANGES["bending_factor_phi_power"]
        inside = phi**p_lo <= beta <= phi**p_hi
        if "bending_factor" in result.values:
            ok &= inside
        reasons.append(f"bending factor {beta:.4g} = phi^{math.log(beta) / math.log(phi):.2f} "
                       f"{'within' if inside else 'outside'} phi^{p_lo:g} .. phi^{p_hi:g} = "
                       f"{phi**p_lo:.3g} .. {phi**p_hi:.3g}"
                       + ("" if "bending_factor" in result.values else " (fixed)"))
    return bool(ok), tuple(reasons)


@dataclass(frozen=True)
class CalibrationChoice(Result):
    """One row of :func:`calibration_choices`.

    Attributes
    ----------
    key : str
        ``"a"``, ``"b"``, ...
    description : str
        Rotor model, fitted parameters and families.
    result : CalibrationResult
        The fit.
    physical : bool
        Every fitted value physical (:func:`physical_assessment`).
    assessment : tuple of str
        The reasons.
    """

    key: str
    description: str
    result: CalibrationResult
    physical: bool
    assessment: tuple[str, ...]


@dataclass(frozen=True)
class CalibrationChoices(Result):
    """The table of calibration choices (:func:`calibration_choices`).

    Attributes
    ----------
    measured_hz : dict
        Measured drive, tilt, bounce [Hz].
    fill_factor : float
        The rotor's fill factor phi [1].
    physical_ranges : dict
        :data:`PHYSICAL_RANGES`.
    n_harmonics, N : int
        Resolution of the elastic rotor.
    choices : tuple of CalibrationChoice
        The rows.
    """

    measured_hz: dict[str, float]
    fill_factor: float
    physical_ranges: dict[str, tuple[float, float]]
    n_harmonics: int
    N: int
    choices: tuple[CalibrationChoice, ...]


#: the rows of :func:`calibration_choices`: (key, description, elastic rotor, parameters,
#: weights of the families (missing: 1), electrode bias (None: fitted or the electrodes'))
CHOICES: tuple[tuple[str, str, bool, tuple[str, ...], dict[str, float], float | None], ...] = (
    ("a", "rigid rotor: width + bias", False, ("width", "bias"), {}, None),
    ("b", "elastic, beta fixed: width + bias", True, ("width", "bias"), {}, None),
    ("c", "elastic: width + bias + beta", True, ("width", "bias", "bending_factor"), {}, None),
    ("d", "elastic: width + beta, no bias", True, ("width", "bending_factor"), {}, 0.0),
    ("e", "elastic, beta fixed: width + bias on drive, tilt", True, ("width", "bias"),
     {"bounce": 0.0}, None),
    ("f", "elastic: width + beta on drive, tilt, no bias", True, ("width", "bending_factor"),
     {"bounce": 0.0}, 0.0),
    ("g", "elastic, beta fixed: width on drive, bounce, no bias", True, ("width",),
     {"tilt": 0.0}, 0.0),
    ("h", "elastic: width + beta on tilt, bounce, no bias", True, ("width", "bending_factor"),
     {"drive": 0.0}, 0.0),
)


def calibration_choices(design: Design | None = None, measured: Mapping[str, float] = MEASURED_HZ,
                        electrodes: Electrodes | None = None, *, n_harmonics: int | None = None,
                        N: int | None = None, progress: TextIO | None | bool = False,
                        keys: Sequence[str] | None = None) -> CalibrationChoices:
    """The calibrations of :data:`CHOICES`: rigid against elastic rotor, which parameters.

    Parameters
    ----------
    design : Design, optional
        Nominal design (default preset ``paper``); its ``rotor_model`` is set per row, and the
        elastic rows with a fixed bending factor ("beta fixed") use its ``rotor_bending_factor``
        (0, the default: the fill factor).
    measured : mapping
        Measured drive, tilt, bounce frequencies [Hz].
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()); rows without bias set it to 0.
    n_harmonics, N : int, optional
        Resolution of the elastic rotor (default the elastic model's, 256 and 32).
    progress : bool or text stream
        ``True``: a progress bar on stderr; a stream: write it there; ``False``/``None``: quiet.
    keys : sequence of str, optional
        The rows to compute (default all).

    Returns
    -------
    CalibrationChoices
    """
    base = design or preset("paper")
    el = electrodes or Electrodes()
    rows = [c for c in CHOICES if keys is None or c[0] in keys]
    if keys is not None and len(rows) != len(set(keys)):
        raise ValueError(f"unknown calibration choice in {list(keys)}; choose from "
                         f"{', '.join(c[0] for c in CHOICES)}")
    bar = (ProgressBar(len(rows), "calibration", None if progress is True else progress)
           if progress else None)
    out, nh = [], _resolution(n_harmonics, N)
    if bar is not None:
        bar.update(0, f"0/{len(rows)}")
    for i, (key, text, elastic, params, weights, bias) in enumerate(rows):
        d = base.replace(rotor_model=1.0 if elastic else 0.0)
        r = calibrate(d, measured, params, el if bias is None else el.replace(bias=bias),
                      weights=weights, n_harmonics=nh[0], N=nh[1])
        ok, why = physical_assessment(r)
        out.append(CalibrationChoice(key, text, r, ok, why))
        if bar is not None:
            bar.update(i + 1, f"{i + 1}/{len(rows)} ({key}: rms {100 * r.rms_relative:.2f} %)")
    return CalibrationChoices(measured_hz={k: float(measured[k]) for k in _FAMILIES},
                              fill_factor=float(base.rotor_fill_factor),
                              physical_ranges=dict(PHYSICAL_RANGES), n_harmonics=nh[0], N=nh[1],
                              choices=tuple(out))
