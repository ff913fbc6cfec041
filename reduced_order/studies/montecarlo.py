"""Monte Carlo study of fabrication tolerances: tilt split, quadrature and cross-axis.

Every sample is an :class:`~reduced_order.physics.imperfect_device.ImperfectDevice` whose four
tethers deviate
independently (width, sidewall skew, and optionally length, thickness and angular position).
The samples are solved in batches with numpy, with the same exact dynamic stiffness as the scalar
solver (:mod:`reduced_order.physics.imperfect_device`):

* the first four natural frequencies (drive, tilt, tilt, bounce) lie below every tether pole, so
  the ``k``-th is the unique zero of the ``k``-th sorted eigenvalue of the mass-scaled dynamic
  matrix (Wittrick-Williams with ``J0 = 0``, checked against a lower bound of the first pole);
  each is found for the whole batch at once by a bracketed Illinois (modified regula falsi)
  iteration in ``omega^2``, converged to 1e-13 relative;
* the tilt axis is the (theta2, theta3) direction of the lower tilt mode's null vector;
* quadrature and cross-axis follow from the condensed dynamic matrix at each sample's drive
  frequency, i.e. the reduced model (:func:`reduced_order.models.reductors.reduced_matrices`)
  evaluated at its reference frequency, through
  :func:`reduced_order.physics.imperfect_device.sense_metrics`.

Samples whose first modes are not, in order, drive, tilt, tilt, bounce (identified by their
kinetic-energy shares), or whose brackets fail, are solved again with the scalar solver.

On request (``solve_modal_batch(..., reduced_models=True)``, the sensor-level study) the batch
also yields each device's reduced-order model condensed at its drive frequency, from the same
tether arrays and drive roots: the dynamic matrices of the whole batch at the five condensation
frequencies of :func:`reduced_order.models.reductors.reduced_matrices` are evaluated together,
and each model is bitwise that of
:func:`~reduced_order.models.reductors.imperfect_modal_model` (its scalar reduction of one
device).

Sampling: ``distribution="uniform"`` draws each deviation uniformly in ``[-tol, +tol]``;
``"normal"`` draws it with standard deviation ``tol``. A :class:`numpy.random.Generator` with the
given seed makes the study reproducible. A study whose tolerances reach an impossible tether --
the range (uniform) or :data:`NORMAL_REACH_SIGMA` standard deviations (normal) of a length, width
or thickness reaching zero, or of a length reaching the attachment radius -- is refused before
any sample is drawn (:func:`check_tolerances`).

Per-sample seeds (the scale-out study, :mod:`reduced_order.studies.distributed`): sample ``i``
draws its deviations from its own generator, ``default_rng(SeedSequence(seed).spawn(n)[i])``
(:func:`sample_seed_sequence`, :func:`sample_device_deviations`), so that a sample's device does
not depend on how the samples are split into batches or onto workers. :func:`solve_modal_batch`
solves such a batch and reports every sample with its ``status`` and, when its solve failed, the
``reason``; each sample's figures are bitwise independent of its batch partners (the iteration
of every device stops on its own convergence test; ``tests/test_distributed_montecarlo.py``
checks it).

Run ``gyro-fmu montecarlo --samples 1000 --out out/montecarlo`` for the table and histograms.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from ..analysis.coupled import analyse, sense_metrics
from ..models.modal_model import ModalModel
from ..models.reductors import (
    condensation_frequencies,
    linearised_mass_stiffness,
    symmetric_modal_model,
)
from ..physics.design import Design
from ..physics.imperfect_device import ImperfectDevice, condense_in_plane
from ..physics.imperfect_tethers import (
    DEVIATION_FIELDS,
    NOMINAL_DIMENSIONS,
    TetherArrays,
    deviations_from_arrays,
)
from ..progress import ProgressBar

__all__ = ["Tolerances", "NORMAL_REACH_SIGMA", "tolerance_problems",
           "check_tolerances", "sample_deviations", "sample_seed_sequence",
           "sample_device_deviations", "sample_damping_couplings",
           "MODAL_FIGURES", "SOLVE_ERRORS", "solve_modal_batch", "failure_reason",
           "distribution_summary", "summary_table", "MonteCarloResult", "run_monte_carlo",
           "plot_histograms"]

#: the per-sample modal figures of :func:`solve_modal_batch`, with their units
MODAL_FIGURES = {
    "drive_hz": "drive frequency [Hz]",
    "tilt_low_hz": "lower tilt frequency [Hz]",
    "tilt_high_hz": "upper tilt frequency [Hz]",
    "bounce_hz": "bounce frequency [Hz]",
    "tilt_split_hz": "tilt mode split, upper - lower [Hz]",
    "tilt_axis_deg": "axis of the lower tilt mode from E2 towards E3 [deg] (NaN if degenerate)",
    "drive_tilt_coupling_12": "K_12 at the drive frequency [N m/rad]",
    "drive_tilt_coupling_13": "K_13 at the drive frequency [N m/rad]",
    "quadrature_theta2_rad_s": "equivalent quadrature rate of the theta_2 channel [rad/s]",
    "quadrature_theta3_rad_s": "equivalent quadrature rate of the theta_3 channel [rad/s]",
    "cross_axis_theta2": "cross-axis sensitivity of the theta_2 channel [1]",
    "cross_axis_theta3": "cross-axis sensitivity of the theta_3 channel [1]",
    "zero_rate_output_theta2_rad_s": "in-phase quadrature leak of the theta_2 channel [rad/s]",
    "zero_rate_output_theta3_rad_s": "in-phase quadrature leak of the theta_3 channel [rad/s]",
}

#: the numerical failures of one device's solve that are recorded as its ``reason`` (a bad
#: deviation raises ValueError; a singular matrix LinAlgError); anything else is a bug and raises
SOLVE_ERRORS = (ValueError, ArithmeticError, RuntimeError, np.linalg.LinAlgError)


@dataclass(frozen=True)
class Tolerances:
    """Fabrication tolerances of each tether (SI units, angles in rad).

    Attributes
    ----------
    width, skew, length, thickness, angle : float
        Half-range (uniform) or standard deviation (normal) of each tether's deviation.
        Defaults: width 0.1 um, skew 0.5 deg, the others 0.
    distribution : str
        ``"uniform"`` or ``"normal"`` (of the tether deviations).
    damping_coupling : float
        Standard deviation of the drive-tilt damping couplings ``kappa_2``, ``kappa_3``
        (``damping_coupling_2``, ``damping_coupling_3``) [1], drawn normal about the design's
        values for every device (:func:`sample_damping_couplings`); default 0. The sensor-level
        study only: the modal figures take the design's damping.
    """

    width: float = 0.1e-6
    skew: float = math.radians(0.5)
    length: float = 0.0
    thickness: float = 0.0
    angle: float = 0.0
    distribution: str = "uniform"
    damping_coupling: float = 0.0

    def __post_init__(self) -> None:
        for name in (*DEVIATION_FIELDS, "damping_coupling"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0.0:
                raise ValueError(f"tolerance {name} must be a finite non-negative number, "
                                 f"got {v!r}")
        if self.distribution not in ("uniform", "normal"):
            raise ValueError("distribution must be 'uniform' or 'normal', got "
                             f"{self.distribution!r}")


#: the quadrature summaries in deg/s of earlier releases, kept beside the rad/s ones in
#: :meth:`MonteCarloResult.to_dict` for one release: {old key: its rad/s key}
DEPRECATED_SUMMARY_KEYS = {"quadrature_deg_s_theta2": "quadrature_rad_s_theta2",
                           "quadrature_deg_s_theta3": "quadrature_rad_s_theta3",
                           "abs_quadrature_deg_s_max": "abs_quadrature_rad_s_max"}
#: the reach of a normal tolerance, in standard deviations: a study whose tolerance reaches an
#: impossible tether within it is refused (a draw beyond it, odds 6e-7, is a failed sample)
NORMAL_REACH_SIGMA = 5.0


def tolerance_problems(design: Design, tolerances: Tolerances) -> dict[str, str]:
    """The tolerances that reach an impossible tether, each with the reason.

    A tolerance reaches its half-range (uniform) or :data:`NORMAL_REACH_SIGMA` times itself
    (normal). Impossible: a length, width or thickness
    (:data:`~reduced_order.physics.imperfect_tethers.NOMINAL_DIMENSIONS`) of zero or less,
    or a length reaching the attachment radius (the anchors at radius ``R - L`` > 0), as
    :class:`~reduced_order.physics.imperfect_tethers.TetherArrays` refuses them; and a damping
    coupling whose :data:`NORMAL_REACH_SIGMA` reach about the design's leaves the range of
    ``damping_coupling_2`` (``"damping_coupling"``).

    Parameters
    ----------
    design : Design
        Nominal design.
    tolerances : Tolerances
        The sampled tolerances.

    Returns
    -------
    dict
        ``{field: reason}``, empty when every sample can be built.
    """
    out = {}
    sigma = tolerances.damping_coupling
    if sigma:
        spec = {q.name: q for q in Design.parameters()}["damping_coupling_2"]
        lo, hi = spec.minimum, spec.maximum
        widest = max(abs(design.damping_coupling_2), abs(design.damping_coupling_3))
        if widest + NORMAL_REACH_SIGMA * sigma > min(-lo, hi):
            out["damping_coupling"] = (
                f"{NORMAL_REACH_SIGMA:g} sigma = {NORMAL_REACH_SIGMA * sigma:.6g} of the "
                f"drive-tilt damping coupling about the design's {widest:g} leaves its range "
                f"[{lo:g}, {hi:g}]")
    kind = tolerances.distribution
    for name, nominal_field in NOMINAL_DIMENSIONS.items():
        tol = getattr(tolerances, name)
        if tol == 0.0:
            continue
        reach = tol * (NORMAL_REACH_SIGMA if kind == "normal" else 1.0)
        spread = (f"+-{reach * 1e6:.6g} um" if kind == "uniform" else
                  f"{NORMAL_REACH_SIGMA:g} sigma = {reach * 1e6:.6g} um")
        nominal = getattr(design, nominal_field)
        if nominal - reach <= 0.0:
            out[name] = (f"the {kind} tolerance of the tether {name} reaches {spread}, which "
                         f"makes the nominal {nominal * 1e6:.6g} um ({nominal_field}) zero or "
                         "less")
        elif name == "length" and nominal + reach >= design.attach_radius:
            out[name] = (f"the {kind} tolerance of the tether length reaches {spread}, which "
                         f"takes the nominal {nominal * 1e6:.6g} um to the attachment radius "
                         f"{design.attach_radius * 1e6:.6g} um (attach_radius)")
    return out


def check_tolerances(design: Design, tolerances: Tolerances) -> None:
    """Raise ``ValueError`` if a tolerance reaches an impossible tether
    (:func:`tolerance_problems`).

    Parameters
    ----------
    design : Design
        Nominal design.
    tolerances : Tolerances
        The sampled tolerances.

    Raises
    ------
    ValueError
        The first problem, or an elastic rotor (the sampled devices are imperfect six-dof
        devices, whose rotor is rigid).
    """
    if design.elastic_rotor:
        raise ValueError("the Monte Carlo's devices are imperfect devices, whose rotor is "
                         "rigid: it cannot take rotor_model = 1 (elastic)")
    problems = tolerance_problems(design, tolerances)
    if problems:
        raise ValueError(next(iter(problems.values())))


def sample_deviations(n: int, tolerances: Tolerances, rng: np.random.Generator
                      ) -> dict[str, np.ndarray]:
    """Independent deviations of the four tethers of ``n`` devices.

    Parameters
    ----------
    n : int
        Number of devices.
    tolerances : Tolerances
        The distributions' half-widths (or standard deviations).
    rng : numpy.random.Generator
        The random source.

    Returns
    -------
    dict
        ``{field: ndarray (n, 4)}`` for every field of
        :class:`~reduced_order.physics.imperfect_tethers.TetherDeviation` [m or rad].
    """
    out = {}
    for name in DEVIATION_FIELDS:
        tol = getattr(tolerances, name)
        if tol == 0.0:
            out[name] = np.zeros((n, 4))
        elif tolerances.distribution == "uniform":
            out[name] = rng.uniform(-tol, tol, size=(n, 4))
        else:
            out[name] = rng.normal(0.0, tol, size=(n, 4))
    return out


def sample_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of sample ``index`` of a study seeded with ``seed``.

    Equal to ``numpy.random.SeedSequence(seed).spawn(n)[index]`` for any ``n > index`` (the same
    entropy and spawn key), built directly so that no list of ``n`` children is needed.

    Parameters
    ----------
    seed : int
        Seed of the study (>= 0).
    index : int
        Sample index (>= 0).

    Returns
    -------
    numpy.random.SeedSequence

    Examples
    --------
    >>> import numpy as np
    >>> child = np.random.SeedSequence(5).spawn(3)[2]
    >>> bool(np.all(sample_seed_sequence(5, 2).generate_state(4) == child.generate_state(4)))
    True
    """
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if not isinstance(index, (int, np.integer)) or index < 0:
        raise ValueError(f"sample index must be a non-negative integer, got {index!r}")
    return np.random.SeedSequence(int(seed), spawn_key=(int(index),))


def sample_damping_couplings(seed: int, indices: range | np.ndarray, sigma: float,
                             nominal: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Drive-tilt damping couplings ``(kappa_2, kappa_3)`` of the samples ``indices`` [1].

    Sample ``i`` draws ``nominal + normal(0, sigma, 2)`` from its own generator,
    ``default_rng(sample_seed_sequence(seed, i).spawn(2)[1])``: a stream of its own beside the
    deviations (the sample's sequence itself) and the sensor noise (its first child), so the
    device's tethers do not depend on ``sigma`` and the draw not on the batch.

    Parameters
    ----------
    seed : int
        Seed of the study (>= 0).
    indices : range or ndarray of int
        Sample indices.
    sigma : float
        Standard deviation [1] (:attr:`Tolerances.damping_coupling`).
    nominal : tuple of 2 floats
        The design's ``(damping_coupling_2, damping_coupling_3)`` [1].

    Returns
    -------
    ndarray, shape (len(indices), 2)
        ``kappa_2``, ``kappa_3`` per sample, rows in the order of ``indices``.
    """
    rows = [np.random.default_rng(sample_seed_sequence(seed, i).spawn(2)[1]).normal(
        0.0, float(sigma), 2) for i in indices]
    base = np.asarray(nominal, dtype=float)
    return base + np.array(rows).reshape(-1, 2)


def sample_device_deviations(seed: int, indices: range | np.ndarray, tolerances: Tolerances
                             ) -> dict[str, np.ndarray]:
    """Deviations of the samples ``indices``, each from its own generator.

    Sample ``i`` is ``sample_deviations(1, tolerances, default_rng(sample_seed_sequence(seed,
    i)))``: the same device whatever the batch it is drawn in.

    Parameters
    ----------
    seed : int
        Seed of the study (>= 0).
    indices : range or ndarray of int
        Sample indices.
    tolerances : Tolerances
        The distributions.

    Returns
    -------
    dict
        ``{field: ndarray (len(indices), 4)}`` [m or rad], rows in the order of ``indices``.
    """
    rows = [sample_deviations(1, tolerances, np.random.default_rng(sample_seed_sequence(seed, i)))
            for i in indices]
    if not rows:
        return {name: np.zeros((0, 4)) for name in DEVIATION_FIELDS}
    return {name: np.concatenate([r[name] for r in rows]) for name in DEVIATION_FIELDS}


class _Batch:
    """A batch of devices sharing a design: scaled dynamic matrices and batched roots."""

    def __init__(self, design: Design, dev: dict[str, np.ndarray]) -> None:
        self.design = design
        self.arrays = TetherArrays(design, dev)
        r = design.rotor_mass_properties
        self.mass = np.array([r.mass, r.mass, r.mass, r.J1, r.J2, r.J3])
        self.scale = 1.0 / np.sqrt(self.mass)
        self.dev = dev

    def dynamic(self, omega: np.ndarray, idx: np.ndarray | None = None,
                omega_squared: np.ndarray | None = None) -> np.ndarray:
        """``K(omega) - omega^2 M_R`` of the (sub-)batch, shape (n, 6, 6) (``omega_squared``:
        the squares of ``omega`` [rad^2/s^2] when the caller has them)."""
        arr = self.arrays if idx is None else self.arrays.take(idx)
        K = arr.dynamic_stiffness(omega)
        K = 0.5 * (K + np.swapaxes(K, 1, 2))
        w2 = omega**2 if omega_squared is None else omega_squared
        return K - w2[:, None, None] * np.diag(self.mass)

    def reduced_models(self, omega_ref: np.ndarray, idx: np.ndarray) -> list[ModalModel]:
        """Reduced-order models of the devices ``idx`` condensed at ``omega_ref`` [rad/s].

        :func:`~reduced_order.models.reductors.imperfect_modal_model` of each device, bitwise:
        the same condensation frequencies and difference formula
        (:func:`~reduced_order.models.reductors.reduced_matrices`), with the dynamic matrices of
        every device at all of them in one evaluation. The few scalars per device (``omega^2``,
        the step, the frequencies and their squares) are Python floats, as in the scalar
        reduction, so that they round alike.

        Parameters
        ----------
        omega_ref : ndarray, shape (m,)
            Condensation frequency of each device [rad/s].
        idx : ndarray of int, shape (m,)
            The devices in the batch.

        Returns
        -------
        list of ModalModel
            One per device of ``idx``.
        """
        nominal = symmetric_modal_model(self.design)
        shape = (self.arrays.n, 4)
        symmetric = np.all([np.all(np.broadcast_to(np.asarray(self.dev[k]) == 0.0, shape), axis=1)
                            for k in DEVIATION_FIELDS], axis=0)  # no deviation: the nominal model
        omega = [condensation_frequencies(w) for w in omega_ref.tolist()]
        stencil = len(omega[0])
        D = condense_in_plane(self.dynamic(np.array(omega).ravel(), np.repeat(idx, stencil),
                                           np.array([w ** 2 for ws in omega for w in ws])))
        D = D.reshape(len(idx), stencil, 4, 4)
        models = []
        for j, i in enumerate(idx):
            if symmetric[i]:
                models.append(nominal)
                continue
            M, K = linearised_mass_stiffness(list(D[j]), omega_ref[j])
            models.append(dataclasses.replace(nominal, mass_matrix=M, stiffness_matrix=K))
        return models

    def scaled_eigvals(self, omega: np.ndarray, idx: np.ndarray) -> np.ndarray:
        s = self.scale
        return np.linalg.eigvalsh(self.dynamic(omega, idx) * np.outer(s, s))

    def root(self, k: int, guess: np.ndarray, tol: float = 1e-13, max_iter: int = 100
             ) -> tuple[np.ndarray, np.ndarray]:
        """Zero of the ``k``-th sorted scaled eigenvalue for every device [rad/s].

        Returns the roots and a boolean mask of the devices where bracketing or convergence
        failed (their roots are NaN).
        """
        n = self.arrays.n
        allidx = np.arange(n)
        limit = 0.5 * self.arrays.first_pole_lower_bound()
        lo, hi = 0.8 * guess, 1.25 * guess
        flo = self.scaled_eigvals(lo, allidx)[:, k]
        fhi = self.scaled_eigvals(hi, allidx)[:, k]
        for _ in range(30):  # widen the brackets where the signs do not show
            bad_lo, bad_hi = flo <= 0.0, fhi >= 0.0
            if not (bad_lo.any() or bad_hi.any()):
                break
            if bad_lo.any():
                lo[bad_lo] *= 0.7
                flo[bad_lo] = self.scaled_eigvals(lo[bad_lo], allidx[bad_lo])[:, k]
            if bad_hi.any():
                hi[bad_hi] = np.minimum(hi[bad_hi] * 1.4, limit[bad_hi])
                fhi[bad_hi] = self.scaled_eigvals(hi[bad_hi], allidx[bad_hi])[:, k]
        failed = (flo <= 0.0) | (fhi >= 0.0) | (hi >= limit)
        # Illinois iteration in x = omega^2 (the eigenvalue is nearly linear in it)
        xa, xb, fa, fb = lo**2, hi**2, flo.copy(), fhi.copy()
        side = np.zeros(n, dtype=int)
        active = ~failed
        for _ in range(max_iter):
            if not active.any():
                break
            ia = np.nonzero(active)[0]
            xc = (xa[ia] * fb[ia] - xb[ia] * fa[ia]) / (fb[ia] - fa[ia])
            xc = np.clip(xc, np.minimum(xa[ia], xb[ia]), np.maximum(xa[ia], xb[ia]))
            fc = self.scaled_eigvals(np.sqrt(xc), ia)[:, k]
            pos = fc > 0.0  # root above c: c replaces a
            ja, jb = ia[pos], ia[~pos]
            xa[ja], fa[ja] = xc[pos], fc[pos]
            fb[ja] = np.where(side[ja] == 1, 0.5 * fb[ja], fb[ja])
            side[ja] = 1
            xb[jb], fb[jb] = xc[~pos], fc[~pos]
            fa[jb] = np.where(side[jb] == -1, 0.5 * fa[jb], fa[jb])
            side[jb] = -1
            done = (np.abs(xb[ia] - xa[ia]) <= tol * xb[ia]) | (fc == 0.0)
            active[ia[done]] = False
        failed |= active
        x = np.where(fa == 0.0, xa, np.where(fb == 0.0, xb,
                     (xa * fb - xb * fa) / np.where(fb - fa == 0.0, 1.0, fb - fa)))
        w = np.sqrt(x)
        w[failed] = np.nan
        return w, failed

    def vectors(self, omega: np.ndarray, k: int) -> np.ndarray:
        """Physical rotor vectors (n, 6) of the ``k``-th sorted eigenvalue at ``omega``."""
        s = self.scale
        _, V = np.linalg.eigh(self.dynamic(omega) * np.outer(s, s))
        return V[:, :, k]  # mass-scaled; energy shares are its squares


@dataclass(frozen=True)
class MonteCarloResult:
    """Distributions of a Monte Carlo study (one entry per sample).

    Attributes
    ----------
    tolerances : Tolerances
        The sampled tolerances.
    seed : int or None
        Seed of the generator.
    deviations : dict
        ``{field: (n, 4)}`` sampled deviations [m or rad].
    drive_hz, tilt_low_hz, tilt_high_hz, bounce_hz : ndarray
        Frequencies [Hz].
    tilt_split_hz : ndarray
        ``tilt_high_hz - tilt_low_hz`` [Hz].
    tilt_axis_deg : ndarray
        Axis of the lower tilt mode from E2 towards E3, in (-90, 90] [deg].
    drive_tilt_coupling : ndarray, shape (n, 2)
        ``(K_12, K_13)`` at the drive frequency [N m/rad].
    quadrature_rate : ndarray, shape (n, 2)
        Equivalent quadrature rate of the theta_2 and theta_3 channels [rad/s].
    cross_axis : ndarray, shape (n, 2)
        Cross-axis sensitivity of the theta_2 and theta_3 channels [1].
    zero_rate_output : ndarray, shape (n, 2)
        In-phase quadrature leak [rad/s].
    n_fallback : int
        Samples solved again with the scalar solver.
    wall_time_s : float
        Wall time of the study [s].
    """

    tolerances: Tolerances
    seed: int | None
    deviations: dict[str, np.ndarray] = field(repr=False)
    drive_hz: np.ndarray = field(repr=False)
    tilt_low_hz: np.ndarray = field(repr=False)
    tilt_high_hz: np.ndarray = field(repr=False)
    bounce_hz: np.ndarray = field(repr=False)
    tilt_split_hz: np.ndarray = field(repr=False)
    tilt_axis_deg: np.ndarray = field(repr=False)
    drive_tilt_coupling: np.ndarray = field(repr=False)
    quadrature_rate: np.ndarray = field(repr=False)
    cross_axis: np.ndarray = field(repr=False)
    zero_rate_output: np.ndarray = field(repr=False)
    n_fallback: int = 0
    wall_time_s: float = 0.0

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.drive_hz.size)

    def quantities(self) -> dict[str, np.ndarray]:
        """The reported scalar distributions, one value per sample (SI, deg, rad/s, %)."""
        return {
            "drive_hz": self.drive_hz,
            "tilt_split_hz": self.tilt_split_hz,
            "tilt_axis_deg": self.tilt_axis_deg,
            "quadrature_rad_s_theta2": self.quadrature_rate[:, 0],
            "quadrature_rad_s_theta3": self.quadrature_rate[:, 1],
            "abs_quadrature_rad_s_max": np.max(np.abs(self.quadrature_rate), axis=1),
            "cross_axis_percent_theta2": 100.0 * self.cross_axis[:, 0],
            "cross_axis_percent_theta3": 100.0 * self.cross_axis[:, 1],
            "abs_cross_axis_percent_max": 100.0 * np.max(np.abs(self.cross_axis), axis=1),
        }

    def summary(self) -> dict[str, dict[str, float]]:
        """Mean, standard deviation, min, 5/50/95th percentiles and max of each quantity
        (:func:`distribution_summary`)."""
        return distribution_summary(self.quantities())

    def table(self) -> str:
        """Text table of :meth:`summary` (:func:`summary_table`)."""
        return summary_table(self.summary())

    def to_dict(self, samples: bool = False) -> dict:
        """JSON-ready dictionary: tolerances, summary, and optionally every sample.

        Parameters
        ----------
        samples : bool
            Include every sample's figures.
        """
        summary = self.summary()
        for old, new in DEPRECATED_SUMMARY_KEYS.items():  # the deg/s figures, for one release
            summary[old] = {k: v if k == "n" else math.degrees(v)
                            for k, v in summary[new].items()}
        out = {"n_samples": self.n_samples, "seed": self.seed,
               "tolerances": asdict(self.tolerances), "summary": summary,
               "deprecated_keys": {old: f"summary.{new} in deg/s, to be removed"
                                   for old, new in DEPRECATED_SUMMARY_KEYS.items()},
               "n_fallback": self.n_fallback, "wall_time_s": self.wall_time_s}
        if samples:
            out["samples"] = {k: v.tolist() for k, v in self.quantities().items()}
        return out


def _progress_bar(stream: TextIO | None, total: int) -> Callable[[int, float], None]:
    """``show(done, t0)``: the study's progress bar on ``stream`` (``None``: silent), with the
    samples done and their rate since ``t0`` (``time.perf_counter()``)."""
    if stream is None:
        return lambda done, t0: None
    bar = ProgressBar(total, "Monte Carlo", stream)

    def show(done: int, t0: float) -> None:
        rate = done / max(time.perf_counter() - t0, 1e-9)
        bar.update(done, f"{done}/{total} ({rate:.0f} samples/s)")

    return show


def _solve_batch(design: Design, dev: dict[str, np.ndarray], guess: np.ndarray,
                 reduced_models: bool = False) -> dict:
    """Batched exact solution of one batch; returns per-sample arrays and a fallback mask, and
    with ``reduced_models`` the reduced-order model of each solved sample at its drive
    frequency (``"model"``: object array, None where the batch failed)."""
    b = _Batch(design, dev)
    n = b.arrays.n
    roots = np.empty((n, 4))
    failed = np.zeros(n, dtype=bool)
    for k in range(4):
        roots[:, k], f = b.root(k, np.full(n, guess[k]))
        failed |= f
    ok = ~failed
    safe = np.where(ok[:, None], roots, guess[None, :])
    vd = b.vectors(safe[:, 0], 0)
    v1 = b.vectors(safe[:, 1], 1)
    v2 = b.vectors(safe[:, 2], 2)
    vb = b.vectors(safe[:, 3], 3)
    tilt_share = lambda v: v[:, 4] ** 2 + v[:, 5] ** 2  # noqa: E731
    order_ok = (vd[:, 3] ** 2 > 0.5) & (tilt_share(v1) > 0.5) & (tilt_share(v2) > 0.5) \
        & (vb[:, 0] ** 2 > 0.5)
    failed |= ~order_ok
    phys = v1 * b.scale
    axis = np.degrees(np.arctan2(phys[:, 5], phys[:, 4]))
    axis = (axis + 90.0) % 180.0 - 90.0
    axis = np.where(axis == -90.0, 90.0, axis)
    split = (safe[:, 2] - safe[:, 1]) / (2 * np.pi)
    axis = np.where(split > 1e-9 * safe[:, 1] / (2 * np.pi), axis, np.nan)
    wD = safe[:, 0]
    Dc = condense_in_plane(b.dynamic(wD))
    nominal = symmetric_modal_model(design)
    Z = Dc + 1j * wD[:, None, None] * nominal.damping_matrix
    sm = sense_metrics(Z, nominal.g, wD)
    f = safe / (2 * np.pi)
    out = {"f": f, "split": split, "axis": axis,
           "k": np.stack([Dc[:, 0, 1], Dc[:, 0, 2]], axis=1), "quad": sm["quadrature_rate"],
           "cross": sm["cross_axis"], "zro": sm["zero_rate_output"], "failed": failed}
    if reduced_models:
        out["model"] = np.full(n, None, dtype=object)
        good = np.nonzero(~failed)[0]
        try:  # condensed at the reported drive frequency, 2 pi drive_hz
            models = b.reduced_models(2.0 * np.pi * f[good, 0], good) if good.size else []
        except SOLVE_ERRORS:  # none: each device's own reduction meets (and reports) the fault
            models = []
        for i, model in zip(good, models):
            out["model"][i] = model
    return out


def _solve_scalar(design: Design, dev: dict[str, np.ndarray], i: int) -> dict:
    r = analyse(ImperfectDevice(design, deviations_from_arrays(dev, i)))
    return {"f": np.array([r.drive_hz, r.tilt_low_hz, r.tilt_high_hz, r.bounce_hz]),
            "split": r.tilt_split_hz, "axis": r.tilt_axis_deg,
            "k": np.array(r.drive_tilt_coupling), "quad": np.array(r.quadrature_rate),
            "cross": np.array(r.cross_axis), "zro": np.array(r.zero_rate_output)}


def failure_reason(exc: BaseException) -> str:
    """One line naming a failed solve: ``"<ExceptionType>: <message>"``.

    Parameters
    ----------
    exc : BaseException
        The exception of the solve.
    """
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _batch_columns(res: dict) -> dict[str, np.ndarray]:
    """The :data:`MODAL_FIGURES` of a :func:`_solve_batch` result, one array per figure."""
    f, k, q, c, z = (np.asarray(res[key]) for key in ("f", "k", "quad", "cross", "zro"))
    return {"drive_hz": f[:, 0], "tilt_low_hz": f[:, 1], "tilt_high_hz": f[:, 2],
            "bounce_hz": f[:, 3], "tilt_split_hz": np.asarray(res["split"]),
            "tilt_axis_deg": np.asarray(res["axis"]),
            "drive_tilt_coupling_12": k[:, 0], "drive_tilt_coupling_13": k[:, 1],
            "quadrature_theta2_rad_s": q[:, 0], "quadrature_theta3_rad_s": q[:, 1],
            "cross_axis_theta2": c[:, 0], "cross_axis_theta3": c[:, 1],
            "zero_rate_output_theta2_rad_s": z[:, 0], "zero_rate_output_theta3_rad_s": z[:, 1]}


def _as_batch(scalar: dict) -> dict:
    """A :func:`_solve_scalar` result as a one-row :func:`_solve_batch` result."""
    return {key: np.asarray(v, dtype=float)[None] for key, v in scalar.items()}


def solve_modal_batch(design: Design, deviations: dict[str, np.ndarray],
                      reduced_models: bool = False) -> dict[str, np.ndarray]:
    """Modal figures of a batch of devices, every sample reported with its status.

    The batch is solved together (vectorised, as :func:`run_monte_carlo`). A sample the batch
    cannot identify is solved again by the scalar solver (``status "fallback"``). If the batch
    raises (e.g. a deviation makes a tether width negative), every sample is solved alone, so
    that only the bad ones fail. A sample whose solve raises one of :data:`SOLVE_ERRORS` gets
    ``status "failed"``, its exception as ``reason`` (:func:`failure_reason`) and NaN figures.
    Each sample's figures are bitwise the same whatever its batch partners.

    Parameters
    ----------
    design : Design
        Nominal design.
    deviations : dict
        ``{field: ndarray (n, 4)}`` [m or rad] (:func:`sample_device_deviations`).
    reduced_models : bool
        Also return each sample's reduced-order model, condensed at its drive frequency
        ``2 pi drive_hz`` from the batch's own solve (module docstring).

    Returns
    -------
    dict
        ``status`` and ``reason`` (object arrays of str, ``reason`` empty unless failed) and
        every :data:`MODAL_FIGURES` key, each an array of length n; with ``reduced_models``
        also ``model``: an object array of
        :class:`~reduced_order.models.modal_model.ModalModel`, bitwise
        ``imperfect_modal_model(ImperfectDevice(design, deviations of the sample), 2 pi
        drive_hz)``, None where the sample was solved alone by the scalar solver or failed.
    """
    n = int(np.shape(deviations["width"])[0])
    out = {name: np.full(n, np.nan) for name in MODAL_FIGURES}
    status = np.full(n, "ok", dtype=object)
    reason = np.full(n, "", dtype=object)
    models = np.full(n, None, dtype=object)
    guess = 2.0 * np.pi * symmetric_modal_model(design).natural_frequencies_hz

    def fail(i: int, exc: BaseException) -> None:
        status[i], reason[i] = "failed", failure_reason(exc)

    parts: list[tuple[np.ndarray, dict]] = []
    if n:
        try:
            parts.append((np.arange(n), _solve_batch(design, deviations, guess,
                                                     reduced_models)))
        except SOLVE_ERRORS:
            for i in range(n):
                try:
                    one = {key: v[i:i + 1] for key, v in deviations.items()}
                    parts.append((np.array([i]), _solve_batch(design, one, guess,
                                                              reduced_models)))
                except SOLVE_ERRORS as exc:
                    fail(i, exc)
    for idx, res in parts:
        good = ~res["failed"]
        for name, values in _batch_columns(res).items():
            out[name][idx[good]] = values[good]
        if reduced_models:
            models[idx[good]] = res["model"][good]
        for j in np.nonzero(res["failed"])[0]:
            i = int(idx[j])
            try:
                scalar = _as_batch(_solve_scalar(design, deviations, i))
            except SOLVE_ERRORS as exc:
                fail(i, exc)
                continue
            for name, values in _batch_columns(scalar).items():
                out[name][i] = values[0]
            status[i] = "fallback"
    extra = {"model": models} if reduced_models else {}
    return {"status": status, "reason": reason, **out, **extra}


def distribution_summary(quantities: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Mean, standard deviation, min, 5/50/95th percentiles and max of each quantity.

    Non-finite values (failed samples, a degenerate tilt axis) are left out; ``n`` counts the
    rest.

    Parameters
    ----------
    quantities : dict
        ``{name: ndarray}``, one value per sample.

    Returns
    -------
    dict
        ``{name: {"n", "mean", "std", "min", "p5", "median", "p95", "max"}}`` (``{"n": 0}`` when
        no value is finite).
    """
    out = {}
    for name, v in quantities.items():
        v = np.asarray(v, dtype=float)
        v = v[np.isfinite(v)]
        if v.size == 0:
            out[name] = {"n": 0}
            continue
        p5, p50, p95 = np.percentile(v, [5, 50, 95])
        out[name] = {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1))
                     if v.size > 1 else 0.0, "min": float(v.min()), "p5": float(p5),
                     "median": float(p50), "p95": float(p95), "max": float(v.max())}
    return out


def summary_table(summary: dict[str, dict[str, float]]) -> str:
    """Text table of a :func:`distribution_summary`: mean, std, p5, median, p95 per quantity.

    Parameters
    ----------
    summary : dict
        :func:`distribution_summary` output; quantities without a finite value are left out.
    """
    width = max([28] + [len(name) + 2 for name in summary])
    lines = [f"{'quantity':<{width}}{'mean':>12}{'std':>12}{'p5':>12}{'median':>12}{'p95':>12}"]
    for name, s in summary.items():
        if s.get("n", 0) == 0:
            continue
        lines.append(f"{name:<{width}}{s['mean']:>12.4g}{s['std']:>12.4g}{s['p5']:>12.4g}"
                     f"{s['median']:>12.4g}{s['p95']:>12.4g}")
    return "\n".join(lines)


def run_monte_carlo(design: Design, n_samples: int = 1000, tolerances: Tolerances | None = None,
                    seed: int | None = 0, batch_size: int = 250,
                    progress: TextIO | None | bool = True) -> MonteCarloResult:
    """Sample fabrication tolerances and solve every device exactly (vectorised).

    Parameters
    ----------
    design : Design
        Nominal design.
    n_samples : int
        Number of devices (>= 1).
    tolerances : Tolerances, optional
        Default :class:`Tolerances` () (width +-0.1 um, skew +-0.5 deg, uniform, independent).
    seed : int or None
        Seed of :func:`numpy.random.default_rng`.
    batch_size : int
        Devices solved together.
    progress : bool or text stream
        ``True``: a progress bar on stderr; a stream: write it there; ``False``/``None``: quiet.

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    ValueError
        Tolerances that reach an impossible tether (:func:`check_tolerances`, before any
        sample), or a sample whose solve fails (:func:`solve_modal_batch`; its index and
        reason); the scale-out study (:func:`reduced_order.studies.distributed.run_study`)
        records the latter instead.
    """
    if not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
        raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
    if not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
    tol = tolerances or Tolerances()
    check_tolerances(design, tol)
    stream = sys.stderr if progress is True else (progress or None)
    rng = np.random.default_rng(seed)
    dev = sample_deviations(int(n_samples), tol, rng)
    t0 = time.perf_counter()
    n = int(n_samples)
    f = np.empty((n, 4))
    split, axis = np.empty(n), np.empty(n)
    kdt, quad, cross, zro = (np.empty((n, 2)) for _ in range(4))
    n_fallback = 0
    show = _progress_bar(stream, n)
    show(0, t0)
    for start in range(0, n, batch_size):
        sl = slice(start, min(n, start + batch_size))
        res = solve_modal_batch(design, {k: v[sl] for k, v in dev.items()})
        failed = np.nonzero(res["status"] == "failed")[0]
        if failed.size:
            raise ValueError(f"sample {start + int(failed[0])}: {res['reason'][failed[0]]}")
        f[sl] = np.stack([res[k] for k in ("drive_hz", "tilt_low_hz", "tilt_high_hz",
                                           "bounce_hz")], axis=1)
        split[sl], axis[sl] = res["tilt_split_hz"], res["tilt_axis_deg"]
        for arr, pair in ((kdt, ("drive_tilt_coupling_12", "drive_tilt_coupling_13")),
                          (quad, ("quadrature_theta2_rad_s", "quadrature_theta3_rad_s")),
                          (cross, ("cross_axis_theta2", "cross_axis_theta3")),
                          (zro, ("zero_rate_output_theta2_rad_s",
                                 "zero_rate_output_theta3_rad_s"))):
            arr[sl] = np.stack([res[pair[0]], res[pair[1]]], axis=1)
        n_fallback += int(np.sum(res["status"] == "fallback"))
        show(sl.stop, t0)
    return MonteCarloResult(
        tolerances=tol, seed=seed, deviations=dev, drive_hz=f[:, 0], tilt_low_hz=f[:, 1],
        tilt_high_hz=f[:, 2], bounce_hz=f[:, 3], tilt_split_hz=split, tilt_axis_deg=axis,
        drive_tilt_coupling=kdt, quadrature_rate=quad, cross_axis=cross, zero_rate_output=zro,
        n_fallback=n_fallback, wall_time_s=time.perf_counter() - t0)


def plot_histograms(result: MonteCarloResult, out_dir: str | Path, bins: int = 40) -> list[Path]:
    """Histograms of tilt split, quadrature, cross-axis and tilt axis (PNG).

    Parameters
    ----------
    result : MonteCarloResult
        The study.
    out_dir : str or Path
        Folder for ``montecarlo_histograms.png`` (created).
    bins : int
        Bins per histogram.

    Returns
    -------
    list of Path
        The written files (``montecarlo_histograms.png``).
    """
    from ..analysis.plots import new_figure, save_figure

    q = result.quantities()
    fig, ax = new_figure(2, 2, figsize=(10, 7))
    panels = [
        (ax[0, 0], [q["tilt_split_hz"]], ["split"], "tilt mode split [Hz]"),
        (ax[0, 1], [q["quadrature_rad_s_theta2"], q["quadrature_rad_s_theta3"]],
         ["theta_2 channel", "theta_3 channel"], "quadrature (equivalent rate) [rad/s]"),
        (ax[1, 0], [q["cross_axis_percent_theta2"], q["cross_axis_percent_theta3"]],
         ["theta_2 channel", "theta_3 channel"], "cross-axis sensitivity [%]"),
        (ax[1, 1], [q["tilt_axis_deg"]], ["lower tilt mode"], "tilt principal axis from E2 [deg]"),
    ]
    for a, data, labels, title in panels:
        for d, lab in zip(data, labels):
            d = d[np.isfinite(d)]
            a.hist(d, bins=bins, alpha=0.6, label=lab)
        a.set_xlabel(title)
        a.set_ylabel("samples")
        if len(data) > 1:
            a.legend()
    t = result.tolerances
    fig.suptitle(f"{result.n_samples} devices, {t.distribution}: width +-{t.width * 1e6:.3g} um, "
                 f"skew +-{math.degrees(t.skew):.3g} deg"
                 + (f", length +-{t.length * 1e6:.3g} um" if t.length else "")
                 + (f", thickness +-{t.thickness * 1e6:.3g} um" if t.thickness else "")
                 + (f", angle +-{math.degrees(t.angle):.3g} deg" if t.angle else ""))
    return [save_figure(fig, Path(out_dir) / "montecarlo_histograms.png")]

