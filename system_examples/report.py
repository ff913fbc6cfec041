"""The demo's report: the results table and the plots (matplotlib's object API, PNG).

:func:`results_table` formats a demo result (:func:`system_examples.demo.run_demo`) as text;
:func:`write_plots` and :func:`write_imperfect_plot` draw its time series.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from reduced_order.analysis.noise_budget import BIAS_RECORD_FACTOR
from reduced_order.analysis.plots import new_figure, save_figure
from reduced_order.physics.design import Design

from .closed_loop import SimResult
from .experiment import design_model
from .loop_analysis import true_amplitude
from .results import DemoResult

__all__ = ["results_table", "write_plots", "write_imperfect_plot", "write_sensor_plot"]


def _fmt(x: float, unit: str = "", digits: int = 6) -> str:
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def results_table(result: DemoResult) -> str:
    """The human-readable results table.

    Parameters
    ----------
    result : DemoResult
        What :func:`~system_examples.demo.run_demo` returned.
    """
    res = result.to_dict()
    ck = res["checks"]
    ok = lambda name: "PASS" if ck[name]["passed"] else "FAIL"  # noqa: E731
    lines = [
        "Closed-loop co-simulation: MemsGyro.fmu + DriveElectronics.fmu + SenseElectronics.fmu"
        f" ({res['backend']}, h = {res['experiment']['steps_per_period']} steps per drive period)",
        "",
        f"{'quantity':<38s} {'measured':>16s} {'predicted/target':>18s}  check",
        "-" * 82,
        f"{'drive resonance f_drive':<38s} {_fmt(res['f_drive_hz'], 'Hz', 8):>16s}",
        f"{'tilt resonance f_tilt':<38s} {_fmt(res['f_tilt_hz'], 'Hz', 8):>16s}",
        f"{'mode split f_tilt - f_drive':<38s} {_fmt(res['mode_split_hz'], 'Hz', 6):>16s}",
        f"{'PLL frequency after lock':<38s} {_fmt(res['drive_frequency_hz'], 'Hz', 8):>16s} "
        f"{'< 0.05 % off':>18s}  {ok('pll_lock')} ({100 * res['lock_error_relative']:+.2e} %)",
        f"{'PLL lock time (1 % of start offset)':<38s} "
        f"{_fmt(1e3 * res['lock_time_s'], 'ms', 4):>16s} "
        f"{_fmt(1e3 * res['lock_time_predicted_s'], 'ms', 4):>18s}",
        f"{'drive amplitude':<38s} {_fmt(res['drive_amplitude_rad'], 'rad', 6):>16s} "
        f"{_fmt(res['amplitude_setpoint_rad'], 'rad', 6):>18s}  {ok('amplitude')} "
        f"({100 * res['amplitude_error_relative']:+.2e} %)",
        f"{'amplitude settling time (1 %)':<38s} "
        f"{_fmt(1e3 * res['settling_time_s'], 'ms', 4):>16s} "
        f"{_fmt(1e3 * res['settling_time_predicted_s'], 'ms', 4):>18s}  {ok('settling_time')} "
        f"({100 * ck['settling_time']['value']:+.1f} %)",
    ]
    step = res["rate_step_rad_s"]
    for mode in res["scale_factor_measured"]:
        lines += ["", f"sense, {mode.replace('_', ' ')} (rate steps of {step:g} rad/s):"]
        for ax in res["scale_factor_measured"][mode]:
            tag = f"{mode}.{ax}"
            sf, sfp = (res["scale_factor_measured"][mode][ax],
                       res["scale_factor_predicted"][mode][ax])
            bw, bwp = (res["bandwidth_hz_measured"][mode][ax],
                       res["bandwidth_hz_predicted"][mode][ax])
            lines += [
                f"  {ax + ' scale factor (est/true)':<36s} {_fmt(sf, '', 6):>16s} "
                f"{_fmt(sfp, '', 6):>18s}  "
                f"{ok('scale_factor.' + tag)} ({100 * ck['scale_factor.' + tag]['value']:+.3f} %)",
                f"  {ax + ' cross-axis output / step':<36s} "
                f"{_fmt(res['cross_axis_ratio'][mode][ax], '', 3):>16s} "
                f"{'< 1 %':>18s}  {ok('cross_axis.' + tag)}",
                f"  {ax + ' zero-rate output (symmetry)':<36s} "
                f"{_fmt(res['bias_rad_s'][mode][ax], 'rad/s', 3):>16s} "
                f"{'< 0.1 % of step':>18s}  {ok('zero_rate_symmetry.' + tag)}",
                f"  {ax + ' bandwidth (+-3 dB band)':<36s} {_fmt(bw, 'Hz', 5):>16s} "
                f"{_fmt(bwp, 'Hz', 5):>18s}  "
                f"{ok('bandwidth.' + tag)} ({100 * ck['bandwidth.' + tag]['value']:+.2f} %)",
            ]
    if res["mechanical_scale_factor_measured"]:
        ms = res["mechanical_scale_factor_measured"]
        lines += ["", f"{'mechanical scale factor (open loop)':<38s} "
                  f"{_fmt(ms.get('rate_2', math.nan), 'rad/(rad/s)', 5):>16s} "
                  f"{_fmt(res['mechanical_scale_factor_predicted'], '', 5):>18s}  "
                  "(theta_3_I per rate_2)"]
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
                f"  {other + ' / ' + ax + ' step':<36s} {_fmt(cm, '', 5):>16s} "
                f"{_fmt(cp, '', 5):>18s}  "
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
        qc = imp.get("quadrature_control")
        if qc:
            lines.append("  with quadrature control (SenseElectronics quadrature_control = true; "
                         f"torque limit {qc['torque_limit_N_m']:.3g} N m):")
            for ax, v in qc["axes"].items():
                k = ax[-1]
                tag = f".{ax}"
                lines += [
                    f"    {'quadrature_' + k + '_est (was ' + _fmt(v['quadrature_rad_s_without'], 'rad/s', 3) + ')':<34s} "  # noqa: E501
                    f"{_fmt(v['quadrature_rad_s_with'], 'rad/s', 3):>16s} "
                    f"{'< 1 % of it':>18s}  {ok('imperfect_qc_quadrature' + tag)}",
                    f"    {'rate_' + k + '_est bias (was ' + _fmt(v['bias_rad_s_without'], 'rad/s', 3) + ')':<34s} "  # noqa: E501
                    f"{_fmt(v['bias_rad_s_with'], 'rad/s', 3):>16s} "
                    f"{_fmt(v['bias_rad_s_predicted'], 'rad/s', 3):>18s}  "
                    f"{ok('imperfect_qc_bias' + tag)}",
                    f"    {'torque_' + k + ' amplitude needed':<34s} "
                    f"{_fmt(v['torque_N_m_measured'], 'N m', 4):>16s} "
                    f"{_fmt(v['torque_N_m_predicted'], 'N m', 4):>18s}  "
                    f"{ok('imperfect_qc_torque' + tag)} "
                    f"({'SATURATED' if v['saturated'] else 'not saturated'})",
                    f"    {'force rebalance without it: torque':<34s} "
                    f"{_fmt(v['rebalance_torque_N_m_without'], 'N m', 4):>16s} "
                    f"{'< ' + _fmt(qc['rebalance_torque_limit_N_m'], 'N m', 3):>18s}  "
                    + ("(would SATURATE)" if v["rebalance_saturated_without"]
                       else "(no saturation)"),
                ]
    sen = res.get("sensor")
    if sen:
        lines += ["", f"GyroSensor.fmu (baseband sensor, {sen['step_s']:.3g} s steps) beside the "
                  "carrier-level loop, same profile and electronics:"]
        for mode, v in sen["modes"].items():
            err = max(v["max_error_rad_s"].values())
            lines.append(f"  {mode.replace('_', ' ') + ': largest rate difference':<36s} "
                         f"{_fmt(err, 'rad/s', 3):>16s} {'< 1 % of step':>18s}  "
                         f"{ok('sensor_rate_error.' + mode)}")
            for ax, s in v["axes"].items():
                tag = f"{mode}.{ax}"
                lines.append(
                    f"    {ax + ' scale factor / bandwidth':<34s} "
                    f"{s['scale_factor_measured']:>9.6f} {s['bandwidth_hz_measured']:6.1f} Hz"
                    f"  {'SF 0.1 %, BW 5 %':>17s}  {ok('sensor_scale_factor.' + tag)} "
                    f"{ok('sensor_bandwidth.' + tag)} "
                    f"({100 * ck['sensor_scale_factor.' + tag]['value']:+.4f} %, "
                    f"{100 * ck['sensor_bandwidth.' + tag]['value']:+.2f} %)")
        nz = sen["noise"]
        flicker = next(b for b in nz["budget"] if b["source"] == "flicker")
        b_sim = nz["bias_instability_deg_h"]["simulated"]
        lines += [
            f"  {'ARW, ' + format(nz['record_s'], 'g') + ' s record (deg/sqrt(h))':<36s} "
            f"{nz['arw_deg_rt_h']['simulated']:>16.4g} {nz['arw_deg_rt_h']['predicted']:>18.4g}  "
            f"{ok('sensor_arw')} ({100 * ck['sensor_arw']['value']:+.1f} %)",
            f"  {'flicker bias instability (deg/h)':<36s} {'':>16s} "
            f"{flicker['bias_instability_deg_h']:>18.4g}  (python-control, noise budget)",
            f"  {'Allan minimum / 0.664 (deg/h)':<36s} "
            f"{'none' if b_sim is None else format(b_sim, '.4g'):>16s} "
            f"{nz['bias_instability_deg_h']['predicted']:>18.4g}"
            f"  (at tau = {nz['bias_instability_tau_s']:.3g} s: the record needs "
            f"{BIAS_RECORD_FACTOR * nz['bias_instability_tau_s']:.3g} s)",
        ]
        nat = sen.get("native")
        if nat:
            lines.append("  native GyroSensor.fmu (steps in C, no Python) beside the Python one:")
            for mode, v in nat["modes"].items():
                lines.append(f"    {mode.replace('_', ' ') + ': largest difference':<34s} "
                             f"{v['max_difference_relative']:>16.2g} "
                             f"{'< 1e-9 of full scale':>18s}  {ok('sensor_native.' + mode)} "
                             f"({v['step_us']:.1f} us per step)")
    dz = res["designs"]
    lines += ["", "loop designs (python-control, averaged models):"]
    for key, label in (("pll", "PLL"), ("agc", "AGC"), ("force_rebalance", "force rebalance")):
        m = dz[key]["margins"]
        lines.append(f"  {label:<16s} crossover {m['crossover_hz']:7.1f} Hz  phase margin "
                     f"{m['phase_margin_deg']:5.1f} deg  gain margin {m['gain_margin_db']:5.1f} dB")
    sl = dz["sense_lpf"]
    lines.append(f"  {'sense low-pass':<16s} Butterworth order {sl['order']}, "
                 f"{sl['cutoff_hz']:g} Hz, "
                 f"{sl['predictions']['attenuation_2f_db']:.0f} dB at 2 f_drive, "
                 f"{sl['predictions']['attenuation_split_db']:.0f} dB at the mode split")
    lines += ["", "runtime:"]
    for mode, r in res["runtime"].items():
        lines.append(f"  {mode:<20s} {r['steps']} steps in {r['wall_s']:.1f} s: "
                     f"{r['us_per_step']:.0f} us "
                     f"per step, {r['speed_sim_s_per_wall_s']:.4f} simulated s per wall s")
    if "total_wall_s" in res:
        lines.append(f"  {'total':<20s} {res['total_wall_s']:.1f} s "
                     "(with build, designs, analysis, plots)")
    lines += ["", f"all criteria: {'PASS' if res['passed'] else 'FAIL'}"]
    return "\n".join(lines)


def write_plots(runs: dict[str, SimResult], result: DemoResult, out_dir: str | os.PathLike,
                design: Design | None = None) -> list[Path]:
    """Write drive.png, sense_channels.png and rate_estimates.png; returns their paths.

    Parameters
    ----------
    runs : dict of str to SimResult
        The symmetric device's runs by sense mode.
    result : DemoResult
        The demo's figures (predictions drawn beside the runs).
    out_dir : str or Path
        Folder of the PNG files.
    design : Design, optional
        The symmetric device of the runs, whose model gives the predictions (default: the
        paper preset).
    """
    res = result.to_dict()
    import control

    out = Path(out_dir)
    _, loops = design_model(design, res["experiment"]["steps_per_period"])
    files = []
    first = runs[next(iter(runs))]
    t = first.time
    f_d = res["f_drive_hz"]
    a_set = res["amplitude_setpoint_rad"]

    # drive: amplitude settling and PLL lock
    fig, ax = new_figure(2, 1, figsize=(9, 7), sharex=True)
    ax = ax[:, 0]
    amp = true_amplitude(first, f_d)
    tp = t[t < res["experiment"]["t_first"]]
    pred = np.asarray(control.step_response(loops.agc.closed_loop, tp).outputs).ravel() * a_set
    ax[0].plot(1e3 * t, 1e3 * amp, label="drive amplitude (plant)")
    ax[0].plot(1e3 * t, 1e3 * first["amplitude_est"], "--", label="AGC estimate (demodulated)")
    ax[0].plot(1e3 * tp, 1e3 * pred, ":", color="k", label="python-control prediction")
    ax[0].axhspan(1e3 * a_set * 0.99, 1e3 * a_set * 1.01, color="g", alpha=0.15,
                  label="setpoint +-1 %")
    ax[0].axvline(1e3 * res["settling_time_s"], color="g", lw=0.8,
                  label=f"settling time {1e3 * res['settling_time_s']:.2f} ms")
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
    files.append(save_figure(fig, out / "drive.png"))

    # sense channels
    fig, ax = new_figure(len(runs), 1, figsize=(9, 3.3 * len(runs)), sharex=True)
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
            # one legend for both scales (save_figure moves it off the curves)
            b.legend(handles=a.get_lines() + b.get_lines(), loc="upper left", fontsize=8)
        else:
            a.legend(loc="upper left", fontsize=8)
    ax[-1, 0].set_xlabel("time [ms]")
    files.append(save_figure(fig, out / "sense_channels.png"))

    # rate estimates vs the rate table, with the predicted step responses
    fig, ax = new_figure(len(runs), 1, figsize=(9, 3.3 * len(runs)), sharex=True)
    exp = res["experiment"]
    for i, (mode, r) in enumerate(runs.items()):
        a = ax[i, 0]
        for axis, t0 in ((2, exp["t_first"]), (3, exp["t_second"])):
            line, = a.plot(1e3 * r.time, r[f"rate_{axis}_est"], label=f"rate_{axis}_est")
            a.plot(1e3 * r.time, r[f"rate_{axis}"], "--", color=line.get_color(), lw=0.8,
                   label=f"rate_{axis} (table)")
            sysp = (loops.sense_filter.paths[f"rate_{axis}"] if mode == "open_loop" else
                    loops.force_rebalance.full_closed_loop[[f"rate_{axis}_est"], [f"rate_{axis}"]])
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
    files.append(save_figure(fig, out / "rate_estimates.png"))
    return files


def write_imperfect_plot(run: SimResult, result: DemoResult, out_dir: str | os.PathLike
                         ) -> Path:
    """``imperfect.png``: quadrature and rate estimates of the imperfect device's open-loop run,
    with the python-control steady levels
    (:func:`reduced_order.analysis.sense_chain.imperfect_sense_prediction`).

    Parameters
    ----------
    run : SimResult
        The imperfect device's open-loop run.
    result : DemoResult
        The demo's figures (its ``imperfect`` part).
    out_dir : str or Path
        Folder of ``imperfect.png``.
    """
    res = result.to_dict()

    imp = res["imperfect"]
    pred = imp["prediction"]
    exp = imp["experiment"]
    t = run.time
    # predicted steady levels over the three rate segments
    seg = [(exp["t_first"] - exp["lock_window_s"], exp["t_first"], pred["states"]["zero"]),
           (exp["t_first"] + exp["settle_s"], exp["t_second"], pred["states"]["rate_2"]),
           (exp["t_second"] + exp["settle_s"], exp["t_end"], pred["states"]["rate_2_3"])]
    fig, ax = new_figure(3, 1, figsize=(9, 9.5), sharex=True)
    ax = ax[:, 0]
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
    ax[0].set_title("imperfect device, open loop:\n"
                    f"{' '.join(imp['perturbations']) or 'deviations'}"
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
            a.plot([1e3 * t0, 1e3 * t1], [st["rate_3_est"]] * 2, ":", color="k", lw=1.5,
                   label="python-control prediction" if j == 0 else None)
        if j > 0:
            a.plot([1e3 * t0, 1e3 * t1], [st["rate_2_est"] - step] * 2, ":", color="k", lw=1.5)
    lv = ([st["rate_3_est"] for _, _, st in seg[:2]]
          + [st["rate_2_est"] - step for _, _, st in seg[1:]])
    lo, hi = min(lv), max(lv)
    pad = 0.5 * (hi - lo) + 1e-6
    a.set_ylim(lo - pad, hi + pad)
    c, cp = imp["cross_axis_ratio_measured"], imp["cross_axis_ratio_predicted"]
    a.set_title(f"cross-axis: rate_3_est per rate_2 {100 * c['rate_2']:.4g} % (predicted "
                f"{100 * cp['rate_2']:.4g} %),\nrate_2_est per rate_3 {100 * c['rate_3']:.4g} % "
                f"(predicted {100 * cp['rate_3']:.4g} %)", fontsize=10)
    a.set_ylabel("rate estimate [rad/s]")
    a.legend(loc="lower left", fontsize=8)
    a.set_xlabel("time [ms]")
    return save_figure(fig, Path(out_dir) / "imperfect.png")


def write_sensor_plot(runs: dict[str, SimResult], sensor_runs: dict[str, SimResult],
                      result: DemoResult, out_dir: str | os.PathLike) -> Path:
    """``sensor.png``: GyroSensor.fmu's rate estimates over the carrier-level loop's, and its
    Allan deviation against the python-control prediction.

    Parameters
    ----------
    runs, sensor_runs : dict of str to SimResult
        The carrier-level and the GyroSensor runs by sense mode.
    result : DemoResult
        The demo's figures (its ``sensor`` part).
    out_dir : str or Path
        Folder of ``sensor.png``.
    """
    sen = result.sensor
    fig, ax = new_figure(len(runs) + 1, 1, figsize=(9, 3.2 * (len(runs) + 1)))
    ax = ax[:, 0]
    for a, (mode, run) in zip(ax, runs.items()):
        s = sensor_runs[mode]
        for name, color in (("rate_2_est", "C0"), ("rate_3_est", "C1")):
            a.plot(1e3 * run.time, run[name], lw=1.0, color=color,
                   label=f"{name}, carrier-level loop")
            a.plot(1e3 * s.time, s[name], "--", lw=1.2, color="k" if color == "C0" else "0.4",
                   label=f"{name}, GyroSensor.fmu")
        err = max(sen["modes"][mode]["max_error_rad_s"].values())
        a.set_title(f"{mode.replace('_', ' ')}: largest difference {err:.2g} rad/s "
                    f"(outside the tilt ring after each step)", fontsize=10)
        a.set_xlabel("time [ms]")
        a.set_ylabel("rate estimate [rad/s]")
        a.legend(fontsize=7, loc="upper left")
    nz = sen["noise"]
    to_deg_h = math.degrees(1.0) * 3600.0
    a = ax[-1]
    tau = nz["allan"]["tau_s"]
    a.loglog(tau, [to_deg_h * v for v in nz["allan"]["adev_rad_s"]], "o-",
             label=f"GyroSensor.fmu, {nz['record_s']:g} s at {nz['step_s']:g} s")
    a.loglog(tau, [to_deg_h * v for v in nz["allan"]["predicted_rad_s"]], "k--",
             label="python-control (rate-noise spectrum)")
    a.set_title(f"Allan deviation: ARW {nz['arw_deg_rt_h']['simulated']:.3g} deg/sqrt(h) "
                f"(predicted {nz['arw_deg_rt_h']['predicted']:.3g})", fontsize=10)
    a.set_xlabel("averaging time tau [s]")
    a.set_ylabel("Allan deviation [deg/h]")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=8)
    return save_figure(fig, Path(out_dir) / "sensor.png")
