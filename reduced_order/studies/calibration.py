"""Calibration of the model against the measured device (13.7 / 15.0 / 17.4 kHz).

A few physical parameters are fitted with :func:`scipy.optimize.least_squares` to the measured
first drive, tilt and bounce frequencies (:data:`reduced_order.physics.presets.MEASURED_HZ`),
minimising
the relative residuals ``f_model / f_measured - 1``:

* ``width``: a uniform change of all four tethers' width [m] (an over-etch of ``-width / 2`` per
  sidewall; the rotor is left unchanged);
* ``thickness``: a uniform change of the tethers' thickness [m];
* ``bias``: the DC bias of the sense electrodes [V] (:mod:`reduced_order.physics.electrostatics`);
* ``gap``: the electrode gap [m].

In the linear parallel-plate model the electrostatic stiffness depends on bias and gap only
through ``V^2 / g0^3``: the two cannot both be identified from frequencies, and asking for both
is refused. Electrostatics does not touch the drive mode, so the drive frequency fixes the
tethers' in-plane stiffness (width, or width and thickness together) and the electrodes then have
one degree of freedom for both the tilt and the bounce shifts.

What the fit shows (preset ``paper``, default electrodes: four 80-degree quadrant pads under the
whole rotor annulus, gap 2 um; ``tests/test_imperfect.py`` checks the qualitative findings):

* for electrodes under the annular rotor the tilt stiffness is softened *more*, relative to its
  mechanical value, than the bounce stiffness (the ratio of the relative softenings is
  ``<X3^2>_electrodes m w_B^2 / (J2 w_T^2)`` = 2.4 here), whereas the measurement has the bounce
  shifted far more (-31 %) than the tilt (-8 %) and the drive (-7 %);
* ``width`` + ``bias`` on all three frequencies: width -0.216 um (over-etch 108 nm per sidewall),
  bias 3.88 V; residuals drive -8.8 %, tilt -14.1 %, bounce +28.5 % (rms 19 %);
* ``width`` + ``bias`` on drive and tilt only (``weights={"bounce": 0}``): both exact with width
  -0.0965 um (48 nm per sidewall) and 2.39 V; the bounce is then predicted at 24.07 kHz
  (+38 % above the measured 17.4 kHz);
* on drive and bounce only (``weights={"tilt": 0}``): the tilt mode reaches its electrostatic
  instability (linear tilt stiffness zero at ~7.5 V) before the bounce comes down below
  ~19.2 kHz;
* ``width`` + ``thickness`` + ``bias``: rms 11.6 % with the bias driven to ~0.

The parallel-plate softening under the rotor therefore does not explain the measured bounce
frequency together with the tilt one: the residuals are reported as they are.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..constants import ELECTRODE_GAP
from ..physics.design import Design
from ..physics.electrostatics import Electrodes, electrostatic_stiffness
from ..physics.imperfect_device import ImperfectDevice, analyse_frequencies
from ..physics.imperfect_tethers import TetherDeviation
from ..physics.presets import MEASURED_HZ, preset

__all__ = ["CALIBRATION_PARAMETERS", "CalibrationResult", "calibrated_device",
           "model_frequencies_hz", "calibrate"]

#: fit parameters: (unit, scale used by the optimiser, default initial value, default bounds)
CALIBRATION_PARAMETERS: dict[str, tuple[str, float, float, tuple[float, float]]] = {
    "width": ("m", 1e-7, 0.0, (-0.8e-6, 0.8e-6)),
    "thickness": ("m", 1e-7, 0.0, (-0.8e-6, 0.8e-6)),
    "bias": ("V", 1.0, 3.0, (0.0, 100.0)),
    "gap": ("m", 1e-7, ELECTRODE_GAP, (0.3e-6, 10e-6)),
}
_FAMILIES = ("drive", "tilt", "bounce")


def calibrated_device(design: Design, values: Mapping[str, float],
                      electrodes: Electrodes | None = None) -> ImperfectDevice:
    """The symmetric device with uniform tether changes and biased electrodes.

    Parameters
    ----------
    design : Design
        Nominal design.
    values : mapping
        Any of ``width``, ``thickness`` [m], ``bias`` [V], ``gap`` [m] (missing: nominal tethers,
        the electrodes' own bias and gap).
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).
    """
    unknown = set(values) - set(CALIBRATION_PARAMETERS)
    if unknown:
        raise ValueError(f"unknown calibration parameter(s) {sorted(unknown)}; choose from "
                         f"{', '.join(CALIBRATION_PARAMETERS)}")
    el = electrodes or Electrodes()
    changes = {}
    if "bias" in values:
        changes["bias"] = float(values["bias"])
    if "gap" in values:
        changes["gap"] = float(values["gap"])
    el = el.replace(**changes) if changes else el
    dev = TetherDeviation(width=float(values.get("width", 0.0)),
                          thickness=float(values.get("thickness", 0.0)))
    K6 = electrostatic_stiffness(el, design)["K6"]
    return ImperfectDevice(design, (dev,) * 4, extra_stiffness=K6)


def model_frequencies_hz(design: Design, values: Mapping[str, float],
                         electrodes: Electrodes | None = None) -> dict[str, float]:
    """First drive, tilt (mean of the pair) and bounce frequencies of the calibrated device [Hz].

    Parameters
    ----------
    design : Design
        Nominal design.
    values : mapping
        Calibration parameters, as for :func:`calibrated_device` (``width``, ``thickness`` [m],
        ``bias`` [V], ``gap`` [m]).
    electrodes : Electrodes, optional
        Electrode geometry (default :class:`Electrodes` ()).

    Returns
    -------
    dict
        ``drive``, ``tilt``, ``bounce`` [Hz].
    """
    f = analyse_frequencies(calibrated_device(design, values, electrodes))
    return {"drive": f["drive"] / (2 * math.pi),
            "tilt": 0.5 * (f["tilt_low"] + f["tilt_high"]) / (2 * math.pi),
            "bounce": f["bounce"] / (2 * math.pi)}


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Attributes
    ----------
    parameters : tuple of str
        Fitted parameter names.
    values : dict
        Fitted values (SI: m, V).
    over_etch_per_side : float or None
        ``-width / 2`` [m] when the width is fitted.
    measured_hz, model_hz, residual_hz : dict
        Per family (drive, tilt, bounce) [Hz]; residual = model - measured.
    residual_relative : dict
        ``model / measured - 1`` [1].
    rms_relative : float
        Root mean square of the relative residuals of all three families (fitted or not) [1].
    nominal_hz : dict
        The uncalibrated model's frequencies [Hz].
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
        Electrostatic stiffness at the fit (:func:`electrostatic_stiffness`, without matrices).
    notes : tuple of str
        Caveats.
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
        units = {"width": 1e6, "thickness": 1e6, "gap": 1e6, "bias": 1.0}
        names = {"width": "um", "thickness": "um", "gap": "um", "bias": "V"}
        fitted = ", ".join(f"{k} = {v * units[k]:+.4g} {names[k]}" for k, v in self.values.items())
        lines.append(f"fitted: {fitted}; rms relative residual {100 * self.rms_relative:.2f} %")
        return "\n".join(lines)


def calibrate(design: Design | None = None, measured: Mapping[str, float] = MEASURED_HZ,
              parameters: Sequence[str] = ("width", "bias"),
              electrodes: Electrodes | None = None,
              initial: Mapping[str, float] | None = None,
              bounds: Mapping[str, tuple[float, float]] | None = None,
              weights: Mapping[str, float] | None = None) -> CalibrationResult:
    """Fit physical parameters to the measured drive, tilt and bounce frequencies.

    Parameters
    ----------
    design : Design, optional
        Nominal design (default preset ``paper``).
    measured : mapping
        Measured first drive, tilt, bounce frequencies [Hz] (default the paper's 13.7, 15.0,
        17.4 kHz).
    parameters : sequence of str
        Names from :data:`CALIBRATION_PARAMETERS`; not both ``bias`` and ``gap``.
    electrodes : Electrodes, optional
        Electrode geometry and the values of bias/gap that are not fitted (default
        :class:`Electrodes` (): four 80-degree quadrant pads under the whole rotor annulus, gap
        2 um).
    initial, bounds : mapping, optional
        Initial values and bounds per parameter (SI); defaults in
        :data:`CALIBRATION_PARAMETERS`.
    weights : mapping, optional
        Weight of each family's relative residual (default 1 each). A zero weight leaves that
        frequency out of the fit: it becomes a prediction (e.g. ``{"tilt": 0}`` fits the drive and
        bounce exactly with width and bias and predicts the tilt).

    Returns
    -------
    CalibrationResult
    """
    design = design or preset("paper")
    parameters = tuple(parameters)
    if not parameters or len(set(parameters)) != len(parameters):
        raise ValueError("parameters must be a non-empty list of distinct names")
    for p in parameters:
        if p not in CALIBRATION_PARAMETERS:
            raise ValueError(f"unknown calibration parameter {p!r}; choose from "
                             f"{', '.join(CALIBRATION_PARAMETERS)}")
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
    scale = np.array([CALIBRATION_PARAMETERS[p][1] for p in parameters])
    x0 = np.array([initial.get(p, CALIBRATION_PARAMETERS[p][2]) for p in parameters]) / scale
    lb = np.array([bounds.get(p, CALIBRATION_PARAMETERS[p][3])[0] for p in parameters]) / scale
    ub = np.array([bounds.get(p, CALIBRATION_PARAMETERS[p][3])[1] for p in parameters]) / scale
    x0 = np.clip(x0, lb + 1e-9 * (ub - lb), ub - 1e-9 * (ub - lb))
    target = np.array([meas[k] for k in _FAMILIES])
    wts = np.array([float((weights or {}).get(k, 1.0)) for k in _FAMILIES])
    if not np.all(np.isfinite(wts)) or np.any(wts < 0.0) or not np.any(wts > 0.0):
        raise ValueError(f"weights must be finite, non-negative and not all zero, got {weights!r}")

    def values_of(x: np.ndarray) -> dict[str, float]:
        return {p: float(v) for p, v in zip(parameters, x * scale)}

    def residual(x: np.ndarray) -> np.ndarray:
        try:
            f = model_frequencies_hz(design, values_of(x), el)
        except ValueError:  # pull-in or invalid geometry: steer the optimiser away
            return np.full(3, 10.0) * wts
        return (np.array([f[k] for k in _FAMILIES]) / target - 1.0) * wts

    sol = least_squares(residual, x0, bounds=(lb, ub), x_scale="jac", diff_step=1e-6,
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    vals = values_of(sol.x)
    fit = model_frequencies_hz(design, vals, el)
    nominal = model_frequencies_hz(design, {}, el.replace(bias=0.0))
    rel = {k: fit[k] / meas[k] - 1.0 for k in _FAMILIES}
    sv = tuple(float(s) for s in np.linalg.svd(sol.jac, compute_uv=False))
    es = electrostatic_stiffness(el.replace(**{k: vals[k] for k in ("bias", "gap") if k in vals}),
                                 design)
    es = {k: v for k, v in es.items() if k not in ("K6", "K4")}
    notes = ["electrostatics leaves the drive mode unchanged: the drive frequency fixes the "
             "tethers' in-plane stiffness",
             "bias and gap enter only as V^2/g^3 (linear parallel plate): one of them is fitted, "
             "the other is assumed"]
    if any(abs(r) > 0.01 for r in rel.values()):
        notes.append("residuals above 1 %: a parallel-plate softening under the rotor annulus "
                     "softens the tilt relatively more than the bounce, the measurement shows the "
                     "opposite; the model does not explain the measured bounce frequency")
    return CalibrationResult(
        parameters=parameters, values=vals,
        over_etch_per_side=(-0.5 * vals["width"] if "width" in vals else None),
        measured_hz=meas, model_hz=fit,
        residual_hz={k: fit[k] - meas[k] for k in _FAMILIES}, residual_relative=rel,
        rms_relative=float(np.sqrt(np.mean(np.square(list(rel.values()))))),
        weights=dict(zip(_FAMILIES, map(float, wts))),
        nominal_hz=nominal, success=bool(sol.success), message=str(sol.message),
        nfev=int(sol.nfev), jacobian_singular_values=sv, electrostatics=es, notes=tuple(notes))
