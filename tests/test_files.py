"""Files in an output folder: planted links are never written through, an interrupted write
leaves the previous file, and a killed Monte Carlo leaves every finished batch readable.

A *victim* is a file outside the output folder that a planted symbolic link in the folder points
to: at a final name (``results.csv``, ``MemsGyro.fmu``, ``yield.json``, a PNG) or at a temporary
name (``MemsGyro.fmu.part``, the temporary name of an atomic write). Whole files go to a fresh
temporary name and are renamed over the link, so afterwards the final name is a regular file and
the victim is unchanged; a streamed results file at a linked name is refused with one line.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from reduced_order.studies.results_file import ResultsWriter, read_results  # noqa: E402

VICTIM_TEXT = "the victim's own content\n"
COLUMNS = ["sample", "status", "reason", "x", "y"]


def _victim(tmp_path: Path, name: str = "victim.txt") -> Path:
    d = tmp_path / "elsewhere"
    d.mkdir(exist_ok=True)
    v = d / name
    v.write_text(VICTIM_TEXT)
    return v


def _plant(link: Path, victim: Path) -> Path:
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(victim)
    return link


def _assert_untouched(victim: Path) -> None:
    assert victim.read_text() == VICTIM_TEXT


def _assert_regular(path: Path) -> None:
    assert not path.is_symlink() and path.is_file(), path


def _batch(start: int, n: int, reverse: bool = False) -> dict[str, np.ndarray]:
    idx = np.arange(start, start + n, dtype=np.int64)
    if reverse:
        idx = idx[::-1].copy()
    x = idx * 0.1 + 1.0 / 3.0
    y = np.where(idx % 3 == 0, math.nan, np.sqrt(idx + 2.0))
    return {"sample": idx, "status": np.array(["ok" if i % 4 else "failed" for i in idx],
                                              dtype=object),
            "reason": np.array(["" if i % 4 else f"bad, \"quoted\" {i}" for i in idx],
                               dtype=object),
            "x": x, "y": y}


def _leftovers(folder: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


# ------------------------------------------------------------------------- the files module
def test_write_whole_renames_over_a_linked_final_name(tmp_path):
    from reduced_order.files import write_bytes, write_text, write_whole

    out = tmp_path / "out"
    for name, write in (("a.bin", lambda p: write_whole(p, lambda f: f.write(b"\x00new"))),
                        ("b.txt", lambda p: write_text(p, "new text\n")),
                        ("c.bin", lambda p: write_bytes(p, b"new bytes"))):
        victim = _victim(tmp_path, f"victim_{name}")
        link = _plant(out / name, victim)
        assert write(link) == link
        _assert_untouched(victim)
        _assert_regular(link)
    assert (out / "a.bin").read_bytes() == b"\x00new"
    assert (out / "b.txt").read_text() == "new text\n"
    assert (out / "c.bin").read_bytes() == b"new bytes"
    assert _leftovers(out, {"a.bin", "b.txt", "c.bin"}) == []


def test_write_whole_never_opens_a_planted_temporary_name(tmp_path, monkeypatch):
    """The temporary names are random; one that already exists (here a planted link at the
    first name drawn) is never opened, another is drawn."""
    from reduced_order import files

    tokens = iter(["planted", "planted", "fresh"])
    monkeypatch.setattr(files, "_token", lambda: next(tokens))
    out = tmp_path / "out"
    victim = _victim(tmp_path)
    planted = _plant(out / files.temporary_name(out / "r.json", "planted").name, victim)
    files.write_text(out / "r.json", "{}\n")
    _assert_untouched(victim)
    assert planted.is_symlink()  # left alone: not ours
    assert (out / "r.json").read_text() == "{}\n"
    assert _leftovers(out, {"r.json", planted.name}) == []


@pytest.mark.parametrize("how", ["whole", "whole_path", "write_atomic"])
def test_an_interrupted_write_leaves_the_previous_file_and_no_temporary(tmp_path, how):
    from reduced_order.files import write_whole, write_whole_path
    from system_examples.jsonio import write_atomic

    out = tmp_path / "out"
    out.mkdir()
    target = out / "results.json"
    target.write_text("previous\n")

    def by_file(f):
        f.write(b"half of the new")
        raise KeyboardInterrupt

    def by_path(tmp):
        Path(tmp).write_text("half of the new")
        raise KeyboardInterrupt

    write = {"whole": lambda: write_whole(target, by_file),
             "whole_path": lambda: write_whole_path(target, by_path),
             "write_atomic": lambda: write_atomic(target, by_path)}[how]
    with pytest.raises(KeyboardInterrupt):
        write()
    assert target.read_text() == "previous\n"
    assert _leftovers(out, {"results.json"}) == []
    with pytest.raises(ZeroDivisionError):
        write_whole(target, lambda f: 1 / 0)
    assert target.read_text() == "previous\n" and _leftovers(out, {"results.json"}) == []


def test_write_atomic_keeps_its_signature_and_never_writes_through_links(tmp_path):
    """``write_atomic(path, write(tmp_path))``: links planted at the final name and at the
    temporary name an earlier version used (``.NAME.PID.tmp``) are not written through."""
    from system_examples.jsonio import write_atomic

    out = tmp_path / "out"
    victims = [_victim(tmp_path, "v1"), _victim(tmp_path, "v2")]
    _plant(out / "yield.json", victims[0])
    _plant(out / f".yield.json.{os.getpid()}.tmp", victims[1])
    seen = []

    def write(tmp):
        seen.append(tmp)
        tmp.write_text('{"yield": 1}\n')

    assert write_atomic(out / "yield.json", write) == out / "yield.json"
    for v in victims:
        _assert_untouched(v)
    _assert_regular(out / "yield.json")
    assert (out / "yield.json").read_text() == '{"yield": 1}\n'
    assert isinstance(seen[0], Path) and seen[0].name == "yield.json"  # the final suffix
    assert not seen[0].parent.exists()  # its private folder is gone
    assert _leftovers(out, {"yield.json", f".yield.json.{os.getpid()}.tmp"}) == []


def test_open_stream_refuses_a_link_and_a_hard_linked_file(tmp_path):
    from reduced_order.files import open_stream

    out = tmp_path / "out"
    victim = _victim(tmp_path)
    link = _plant(out / "results.csv", victim)
    with pytest.raises(ValueError) as exc:
        open_stream(link)
    assert str(exc.value) == f"refusing to write through the symbolic link {link}"
    _assert_untouched(victim)
    dangling = _plant(out / "dangling.csv", tmp_path / "elsewhere" / "not_yet")
    with pytest.raises(ValueError, match="symbolic link"):
        open_stream(dangling)
    assert not (tmp_path / "elsewhere" / "not_yet").exists()
    hard = out / "hard.csv"
    os.link(victim, hard)
    with pytest.raises(ValueError, match="other hard link"):
        open_stream(hard)
    _assert_untouched(victim)
    plain = out / "plain.csv"
    plain.write_text("old, longer content\n")
    with open_stream(plain) as f:
        f.write("new\n")
    assert plain.read_text() == "new\n"


# ---------------------------------------------------------------------- the results files
def test_a_csv_results_file_at_a_linked_name_is_refused(tmp_path):
    victim = _victim(tmp_path)
    link = _plant(tmp_path / "out" / "results.csv", victim)
    with pytest.raises(ValueError, match=f"refusing to write through the symbolic link {link}"):
        ResultsWriter(link, COLUMNS)
    _assert_untouched(victim)


def test_parquet_results_at_a_link_or_an_existing_file_are_refused(tmp_path):
    pytest.importorskip("pyarrow")
    out = tmp_path / "out"
    victim = _victim(tmp_path)
    link = _plant(out / "results.parquet", victim)
    with pytest.raises(ValueError, match=f"refusing to write through the symbolic link {link}"):
        ResultsWriter(link, COLUMNS)
    _assert_untouched(victim)
    victim_dir = tmp_path / "elsewhere" / "folder"
    victim_dir.mkdir()
    dir_link = _plant(out / "d.parquet", victim_dir)
    with pytest.raises(ValueError, match="symbolic link"):
        ResultsWriter(dir_link, COLUMNS)
    assert list(victim_dir.iterdir()) == []
    old = out / "old.parquet"
    old.write_bytes(b"PAR1 results of an earlier run")
    with pytest.raises(ValueError, match="not a results folder"):
        ResultsWriter(old, COLUMNS)
    assert old.read_bytes() == b"PAR1 results of an earlier run"
    other = out / "other.parquet"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not a results folder"):
        ResultsWriter(other, COLUMNS)
    assert (other / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_results_round_trip_in_sample_order_and_a_rerun_replaces_them(tmp_path, suffix):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    path = tmp_path / "out" / f"results{suffix}"
    batches = [_batch(6, 3, reverse=True), _batch(0, 6), _batch(9, 4)]
    with ResultsWriter(path, COLUMNS) as w:
        for b in batches:
            w.write(b)
    assert w.rows_written == 13
    rows = read_results(path)
    assert list(rows) == COLUMNS
    want = {c: np.concatenate([b[c] for b in batches]) for c in COLUMNS}
    order = np.argsort(want["sample"])
    assert rows["sample"].dtype == np.int64 and rows["sample"].tolist() == list(range(13))
    for c in ("x", "y"):
        assert rows[c].dtype == np.float64 and rows[c].tobytes() == want[c][order].tobytes()
    for c in ("status", "reason"):
        assert rows[c].dtype == object and rows[c].tolist() == want[c][order].tolist()
    if suffix == ".parquet":
        assert path.is_dir()
        assert sorted(p.name for p in path.iterdir()) == [
            "part-00000.parquet", "part-00001.parquet", "part-00002.parquet"]
        stale = path / ".part-00003.parquet.0123456789abcdef.tmp"  # a part killed mid-write
        stale.write_bytes(b"PAR1 half")
        assert read_results(path)["sample"].tolist() == list(range(13))
    with ResultsWriter(path, COLUMNS) as w:  # a rerun into the same results replaces them
        w.write(_batch(0, 2))
    assert read_results(path)["sample"].tolist() == [0, 1]
    if suffix == ".parquet":
        assert sorted(p.name for p in path.iterdir()) == ["part-00000.parquet"]
    with ResultsWriter(path, COLUMNS):  # no batch: the columns, no rows
        pass
    empty = read_results(path)
    assert list(empty) == COLUMNS and all(v.size == 0 for v in empty.values())


def test_parquet_parts_planted_as_links_are_replaced_not_written_through(tmp_path):
    pytest.importorskip("pyarrow")
    path = tmp_path / "results.parquet"
    victim = _victim(tmp_path)
    _plant(path / "part-00001.parquet", victim)
    with ResultsWriter(path, COLUMNS) as w:
        w.write(_batch(0, 2))
        w.write(_batch(2, 2))
    _assert_untouched(victim)
    _assert_regular(path / "part-00001.parquet")
    assert read_results(path)["sample"].tolist() == [0, 1, 2, 3]


KILLED_WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    sys.path.insert(0, sys.argv[2])
    from reduced_order.studies.results_file import ResultsWriter
    cols = ["sample", "status", "reason", "x"]
    with ResultsWriter(sys.argv[1], cols) as w:
        for b in range(1000):
            idx = np.arange(3 * b, 3 * b + 3)[::-1]
            w.write({"sample": idx, "status": np.array(["ok"] * 3, dtype=object),
                     "reason": np.array([""] * 3, dtype=object), "x": idx / 7.0})
            print(b, flush=True)
            time.sleep(0.1)
""")


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_kill_9_leaves_every_finished_batch_readable(tmp_path, suffix):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    path = tmp_path / f"results{suffix}"
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path), str(REPO)],
                            stdout=subprocess.PIPE, text=True)
    try:
        finished = [int(proc.stdout.readline()) for _ in range(3)]
        assert finished == [0, 1, 2]
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    rows = read_results(path)
    n = rows["sample"].size
    assert n >= 9 and n % 3 == 0  # the 3 reported batches, maybe one more, never a part
    assert rows["sample"].tolist() == list(range(n))
    assert rows["x"].tobytes() == (np.arange(n) / 7.0).tobytes()


# --------------------------------------------------------------------- figures, CSV, FMUs, CLI
def test_save_figure_renames_over_a_linked_final_name(tmp_path):
    from reduced_order.analysis.plots import new_figure, save_figure

    victim = _victim(tmp_path)
    link = _plant(tmp_path / "out" / "modes.png", victim)
    fig, ax = new_figure()
    ax[0, 0].plot([0, 1], [1, 0])
    assert save_figure(fig, link) == link
    _assert_untouched(victim)
    _assert_regular(link)
    assert link.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert save_figure(fig, tmp_path / "new" / "sub" / "f.png").is_file()  # folders created
    assert _leftovers(tmp_path / "out", {"modes.png"}) == []


def test_a_run_csv_renames_over_a_linked_final_name(tmp_path):
    from system_examples.closed_loop import SimResult

    victim = _victim(tmp_path)
    link = _plant(tmp_path / "out" / "closed_loop_open.csv", victim)
    t = np.arange(5) * 1e-3
    run = SimResult(time=t, data={"a": t * 2.0 + 1.0 / 3.0, "b": -t}, step=1e-3, wall_time=0.1)
    assert run.to_csv(link, every=2, columns=["a"]) == link
    _assert_untouched(victim)
    _assert_regular(link)
    lines = link.read_text().splitlines()
    assert lines[0] == "time,a" and len(lines) == 4
    assert float(lines[2].split(",")[1]) == run["a"][2]
    assert _leftovers(tmp_path / "out", {"closed_loop_open.csv"}) == []


def test_building_an_fmu_never_writes_through_planted_links(tmp_path):
    """``gyro-fmu build``'s writer: links at ``MemsGyro.fmu.part`` and at ``MemsGyro.fmu``."""
    from fmu_src.build import build_mems_gyro

    out = tmp_path / "fmus"
    v_part, v_final = _victim(tmp_path, "v_part"), _victim(tmp_path, "v_final")
    _plant(out / "MemsGyro.fmu.part", v_part)
    _plant(out / "MemsGyro.fmu", v_final)
    fmu = build_mems_gyro(out)
    assert fmu == out / "MemsGyro.fmu"
    _assert_untouched(v_part)
    _assert_untouched(v_final)
    _assert_regular(fmu)
    with zipfile.ZipFile(fmu) as z:
        assert z.testzip() is None and "modelDescription.xml" in z.namelist()
    assert _leftovers(out, {"MemsGyro.fmu", "MemsGyro.fmu.part"}) == []


def test_gyro_fmu_montecarlo_refuses_a_linked_results_file_and_replaces_other_links(
        tmp_path, capsys):
    from system_examples.cli import main

    out = tmp_path / "mc"
    victims = {name: _victim(tmp_path, f"v_{name}")
               for name in ("results.csv", "yield.json", "yield_histograms.png")}
    _plant(out / "results.csv", victims["results.csv"])
    argv = ["montecarlo", "--samples", "2", "--scheduler", "none", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (f"gyro-fmu: error: refusing to write through the symbolic link "
                   f"{out / 'results.csv'}\n")
    (out / "results.csv").unlink()
    for name in ("yield.json", "yield_histograms.png"):
        _plant(out / name, victims[name])
    assert main(argv) == 0
    capsys.readouterr()
    for name, victim in victims.items():
        _assert_untouched(victim)
        _assert_regular(out / name)
    assert read_results(out / "results.csv")["sample"].tolist() == [0, 1]
    assert _leftovers(out, set(victims)) == []


def test_the_files_module_is_standard_library_only():
    """Layer 0: importable by every layer, vendorable anywhere."""
    code = ("import sys; import reduced_order.files; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'scipy', 'control', 'matplotlib', 'pyarrow')); "
            "assert not bad, bad; "
            "bad = sorted(m for m in sys.modules if m.startswith('reduced_order.') and m not in "
            "('reduced_order.files', 'reduced_order.version')); assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, timeout=60)
