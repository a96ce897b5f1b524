"""Bounded reading: every file vsmpc reads is a regular file, read up to a size limit of its kind.

A user can give any path where vsmpc expects a scenario, a noise file or a run or sweep folder's
files: ``/dev/zero`` or ``/dev/urandom`` (endless bytes), a FIFO (whose ``open`` waits for a writer
for ever), a folder, a socket, a file of many gigabytes. :func:`open_regular` refuses all but a
regular file before reading a byte: it checks the path with ``stat``, opens it without blocking
(``O_NONBLOCK``: a FIFO swapped in after the check opens at once instead of hanging) and checks the
opened file again with ``fstat``. :func:`read_bytes` then reads at most its kind's limit, checked
on the file's size first and again on the bytes read (a file that grows while it is read, or a
``/proc`` file whose size says 0). Each refusal is one :class:`~vsmpc.errors.InputError` naming
the option or file and the reason.

Parsed documents (TOML, JSON) are checked for their nesting (:func:`check_depth`): no file vsmpc
writes nests more than a few levels, and a deeper one would otherwise end, somewhere later, in a
``RecursionError``.

The limits, one per kind of file, are generous (tens to hundreds of times the largest file vsmpc
writes of that kind) but finite.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import IO, Any

from vsmpc.errors import InputError

MiB = 2**20
GiB = 2**30

SCENARIO_BYTES = 8 * MiB
"""Largest scenario TOML file: the paper's is 5 KB; 200 robots on waypoint paths of 1 000 points
each are about 5 MiB."""
SUMMARY_BYTES = 32 * MiB
"""Largest ``summary.json`` of a run folder (the scenario's tables, as JSON, and the metrics)."""
SETTINGS_BYTES = 64 * MiB
"""Largest ``sweep.json``: the scenario, every parameter value and up to 10⁶ seeds (≈ 8 MB)."""
ROW_BYTES = 1 * MiB
"""Longest line of ``results.jsonl`` (one run's row: ~1.5 KB for the paper, ~30 KB for 200 robots)."""
RESULTS_BYTES = 4 * GiB
"""Largest ``results.jsonl``: a sweep's most runs (:data:`vsmpc.sweep.spec.MAX_RUNS`, 10⁶) at 4 KiB a
row on average, which is also about what the sweep holds in memory."""
NPZ_BYTES = 2 * GiB + 64 * MiB
"""Largest ``.npz`` file (noise, ``run.npz``): :data:`vsmpc.npz.MAX_BYTES` of arrays, stored, and
the zip's own records."""
MARKER_BYTES = 64
"""Largest marker file of a run being written (it holds a process id)."""
HEAD_BYTES = 64 * 1024
"""What is read of an existing output to recognise a file vsmpc wrote (:mod:`vsmpc.outputs`)."""

MAX_DEPTH = 32
"""Deepest nesting of tables and arrays in a document vsmpc reads (a scenario nests 6 deep, a
``sweep.json`` 8)."""


def _size(n: int) -> str:
    if n >= GiB and n % GiB == 0:
        return f"{n // GiB} GiB"
    if n >= MiB:
        return f"{n / MiB:g} MiB"
    return f"{n} bytes"


def kind_of(mode: int) -> str:
    """What a file of ``st_mode`` is, in words (``a FIFO``, ``a character device``, ``a folder``…)."""
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def why(exc: BaseException) -> str:
    """An exception in words for an error line: its class (``FileNotFoundError``), and for a bare
    ``OSError``, which says nothing by its name, its message (``OSError (Input/output error)``)."""
    name = exc.__class__.__name__
    if type(exc) is OSError and exc.strerror:
        return f"{name} ({exc.strerror})"
    return name


def _not_regular(field: str, path: Path, mode: int) -> InputError:
    return InputError(field, str(path), f"is {kind_of(mode)}, not a regular file")


def _too_large(field: str, path: Path, limit: int, what: str) -> InputError:
    return InputError(field, str(path), f"larger than {_size(limit)}, the limit for a {what}")


def open_regular(path: str | Path, field: str, *, what: str = "file") -> IO[bytes]:
    """``path`` opened for reading in binary, once it is known to be a regular file (InputError
    naming ``field`` otherwise, or when it cannot be read: ``cannot read {what}: FileNotFoundError``)."""
    p = Path(path)
    try:
        st = os.stat(p)
        if not stat.S_ISREG(st.st_mode):
            raise _not_regular(field, p, st.st_mode)
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
        fd = os.open(p, flags)
    except InputError:
        raise
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise InputError(field, str(p), f"cannot read {what}: {why(exc)}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # swapped between the check and the open
            raise _not_regular(field, p, st.st_mode)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: str | Path, field: str, limit: int, *, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them (InputError naming ``field``
    for anything else: not a regular file, too large, unreadable)."""
    p = Path(path)
    with open_regular(p, field, what=what) as f:
        try:
            if os.fstat(f.fileno()).st_size > limit:
                raise _too_large(field, p, limit, what)
            data = f.read(limit + 1)
        except InputError:
            raise
        except OSError as exc:  # e.g. EISDIR, EIO
            raise InputError(field, str(p), f"cannot read {what}: {why(exc)}") from None
    if len(data) > limit:
        raise _too_large(field, p, limit, what)
    return data


def read_text(path: str | Path, field: str, limit: int, *, what: str = "file") -> str:
    """The UTF-8 text of ``path`` (see :func:`read_bytes`); a byte-order mark at its start is dropped."""
    data = read_bytes(path, field, limit, what=what)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(field, str(path), f"cannot read {what}: UnicodeDecodeError (not UTF-8 text)") from None


def check_depth(value: Any, field: str, limit: int = MAX_DEPTH) -> None:
    """InputError naming ``field`` if ``value`` nests dicts and lists more than ``limit`` deep
    (iterative: any depth is checked without recursion)."""
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            children: Any = node.values()
        elif isinstance(node, (list, tuple)):
            children = node
        else:
            continue
        if depth > limit:
            raise InputError(field, None, f"nested more than {limit} levels deep")
        stack.extend((child, depth + 1) for child in children)


def loads_json(text: str | bytes, field: str, limit_depth: int = MAX_DEPTH) -> Any:
    """A JSON document (``ValueError`` if it is not one, InputError naming ``field`` if it nests
    more than ``limit_depth`` deep)."""
    try:
        doc = json.loads(text)
    except RecursionError:
        raise InputError(field, None, f"nested more than {limit_depth} levels deep") from None
    check_depth(doc, field, limit_depth)
    return doc


def read_json(path: str | Path, field: str, limit: int, *, what: str = "file") -> Any:
    """The JSON document of ``path``, read by :func:`read_text` and checked by :func:`loads_json`;
    malformed JSON is an InputError ``cannot read {what}: JSONDecodeError``."""
    text = read_text(path, field, limit, what=what)
    try:
        return loads_json(text, field)
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise InputError(field, str(path), f"{what}: {exc.problem}") from None
        raise InputError(field, str(path), f"cannot read {what}: {exc.__class__.__name__}") from None


def read_head(path: str | Path, size: int = HEAD_BYTES) -> bytes | None:
    """The first ``size`` bytes of a regular file, or None if it is not one or cannot be read (to
    recognise a file, never to fail on it)."""
    try:
        with open_regular(path, "file") as f:
            return f.read(size)
    except (InputError, OSError):
        return None


def read_limit_check(f: IO[bytes], path: str | Path, field: str, limit: int, what: str = "file") -> None:
    """InputError naming ``field`` if the open regular file ``f`` is larger than ``limit`` bytes
    (for readers that seek in a file rather than read it whole, such as a zip's)."""
    if os.fstat(f.fileno()).st_size > limit:
        raise _too_large(field, Path(path), limit, what)
