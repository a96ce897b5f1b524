"""The sweep folder on disk: settings, the append-only results file, its lock and repair."""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from vsmpc.atomic import fsync_dir, write_bytes
from vsmpc.errors import InputError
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
        raise InputError("--out", str(out), "exists and is not a folder")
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
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))["settings"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError("--out", str(out), f"cannot read {SETTINGS_FILE}: {type(exc).__name__}") from None
        if old == settings:
            return
        if _extends(old, settings):  # the same sweep with more seeds: keep its rows, run the new seeds
            doc = json.loads(path.read_text(encoding="utf-8"))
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


def _row_key(row: dict[str, Any]) -> tuple[str, int]:
    return cell_key(row["cell"]), int(row["seed"])


def load_rows(out: Path, *, repair: bool = True) -> list[dict[str, Any]]:
    """The rows of ``results.jsonl`` (first of each key); a half-written last line is cut off."""
    path = out / RESULTS_FILE
    if not path.exists():
        return []
    data = path.read_bytes()
    cut = data.rfind(b"\n") + 1
    if cut < len(data) and repair:  # a kill during a write: discard the partial line
        os.truncate(path, cut)
    rows, keys = [], set()
    for lineno, line in enumerate(data[:cut].splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            key = _row_key(row)
        except (ValueError, KeyError, TypeError):
            raise InputError(
                f"{path}",
                f"line {lineno}",
                "corrupt row (not the last line: not a partial write); move the folder aside and start again",
            ) from None
        if key not in keys:
            keys.add(key)
            rows.append(row)
    return rows


class _Appender:
    """Appends rows durably: one line each, written to the operating system at once (a killed or
    interrupted sweep keeps every row it reported), and fsynced to the disk at most every
    ``sync_every`` seconds and on close (a machine that loses power loses at most that much, which
    the next invocation runs again). An fsync per row cost 4.3 ms on this machine's disk, more
    than a compiled paper run (7 ms over two workers), and held the sweep's writer back.
    """

    def __init__(self, path: Path, sync_every: float = 0.5) -> None:
        self.f = open(path, "ab")  # closed by close()
        self.sync_every = sync_every
        self.synced = time.monotonic()

    def append(self, row: dict[str, Any]) -> None:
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
    with open(out / ".lock", "a") as f:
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
