"""Benchmark: the modal and the sensor-level Monte Carlo, serial vs a dask LocalCluster.

Run: ``python benchmarks/distributed_montecarlo.py [--modal-samples N] [--sensor-samples N]
[--workers 1,2] [--repeat 3] [--json] [--smoke]`` (``--smoke``: 20 modal and 4 sensor devices, a
LocalCluster of 1 worker, one run each, 50 no-op tasks: a check that the benchmark runs; dask's
``distributed`` is in the ``test`` and ``distributed`` extras). For each study it measures the
devices per second (best of the repeats) serially (``scheduler="none"``) and on a LocalCluster of
each worker count (single-threaded worker processes, warmed up first so that the workers' imports
are not timed), with the results streamed to a CSV file as in a real run; the wall time of one
batch where it ran; the scheduler's overhead per batch (wall time x workers / batches - batch
time) and its rate of no-op tasks. From these it predicts the throughput on a cluster of W
single-threaded workers (one per core): ``min(W b / (t_batch + t_overhead), b R)`` with ``b``
devices per batch, ``t_batch`` the time of a full batch at the serial rate, ``t_overhead`` that
of the largest LocalCluster and ``R`` the scheduler's task rate, and the time of a million-device
study. The machine's load average is reported: on shared cores the LocalCluster's batches run
slower than the serial ones.

The sensor study's cost per device, part by part, on one batch of the study's size: the batch
solve of the modes (:func:`solve_modal_batch`), the reduced models it adds
(``reduced_models=True``), the median :func:`sensor_figures` call from such a model (as the study
makes it), and the median reduced model of one device condensed on its own
(:func:`imperfect_modal_model`, what each device cost before the batch solve gave its model).
Accuracy check: the largest relative difference between the figures from the batch's models and
those of :func:`sensor_figures` condensing each device itself (``TARGET_DIFFERENCE``; they are
bitwise equal); the run fails (exit status 1) above it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from reduced_order import preset
from reduced_order.models.reductors import imperfect_modal_model
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import deviations_from_arrays
from reduced_order.studies.distributed import STUDIES, run_study
from reduced_order.studies.montecarlo import Tolerances, sample_device_deviations, solve_modal_batch
from reduced_order.studies.sensor_figures import sensor_figures

#: cluster sizes of the prediction [workers]
PREDICTED_WORKERS = (1, 2, 8, 32, 128, 512)
#: largest accepted relative difference of the sensor figures from the batch's reduced models to
#: those of each device's own reduction
TARGET_DIFFERENCE = 1e-12


def _noop(i: int) -> int:
    return i


def _timed(design, study: str, n: int, folder: Path, repeat: int, **kw) -> dict:
    """The fastest of ``repeat`` runs (the least disturbed by other jobs on shared cores)."""
    runs = [run_study(design, n, Tolerances(), study=study, seed=0, progress=False,
                      results_path=folder / f"{study}_{time.monotonic_ns()}.csv", **kw)
            for _ in range(repeat)]
    res = min(runs, key=lambda r: r.wall_time_s)
    per_batch = res.batch_seconds["median"]
    overhead = max(0.0, res.wall_time_s * res.n_workers / res.n_batches - res.batch_seconds["mean"])
    return {"devices": n, "workers": res.n_workers, "batch_size": res.batch_size,
            "batches": res.n_batches, "wall_s": res.wall_time_s,
            "devices_per_s": res.devices_per_second, "batch_s_median": per_batch,
            "overhead_per_batch_s": overhead, "failed": res.status_counts["failed"]}


def _relative_difference(a: dict[str, float], b: dict[str, float]) -> float:
    """Largest ``|a - b| / |a|`` over the figures (0 where both are 0)."""
    return max((abs(a[k] - b[k]) / abs(a[k]) if a[k] != 0.0 else float(b[k] != 0.0))
               for k in a)


def _sensor_costs(design, n: int = STUDIES["sensor"], repeat: int = 3) -> dict:
    """The sensor study's cost per device, part by part [ms] (module docstring), on the first
    ``n`` devices (the study's batch size at most), and the accuracy check's difference."""
    n = min(n, STUDIES["sensor"])
    dev = sample_device_deviations(0, range(n), Tolerances())
    solve_modal_batch(design, dev, reduced_models=True)  # warm-up: the nominal design's caches
    plain, with_models = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        solve_modal_batch(design, dev)
        t1 = time.perf_counter()
        cols = solve_modal_batch(design, dev, reduced_models=True)
        plain.append(t1 - t0)
        with_models.append(time.perf_counter() - t1)
    figures, reduction, worst = [], [], 0.0
    for j in range(n):
        deviations, omega_ref = deviations_from_arrays(dev, j), 2.0 * np.pi * cols["drive_hz"][j]
        own = sensor_figures(design, deviations, omega_ref=omega_ref)  # first: the warm-up too
        t0 = time.perf_counter()
        given = sensor_figures(design, deviations, omega_ref=omega_ref, model=cols["model"][j])
        t1 = time.perf_counter()
        imperfect_modal_model(ImperfectDevice(design, deviations), omega_ref)
        reduction.append(time.perf_counter() - t1)
        figures.append(t1 - t0)
        worst = max(worst, _relative_difference(own, given))
    return {"devices": n,
            "modal_batch_ms_per_device": 1e3 * min(plain) / n,
            "batch_reduced_models_ms_per_device": 1e3 * (min(with_models) - min(plain)) / n,
            "sensor_figures_ms_per_device": 1e3 * float(np.median(figures)),
            "own_reduced_model_ms_per_device": 1e3 * float(np.median(reduction)),
            "max_relative_figure_difference": worst}


def _scheduler_task_rate(client, n_tasks: int = 1000) -> float:
    """No-op tasks per second through the scheduler [1/s]."""
    t0 = time.perf_counter()
    client.gather(client.map(_noop, range(n_tasks), pure=False))
    return n_tasks / (time.perf_counter() - t0)


def run(modal_samples: int = 2000, sensor_samples: int = 200,
        workers: tuple[int, ...] = (1, 2), repeat: int = 3,
        figures_devices: int = STUDIES["sensor"],
        noop_tasks: int = 1000) -> dict:
    """Measure both studies serially and on LocalClusters (best of ``repeat`` runs each);
    predict the cluster scaling (``figures_devices`` timed :func:`sensor_figures` calls,
    ``noop_tasks`` tasks for the scheduler's rate)."""
    import distributed

    design = preset("paper")
    studies = {"modal": modal_samples, "sensor": sensor_samples}
    out: dict = {"cores": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
                 "repeat": repeat, "sensor_costs": _sensor_costs(design, figures_devices),
                 "target_max_relative_figure_difference": TARGET_DIFFERENCE, "studies": {}}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for study, n in studies.items():
            out["studies"][study] = {"serial": _timed(design, study, n, folder, repeat,
                                                      scheduler="none")}
        rate = None
        for w in workers:
            with distributed.LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                                          dashboard_address=":0", silence_logs=40) as cluster, \
                    distributed.Client(cluster) as client:
                client.wait_for_workers(w)
                run_study(design, 2 * w, Tolerances(), study="sensor", scheduler=client,
                          batch_size=1, progress=False)  # warm-up: the workers' imports
                if rate is None or w == max(workers):
                    rate = _scheduler_task_rate(client, noop_tasks)
                for study, n in studies.items():
                    out["studies"][study][f"local_{w}"] = _timed(design, study, n, folder,
                                                                 repeat, scheduler=client)
        out["scheduler_tasks_per_s"] = rate
    for runs in out["studies"].values():
        best = runs[f"local_{max(workers)}"]
        # one single-threaded worker per core of a cluster node computes a batch as fast as the
        # serial run does; the scheduler's overhead is the LocalCluster's
        serial = runs["serial"]
        b = serial["batch_size"]
        t_b = b * serial["wall_s"] / serial["devices"]  # a full batch, at the serial rate
        t_o = best["overhead_per_batch_s"]
        pred = {}
        for w in PREDICTED_WORKERS:
            dps = min(w * b / (t_b + t_o), b * rate)
            pred[str(w)] = {"devices_per_s": dps, "million_devices_min": 1e6 / dps / 60.0}
        runs["predicted_cluster"] = pred
        runs["speedup_local_vs_serial"] = best["devices_per_s"] / runs["serial"]["devices_per_s"]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--modal-samples", type=int, default=2000, help="devices of the modal study")
    p.add_argument("--sensor-samples", type=int, default=200,
                   help="devices of the sensor-level study")
    p.add_argument("--workers", default="1,2", help="LocalCluster sizes, comma-separated")
    p.add_argument("--repeat", type=int, default=3, help="runs per configuration (best kept)")
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--smoke", action="store_true",
                   help="tiny run (20 + 4 devices, 1 worker, 1 run) to check that the benchmark "
                        "runs")
    args = p.parse_args()
    extra = {}
    if args.smoke:
        args.modal_samples, args.sensor_samples, args.workers, args.repeat = 20, 4, "1", 1
        extra = {"figures_devices": 3, "noop_tasks": 50}
    try:
        workers = tuple(int(w) for w in args.workers.split(","))
    except ValueError:
        p.error(f"--workers: comma-separated integers, got {args.workers!r}")
    if min(workers) < 1 or args.repeat < 1 or min(args.modal_samples, args.sensor_samples) < 1:
        p.error("--workers, --repeat and the sample counts must be >= 1")
    r = run(args.modal_samples, args.sensor_samples, workers, args.repeat, **extra)
    costs = r["sensor_costs"]
    ok = costs["max_relative_figure_difference"] <= TARGET_DIFFERENCE
    if args.json:
        print(json.dumps(r, indent=2))
        return 0 if ok else 1
    print(f"{r['cores']} cores, 1-min load average {r['load_average_1min']:.1f}; scheduler "
          f"{r['scheduler_tasks_per_s']:.0f} no-op tasks/s")
    print(f"sensor study per device ({costs['devices']} in a batch): modal batch solve "
          f"{costs['modal_batch_ms_per_device']:.2f} ms, its reduced models "
          f"{costs['batch_reduced_models_ms_per_device']:.2f} ms, sensor_figures "
          f"{costs['sensor_figures_ms_per_device']:.2f} ms (a device's own reduced model: "
          f"{costs['own_reduced_model_ms_per_device']:.2f} ms)")
    for study, runs in r["studies"].items():
        print(f"\n{study} study")
        print(f"  {'run':<10}{'devices':>9}{'workers':>9}{'batch':>7}{'devices/s':>11}"
              f"{'s/batch':>10}{'overhead s/batch':>18}")
        for name, m in runs.items():
            if not isinstance(m, dict) or "devices" not in m:
                continue
            print(f"  {name:<10}{m['devices']:>9}{m['workers']:>9}{m['batch_size']:>7}"
                  f"{m['devices_per_s']:>11.1f}{m['batch_s_median']:>10.3f}"
                  f"{m['overhead_per_batch_s']:>18.4f}")
        print(f"  LocalCluster vs serial: {runs['speedup_local_vs_serial']:.2f}x")
        print("  predicted on a cluster: " + "; ".join(
            f"{w} workers {v['devices_per_s']:.0f}/s ({v['million_devices_min']:.1f} min per 1e6)"
            for w, v in runs["predicted_cluster"].items()))
    print(f"\naccuracy check: largest relative difference of the sensor figures from the batch's "
          f"reduced models to each device's own {costs['max_relative_figure_difference']:.2e} "
          f"(target <= {TARGET_DIFFERENCE:g}) {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
