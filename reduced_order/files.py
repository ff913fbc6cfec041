"""Writing files into an output folder without following planted links.

Two ways a file reaches its folder:

* **Whole** (:func:`write_whole`, :func:`write_text`, :func:`write_bytes`,
  :func:`write_whole_path`): the content goes to a fresh temporary name in the destination
  folder, created exclusively (``O_CREAT | O_EXCL | O_NOFOLLOW``: an existing name, a symbolic
  link included, is never opened; another random name is drawn), and is then renamed into place
  with :func:`os.replace`. A symbolic link at the final name is replaced by the new file, never
  written through; an interrupted write (an exception, Ctrl-C) removes its temporary file and
  leaves the previous file as it was.
* **Streamed** (:func:`open_stream`): the file is opened at its final name without following a
  link (``O_NOFOLLOW``); a symbolic link there is refused with a :class:`ValueError` naming the
  path, and so is a regular file with other hard links (truncating it would change them too).

Standard library only, so every layer of the project can use it.

>>> import tempfile
>>> from pathlib import Path
>>> tmp = tempfile.TemporaryDirectory()
>>> folder = Path(tmp.name)
>>> (folder / "b.txt").symlink_to(folder / "a.txt")
>>> write_text(folder / "b.txt", "hello").read_text(), (folder / "b.txt").is_symlink()
('hello', False)
>>> (folder / "c.txt").symlink_to(folder / "b.txt")
>>> open_stream(folder / "c.txt")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
ValueError: refusing to write through the symbolic link .../c.txt
>>> tmp.cleanup()
"""

from __future__ import annotations

import errno
import io
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["LINK_REFUSED", "temporary_name", "refuse_symlink", "write_whole", "write_text",
           "write_bytes", "write_whole_path", "open_stream"]

#: the message of a refused symbolic link (``{path}``: the path as given)
LINK_REFUSED = "refusing to write through the symbolic link {path}"

#: flags of a new temporary file: never an existing name, never through a link
_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_O_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_O_BINARY = getattr(os, "O_BINARY", 0)
_O_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_TEMP_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW | _O_CLOEXEC | _O_BINARY
#: the permissions asked for a new file (the umask applies, as for :func:`open`)
_FILE_MODE = 0o666
#: attempts at a fresh temporary name before giving up
_ATTEMPTS = 100
#: longest part of the final name kept in a temporary name [characters]
_NAME_KEPT = 200


def _token() -> str:
    """A random component of a temporary name."""
    return secrets.token_hex(8)


def temporary_name(path: str | os.PathLike, token: str) -> Path:
    """The temporary name of a whole write of ``path``: hidden, in the same folder.

    Parameters
    ----------
    path : str or PathLike
        The final file.
    token : str
        The random component.

    Returns
    -------
    Path
        ``FOLDER/.NAME.TOKEN.tmp``.
    """
    p = Path(path)
    return p.with_name(f".{p.name[:_NAME_KEPT]}.{token}.tmp")


def refuse_symlink(path: str | os.PathLike) -> Path:
    """``path`` as a :class:`~pathlib.Path` if it is not a symbolic link.

    Parameters
    ----------
    path : str or PathLike
        A file or folder that is about to be written.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        ``path`` is a symbolic link (dangling or not).
    """
    p = Path(path)
    if p.is_symlink():
        raise ValueError(LINK_REFUSED.format(path=os.fspath(path)))
    return p


def _create_temporary(path: Path) -> tuple[int, Path]:
    """A new temporary file for ``path``: its descriptor and name (see the module docstring)."""
    for _ in range(_ATTEMPTS):
        tmp = temporary_name(path, _token())
        try:
            return os.open(tmp, _TEMP_FLAGS, _FILE_MODE), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, f"no free temporary name for {path} after "
                                        f"{_ATTEMPTS} attempts", os.fspath(path))


def _discard(tmp: Path) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def write_whole(path: str | os.PathLike, write: Callable[[IO[Any]], Any], *,
                text: bool = False, encoding: str = "utf-8", newline: str | None = None,
                fsync: bool = False) -> Path:
    """Create or replace ``path`` with what ``write(f)`` writes to a temporary file.

    The temporary file is new, in ``path``'s folder (created if missing), opened without
    following links; on success it is renamed over ``path`` (a symbolic link there is replaced,
    not followed). If ``write`` raises (``KeyboardInterrupt`` included) the temporary file is
    removed and ``path`` is left as it was.

    Parameters
    ----------
    path : str or PathLike
        The file to create or replace.
    write : callable
        ``write(f)`` writes the whole content to the open file object ``f``: binary (seekable,
        write-only; e.g. for :meth:`matplotlib.figure.Figure.savefig` or
        :class:`zipfile.ZipFile`), or text with ``text=True``. Its return value is ignored.
    text : bool
        Hand ``write`` a text file object.
    encoding : str
        Encoding of a text file object.
    newline : str or None
        As :func:`open`'s ``newline`` for a text file object (``""`` for :mod:`csv`).
    fsync : bool
        Force the content to disk before the rename (survives a power cut, not only a killed
        process).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OSError
        The folder cannot be created or written, or ``path`` is a folder.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary(final)
    try:
        with os.fdopen(fd, "wb") as raw:
            if text:
                with io.TextIOWrapper(raw, encoding=encoding, newline=newline) as f:
                    write(f)
                    f.flush()
                    if fsync:
                        os.fsync(f.fileno())
            else:
                write(raw)
                raw.flush()
                if fsync:
                    os.fsync(raw.fileno())
        os.replace(tmp, final)
    except BaseException:
        _discard(tmp)
        raise
    return final


def write_text(path: str | os.PathLike, text: str, *, encoding: str = "utf-8",
               newline: str | None = None) -> Path:
    """Create or replace ``path`` with ``text``, whole (:func:`write_whole`).

    Parameters
    ----------
    path : str or PathLike
        The file.
    text : str
        Its content.
    encoding : str
        Its encoding.
    newline : str or None
        As :func:`open`'s ``newline``.

    Returns
    -------
    Path
        ``path``.
    """
    return write_whole(path, lambda f: f.write(text), text=True, encoding=encoding,
                       newline=newline)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Create or replace ``path`` with ``data``, whole (:func:`write_whole`).

    Parameters
    ----------
    path : str or PathLike
        The file.
    data : bytes
        Its content.

    Returns
    -------
    Path
        ``path``.
    """
    return write_whole(path, lambda f: f.write(data))


def write_whole_path(path: str | os.PathLike, write: Callable[[Path], Any]) -> Path:
    """Create or replace ``path`` with the file ``write(tmp)`` creates at the path ``tmp``.

    For writers that take a path, not a file object. ``tmp`` has ``path``'s name, inside a new
    private folder (created exclusively, readable by its owner only) in ``path``'s folder, so
    nothing can be planted there; on success ``tmp`` is renamed over ``path`` (a symbolic link
    there is replaced, not followed) and the private folder removed. If ``write`` raises
    (``KeyboardInterrupt`` included) the private folder is removed and ``path`` is left as it
    was.

    Parameters
    ----------
    path : str or PathLike
        The file to create or replace.
    write : callable
        ``write(tmp)`` writes the whole content to the new file ``tmp`` (a :class:`Path`).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OSError
        The folder cannot be created or written, ``write`` did not create ``tmp``, or ``path``
        is a folder.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    private = Path(tempfile.mkdtemp(prefix=f".{final.name[:_NAME_KEPT]}.", suffix=".tmp",
                                    dir=final.parent))
    try:
        tmp = private / final.name
        write(tmp)
        if not stat.S_ISREG(os.lstat(tmp).st_mode):
            raise OSError(errno.EINVAL, f"the writer of {final} did not create a regular file",
                          os.fspath(tmp))
        os.replace(tmp, final)
    finally:
        shutil.rmtree(private, ignore_errors=True)
    return final


def open_stream(path: str | os.PathLike, *, text: bool = True, encoding: str = "utf-8",
                newline: str | None = None) -> IO[Any]:
    """Open ``path`` for writing from its start, at its final name, without following a link.

    For a file written piece by piece as the pieces arrive (each flushed, so a killed process
    leaves the finished pieces). The folder is created if missing; an existing regular file is
    truncated.

    Parameters
    ----------
    path : str or PathLike
        The file.
    text : bool
        A text file object (else binary, unbuffered).
    encoding : str
        Encoding of a text file object.
    newline : str or None
        As :func:`open`'s ``newline`` (``""`` for :mod:`csv`).

    Returns
    -------
    file object
        Open for writing; the caller closes it.

    Raises
    ------
    ValueError
        ``path`` is a symbolic link, or a regular file with other hard links.
    OSError
        The folder cannot be created or written, or ``path`` is a folder.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    flags = os.O_WRONLY | os.O_CREAT | _O_NOFOLLOW | _O_CLOEXEC | _O_BINARY | _O_NONBLOCK
    if not _O_NOFOLLOW:  # no such flag on this platform: the check alone
        refuse_symlink(path)
    try:
        fd = os.open(final, flags, _FILE_MODE)
    except OSError as exc:
        if final.is_symlink():
            raise ValueError(LINK_REFUSED.format(path=os.fspath(path))) from None
        raise exc
    try:
        info = os.fstat(fd)
        if stat.S_ISREG(info.st_mode):
            if info.st_nlink > 1:
                raise ValueError(f"refusing to truncate {os.fspath(path)}: it has "
                                 f"{info.st_nlink - 1} other hard link(s)")
            os.ftruncate(fd, 0)
        if _O_NONBLOCK:
            os.set_blocking(fd, True)
        if text:
            return open(fd, "w", encoding=encoding, newline=newline, closefd=True)
        return open(fd, "wb", buffering=0, closefd=True)
    except BaseException:
        os.close(fd)
        raise
