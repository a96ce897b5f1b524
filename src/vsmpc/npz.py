"""Reading ``.npz`` files safely: every member's header is checked before anything is loaded.

A noise file or a run folder comes from the user. :func:`load_checked` reads the zip directory and
the ``.npy`` header of each wanted member (dtype and shape, a few hundred bytes). It checks them
against what is expected, and the uncompressed size against the shape, before it loads an
array. So a file that unzips to gigabytes, or holds an array of the wrong shape, is refused after
reading its headers, not after filling the memory. The file itself must be a regular file of at
most :data:`vsmpc.reading.NPZ_BYTES` (a FIFO or ``/dev/zero`` is refused before it is read), and
its zip directory, which :mod:`zipfile` reads whole into Python objects (about 8 times its size),
at most :data:`MAX_MEMBERS` members in :data:`MAX_DIRECTORY_BYTES`.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib import format as npformat
from numpy.typing import NDArray

from vsmpc.errors import InputError

MAX_BYTES = 2 * 2**30
"""Largest uncompressed size of one file's arrays together [bytes] (2 GiB)."""

MAX_MEMBERS = 1024
"""Most members of a ``.npz`` file's zip directory (a run folder's ``run.npz`` holds about 30)."""
MAX_DIRECTORY_BYTES = 2**20
"""Largest zip directory of a ``.npz`` file [bytes] (1 MiB: 1 024 members of long names are 0.2 MiB)."""

ShapeCheck = Callable[[str, tuple[int, ...]], str | None]
"""``(name, shape) -> problem`` (None when the shape is right)."""


def load_checked(
    path: str | Path,
    field: str,
    names: list[str],
    shape_ok: ShapeCheck,
    required: tuple[str, ...] = (),
    what: str = "file",
) -> dict[str, NDArray[Any]]:
    """The arrays ``names`` of the ``.npz`` at ``path`` (those present), each checked before loading.

    Errors are InputError naming ``field[name]`` (or ``field`` for the file itself, called ``what``).
    """
    from vsmpc.reading import NPZ_BYTES, open_regular, read_limit_check

    with open_regular(path, field, what=what) as fobj:  # a regular file (not a FIFO, not /dev/zero)
        read_limit_check(fobj, path, field, NPZ_BYTES, what)
        _check_directory(fobj, path, field, what)
        return _load(fobj, path, field, names, shape_ok, required, what)


def _check_directory(fobj: Any, path: str | Path, field: str, what: str) -> None:
    """InputError if the zip directory of ``fobj`` lists more than :data:`MAX_MEMBERS` members or is
    larger than :data:`MAX_DIRECTORY_BYTES`, read from its end record before :mod:`zipfile` parses
    it (a 2 GiB file of 44 million empty members would otherwise take about 16 GB and minutes). A
    file without an end record is left to :class:`zipfile.ZipFile` (``BadZipFile``)."""
    end_record = getattr(zipfile, "_EndRecData", None)  # zipfile's own reader of the end record
    if end_record is None:  # pragma: no cover - a Python without it: zipfile reads the directory unchecked
        return
    try:
        rec = end_record(fobj)
    except Exception:  # BadZipFile (a zip64 record spanning disks), OSError, struct.error: ZipFile says which
        rec = None
    finally:
        fobj.seek(0)
    if rec is None:
        return
    members = rec[getattr(zipfile, "_ECD_ENTRIES_TOTAL", 4)]
    size = rec[getattr(zipfile, "_ECD_SIZE", 5)]
    if members > MAX_MEMBERS or size > MAX_DIRECTORY_BYTES:
        raise InputError(
            field,
            str(path),
            f"cannot read {what}: its zip directory lists {members} members in {size} bytes "
            f"(at most {MAX_MEMBERS} members in {MAX_DIRECTORY_BYTES // 2**20} MiB)",
        )


def _load(
    fobj: Any,
    path: str | Path,
    field: str,
    names: list[str],
    shape_ok: ShapeCheck,
    required: tuple[str, ...],
    what: str,
) -> dict[str, NDArray[Any]]:
    try:
        with zipfile.ZipFile(fobj) as zf:
            members = {info.filename.removesuffix(".npy"): info for info in zf.infolist()}
            missing = [n for n in required if n not in members]
            if missing:
                raise InputError(f"{field}[{missing[0]}]", str(path), "missing array")
            total = 0
            out: dict[str, NDArray[Any]] = {}
            for name in names:
                info = members.get(name)
                if info is None:
                    continue
                with zf.open(info) as f:
                    version = npformat.read_magic(f)
                    if version == (1, 0):
                        shape, _, dtype = npformat.read_array_header_1_0(f)
                    elif version == (2, 0):
                        shape, _, dtype = npformat.read_array_header_2_0(f)
                    else:
                        raise InputError(f"{field}[{name}]", str(version), "unsupported .npy format version")
                problem = shape_ok(name, tuple(shape))
                if problem is not None:
                    raise InputError(f"{field}[{name}]", tuple(shape), problem)
                if dtype.hasobject:
                    raise InputError(f"{field}[{name}]", str(dtype), "object arrays are not read")
                nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
                total += nbytes
                if total > MAX_BYTES or info.file_size > nbytes + 4096:
                    raise InputError(
                        f"{field}[{name}]",
                        f"{info.file_size} bytes",
                        f"larger than its shape says or than {MAX_BYTES // 2**30} GiB in all",
                    )
                with zf.open(info) as f:
                    out[name] = npformat.read_array(f, allow_pickle=False)
            return out
    except InputError:
        raise
    except Exception as exc:  # zipfile, OSError, ValueError: all mean "not a valid npz"
        raise InputError(field, str(path), f"cannot read {what}: {exc.__class__.__name__}") from None


def save_compressed(path: str | Path, arrays: dict[str, Any]) -> None:
    """``np.savez_compressed(path, allow_pickle=False, **arrays)``, the same format (a deflated zip of
    ``.npy`` members), with the zip file closed on any error: numpy 2.0's own leaves it to the garbage
    collector, which prints an "Exception ignored … Traceback" after a write failed (a full disk, a file
    size limit) beside the one-line error."""
    with zipfile.ZipFile(path, mode="w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for name, value in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as f:
                npformat.write_array(f, np.asanyarray(value), allow_pickle=False)
