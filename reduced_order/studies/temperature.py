"""The sensor over temperature, with the electronics calibrated at the reference temperature.

:func:`temperature_study` runs one device's sensor figures
(:func:`reduced_order.studies.sensor_figures.sensor_figures`, the model of GyroSensor.fmu) at
each temperature of a range: the device's model at T is the model at the design's
``reference_temperature`` T0 scaled by similarity
(:func:`reduced_order.models.temperature.device_at_temperature`), while the electronics keep the
loop designs and the calibration (``Re S`` and ``g a w_D`` of the device at T0) that they were
given at T0, as GyroSensor.fmu's electronics do under its ``die_temperature`` input. Per
temperature: the drive, tilt and bounce frequencies and the tilt split, the lock frequency,
the scale factor of ``rate_2_est`` in open loop and in force rebalance, the bias and the
quadrature (open loop; zero for the symmetric device without damping coupling).

The closed forms of the drift (``q_temperature_exponent`` 0; ``e = E(T)/E(T0)``,
``s = L(T)/L(T0)``): every frequency scales by ``sqrt(e s)``; the mechanical scale factor
``S = g a w / (K_T - M_T w^2 + j w C_T)`` at the lock frequency by ``s^2 sqrt(e s) / (e s^3)
= 1 / sqrt(e s)`` (``g`` and ``M_T`` by ``s^2``, ``K_T`` by ``e s^3``, ``w`` and ``C_T / M_T``
by ``sqrt(e s)``, the amplitude ``a`` held by the AGC), so the open-loop scale factor with a
fixed calibration is ``1 / sqrt(e s)`` times its value at T0; the force rebalance balances the
Coriolis torque ``g a w W``, so its scale factor goes as ``s^2 sqrt(e s)``. At T0 their
coefficients are ``-(alpha_E + alpha_L) / 2`` for the frequencies,
``+(alpha_E + alpha_L) / 2`` in open loop and ``2 alpha_L + (alpha_E + alpha_L) / 2`` in force
rebalance (``alpha_E = youngs_modulus_tc``, ``alpha_L = thermal_expansion``): -30.7, +30.7 and
-25.5 ppm/K for silicon. :func:`closed_form_drift` returns them;
:attr:`TemperatureStudy.coefficients` are the least-squares slopes of the curves over the range.

:func:`plot_temperature_study` draws the curves (three panels, own Agg canvas).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import CELSIUS_ZERO, DRIVE_AMPLITUDE, TEMPERATURE_RANGE_C, TEMPERATURE_STEP_C
from ..models.reductors import device_modal_model
from ..models.temperature import device_at_temperature
from ..physics.design import Design
from ..physics.imperfect_tethers import TetherDeviation
from ..physics.temperature import material_scaling
from ..results import Result
from .sensor_figures import sensor_figures

__all__ = ["MAX_TEMPERATURES", "TemperatureStudy",
           "closed_form_drift", "temperature_study", "plot_temperature_study"]

#: the most temperatures of one study
MAX_TEMPERATURES = 1001
_RAD_S_TO_DEG_H = 180.0 / math.pi * 3600.0


@dataclass(frozen=True)
class TemperatureStudy(Result):
    """One device's sensor figures over temperature (module docstring).

    Attributes
    ----------
    reference_temperature_k : float
        T0, where the electronics are calibrated [K].
    temperature_c : list of float
        The temperatures [degC].
    f_drive_hz, f_tilt_hz, f_bounce_hz : list of float
        Coupled natural frequencies at zero rate [Hz] (``f_tilt_hz`` the lower tilt).
    tilt_split_hz : list of float
        Upper minus lower tilt frequency [Hz].
    lock_frequency_hz : list of float
        The drive PLL's lock frequency (open loop) [Hz].
    scale_factor_open_loop, scale_factor_force_rebalance : list of float
        Change of ``rate_2_est`` per rad/s of ``rate_2`` [1], open loop and force rebalance.
    bias_2_deg_h, bias_3_deg_h, quadrature_2_deg_h, quadrature_3_deg_h : list of float
        Zero-rate outputs in open loop [deg/h].
    reference : dict
        The same figures at T0 (``f_drive_hz``, ``scale_factor_open_loop``, ...).
    coefficients : dict
        Least-squares slopes over the range: ``frequency_tcf_ppm_k`` (drive),
        ``tilt_tcf_ppm_k``, ``bounce_tcf_ppm_k``, ``split_tcf_ppm_k`` and
        ``scale_factor_open_loop_ppm_k``, ``scale_factor_force_rebalance_ppm_k`` relative to the
        value at T0 [ppm/K]; ``bias_2_deg_h_k`` ... ``quadrature_3_deg_h_k`` [deg/h/K].
    closed_form : dict
        :func:`closed_form_drift` of the design [ppm/K].
    """

    reference_temperature_k: float
    temperature_c: list[float]
    f_drive_hz: list[float]
    f_tilt_hz: list[float]
    f_bounce_hz: list[float]
    tilt_split_hz: list[float]
    lock_frequency_hz: list[float]
    scale_factor_open_loop: list[float]
    scale_factor_force_rebalance: list[float]
    bias_2_deg_h: list[float]
    bias_3_deg_h: list[float]
    quadrature_2_deg_h: list[float]
    quadrature_3_deg_h: list[float]
    reference: dict[str, float]
    coefficients: dict[str, float]
    closed_form: dict[str, float]


def closed_form_drift(design: Design) -> dict[str, float]:
    """The drift coefficients at the reference temperature in closed form (module docstring).

    Parameters
    ----------
    design : Design
        Its ``youngs_modulus_tc`` and ``thermal_expansion`` (``q_temperature_exponent`` 0).

    Returns
    -------
    dict
        ``frequency_tcf_ppm_k``, ``scale_factor_open_loop_ppm_k``,
        ``scale_factor_force_rebalance_ppm_k`` [ppm/K].
    """
    half = 0.5 * (design.youngs_modulus_tc + design.thermal_expansion)
    return {"frequency_tcf_ppm_k": 1e6 * half,
            "scale_factor_open_loop_ppm_k": -1e6 * half,
            "scale_factor_force_rebalance_ppm_k": 1e6 * (2.0 * design.thermal_expansion + half)}


def _temperatures(start_c: float, stop_c: float, step_c: float) -> np.ndarray:
    if not all(math.isfinite(v) for v in (start_c, stop_c, step_c)):
        raise ValueError("the temperatures must be finite numbers")
    if not (step_c > 0.0 and stop_c >= start_c):
        raise ValueError(f"need a step > 0 and --to >= --from (got from {start_c:g}, to "
                         f"{stop_c:g}, step {step_c:g} degC)")
    n = int(math.floor((stop_c - start_c) / step_c * (1.0 + 1e-12))) + 1
    if n > MAX_TEMPERATURES:
        raise ValueError(f"{n} temperatures: at most {MAX_TEMPERATURES}")
    return start_c + step_c * np.arange(n)


def _figures(design: Design, deviations: Sequence[TetherDeviation], reference, temperature_k,
             drive_amplitude: float, damping_coupling) -> dict[str, float]:
    model = device_at_temperature(reference, design, temperature_k)
    f = model.coupled_frequencies_hz()
    common = {"model": model, "calibration": reference, "drive_amplitude": drive_amplitude,
              "temperature": temperature_k, "damping_coupling": damping_coupling}
    ol = sensor_figures(design, deviations, **common)
    fr = sensor_figures(design, deviations, force_rebalance=True, **common)
    return {"f_drive_hz": float(f[0]), "f_tilt_hz": float(f[1]), "f_bounce_hz": float(f[3]),
            "tilt_split_hz": float(f[2] - f[1]), "lock_frequency_hz": ol["lock_frequency_hz"],
            "scale_factor_open_loop": ol["scale_factor_2"],
            "scale_factor_force_rebalance": fr["scale_factor_2"],
            "bias_2_deg_h": ol["bias_2_rad_s"] * _RAD_S_TO_DEG_H,
            "bias_3_deg_h": ol["bias_3_rad_s"] * _RAD_S_TO_DEG_H,
            "quadrature_2_deg_h": ol["quadrature_2_rad_s"] * _RAD_S_TO_DEG_H,
            "quadrature_3_deg_h": ol["quadrature_3_rad_s"] * _RAD_S_TO_DEG_H}


def temperature_study(design: Design, deviations: Sequence[TetherDeviation] = (), *,
                      start_c: float = TEMPERATURE_RANGE_C[0],
                      stop_c: float = TEMPERATURE_RANGE_C[1],
                      step_c: float = TEMPERATURE_STEP_C,
                      drive_amplitude: float = DRIVE_AMPLITUDE,
                      damping_coupling: tuple[float, float] | None = None) -> TemperatureStudy:
    """The sensor figures of one device from ``start_c`` to ``stop_c`` (module docstring).

    Parameters
    ----------
    design : Design
        The nominal design (its material's temperature coefficients and T0).
    deviations : sequence of TetherDeviation
        The four tethers' deviations (default none: the symmetric device).
    start_c, stop_c, step_c : float
        The temperatures [degC]: ``start_c, start_c + step_c, ...`` up to ``stop_c``.
    drive_amplitude : float
        Drive amplitude setpoint [rad].
    damping_coupling : tuple of 2 floats, optional
        Drive-tilt damping couplings ``(kappa_2, kappa_3)`` [1] (default the design's).

    Returns
    -------
    TemperatureStudy

    Raises
    ------
    ValueError
        An empty or too long range, or a temperature outside the material model.
    """
    temps_c = _temperatures(float(start_c), float(stop_c), float(step_c))
    deviations = tuple(deviations) or (TetherDeviation(),) * 4
    reference = device_modal_model(design, deviations)
    t0 = float(design.reference_temperature)
    for t in (temps_c[0], temps_c[-1]):
        material_scaling(design, t + CELSIUS_ZERO)  # ValueError outside the material model
    args = (design, deviations, reference)
    rows = [_figures(*args, t + CELSIUS_ZERO, drive_amplitude, damping_coupling)
            for t in temps_c]
    ref = _figures(*args, t0, drive_amplitude, damping_coupling)
    curves = {k: [r[k] for r in rows] for k in ref}
    dt = temps_c + CELSIUS_ZERO - t0

    def slope(key: str, relative: bool) -> float:
        y = np.asarray(curves[key])
        if dt.size < 2:
            return 0.0
        b = float(np.polyfit(dt, y, 1)[0])
        return 1e6 * b / ref[key] if relative else b

    coefficients = {
        "frequency_tcf_ppm_k": slope("f_drive_hz", True),
        "tilt_tcf_ppm_k": slope("f_tilt_hz", True),
        "bounce_tcf_ppm_k": slope("f_bounce_hz", True),
        "split_tcf_ppm_k": slope("tilt_split_hz", True) if ref["tilt_split_hz"] else 0.0,
        "scale_factor_open_loop_ppm_k": slope("scale_factor_open_loop", True),
        "scale_factor_force_rebalance_ppm_k": slope("scale_factor_force_rebalance", True),
        **{f"{k}_k": slope(k, False) for k in ("bias_2_deg_h", "bias_3_deg_h",
                                               "quadrature_2_deg_h", "quadrature_3_deg_h")},
    }
    return TemperatureStudy(reference_temperature_k=t0, temperature_c=temps_c.tolist(),
                            **curves, reference=ref, coefficients=coefficients,
                            closed_form=closed_form_drift(design))


def plot_temperature_study(study: TemperatureStudy, out_dir: str | os.PathLike,
                           name: str = "temperature.png") -> Path:
    """Three panels over temperature: the frequencies' change [ppm] (drive, tilt, bounce), the
    scale factors' change [ppm] (open loop and force rebalance, with the closed forms), the
    bias and quadrature [deg/h].

    Parameters
    ----------
    study : TemperatureStudy
        From :func:`temperature_study`.
    out_dir : str or Path
        Folder of the PNG (created).
    name : str
        File name.

    Returns
    -------
    Path
        The PNG written.
    """
    from ..analysis.plots import new_figure, save_figure, tidy_figure

    t = np.asarray(study.temperature_c)
    ref = study.reference
    t0_c = study.reference_temperature_k - CELSIUS_ZERO
    fig, ax = new_figure(3, 1, figsize=(8.0, 9.0), sharex=True)
    a = ax[0, 0]
    for key, label, style in (("f_drive_hz", "drive", "-"), ("f_tilt_hz", "tilt", "--"),
                              ("f_bounce_hz", "bounce", ":")):
        a.plot(t, 1e6 * (np.asarray(getattr(study, key)) / ref[key] - 1.0), style, label=label)
    a.set_ylabel("frequency change [ppm]")
    a.set_title(f"Natural frequencies, {study.coefficients['frequency_tcf_ppm_k']:+.2f} ppm/K")
    a.legend()
    a = ax[1, 0]
    closed = study.closed_form
    for key, label in (("scale_factor_open_loop", "open loop"),
                       ("scale_factor_force_rebalance", "force rebalance")):
        c = study.coefficients[f"{key}_ppm_k"]
        a.plot(t, 1e6 * (np.asarray(getattr(study, key)) / ref[key] - 1.0), "o-", ms=3,
               label=f"{label} ({c:+.2f} ppm/K)")
        a.plot(t, closed[f"{key}_ppm_k"] * (t - t0_c), "k:", lw=1.0)
    a.set_ylabel("scale-factor change [ppm]")
    a.set_title("Scale factor, electronics calibrated at "
                f"{study.reference_temperature_k:g} K (dotted: closed forms at T0)")
    a.legend()
    a = ax[2, 0]
    for key, label in (("bias_2_deg_h", "bias 2"), ("bias_3_deg_h", "bias 3"),
                       ("quadrature_2_deg_h", "quadrature 2"),
                       ("quadrature_3_deg_h", "quadrature 3")):
        a.plot(t, getattr(study, key), label=label)
    a.set_ylabel("zero-rate output [deg/h]")
    a.set_xlabel("temperature [degC]")
    a.set_title("Bias and quadrature (open loop)")
    a.legend()
    for row in ax:
        row[0].grid(True, alpha=0.3)
    tidy_figure(fig)
    return save_figure(fig, Path(out_dir) / name)
