"""``gyro-fmu demo``: build the FMUs if needed, run the closed-loop experiment, report and plot.

Runs :func:`system_examples.experiment.run_experiment` in both sense modes (open loop and force
rebalance) over MemsGyro.fmu + DriveElectronics.fmu + SenseElectronics.fmu with fmpy, then

* prints the results table (or, with ``--json``, one JSON object, SI units) with the measured
  figures next to the python-control predictions and a pass/fail column for the issue's
  criteria (:data:`CRITERIA`);
* writes ``results.json``, ``closed_loop_<mode>.csv`` (time series) and the PNG plots
  ``drive.png`` (amplitude settling and PLL lock), ``sense_channels.png`` (demodulated tilt
  channels, rebalance torques) and ``rate_estimates.png`` (rate estimates vs the rate table,
  with the predicted step responses).

JSON keys (SI): ``f_drive_hz``, ``drive_frequency_hz``, ``amplitude_setpoint_rad``,
``drive_amplitude_rad``, ``settling_time_s``, ``settling_time_predicted_s`` (drive: from the
open-loop run; ``runs`` has both), and per mode and axis (``{"open_loop": {"rate_2": ..,
"rate_3": ..}, "force_rebalance": {...}}``) ``scale_factor_measured``,
``scale_factor_predicted``, ``cross_axis_ratio``, ``bias_rad_s``, ``bandwidth_hz_measured``,
``bandwidth_hz_predicted``; plus ``checks``, ``passed``, ``designs``, ``runtime``, ``files``.

Imperfect device (issue 6): unless ``perturbations`` is empty the demo also runs, in open loop,
the device with the tether deviations :data:`~system_examples.experiment.DEFAULT_PERTURBATIONS`
(``gyro-fmu demo --perturb SPEC ...`` to choose others, ``--no-imperfect`` to skip): MemsGyro.fmu
with its ``tether<j>_...`` parameters, the electronics designed for and calibrated on that
device's reduced-order model. ``res["imperfect"]`` holds per axis (``"rate_2"``, ``"rate_3"``)
``quadrature_rad_s_measured/predicted`` (zero-rate ``quadrature_<k>_est``),
``cross_axis_ratio_measured/predicted`` (change of the other axis' estimate per unit rate step),
``bias_rad_s_measured/predicted`` (zero-rate in-phase output), ``scale_factor_measured/predicted``
and their ``*_error_relative``, the python-control prediction
(:func:`reduced_order.analysis.sense_chain.imperfect_sense_prediction`) and the
:func:`reduced_order.imperfect.analyse` figures; the checks ``imperfect_quadrature.<axis>`` and
``imperfect_cross_axis.<axis>`` require 10 % agreement. Files: ``closed_loop_imperfect.csv``,
``imperfect.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from .closed_loop import SimResult, true_amplitude
from .experiment import (DEFAULT_PERTURBATIONS, IMPERFECT_EXPERIMENT, MODES, Experiment,
                         fmu_paths, imperfect_setup, paper_design, run_experiment)

__all__ = ["CRITERIA", "ensure_fmus", "run_demo", "results_table", "write_plots",
           "write_imperfect_plot", "json_ready", "json_text", "write_atomic"]

#: the issue's acceptance criteria: name -> (description, limit)
CRITERIA = {
    "pll_lock": ("|f_lock / f_drive - 1|", 5e-4),
    "amplitude": ("|a / a_set - 1|", 0.01),
    "settling_time": ("|t_s / t_s,pred - 1|", 0.20),
    "scale_factor": ("|SF / SF_pred - 1|", 0.01),
    "cross_axis": ("|cross-axis output / step|", 0.01),
    "bias": ("|zero-rate output / step|", 0.001),
    "bandwidth": ("|BW / BW_pred - 1|", 0.10),
    "imperfect_quadrature": ("|Q / Q_pred - 1| (imperfect device, zero rate)", 0.10),
    "imperfect_cross_axis": ("|cross-axis / cross-axis_pred - 1| (imperfect device)", 0.10),
}


def json_ready(obj: Any, notes: bool = True) -> Any:
    """``obj`` as plain JSON types: objects with ``to_dict()`` through it, numpy scalars and
    arrays as numbers and lists, tuples as lists, paths as strings, and every non-finite float as
    ``None``; with ``notes``, a dictionary entry ``key`` that became (or holds) null gets a
    neighbour ``key_note`` saying why (``"not finite: nan"``).

    Parameters
    ----------
    obj : any
        Dictionaries, sequences, numbers, strings, numpy values, paths, dataclasses and objects
        with ``to_dict()``.
    notes : bool
        Add the ``key_note`` entries.

    Raises
    ------
    TypeError
        For any other type.
    """
    if hasattr(obj, "to_dict") and callable(obj.to_dict):
        return json_ready(obj.to_dict(), notes)
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist(), notes)
    if isinstance(obj, np.generic):
        return json_ready(obj.item(), notes)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, dict):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out[str(k)] = json_ready(v, notes)
            why = _non_finite(v) if notes else None
            if why and f"{k}_note" not in obj:
                out[f"{k}_note"] = why
        return out
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [json_ready(v, notes) for v in obj]
    if isinstance(obj, complex):
        return json_ready([obj.real, obj.imag], notes)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return json_ready(asdict(obj), notes)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def _non_finite(v: Any) -> str | None:
    """Why ``v`` (a number or a flat sequence of numbers) is written with nulls, or None."""
    if isinstance(v, (float, np.floating)) and not math.isfinite(v):
        return f"not finite: {float(v)!r}"
    if isinstance(v, (list, tuple, np.ndarray)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            return None
        bad = int(a.size - np.count_nonzero(np.isfinite(a)))
        if bad:
            return f"{bad} of {a.size} values not finite (written as null)"
    return None


def json_text(obj: Any, indent: int | None = None) -> str:
    """Strict JSON text of ``obj`` (:func:`json_ready`; never ``NaN`` or ``Infinity``).

    Parameters
    ----------
    obj : any
        See :func:`json_ready`.
    indent : int or None
        As :func:`json.dumps`.
    """
    return json.dumps(json_ready(obj), indent=indent, allow_nan=False)


def write_atomic(path: str | os.PathLike, write) -> Path:
    """Create ``path`` through ``write(tmp_path)`` and ``os.replace``: an interrupted run leaves
    either the previous file or the complete new one, never a truncated one.

    Parameters
    ----------
    path : path
        The file to create or replace.
    write : callable
        ``write(tmp)`` writes the complete content to the path ``tmp`` (same folder).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def ensure_fmus(fmu_dir: str | os.PathLike, rebuild: bool = False, log=None) -> dict[str, Path]:
    """Build the three FMUs into ``fmu_dir`` unless they are all there already."""
    paths = fmu_paths(fmu_dir)
    if rebuild or not all(p.is_file() for p in paths.values()):
        from fmu_src.build import build_all

        if log:
            log(f"building the FMUs into {fmu_dir} ...")
        build_all(fmu_dir)
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        raise RuntimeError(f"FMU build did not produce {missing}")
    return paths


def _check(value: float, limit: float) -> dict[str, Any]:
    return {"value": float(value), "limit": limit,
            "passed": bool(math.isfinite(value) and abs(value) <= limit)}


def _per_mode(analyses: dict[str, dict], key: str, pred_key: str | None = None) -> dict:
    out = {}
    for mode, an in analyses.items():
        if pred_key is None:
            out[mode] = {ax: v[key] for ax, v in an["axes"].items()}
        else:
            out[mode] = {ax: an["predictions"]["axes"][ax][pred_key] for ax in an["axes"]}
    return out


def _summary(analyses: dict[str, dict], design, experiment: Experiment, backend: str
             ) -> dict[str, Any]:
    first = analyses[next(iter(analyses))]
    d = first["drive"]
    res: dict[str, Any] = {
        "f_drive_hz": d["f_drive_hz"],
        "drive_frequency_hz": d["drive_frequency_hz"],
        "lock_error_relative": d["lock_error_relative"],
        "lock_time_s": d["lock_time_s"],
        "lock_time_predicted_s": first["predictions"]["lock_time_s"],
        "amplitude_setpoint_rad": d["amplitude_setpoint_rad"],
        "drive_amplitude_rad": d["drive_amplitude_rad"],
        "amplitude_error_relative": d["amplitude_error_relative"],
        "settling_time_s": d["settling_time_s"],
        "settling_time_predicted_s": first["predictions"]["settling_time_s"],
        "scale_factor_measured": _per_mode(analyses, "scale_factor_measured"),
        "scale_factor_predicted": _per_mode(analyses, "scale_factor_measured", "scale_factor"),
        "cross_axis_ratio": _per_mode(analyses, "cross_axis_ratio"),
        "bias_rad_s": _per_mode(analyses, "bias_rad_s"),
        "bandwidth_hz_measured": _per_mode(analyses, "bandwidth_hz_measured"),
        "bandwidth_hz_predicted": _per_mode(analyses, "bandwidth_hz_measured", "bandwidth_hz"),
        "quadrature_rad_s": _per_mode(analyses, "quadrature_rad_s"),
        "mechanical_scale_factor_measured": {
            ax: v["mechanical_scale_factor_measured"]
            for ax, v in analyses.get("open_loop", {"axes": {}})["axes"].items()},
        "mechanical_scale_factor_predicted": design.sense_filter.predictions["mechanical_scale_factor"],
        "rate_step_rad_s": experiment.rate_step,
    }
    checks: dict[str, Any] = {
        "pll_lock": _check(res["lock_error_relative"], CRITERIA["pll_lock"][1]),
        "amplitude": _check(res["amplitude_error_relative"], CRITERIA["amplitude"][1]),
        "settling_time": _check(res["settling_time_s"] / res["settling_time_predicted_s"] - 1.0,
                                CRITERIA["settling_time"][1]),
    }
    for mode, an in analyses.items():
        for ax, v in an["axes"].items():
            p = an["predictions"]["axes"][ax]
            tag = f"{mode}.{ax}"
            checks[f"scale_factor.{tag}"] = _check(v["scale_factor_measured"] / p["scale_factor"] - 1.0,
                                                   CRITERIA["scale_factor"][1])
            checks[f"cross_axis.{tag}"] = _check(v["cross_axis_ratio"], CRITERIA["cross_axis"][1])
            checks[f"bias.{tag}"] = _check(v["bias_ratio"], CRITERIA["bias"][1])
            checks[f"bandwidth.{tag}"] = _check(v["bandwidth_hz_measured"] / p["bandwidth_hz"] - 1.0,
                                                CRITERIA["bandwidth"][1])
    res["checks"] = checks
    res["passed"] = all(c["passed"] for c in checks.values())
    res["designs"] = {
        "pll": design.pll.to_dict(), "agc": design.agc.to_dict(),
        "sense_lpf": design.sense_filter.to_dict(),
        "force_rebalance": {**design.force_rebalance.to_dict(),
                            "axes": design.sense_predictions("force_rebalance")},
        "drive_lpf": {"order": design.drive_lpf[0], "cutoff_hz": design.drive_lpf[1]},
    }
    res["runs"] = {mode: {k: v for k, v in an.items() if k != "predictions"}
                   for mode, an in analyses.items()}
    res["runtime"] = {mode: {"wall_s": an["wall_time_s"], "steps": an["steps"],
                             "simulated_s": an["simulated_time_s"],
                             "speed_sim_s_per_wall_s": an["speed_sim_s_per_wall_s"],
                             "us_per_step": 1e6 * an["wall_time_s"] / an["steps"]}
                      for mode, an in analyses.items()}
    res["experiment"] = asdict(experiment)
    res["backend"] = backend
    return res


def _imperfect_summary(an: dict[str, Any], experiment: Experiment) -> tuple[dict, dict]:
    """(``res["imperfect"]``, checks) of the open-loop run of the imperfect device."""
    cmp_ = an["imperfect"]
    pred = an["predictions"]["imperfect"]
    axes = cmp_["axes"]
    keys = ("quadrature_rad_s", "cross_axis_ratio", "bias_rad_s", "scale_factor")
    out: dict[str, Any] = {**an["device"]}
    for k in keys:
        for suffix in ("measured", "predicted", "error_relative"):
            out[f"{k}_{suffix}"] = {ax: v[f"{k}_{suffix}"] for ax, v in axes.items()
                                    if f"{k}_{suffix}" in v}
    out["quadrature_change_measured"] = {ax: v["quadrature_change_measured"] for ax, v in axes.items()}
    out["quadrature_change_predicted"] = {ax: v["quadrature_change_predicted"] for ax, v in axes.items()}
    out["analyse"] = {**(pred.imperfect_analyse.to_dict() if pred.imperfect_analyse else {}),
                      "quadrature_rad_s_per_axis": {ax: v.get("quadrature_analyse_rad_s")
                                                    for ax, v in axes.items()},
                      "cross_axis_per_axis": {ax: v.get("cross_axis_analyse")
                                              for ax, v in axes.items()}}
    out["prediction"] = pred.to_dict()
    out["lock_frequency_hz_measured"] = cmp_["lock_frequency_hz_measured"]
    out["lock_frequency_hz_predicted"] = cmp_["lock_frequency_hz_predicted"]
    out["scale_factor_calibration"] = cmp_["scale_factor_calibration"]
    out["mode"] = "open_loop"
    out["experiment"] = asdict(experiment)
    out["drive"] = an["drive"]
    checks = {}
    for ax, v in axes.items():
        checks[f"imperfect_quadrature.{ax}"] = _check(v["quadrature_rad_s_error_relative"],
                                                      CRITERIA["imperfect_quadrature"][1])
        checks[f"imperfect_cross_axis.{ax}"] = _check(v["cross_axis_ratio_error_relative"],
                                                      CRITERIA["imperfect_cross_axis"][1])
    return out, checks


def _fmt(x: float, unit: str = "", digits: int = 6) -> str:
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def results_table(res: dict[str, Any]) -> str:
    """The human-readable results table."""
    ck = res["checks"]
    ok = lambda name: "PASS" if ck[name]["passed"] else "FAIL"  # noqa: E731
    lines = [
        "Closed-loop co-simulation: MemsGyro.fmu + DriveElectronics.fmu + SenseElectronics.fmu"
        f" ({res['backend']}, h = {res['experiment']['steps_per_period']} steps per drive period)",
        "",
        f"{'quantity':<38s} {'measured':>16s} {'predicted/target':>18s}  check",
        "-" * 82,
        f"{'drive resonance f_drive':<38s} {_fmt(res['f_drive_hz'], 'Hz', 8):>16s}",
        f"{'PLL frequency after lock':<38s} {_fmt(res['drive_frequency_hz'], 'Hz', 8):>16s} "
        f"{'< 0.05 % off':>18s}  {ok('pll_lock')} ({100 * res['lock_error_relative']:+.2e} %)",
        f"{'PLL lock time (1 % of start offset)':<38s} {_fmt(1e3 * res['lock_time_s'], 'ms', 4):>16s} "
        f"{_fmt(1e3 * res['lock_time_predicted_s'], 'ms', 4):>18s}",
        f"{'drive amplitude':<38s} {_fmt(res['drive_amplitude_rad'], 'rad', 6):>16s} "
        f"{_fmt(res['amplitude_setpoint_rad'], 'rad', 6):>18s}  {ok('amplitude')} "
        f"({100 * res['amplitude_error_relative']:+.2e} %)",
        f"{'amplitude settling time (1 %)':<38s} {_fmt(1e3 * res['settling_time_s'], 'ms', 4):>16s} "
        f"{_fmt(1e3 * res['settling_time_predicted_s'], 'ms', 4):>18s}  {ok('settling_time')} "
        f"({100 * ck['settling_time']['value']:+.1f} %)",
    ]
    step = res["rate_step_rad_s"]
    for mode in res["scale_factor_measured"]:
        lines += ["", f"sense, {mode.replace('_', ' ')} (rate steps of {step:g} rad/s):"]
        for ax in res["scale_factor_measured"][mode]:
            tag = f"{mode}.{ax}"
            sf, sfp = res["scale_factor_measured"][mode][ax], res["scale_factor_predicted"][mode][ax]
            bw, bwp = res["bandwidth_hz_measured"][mode][ax], res["bandwidth_hz_predicted"][mode][ax]
            lines += [
                f"  {ax + ' scale factor (est/true)':<36s} {_fmt(sf, '', 6):>16s} {_fmt(sfp, '', 6):>18s}  "
                f"{ok('scale_factor.' + tag)} ({100 * ck['scale_factor.' + tag]['value']:+.3f} %)",
                f"  {ax + ' cross-axis output / step':<36s} {_fmt(res['cross_axis_ratio'][mode][ax], '', 3):>16s} "
                f"{'< 1 %':>18s}  {ok('cross_axis.' + tag)}",
                f"  {ax + ' zero-rate bias':<36s} {_fmt(res['bias_rad_s'][mode][ax], 'rad/s', 3):>16s} "
                f"{'< 0.1 % of step':>18s}  {ok('bias.' + tag)}",
                f"  {ax + ' bandwidth (-3 dB)':<36s} {_fmt(bw, 'Hz', 5):>16s} {_fmt(bwp, 'Hz', 5):>18s}  "
                f"{ok('bandwidth.' + tag)} ({100 * ck['bandwidth.' + tag]['value']:+.2f} %)",
            ]
    if res["mechanical_scale_factor_measured"]:
        ms = res["mechanical_scale_factor_measured"]
        lines += ["", f"{'mechanical scale factor (open loop)':<38s} "
                  f"{_fmt(ms.get('rate_2', math.nan), 'rad/(rad/s)', 5):>16s} "
                  f"{_fmt(res['mechanical_scale_factor_predicted'], '', 5):>18s}  (theta_3_I per rate_2)"]
    imp = res.get("imperfect")
    if imp:
        spec = ", ".join(imp["perturbations"]) or "given deviations"
        lines += ["", f"imperfect device ({spec}): tilt split {imp['tilt_split_hz']:.4g} Hz, "
                  f"f_drive {imp['f_drive_hz']:.4f} Hz; open loop, zero rate then rate steps of "
                  f"{imp['experiment']['rate_step']:g} rad/s (python-control prediction):"]
        for ax in ("rate_2", "rate_3"):
            k = ax[-1]
            qm, qp = imp["quadrature_rad_s_measured"][ax], imp["quadrature_rad_s_predicted"][ax]
            cm, cp = imp["cross_axis_ratio_measured"][ax], imp["cross_axis_ratio_predicted"][ax]
            other = f"rate_{5 - int(k)}_est"
            lines += [
                f"  {'quadrature_' + k + '_est (zero rate)':<36s} {_fmt(qm, 'rad/s', 6):>16s} "
                f"{_fmt(qp, 'rad/s', 6):>18s}  {ok('imperfect_quadrature.' + ax)} "
                f"({100 * ck['imperfect_quadrature.' + ax]['value']:+.3f} %)",
                f"  {other + ' / ' + ax + ' step':<36s} {_fmt(cm, '', 5):>16s} {_fmt(cp, '', 5):>18s}  "
                f"{ok('imperfect_cross_axis.' + ax)} "
                f"({100 * ck['imperfect_cross_axis.' + ax]['value']:+.3f} %)",
                f"  {'rate_' + k + '_est (zero rate, in phase)':<36s} "
                f"{_fmt(imp['bias_rad_s_measured'][ax], 'rad/s', 4):>16s} "
                f"{_fmt(imp['bias_rad_s_predicted'][ax], 'rad/s', 4):>18s}  "
                f"({100 * imp['bias_rad_s_error_relative'][ax]:+.2f} %)",
                f"  {ax + ' scale factor (est/true)':<36s} "
                f"{_fmt(imp['scale_factor_measured'][ax], '', 6):>16s} "
                f"{_fmt(imp['scale_factor_predicted'][ax], '', 6):>18s}  "
                f"({100 * imp['scale_factor_error_relative'][ax]:+.4f} %)",
            ]
        an = imp["analyse"]
        q = an.get("quadrature_rad_s_per_axis", {})
        c = an.get("cross_axis_per_axis", {})
        if q:
            lines.append(f"  imperfect.analyse (per channel, normalised by its own complex scale "
                         f"factor): quadrature {q['rate_2']:.5g} / {q['rate_3']:.5g} rad/s, "
                         f"cross-axis {100 * c['rate_2']:.4g} / {100 * c['rate_3']:.4g} %")
    dz = res["designs"]
    lines += ["", "loop designs (python-control, averaged models):"]
    for key, label in (("pll", "PLL"), ("agc", "AGC"), ("force_rebalance", "force rebalance")):
        m = dz[key]["margins"]
        lines.append(f"  {label:<16s} crossover {m['crossover_hz']:7.1f} Hz  phase margin "
                     f"{m['phase_margin_deg']:5.1f} deg  gain margin {m['gain_margin_db']:5.1f} dB")
    sl = dz["sense_lpf"]
    lines.append(f"  {'sense low-pass':<16s} Butterworth order {sl['order']}, {sl['cutoff_hz']:g} Hz, "
                 f"{sl['predictions']['attenuation_2f_db']:.0f} dB at 2 f_drive, "
                 f"{sl['predictions']['attenuation_split_db']:.0f} dB at the mode split")
    lines += ["", "runtime:"]
    for mode, r in res["runtime"].items():
        lines.append(f"  {mode:<20s} {r['steps']} steps in {r['wall_s']:.1f} s: {r['us_per_step']:.0f} us "
                     f"per step, {r['speed_sim_s_per_wall_s']:.4f} simulated s per wall s")
    if "total_wall_s" in res:
        lines.append(f"  {'total':<20s} {res['total_wall_s']:.1f} s (with build, designs, analysis, plots)")
    lines += ["", f"all criteria: {'PASS' if res['passed'] else 'FAIL'}"]
    return "\n".join(lines)


def write_plots(runs: dict[str, SimResult], res: dict[str, Any], out_dir: str | os.PathLike
                ) -> list[Path]:
    """Write drive.png, sense_channels.png and rate_estimates.png; returns their paths."""
    import control
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    _, design = paper_design(res["experiment"]["steps_per_period"])
    files = []
    first = runs[next(iter(runs))]
    t = first.time
    f_d = res["f_drive_hz"]
    a_set = res["amplitude_setpoint_rad"]

    # drive: amplitude settling and PLL lock
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    amp = true_amplitude(first, f_d)
    tp = t[t < res["experiment"]["t_first"]]
    pred = np.asarray(control.step_response(design.agc.closed_loop, tp).outputs).ravel() * a_set
    ax[0].plot(1e3 * t, 1e3 * amp, label="drive amplitude (plant)")
    ax[0].plot(1e3 * t, 1e3 * first["amplitude_est"], "--", label="AGC estimate (demodulated)")
    ax[0].plot(1e3 * tp, 1e3 * pred, ":", color="k", label="python-control prediction")
    ax[0].axhspan(1e3 * a_set * 0.99, 1e3 * a_set * 1.01, color="g", alpha=0.15, label="setpoint +-1 %")
    ax[0].axvline(1e3 * res["settling_time_s"], color="g", lw=0.8)
    ax[0].set_ylabel("amplitude [mrad]")
    ax[0].set_title(f"drive start-up: settling {1e3 * res['settling_time_s']:.2f} ms "
                    f"(predicted {1e3 * res['settling_time_predicted_s']:.2f} ms)")
    ax[0].legend(loc="lower right", fontsize=8)
    ax[1].plot(1e3 * t, first["f_est"] - f_d, label="PLL frequency - f_drive")
    ax[1].axhspan(-5e-4 * f_d, 5e-4 * f_d, color="g", alpha=0.15, label="+-0.05 % of f_drive")
    lim = 2.0 * abs(float(first["f_est"][0]) - f_d) + 1e-3 * f_d
    ax[1].set_ylim(-lim, lim)  # the first few drive periods (no amplitude yet) are clipped
    ax[1].set_ylabel("frequency error [Hz]")
    ax[1].set_xlabel("time [ms]")
    ax[1].set_title(f"PLL lock: {res['drive_frequency_hz']:.4f} Hz vs f_drive {f_d:.4f} Hz")
    ax[1].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    files.append(out / "drive.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    # sense channels
    fig, ax = plt.subplots(len(runs), 1, figsize=(9, 3.3 * len(runs)), sharex=True, squeeze=False)
    for i, (mode, r) in enumerate(runs.items()):
        a = ax[i, 0]
        for ch in ("theta_2_I", "theta_2_Q", "theta_3_I", "theta_3_Q"):
            a.plot(1e3 * r.time, 1e6 * r[ch], label=ch)
        a.set_ylabel("demodulated tilt [urad]")
        a.set_title(f"sense channels, {mode.replace('_', ' ')}")
        if mode == "force_rebalance":
            from scipy.signal import hilbert

            b = a.twinx()
            for ch, c in (("torque_2", "0.55"), ("torque_3", "0.2")):
                b.plot(1e3 * r.time, 1e12 * np.abs(hilbert(r[ch])), color=c, lw=1.0,
                       label=f"|{ch}| (envelope)")
            b.set_ylabel("rebalance torque amplitude [pN m]")
            b.legend(loc="lower right", fontsize=8)
        a.legend(loc="upper left", fontsize=8)
    ax[-1, 0].set_xlabel("time [ms]")
    fig.tight_layout()
    files.append(out / "sense_channels.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    # rate estimates vs the rate table, with the predicted step responses
    fig, ax = plt.subplots(len(runs), 1, figsize=(9, 3.3 * len(runs)), sharex=True, squeeze=False)
    exp = res["experiment"]
    for i, (mode, r) in enumerate(runs.items()):
        a = ax[i, 0]
        for axis, t0 in ((2, exp["t_first"]), (3, exp["t_second"])):
            line, = a.plot(1e3 * r.time, r[f"rate_{axis}_est"], label=f"rate_{axis}_est")
            a.plot(1e3 * r.time, r[f"rate_{axis}"], "--", color=line.get_color(), lw=0.8,
                   label=f"rate_{axis} (table)")
            sysp = (design.sense_filter.paths[f"rate_{axis}"] if mode == "open_loop" else
                    design.force_rebalance.full_closed_loop[[f"rate_{axis}_est"], [f"rate_{axis}"]])
            tt = r.time[r.time >= t0] - t0
            yp = np.asarray(control.step_response(sysp, tt).outputs).ravel() * exp["rate_step"]
            a.plot(1e3 * (tt + t0), yp, ":", color="k", lw=1.0,
                   label="prediction" if axis == 2 else None)
        bw = res["bandwidth_hz_measured"][mode]
        a.set_title(f"rate estimates, {mode.replace('_', ' ')}: bandwidth "
                    f"{bw['rate_2']:.1f} / {bw['rate_3']:.1f} Hz (predicted "
                    f"{res['bandwidth_hz_predicted'][mode]['rate_2']:.1f} Hz)")
        a.set_ylabel("rate [rad/s]")
        a.legend(loc="upper left", fontsize=8)
    ax[-1, 0].set_xlabel("time [ms]")
    fig.tight_layout()
    files.append(out / "rate_estimates.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def write_imperfect_plot(run: SimResult, res: dict[str, Any], out_dir: str | os.PathLike) -> Path:
    """``imperfect.png``: quadrature and rate estimates of the imperfect device's open-loop run,
    with the python-control steady levels (:func:`reduced_order.analysis.sense_chain.imperfect_sense_prediction`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    imp = res["imperfect"]
    pred = imp["prediction"]
    exp = imp["experiment"]
    t = run.time
    # predicted steady levels over the three rate segments
    seg = [(exp["t_first"] - exp["lock_window_s"], exp["t_first"], pred["states"]["zero"]),
           (exp["t_first"] + exp["settle_s"], exp["t_second"], pred["states"]["rate_2"]),
           (exp["t_second"] + exp["settle_s"], exp["t_end"], pred["states"]["rate_2_3"])]
    fig, ax = plt.subplots(3, 1, figsize=(9, 9.5), sharex=True)
    for a, names, unit in ((ax[0], ("quadrature_2_est", "quadrature_3_est"), "quadrature"),
                           (ax[1], ("rate_2_est", "rate_3_est"), "rate")):
        for i, name in enumerate(names):
            a.plot(1e3 * t, run[name], lw=1.0, label=name)
            for j, (t0, t1, st) in enumerate(seg):
                a.plot([1e3 * t0, 1e3 * t1], [st[name]] * 2, ":", color="k", lw=1.5,
                       label="python-control prediction" if (i == 0 and j == 0) else None)
        a.set_ylabel(f"{unit} estimate [rad/s]")
        a.legend(loc="center right", fontsize=8)
    q = imp["quadrature_rad_s_measured"]
    top = 1.3 * max(abs(v) for v in q.values())
    if top > 0.0:  # a mirror-symmetric deviation set has no quadrature: keep the automatic limits
        ax[0].set_ylim(0.0, top)
    ax[0].set_title(f"imperfect device, open loop:\n{' '.join(imp['perturbations']) or 'deviations'}"
                    f"\nzero-rate quadrature {q['rate_2']:.5g} / {q['rate_3']:.5g} rad/s "
                    f"(predicted {imp['quadrature_rad_s_predicted']['rate_2']:.5g} / "
                    f"{imp['quadrature_rad_s_predicted']['rate_3']:.5g})", fontsize=10)
    step = exp["rate_step"]
    ax[1].set_ylim(-0.2, 1.3 * step)
    ax[1].set_title(f"rate steps of {step:g} rad/s on rate_2 at {1e3 * exp['t_first']:g} ms and "
                    f"rate_3 at {1e3 * exp['t_second']:g} ms", fontsize=10)
    # cross-axis detail: the other axis' estimate across each step
    a = ax[2]
    sel3 = t < exp["t_second"]
    sel2 = t >= exp["t_first"]
    a.plot(1e3 * t[sel3], run["rate_3_est"][sel3], lw=1.0, color="C1", label="rate_3_est")
    a.plot(1e3 * t[sel2], run["rate_2_est"][sel2] - step, lw=1.0, color="C0",
           label=f"rate_2_est - {step:g} rad/s")
    for j, (t0, t1, st) in enumerate(seg):
        if j < 2:
            a.plot([1e3 * t0, 1e3 * t1], [st["rate_3_est"]] * 2, ":", color="k", lw=1.5)
        if j > 0:
            a.plot([1e3 * t0, 1e3 * t1], [st["rate_2_est"] - step] * 2, ":", color="k", lw=1.5)
    lv = ([st["rate_3_est"] for _, _, st in seg[:2]]
          + [st["rate_2_est"] - step for _, _, st in seg[1:]])
    lo, hi = min(lv), max(lv)
    pad = 0.5 * (hi - lo) + 1e-6
    a.set_ylim(lo - pad, hi + pad)
    c, cp = imp["cross_axis_ratio_measured"], imp["cross_axis_ratio_predicted"]
    a.set_title(f"cross-axis: rate_3_est per rate_2 {100 * c['rate_2']:.4g} % (predicted "
                f"{100 * cp['rate_2']:.4g} %), rate_2_est per rate_3 {100 * c['rate_3']:.4g} % "
                f"(predicted {100 * cp['rate_3']:.4g} %)", fontsize=10)
    a.set_ylabel("rate estimate [rad/s]")
    a.legend(loc="lower left", fontsize=8)
    a.set_xlabel("time [ms]")
    fig.tight_layout()
    path = Path(out_dir) / "imperfect.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_demo(out_dir: str | os.PathLike = "out/demo", *, backend: str = "fmu",
             fmu_dir: str | os.PathLike | None = None, experiment: Experiment | None = None,
             modes=MODES, progress: bool = True, plots: bool = True, csv_every: int = 8,
             log=None, perturbations=DEFAULT_PERTURBATIONS,
             imperfect_experiment: Experiment | None = None) -> dict[str, Any]:
    """Run the demo and write its files; returns the results dict (see the module docstring).

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    backend : str
        ``"fmu"`` (default) or ``"python"`` (same electronics and plant code in-process).
    fmu_dir : path, optional
        Folder of the FMUs (default ``out_dir/fmus``); built there if missing.
    experiment : Experiment, optional
    modes : sequence of str
        Sense modes to run.
    progress : bool
        Progress bar on stderr.
    plots : bool
        Write the PNG plots.
    csv_every : int
        Decimation of the CSV time series.
    log : callable, optional
        ``log(message)`` for status lines (default: stderr when ``progress``).
    perturbations : sequence of str or of 4 TetherDeviation, optional
        Tether deviations of the imperfect device run in open loop after the symmetric runs
        (:func:`~system_examples.experiment.imperfect_setup`); empty or ``None`` skips it.
    imperfect_experiment : Experiment, optional
        Timing of the imperfect run (default
        :data:`~system_examples.experiment.IMPERFECT_EXPERIMENT`, with ``steps_per_period``,
        ``rate_step`` and ``nco_offset`` of ``experiment`` when that is given).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp = experiment or Experiment()
    if log is None and progress:
        log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    if backend == "fmu":
        fmu_dir = Path(fmu_dir) if fmu_dir is not None else out / "fmus"
        ensure_fmus(fmu_dir, log=log)
    _, design = paper_design(exp.steps_per_period)
    runs: dict[str, SimResult] = {}
    analyses: dict[str, dict] = {}
    for mode in modes:
        r, an = run_experiment(mode, backend, exp, fmu_dir=fmu_dir, progress=progress)
        runs[mode], analyses[mode] = r, an
    res = _summary(analyses, design, exp, backend)
    imp_run = None
    if perturbations:
        if imperfect_experiment is not None:
            iexp = imperfect_experiment
        elif experiment is not None:
            iexp = dataclasses.replace(IMPERFECT_EXPERIMENT, steps_per_period=exp.steps_per_period,
                                       rate_step=exp.rate_step, nco_offset=exp.nco_offset)
        else:
            iexp = IMPERFECT_EXPERIMENT
        setup = imperfect_setup(perturbations, iexp.steps_per_period)
        imp_run, ian = run_experiment("open_loop", backend, iexp, fmu_dir=fmu_dir,
                                      progress=progress, imperfect=setup, label="imperfect")
        res["imperfect"], ichecks = _imperfect_summary(ian, iexp)
        res["checks"].update(ichecks)
        res["passed"] = all(c["passed"] for c in res["checks"].values())
        res["runtime"]["imperfect_open_loop"] = {
            "wall_s": ian["wall_time_s"], "steps": ian["steps"],
            "simulated_s": ian["simulated_time_s"],
            "speed_sim_s_per_wall_s": ian["speed_sim_s_per_wall_s"],
            "us_per_step": 1e6 * ian["wall_time_s"] / ian["steps"]}
    files = {"csv": [], "png": []}
    cols = [c for c in runs[next(iter(runs))].data]
    for mode, r in runs.items():
        p = out / f"closed_loop_{mode}.csv"
        amp = true_amplitude(r, res["f_drive_hz"])
        r.data["drive_amplitude"] = amp
        write_atomic(p, lambda tmp, r=r: r.to_csv(tmp, every=csv_every,
                                                  columns=cols + ["drive_amplitude"]))
        files["csv"].append(str(p))
    if imp_run is not None:
        p = out / "closed_loop_imperfect.csv"
        imp_run.data["drive_amplitude"] = true_amplitude(imp_run, res["imperfect"]["f_drive_hz"])
        write_atomic(p, lambda tmp: imp_run.to_csv(tmp, every=csv_every,
                                                   columns=cols + ["drive_amplitude"]))
        files["csv"].append(str(p))
    if plots:
        files["png"] = [str(p) for p in write_plots(runs, res, out)]
        if imp_run is not None:
            files["png"].append(str(write_imperfect_plot(imp_run, res, out)))
    res["files"] = files
    res["total_wall_s"] = time.perf_counter() - t0
    text = json_text(res, indent=1)
    write_atomic(out / "results.json", lambda tmp: Path(tmp).write_text(text))
    res["files"]["json"] = str(out / "results.json")
    return res

