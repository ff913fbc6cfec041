"""Benchmark: wall time of one design's 3 x 3 exact modes, and designs per second in a sweep.

Run: ``python benchmarks/modal_speed.py [--designs N] [--json] [--smoke]`` (``--smoke``: 5
designs, 2 timed single solves, a check that the benchmark runs). Target: under 10 ms
per design.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from reduced_order import modal_analysis, preset


def run(n_designs: int = 200, repeats: int = 20) -> dict:
    """Time ``modal_analysis`` (3 modes per family) on the paper design and over a width sweep."""
    base = preset("paper")
    modal_analysis(base)  # warm caches and imports
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        modal_analysis(base)
        t.append(time.perf_counter() - t0)
    widths = np.linspace(1.5e-6, 3.0e-6, n_designs)
    t0 = time.perf_counter()
    first = [modal_analysis(base.replace(tether_width=float(w))).first("drive").frequency_hz
             for w in widths]
    sweep = time.perf_counter() - t0
    return {
        "single_design_ms_median": 1e3 * float(np.median(t)),
        "single_design_ms_min": 1e3 * float(np.min(t)),
        "sweep_designs": n_designs,
        "sweep_designs_per_second": n_designs / sweep,
        "sweep_ms_per_design": 1e3 * sweep / n_designs,
        "sweep_drive_hz_range": [min(first), max(first)],
        "target_ms_per_design": 10.0,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--designs", type=int, default=200, help="designs in the width sweep")
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--smoke", action="store_true",
                   help="tiny run (5 designs, 2 timed solves) to check that the benchmark runs")
    args = p.parse_args()
    repeats = 20
    if args.smoke:
        args.designs, repeats = 5, 2
    if args.designs < 1:
        p.error("--designs must be >= 1")
    r = run(args.designs, repeats)
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"one design (3 x 3 modes): {r['single_design_ms_median']:.2f} ms median "
          f"(min {r['single_design_ms_min']:.2f} ms; target < {r['target_ms_per_design']:.0f} ms)")
    print(f"tether-width sweep: {r['sweep_designs_per_second']:.0f} designs/s "
          f"({r['sweep_ms_per_design']:.2f} ms per design, {r['sweep_designs']} designs)")


if __name__ == "__main__":
    main()
