"""Atomic file writes: a temporary name in the same folder, fsync, then one rename. A reader (or a command
killed at any moment) sees the previous file or the complete new one, never a half file. The new
file gets the permissions of an ordinary new file (0666 less the umask), not the private 0600 of
:func:`tempfile.mkstemp`. An OS error while writing (a full disk) names the file being written,
not the temporary one (:func:`naming`).

The rule for outputs (no file vsmpc did not write is ever replaced) is :mod:`vsmpc.outputs`; the
mark vsmpc puts into the figures and animations it writes is :mod:`vsmpc.marks`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from vsmpc.errors import InputError
from vsmpc.marks import mark


def umask() -> int:
    """The process's umask (read without changing it for good)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def naming(path: str | Path, *hidden: str | Path) -> Iterator[None]:
    """Re-raise an OSError that names no file (a full disk deep inside a writer) or one of the
    temporary files ``hidden`` as one naming ``path``, the file the user asked for."""
    try:
        yield
    except OSError as exc:
        if isinstance(exc, BrokenPipeError) or exc.errno is None:
            raise
        names = {str(h) for h in hidden}
        if exc.filename is None or str(exc.filename) in names:
            raise OSError(exc.errno, exc.strerror or os.strerror(exc.errno), str(path)) from exc
        raise


def write_with(
    path: str | Path,
    write: Callable[[Path], object],
    *,
    fsync: bool = True,
    replace: bool = True,
    option: str = "--out",
    guard: Callable[[], None] | None = None,
) -> Path:
    """Call ``write(tmp)`` on a temporary file next to ``path``, mark it (:func:`vsmpc.marks.mark`), then rename it
    to ``path``. With ``replace=False`` an existing ``path`` (one that appeared meanwhile) is never
    replaced: InputError naming ``option``. ``guard()``, if given, is called just before the rename
    (it raises to stop it)."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        with naming(path, tmp):
            write(tmp)
            mark(tmp)
            os.chmod(tmp, 0o666 & ~umask())
            if fsync:
                with open(tmp, "rb") as f:
                    os.fsync(f.fileno())
        if guard is not None:
            guard()
        if replace:
            os.replace(tmp, path)
        else:
            _rename_new(tmp, path, option)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _rename_new(tmp: Path, path: Path, option: str) -> None:
    """Rename ``tmp`` to ``path`` only if ``path`` does not exist (a hard link fails if it does)."""
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise InputError(option, str(path), "appeared while it was being written; nothing was replaced") from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK, errno.ENOSYS):
            raise
        if os.path.lexists(path):  # a file system without hard links: check, then rename
            raise InputError(option, str(path), "appeared while it was being written; nothing was replaced") from None
        os.replace(tmp, path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return write_with(path, lambda tmp: tmp.write_bytes(data))


def fsync_dir(path: str | Path) -> None:
    """fsync a folder, so that a rename in it is durable (no-op where folders cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
