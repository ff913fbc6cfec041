"""Figures: mode shapes (the counterparts of the paper's Figures 2-4) and helpers for the rest.

Figures are drawn with matplotlib's object API (:class:`matplotlib.figure.Figure` on a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`): no global backend is chosen and no
pyplot state is touched, so the library can be called from notebooks and GUIs.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import control
import numpy as np

from ..constants import DRIVE_AMPLITUDE
from ..files import write_whole
from ..models.statespace import modal_model
from ..physics.modes import ModalAnalysis
from .responses import (
    Model,
    drive_response,
    mode_split_hz,
    sense_bandwidth_hz,
    sense_minus_3db_hz,
    sense_response,
    tilt_response,
)

__all__ = ["new_figure", "save_figure", "plot_mode_shapes", "bode_plots"]

#: resolution of the PNG files [dots per inch]
DPI = 120


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] = (8.0, 6.0),
               **subplot_kw: Any) -> tuple[Any, np.ndarray]:
    """A figure on its own Agg canvas and its axes, always as a 2-D array.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    figsize : tuple of float
        Size [inch].
    **subplot_kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex=True``, ...).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : ndarray of Axes, shape (nrows, ncols)
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False, **subplot_kw)


def save_figure(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` as PNG to ``path`` (its folder created) and return the path.

    The file is written whole and renamed into place (:func:`reduced_order.files.write_whole`):
    a symbolic link at ``path`` is replaced, never written through, and an interrupted write
    leaves the previous file.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (:func:`new_figure`).
    path : str or Path
        The PNG file (another suffix matplotlib knows, ``.svg`` or ``.pdf``, gives that format).
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    return write_whole(path, lambda f: fig.savefig(f, format=fmt, dpi=DPI))

_PANELS = {
    "drive": (("U", r"$U_2$"), ("Delta", r"$\Delta_{23}$")),
    "tilt": (("U", r"$U_1$"), ("Delta", r"$\Delta_{13}$"),
             ("psi", r"$\Delta_{12} = -\Delta_{21}$")),
    "bounce": (("U", r"$U_1$"), ("Delta", r"$\Delta_{13}$")),
}
_FIGURE = {"drive": "Figure 2", "tilt": "Figure 3", "bounce": "Figure 4"}


def plot_mode_shapes(analysis: ModalAnalysis, out_dir: str | Path) -> list[Path]:
    """Write one PNG per family with the first mode shapes along the tether.

    Each curve is scaled to unit maximum magnitude (the paper's scale is arbitrary too); the
    legend gives the frequency. For tilt, the torsion tethers' twist psi is the third panel.

    Parameters
    ----------
    analysis : ModalAnalysis
        Result of :func:`reduced_order.modal_analysis`.
    out_dir : str or Path
        Folder for ``modes_drive.png``, ``modes_tilt.png``, ``modes_bounce.png`` (created).

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    L = analysis.design.tether_length
    x = np.linspace(0.0, L, 301)
    written = []
    for name, modes in analysis.families.items():
        panels = _PANELS[name]
        fig, axes = new_figure(1, len(panels), figsize=(4.2 * len(panels), 3.6))
        for ax, (key, label) in zip(axes[0], panels):
            for mode in modes:
                y = mode.shapes(x)[key]
                ax.plot(x * 1e6, y / np.max(np.abs(y)),
                        label=f"mode {mode.index}: {mode.frequency_hz / 1e3:.4g} kHz")
            ax.set_xlabel(r"$x_3$ [$\mu$m] (anchor at 0, rotor at L)")
            ax.set_ylabel(f"{label} (normalised)")
            ax.axhline(0.0, color="0.7", lw=0.6)
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=8)
        fig.suptitle(f"{name.capitalize()} modes (cf. the paper's {_FIGURE[name]})")
        written.append(save_figure(fig, out / f"modes_{name}.png"))
    return written


def bode_plots(model: Model, out_dir: str | Path, rates: Sequence[float] = (0.0, 0.0, 0.0),
               drive_amplitude: float = DRIVE_AMPLITUDE) -> list[Path]:
    """Write PNG Bode plots of the drive and sense paths (:func:`control.bode_plot`, Agg canvas).

    Files: ``bode_drive.png`` (``torque_1 -> theta_1``), ``bode_sense_carrier.png``
    (``torque_3 -> theta_3`` at the carrier) and ``bode_sense_baseband.png`` (``rate_2 ->
    theta_3_I``, the demodulated rate response, with its bandwidth (the gain within +-3 dB of
    DC), the mode split and the -3 dB point beyond the split peak marked).

    Parameters
    ----------
    model : Design or ModalModel
    out_dir : str or Path
        Output directory (created).
    rates : sequence of 3 floats
        Die rate of the carrier-domain LTI model [rad/s].
    drive_amplitude : float
        Drive amplitude for the baseband rate response [rad].

    Returns
    -------
    list of Path
        The written files.
    """
    mm = modal_model(model)
    out = Path(out_dir)
    f = mm.natural_frequencies_hz
    split = mode_split_hz(mm)
    bw = sense_bandwidth_hz(mm, drive_amplitude)
    m3 = sense_minus_3db_hz(mm, drive_amplitude)
    jobs = [
        ("bode_drive.png", drive_response(mm, rates=rates),
         f"Drive path torque_1 -> theta_1 (f_D = {f[0] / 1e3:.3f} kHz)", "rad/(N m)", [f[0]]),
        ("bode_sense_carrier.png", tilt_response(mm, rates=rates),
         f"Sense mode torque_3 -> theta_3 (f_T = {f[2] / 1e3:.3f} kHz)", "rad/(N m)",
         [f[0], f[2]]),
        ("bode_sense_baseband.png", sense_response(mm, drive_amplitude),
         f"Rate -> demodulated sense angle rate_2 -> theta_3_I (a = {drive_amplitude:g} rad): "
         f"split {split:.0f} Hz, bandwidth (+-3 dB) {bw:.0f} Hz, -3 dB at {m3:.0f} Hz",
         "rad/(rad/s)", [bw, split, m3]),
    ]
    paths = []
    for fname, resp, title, unit, marks in jobs:
        fig, axs = new_figure(2, 1, sharex=True)
        control.bode_plot(resp, ax=axs, Hz=True, dB=True, deg=True, display_margins=False,
                          magnitude_label=f"Magnitude [dB {unit}]")
        fig.suptitle(title, fontsize=10)
        for ax in axs[:, 0]:
            for fm in marks:
                if np.isfinite(fm):
                    ax.axvline(fm, color="0.6", ls=":", lw=0.8)
        paths.append(save_figure(fig, out / fname))
    return paths
