"""The per-sample results file of a scale-out study: written batch by batch as the batches
arrive, read back in sample order.

One row per sample; the columns are ``sample`` (the sample index), ``status`` (``"ok"``,
``"fallback"``: solved by the scalar solver, ``"failed"``), ``reason`` (the failure, else
empty) and the study's float columns. Batches arrive in any order, so rows are in arrival order;
:func:`read_results` sorts them by ``sample``.

Formats, by the name's suffix:

* ``.parquet`` (with pyarrow): a folder of one Parquet file per batch, ``part-00000.parquet``,
  ``part-00001.parquet``, ... in arrival order, each written whole under a temporary name and
  renamed into place (:func:`reduced_order.files.write_whole`). A killed study leaves every
  finished batch readable. The folder of an earlier study is emptied of its part files; a
  symbolic link, a file or a folder holding anything else at the name is refused.
* CSV (any other suffix; standard library only): one file opened at its final name without
  following a link (:func:`reduced_order.files.open_stream`), the header and then each batch
  written in one piece and flushed, so a killed study leaves every finished batch readable.
  Floats are written exactly: CSV holds ``repr(float)``, which reads back to the same double, so
  a results file compares bitwise.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..files import open_stream, refuse_symlink, write_whole

__all__ = ["INDEX_COLUMN", "TEXT_COLUMNS", "PART_PATTERN", "ResultsWriter", "read_results",
           "part_name"]

#: the sample index column
INDEX_COLUMN = "sample"
#: the text columns (everything else but the index is float)
TEXT_COLUMNS = ("status", "reason")
#: the name of one batch's file in a Parquet results folder (group 1: the batch's number)
PART_PATTERN = re.compile(r"part-(\d{5,})\.parquet")
#: a temporary file of a part whose writing was killed
_PART_TEMPORARY = re.compile(r"\.part-\d{5,}\.parquet\.[0-9a-f]+\.tmp")


def part_name(number: int) -> str:
    """The file name of batch ``number`` (in arrival order, from 0) in a Parquet results folder.

    Parameters
    ----------
    number : int
        The batch's number.

    Returns
    -------
    str
        ``part-NNNNN.parquet``.
    """
    return f"part-{number:05d}.parquet"


def _is_parquet(path: Path) -> bool:
    return path.suffix.lower() == ".parquet"


def _import_parquet() -> Any:
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise ValueError("a .parquet results file needs pyarrow: pip install pyarrow "
                         "(or write .csv)") from None
    return pyarrow


def _prepare_parquet_folder(path: Path) -> None:
    """Make ``path`` an empty Parquet results folder, or refuse (module docstring)."""
    refuse_symlink(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{path} exists and is not a results folder (Parquet results are a "
                         f"folder of one part file per batch): remove it or choose another name")
    path.mkdir(parents=True, exist_ok=True)
    stale = []
    with os.scandir(path) as entries:
        for e in entries:
            ours = (PART_PATTERN.fullmatch(e.name) or _PART_TEMPORARY.fullmatch(e.name)) and (
                e.is_symlink() or e.is_file(follow_symlinks=False))
            if not ours:
                raise ValueError(f"{path} is not a results folder (it holds {e.name!r}, not "
                                 f"only part-NNNNN.parquet files): remove it or choose another "
                                 f"name")
            stale.append(e.path)
    for f in stale:  # a link among them is removed, not followed
        os.unlink(f)


def _write_all(f: Any, data: bytes) -> None:
    """All of ``data`` to the unbuffered binary file ``f`` (one write call, as a rule)."""
    view = memoryview(data)
    while view:
        view = view[f.write(view):]


def _cell(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


class ResultsWriter:
    """Appends batches of per-sample columns to a CSV file or a Parquet folder (module
    docstring).

    Use as a context manager; the file (or folder) is created on construction, with its folder,
    replacing the results of an earlier study at that name.

    Parameters
    ----------
    path : str or Path
        The results; ``.parquet`` for a Parquet folder, anything else a CSV file.
    columns : sequence of str
        Column order: :data:`INDEX_COLUMN`, then the others.

    Raises
    ------
    ValueError
        A bad first column, pyarrow missing for ``.parquet``, or a name that is refused: a
        symbolic link, a regular file with other hard links (CSV), a file or a foreign folder
        (Parquet).
    """

    def __init__(self, path: str | Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        if not self.columns or self.columns[0] != INDEX_COLUMN:
            raise ValueError(f"the first column must be {INDEX_COLUMN!r}")
        self.rows_written = 0
        self._parts = 0
        self._file = None
        self._schema = None
        if _is_parquet(self.path):
            pa = _import_parquet()
            fields = [(c, pa.int64() if c == INDEX_COLUMN else
                       pa.string() if c in TEXT_COLUMNS else pa.float64()) for c in self.columns]
            self._schema = pa.schema(fields)
            _prepare_parquet_folder(self.path)
        else:
            self._file = open_stream(self.path, text=False)
            try:
                self._write_csv([self.columns])
            except BaseException:
                self.close()
                raise

    def _write_csv(self, rows: Any) -> None:
        text = io.StringIO(newline="")
        csv.writer(text).writerows(rows)
        _write_all(self._file, text.getvalue().encode("utf-8"))

    def _write_part(self, table: Any) -> None:
        pq = _import_parquet().parquet
        write_whole(self.path / part_name(self._parts), lambda f: pq.write_table(table, f))
        self._parts += 1

    def write(self, batch: Mapping[str, np.ndarray]) -> None:
        """Append one batch (every column, equal lengths) and put it on disk.

        Parameters
        ----------
        batch : mapping of str to ndarray
            ``{column: values}`` for every column of the file.
        """
        missing = [c for c in self.columns if c not in batch]
        if missing:
            raise ValueError(f"batch lacks the columns {missing}")
        n = len(batch[INDEX_COLUMN])
        if self._schema is not None:
            pa = _import_parquet()
            self._write_part(pa.table({c: list(batch[c]) if c in TEXT_COLUMNS
                                       else np.asarray(batch[c]) for c in self.columns},
                                      schema=self._schema))
        else:
            if self._file is None:
                raise ValueError(f"{self.path} is closed")
            cols = [batch[c] for c in self.columns]
            self._write_csv([_cell(col[i]) for col in cols] for i in range(n))
        self.rows_written += n

    def close(self) -> None:
        """Finish the results (a Parquet folder without batches gets one empty part, which
        holds the columns)."""
        if self._schema is not None:
            if self._parts == 0:
                self._write_part(self._schema.empty_table())
            self._schema = None
        elif self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_results(path: str | Path) -> dict[str, np.ndarray]:
    """A results file as columns, rows sorted by sample index.

    Parameters
    ----------
    path : str or Path
        The results of a :class:`ResultsWriter` (a Parquet folder: its part files, those a killed
        study finished included; a single Parquet file is read too).

    Returns
    -------
    dict
        ``{column: ndarray}``: ``sample`` int64, the text columns as object arrays of str, the
        others float64.
    """
    path = Path(path)
    if _is_parquet(path):
        pa = _import_parquet()
        if path.is_dir():
            parts = sorted((int(m.group(1)), p) for p in path.iterdir()
                           if (m := PART_PATTERN.fullmatch(p.name)))
            if not parts:
                raise ValueError(f"{path} holds no part-NNNNN.parquet file")
            table = pa.concat_tables([pa.parquet.read_table(str(p)) for _, p in parts])
        else:
            table = pa.parquet.read_table(str(path))
        cols = {c: np.asarray(table.column(c).to_pylist(), dtype=object) if c in TEXT_COLUMNS
                else table.column(c).to_numpy() for c in table.column_names}
    else:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader)
            rows = list(reader)
        cols = {}
        for j, c in enumerate(header):
            values = [r[j] for r in rows]
            if c == INDEX_COLUMN:
                cols[c] = np.array([int(v) for v in values], dtype=np.int64)
            elif c in TEXT_COLUMNS:
                cols[c] = np.array(values, dtype=object)
            else:
                cols[c] = np.array([float(v) if v else math.nan for v in values])
    order = np.argsort(cols[INDEX_COLUMN], kind="stable")
    return {c: v[order] for c, v in cols.items()}
