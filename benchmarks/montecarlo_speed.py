"""Benchmark: imperfect-device solves, scalar (one device) vs vectorised Monte Carlo.

Run: ``python benchmarks/montecarlo_speed.py [--samples N] [--json] [--smoke]``. Reports the wall
time of one :func:`reduced_order.analysis.coupled.analyse` (six coupled modes and the
imperfection figures), the vectorised Monte Carlo throughput, and the largest difference between
the two on a few samples; the run fails (exit status 1) if that difference exceeds
``TARGET_DIFFERENCE``. ``--smoke``: 20 samples, 3 scalar solves, a check that the benchmark runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from reduced_order import preset
from reduced_order.analysis.coupled import analyse
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import deviations_from_arrays
from reduced_order.studies.montecarlo import Tolerances, run_monte_carlo

#: largest accepted relative frequency difference of the vectorised solver to the scalar one
TARGET_DIFFERENCE = 1e-8


def run(n_samples: int = 2000, n_scalar: int = 20) -> dict:
    """Time the scalar and the vectorised solvers on the same sampled devices."""
    design = preset("paper")
    mc = run_monte_carlo(design, n_samples, Tolerances(), seed=0, progress=False)
    t = []
    worst = 0.0
    for i in range(n_scalar):
        dev = deviations_from_arrays(mc.deviations, i)
        t0 = time.perf_counter()
        r = analyse(ImperfectDevice(design, dev))
        t.append(time.perf_counter() - t0)
        f = np.array([r.drive_hz, r.tilt_low_hz, r.tilt_high_hz, r.bounce_hz])
        g = np.array([mc.drive_hz[i], mc.tilt_low_hz[i], mc.tilt_high_hz[i], mc.bounce_hz[i]])
        worst = max(worst, float(np.max(np.abs(f / g - 1))))
    scalar_ms = 1e3 * float(np.median(t))
    vector_ms = 1e3 * mc.wall_time_s / n_samples
    return {
        "scalar_device_ms_median": scalar_ms,
        "vectorised_samples": n_samples,
        "vectorised_ms_per_sample": vector_ms,
        "vectorised_samples_per_second": n_samples / mc.wall_time_s,
        "speedup": scalar_ms / vector_ms,
        "fallback_samples": mc.n_fallback,
        "max_relative_frequency_difference": worst,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=2000, help="Monte Carlo samples")
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--smoke", action="store_true",
                   help="tiny run (20 samples, 3 scalar solves) to check that the benchmark runs")
    args = p.parse_args()
    n_scalar = 20
    if args.smoke:
        args.samples, n_scalar = 20, 3
    if args.samples < n_scalar:
        p.error(f"--samples must be >= {n_scalar}")
    r = run(args.samples, n_scalar)
    r["target_max_relative_frequency_difference"] = TARGET_DIFFERENCE
    ok = r["max_relative_frequency_difference"] <= TARGET_DIFFERENCE
    if args.json:
        print(json.dumps(r, indent=2))
        return 0 if ok else 1
    print(f"one imperfect device (6 coupled modes + figures): "
          f"{r['scalar_device_ms_median']:.1f} ms")
    print(f"vectorised Monte Carlo: {r['vectorised_samples_per_second']:.0f} samples/s "
          f"({r['vectorised_ms_per_sample']:.2f} ms per sample, {r['vectorised_samples']} samples, "
          f"speed-up {r['speedup']:.0f}x, {r['fallback_samples']} scalar fallbacks)")
    print(f"accuracy check: largest relative frequency difference scalar vs vectorised "
          f"{r['max_relative_frequency_difference']:.2e} (target <= {TARGET_DIFFERENCE:g}) "
          f"{'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
