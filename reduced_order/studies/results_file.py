"""The per-sample results file of a scale-out study: written batch by batch as the batches
arrive, read back in sample order (issue 13).

One row per sample; the columns are ``sample`` (the sample index), ``status`` (``"ok"``,
``"fallback"``: solved by the scalar solver, ``"failed"``), ``reason`` (the failure, else
empty) and the study's float columns. Batches arrive in any order, so rows are in arrival order;
:func:`read_results` sorts them by ``sample``.

Formats, by the file's suffix: ``.parquet`` (one row group per batch, with pyarrow) or CSV (any
other suffix; standard library only). Floats are written exactly: CSV holds ``repr(float)``,
which reads back to the same double, so a results file compares bitwise.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["INDEX_COLUMN", "TEXT_COLUMNS", "ResultsWriter", "read_results"]

#: the sample index column
INDEX_COLUMN = "sample"
#: the text columns (everything else but the index is float)
TEXT_COLUMNS = ("status", "reason")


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


def _cell(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


class ResultsWriter:
    """Appends batches of per-sample columns to a CSV or Parquet file (module docstring).

    Use as a context manager; the file is created (and its folder) on construction, replacing
    an existing file.

    Parameters
    ----------
    path : str or Path
        The file; ``.parquet`` for Parquet, anything else CSV.
    columns : sequence of str
        Column order: :data:`INDEX_COLUMN`, then the others.
    """

    def __init__(self, path: str | Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        if not self.columns or self.columns[0] != INDEX_COLUMN:
            raise ValueError(f"the first column must be {INDEX_COLUMN!r}")
        self.rows_written = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if _is_parquet(self.path):
            pa = _import_parquet()
            fields = [(c, pa.int64() if c == INDEX_COLUMN else
                       pa.string() if c in TEXT_COLUMNS else pa.float64()) for c in self.columns]
            self._schema = pa.schema(fields)
            self._parquet = pa.parquet.ParquetWriter(str(self.path), self._schema)
            self._file = None
        else:
            self._parquet = None
            self._file = open(self.path, "w", newline="", encoding="utf-8")
            self._csv = csv.writer(self._file)
            self._csv.writerow(self.columns)

    def write(self, batch: Mapping[str, np.ndarray]) -> None:
        """Append one batch (every column, equal lengths) and flush it to disk.

        Parameters
        ----------
        batch : mapping of str to ndarray
            ``{column: values}`` for every column of the file.
        """
        missing = [c for c in self.columns if c not in batch]
        if missing:
            raise ValueError(f"batch lacks the columns {missing}")
        n = len(batch[INDEX_COLUMN])
        if self._parquet is not None:
            pa = _import_parquet()
            table = pa.table({c: list(batch[c]) if c in TEXT_COLUMNS else np.asarray(batch[c])
                              for c in self.columns}, schema=self._schema)
            self._parquet.write_table(table)
        else:
            cols = [batch[c] for c in self.columns]
            self._csv.writerows([_cell(col[i]) for col in cols] for i in range(n))
            self._file.flush()
        self.rows_written += n

    def close(self) -> None:
        """Finish the file."""
        if self._parquet is not None:
            self._parquet.close()
            self._parquet = None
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
        A file of :class:`ResultsWriter`.

    Returns
    -------
    dict
        ``{column: ndarray}``: ``sample`` int64, the text columns as object arrays of str, the
        others float64.
    """
    path = Path(path)
    if _is_parquet(path):
        pa = _import_parquet()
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
