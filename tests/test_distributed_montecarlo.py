"""Monte Carlo and yield at scale on dask.distributed.

The same seed gives bitwise the same per-device results serially, on a LocalCluster of 1 and 2
workers and for any batch size; a worker killed mid-run loses no sample; a sample whose solve
fails is recorded with its reason; the yield interval is an exact binomial interval and covers
the true pass fraction of a case with a known answer.
"""

from __future__ import annotations

import io
import json
import math
import os
import signal
import sys
import time

import numpy as np
import pytest
import strict_json

from reduced_order.physics.imperfect_tethers import MAX_SKEW_RAD
from reduced_order.studies.distributed import (
    DISTRIBUTED_MISSING,
    run_study,
    study_columns,
    study_limit_quantities,
)
from reduced_order.studies.montecarlo import (
    Tolerances,
    sample_device_deviations,
    sample_seed_sequence,
    solve_modal_batch,
)
from reduced_order.studies.results_file import read_results
from reduced_order.studies.yield_limits import STUDY_QUANTITIES, Limits, yield_estimate

distributed = pytest.importorskip("distributed")

TOL = Tolerances(width=0.1e-6, skew=math.radians(0.5), angle=math.radians(0.2))


def _cluster(n_workers: int):
    return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                    dashboard_address=":0", silence_logs=40)


def assert_bitwise_equal(a: dict, b: dict) -> None:
    """Same columns, same rows, every float the same double (NaN included)."""
    assert list(a) == list(b)
    for name in a:
        if a[name].dtype == object:
            assert a[name].tolist() == b[name].tolist(), name
        else:
            assert a[name].dtype == b[name].dtype and a[name].tobytes() == b[name].tobytes(), name


def _study(design, path, study, n, **kw):
    res = run_study(design, n, TOL, study=study, seed=11, results_path=path, progress=False, **kw)
    rows = read_results(path)
    assert rows["sample"].tolist() == list(range(n))  # every sample exactly once
    return res, rows


def test_sample_seeds_are_the_spawned_children_and_batch_independent(paper_design):
    children = np.random.SeedSequence(4).spawn(9)
    for i in (0, 3, 8):
        assert np.array_equal(sample_seed_sequence(4, i).generate_state(8),
                              children[i].generate_state(8))
    every = sample_device_deviations(4, range(9), TOL)
    some = sample_device_deviations(4, np.array([7, 2]), TOL)
    for name in every:
        assert np.array_equal(some[name], every[name][[7, 2]])
    # the vectorised solve: each sample's figures do not depend on its batch partners
    together = solve_modal_batch(paper_design, every)
    apart = solve_modal_batch(paper_design, {k: v[[7, 2]] for k, v in every.items()})
    assert_bitwise_equal({k: v[[7, 2]] for k, v in together.items()}, apart)
    assert set(together["status"]) == {"ok"}
    cols = {c: np.zeros(0) for c in study_columns("sensor", TOL)}
    for study, names in STUDY_QUANTITIES.items():
        assert tuple(study_limit_quantities(cols, study)) == names


def test_same_seed_bitwise_serial_batch_sizes_and_local_clusters(paper_design, tmp_path):
    """Serial with two batch sizes, LocalCluster with 1 and 2 workers: identical per-device rows,
    for the modal and the sensor-level study."""
    ref = {}
    for study, n, size in (("modal", 30, 30), ("sensor", 8, 8)):
        ref[study] = _study(paper_design, tmp_path / f"{study}.csv", study, n,
                            scheduler="none", batch_size=size)
        _, rows = _study(paper_design, tmp_path / f"{study}_b.csv", study, n, scheduler="none",
                         batch_size=3)
        assert_bitwise_equal(rows, ref[study][1])
    with _cluster(2) as cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(2)
        for workers in (2, 1):
            if workers == 1:  # the same cluster, one worker retired
                cluster.scale(1)
                deadline = time.monotonic() + 60
                while len(client.scheduler_info()["workers"]) != 1:
                    assert time.monotonic() < deadline
                    time.sleep(0.05)
            for study, n, size in (("modal", 30, 7), ("sensor", 8, 3)):
                res, rows = _study(paper_design, tmp_path / f"{study}_{workers}.parquet", study, n,
                                   scheduler=client, batch_size=size)
                assert res.n_workers == workers and res.n_batches == math.ceil(n / size)
                assert_bitwise_equal(rows, ref[study][1])
                assert res.yield_estimate == ref[study][0].yield_estimate
                assert res.summary == ref[study][0].summary


def test_a_worker_killed_mid_run_loses_no_sample(paper_design, tmp_path):
    n = 32
    with _cluster(2) as cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(2)
        pids = client.run(os.getpid)  # {worker address: its process}
        killed = {}

        def kill_a_busy_worker(done: int, total: int) -> None:
            if killed or done == 0:
                return
            busy = [w for w, keys in client.processing().items() if keys]
            assert busy and done < total  # mid-run: a worker holds unfinished batches
            killed.update(address=busy[0], done=done)
            os.kill(pids[busy[0]], signal.SIGKILL)

        res = run_study(paper_design, n, TOL, study="sensor", seed=5, scheduler=client,
                        batch_size=2, results_path=tmp_path / "killed.csv",
                        progress=kill_a_busy_worker)
        after = set(client.scheduler_info()["workers"])
    assert killed and killed["address"] not in after  # it died mid-run
    rows = read_results(tmp_path / "killed.csv")
    assert rows["sample"].tolist() == list(range(n))  # every sample, once
    assert res.status_counts == {"ok": n, "fallback": 0, "failed": 0}
    serial = run_study(paper_design, n, TOL, study="sensor", seed=5, scheduler="none",
                       results_path=tmp_path / "serial.csv", progress=False)
    assert_bitwise_equal(rows, read_results(tmp_path / "serial.csv"))
    assert serial.yield_estimate == res.yield_estimate


def test_failed_samples_have_a_reason_and_the_yield_covers_the_true_fraction(paper_design,
                                                                             tmp_path):
    """Skew uniform in +-MAX_SKEW/0.9: a tether beyond MAX_SKEW cannot be built, so a device
    solves with probability 0.9^4 exactly; the failed samples are exactly those, each with the
    reason, and count as rejects."""
    tol = Tolerances(width=0.1e-6, skew=MAX_SKEW_RAD / 0.9)
    n = 40
    res = run_study(paper_design, n, tol, seed=2, scheduler="none", batch_size=16,
                    results_path=tmp_path / "r.csv", progress=False)
    rows = read_results(tmp_path / "r.csv")
    skews = np.stack([rows[f"skew_{j}"] for j in range(1, 5)], axis=1)
    impossible = np.any(np.abs(skews) >= MAX_SKEW_RAD, axis=1)
    failed = rows["status"] == "failed"
    assert np.array_equal(failed, impossible) and 0 < failed.sum() < n
    assert all("skew" in r for r in rows["reason"][failed])
    assert all(r == "" for r in rows["reason"][~failed])
    assert np.all(np.isnan(rows["tilt_split_hz"][failed]))
    assert np.all(np.isfinite(rows["tilt_split_hz"][~failed]))
    assert res.status_counts["failed"] == failed.sum()
    assert sum(res.failure_reasons.values()) == failed.sum()
    y = res.yield_estimate
    assert (y.passed, y.total) == (int((~failed).sum()), n)
    assert y.ci_low <= 0.9**4 <= y.ci_high
    # a limit: the pass fraction is the fraction of solved rows within it
    limited = run_study(paper_design, n, tol, seed=2, scheduler="none", progress=False,
                        limits=Limits({"tilt_split_hz": 200.0}))
    expected = (~failed) & (np.abs(rows["tilt_split_hz"]) <= 200.0)
    assert limited.yield_estimate.passed == expected.sum()


def test_clopper_pearson_interval_covers_with_the_stated_confidence():
    from scipy.stats import binom

    n = 40
    for p in (0.03, 0.3, 0.5, 0.9, 0.99):
        coverage = sum(binom.pmf(k, n, p) for k in range(n + 1)
                       if (y := yield_estimate(k, n)).ci_low <= p <= y.ci_high)
        assert coverage >= 0.95, p
    assert yield_estimate(0, n).ci_low == 0.0 and yield_estimate(n, n).ci_high == 1.0
    y = yield_estimate(12, 40, confidence=0.9)
    assert y.ci_low < y.fraction == 0.3 < y.ci_high
    wider = yield_estimate(12, 40, confidence=0.99)
    assert wider.ci_low < y.ci_low and wider.ci_high > y.ci_high
    for bad in ((5, 4), (-1, 4)):
        with pytest.raises(ValueError):
            yield_estimate(*bad)
    with pytest.raises(ValueError, match="confidence"):
        yield_estimate(1, 2, confidence=1.0)


def test_limits_from_specs_and_files(tmp_path):
    f = tmp_path / "limits.json"
    f.write_text(json.dumps({"tilt_split_hz": 100, "arw_deg_rt_h": 0.6}))
    limits = Limits.from_specs(["tilt_split_hz=50", " bias_rad_s = 2 "], Limits.from_file(f))
    assert limits.bounds == {"tilt_split_hz": 50.0, "arw_deg_rt_h": 0.6, "bias_rad_s": 2.0}
    q = {"tilt_split_hz": np.array([10.0, -60.0, np.nan, 10.0]),
         "arw_deg_rt_h": np.array([0.5, 0.5, 0.5, 0.5]), "bias_rad_s": np.zeros(4)}
    assert limits.passes(q, np.array([True, True, True, False])).tolist() == [True, False, False,
                                                                              False]
    for specs, match in ((["nope=1"], "unknown limit"), (["tilt_split_hz"], "NAME=VALUE"),
                         (["tilt_split_hz=x"], "not a number"), (["cross_axis=-1"], ">= 0"),
                         (["cross_axis=1", "cross_axis=2"], "twice")):
        with pytest.raises(ValueError, match=match):
            Limits.from_specs(specs)
    f.write_text("[1, 2]")
    with pytest.raises(ValueError, match="one JSON object"):
        Limits.from_file(f)
    with pytest.raises(ValueError, match="has no arw_deg_rt_h"):
        Limits({"arw_deg_rt_h": 1.0}).check_available(STUDY_QUANTITIES["modal"], "modal")


def test_cli_json_yield_histograms_and_results_on_a_local_cluster(tmp_path, capsys):
    from system_examples.cli import main

    out = tmp_path / "mc"
    argv = ["montecarlo", "--samples", "24", "--seed", "3", "--batch-size", "5",
            "--limit", "tilt_split_hz=150", "--angle-deg", "0.2", "--json", "--out", str(out)]
    assert main([*argv, "--scheduler", "local", "--workers", "2"]) == 0
    data = strict_json.loads(capsys.readouterr().out)
    y = data["yield"]
    assert set(y) >= {"fraction", "ci_low", "ci_high", "confidence", "passed", "total"}
    assert y["total"] == 24 and y["ci_low"] <= y["fraction"] <= y["ci_high"]
    assert data["scheduler"] == "local" and data["n_workers"] == 2
    assert (out / "yield_histograms.png").stat().st_size > 10_000
    assert strict_json.loads((out / "yield.json").read_text())["yield"] == y
    rows = read_results(out / "results.csv")
    assert y["passed"] == int(np.sum((rows["status"] != "failed")
                                     & (np.abs(rows["tilt_split_hz"]) <= 150)))
    serial = tmp_path / "serial"
    assert main([*argv[:-1], str(serial), "--scheduler", "none"]) == 0
    assert strict_json.loads(capsys.readouterr().out)["yield"] == y
    assert_bitwise_equal(read_results(serial / "results.csv"), rows)


@pytest.mark.parametrize("argv, needle", [
    (["--limit", "nope=1"], "unknown limit"),
    (["--limit", "arw_deg_rt_h=1"], "has no arw_deg_rt_h"),
    (["--limits", "MISSING.json"], "limits file"),
    (["--scheduler", "cluster"], "--scheduler"),
    (["--scheduler", "none", "--workers", "2"], "--workers"),
    (["--confidence", "1"], "--confidence"),
    (["--batch-size", "0"], "--batch-size"),
    (["--study", "fmu"], "--study"),
    (["--results", "DIR"], "--results"),
])
def test_cli_bad_input_is_one_line(argv, needle, tmp_path, capsys):
    from system_examples.cli import main

    argv = [a.replace("MISSING", str(tmp_path / "missing")).replace("DIR", str(tmp_path))
            for a in argv]
    assert main(["montecarlo", "--samples", "2", "--scheduler", "none", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err, err


def test_without_dask_the_default_is_in_process_and_local_says_what_to_install(
        paper_design, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    res = run_study(paper_design, 300, TOL, progress=io.StringIO())
    assert res.scheduler == "none" and res.n_batches == 2
    with pytest.raises(ValueError) as exc:
        run_study(paper_design, 4, TOL, scheduler="local", progress=False)
    assert str(exc.value) == DISTRIBUTED_MISSING.format(scheduler="local")
    assert "pip install 'mems-gyro-fmu[distributed]'" in str(exc.value)
