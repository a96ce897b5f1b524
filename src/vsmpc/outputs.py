"""The rule for outputs: no file vsmpc did not write is ever replaced.

Outputs (:func:`write_output`, used by ``plot``, ``animate``, ``compare``, ``consistency`` and
``scenarios --copy``; ``run`` and ``sweep`` apply the same rule to their folders): a path that does
not exist is written (and if one appears meanwhile, it is not replaced); an existing one is

- refused, with one line naming the option and the path and nothing touched, when it is not a
  regular file (a folder, a symbolic link, a FIFO, a device) or is a file vsmpc did not write,
  with or without ``--force``;
- replaced, when vsmpc wrote it, with ``--force``, or without it where the command writes that
  file into a folder of its own by default (``plot RUN_DIR`` draws ``RUN_DIR/figure.png`` again,
  ``consistency`` rewrites ``SWEEP_DIR/consistency.csv``);
- else refused (``exists (use --force to replace it)``).

A file vsmpc wrote (:func:`written_by_vsmpc`) is recognised by its content:

- PNG: a ``tEXt`` chunk ``Software`` whose text starts with ``vsmpc``, before the image data
  (:func:`vsmpc.marks.mark` puts it right after the header of every PNG vsmpc writes, in place of matplotlib's);
- GIF: a comment extension starting with ``vsmpc`` before the first image (after the loop
  extension);
- MP4: a top-level ``free`` box ``written by vsmpc`` at the end of the file;
- the figures and animations of a run folder (:func:`vsmpc.run_folder.is_run_folder`, a folder vsmpc
  wrote as a whole): ``figure.png``, ``top_view.png``, ``vehicles.png``, ``animation.gif``/``.mp4``,
  also those of earlier versions, which carry no mark (but a PNG, GIF or MP4 as their names say);
- CSV: the header line vsmpc writes (``consistency.csv``: ending in the columns
  ``target,runs,mean_nees,band_lo,band_hi,steps_in_band,verdict``; ``summary.csv``: holding the
  columns ``runs,errors,ok,success,success_rate``);
- TOML: the bytes of a packaged scenario, unchanged (what ``scenarios --copy`` writes; a copy the
  user has edited is theirs), or a file whose first line is the comment ``# written by vsmpc
  <version>`` (:func:`vsmpc.marks.toml_mark`: what :meth:`vsmpc.scenario.Scenario.save` writes; a
  user who edits such a file and wants it kept from being replaced deletes that line).

JSON files vsmpc writes are only ever inside its run and sweep folders, which are checked as
folders (:func:`vsmpc.results.check_out_dir`, :func:`vsmpc.sweep.store.check_folder`).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable
from pathlib import Path

from vsmpc.atomic import write_with
from vsmpc.errors import InputError
from vsmpc.marks import gif_is_marked, mp4_box, png_is_marked, toml_is_marked

RUN_PRODUCTS = ("figure.png", "top_view.png", "vehicles.png", "animation.gif", "animation.mp4")
"""The figures and animations a run folder may hold (see :func:`written_by_vsmpc`)."""
CONSISTENCY_HEADER = "target,runs,mean_nees,band_lo,band_hi,steps_in_band,verdict"
SUMMARY_HEADER = "runs,errors,ok,success,success_rate"


def check_output(path: str | Path, option: str, *, force: bool, own: bool = False) -> bool:
    """Whether writing ``path`` replaces a file (True) or makes a new one (False), by the rule of
    this module; InputError naming ``option`` when it may not be written. ``own``: ``path`` is the
    command's default output in a folder of vsmpc's, replaced without ``--force`` when vsmpc wrote it."""
    from vsmpc.reading import kind_of

    p = Path(path)
    if p.is_symlink():
        raise InputError(option, str(p), "is a symbolic link (give the file itself); nothing was touched")
    try:
        st = os.stat(p)
    except OSError:  # absent (or unreachable: the write says why)
        return False
    if stat.S_ISDIR(st.st_mode):
        raise InputError(option, str(p), "is a folder, not a file; nothing was touched")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(option, str(p), f"exists and is {kind_of(st.st_mode)}, not a file; nothing was touched")
    if not written_by_vsmpc(p):
        if force:
            raise InputError(
                option, str(p), "was not written by vsmpc: --force replaces only files vsmpc wrote; nothing was touched"
            )
        raise InputError(option, str(p), "exists and was not written by vsmpc: choose a new file; nothing was touched")
    if not (force or own):
        raise InputError(option, str(p), "exists (use --force to replace it)")
    return True


def write_output(
    path: str | Path, write: Callable[[Path], object], option: str, *, force: bool = False, own: bool = False
) -> Path:
    """Write the output ``path`` by ``write(tmp)``, atomically, by the rule of this module
    (:func:`check_output`, checked again just before the rename)."""
    p = Path(path)
    replaces = check_output(p, option, force=force, own=own)
    if not p.parent.is_dir():
        raise InputError(option, str(p), "its folder does not exist")

    def guard() -> None:  # the file replaced is still one of vsmpc's (it may have gone: then it is new)
        if replaces and os.path.lexists(p) and not (p.is_file() and not p.is_symlink() and written_by_vsmpc(p)):
            raise InputError(option, str(p), "changed while it was being written; nothing was replaced")

    return write_with(p, write, replace=replaces, option=option, guard=guard)


def _tail(path: Path, size: int) -> bytes:
    from vsmpc.reading import open_regular

    try:
        with open_regular(path, "file") as f:
            f.seek(0, os.SEEK_END)
            n = f.tell()
            f.seek(max(0, n - size))
            return f.read(size)
    except (InputError, OSError):
        return b""


def written_by_vsmpc(path: str | Path) -> bool:
    """Whether the existing regular file ``path`` is one vsmpc wrote (the rules in this module's docstring)."""
    from vsmpc.reading import HEAD_BYTES, read_head

    p = Path(path)
    head = read_head(p, HEAD_BYTES)
    if head is None:
        return False
    png, gif, mp4 = head.startswith(b"\x89PNG\r\n\x1a\n"), head[:6] in (b"GIF87a", b"GIF89a"), head[4:8] == b"ftyp"
    is_image = {".png": png, ".gif": gif, ".mp4": mp4}.get(p.suffix, False)  # a text file named figure.png is not
    if p.name in RUN_PRODUCTS and is_image and _in_run_folder(p):
        return True
    if png:
        return png_is_marked(head)
    if gif:
        return gif_is_marked(head)
    if mp4:
        return _tail(p, len(mp4_box())) == mp4_box()
    suffix = p.suffix.lower()
    if suffix == ".csv":
        first = head.split(b"\n", 1)[0].decode("utf-8", "replace")
        return first.endswith(CONSISTENCY_HEADER) or f",{SUMMARY_HEADER}," in f",{first},"
    if suffix == ".toml":
        return toml_is_marked(head) or _is_packaged_copy(p, head)
    return False


def _in_run_folder(p: Path) -> bool:
    from vsmpc.run_folder import is_run_folder

    return is_run_folder(p.parent)


PACKAGED = Path(__file__).parent / "scenarios"
"""The packaged scenarios (:data:`vsmpc.scenario_file.PACKAGED`, named here so that this rule needs
nothing above it)."""


def _is_packaged_copy(p: Path, head: bytes) -> bool:
    if len(head) >= 65536:
        return False
    try:
        return any(head == f.read_bytes() for f in [*PACKAGED.glob("*.toml"), *PACKAGED.glob("fleets/*.toml")])
    except OSError:
        return False
