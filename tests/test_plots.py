"""Every figure the product writes is readable.

Each figure is built through the function the command line uses (the ``gyro-fmu`` commands
themselves, or :func:`system_examples.demo.run_demo` for the demo's plots, with small inputs);
:meth:`matplotlib.figure.Figure.savefig` is wrapped to keep each written figure, which
:func:`figure_problems` then checks on the Figure object after it was drawn:

* a title: every axes that draws data has one, or the figure has a suptitle;
* axis labels: non-empty, with a unit in brackets or parentheses (or a dimensionless quantity);
* legends: every data line is labelled (a label not starting with ``_``) and represented in a
  legend of its axes (or of a twin axes or of the figure), unless the axes draws a single line
  and needs no legend; an ``axhline``/``axvline`` marker (other than a zero line) is in a legend
  or labelled by a text; no entry looks like a file name; a legend covers at most
  :data:`MAX_COVERED` of the points of any line or bar set of the figure;
* nothing clipped: every text lies inside the figure;
* no overlaps: the tick labels of one axis do not overlap each other, and titles, axis labels,
  annotations and legends do not overlap each other or any tick label.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text

from reduced_order.analysis.plots import data_points, legend_overlap, new_figure

#: the most of one line's points a legend may cover [1]
MAX_COVERED = 0.02
#: a unit in brackets or parentheses
UNIT = re.compile(r"\[[^\]]+\]|\([^)]*[A-Za-z0-9%][^)]*\)")
#: labels of quantities without a unit
DIMENSIONLESS = ("samples", "normalised", "untuned", "[1]", "ratio")
#: slack of the containment tests [px]
SLACK = 1.0


# --- the checks --------------------------------------------------------------------------------

def _visible_text(t) -> bool:
    return t is not None and t.get_visible() and bool(t.get_text().strip())


def _tick_labels(axis) -> list[Text]:
    """The tick labels ``axis`` draws (``_update_ticks``: the ticks in view, not stale ones)."""
    out = []
    for tick in axis._update_ticks():
        for lab in (tick.label1, tick.label2):
            if _visible_text(lab):
                out.append(lab)
    return out


def _is_data_line(ax, line) -> bool:
    return (line.get_visible() and line.get_transform() == ax.transData
            and np.size(line.get_xdata()) > 0)


def _is_marker_line(ax, line) -> bool:
    """An ``axhline``/``axvline``: axis-spanning, not at zero."""
    if not line.get_visible() or line.get_transform() == ax.transData:
        return False
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    at = x if np.ptp(x) == 0 else y
    return not np.allclose(at, 0.0)


def _style(artist) -> tuple:
    get = lambda name, default=None: getattr(artist, f"get_{name}", lambda: default)()  # noqa
    return (str(get("color")), str(get("linestyle")), str(get("marker")))


def _overlap(a, b) -> bool:
    return (min(a.x1, b.x1) - max(a.x0, b.x0) > SLACK
            and min(a.y1, b.y1) - max(a.y0, b.y0) > SLACK)


def figure_problems(fig: Figure) -> list[str]:
    """What makes ``fig`` hard to read (empty: nothing); see the module docstring."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    problems: list[str] = []
    has_sup = _visible_text(fig._suptitle)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    legends = [ax.get_legend() for ax in axes] + list(fig.legends)
    legends = [leg for leg in legends if leg is not None and leg.get_visible()]
    for ax in axes:
        name = ax.get_title() or ax.get_ylabel() or repr(ax)
        lines = [ln for ln in ax.lines if _is_data_line(ax, ln)]
        markers = [ln for ln in ax.lines if _is_marker_line(ax, ln)]
        draws = bool(lines or ax.patches or ax.collections)
        twins = [b for b in axes if b is not ax and np.allclose(b.get_position().bounds,
                                                                ax.get_position().bounds)]
        if draws and not (has_sup or ax.get_title() or any(b.get_title() for b in twins)):
            problems.append(f"{name}: no title")
        if draws:
            for which, label in (("x", ax.get_xlabel()), ("y", ax.get_ylabel())):
                if not label.strip():
                    if which == "x" and (not ax.xaxis.get_visible() or not _tick_labels(ax.xaxis)
                                         or any(b.get_xlabel() for b in twins)):
                        continue  # a shared x: the axes below (or the twin) labels it
                    if which == "y" and any(b.get_ylabel() for b in twins):
                        continue
                    problems.append(f"{name}: {which} axis not labelled")
                elif not UNIT.search(label) and not any(w in label for w in DIMENSIONLESS):
                    problems.append(f"{name}: {which} label {label!r} has no unit")
        # lines and their legends
        mine = [leg for leg in legends if leg.axes in [ax, *twins] or leg in fig.legends]
        entries = {t.get_text() for leg in mine for t in leg.get_texts()}
        handle_styles = {_style(h) for leg in mine for h in leg.legend_handles if h is not None}
        need_legend = len(lines) > 1 or markers or bool(mine)
        for ln in lines:
            label = ln.get_label()
            labelled = not label.startswith("_")
            if not need_legend:
                continue
            if labelled and label in entries:
                continue
            if not labelled and _style(ln) in handle_styles:
                continue  # drawn like a labelled line (e.g. the same prediction on two axes)
            problems.append(f"{name}: line {label!r} not in a legend")
        texts = [t.get_text() for t in ax.texts]
        for ln in markers:
            label = ln.get_label()
            if not label.startswith("_") and label in entries:
                continue
            x = np.asarray(ln.get_xdata(), float)
            if np.ptp(x) == 0 and ax.texts:  # a vertical marker labelled by a text at it
                if any(abs(t.get_position()[0] - x[0]) <= 1e-9 * max(1.0, abs(x[0]))
                       for t in ax.texts):
                    continue
            problems.append(f"{name}: marker line {label!r} not in a legend ({texts})")
    for leg in legends:
        for t in leg.get_texts():
            if re.search(r"\.py\b", t.get_text()):
                problems.append(f"legend entry {t.get_text()!r} looks like a file name")
    points = data_points(fig)
    for ax in axes:
        for t in ax.texts:
            if _visible_text(t):
                e = t.get_window_extent(renderer)
                hits = sum(int(np.sum((xy[:, 0] > e.x0) & (xy[:, 0] < e.x1) & (xy[:, 1] > e.y0)
                                      & (xy[:, 1] < e.y1))) for xy in points)
                if hits:
                    problems.append(f"text {t.get_text()!r} covers {hits} data points")
    for leg in legends:
        covered = legend_overlap(leg, points, renderer)
        if covered > MAX_COVERED:
            problems.append(f"legend {[t.get_text() for t in leg.get_texts()][:2]}... covers "
                            f"{100 * covered:.0f} % of a line's points")
    # nothing clipped, nothing overlapping
    box = fig.bbox
    labels: list[tuple[str, Text]] = []
    ticks: list[tuple[str, Text]] = []
    for t in dict.fromkeys(fig.texts + ([fig._suptitle] if fig._suptitle is not None else [])):
        if _visible_text(t):
            labels.append(("figure text", t))
    for ax in axes:
        for t in (ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label,
                  *ax.texts):
            if _visible_text(t):
                labels.append(("axes text", t))
        for axis in (ax.xaxis, ax.yaxis):
            tl = _tick_labels(axis)
            ticks += [("tick label", t) for t in tl]
            ext = [t.get_window_extent(renderer) for t in tl]
            for i in range(len(ext)):
                for j in range(i + 1, len(ext)):
                    if _overlap(ext[i], ext[j]):
                        problems.append(f"tick labels {tl[i].get_text()!r} and "
                                        f"{tl[j].get_text()!r} overlap")
            if _visible_text(axis.get_offset_text()):
                labels.append(("offset text", axis.get_offset_text()))
    for leg in legends:
        labels += [("legend text", t) for t in leg.get_texts()]
    for kind, t in labels + ticks:
        e = t.get_window_extent(renderer)
        if (e.x0 < box.x0 - SLACK or e.y0 < box.y0 - SLACK or e.x1 > box.x1 + SLACK
                or e.y1 > box.y1 + SLACK):
            problems.append(f"{kind} {t.get_text()!r} clipped (extent {e.bounds}, figure "
                            f"{box.bounds})")
    solo = [(k, t) for k, t in labels if k != "legend text"]
    solo_ext = [t.get_window_extent(renderer) for _, t in solo]
    leg_ext = [leg.get_window_extent(renderer) for leg in legends]
    tick_ext = [t.get_window_extent(renderer) for _, t in ticks]
    for i, (_, t) in enumerate(solo):
        for j in range(i + 1, len(solo)):
            if _overlap(solo_ext[i], solo_ext[j]):
                problems.append(f"{t.get_text()!r} overlaps {solo[j][1].get_text()!r}")
        for e, (_, tt) in zip(tick_ext, ticks):
            if _overlap(solo_ext[i], e):
                problems.append(f"{t.get_text()!r} overlaps tick label {tt.get_text()!r}")
        for e in leg_ext:
            if _overlap(solo_ext[i], e):
                problems.append(f"{t.get_text()!r} overlaps a legend")
    return problems


# --- the figures -------------------------------------------------------------------------------

@pytest.fixture
def written(monkeypatch):
    """``{file stem: Figure}`` of every figure written (:func:`save_figure`) while the test runs."""
    from reduced_order.analysis import plots

    figures: dict[str, Figure] = {}
    last: list[Figure] = []
    savefig, write_whole = Figure.savefig, plots.write_whole

    def keep_figure(self, *args, **kwargs):
        last.append(self)
        return savefig(self, *args, **kwargs)

    def keep_path(path, *args, **kwargs):
        out = write_whole(path, *args, **kwargs)
        figures[Path(path).stem] = last[-1]
        return out

    monkeypatch.setattr(Figure, "savefig", keep_figure)
    monkeypatch.setattr(plots, "write_whole", keep_path)
    return figures


def _cli(args: list[str]) -> None:
    from system_examples import cli

    assert cli.main(args) == 0, args


def _assert_readable(figures: dict[str, Figure], names: set[str]) -> None:
    """Fail when a figure of ``names`` has a problem."""
    assert names <= set(figures), sorted(figures)
    found = {name: figure_problems(figures[name]) for name in sorted(names)}
    if any(found.values()):
        text = "\n".join(f"{k}: {p}" for k, v in found.items() for p in v)
        pytest.fail(text, pytrace=False)


def test_mode_shape_figures(tmp_path, written, capsys):
    _cli(["modes", "--plot", str(tmp_path)])
    stems = ("modes_drive", "modes_tilt", "modes_bounce")
    _assert_readable(written, set(stems))


def test_bode_figures(tmp_path, written, capsys):
    _cli(["bode", "--out", str(tmp_path)])
    stems = ("bode_drive", "bode_sense_carrier", "bode_sense_baseband")
    _assert_readable(written, set(stems))


def test_backbone_figure(tmp_path, written, capsys):
    _cli(["backbone", "--fe-elements", "4", "--plot", str(tmp_path)])
    _assert_readable(written, {"backbone"})


def test_mode_matching_figure(tmp_path, written, capsys):
    _cli(["modematch", "--split-hz", "1550,100,10,1", "--plot", str(tmp_path)])
    _assert_readable(written, {"modematch"})


@pytest.mark.parametrize("study, samples, limits", [
    ("modal", 200, ["tilt_split_hz=400", "quadrature_rad_s=300", "bias_rad_s=0.01",
                    "cross_axis=0.004"]),
    ("sensor", 6, ["arw_deg_rt_h=1"]),
])
def test_yield_histograms(tmp_path, written, capsys, study, samples, limits):
    _cli(["montecarlo", "--study", study, "--samples", str(samples), "--scheduler", "none",
          "--out", str(tmp_path)] + [a for lim in limits for a in ("--limit", lim)])
    _assert_readable(written, {"yield_histograms"})


def test_demo_figures(tmp_path, written):
    """drive.png, sense_channels.png, rate_estimates.png and imperfect.png of a short run."""
    from system_examples.demo import run_demo
    from system_examples.experiment import Experiment

    short = Experiment(t_first=0.010, t_second=0.035, t_end=0.060, settle_s=0.010,
                       lock_window_s=0.0025)
    run_demo(tmp_path, backend="python", experiment=short, progress=False, plots=True)
    stems = ("drive", "sense_channels", "rate_estimates", "imperfect")
    _assert_readable(written, set(stems))


@pytest.mark.slow
def test_sensor_and_noise_figures(tmp_path, written, fmu_dir, capsys):
    """sensor.png of the demo on the FMUs and allan.png of ``gyro-fmu noise``."""
    from system_examples.demo import run_demo
    from system_examples.experiment import Experiment

    short = Experiment(t_first=0.010, t_second=0.035, t_end=0.060, settle_s=0.010,
                       lock_window_s=0.0025)
    run_demo(tmp_path / "demo", backend="fmu", fmu_dir=fmu_dir, experiment=short,
             progress=False, plots=True, perturbations=())
    _cli(["noise", "--seconds", "0.32", "--sensor-seconds", "20", "--fmu-dir", str(fmu_dir),
          "--out", str(tmp_path / "noise")])
    _assert_readable(written, {"sensor", "allan"})


# --- the checks find the defects ---------------------------------------------------------------

def test_the_checks_find_unreadable_figures():
    fig, ax = new_figure(1, 2, figsize=(4.0, 3.0))
    x = np.linspace(0.0, 1.0, 200)
    a, b = ax[0]
    a.plot(x, np.full_like(x, 0.5), label="responses.py")
    a.plot(x, x)
    a.axvline(0.3)
    a.legend(loc="center")
    a.set_xlabel("time")
    b.plot(x, x)
    b.set_title("a title much too long for this small axes and figure to show it whole, clipped")
    problems = "\n".join(figure_problems(fig))
    for expected in ("looks like a file name", "not in a legend", "marker line",
                     "covers", "has no unit", "y axis not labelled", "clipped", "no title"):
        assert expected in problems, (expected, problems)


def test_legends_leave_the_data_when_written(tmp_path):
    from reduced_order.analysis.plots import save_figure

    fig, ax = new_figure(figsize=(4.0, 3.0))
    a = ax[0, 0]
    x = np.linspace(0.0, 1.0, 200)
    for k in range(1, 4):
        a.plot(x, np.sin(k * np.pi * x), label=f"mode {k}")
    a.legend(loc="center")
    a.set_title("modes")
    a.set_xlabel("x [m]")
    a.set_ylabel("shape (normalised)")
    a.set_ylim(-1.0, 1.0)
    assert any("covers" in p for p in figure_problems(fig))
    t0 = time.perf_counter()
    save_figure(fig, tmp_path / "f.png")
    assert time.perf_counter() - t0 < 10.0
    assert figure_problems(fig) == []
    assert isinstance(a.get_legend(), Legend)
