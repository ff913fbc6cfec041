"""The elastic rotor's mode shapes: the plate's deflection over the annulus.

Drawn on its own Agg canvas (:func:`reduced_order.analysis.plots.new_figure`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..physics.elastic_rotor import TETHER_ANGLES, ElasticSpectrum, SpectrumMode
from .plots import new_figure, save_figure

__all__ = ["ELASTIC_MODES_PNG", "plot_elastic_modes"]

#: file name of the figure
ELASTIC_MODES_PNG = "elastic_modes.png"
#: radii and angles of the drawn field
_N_RADII, _N_ANGLES = 25, 361


def _title(mode: SpectrumMode) -> str:
    name = f"{mode.family} {mode.index}"
    if mode.multiplicity == 2:
        name += " (pair with tilt_e3)"
    state = "carried" if mode.carried else "not carried"
    return f"{name}: {mode.frequency_hz / 1e3:.5g} kHz, {state}"


def plot_elastic_modes(spectrum: ElasticSpectrum, out_dir: str | Path,
                       not_carried: int = 2) -> list[Path]:
    """Write ``elastic_modes.png``: the plate deflection ``w(r, theta)`` of the carried modes
    and of the first modes the reduced-order model leaves out.

    One panel per mode, in the die plane (E2 to the right, E3 up): ``w`` over the annulus
    ``R <= r <= Ro`` scaled to ``max |w| = 1``, its nodal lines (``w = 0``) in black and the
    four tethers as bars from their anchors at ``R - L`` to the joint at ``R``; the title gives
    the family, the order in it, the frequency and whether the model carries it.

    Parameters
    ----------
    spectrum : ElasticSpectrum
        The modes (:func:`reduced_order.physics.elastic_rotor.elastic_spectrum`).
    out_dir : str or Path
        Folder for ``elastic_modes.png`` (created).
    not_carried : int
        Number of modes left out of the model to draw after the carried ones (fewer when the
        spectrum has fewer), ``>= 0``.

    Returns
    -------
    list of Path
        The file written.
    """
    if isinstance(not_carried, bool) or not isinstance(not_carried, (int, np.integer)) \
            or not_carried < 0:
        raise ValueError(f"not_carried must be an integer >= 0, got {not_carried!r}")
    modes = spectrum.carried + spectrum.not_carried[:not_carried]
    if not modes:
        raise ValueError(f"the spectrum holds no mode below {spectrum.f_max_hz:g} Hz")
    ncols = min(len(modes), 2 if len(modes) == 4 else 3)
    nrows = math.ceil(len(modes) / ncols)
    fig, axes = new_figure(nrows, ncols, figsize=(4.6 * ncols, 4.2 * nrows))
    levels = np.linspace(-1.0, 1.0, 21)
    theta = np.linspace(0.0, 2.0 * math.pi, _N_ANGLES)
    filled = None
    for ax, mode in zip(axes.flat, modes):
        rotor = mode.rotor
        R, Ro = rotor.plate.inner_radius, rotor.plate.outer_radius
        L = rotor.design.tether_length
        r = np.linspace(R, Ro, _N_RADII)
        w = rotor.deflection(mode.shape(), r, theta)
        w = w / np.max(np.abs(w))
        x, y = 1e6 * np.outer(r, np.cos(theta)), 1e6 * np.outer(r, np.sin(theta))
        filled = ax.contourf(x, y, w, levels=levels, cmap="RdBu_r", vmin=-1.0, vmax=1.0)
        ax.contour(x, y, w, levels=[0.0], colors="k", linewidths=0.9)
        for radius in (R, Ro):
            ax.plot(1e6 * radius * np.cos(theta), 1e6 * radius * np.sin(theta), color="0.3",
                    lw=0.6)
        for angle in TETHER_ANGLES:
            c, s = math.cos(angle), math.sin(angle)
            ax.plot(1e6 * np.array([R - L, R]) * c, 1e6 * np.array([R - L, R]) * s,
                    color="0.2", lw=3.0, solid_capstyle="butt")
        ax.set_aspect("equal")
        ax.set_xlabel(r"$x_2$ [$\mu$m]")
        ax.set_ylabel(r"$x_3$ [$\mu$m]")
        ax.set_title(_title(mode), fontsize=9)
    for ax in axes.flat[len(modes):]:
        ax.set_visible(False)
    fig.colorbar(filled, ax=list(axes.flat[:len(modes)]), ticks=np.linspace(-1.0, 1.0, 5),
                 label=r"$w / \max|w|$")
    fig.suptitle("Elastic rotor: out-of-plane mode shapes (nodal lines black, tethers grey)")
    return [save_figure(fig, Path(out_dir) / ELASTIC_MODES_PNG)]
