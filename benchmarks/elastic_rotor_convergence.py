"""Benchmark: convergence and cost of the elastic rotor's first tilt and bounce frequencies.

The paper preset's first tilt (about E2) and bounce frequency of
:class:`reduced_order.physics.elastic_rotor.ElasticRotor` against the number of harmonics
(at a fixed radial basis size N) and against N (at fixed harmonics), each with the relative
change against the finest case of its table and the wall time of one evaluation (a fresh model:
the plate matrices assembled, the determinant bracketed and its root refined). Then the free
annular plate's Ritz frequency against the Bessel closed form
(:mod:`reduced_order.physics.annular_plate_exact`) for the first elastic ``n = 0`` and ``n = 1``
modes against N, from the dense generalized eigensolver and from inverse iteration on the same
Ritz matrices (the eigensolver's error in the lowest eigenvalue is about the rounding times the
largest, which grows with N). Printed as Markdown tables.

Run: ``python benchmarks/elastic_rotor_convergence.py [--harmonics 16 32 ...] [--sizes 12 16 ...]
[--json] [--smoke]`` (``--smoke``: two small cases per table, a check that the benchmark runs).
About a minute on 2 cores with the defaults.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from reduced_order import preset
from reduced_order.physics.annular_plate import free_plate_frequencies, plate_matrices
from reduced_order.physics.annular_plate_exact import exact_free_plate_frequencies
from reduced_order.physics.elastic_rotor import ElasticRotor, rotor_plate

HARMONICS = (16, 32, 64, 128, 256, 512)
SIZES = (12, 16, 20, 24, 32, 40)
PLATE_SIZES = (4, 6, 8, 10, 12, 16, 20, 24, 32)
FAMILIES = ("tilt_e2", "bounce")


def _evaluate(family: str, n_harmonics: int, N: int) -> tuple[float, float]:
    """First frequency [Hz] and the wall time of one evaluation [s]."""
    t0 = time.perf_counter()
    f = ElasticRotor(preset("paper"), family, n_harmonics, N).first_frequency_hz()
    return f, time.perf_counter() - t0


def sweep(cases: list[tuple[int, int]]) -> list[dict]:
    """Tilt and bounce for each ``(n_harmonics, N)``, with the change against the last (finest)
    case."""
    rows = []
    for H, N in cases:
        row: dict = {"n_harmonics": H, "N": N}
        for family in FAMILIES:
            f, seconds = _evaluate(family, H, N)
            row[family] = {"hz": f, "seconds": seconds}
        rows.append(row)
    for row in rows:
        for family in FAMILIES:
            row[family]["change"] = row[family]["hz"] / rows[-1][family]["hz"] - 1.0
    return rows


def _inverse_iteration(M: np.ndarray, K: np.ndarray, omega: float, steps: int = 40) -> float:
    """The eigenvalue of ``(K, M)`` nearest ``(0.9 omega)^2`` as a Rayleigh quotient [rad/s]."""
    A = K - 0.81 * omega**2 * M
    x = np.ones(M.shape[0])
    for _ in range(steps):
        x = np.linalg.solve(A, M @ x)
        x /= math.sqrt(x @ M @ x)
    return math.sqrt(x @ K @ x)


def free_plate(sizes: tuple[int, ...]) -> list[dict]:
    """The paper rotor's free plate, first elastic n = 0 and n = 1 modes: the Ritz frequency of
    :func:`~reduced_order.physics.annular_plate.free_plate_frequencies` (dense ``eigh``) and the
    same Ritz problem's by inverse iteration (solves), each against the Bessel closed form."""
    plate = rotor_plate(preset("paper"))
    exact = {n: float(exact_free_plate_frequencies(
        n, plate.inner_radius, plate.outer_radius, plate.bending_stiffness,
        plate.poissons_ratio, plate.areal_mass)[0]) for n in (0, 1)}
    rows = []
    for N in sizes:
        row: dict = {"N": N}
        for n in (0, 1):
            ritz = float(free_plate_frequencies(plate, n, N, count=1)[0])
            solved = _inverse_iteration(*plate_matrices(plate, n, N), ritz)
            row[f"n{n}"] = {"ritz_hz": ritz / (2.0 * math.pi),
                            "exact_hz": exact[n] / (2.0 * math.pi),
                            "error": ritz / exact[n] - 1.0,
                            "error_inverse_iteration": solved / exact[n] - 1.0}
        rows.append(row)
    return rows


def run(harmonics: tuple[int, ...] = HARMONICS, sizes: tuple[int, ...] = SIZES,
        plate_sizes: tuple[int, ...] = PLATE_SIZES, fixed_N: int = 32,
        fixed_harmonics: int = 256) -> dict:
    """The three tables as a dict (see the module docstring)."""
    ElasticRotor(preset("paper"), "bounce", 4, 8).first_frequency_hz()  # warm imports, caches
    return {
        "vs_harmonics": sweep([(H, fixed_N) for H in harmonics]),
        "vs_N": sweep([(fixed_harmonics, N) for N in sizes]),
        "free_plate": free_plate(plate_sizes),
    }


def _sweep_table(rows: list[dict], key: str) -> list[str]:
    lines = [f"| {key} | tilt [Hz] | change | ms | bounce [Hz] | change | ms |",
             "|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        t, b = r["tilt_e2"], r["bounce"]
        lines.append(f"| {r[key]} | {t['hz']:.3f} | {t['change']:.2e} | {1e3 * t['seconds']:.0f} "
                     f"| {b['hz']:.3f} | {b['change']:.2e} | {1e3 * b['seconds']:.0f} |")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--harmonics", type=int, nargs="+", default=list(HARMONICS),
                   help="harmonics per family for the first table (at N = 32)")
    p.add_argument("--sizes", type=int, nargs="+", default=list(SIZES),
                   help="radial basis sizes N for the second table (at 256 harmonics)")
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--smoke", action="store_true",
                   help="two small cases per table, a check that the benchmark runs")
    args = p.parse_args()
    fixed_N, fixed_harmonics, plate_sizes = 32, 256, PLATE_SIZES
    if args.smoke:
        args.harmonics, args.sizes = [8, 16], [8, 12]
        fixed_N, fixed_harmonics, plate_sizes = 12, 16, (8, 12)
    if min(args.harmonics) < 1 or min(args.sizes) < 2:
        p.error("--harmonics must be >= 1 and --sizes >= 2")
    r = run(tuple(args.harmonics), tuple(args.sizes), plate_sizes, fixed_N, fixed_harmonics)
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"Paper preset, first tilt and bounce vs harmonics (N = {fixed_N}); change against "
          "the last row, ms per evaluation:\n")
    print("\n".join(_sweep_table(r["vs_harmonics"], "n_harmonics")))
    print(f"\nvs the radial basis size N ({fixed_harmonics} harmonics):\n")
    print("\n".join(_sweep_table(r["vs_N"], "N")))
    print("\nFree annular plate (paper rotor), first elastic mode, Ritz vs Bessel (error of the "
          "dense eigh of free_plate_frequencies, and of inverse iteration on the same Ritz "
          "matrices):\n")
    print("| N | n = 0 Ritz [Hz] | error (eigh) | error (inv. it.) "
          "| n = 1 Ritz [Hz] | error (eigh) | error (inv. it.) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for row in r["free_plate"]:
        cells = [f"{row['N']}"]
        for n in ("n0", "n1"):
            a = row[n]
            cells += [f"{a['ritz_hz']:.4f}", f"{a['error']:.2e}",
                      f"{a['error_inverse_iteration']:.2e}"]
        print("| " + " | ".join(cells) + " |")
    a, b = r["free_plate"][0]["n0"], r["free_plate"][0]["n1"]
    print(f"\nBessel: n = 0 {a['exact_hz']:.6f} Hz, n = 1 {b['exact_hz']:.6f} Hz")


if __name__ == "__main__":
    main()
