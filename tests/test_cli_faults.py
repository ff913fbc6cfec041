"""Faults and bad input of the ``gyro-fmu`` command line, beyond the table of ``test_cli.py``.

* bad input found by trying every option of every command: exactly one stderr line
  ``gyro-fmu: error: ...``, exit status 2, before any work (no progress line, no folder
  created, no sample run); the CLI runs in-process (:func:`system_examples.cli.main`);
* an output folder that cannot be created (``/proc/x``) is refused before anything is printed;
* a tolerance whose range (uniform) or five standard deviations (normal) reaches a non-positive
  tether dimension is refused before any sample runs;
* a Monte Carlo on a LocalCluster leaves TMPDIR as it found it, also when interrupted;
* Ctrl-C anywhere in a LocalCluster's teardown, or in a call to it whose event loop is busy,
  ends with status 130 and the one line ``gyro-fmu: interrupted``, and without waiting for the
  cluster's close to time out (subprocesses: a signal must reach a process of its own).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reduced_order.studies.distributed import CLUSTER_CLOSE_TIMEOUT
from system_examples import cli

CLI = [sys.executable, "-m", "system_examples.cli"]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"}
#: a path under which no folder can be created (procfs), even by root
PROC = "/proc/x"
needs_proc = pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")

#: the in-process study of the montecarlo rows: small and serial, so that a row that is wrongly
#: accepted fails fast
MC = ["montecarlo", "--samples", "4", "--scheduler", "none"]


@pytest.fixture
def files(tmp_path) -> dict[str, str]:
    """The stand-ins of the table: files and folders of kinds a user may give by mistake."""
    d = tmp_path / "inputs"
    d.mkdir()
    (d / "nonutf8.json").write_bytes(b'\xff\xfe{"tilt_split_hz": 1}')
    (d / "bigint.json").write_text('{"tilt_split_hz": 1' + "0" * 5000 + "}")
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (d / "afile").write_text("not a folder\n")
    (d / "adir").mkdir()
    return {"NONUTF8": str(d / "nonutf8.json"), "BIGINT": str(d / "bigint.json"),
            "DEEP": str(d / "deep.json"), "FILE": str(d / "afile"), "DIR": str(d / "adir")}


# (argv, text the one line must contain); the names of `files` stand for those files
BAD_INPUTS = [
    # --limits: not UTF-8, a number no float holds, nesting deeper than the parser's recursion,
    # an endless device
    ([*MC, "--limits", "NONUTF8"], "not UTF-8"),
    ([*MC, "--limits", "BIGINT"], "limits file"),
    ([*MC, "--limits", "DEEP"], "limits file"),
    ([*MC, "--limits", "/dev/zero"], "limits file"),
    ([*MC, "--limits", "DIR"], "limits file"),
    ([*MC, "--limit", "tilt_split_hz=1_0"], "not a number"),
    # --scheduler: schemes that need what is not there, addresses that cannot be one
    (["montecarlo", "--scheduler", "tls://127.0.0.1:1"], "--scheduler"),
    (["montecarlo", "--scheduler", "ucx://127.0.0.1:1"], "--scheduler"),
    (["montecarlo", "--scheduler", "inproc://x"], "--scheduler"),
    (["montecarlo", "--scheduler", "foo://x"], "--scheduler"),
    (["montecarlo", "--scheduler", "tcp://127.0.0.1:abc"], "--scheduler"),
    (["montecarlo", "--scheduler", "tcp://127.0.0.1:0"], "--scheduler"),
    (["montecarlo", "--scheduler", "tcp://127.0.0.1:99999"], "--scheduler"),
    (["montecarlo", "--scheduler", "tcp://:8786"], "--scheduler"),
    # tolerances that reach an impossible tether (paper: width 2.1 um, thickness 2.3 um,
    # length 120 um of an attachment radius of 250 um)
    ([*MC, "--width-um", "5"], "--width-um"),
    ([*MC, "--width-um", "2.1"], "--width-um"),
    ([*MC, "--width-um", "0.5", "--distribution", "normal"], "--width-um"),
    ([*MC, "--thickness-um", "3"], "--thickness-um"),
    ([*MC, "--length-um", "130"], "--length-um"),
    ([*MC, "--length-um", "30", "--distribution", "normal"], "--length-um"),
    ([*MC, "--set", "tether_width=1e-6", "--width-um", "1"], "--width-um"),
    # output folders that cannot be created
    (["noise", "--fmu-dir", PROC], "--fmu-dir"),
    (["noise", "--out", PROC], "--out"),
    (["demo", "--fmu-dir", PROC], "--fmu-dir"),
    (["demo", "--out", PROC], "--out"),
    (["bode", "--out", PROC], "--out"),
    (["build", "--out", PROC], "--out"),
    (["modes", "--plot", PROC], "--out"),  # --plot: the same option
    (["backbone", "--plot", PROC], "--out"),  # --plot: the same option
    (["modematch", "--plot", PROC], "--out"),  # --plot: the same option
    ([*MC, "--out", PROC], "--out"),
    ([*MC, "--results", PROC + ".csv"], "--results"),
    (["modes", "--out", "n" * 300], "--out"),
    (["build", "--out", "n" * 300 + "/fmus"], "--out"),
    (["noise", "--fmu-dir", "FILE"], "--fmu-dir"),
    ([*MC, "--results", "DIR/"], "--results"),
    ([*MC, "--results", "FILE/x.csv"], "--results"),
]

#: the commands whose default output folder is in the working directory
_DEFAULT_OUT = {"bode", "build", "noise", "demo"}


@pytest.mark.parametrize("index", range(len(BAD_INPUTS)),
                         ids=[" ".join(a).replace("n" * 300, "LONG") for a, _ in BAD_INPUTS])
def test_bad_input_one_line_exit_2_before_any_work(index, files, tmp_path, monkeypatch, capsys):
    argv, needle = BAD_INPUTS[index]
    if any(PROC in a for a in argv) and not Path("/proc/self").is_dir():
        pytest.skip("needs Linux /proc")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)  # the default output folders (out/...) would appear here
    argv = [files.get(a.split("/")[0], a.split("/")[0]) + a[len(a.split("/")[0]):]
            if a.split("/")[0] in files else a for a in argv]
    status = cli.main(argv)
    out = capsys.readouterr()
    assert status == 2, (status, out.err)
    lines = out.err.splitlines()
    assert len(lines) == 1 and out.err.endswith("\n"), out.err
    assert lines[0].startswith("gyro-fmu: error: ") and "internal error" not in lines[0], lines
    assert needle in lines[0], lines
    assert out.out == ""
    assert list(work.iterdir()) == []  # nothing created, not even the default out/...


def test_results_may_name_an_earlier_studys_parquet_folder_but_no_other_folder(tmp_path):
    """A Parquet results path is a folder (one part file per batch), so a rerun finds it."""
    from system_examples.cli.commands import _results_file
    from system_examples.cli.options import UserError

    (tmp_path / "earlier.parquet").mkdir()
    (tmp_path / "earlier.csv").mkdir()
    assert _results_file(str(tmp_path / "earlier.parquet")) == tmp_path / "earlier.parquet"
    with pytest.raises(UserError, match="--results must name a .csv file or a .parquet folder"):
        _results_file(str(tmp_path / "earlier.csv"))


def test_a_tolerance_reaching_a_non_positive_dimension_is_refused_by_the_library(paper_design):
    """The same checks in :func:`run_study` and :func:`run_monte_carlo`: no sample runs."""
    from reduced_order.studies.distributed import run_study
    from reduced_order.studies.montecarlo import (
        NORMAL_REACH_SIGMA,
        Tolerances,
        check_tolerances,
        run_monte_carlo,
    )

    w = paper_design.tether_width
    for tol in (Tolerances(width=w), Tolerances(width=w / NORMAL_REACH_SIGMA,
                                                distribution="normal"),
                Tolerances(thickness=1.01 * paper_design.thickness),
                Tolerances(length=paper_design.attach_radius - paper_design.tether_length)):
        with pytest.raises(ValueError, match="tether"):
            check_tolerances(paper_design, tol)
        calls = []
        with pytest.raises(ValueError, match="tether"):
            run_study(paper_design, 4, tol, scheduler="none", progress=lambda *a: calls.append(a))
        assert calls == []
        with pytest.raises(ValueError, match="tether"):
            run_monte_carlo(paper_design, 4, tol, progress=False)
    check_tolerances(paper_design, Tolerances(width=0.99 * w))  # just inside: accepted
    check_tolerances(paper_design, Tolerances(width=0.99 * w / NORMAL_REACH_SIGMA,
                                              distribution="normal"))


def test_limits_file_that_is_not_utf8_is_a_value_error(tmp_path):
    from reduced_order.studies.yield_limits import Limits

    f = tmp_path / "limits.json"
    f.write_bytes(b"\xff\xfe{}")
    with pytest.raises(ValueError, match="not UTF-8"):
        Limits.from_file(f)


def test_scheduler_addresses_are_checked_before_connecting():
    pytest.importorskip("distributed")
    from reduced_order.studies.distributed import check_scheduler_address

    check_scheduler_address("tcp://127.0.0.1:8786")
    check_scheduler_address("tcp://[::1]:8786")
    for bad in ("tls://127.0.0.1:1", "foo://x", "tcp://h:abc", "tcp://h:0", "tcp://:1",
                "inproc://x", "tcp://h"):
        with pytest.raises(ValueError, match="scheduler"):
            check_scheduler_address(bad)


# --------------------------------------------------------------- LocalCluster: TMPDIR, Ctrl-C
#: a small study on a LocalCluster of one worker
LOCAL_STUDY = ["montecarlo", "--samples", "4", "--seed", "1", "--scheduler", "local",
               "--workers", "1", "--json"]


def _progress_free(stderr: str) -> list[str]:
    """The non-blank stderr lines besides the progress bar's."""
    return [line for line in stderr.splitlines() if line.strip() and "Monte Carlo [" not in line]


def test_a_local_cluster_leaves_tmpdir_as_found(tmp_path):
    tmpdir = tmp_path / "TMPDIR"
    tmpdir.mkdir()
    out = subprocess.run([*CLI, *LOCAL_STUDY], capture_output=True, text=True, timeout=300,
                         env={**ENV, "TMPDIR": str(tmpdir)}, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert _progress_free(out.stderr) == [], out.stderr
    assert list(tmpdir.iterdir()) == []


#: sitecustomize of a run that delivers Ctrl-C to itself at one point of its last call to the
#: LocalCluster or of the cluster's teardown: {point: code run at interpreter start}
_INTERRUPT = (
    "import os, signal, time\n"
    "os.environ.setdefault('GYRO_FMU_TEST_CLI_PID', str(os.getpid()))  # not the children's\n"
    "def interrupt():\n"
    "    cli = int(os.environ['GYRO_FMU_TEST_CLI_PID'])\n"
    "    if not globals().get('done') and os.getpid() == cli:\n"
    "        globals()['done'] = True\n"
    "        os.kill(os.getpid(), signal.SIGINT)\n"
    "        time.sleep(0.5)  # the handler runs here\n"
    "def before(cls, name):\n"
    "    method = getattr(cls, name)\n"
    "    def interrupted(self, *args, **kwargs):\n"
    "        interrupt()\n"
    "        return method(self, *args, **kwargs)\n"
    "    setattr(cls, name, interrupted)\n")
INTERRUPT_POINTS = {
    # the client's close (the cluster is closed then)
    "client close": "import distributed\nbefore(distributed.Client, 'close')\n",
    # the cluster's close (the Ctrl-C is held until it ends)
    "cluster close": "from distributed.deploy import spec\nbefore(spec.SpecCluster, 'close')\n",
    # a call of the client's before the study (it then tears down), with Ctrl-C before the
    # event loop has begun the call: dask's sync() cancels a future it has not made yet, and
    # the loop's thread reports that
    "a client call, its loop busy": (
        "import distributed, threading\n"
        "info = distributed.Client.scheduler_info\n"
        "def busy_info(self, *args, **kwargs):\n"
        "    self.loop.add_callback(time.sleep, 0.5)\n"
        "    threading.Timer(0.1, interrupt).start()\n"
        "    return info(self, *args, **kwargs)\n"
        "distributed.Client.scheduler_info = busy_info\n"),
    # the exit handlers, after the command's work (registered first, so run last)
    "exit handlers": "import atexit\natexit.register(interrupt)\n",
}


def _run_hooked(tmp_path: Path, hook: str) -> tuple[subprocess.Popen, str, str, Path]:
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(_INTERRUPT + hook)
    tmpdir = tmp_path / "TMPDIR"
    tmpdir.mkdir()
    env = {**ENV, "TMPDIR": str(tmpdir),
           "PYTHONPATH": os.pathsep.join([str(site), *sys.path])}
    env.pop("GYRO_FMU_TEST_CLI_PID", None)  # the hook fires in the CLI's process only
    proc = subprocess.Popen([*CLI, *LOCAL_STUDY], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=tmp_path)
    stdout, stderr = proc.communicate(timeout=300)
    return proc, stdout, stderr, tmpdir


@pytest.mark.slow
@pytest.mark.parametrize("point", INTERRUPT_POINTS)
def test_ctrl_c_in_a_local_cluster_call_or_teardown_exits_130(point, tmp_path):
    proc, _, stderr, tmpdir = _run_hooked(tmp_path, INTERRUPT_POINTS[point])
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    assert _progress_free(stderr) == ["gyro-fmu: interrupted"], stderr[-2000:]
    assert list(tmpdir.iterdir()) == []  # the scratch folder is gone, also on Ctrl-C


@pytest.mark.slow
def test_no_ctrl_c_lands_in_interpreter_teardown(tmp_path):
    """The CLI leaves once its exit handlers ran: CPython's module teardown, where SIGINT is
    back to its default action (the process would end by the signal, status -2), never runs.
    The stand-in of a late Ctrl-C: an object whose finalizer interrupts."""
    hook = ("class Late:\n"
            "    def __del__(self):\n"
            "        interrupt()\n"
            "late = Late()\n")
    proc, stdout, stderr, tmpdir = _run_hooked(tmp_path, hook)
    assert proc.returncode == 0, (proc.returncode, stderr[-2000:])
    assert stdout.startswith("{") and _progress_free(stderr) == [], stderr[-2000:]
    assert list(tmpdir.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.0, 0.2, 0.4, 0.7, 1.0, 1.5])
def test_ctrl_c_after_the_last_batch_exits_130(delay_s, tmp_path):
    """A real Ctrl-C from outside at a delay after the last batch: the cluster's teardown and
    the process's exit (about a second in all). The teardown is not cut short: a cluster whose
    close was interrupted would only be closed again at the end of the close's timeout."""
    tmpdir = tmp_path / "TMPDIR"
    tmpdir.mkdir()
    proc = subprocess.Popen([*CLI, *LOCAL_STUDY], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env={**ENV, "TMPDIR": str(tmpdir)},
                            cwd=tmp_path)
    seen = b""
    while b"4/4" not in seen:
        chunk = os.read(proc.stderr.fileno(), 4096)
        assert chunk, seen
        seen += chunk
    time.sleep(delay_s)
    finished = proc.poll() is not None
    proc.send_signal(signal.SIGINT)
    sent = time.monotonic()
    stderr = (seen + proc.stderr.read()).decode()
    proc.stderr.close()
    rc = proc.wait(timeout=120)
    assert time.monotonic() - sent < CLUSTER_CLOSE_TIMEOUT, stderr[-2000:]
    if finished:  # nothing left to interrupt
        assert rc == 0, stderr
    else:
        assert rc in (0, 130), (rc, stderr[-2000:])  # 0: it had ended by the time it arrived
        assert _progress_free(stderr) == (["gyro-fmu: interrupted"] if rc == 130 else []), \
            stderr[-2000:]
    assert list(tmpdir.iterdir()) == []
