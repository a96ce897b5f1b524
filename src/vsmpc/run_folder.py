"""A run folder as vsmpc writes it, recognised and read back without the rest of the results module.

Below :mod:`vsmpc.outputs` (which asks whether a figure belongs to a run folder) and
:mod:`vsmpc.results` (which writes the folders and re-exports these names).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

RUN_SUFFIXES = (".npz", ".json", ".png", ".gif", ".mp4")
"""What a run folder holds: run.npz, summary.json, figures and animations."""
SUMMARY_FILE = "summary.json"


def read_summary(folder: str | Path, field: str = "RUN_DIR") -> Any:
    """The document of ``summary.json`` in a run folder: a regular file of at most
    :data:`vsmpc.reading.SUMMARY_BYTES`, strict JSON nesting at most :data:`vsmpc.reading.MAX_DEPTH`
    deep (InputError naming ``field`` otherwise: ``cannot read summary.json: …``)."""
    from vsmpc.reading import SUMMARY_BYTES, read_json

    return read_json(Path(folder) / SUMMARY_FILE, field, SUMMARY_BYTES, what=SUMMARY_FILE)


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` is a folder vsmpc wrote for a run: run.npz and a summary.json of ours, and
    only files with the suffixes of :data:`RUN_SUFFIXES` (no sub-folder, no other file)."""
    if path.is_symlink() or not path.is_dir():
        return False
    try:
        entries = list(path.iterdir())
        doc = read_summary(path)
    except (OSError, ValueError):  # InputError is a ValueError
        return False
    if not (isinstance(doc, dict) and {"scenario", "metrics"} <= set(doc) and (path / "run.npz").is_file()):
        return False
    return all(e.is_file() and not e.is_symlink() and e.suffix in RUN_SUFFIXES for e in entries)
