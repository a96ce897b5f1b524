"""Metrics of a run and its folder: ``run.npz`` (arrays) and ``summary.json`` (settings, metrics).

Definitions (docs/interpretation.md §9):
- tracking error of robot i: max over the run of |r_i − r_i,nominal| (nominal closed loop: law (8)
  with a perfect model and no noise), and of |r_i − r_i*| (the desired path; never small, the law
  has no feed-forward and lags a 0.2 m/s circle by ~0.14 m);
- a run **succeeds** when every robot stays within 0.1 m of its nominal loop and
  max_t p_j/p_max_j < 3 for every target j; it is **strict** when moreover p_j ≤ p_max_j
  throughout. p_j is the logged uncertainty, after the step's correction.
- corrections of target j: the number of steps it was seen, and of separate visits (maximal runs
  of consecutive steps seen).

Both files are written to a temporary folder and renamed into place, so a run folder is either
absent or complete.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.atomic import umask
from vsmpc.errors import InputError
from vsmpc.horizon import report
from vsmpc.runlog import RunLog, Status
from vsmpc.scenario_file import to_dict

SUCCESS_DISTANCE = 0.1
"""Largest distance [m] from the nominal closed loop for a successful run."""
DIVERGENCE_RATIO = 3.0
"""A run whose p_j/p_max_j reaches this ratio has lost target j."""


def visit_start_mask(seen: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """True where a visit starts: seen at step k and not at k − 1 (any shape, steps on axis 0)."""
    s = np.asarray(seen, dtype=bool)
    prev = np.zeros_like(s)
    prev[1:] = s[:-1]
    return s & ~prev


def visits(seen: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Number of maximal runs of consecutive True per column of ``seen`` (K, J)."""
    return np.asarray(visit_start_mask(seen).sum(axis=0), dtype=np.int64)


def metrics(log: RunLog) -> dict[str, Any]:
    """The metrics of ``summary.json`` for one run."""
    a = log.arrays
    err_nominal = np.linalg.norm(a["robots"] - a["robots_nominal"], axis=-1).max(axis=0)
    err_desired = np.linalg.norm(a["robots"] - a["robots_desired"], axis=-1).max(axis=0)
    ratio = (a["uncertainty"] / a["threshold"]).max(axis=0)
    success = bool(np.all(err_nominal <= SUCCESS_DISTANCE) and np.all(ratio < DIVERGENCE_RATIO))
    strict = bool(success and np.all(ratio <= 1.0))
    st = a["solve_time"]
    status = a["solver_status"]
    faults = {f.name: int(np.count_nonzero(status & f.value)) for f in Status if f.value and f.name}
    travel = float(np.linalg.norm(np.diff(a["camera"], axis=0), axis=1).sum())
    return {
        "success": success,
        "strict": strict,
        "tracking_error_nominal": [float(v) for v in err_nominal],
        "tracking_error_desired": [float(v) for v in err_desired],
        "steps_seen": [int(v) for v in a["seen"].sum(axis=0)],
        "visits": [int(v) for v in visits(a["seen"])],
        "max_uncertainty_ratio": [float(v) for v in ratio],
        "solve_time_median": float(np.median(st)),
        "solve_time_p99": float(np.percentile(st, 99)),
        "solve_time_max": float(st.max()),
        "status_counts": faults,
        "max_violation": float(np.nanmax(a["violation"])) if np.any(np.isfinite(a["violation"])) else None,
        "camera_distance": travel,
        "wall_time": log.wall_time,
    }


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("vsmpc", "numpy", "scipy", "numba", "nlopt", "daqp", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def summary(log: RunLog) -> dict[str, Any]:
    rep = report(log.scenario.with_(horizon=log.horizon))
    return {
        "scenario": to_dict(log.scenario),
        "seed": log.seed,
        "horizon": log.horizon,
        "solver": log.solver,
        "controller": log.controller,
        "steps": int(log.arrays["t"].size),
        "horizon_check": {
            "n_min": list(rep.n_min),
            "p_max": list(rep.p_max),
            "d_max": rep.d_max,
            "n_from_27": rep.n_auto,
            "printed_28_holds": rep.printed_check,
            "corrected_28_holds": rep.corrected_check,
        },
        "versions": versions(),
        "metrics": metrics(log),
        **log.meta,
    }


def check_out_dir(out: Path, force: bool) -> None:
    """Refuse an existing ``out`` without ``force`` (before any work is done)."""
    if out.exists() and not force:
        raise InputError("--out", str(out), "folder exists (use --force to replace it)")
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "exists and is not a folder")


def write_run(
    log: RunLog,
    out: str | Path,
    *,
    force: bool = False,
    extra: dict[str, Any] | None = None,
    also: Callable[[Path], None] | None = None,
) -> Path:
    """Write ``run.npz`` and ``summary.json`` into ``out`` atomically; returns ``out``.

    ``also(folder)``, if given, writes more files (figures, animation) into the temporary folder
    before it is renamed into place, so they are part of the same atomic step.
    """
    out = Path(out)
    check_out_dir(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    tmp.chmod(0o777 & ~umask())  # mkdtemp makes it 0700; a run folder gets the usual permissions
    try:
        np.savez_compressed(tmp / "run.npz", allow_pickle=False, **log.arrays)
        doc = summary(log) | (extra or {})
        (tmp / "summary.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        if also is not None:
            also(tmp)
        if out.exists():
            old = out.with_name(f".{out.name}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old)
        else:
            os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return out


def read_run(folder: str | Path) -> dict[str, NDArray[Any]]:
    """Arrays of ``run.npz`` in a run folder (InputError if missing or corrupt)."""
    path = Path(folder) / "run.npz"
    try:
        with np.load(path, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    except Exception as exc:
        raise InputError("RUN_DIR", str(folder), f"cannot read run.npz: {exc.__class__.__name__}") from None
