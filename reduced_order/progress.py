"""A plain-text progress bar for long runs (no dependency).

On a terminal the bar is redrawn in place (``\\r``) at most once per percent; on a pipe or a log
file, where ``\\r`` would pile up, one line is written at the start, at every tenth of the run
and at the end.

>>> import io
>>> log = io.StringIO()
>>> bar = ProgressBar(4, "study", stream=log, width=4)
>>> for done in range(5):
...     bar.update(done, f"{done}/4")
>>> print(log.getvalue(), end="")
study [....] 0/4
study [#...] 1/4
study [##..] 2/4
study [###.] 3/4
study [####] 4/4
"""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """A progress bar ``LABEL [###.....] TEXT`` on a text stream.

    Parameters
    ----------
    total : int
        Number of units of work (steps, samples).
    label : str
        Text before the bar.
    stream : file, optional
        Where to write (default: stderr); a stream whose ``isatty()`` is true is redrawn in
        place, any other gets whole lines.
    width : int
        Bar width [characters].
    """

    def __init__(self, total: int, label: str = "", stream: TextIO | None = None,
                 width: int = 30) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self._last: int | None = None  # the last percent (terminal) or tenth (lines) written
        self._finished = False

    def update(self, done: int, text: str = "") -> None:
        """Show that ``done`` of ``total`` units are done, with ``text`` after the bar.

        Parameters
        ----------
        done : int
            Units done, 0 to ``total``.
        text : str
            What follows the bar (counts, rates, times).
        """
        frac = min(max(done, 0) / self.total, 1.0)
        finished = done >= self.total
        mark = int(100 * frac) if self.tty else int(10 * frac)
        if self._finished or (mark == self._last and not finished):
            return
        self._last, self._finished = mark, finished
        n = int(self.width * frac)
        line = f"{self.label} [{'#' * n}{'.' * (self.width - n)}] {text}".rstrip()
        if self.tty:
            self.stream.write("\r" + line + ("\n" if finished else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
