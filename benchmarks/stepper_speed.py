"""Benchmark: microseconds per ``ExactStepper.advance`` (the MemsGyro FMU's hot path).

Cases at h = T_drive / 32 on the paper design: constant rates; rates (a +-20 rad/s sine) that
change every step, every 2nd and every 3rd step; random rates in +-20 rad/s every step; random
step sizes (uniform in [0.5, 1.5] h) at constant rates; and random step sizes with rates changing
every 2nd step. Each case runs once to warm the memos (Dyson anchors, eigendecompositions; the
"1st pass" column includes them), then the best of several timed passes (interleaved across the
cases) is reported, with the ratio to the constant case and the anchor and eigendecomposition
counts of the warm-up.

Run: ``python benchmarks/stepper_speed.py [--steps N] [--repeats R] [--json] [--smoke]``
(``--smoke``: 300 steps, 3 timed passes, a check that the benchmark runs). Target:
changing inputs and variable steps cost about what constant inputs cost; no per-step matrix
exponential.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from reduced_order import preset, symmetric_modal_model
from reduced_order.models.stepper import ExactStepper


def _cases(h: float, n: int, seed: int = 1) -> dict[str, tuple[list[float], np.ndarray]]:
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    sine = np.zeros((n, 3))
    sine[:, 1] = 20.0 * np.sin(2 * np.pi * k / 1000)
    sine[:, 2] = 5.0 * np.cos(2 * np.pi * k / 700)

    def held(every: int) -> np.ndarray:
        return sine[(k // every) * every]

    const = np.tile([0.0, 1.0, 0.0], (n, 1))
    steps = [float(x) for x in h * rng.uniform(0.5, 1.5, n)]
    fixed = [h] * n
    return {
        "constant rates": (fixed, const),
        "rates change every step": (fixed, sine),
        "rates change every 2nd step": (fixed, held(2)),
        "rates change every 3rd step": (fixed, held(3)),
        "random rates every step": (fixed, rng.uniform(-20, 20, (n, 3))),
        "random step sizes, constant rates": (steps, const),
        "random step sizes, rates every 2nd step": (steps, held(2)),
    }


class _Case:
    """One case's stepper, buffer and schedule; :meth:`time` runs one pass."""

    def __init__(self, model, steps: list[float], rates: np.ndarray) -> None:
        self.stepper = ExactStepper(model)
        self.buf = np.zeros(16)
        self.buf[0] = 1e-3
        self.steps, self.rows = steps, list(rates)

    def time(self, advance: bool = True) -> float:
        buf, st = self.buf, self.stepper
        t0 = time.perf_counter()
        if advance:
            for h, r in zip(self.steps, self.rows, strict=True):
                buf[13:16] = r
                st.advance(buf, h)
        else:  # the loop and the rate copy alone
            for h, r in zip(self.steps, self.rows, strict=True):
                buf[13:16] = r
                h + 0.0
        return time.perf_counter() - t0


def run(n_steps: int = 5000, repeats: int = 7) -> dict:
    """Time every case (passes interleaved across cases, so that a varying machine load hits
    all alike; the fastest pass of each case is kept); return a JSON-able dict."""
    model = symmetric_modal_model(preset("paper"))
    h = model.communication_step()
    cases = {name: _Case(model, steps, rates)
             for name, (steps, rates) in _cases(h, n_steps).items()}
    first = {name: c.time() for name, c in cases.items()}  # warm-up: anchors, eigen memos
    counts = {name: (c.stepper.anchor_count, c.stepper.eigen_count) for name, c in cases.items()}
    best = dict.fromkeys(cases, np.inf)
    loop = dict.fromkeys(cases, np.inf)
    for _ in range(repeats):
        for name, c in cases.items():
            best[name] = min(best[name], c.time())
            loop[name] = min(loop[name], c.time(advance=False))
    results = {}
    for name, c in cases.items():
        results[name] = {
            "us_per_advance": 1e6 * (best[name] - loop[name]) / n_steps,
            "us_first_pass": 1e6 * (first[name] - loop[name]) / n_steps,
            "anchors": counts[name][0], "eigendecompositions": counts[name][1],
            "anchored_steps": len(c.stepper.decision_state()["anchored_steps"])}
    base = results["constant rates"]["us_per_advance"]
    for r in results.values():
        r["ratio_to_constant"] = r["us_per_advance"] / base
    return {"step_s": h, "steps": n_steps, "repeats": repeats, "cases": results}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=5000, help="steps per case")
    p.add_argument("--repeats", type=int, default=7, help="timed passes per case (best kept)")
    p.add_argument("--json", action="store_true", help="print JSON only")
    p.add_argument("--smoke", action="store_true",
                   help="tiny run (300 steps, 3 timed passes) to check that the benchmark runs")
    args = p.parse_args()
    if args.smoke:
        args.steps, args.repeats = 300, 3
    if args.steps < 1 or args.repeats < 1:
        p.error("--steps and --repeats must be >= 1")
    r = run(args.steps, args.repeats)
    if args.json:
        print(json.dumps(r, indent=2))
        return
    print(f"ExactStepper.advance, h = {r['step_s'] * 1e6:.3f} us (T_drive / 32), "
          f"{r['steps']} steps per case, best of {r['repeats']} warm passes")
    print(f"{'case':42s} {'us/step':>8s} {'ratio':>6s} {'1st pass':>9s} {'anchors':>8s} "
          f"{'eig':>6s}")
    for name, c in r["cases"].items():
        print(f"{name:42s} {c['us_per_advance']:8.2f} {c['ratio_to_constant']:6.2f} "
              f"{c['us_first_pass']:9.1f} {c['anchors']:8d} {c['eigendecompositions']:6d}")


if __name__ == "__main__":
    main()
