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

__all__ = ["new_figure", "save_figure", "tidy_figure", "data_points", "legend_overlap",
           "plot_mode_shapes", "bode_plots"]

#: resolution of the PNG files [dots per inch]
DPI = 120
#: largest fraction of any line's points [1] a legend may cover before :func:`tidy_figure`
#: moves it
LEGEND_OVERLAP = 0.02
#: the legend positions inside the axes :func:`tidy_figure` tries, in order
_INSIDE = ("upper right", "upper left", "lower left", "lower right", "center right",
           "center left", "upper center", "lower center", "center")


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
    tidy_figure(fig)
    return write_whole(path, lambda f: fig.savefig(f, format=fmt, dpi=DPI, bbox_inches="tight",
                                                   pad_inches=0.05))


def data_points(fig: Any) -> list[np.ndarray]:
    """The display coordinates of what ``fig`` draws as data, one ``(n, 2)`` array per artist.

    Lines in data coordinates (:meth:`~matplotlib.axes.Axes.plot`; not the axis-spanning
    ``axhline``/``axvline`` references), the tops of bars (:meth:`~matplotlib.axes.Axes.hist`,
    :meth:`~matplotlib.axes.Axes.bar`) and scatter points; the figure must have been drawn.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    """
    from matplotlib.patches import Rectangle

    out = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for line in ax.lines:
            if not line.get_visible() or line.get_transform() != ax.transData:
                continue
            xy = np.column_stack([np.asarray(line.get_xdata(), float),
                                  np.asarray(line.get_ydata(), float)])
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if len(xy):
                out.append(ax.transData.transform(xy))
        bars = [p for p in ax.patches if isinstance(p, Rectangle) and p.get_visible()
                and p.get_transform() == ax.transData and p.get_height() != 0.0]
        if bars:
            out.append(ax.transData.transform(
                [(p.get_x() + 0.5 * p.get_width(), p.get_y() + p.get_height()) for p in bars]))
        for coll in ax.collections:
            offsets = np.asarray(coll.get_offsets(), float)
            if (coll.get_visible() and len(offsets) > 1
                    and coll.get_offset_transform() == ax.transData):
                out.append(ax.transData.transform(offsets))
    return out


def legend_overlap(legend: Any, points: Sequence[np.ndarray], renderer: Any = None) -> float:
    """The largest fraction [1] of one artist's ``points`` (:func:`data_points`) inside the
    legend's box in display coordinates.

    Parameters
    ----------
    legend : matplotlib.legend.Legend
    points : sequence of ndarray
        Display coordinates, one ``(n, 2)`` array per artist.
    renderer : optional
        The canvas renderer (default: the figure's).
    """
    box = legend.get_window_extent(renderer)
    worst = 0.0
    for xy in points:
        inside = ((xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1)
                  & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1))
        worst = max(worst, float(np.mean(inside)))
    return worst


def _wrap(text: Any, width_px: float, renderer: Any) -> None:
    """Break each line of ``text`` at spaces (not inside ``$...$``) to fit ``width_px``."""
    s = text.get_text()
    have = text.get_window_extent(renderer).width
    if not s or have <= width_px:
        return
    per_line = max(8, int(max(len(x) for x in s.split("\n")) * width_px / have))
    out = []
    for src in s.split("\n"):
        words, cur = [], ""
        for w in src.split(" "):
            cur = f"{cur} {w}" if cur else w
            if cur.count("$") % 2 == 0:
                words.append(cur)
                cur = ""
        if cur:
            words.append(cur)
        line = ""
        for w in words:
            if line and len(line) + 1 + len(w) > per_line:
                out.append(line)
                line = w
            else:
                line = f"{line} {w}" if line else w
        out.append(line)
    text.set_text("\n".join(out))


def tidy_figure(fig: Any) -> Any:
    """Make ``fig`` readable before it is written (:func:`save_figure` calls it).

    * A legend covering more than :data:`LEGEND_OVERLAP` of the points of any line or bar set of
      the figure moves to the first position inside its axes that covers none, else outside its
      axes, to the right (a narrow legend) or below (the constrained layout makes room).
    * An axes title or x label wider than its axes, a y label taller than it and a figure title
      wider than the figure are broken into lines at spaces.

    The data drawn are not changed. Returns ``fig``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    """
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    if _wrap_texts(fig, renderer):
        fig.canvas.draw()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_visible()]
    legends = [leg for leg in legends if leg is not None and leg.get_visible()]
    moved = False
    for leg in legends:
        points = data_points(fig)
        if legend_overlap(leg, points, renderer) <= LEGEND_OVERLAP:
            continue
        for loc in _INSIDE:
            leg.set_loc(loc)
            leg.set_bbox_to_anchor(None)
            if legend_overlap(leg, points, renderer) <= LEGEND_OVERLAP:
                break
        else:
            _outside(leg, renderer)
            moved = True
    if moved:
        fig.canvas.draw()
        if _wrap_texts(fig, renderer):
            fig.canvas.draw()
    return fig


def _wrap_texts(fig: Any, renderer: Any) -> bool:
    """Break the titles and labels too long for their axes (figure) into lines; any broken?"""
    changed = False
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        box = ax.get_window_extent(renderer)
        for t in (ax.title, ax._left_title, ax._right_title, ax.xaxis.label):
            if t.get_text() and t.get_window_extent(renderer).width > box.width:
                _wrap(t, box.width, renderer)
                changed = True
        ylab = ax.yaxis.label
        if ylab.get_text() and ylab.get_window_extent(renderer).height > box.height:
            _wrap_rotated(ylab, box.height, renderer)
            changed = True
    sup = fig._suptitle
    if sup is not None and sup.get_window_extent(renderer).width > 0.98 * fig.bbox.width:
        _wrap(sup, 0.98 * fig.bbox.width, renderer)
        changed = True
    return changed


def _outside(leg: Any, renderer: Any) -> None:
    """Anchor ``leg`` outside its axes: to the right (beyond a twin axes' ticks and label) when
    it is narrow, else below (beyond the x tick labels and label)."""
    from matplotlib.transforms import offset_copy

    ax = leg.axes
    fig = ax.figure
    if leg.get_window_extent(renderer).width > 0.35 * ax.bbox.width:
        low = ax.bbox.y0
        for t in (ax.xaxis.label, *ax.get_xticklabels()):
            if t.get_visible() and t.get_text():
                low = min(low, t.get_window_extent(renderer).y0)
        pad = (ax.bbox.y0 - low) / fig.dpi + 0.05  # [inch]
        leg.set_loc("upper center")
        leg.set_bbox_to_anchor((0.5, 0.0), transform=offset_copy(
            ax.transAxes, fig, x=0.0, y=-pad, units="inches"))
        return
    right = ax.bbox.x1
    for b in fig.axes:
        if b is not ax and b.get_visible() and np.allclose(b.get_position().bounds,
                                                           ax.get_position().bounds):
            for t in (b.yaxis.label, *b.get_yticklabels()):
                if t.get_visible() and t.get_text():
                    right = max(right, t.get_window_extent(renderer).x1)
    pad = (right - ax.bbox.x1) / fig.dpi + 0.05  # [inch]
    leg.set_loc("upper left")
    leg.set_bbox_to_anchor((1.0, 1.0), transform=offset_copy(ax.transAxes, fig, x=pad, y=0.0,
                                                             units="inches"))


def _wrap_rotated(text: Any, height_px: float, renderer: Any) -> None:
    """:func:`_wrap` for a vertical (90 degree) text: its extent's height is its length."""
    s = text.get_text()
    have = text.get_window_extent(renderer).height
    if not s or have <= height_px:
        return
    text.set_rotation(0)
    _wrap(text, height_px, renderer)
    text.set_rotation(90)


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
        # one legend for the panels (the same modes in each), below them: it covers no curve
        fig.legend(handles=axes[0][0].get_lines()[:len(modes)], loc="outside lower center",
                   ncols=len(modes), fontsize=8)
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
        ("bode_drive.png", drive_response(mm, rates=rates), "torque_1 -> theta_1",
         f"Drive path torque_1 -> theta_1 (f_D = {f[0] / 1e3:.3f} kHz)", "rad/(N m)",
         [(f[0], f"f_D = {f[0] / 1e3:.3f} kHz")]),
        ("bode_sense_carrier.png", tilt_response(mm, rates=rates), "torque_3 -> theta_3",
         f"Sense mode torque_3 -> theta_3 (f_T = {f[2] / 1e3:.3f} kHz)", "rad/(N m)",
         [(f[0], f"f_D = {f[0] / 1e3:.3f} kHz"), (f[2], f"f_T = {f[2] / 1e3:.3f} kHz")]),
        ("bode_sense_baseband.png", sense_response(mm, drive_amplitude), "rate_2 -> theta_3_I",
         f"Rate -> demodulated sense angle rate_2 -> theta_3_I (a = {drive_amplitude:g} rad)\n"
         f"split {split:.0f} Hz, bandwidth (+-3 dB) {bw:.0f} Hz, -3 dB at {m3:.0f} Hz",
         "rad/(rad/s)", [(bw, f"bandwidth (+-3 dB) {bw:.0f} Hz"),
                         (split, f"mode split {split:.0f} Hz"),
                         (m3, f"-3 dB beyond the split peak {m3:.0f} Hz")]),
    ]
    styles = (("C1", ":"), ("C2", "--"), ("C3", "-."))
    paths = []
    for fname, resp, path_label, title, unit, marks in jobs:
        fig, axs = new_figure(2, 1, sharex=True)
        control.bode_plot(resp, ax=axs, Hz=True, dB=True, deg=True, display_margins=False,
                          magnitude_label=f"Magnitude [dB {unit}]")
        fig.suptitle(title, fontsize=10)
        for ax in axs[:, 0]:
            for line in ax.get_lines():
                line.set_label(f"{path_label} response")
            for (fm, label), (color, ls) in zip(marks, styles):
                if np.isfinite(fm):
                    ax.axvline(fm, color=color, ls=ls, lw=0.9, label=label)
        # one legend below both panels: the response and the marked frequencies
        fig.legend(handles=axs[0, 0].get_lines(), loc="outside lower center",
                   ncols=len(marks) + 1 if len(marks) < 3 else 2, fontsize=8)
        paths.append(save_figure(fig, out / fname))
    return paths
