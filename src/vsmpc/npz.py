"""Reading ``.npz`` files safely: every member's header is checked before anything is loaded.

A noise file or a run folder comes from the user. :func:`load_checked` reads the zip directory and
the ``.npy`` header of each wanted member (dtype and shape, a few hundred bytes). It checks them
against what is expected, and the uncompressed size against the shape, before it loads an
array. So a file that unzips to gigabytes, or holds an array of the wrong shape, is refused after
reading its headers, not after filling the memory.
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
    try:
        with zipfile.ZipFile(path) as zf:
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
