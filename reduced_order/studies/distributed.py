"""Monte Carlo and yield at scale: the modal and the sensor-level study on dask.distributed.

:func:`run_study` samples ``n_samples`` devices, solves them in batches, streams every batch to
a results file as it arrives (:class:`~reduced_order.studies.results_file.ResultsWriter`), and
returns the yield against limits (:mod:`reduced_order.studies.yield_limits`) with its
confidence interval, the distributions of the limited quantities and, on request, their
histograms.

* Studies. ``"modal"``: each device's modal figures from the vectorised exact solver
  (:func:`~reduced_order.studies.montecarlo.solve_modal_batch`: frequencies, tilt split and
  axis, quadrature, cross-axis, in-phase leak). ``"sensor"``: the modal figures and, per device,
  the sensor figures of its reduced model on the experiment's rate profile
  (:func:`~reduced_order.studies.sensor_figures.sensor_figures`: scale factor per axis, bias,
  quadrature, cross-axis, scale-factor mismatch, ARW), with each device's drive-tilt damping
  couplings drawn when :attr:`~reduced_order.studies.montecarlo.Tolerances.damping_coupling` is
  not 0 (:func:`~reduced_order.studies.montecarlo.sample_damping_couplings`, its own stream of
  the sample's seed sequence; columns ``damping_coupling_2``, ``damping_coupling_3``); the
  modes are solved once per device:
  the batch solve also condenses each device's reduced model at its drive frequency
  (``solve_modal_batch(..., reduced_models=True)``), and the sensor figures start from it.
* Schedulers (dask.distributed's own machinery: ``Client.map`` with ``retries``,
  ``as_completed`` for streaming and progress). ``"local"``: a ``LocalCluster`` of
  ``n_workers`` single-threaded worker processes on this machine (default: one per core);
  ``"tcp://HOST:PORT"`` (any ``scheme://HOST:PORT`` of dask's comm backends, checked before
  connecting: :func:`check_scheduler_address`): an existing cluster's scheduler;
  a ``distributed.Client``: use it as it is; ``"none"``: in-process, no dask needed. Default
  (``None``): ``"local"`` when dask.distributed is installed, in-process when it is not or when
  the study is a single batch (a cluster takes seconds to start; the results are the same).
  dask is imported only here, inside the functions that need it. The LocalCluster's scheduler
  and workers keep their scratch files (locks, spilled data) in a temporary folder of their own,
  removed with the cluster, also when the study is interrupted: TMPDIR is left as found.
* Reproducible. Sample ``i`` draws its device from its own generator
  (:func:`~reduced_order.studies.montecarlo.sample_seed_sequence`: child ``i`` of
  ``SeedSequence(seed).spawn``), and each sample's figures do not depend on its batch partners,
  so the per-device results are bitwise the same serially, on any number of workers and for
  any batch size. Only the order of the rows in the file (arrival order) differs; each row
  carries its ``sample`` index.
* Faults. A batch whose worker dies is computed again by another worker (the scheduler's
  reassignment; a batch that raises is retried ``retries`` times), and a batch that arrives
  twice is written once: every sample appears exactly once. A sample whose solve fails is
  recorded with ``status "failed"`` and its ``reason``, and counts as a reject in the yield.
* Memory. Each finished batch goes to disk; only the limit quantities and a few summary columns
  (:func:`summary_quantities`, about 10 floats per sample) stay in memory.

Batch size: by default 250 devices for the modal study (the vectorised solver's sweet spot,
about 0.3 s per batch) and 16 for the sensor study (about 0.05 s), fewer when the study would
give less than four batches per worker. ``benchmarks/distributed_montecarlo.py`` measures the
throughput and the scheduler overhead.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..physics.design import Design
from ..physics.imperfect_tethers import DEVIATION_FIELDS, deviations_from_arrays
from ..results import Result, plain
from .montecarlo import (
    MODAL_FIGURES,
    SOLVE_ERRORS,
    Tolerances,
    _progress_bar,
    check_tolerances,
    distribution_summary,
    failure_reason,
    sample_damping_couplings,
    sample_device_deviations,
    sample_seed_sequence,
    solve_modal_batch,
)
from .results_file import INDEX_COLUMN, TEXT_COLUMNS, ResultsWriter
from .sensor_figures import SENSOR_FIGURES, sensor_figures
from .yield_limits import (
    LIMIT_QUANTITIES,
    STUDY_QUANTITIES,
    Limits,
    YieldEstimate,
    plot_limit_histograms,
    yield_estimate,
)

__all__ = ["STUDIES", "SCHEDULERS", "DISTRIBUTED_MISSING", "TLS_SCHEMES", "SCRATCH_PREFIX",
           "distributed_available", "check_scheduler_address", "default_batch_size",
           "study_columns", "study_limit_quantities", "run_batch", "summary_quantities",
           "StudyResult", "run_study"]

#: the studies (:data:`~reduced_order.studies.yield_limits.STUDY_QUANTITIES`) and the default
#: (throughput) batch size of each [devices]
STUDIES = {"modal": 250, "sensor": 16}
#: the named schedulers (besides ``scheme://address`` and a ``distributed.Client``)
SCHEDULERS = ("local", "none")
#: the message when dask.distributed is needed and missing
DISTRIBUTED_MISSING = ("--scheduler {scheduler} needs dask.distributed: "
                       "pip install 'mems-gyro-fmu[distributed]'")
#: the address schemes whose client needs a TLS context from dask's configuration
TLS_SCHEMES = ("tls",)
#: the name prefix of a LocalCluster's temporary scratch folder (in TMPDIR)
SCRATCH_PREFIX = "gyro-fmu-dask-"
#: how long a LocalCluster's close waits for its workers [s]
CLUSTER_CLOSE_TIMEOUT = 10.0
#: the most common failure reasons a :class:`StudyResult` keeps
MAX_REASONS = 20
#: batches per worker below which the default batch size shrinks (load balance, progress)
BATCHES_PER_WORKER = 4
#: the in-memory summary columns of each study besides its limit quantities
_SUMMARY_EXTRA = {"modal": ("drive_hz", "tilt_axis_deg"),
                  "sensor": ("drive_hz", "tilt_axis_deg", "scale_factor_2", "scale_factor_3")}


def distributed_available() -> bool:
    """True when dask.distributed can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def check_scheduler_address(address: str) -> None:
    """Raise ``ValueError`` unless ``address`` can name a dask scheduler to connect to.

    ``scheme://HOST:PORT``: a scheme of dask's comm backends whose client this installation can
    make (``ucx`` needs its own package; ``inproc`` only exists inside one process), a host, a
    port in 1 to 65535, and for :data:`TLS_SCHEMES` the client's TLS files in dask's
    configuration (``distributed.comm.tls.ca-file``, ``.client.cert``, ``.client.key``). Nothing
    is connected.

    Parameters
    ----------
    address : str
        E.g. ``"tcp://10.0.0.5:8786"``.

    Raises
    ------
    ValueError
        Naming the address and what is wrong (or that dask.distributed is missing).
    """
    try:
        from distributed.comm.addressing import get_address_host_port, parse_address
        from distributed.comm.registry import backends, get_backend
        from distributed.security import Security
    except ImportError:
        raise ValueError(DISTRIBUTED_MISSING.format(scheduler=address)) from None
    text = str(address)

    def bad(why: str) -> ValueError:
        return ValueError(f"dask scheduler address {text!r}: {why}")

    if "://" not in text:
        raise bad("expected scheme://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    try:
        scheme, _ = parse_address(text)
        backend = get_backend(scheme)
    except ValueError:
        raise bad(f"the scheme must be one of {', '.join(sorted(backends))}") from None
    try:
        backend.get_connector()
    except (TypeError, ImportError, NotImplementedError, RuntimeError) as exc:
        raise bad(f"this installation has no {scheme}:// client "
                  f"({' '.join(str(exc).split())})") from None
    try:
        host, port = get_address_host_port(text)
    except (ValueError, TypeError) as exc:
        raise bad(" ".join(str(exc).split())) from None
    if not host:
        raise bad("the host is missing")
    if not 1 <= int(port) <= 65535:
        raise bad(f"the port must be 1 to 65535, got {port}")
    if scheme in TLS_SCHEMES:
        try:
            context = Security().get_connection_args("client")["ssl_context"]
        except (OSError, ValueError) as exc:
            raise bad(f"dask's TLS configuration cannot be used: {exc}") from None
        if context is None:
            raise bad(f"{scheme}:// needs the client's TLS files in dask's configuration "
                      "(distributed.comm.tls.ca-file, distributed.comm.tls.client.cert, "
                      "distributed.comm.tls.client.key)")


def _check_study(study: str) -> None:
    if study not in STUDIES:
        raise ValueError(f"study must be one of {', '.join(STUDIES)}, got {study!r}")


def default_batch_size(study: str, n_samples: int, n_workers: int = 1) -> int:
    """Devices per batch: the study's throughput size, fewer when there would be less than
    :data:`BATCHES_PER_WORKER` batches per worker.

    Parameters
    ----------
    study : str
        ``"modal"`` or ``"sensor"``.
    n_samples : int
        Devices of the study.
    n_workers : int
        Workers (1: serial, the study's size unchanged).

    Returns
    -------
    int
    """
    _check_study(study)
    size = STUDIES[study]
    if n_workers > 1:
        size = min(size, math.ceil(n_samples / (BATCHES_PER_WORKER * n_workers)))
    return max(1, int(size))


#: the per-sample damping-coupling columns (with a non-zero ``Tolerances.damping_coupling``)
DAMPING_COUPLING_COLUMNS = ("damping_coupling_2", "damping_coupling_3")


def _deviation_columns(tolerances: Tolerances) -> list[str]:
    """``<field>_<tether>`` [m or rad] of each deviation field with a non-zero tolerance, and the
    drawn damping couplings [1] when they are drawn."""
    tethers = [f"{name}_{j + 1}" for name in DEVIATION_FIELDS
               if getattr(tolerances, name) != 0.0 for j in range(4)]
    return tethers + (list(DAMPING_COUPLING_COLUMNS) if tolerances.damping_coupling else [])


def study_columns(study: str, tolerances: Tolerances) -> list[str]:
    """The columns of a study's results file, in order.

    ``sample``, ``status``, ``reason``, the modal figures
    (:data:`~reduced_order.studies.montecarlo.MODAL_FIGURES`), for the sensor study the sensor
    figures (:data:`~reduced_order.studies.sensor_figures.SENSOR_FIGURES`), then the sampled
    deviation of each tether for every field with a non-zero tolerance (``width_1`` ...
    ``width_4`` [m], ``skew_1`` ... [rad], ...) and, when they are drawn, the damping couplings
    ``damping_coupling_2``, ``damping_coupling_3`` [1].

    Parameters
    ----------
    study : str
        ``"modal"`` or ``"sensor"``.
    tolerances : Tolerances
        The sampled tolerances.

    Returns
    -------
    list of str
    """
    _check_study(study)
    sensor = list(SENSOR_FIGURES) if study == "sensor" else []
    return [INDEX_COLUMN, *TEXT_COLUMNS, *MODAL_FIGURES, *sensor, *_deviation_columns(tolerances)]


def study_limit_quantities(columns: Mapping[str, np.ndarray], study: str
                           ) -> dict[str, np.ndarray]:
    """The :data:`~reduced_order.studies.yield_limits.LIMIT_QUANTITIES` of a study's rows.

    Modal: the tilt split, and the largest magnitude over the two channels of the quadrature
    rate, the in-phase leak (bias) and the cross-axis sensitivity. Sensor: the tilt split, the
    largest magnitude over the two axes of the electronics' quadrature and bias estimates and
    of the cross-axis ratio, the scale-factor mismatch and the ARW.

    Parameters
    ----------
    columns : mapping of str to ndarray
        Rows of the study (:func:`run_batch` or :func:`~.results_file.read_results`).
    study : str
        ``"modal"`` or ``"sensor"``.

    Returns
    -------
    dict
        ``{quantity: ndarray}`` (NaN where a sample failed).
    """
    _check_study(study)

    def largest(a: str, b: str) -> np.ndarray:
        return np.maximum(np.abs(columns[a]), np.abs(columns[b]))

    out = {"tilt_split_hz": np.asarray(columns["tilt_split_hz"], dtype=float)}
    if study == "modal":
        out["quadrature_rad_s"] = largest("quadrature_theta2_rad_s", "quadrature_theta3_rad_s")
        out["bias_rad_s"] = largest("zero_rate_output_theta2_rad_s",
                                    "zero_rate_output_theta3_rad_s")
        out["cross_axis"] = largest("cross_axis_theta2", "cross_axis_theta3")
    else:
        out["quadrature_rad_s"] = largest("quadrature_2_rad_s", "quadrature_3_rad_s")
        out["bias_rad_s"] = largest("bias_2_rad_s", "bias_3_rad_s")
        out["cross_axis"] = largest("cross_axis_2", "cross_axis_3")
        out["scale_factor_mismatch"] = np.abs(columns["scale_factor_mismatch"])
        out["arw_deg_rt_h"] = np.asarray(columns["arw_deg_rt_h"], dtype=float)
    return out


def summary_quantities(columns: Mapping[str, np.ndarray], study: str) -> dict[str, np.ndarray]:
    """The per-sample values a study keeps in memory: its limit quantities
    (:func:`study_limit_quantities`) and a few figures (drive frequency, tilt axis, and for the
    sensor study the scale factors).

    Parameters
    ----------
    columns : mapping of str to ndarray
        Rows of the study.
    study : str
        ``"modal"`` or ``"sensor"``.

    Returns
    -------
    dict
        ``{name: ndarray}``.
    """
    out = {name: np.asarray(columns[name], dtype=float) for name in _SUMMARY_EXTRA[study]}
    out.update(study_limit_quantities(columns, study))
    return out


def _noise_seed(seed: int, index: int) -> int:
    """Seed of sample ``index``'s sensor noise: the first child of its seed sequence."""
    return int(sample_seed_sequence(seed, index).spawn(1)[0].generate_state(1, np.uint32)[0])


def run_batch(design: Design, tolerances: Tolerances, study: str, seed: int, start: int,
              stop: int) -> dict[str, Any]:
    """The rows of samples ``start`` to ``stop - 1`` (one task of :func:`run_study`).

    Pure: the rows depend only on the arguments, and each sample's row only on ``design``,
    ``tolerances``, ``study``, ``seed`` and its index.

    Parameters
    ----------
    design : Design
        Nominal design.
    tolerances : Tolerances
        The sampled tolerances.
    study : str
        ``"modal"`` or ``"sensor"``.
    seed : int
        Seed of the study (>= 0).
    start, stop : int
        The samples ``range(start, stop)``.

    Returns
    -------
    dict
        ``{"columns": {column: ndarray} (:func:`study_columns`), "seconds": wall time of the
        batch [s], "start": start}``.
    """
    _check_study(study)
    t0 = time.perf_counter()
    idx = np.arange(int(start), int(stop))
    dev = sample_device_deviations(seed, idx, tolerances)
    cols = solve_modal_batch(design, dev, reduced_models=study == "sensor")
    kappa = None
    if tolerances.damping_coupling:
        kappa = sample_damping_couplings(seed, idx, tolerances.damping_coupling,
                                         (design.damping_coupling_2, design.damping_coupling_3))
        cols.update(zip(DAMPING_COUPLING_COLUMNS, kappa.T))
    if study == "sensor":
        figures = {name: np.full(idx.size, np.nan) for name in SENSOR_FIGURES}
        for j, i in enumerate(idx):
            if cols["status"][j] == "failed":
                continue
            try:
                row = sensor_figures(design, deviations_from_arrays(dev, j),
                                     seed=_noise_seed(seed, int(i)),
                                     omega_ref=2.0 * np.pi * cols["drive_hz"][j],
                                     model=cols["model"][j],
                                     damping_coupling=None if kappa is None else kappa[j])
            except SOLVE_ERRORS as exc:
                cols["status"][j], cols["reason"][j] = "failed", failure_reason(exc)
                continue
            for name in SENSOR_FIGURES:
                figures[name][j] = row[name]
        cols.update(figures)
    cols[INDEX_COLUMN] = idx
    for name in DEVIATION_FIELDS:
        if getattr(tolerances, name) != 0.0:
            for k in range(4):
                cols[f"{name}_{k + 1}"] = dev[name][:, k]
    return {"columns": {c: cols[c] for c in study_columns(study, tolerances)},
            "seconds": time.perf_counter() - t0, "start": int(start)}


@dataclass(frozen=True)
class StudyResult(Result):
    """Outcome of :func:`run_study` (the per-sample rows are in ``results_path``).

    Attributes
    ----------
    study : str
        ``"modal"`` or ``"sensor"``.
    n_samples : int
        Samples (every one is in the results file once).
    seed : int
        Seed of the study.
    tolerances : Tolerances
        The sampled tolerances.
    scheduler : str
        Where it ran: ``"none"`` (in-process), ``"local"`` or the scheduler's address.
    n_workers : int
        Workers (1 in-process).
    batch_size : int
        Devices per batch.
    n_batches : int
        Batches.
    status_counts : dict of str to int
        Samples per status (``ok``, ``fallback``, ``failed``).
    failure_reasons : dict of str to int
        Failed samples per reason, the :data:`MAX_REASONS` most common (every reason is in
        the results file).
    limits : Limits
        The limits of the yield.
    yield_estimate : YieldEstimate
        Pass fraction and its interval (``"yield"`` in :meth:`to_dict`).
    summary : dict
        :func:`~reduced_order.studies.montecarlo.distribution_summary` of the
        :func:`summary_quantities`.
    results_path : str or None
        The results file.
    histograms : list of str
        Written figures.
    wall_time_s : float
        Wall time of the solves, cluster start excluded [s].
    batch_seconds : dict of str to float
        ``mean``, ``median``, ``max`` wall time of one batch where it ran [s].
    """

    study: str
    n_samples: int
    seed: int
    tolerances: Tolerances
    scheduler: str
    n_workers: int
    batch_size: int
    n_batches: int
    status_counts: dict[str, int]
    failure_reasons: dict[str, int]
    limits: Limits
    yield_estimate: YieldEstimate
    summary: dict[str, dict[str, float]] = field(repr=False)
    results_path: str | None = None
    histograms: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0
    batch_seconds: dict[str, float] = field(default_factory=dict)

    @property
    def devices_per_second(self) -> float:
        """Throughput of the solves [devices/s]."""
        return self.n_samples / self.wall_time_s if self.wall_time_s > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: the fields (``yield_estimate`` as ``"yield"``, ``limits`` as
        its bounds, ``results_path`` only when a file was written), ``devices_per_second``,
        ``n_fallback`` and ``n_failed``."""
        out = plain(self)
        out["tolerances"] = asdict(self.tolerances)
        out["limits"] = dict(self.limits.bounds)
        out["yield"] = out.pop("yield_estimate")
        out["devices_per_second"] = self.devices_per_second
        out["n_fallback"] = self.status_counts.get("fallback", 0)
        out["n_failed"] = self.status_counts.get("failed", 0)
        if out["results_path"] is None:
            del out["results_path"]
        return out


def _not_the_sync_cancel_race(record: logging.LogRecord) -> bool:
    """False for the event-loop thread's report that a Ctrl-C came before distributed's ``sync``
    had made the future it then cancels (its ``cancel`` callback fails with a ``NameError`` on
    ``future``): a filter for tornado's callback-error log. The call is interrupted either way
    (the KeyboardInterrupt is raised in the calling thread), and an interrupted run says so in
    one line."""
    exc = record.exc_info[1] if record.exc_info else None
    return not (isinstance(exc, NameError) and exc.name == "future"
                and "sync.<locals>.cancel" in record.getMessage())


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Ctrl-C (SIGINT) held while the block runs and delivered when it ends, to the handler
    there was before. In the main thread only (elsewhere Python delivers no signal)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)
        if held:
            signal.raise_signal(signal.SIGINT)


@contextlib.contextmanager
def _client(scheduler: Any, n_workers: int | None) -> Iterator[Any]:
    """A ``distributed.Client`` for ``scheduler`` (closed afterwards unless it was given)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValueError(DISTRIBUTED_MISSING.format(scheduler=scheduler)) from None
    loop_errors = logging.getLogger("tornado.application")
    if _not_the_sync_cancel_race not in loop_errors.filters:
        loop_errors.addFilter(_not_the_sync_cancel_race)
    if isinstance(scheduler, Client):
        yield scheduler
        return
    if scheduler == "local":
        import dask

        workers = n_workers or os.cpu_count() or 1
        scratch = tempfile.mkdtemp(prefix=SCRATCH_PREFIX)
        cluster = client = None
        try:
            # the scheduler reads temporary-directory, the workers local_directory. dask's own
            # log stays quiet: the study reports its failures (a failed batch is retried, a
            # failed sample recorded with its reason), and the close may log as an error a
            # worker's heartbeat to the scheduler that already went, when nothing went wrong
            with dask.config.set({"temporary-directory": scratch}):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=logging.CRITICAL,
                                       local_directory=scratch)
                client = Client(cluster)
                yield client
        finally:
            # the teardown runs to its end: a cluster whose close a Ctrl-C cut short cannot be
            # closed again (dask waits for the first close, to its timeout, here and at exit)
            with _sigint_held():
                try:
                    if client is not None:
                        client.close()
                    if cluster is not None:
                        cluster.close(timeout=CLUSTER_CLOSE_TIMEOUT)
                finally:
                    shutil.rmtree(scratch, ignore_errors=True)
        return
    check_scheduler_address(scheduler)
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TypeError, ValueError) as exc:
        raise ValueError(f"cannot reach the dask scheduler {scheduler!r}: "
                         f"{' '.join(str(exc).split())}") from None
    with client:
        yield client


def _resolve(scheduler: Any, n_samples: int, study: str, n_workers: int | None) -> Any:
    """The scheduler to use: ``None`` resolved (module docstring), strings checked."""
    if n_workers is not None and scheduler not in (None, "local"):
        raise ValueError(f"n_workers applies to the local scheduler only, not {scheduler!r}")
    if scheduler is None:
        if n_workers is not None:
            return "local"
        if not distributed_available() or n_samples <= STUDIES[study]:
            return "none"
        return "local"
    if isinstance(scheduler, str):
        if scheduler in SCHEDULERS:
            return scheduler
        if "://" in scheduler:
            check_scheduler_address(scheduler)
            return scheduler
        raise ValueError(f"scheduler must be 'local', 'none' or a scheduler address such as "
                         f"tcp://HOST:PORT, got {scheduler!r}")
    return scheduler  # a distributed.Client (checked by _client)


def _progress_writer(progress: Any, total: int) -> Callable[[int, int, float], None]:
    if callable(progress) and not hasattr(progress, "write"):
        return lambda done, total, t0: progress(done, total)
    show = _progress_bar(sys.stderr if progress is True else (progress or None), total)
    return lambda done, total, t0: show(done, t0)


def run_study(design: Design, n_samples: int, tolerances: Tolerances | None = None, *,
              study: str = "modal", seed: int = 0, scheduler: Any = None,
              n_workers: int | None = None, batch_size: int | None = None,
              limits: Limits | None = None, results_path: str | Path | None = None,
              histogram_dir: str | Path | None = None, confidence: float = 0.95,
              retries: int = 3, progress: Any = True) -> StudyResult:
    """Run the modal or the sensor-level Monte Carlo, serially or on dask.distributed.

    See the module docstring for the studies, the schedulers, reproducibility and faults.

    Parameters
    ----------
    design : Design
        Nominal design.
    n_samples : int
        Devices (>= 1).
    tolerances : Tolerances, optional
        Default :class:`~reduced_order.studies.montecarlo.Tolerances` ().
    study : {"modal", "sensor"}
        The study.
    seed : int
        Seed of the study (>= 0); sample ``i`` uses child ``i`` of ``SeedSequence(seed)``.
    scheduler : str, distributed.Client or None
        ``"local"``, ``"none"``, a scheduler address ``"tcp://HOST:PORT"``, a client, or
        ``None`` for the default.
    n_workers : int, optional
        Workers of the ``"local"`` cluster (default: one per core); with ``scheduler=None`` it
        asks for the local cluster.
    batch_size : int, optional
        Devices per batch (default :func:`default_batch_size`); the results do not depend on it.
    limits : Limits, optional
        Limits of the yield (default none: a sample passes when its solve did not fail).
    results_path : str or Path, optional
        Results file (``.csv``), or folder (``.parquet``, with pyarrow: one part file per
        batch), written batch by batch (:mod:`~reduced_order.studies.results_file`).
    histogram_dir : str or Path, optional
        Folder for ``yield_histograms.png`` (the limit quantities, with the limits).
    confidence : float
        Confidence level of the yield interval, in (0, 1).
    retries : int
        Retries of a batch that raises on a worker (>= 0).
    progress : bool, text stream or callable
        ``True``: a progress bar on stderr; a stream: there; a callable ``f(done, total)``
        [samples]: called after every batch; ``False``/``None``: quiet.

    Returns
    -------
    StudyResult

    Raises
    ------
    ValueError
        A bad argument, tolerances that reach an impossible tether
        (:func:`~reduced_order.studies.montecarlo.check_tolerances`), a limit the study does not
        produce, dask.distributed missing for a cluster, or a bad or unreachable scheduler
        address: before any sample is solved or the results file is created.
    """
    _check_study(study)
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
            or n_samples < 1:
        raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
    n = int(n_samples)
    sample_seed_sequence(seed, 0)  # checks the seed
    tol = tolerances or Tolerances()
    check_tolerances(design, tol)
    if tol.damping_coupling and study != "sensor":
        raise ValueError("a damping-coupling tolerance applies to the sensor study only (the "
                         "modal figures take the design's damping)")
    limits = limits or Limits()
    limits.check_available(STUDY_QUANTITIES[study], study)
    if n_workers is not None and (isinstance(n_workers, bool) or n_workers < 1):
        raise ValueError(f"n_workers must be a positive integer, got {n_workers!r}")
    if batch_size is not None and (isinstance(batch_size, bool) or batch_size < 1):
        raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be a non-negative integer, got {retries!r}")
    yield_estimate(0, 1, confidence)  # checks the confidence
    sched = _resolve(scheduler, n, study, n_workers)
    report = _progress_writer(progress, n)

    kept = {name: np.full(n, np.nan) for name in summary_quantities(_empty_columns(study), study)}
    solved = np.zeros(n, dtype=bool)
    statuses: Counter[str] = Counter()
    reasons: Counter[str] = Counter()
    seen: set[int] = set()
    seconds: list[float] = []
    done = 0
    writer: ResultsWriter | None = None

    def open_results() -> None:  # once the scheduler is there: a bad one leaves no file
        nonlocal writer
        if results_path:
            writer = ResultsWriter(results_path, study_columns(study, tol))

    def consume(out: dict[str, Any], t0: float) -> None:
        nonlocal done
        if out["start"] in seen:  # a batch computed twice (a worker lost after finishing it)
            return
        seen.add(out["start"])
        cols = out["columns"]
        if writer is not None:
            writer.write(cols)
        idx = cols[INDEX_COLUMN]
        for name, values in summary_quantities(cols, study).items():
            kept[name][idx] = values
        solved[idx] = cols["status"] != "failed"
        statuses.update(cols["status"].tolist())
        reasons.update(r for r, s in zip(cols["reason"], cols["status"]) if s == "failed")
        seconds.append(out["seconds"])
        done += idx.size
        report(done, n, t0)

    try:
        if sched == "none":
            workers = 1
            size = min(n, batch_size or default_batch_size(study, n, 1))
            starts = list(range(0, n, size))
            open_results()
            t0 = time.perf_counter()
            report(0, n, t0)
            for s in starts:
                consume(run_batch(design, tol, study, seed, s, min(n, s + size)), t0)
            wall = time.perf_counter() - t0
            where = "none"
        else:
            with _client(sched, n_workers) as client:
                from distributed import as_completed

                workers = max(1, len(client.scheduler_info().get("workers", {})))
                size = min(n, batch_size or default_batch_size(study, n, workers))
                starts = list(range(0, n, size))
                open_results()
                t0 = time.perf_counter()
                report(0, n, t0)
                task = functools.partial(run_batch, design, tol, study, seed)
                futures = client.map(task, starts, [min(n, s + size) for s in starts],
                                     retries=retries, pure=False)
                for _future, out in as_completed(futures, with_results=True):
                    consume(out, t0)
                del futures
                wall = time.perf_counter() - t0
                where = sched if isinstance(sched, str) else str(client.scheduler.address)
    finally:
        if writer is not None:
            writer.close()
    if done != n:  # pragma: no cover - as_completed returns every future or raises
        raise RuntimeError(f"only {done} of {n} samples came back")
    passed = limits.passes(kept, solved)
    histograms = []
    if histogram_dir is not None:
        t = tol
        title = (f"{study} study, {n} devices, {t.distribution}: width +-{t.width * 1e6:.3g} um, "
                 f"skew +-{math.degrees(t.skew):.3g} deg")
        histograms = [str(p) for p in plot_limit_histograms(
            {q: kept[q] for q in LIMIT_QUANTITIES if q in kept}, limits, histogram_dir, title)]
    return StudyResult(
        study=study, n_samples=n, seed=int(seed), tolerances=tol, scheduler=where,
        n_workers=workers, batch_size=size, n_batches=len(starts),
        status_counts={s: statuses.get(s, 0) for s in ("ok", "fallback", "failed")},
        failure_reasons=dict(reasons.most_common(MAX_REASONS)), limits=limits,
        yield_estimate=yield_estimate(int(passed.sum()), n, confidence),
        summary=distribution_summary(kept),
        results_path=str(results_path) if results_path else None, histograms=histograms,
        wall_time_s=wall,
        batch_seconds={"mean": float(np.mean(seconds)), "median": float(np.median(seconds)),
                       "max": float(np.max(seconds))})


def _empty_columns(study: str) -> dict[str, np.ndarray]:
    """Zero-length columns of a study (to name its derived quantities)."""
    return {c: np.zeros(0) for c in study_columns(study, Tolerances())}
