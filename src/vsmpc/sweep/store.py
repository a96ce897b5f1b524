"""The sweep folder on disk: settings, the append-only results file, its lock and repair."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import stat
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from vsmpc.atomic import fsync_dir, naming, write_bytes
from vsmpc.errors import InputError
from vsmpc.fleet.sweep import check_metrics, is_fleet_metrics
from vsmpc.reading import RESULTS_BYTES, ROW_BYTES, SETTINGS_BYTES, kind_of, loads_json, open_regular, read_json, why
from vsmpc.results import dumps
from vsmpc.sweep.spec import FORMAT, RESULTS_FILE, SETTINGS_FILE, Sweep, cell_key


def _first_difference(old: dict[str, Any], new: dict[str, Any]) -> str:
    for k in sorted(set(old) | set(new)):
        if old.get(k) != new.get(k):
            return k
    return "?"


def check_folder(out: Path) -> None:
    """Refuse, before anything is written, an ``out`` that is a file or a non-empty non-sweep folder."""
    if out.is_symlink():
        raise InputError("--out", str(out), "is a symbolic link (give the folder itself)")
    if out.exists() and not out.is_dir():
        what = "a file" if out.is_file() else kind_of(out.stat().st_mode)
        raise InputError(
            "--out", str(out), f"is {what}, not a folder: give a folder for the sweep; nothing was touched"
        )
    names = {f.name for f in out.iterdir()} if out.exists() else set()  # one listing: a consistent view
    if SETTINGS_FILE not in names and any(not n.startswith(".") for n in names):
        raise InputError("--out", str(out), f"folder is not empty and has no {SETTINGS_FILE}: not a sweep folder")


def _extends(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """Whether ``new`` is ``old`` with more seeds (every old seed kept, every other setting equal)."""
    rest = {k: v for k, v in old.items() if k != "seeds"}
    return rest == {k: v for k, v in new.items() if k != "seeds"} and set(old["seeds"]) < set(new["seeds"])


def prepare(out: Path, sweep: Sweep) -> None:
    """Create ``sweep.json`` in ``out``, or check that its settings are ``sweep``'s (under the lock)."""
    settings = sweep.settings()
    check_folder(out)
    path = out / SETTINGS_FILE
    if path.exists() or path.is_symlink():
        doc = read_settings(out, "--out")
        old = doc["settings"]
        check_products(out)
        if old == settings:
            return
        if _extends(old, settings):  # the same sweep with more seeds: keep its rows, run the new seeds
            doc["settings"] = settings
            doc.setdefault("extended", []).append(time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
            write_bytes(path, (json.dumps(doc, indent=1) + "\n").encode())
            fsync_dir(out)
            return
        raise InputError(
            "--out",
            str(out),
            f"holds a sweep with different settings ({_first_difference(old, settings)} differ); "
            "run the same command to resume it (more seeds extend it), or use another folder",
        )
    if out.exists() and any(not f.name.startswith(".") for f in out.iterdir()):  # our temporary files are hidden
        raise InputError("--out", str(out), f"folder is not empty and has no {SETTINGS_FILE}: not a sweep folder")
    out.mkdir(parents=True, exist_ok=True)
    from vsmpc.results import versions

    doc = {
        "format": FORMAT,
        "settings": settings,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": versions(),
    }
    write_bytes(path, (json.dumps(doc, indent=1) + "\n").encode())
    fsync_dir(out)


def read_settings(out: Path, option: str) -> dict[str, Any]:
    """The document of ``sweep.json`` in ``out`` (a regular file of at most
    :data:`vsmpc.reading.SETTINGS_BYTES`, nesting at most :data:`vsmpc.reading.MAX_DEPTH` deep, with
    the ``format`` and ``settings`` vsmpc writes); InputError naming ``option`` otherwise."""
    doc = read_json(out / SETTINGS_FILE, option, SETTINGS_BYTES, what=SETTINGS_FILE)
    if not (isinstance(doc, dict) and isinstance(doc.get("settings"), dict) and "format" in doc):
        raise InputError(option, str(out / SETTINGS_FILE), f"not a {SETTINGS_FILE} of vsmpc (no format and settings)")
    if doc["format"] != FORMAT:
        raise InputError(
            option, str(out / SETTINGS_FILE), f"unknown format {doc['format']!r} (this vsmpc reads {FORMAT})"
        )
    return doc


PRODUCTS = ("summary.csv", "summary.parquet", "rates.png", "consistency.csv", "nees.png")
"""The files a sweep folder holds besides its settings and rows, which commands rewrite."""


def check_products(out: Path) -> None:
    """Refuse a sweep folder where a file of :data:`PRODUCTS`, which the sweep or ``consistency``
    rewrites, is not one vsmpc wrote (:func:`vsmpc.outputs.written_by_vsmpc`; a ``summary.parquet`` is
    taken as the sweep's when it is a Parquet file), before anything is run or written."""
    from vsmpc.outputs import written_by_vsmpc
    from vsmpc.reading import read_head

    for name in PRODUCTS:
        f = out / name
        if not (f.exists() or f.is_symlink()):
            continue
        if name.endswith(".parquet"):
            head = read_head(f, 4)
            ours = head == b"PAR1" and not f.is_symlink()
        else:
            ours = f.is_file() and not f.is_symlink() and written_by_vsmpc(f)
        if not ours:
            raise InputError(
                "--out",
                str(f),
                "was not written by vsmpc, and the sweep rewrites it: move it out of the sweep folder; "
                "nothing was touched",
            )


def _row_key(row: dict[str, Any]) -> tuple[str, int]:
    return cell_key(row["cell"]), int(row["seed"])


_METRIC_LISTS = ("tracking_error_nominal", "max_uncertainty_ratio", "visits", "steps_seen")


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_row(row: Any) -> dict[str, Any]:
    """``row`` if it is a row of ``results.jsonl`` as the sweep writes it, else ValueError: a dict
    with ``cell`` (a dict), ``seed`` (an integer >= 0) and ``status`` (``ok`` or ``error``); an
    ``ok`` row has ``metrics`` with ``success``, ``strict`` and the per-target lists the summary reads (a
    fleet's run, the lists of :func:`vsmpc.fleet.sweep.check_metrics`),
    and ``held``, when it has one, a bool (rows written before ``held`` existed have none; the summary
    leaves them out of its count)."""
    if not isinstance(row, dict):
        raise ValueError("not an object")
    if not isinstance(row.get("cell"), dict):
        raise ValueError("no cell")
    seed = row.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError("no seed")
    status = row.get("status")
    if status not in ("ok", "error"):
        raise ValueError("no status")
    if status == "ok":
        m = row.get("metrics")
        if not isinstance(m, dict) or not all(isinstance(m.get(k), bool) for k in ("success", "strict")):
            raise ValueError("no metrics")
        if "held" in m and not isinstance(m["held"], bool):
            raise ValueError("metrics.held")
        if is_fleet_metrics(m):  # a fleet's run (vsmpc.fleet.sweep)
            check_metrics(m)
        else:
            for k in _METRIC_LISTS:
                v = m.get(k)
                if not (isinstance(v, list) and v and all(_number(x) for x in v)):
                    raise ValueError(f"no metrics.{k}")
    if not isinstance(row.get("timing", {}), dict):
        raise ValueError("timing")
    return row


def load_rows(out: Path, *, repair: bool = True, option: str = "--out") -> list[dict[str, Any]]:
    """The rows of ``results.jsonl`` (first of each key); a half-written last line is cut off.

    The file is a regular file of at most :data:`vsmpc.reading.RESULTS_BYTES`, read line by line,
    each line at most :data:`vsmpc.reading.ROW_BYTES`. A line that is not a row (:func:`check_row`:
    not JSON, nested too deep, without ``status``…), other than a partial last one, is a corrupt row;
    a file that is not a regular one or is too large is an InputError naming ``option``.
    """
    path = out / RESULTS_FILE
    if not (path.exists() or path.is_symlink()):
        return []
    rows, keys = [], set()
    field = str(path)

    def corrupt(lineno: int, why: str = "") -> InputError:
        return InputError(
            field,
            f"line {lineno}",
            f"corrupt row{why} (not the last line: not a partial write); move the folder aside and start again",
        )

    with open_regular(path, option, what=RESULTS_FILE) as f:
        size = os.fstat(f.fileno()).st_size
        if size > RESULTS_BYTES:
            raise InputError(
                option,
                f"{path}: {size} bytes",
                f"larger than {RESULTS_BYTES // 2**30} GiB, the limit for {RESULTS_FILE}",
            )
        cut, lineno = 0, 0
        while True:
            try:
                line = f.readline(ROW_BYTES + 1)
            except OSError as exc:  # EIO, e.g. /proc/self/mem: a file that cannot be read, named (exit 2)
                raise InputError(option, str(path), f"cannot read {RESULTS_FILE}: {why(exc)}") from None
            if not line:
                break
            lineno += 1
            if cut + len(line) > RESULTS_BYTES:
                raise InputError(option, f"{path}: line {lineno}", f"grew past {RESULTS_BYTES // 2**30} GiB while read")
            if not line.endswith(b"\n"):
                if len(line) > ROW_BYTES:
                    raise corrupt(lineno, f" (longer than {ROW_BYTES // 2**20} MiB)")
                break  # a kill during a write: the partial last line is discarded
            cut += len(line)
            if not line.strip():
                continue
            try:
                row = check_row(loads_json(line, field))
                key = _row_key(row)
            except (ValueError, KeyError, TypeError):  # InputError (nested too deep) is a ValueError
                raise corrupt(lineno) from None
            if key not in keys:
                keys.add(key)
                rows.append(row)
        end = f.tell()
    if cut < end and repair:
        os.truncate(path, cut)
    return rows


class _Appender:
    """Appends rows durably: one line each, written to the operating system at once (a killed or
    interrupted sweep keeps every row it reported), and fsynced to the disk at most every
    ``sync_every`` seconds and on close (a machine that loses power loses at most that much, which
    the next invocation runs again). An fsync per row cost 4.3 ms on this machine's disk, more
    than a compiled paper run (7 ms over two workers), and held the sweep's writer back.
    """

    def __init__(self, path: Path, sync_every: float = 0.5) -> None:
        self.path = path
        self.f = open(path, "ab")  # closed by close()
        self.sync_every = sync_every
        self.synced = time.monotonic()

    def append(self, row: dict[str, Any]) -> None:
        with naming(self.path):  # a full disk names results.jsonl
            self.f.write(dumps(row, separators=(",", ":")).encode() + b"\n")
            self.f.flush()
            now = time.monotonic()
            if now - self.synced >= self.sync_every:
                os.fsync(self.f.fileno())
                self.synced = now

    def close(self) -> None:
        """fsync and close the file; a second error here (the disk that failed the append) is not raised again."""
        with contextlib.suppress(OSError):
            self.f.flush()
            os.fsync(self.f.fileno())
        with contextlib.suppress(OSError):
            self.f.close()


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One sweep at a time writes to a folder (advisory lock on ``DIR/.lock``)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    lock = out / ".lock"
    try:  # without blocking: a FIFO put in its place would wait for a reader for ever
        fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NONBLOCK | os.O_NOFOLLOW, 0o666)
    except OSError as exc:
        if exc.errno in (errno.ENXIO, errno.ELOOP):
            raise InputError("--out", str(lock), "is not a regular file (a FIFO or a link): remove it") from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise InputError("--out", str(lock), "is not a regular file: remove it")
    with os.fdopen(fd, "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError("--out", str(out), "another sweep is writing to this folder") from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _rewrite(out: Path, rows: list[dict[str, Any]]) -> None:
    write_bytes(out / RESULTS_FILE, b"".join(dumps(row, separators=(",", ":")).encode() + b"\n" for row in rows))
    fsync_dir(out)
