"""The figure of the drive backbone and the drive-induced tilt and bounce stiffening.

Drawn on its own Agg canvas (:func:`reduced_order.analysis.plots.new_figure`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..models.geometric_nonlinearity import geometric_nonlinearity
from ..models.reductors import symmetric_modal_model
from ..physics.design import Design
from .backbone import Backbone, backbone_point
from .plots import new_figure, save_figure

__all__ = ["BACKBONE_PNG", "plot_backbone"]

#: file name of the figure
BACKBONE_PNG = "backbone.png"


def plot_backbone(design: Design, result: Backbone, out_dir: str | Path) -> list[Path]:
    """Write ``backbone.png``: f_D(a) and f_T(a) (left), the relative shifts (middle), the
    scale factor against the linear calibration (right).

    Left: the drive backbone from the nonlinear rod (exact period), its first-order harmonic
    balance and the corotational FE (when checked), and the tilt frequency with its ``2 f_D``
    modulation band; a_1% and the default amplitude are marked. Middle: the relative drive, tilt
    and bounce frequency shifts [%]. Right, on logarithmic axes: the open-loop and
    force-rebalance scale factors over the linear model's, minus 1 (``SF ratio - 1``,
    ``f_D(a) / f_D(0) - 1``), with the 1 % line, a_SF1% and a_1%, and the tilt's parametric
    resonance shaded.

    Parameters
    ----------
    design : Design
        The device of ``result``.
    result : Backbone
        Result of :func:`reduced_order.analysis.backbone.backbone`.
    out_dir : str or Path
        Folder (created).

    Returns
    -------
    list of Path
        The written file.
    """
    rod = result.rod
    a = np.linspace(0.0, rod.theta_max, 81)
    f0 = result.linear_hz
    model, terms = symmetric_modal_model(design), geometric_nonlinearity(design, rod)
    points = [backbone_point(design, rod, f0, float(x), model, terms) for x in a[1:]]
    tilt = np.array([f0["tilt"]] + [p.tilt_hz for p in points])
    bounce = np.array([f0["bounce"]] + [p.bounce_hz for p in points])
    depth = np.array([0.0] + [p.tilt_modulation for p in points])
    drive = f0["drive"] * rod.frequency_ratio(a)
    mrad = a * 1e3
    fig, axes = new_figure(1, 3, figsize=(16.0, 4.4))
    ax, ax2, ax3 = axes[0]
    ax.plot(mrad, drive / 1e3, label="drive, nonlinear rod (exact period)")
    ax.plot(mrad, f0["drive"] * rod.harmonic_balance_ratio(a) / 1e3, "--",
            label="drive, harmonic balance")
    if result.fe_check is not None:
        ax.plot(mrad, f0["drive"] * result.fe_check.fe.frequency_ratio(a) / 1e3, ":", lw=2,
                label=f"drive, corotational FE ({result.fe_check.n_elements} el.)")
    ax.plot(mrad, tilt / 1e3, label="tilt (cycle mean)")
    # the 2 f_D stiffness modulation K_2 / K_mean moves the tilt frequency by about half of it
    ax.fill_between(mrad, tilt * (1 - depth / 2) / 1e3, tilt * (1 + depth / 2) / 1e3, alpha=0.2,
                    color="C3", label=r"tilt $\pm$ 2 f$_D$ modulation")
    a_1pct = f"a$_{{1\\%}}$ = {result.a_1pct_rad * 1e3:.4g} mrad (drive +1 %)"
    default = f"default amplitude = {result.default_drive_amplitude_rad * 1e3:.3g} mrad"
    ax.axvline(result.a_1pct_rad * 1e3, color="0.5", ls="-.", lw=0.9, label=a_1pct)
    ax.axvline(result.default_drive_amplitude_rad * 1e3, color="0.5", ls=":", lw=0.9,
               label=default)
    ax.set_xlabel("drive amplitude a [mrad]")
    ax.set_ylabel("frequency [kHz]")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    for y, label in ((drive / f0["drive"], "drive"), (tilt / f0["tilt"], "tilt"),
                     (bounce / f0["bounce"], "bounce")):
        ax2.plot(mrad, 100.0 * (y - 1.0), label=label)
    ax2.axhline(1.0, color="0.5", ls="--", lw=0.9, label="1 % shift")
    ax2.axvline(result.a_1pct_rad * 1e3, color="0.5", ls="-.", lw=0.9, label=a_1pct)
    ax2.set_xlabel("drive amplitude a [mrad]")
    ax2.set_ylabel("frequency shift [%]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    sf = np.array([p.scale_factor_ratio - 1.0 for p in points])
    fr = np.array([p.rebalance_scale_factor_ratio - 1.0 for p in points])
    stable = np.array([p.tilt_stable for p in points])
    ax3.loglog(mrad[1:][stable], 100.0 * sf[stable], label="open loop (SF / Re S - 1)")
    ax3.loglog(mrad[1:], 100.0 * fr, "--", label="force rebalance (f_D(a) / f_D(0) - 1)")
    if not stable.all():
        ax3.axvspan(mrad[1:][~stable][0], mrad[-1], color="0.85",
                    label="tilt in parametric resonance")
    ax3.axhline(1.0, color="0.5", ls="--", lw=0.9, label="1 %")
    ax3.axvline(result.a_sf_1pct_rad * 1e3, color="C3", ls="-.", lw=0.9,
                label=f"a$_{{SF1\\%}}$ = {result.a_sf_1pct_rad * 1e3:.3g} mrad")
    ax3.axvline(result.a_1pct_rad * 1e3, color="0.5", ls="-.", lw=0.9, label=a_1pct)
    ax3.set_ylim(top=100.0)  # the open-loop curve diverges at the parametric resonance
    ax3.set_xlabel("drive amplitude a [mrad]")
    ax3.set_ylabel("scale factor against the linear calibration - 1 [%]")
    ax3.legend(fontsize=8, loc="upper left")
    ax3.grid(alpha=0.3, which="both")
    fig.suptitle(f"Drive backbone (geometric nonlinearity): K3 = "
                 f"{result.drive_cubic_stiffness:.4g} N m/rad$^3$, a$_{{1\\%}}$ = "
                 f"{result.a_1pct_rad * 1e3:.3f} mrad", fontsize=10)
    return [save_figure(fig, Path(out_dir) / BACKBONE_PNG)]
