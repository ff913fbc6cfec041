"""Yield of a Monte Carlo study against limits: the pass fraction with its exact (Clopper-Pearson)
confidence interval, and histograms with the limits drawn.

A limit is an upper bound on the magnitude of one of the :data:`LIMIT_QUANTITIES` (per sample, the
largest magnitude over the two sense axes where a quantity has two). A sample passes when it was
solved (``status`` not ``"failed"``) and every limited quantity is finite and within its bound:
a device whose solve failed (e.g. a tether that a deviation made impossible) counts as a reject.
Limits come from ``NAME=VALUE`` texts (:meth:`Limits.from_specs`, the command line's ``--limit``)
or a JSON object ``{"NAME": VALUE}`` (:meth:`Limits.from_file`).

>>> y = yield_estimate(90, 100)
>>> round(y.fraction, 2), round(y.ci_low, 3), round(y.ci_high, 3)
(0.9, 0.824, 0.951)
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..results import Result

__all__ = ["LIMIT_QUANTITIES", "STUDY_QUANTITIES", "Limits", "YieldEstimate", "yield_estimate",
           "plot_limit_histograms"]

#: the quantities a limit may bound, each with its unit; the studies name their columns so
LIMIT_QUANTITIES = {
    "tilt_split_hz": "tilt mode split [Hz]",
    "quadrature_rad_s": "largest |quadrature| of the two sense axes [rad/s]",
    "bias_rad_s": "largest |bias| (in-phase zero-rate output) of the two axes [rad/s]",
    "cross_axis": "largest |cross-axis sensitivity| of the two axes [1]",
    "scale_factor_mismatch": "|scale-factor mismatch between the axes| [1] (sensor study)",
    "arw_deg_rt_h": "thermomechanical angle random walk [deg/sqrt(h)] (sensor study)",
}
#: the limit quantities each study of :mod:`reduced_order.studies.distributed` produces
STUDY_QUANTITIES = {
    "modal": ("tilt_split_hz", "quadrature_rad_s", "bias_rad_s", "cross_axis"),
    "sensor": tuple(LIMIT_QUANTITIES),
}
#: the largest limits file read [bytes] (one bound per quantity takes a few hundred)
MAX_LIMITS_FILE_BYTES = 1 << 20
#: a limit's value in ``NAME=VALUE``: a decimal literal (not ``1_000``, ``0x10``, ``nan``)
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _as_float(value: int) -> float:
    """``value`` as a float, +-infinity beyond the float range."""
    try:
        return float(value)
    except OverflowError:
        return math.copysign(math.inf, value)


@dataclass(frozen=True)
class Limits(Result):
    """Upper bounds on the magnitude of study quantities.

    Attributes
    ----------
    bounds : dict of str to float
        ``{quantity: bound}``, each quantity one of :data:`LIMIT_QUANTITIES` and each bound a
        finite number >= 0 in that quantity's unit.
    """

    bounds: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, value in self.bounds.items():
            if name not in LIMIT_QUANTITIES:
                raise ValueError(f"unknown limit {name!r}; limits: {', '.join(LIMIT_QUANTITIES)}")
            if isinstance(value, int) and not isinstance(value, bool):
                value = _as_float(value)  # a JSON integer of 400 digits is infinite here
            if not isinstance(value, float) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"limit {name} must be a finite number >= 0, got {value!r}")

    @classmethod
    def from_specs(cls, specs: Sequence[str], base: Limits | None = None) -> Limits:
        """Limits from ``NAME=VALUE`` texts, added to (and overriding) ``base``.

        Parameters
        ----------
        specs : sequence of str
            E.g. ``["tilt_split_hz=100", "quadrature_rad_s=5"]``.
        base : Limits, optional
            Limits the texts add to (e.g. those of a file).

        Returns
        -------
        Limits
        """
        bounds = dict(base.bounds) if base is not None else {}
        seen: set[str] = set()
        for spec in specs:
            name, sep, text = str(spec).partition("=")
            name = name.strip()
            if not sep or not name:
                raise ValueError(f"limit {spec!r} is not NAME=VALUE (e.g. tilt_split_hz=100)")
            if name in seen:
                raise ValueError(f"limit {name} is given twice")
            seen.add(name)
            if not _DECIMAL.fullmatch(text.strip()):
                raise ValueError(f"limit {name}: {text.strip()!r} is not a number (a decimal "
                                 "such as 100 or 2.5e-3)")
            bounds[name] = float(text)
        return cls(bounds)

    @classmethod
    def from_file(cls, path: str | Path) -> Limits:
        """Limits from a JSON file holding one object ``{"NAME": VALUE, ...}``.

        Parameters
        ----------
        path : str or Path
            The file.

        Returns
        -------
        Limits

        Raises
        ------
        ValueError
            A file that cannot be read, is larger than :data:`MAX_LIMITS_FILE_BYTES`, is not
            UTF-8 or not JSON, or does not hold one object of valid limits.
        """
        name = repr(str(path))
        try:
            with open(path, "rb") as f:
                raw = f.read(MAX_LIMITS_FILE_BYTES + 1)
        except OSError as exc:
            raise ValueError(f"limits file {name}: {exc.strerror or exc}") from None
        if len(raw) > MAX_LIMITS_FILE_BYTES:
            raise ValueError(f"limits file {name} is larger than {MAX_LIMITS_FILE_BYTES} bytes")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"limits file {name} is not UTF-8 text (byte {exc.start}: "
                             f"{exc.reason})") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"limits file {name} is not JSON: {exc.msg} "
                             f"(line {exc.lineno})") from None
        except (ValueError, RecursionError) as exc:  # a 5000-digit number, [[[[...]]]]
            raise ValueError(f"limits file {name} is not usable JSON: "
                             f"{' '.join(str(exc).split())}") from None
        if not isinstance(data, dict):
            raise ValueError(f"limits file {str(path)!r} must hold one JSON object "
                             "{\"NAME\": VALUE}")
        return cls(dict(data))

    def check_available(self, quantities: Sequence[str], study: str) -> None:
        """Raise ``ValueError`` if a limit bounds a quantity the study does not produce.

        Parameters
        ----------
        quantities : sequence of str
            The limit quantities of the study.
        study : str
            Its name (for the message).
        """
        missing = [name for name in self.bounds if name not in quantities]
        if missing:
            raise ValueError(f"the {study} study has no {', '.join(missing)} (it has "
                             f"{', '.join(quantities)})")

    def passes(self, quantities: Mapping[str, np.ndarray], solved: np.ndarray) -> np.ndarray:
        """Which samples pass (module docstring).

        Parameters
        ----------
        quantities : mapping of str to ndarray
            Per-sample values of (at least) the limited quantities.
        solved : ndarray of bool
            Samples whose solve did not fail.

        Returns
        -------
        ndarray of bool
        """
        ok = np.asarray(solved, dtype=bool).copy()
        for name, bound in self.bounds.items():
            v = np.abs(np.asarray(quantities[name], dtype=float))
            ok &= np.isfinite(v) & (v <= bound)
        return ok


@dataclass(frozen=True)
class YieldEstimate(Result):
    """The fraction of samples that pass, with its two-sided confidence interval.

    Attributes
    ----------
    fraction : float
        ``passed / total`` (NaN when ``total`` is 0).
    ci_low, ci_high : float
        Clopper-Pearson (exact binomial) interval: it contains the true fraction with
        probability at least ``confidence``.
    confidence : float
        Confidence level of the interval, in (0, 1).
    passed, total : int
        Passing samples and all samples.
    method : str
        ``"clopper-pearson"``.
    """

    fraction: float
    ci_low: float
    ci_high: float
    confidence: float
    passed: int
    total: int
    method: str = "clopper-pearson"


def yield_estimate(passed: int, total: int, confidence: float = 0.95) -> YieldEstimate:
    """Pass fraction and its Clopper-Pearson interval (from :func:`scipy.stats.beta`).

    Parameters
    ----------
    passed : int
        Samples that pass (0 <= passed <= total).
    total : int
        All samples.
    confidence : float
        Confidence level, in (0, 1).

    Returns
    -------
    YieldEstimate
    """
    from scipy.stats import beta

    k, n = int(passed), int(total)
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= passed <= total, got passed={passed!r}, total={total!r}")
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    if n == 0:
        return YieldEstimate(math.nan, 0.0, 1.0, float(confidence), 0, 0)
    alpha = 1.0 - float(confidence)
    low = 0.0 if k == 0 else float(beta.ppf(alpha / 2.0, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1.0 - alpha / 2.0, k + 1, n - k))
    return YieldEstimate(k / n, low, high, float(confidence), k, n)


def plot_limit_histograms(quantities: Mapping[str, np.ndarray], limits: Limits,
                          out_dir: str | Path, title: str = "", bins: int = 40,
                          name: str = "yield_histograms.png") -> list[Path]:
    """Histograms of the limit quantities, each limit drawn as a vertical line (PNG).

    Parameters
    ----------
    quantities : mapping of str to ndarray
        Per-sample values (magnitudes are plotted); non-finite values are left out.
    limits : Limits
        The limits to draw.
    out_dir : str or Path
        Folder of the figure (created).
    title : str
        Figure title.
    bins : int
        Bins per histogram.
    name : str
        File name.

    Returns
    -------
    list of Path
        The written file.
    """
    from ..analysis.plots import new_figure, save_figure

    names = [q for q in LIMIT_QUANTITIES if q in quantities]
    ncols = 3 if len(names) > 4 else 2
    nrows = max(1, math.ceil(len(names) / ncols))
    fig, ax = new_figure(nrows, ncols, figsize=(5.0 * ncols, 3.6 * nrows))
    for a in ax.flat[len(names):]:
        a.set_visible(False)
    for a, q in zip(ax.flat, names):
        v = np.abs(np.asarray(quantities[q], dtype=float))
        v = v[np.isfinite(v)]
        if v.size:
            a.hist(v, bins=bins, alpha=0.7)
        if q in limits.bounds:
            a.axvline(limits.bounds[q], color="C3", linestyle="--",
                      label=f"limit {limits.bounds[q]:.4g}")
            a.legend()
        a.set_xlabel(LIMIT_QUANTITIES[q])
        a.set_ylabel("samples")
    if title:
        fig.suptitle(title)
    return [save_figure(fig, Path(out_dir) / name)]
