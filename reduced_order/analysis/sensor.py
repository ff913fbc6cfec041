"""The sensor seen through python-control: GyroSensor's model with named signals, its rate-noise
spectra, the predicted Allan deviation and the noise budget.

:func:`gyro_sensor` builds the baseband sensor (:func:`reduced_order.models.sensor.sensor_model`)
with the electronics of the loop designs (:func:`reduced_order.analysis.loops.design_electronics`,
the defaults of the carrier-level electronics FMUs too) and the calibration of the nominal
device; :func:`gyro_sensor_lti` is it as a :class:`control.StateSpace` about the locked, zero-rate
operating point (inputs ``rate_1..3`` and the unit white noises, outputs
:data:`reduced_order.signals.GYRO_SENSOR_OUTPUTS`).

Noise conventions (IEEE Std 952): the one-sided rate PSD ``S(f)`` [(rad/s)^2/Hz] of an output is
``2 sum |G_k(j 2 pi f)|^2`` over the unit white inputs ``k`` of a source; white rate noise has
the angle random walk ``N = sqrt(S/2)`` [rad/sqrt(s)] (``sigma(tau) = N / sqrt(tau)``); 1/f rate
noise ``S = h_-1 / f`` has the bias instability ``B = sqrt(pi h_-1)`` (its flat Allan deviation is
``0.664 B``). :func:`predicted_allan` integrates ``sigma^2(tau) = 2 int S(f) sin^4(pi f tau) /
(pi f tau)^2 df``, the Allan variance of the whole spectrum.

Predicted bias instability (:func:`predicted_bias_instability`): the minimum over ``tau`` of the
predicted Allan deviation divided by 0.664, over :data:`BIAS_TAU_RANGE_S` whatever the length of
a record. The white noise falls as ``tau^-1/2`` and meets the flicker floor ``0.664 B`` at
``tau = (N / 0.664 B)^2``, about 600 s for the paper device at 2 mrad (2.92 deg/sqrt(h),
10.8 deg/h); the range runs to 5e3 s, the end of the flicker model's flat Allan floor
(:data:`reduced_order.models.flicker.FLICKER_BAND_HZ`: below its lowest corner the model's
spectrum levels off and its Allan deviation falls again, an artefact of the model, not a
device's). There the white noise still adds to the floor and the deviation still falls, so the
minimum sits at 5e3 s: 11.1 deg/h, 3 % above the budget's ``B``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np

from ..constants import ARW_TAU_MIN_S
from ..models.flicker import FLICKER_BAND_HZ
from ..models.modal_model import ModalModel
from ..models.sensor import (
    SensorElectronics,
    SensorModel,
    SensorNoise,
    gyro_sensor_parameters,
    sensor_model,
)
from ..results import Result
from ..signals import RATES, names
from .loops import ElectronicsDesign, design_electronics
from .noise_budget import bias_instability, deg_per_hour, deg_per_root_hour

__all__ = ["NOISE_SOURCES", "BIAS_TAU_RANGE_S", "NoiseBudget", "AllanMinimum",
           "sensor_electronics", "gyro_sensor", "adc_sampled", "gyro_sensor_lti",
           "rate_noise_psd", "predicted_allan", "predicted_bias_instability", "noise_budget",
           "noise_floor_hz"]

#: the noise sources of the sensor, in the order of the budget
NOISE_SOURCES = ("thermomechanical", "pickoff", "flicker", "quantisation")
#: averaging times [s] over which the predicted Allan deviation is searched for its minimum: from
#: the shortest read-off time (above the sense low-pass) to a twentieth of the period of the
#: lowest flicker corner (5e3 s), the end of the flicker model's flat Allan floor (beyond it the
#: floor falls below its 0.27 dB ripple)
BIAS_TAU_RANGE_S = (ARW_TAU_MIN_S, 0.05 / FLICKER_BAND_HZ[0])


def sensor_electronics(design: ElectronicsDesign, nominal: ModalModel,
                       force_rebalance: bool = False) -> SensorElectronics:
    """The sensor's electronics from the loop designs, calibrated on the nominal device.

    Parameters
    ----------
    design : ElectronicsDesign
        :func:`~reduced_order.analysis.loops.design_electronics` (gains, filters, setpoint).
    nominal : ModalModel
        The nominal device whose calibration the electronics use.
    force_rebalance : bool
        Sense mode.
    """
    drive, sense = design.drive_parameters(), design.sense_parameters(force_rebalance)
    # a calibration of 0: the nominal device's at the setpoint
    return SensorElectronics.from_parameters(
        {**gyro_sensor_parameters(drive, sense), "scale_factor": 0.0,
         "rebalance_scale_factor": 0.0}, nominal)


def gyro_sensor(model: ModalModel, nominal: ModalModel | None = None, *,
                force_rebalance: bool = False, noise: SensorNoise | None = None,
                design: ElectronicsDesign | None = None) -> SensorModel:
    """The baseband sensor of a device with the project's electronics.

    Parameters
    ----------
    model : ModalModel
        The device (symmetric or imperfect).
    nominal : ModalModel, optional
        The nominal device the electronics are designed and calibrated for (default ``model``).
    force_rebalance : bool
        Sense mode.
    noise : SensorNoise, optional
        Noise sources; an ``adc_sample_interval`` of 0 means the carrier-level step
        ``T_drive / 32`` of the nominal device (:func:`adc_sampled`).
    design : ElectronicsDesign, optional
        The loop designs (default: :func:`design_electronics` of ``nominal``).

    Returns
    -------
    SensorModel
    """
    nominal = model if nominal is None else nominal
    design = design_electronics(nominal) if design is None else design
    noise = None if noise is None else adc_sampled(noise, nominal)
    return sensor_model(model, sensor_electronics(design, nominal, force_rebalance), noise)


def adc_sampled(noise: SensorNoise, nominal: ModalModel) -> SensorNoise:
    """``noise`` with the ADC sampling at the carrier-level step ``T_drive / 32`` of the nominal
    device, unless it has a sample interval already.

    Parameters
    ----------
    noise : SensorNoise
        Noise sources.
    nominal : ModalModel
        The nominal device (its drive frequency).
    """
    if noise.adc_sample_interval != 0.0:
        return noise
    return dataclasses.replace(noise, adc_sample_interval=nominal.communication_step())


def gyro_sensor_lti(sensor: SensorModel, name: str = "gyro_sensor") -> control.StateSpace:
    """The sensor about its locked zero-rate operating point as a named :class:`control.StateSpace`.

    Parameters
    ----------
    sensor : SensorModel
        From :func:`gyro_sensor`.
    name : str
        System name for :func:`control.interconnect`.

    Returns
    -------
    control.StateSpace
        Inputs ``rate_1, rate_2, rate_3`` [rad/s] then the unit white noises (named
        ``<source>:<detail>``); outputs ``rate_2_est ... drive_amplitude`` as deviations from
        :attr:`SensorModel.steady_outputs` (the delta angles, integrals of the rate outputs
        over a step, are left out).

    Examples
    --------
    >>> from reduced_order import preset, symmetric_modal_model
    >>> sys = gyro_sensor_lti(gyro_sensor(symmetric_modal_model(preset("paper"))))
    >>> round(float(control.dcgain(sys[["rate_2_est"], ["rate_2"]])), 6)  # calibrated
    1.0
    """
    k = sensor.dynamic_states
    B = np.hstack([sensor.B_u[k, :3], sensor.B_w[k]])
    C = sensor.C[:5, k]
    return control.ss(sensor.A[k, k], B, C, np.zeros((C.shape[0], B.shape[1])),
                      inputs=list(names(RATES)) + list(sensor.noise_names),
                      outputs=list(sensor.output_names[:5]), states=list(sensor.state_names[k]),
                      name=name)


def rate_noise_psd(sensor: SensorModel, frequencies_hz: Sequence[float],
                   output: str = "rate_2_est", sources: Sequence[str] = NOISE_SOURCES
                   ) -> np.ndarray:
    """One-sided PSD of an output from the given noise sources, by python-control.

    Parameters
    ----------
    sensor : SensorModel
        From :func:`gyro_sensor` with noise.
    frequencies_hz : sequence of float
        Frequencies [Hz] (> 0).
    output : str
        Output name (one of the first five: the rates, quadratures and amplitude).
    sources : sequence of str
        Among ``thermomechanical``, ``pickoff`` (the white readout, quantisation included),
        ``flicker``.

    Returns
    -------
    ndarray
        ``S(f)`` [(rad/s)^2/Hz for the rate outputs].
    """
    cols = np.concatenate([sensor.noise_columns(s) for s in sources]) if sources else []
    cols = np.asarray(cols, dtype=int)
    if cols.size == 0:
        return np.zeros(len(frequencies_hz))
    j = list(sensor.output_names).index(output)
    k = sensor.dynamic_states
    sys = control.ss(sensor.A[k, k], sensor.B_w[k][:, cols], sensor.C[[j], k],
                     np.zeros((1, cols.size)))
    w = 2.0 * np.pi * np.asarray(frequencies_hz, dtype=float)
    G = np.asarray(control.frequency_response(sys, w).complex).reshape(cols.size, w.size)
    return 2.0 * np.sum(np.abs(G) ** 2, axis=0)


def predicted_allan(sensor: SensorModel, tau_s: Sequence[float], output: str = "rate_2_est",
                    sources: Sequence[str] = NOISE_SOURCES) -> np.ndarray:
    """Allan deviation of an output from its rate PSD (module docstring).

    Parameters
    ----------
    sensor : SensorModel
        From :func:`gyro_sensor` with noise.
    tau_s : sequence of float
        Averaging times [s].
    output : str
        Output name.
    sources : sequence of str
        Noise sources (:func:`rate_noise_psd`).

    Returns
    -------
    ndarray
        sigma(tau) [rad/s].
    """
    f = np.logspace(-8, 4, 2400)
    S = rate_noise_psd(sensor, f, output, sources)
    out = []
    for tau in np.asarray(tau_s, dtype=float):
        x = np.pi * f * tau
        kernel = np.sin(x) ** 4 / x ** 2
        out.append(math.sqrt(2.0 * np.trapezoid(S * kernel * f, np.log(f))))
    return np.array(out)


@dataclass(frozen=True)
class AllanMinimum(Result):
    """The predicted Allan deviation over :data:`BIAS_TAU_RANGE_S` and its minimum.

    Attributes
    ----------
    tau_s : ndarray
        Averaging times [s].
    adev_rad_s : ndarray
        Predicted Allan deviation there [rad/s].
    tau_min_s : float
        Averaging time of the minimum [s].
    adev_min_rad_s : float
        The minimum [rad/s].
    bias_instability : float
        ``adev_min_rad_s / 0.664`` (IEEE Std 952) [rad/s].
    """

    tau_s: np.ndarray
    adev_rad_s: np.ndarray
    tau_min_s: float
    adev_min_rad_s: float
    bias_instability: float


def predicted_bias_instability(sensor: SensorModel, output: str = "rate_2_est",
                               sources: Sequence[str] = NOISE_SOURCES,
                               tau_range_s: tuple[float, float] = BIAS_TAU_RANGE_S,
                               per_decade: int = 10) -> AllanMinimum:
    """Bias instability from the minimum of the predicted Allan deviation (IEEE Std 952).

    :func:`predicted_allan` on a logarithmic grid of ``per_decade`` averaging times per decade
    over ``tau_range_s`` (independent of any record), its minimum ``sigma_min`` and
    ``B = sigma_min / 0.664`` (see the module docstring for where the minimum sits).

    Parameters
    ----------
    sensor : SensorModel
        From :func:`gyro_sensor` with noise.
    output : str
        Output name.
    sources : sequence of str
        Noise sources (:func:`rate_noise_psd`).
    tau_range_s : (float, float)
        Shortest and longest averaging time [s].
    per_decade : int
        Grid points per decade of ``tau``.

    Returns
    -------
    AllanMinimum
    """
    lo, hi = (float(t) for t in tau_range_s)
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f"tau_range_s must be 0 < lo < hi [s], got {tau_range_s!r}")
    tau = np.geomspace(lo, hi, max(2, int(math.ceil(per_decade * math.log10(hi / lo))) + 1))
    adev = predicted_allan(sensor, tau, output, sources)
    i = int(np.argmin(adev))
    return AllanMinimum(tau_s=tau, adev_rad_s=adev, tau_min_s=float(tau[i]),
                        adev_min_rad_s=float(adev[i]), bias_instability=bias_instability(adev))


@dataclass(frozen=True)
class NoiseBudget(Result):
    """Each source's share of the rate noise of one output.

    Attributes
    ----------
    output : str
        The output (``rate_2_est``).
    arw : dict of str to float
        Angle random walk per white source [rad/sqrt(s)]: ``thermomechanical``, ``pickoff``,
        ``quantisation`` (0 for ``flicker``).
    total_arw : float
        All white sources together [rad/sqrt(s)].
    bias_instability : float
        From the flicker source, ``sqrt(pi h_-1)`` [rad/s] (0 without flicker).
    """

    output: str
    arw: dict[str, float]
    total_arw: float
    bias_instability: float

    def rows(self) -> list[dict[str, float | str]]:
        """The ``gyro-fmu noise --json`` budget rows ``[{"source", "arw_deg_rt_h"}, ...]``
        (flicker with its bias instability ``bias_instability_deg_h``)."""
        rows: list[dict[str, float | str]] = []
        for source in NOISE_SOURCES:
            row: dict[str, float | str] = {"source": source,
                                           "arw_deg_rt_h": deg_per_root_hour(self.arw[source])}
            if source == "flicker":
                row["bias_instability_deg_h"] = deg_per_hour(self.bias_instability)
            rows.append(row)
        return rows


def noise_budget(sensor: SensorModel, noise: SensorNoise, output: str = "rate_2_est"
                 ) -> NoiseBudget:
    """The ARW of each white source and the bias instability of the flicker, by python-control.

    The white readout of the model is ``sqrt(pickoff_noise^2 + adc_lsb^2 h_e / 6)``; its ARW is
    split in proportion to the two terms (they add in power).

    Parameters
    ----------
    sensor : SensorModel
        From :func:`gyro_sensor` with ``noise``.
    noise : SensorNoise
        Its noise sources.
    output : str
        Output name.

    Returns
    -------
    NoiseBudget
    """
    f_white = np.array([1e-2 * noise_floor_hz(sensor)])

    def arw(sources: Sequence[str]) -> float:
        return math.sqrt(rate_noise_psd(sensor, f_white, output, sources)[0] / 2.0)

    readout = arw(["pickoff"])
    density = noise.readout_density
    quantisation_power = noise.adc_lsb ** 2 * noise.adc_sample_interval / 6.0
    share = quantisation_power / density ** 2 if density > 0.0 else 0.0
    values = {"thermomechanical": arw(["thermomechanical"]),
              "pickoff": readout * math.sqrt(1.0 - share),
              "flicker": 0.0,
              "quantisation": readout * math.sqrt(share)}
    bias = 0.0
    if sensor.noise_columns("flicker").size:
        # h_-1 = f S_flicker(f) in the 1/f band, read where the filters are flat
        f = np.array([1e-3 * noise_floor_hz(sensor)])
        h1 = float(f[0] * rate_noise_psd(sensor, f, output, ["flicker"])[0])
        bias = math.sqrt(math.pi * h1)
    total = math.sqrt(values["thermomechanical"] ** 2 + readout ** 2)
    return NoiseBudget(output=output, arw=values, total_arw=total, bias_instability=bias)


def noise_floor_hz(sensor: SensorModel) -> float:
    """The slowest pole of the signal path [Hz] (the filters and loops), above which the
    rate-noise spectra are not flat: white levels are read well below it.

    Parameters
    ----------
    sensor : SensorModel
        The sensor (its flicker processes and delta angles are left out).
    """
    keep = np.array([not n.startswith(("flicker", "angle_")) for n in sensor.state_names])
    poles = np.linalg.eigvals(sensor.A[np.ix_(keep, keep)])  # no flicker, no delta angles
    return float(np.min(np.abs(poles)) / (2.0 * np.pi))
