"""A seeded noise realisation is a function of the seed, the parameters, the inputs and the steps
only: the same on every BLAS kernel and thread count, to 1e-10 of full scale.

Every seeded path (the Brownian increments of :class:`~reduced_order.models.noise.ThermalNoise`
for a symmetric device, whose two tilts are degenerate, and an imperfect one; the baseband sensor
of :class:`~reduced_order.models.sensor.SensorStepper` from its stationary initial state, open
loop, force rebalance and imperfect; GyroSensor.fmu and MemsGyro.fmu with their noise on) runs in
processes of their own (``tests/noise_records.py``) on OpenBLAS's automatic kernel, on the
kernels that ``OPENBLAS_CORETYPE`` forces (each process checks with threadpoolctl that the kernel
it asked for is the one that ran) and on one thread. For every output of every record,
``max |y - y_ref| <= 1e-10 max |y_ref|``. Another seed changes every record by far more: the
records are noise, and it is the noise that agrees.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from noise_records import EXIT_WRONG_KERNEL, PATHS, write_cases

#: agreement of two kernels, per output relative to its largest magnitude over the record
TOLERANCE = 1e-10
SEED = 7
OTHER_SEED = 8
WORKER = Path(__file__).resolve().parent / "noise_records.py"


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((s for s in text.splitlines() if s.startswith("flags")), "")
    return set(line.partition(":")[2].split())


def _forced_kernels() -> list[tuple[str, tuple[str, ...]]]:
    """``(OPENBLAS_CORETYPE, the architecture names threadpoolctl may report for it)`` for the
    x86-64 kernels this processor can run. A build with a dynamic kernel list maps the older
    cores onto the Prescott kernel, which OpenBLAS then reports under its first alias, Katmai."""
    flags = _cpu_flags()
    kernels = [("Prescott", ("Prescott", "Katmai"))] if "sse3" in flags or "pni" in flags else []
    if "avx" in flags:
        kernels.append(("Sandybridge", ("Sandybridge",)))
    if {"avx2", "fma"} <= flags:
        kernels.append(("Haswell", ("Haswell",)))
    return kernels


def _run(cases: Path, fmu_dir: Path, out: Path, seeds: list[int], env: dict,
         kernels: tuple[str, ...] | None) -> subprocess.Popen:
    args = [sys.executable, str(WORKER), str(cases), str(fmu_dir), str(out),
            ",".join(map(str, seeds)), ",".join(kernels or ())]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.fixture(scope="module")
def cases_file(tmp_path_factory) -> Path:
    """The devices and electronics of the records, pickled (built once, in this process)."""
    path = tmp_path_factory.mktemp("noise_cases") / "cases.pkl"
    write_cases(path)
    return path


@pytest.fixture(scope="module")
def records(fmu_dir, cases_file, tmp_path_factory) -> dict[str, dict]:
    """``{run: {"architectures", "threads", records...}}`` of the worker processes, two at a
    time; ``automatic`` (no OPENBLAS_CORETYPE) is the reference and also has the other seed."""
    tmp = tmp_path_factory.mktemp("noise_records")
    # OpenBLAS's own choices of kernel and thread count (the suite's processes run on one thread)
    base = {k: v for k, v in os.environ.items()
            if k not in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS")}
    runs: list[tuple[str, dict, tuple[str, ...] | None, list[int]]] = [
        ("automatic", base, None, [SEED, OTHER_SEED]),
        ("automatic, one thread", {**base, "OPENBLAS_NUM_THREADS": "1"}, None, [SEED])]
    runs += [(name, {**base, "OPENBLAS_CORETYPE": name}, names, [SEED])
             for name, names in _forced_kernels()]
    done: dict[str, dict] = {}
    for start in range(0, len(runs), 2):
        batch = [(label, _run(cases_file, fmu_dir, tmp / f"run{start + i}.npz", seeds, env, names),
                  tmp / f"run{start + i}.npz")
                 for i, (label, env, names, seeds) in enumerate(runs[start:start + 2])]
        for label, proc, out in batch:
            _, err = proc.communicate(timeout=600)
            assert proc.returncode != EXIT_WRONG_KERNEL, f"{label}: {err[-2000:]}"
            assert proc.returncode == 0, f"{label}: exit {proc.returncode}\n{err[-4000:]}"
            with np.load(out) as data:
                done[label] = {k: data[k] for k in data.files}
    return done


def test_the_forced_kernels_ran(records):
    """Each forced kernel is a different one (the workers checked they got what they asked
    for), and the one-thread run ran on one thread."""
    forced = [name for name, _ in _forced_kernels()]
    if platform.machine() in ("x86_64", "AMD64"):
        assert len(forced) >= 2, forced
    archs = {label: tuple(r["architectures"]) for label, r in records.items()}
    assert len({archs[name] for name in forced}) == len(forced), archs
    assert list(records["automatic, one thread"]["threads"]) == [1]


@pytest.mark.parametrize("path", PATHS)
def test_seeded_noise_agrees_on_every_kernel(records, path):
    ref = records["automatic"][f"{path}@{SEED}"]
    other = records["automatic"][f"{path}@{OTHER_SEED}"]
    scale = np.max(np.abs(ref), axis=0)
    assert np.all(scale > 0.0), (path, scale)
    # the seed moves every output by much more than the tolerance: the records are noise
    assert np.all(np.max(np.abs(other - ref), axis=0) > 1e4 * TOLERANCE * scale), path
    for label, run in records.items():
        y = run[f"{path}@{SEED}"]
        assert y.shape == ref.shape, (label, y.shape, ref.shape)
        worst = float(np.max(np.max(np.abs(y - ref), axis=0) / scale))
        assert worst <= TOLERANCE, f"{path}: {label} differs from automatic by {worst:.2e}"


# ------------------------------------------------------------------------------------------------
# the factor itself

def _turn(angle: float, i: int, j: int, n: int = 4) -> np.ndarray:
    """A rotation by ``angle`` [rad] in the plane of coordinates i and j."""
    R = np.eye(n)
    c, s = np.cos(angle), np.sin(angle)
    R[[i, i, j, j], [i, j, i, j]] = [c, -s, s, c]
    return R


#: eigenvalues of the test covariance: a degenerate pair, as the two tilts of a symmetric device
EIGENVALUES = np.array([4.0, 1.0, 1.0, 9.0])


def _eigenbasis(pair_angle: float) -> np.ndarray:
    """An orthonormal eigenbasis of one covariance (columns), its degenerate pair turned by
    ``pair_angle`` within the pair's plane."""
    return _turn(0.7, 0, 3) @ _turn(-0.4, 1, 2) @ _turn(0.3, 0, 1) @ _turn(pair_angle, 1, 2)


def test_factor_does_not_depend_on_which_eigenbasis_built_the_covariance():
    """``V diag(l) V^T`` for two eigenbases V of a degenerate covariance is one matrix; its
    eigenvector roots ``V sqrt(l)`` differ by O(1), its factor is the same to rounding: the
    Cholesky factor, lower triangular with a positive diagonal."""
    from reduced_order.models.covariance import covariance_factor

    V0, V1 = _eigenbasis(0.0), _eigenbasis(1.1)
    Q0, Q1 = (V0 * EIGENVALUES) @ V0.T, (V1 * EIGENVALUES) @ V1.T
    assert np.max(np.abs(Q1 - Q0)) < 1e-14 * 9.0
    roots = [V * np.sqrt(EIGENVALUES) for V in (V0, V1)]
    assert np.max(np.abs(roots[1] - roots[0])) > 0.5
    F0, F1 = covariance_factor(Q0), covariance_factor(Q1)
    assert np.max(np.abs(F1 - F0)) < 1e-14 * 3.0
    np.testing.assert_allclose(F0 @ F0.T, Q0, rtol=0, atol=1e-14 * 9.0)
    assert np.array_equal(F0, np.tril(F0)) and np.all(np.diag(F0) > 0.0)
    np.testing.assert_allclose(F0, np.linalg.cholesky(Q0), rtol=0, atol=1e-14 * 3.0)


def test_zero_rows_and_columns_give_exactly_zero_columns():
    from reduced_order.models.covariance import covariance_factor

    V = _eigenbasis(0.3)
    big = np.zeros((6, 6))
    on = [0, 2, 3, 5]
    big[np.ix_(on, on)] = (V * EIGENVALUES) @ V.T
    F = covariance_factor(big)
    assert not np.any(F[[1, 4]]) and not np.any(F[:, [1, 4]])
    np.testing.assert_allclose(F @ F.T, big, rtol=0, atol=1e-14 * 9.0)
    # states outside the support are zero whatever rounding left in their entries
    dirty = big.copy()
    dirty[1, :] = dirty[:, 1] = 1e-300
    assert np.array_equal(covariance_factor(dirty, support=np.any(big != 0.0, axis=0)), F)


def test_singular_directions_do_not_raise_and_do_not_flip_on_the_last_bits():
    """A rank-2 covariance of 5 states (the later pivots are rounding, of either sign): the
    factor reproduces it with three zero columns, and last-bit changes of the covariance move
    the factor by rounding only, its zero columns staying where they are."""
    from reduced_order.models.covariance import covariance_factor

    G = np.array([[1.0, 0.0], [0.5, 1.0], [-1.0, 0.5], [0.3, -0.8], [0.7, 0.2]])
    Q = G @ G.T
    F = covariance_factor(Q)
    np.testing.assert_allclose(F @ F.T, Q, rtol=0, atol=1e-13 * np.max(np.abs(Q)))
    used = np.any(F != 0.0, axis=0)
    assert np.count_nonzero(used) == 2
    for k in range(20):
        wobble = 2e-16 * np.random.default_rng(k).standard_normal((5, 5))
        Fk = covariance_factor(Q * (1.0 + wobble + wobble.T))
        assert np.array_equal(np.any(Fk != 0.0, axis=0), used)
        assert np.max(np.abs(Fk - F)) < 1e-14 * np.max(np.abs(F))


def test_factor_scales_exactly_with_powers_of_two():
    from reduced_order.models.covariance import covariance_factor

    V = _eigenbasis(0.2)
    Q = (V * EIGENVALUES) @ V.T
    e = 2.0 ** np.array([-40.0, 3.0, 0.0, 17.0])
    assert np.array_equal(covariance_factor(Q * np.outer(e, e)), e[:, None] * covariance_factor(Q))


def test_noise_support_follows_the_couplings():
    from reduced_order.models.covariance import noise_support

    # a chain 0 -> 1 -> 2 driven at 0; state 3 drives 1, but no noise drives it
    A = np.diag([-1.0, -2.0, -3.0, -4.0])
    A[1, 0] = A[2, 1] = A[1, 3] = 1.0
    drive = np.array([[1.0], [0.0], [0.0], [0.0]])
    assert noise_support(A, drive).tolist() == [True, True, True, False]
    assert not noise_support(A, np.zeros((4, 2))).any()


def test_noise_sources_off_draw_exactly_nothing(cases_file):
    """The Brownian increments at 0 K are exactly zero, and a sensor with every noise source
    off starts exactly at its steady state and steps as the noise-free sensor does."""
    import pickle

    from reduced_order.models.noise import ThermalNoise
    from reduced_order.models.sensor import SensorNoise, SensorStepper, sensor_model

    cases = pickle.loads(cases_file.read_bytes())
    thermal = ThermalNoise(cases["symmetric"], 0.0, 5)
    assert not np.any(thermal.increment(2e-6, (0.0, 2.0, 0.0)))
    sensor = sensor_model(cases["symmetric"], cases["open_loop"], SensorNoise(0.0, 0.0, 0.0))
    assert sensor.B_w.shape[1] > 0 and not np.any(sensor.B_w)
    noisy, quiet = SensorStepper(sensor, 5), SensorStepper(sensor)
    x, x_quiet = noisy.initial_state(), quiet.initial_state()
    assert np.array_equal(x, sensor.steady_state)
    y = np.array([noisy.step(x, (0.0, 1.0, 0.0), 1e-3, k * 1e-3).copy() for k in range(20)])
    y_quiet = np.array([quiet.step(x_quiet, (0.0, 1.0, 0.0), 1e-3, k * 1e-3).copy()
                        for k in range(20)])
    scale = np.max(np.abs(y_quiet), axis=0)
    assert np.all(np.abs(y - y_quiet) <= 1e-14 * scale)
