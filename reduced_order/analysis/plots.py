"""Mode-shape figures: the counterparts of the paper's Figures 2-4 (PNG, matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..physics.modes import ModalAnalysis

__all__ = ["plot_mode_shapes"]

_PANELS = {
    "drive": (("U", r"$U_2$"), ("Delta", r"$\Delta_{23}$")),
    "tilt": (("U", r"$U_1$"), ("Delta", r"$\Delta_{13}$"), ("psi", r"$\Delta_{12} = -\Delta_{21}$")),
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    L = analysis.design.tether_length
    x = np.linspace(0.0, L, 301)
    written = []
    for name, modes in analysis.families.items():
        panels = _PANELS[name]
        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6), squeeze=False)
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
        fig.tight_layout()
        path = out / f"modes_{name}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written
