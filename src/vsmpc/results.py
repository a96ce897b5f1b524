"""Metrics of a run and its folder: ``run.npz`` (arrays) and ``summary.json`` (settings, metrics).

Definitions (docs/interpretation.md §9):

- tracking error of robot i: max over the run of ``|r_i − r_i,nominal|`` (nominal closed loop: law (8)
  with a perfect model and no noise), and of ``|r_i − r_i*|`` (the desired path; never small, the law
  has no feed-forward and lags a 0.2 m/s circle by ~0.14 m);
- a run **succeeds** when every robot stays within 0.1 m of its nominal loop and
  max_t p_j/p_max_j < 3 for every target j; it is **strict** when moreover p_j ≤ p_max_j
  throughout. p_j is the logged uncertainty, after the step's correction.
- a run **held** when the real relative error of every target stayed within ``|δ⁻|`` on each axis at
  every step (:func:`held_ratio`): the one verdict computed from the real states, the same for every
  estimator and controller (strict compares each estimator's own variance with its own threshold);
- corrections of target j: the number of steps it was seen, and of separate visits (maximal runs
  of consecutive steps seen).

Both files are written to a temporary folder and renamed into place, so a run folder is either
absent or complete.
"""

from __future__ import annotations

import json
import math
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

from vsmpc.atomic import naming, umask
from vsmpc.errors import InputError
from vsmpc.horizon import report
from vsmpc.marks import mark
from vsmpc.run_folder import is_run_folder, read_summary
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


def _check_log(log: Any) -> None:
    """A :class:`~vsmpc.runlog.RunLog` of at least one step (what metrics and a run folder need), else
    InputError naming ``log``."""
    if not isinstance(log, RunLog):
        raise InputError("log", log, "expected a RunLog (simulate() or ClosedLoop.log())")
    t = log.arrays.get("t") if isinstance(log.arrays, dict) else None
    if not isinstance(t, np.ndarray) or t.ndim != 1 or t.size < 1:
        got = "no array t" if not isinstance(t, np.ndarray) else f"t of shape {t.shape}"
        raise InputError("log", got, "a run log needs at least one step (run the loop first)")


def relative_errors(arrays: dict[str, NDArray[Any]]) -> NDArray[np.float64]:
    """The real relative error of every target at every logged step, (K, N_t, 2) [m].

    Target 0 (the landmark) has the camera's error c − c_m (the landmark is known, so the error of
    its relative position m − c is the camera model's); robot i has
    e_i = (r_i − c) − (r_im − c_m), the real robot seen from the real camera minus its model seen
    from the camera model: what decides whether robot i is in view when the camera flies to its
    model. The states are the logged ones, after each step's correction (:data:`vsmpc.runlog.SCHEMA`).
    """
    cam = np.asarray(arrays["camera"], dtype=float) - np.asarray(arrays["camera_model"], dtype=float)
    robots = np.asarray(arrays["robots"], dtype=float) - np.asarray(arrays["robots_model"], dtype=float)
    return np.concatenate([cam[:, None, :], robots - cam[:, None, :]], axis=1)


def held_ratio(log: RunLog) -> NDArray[np.float64]:
    """Per target (the landmark, then each robot), the largest real relative error over the run in
    units of ``|δ⁻|``: max_k ‖e_j(t_k)‖_∞ / ``|δ⁻|`` (:func:`relative_errors`); the run **held** when every
    entry is ≤ 1.

    The ∞-norm (the largest axis), because δ⁻ bounds each axis: the field of view [s_min, s_max] and
    the selected target's box (21), s_min − δ⁻ ≤ s_jm ≤ s_max + δ⁻, are boxes per axis, and
    (25)–(26) size Nmin_j so that the drift *of one axis* reaches ``|δ⁻|`` at 3σ. An error within ``|δ⁻|``
    on both axes is the premise of the boxes (21): with the model of the target in the selected box,
    the real target is in the field of view (for the paper's δ⁻ = −s_max the box is the image
    centre, and an error of at most s_max per axis keeps the target in view). This is a criterion on
    the real states, so it is the same for every estimator and controller.

    The log holds each step after its correction, so the error of a target at the step it is seen is
    its corrected one: the largest error of a gap between sightings, just before the correction that
    ends it, is one step of drift beyond the last logged value before it and is not in the log.
    With δ⁻ = 0 a target's ratio is infinite unless its error stayed exactly 0.
    """
    err = np.abs(relative_errors(log.arrays)).max(axis=(0, 2))
    d = abs(float(log.scenario.tolerance.delta_minus))
    if d == 0.0:
        return np.where(err > 0.0, np.inf, 0.0)
    return np.asarray(err / d, dtype=np.float64)


def metrics(log: RunLog) -> dict[str, Any]:
    """The metrics of ``summary.json`` for one run (of at least one step)."""
    _check_log(log)
    a = log.arrays
    held = held_ratio(log)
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
        "held": bool(np.all(held <= 1.0)),
        "held_ratio": [float(v) for v in held],
        "tracking_error_nominal": [float(v) for v in err_nominal],
        "tracking_error_desired": [float(v) for v in err_desired],
        "steps_seen": [int(v) for v in a["seen"].sum(axis=0)],
        "visits": [int(v) for v in visits(a["seen"])],
        "max_uncertainty_ratio": [float(v) for v in ratio],
        "solve_time_median": float(np.median(st)),
        "solve_time_p99": float(np.percentile(st, 99)),
        "solve_time_max": float(st.max()),
        "status_counts": faults,
        "steps_solved_by": solved_by(log.solver, status, log.meta.get("retry_solver")),
        "max_violation": float(np.nanmax(a["violation"])) if np.any(np.isfinite(a["violation"])) else None,
        "camera_distance": travel,
        "search_steps": int(np.count_nonzero(a["search"])) if "search" in a else 0,
        "search_phases": int(np.count_nonzero(np.diff(a["search"].astype(np.int8), prepend=0) == 1))
        if "search" in a
        else 0,
        "wall_time": log.wall_time,
    }


def solved_by(solver: str, status: NDArray[Any], retry: str | None = None) -> dict[str, int]:
    """How many steps each solver actually solved: ``solver`` (the chosen backend), the backend a failed
    step was retried on (``retry``, the controller's ``retry_solver`` recorded in the log's ``meta``;
    by default the second exact backend, :data:`vsmpc.plugins.SECOND_EXACT`) on the steps flagged
    RETRIED, and ``fallback`` for the
    steps that flew the previous plan (FALLBACK: no solver gave one). A controller without an MPC
    (``solver`` ``"baseline"``) counts all its steps under its own name. Zero counts are kept, so that a
    sweep's rows all have the same keys."""
    from vsmpc.plugins import SECOND_EXACT

    retried = int(np.count_nonzero(status & Status.RETRIED))
    fallback = int(np.count_nonzero(status & Status.FALLBACK))
    out = {solver: int(status.size) - retried - fallback}
    second = retry if isinstance(retry, str) else SECOND_EXACT.get(solver)
    if second is not None and second != solver:
        out[second] = retried
    out["fallback"] = fallback
    return out


SOLVER_WARNING = 0.10
"""Share of a run's steps past which the chosen solver is said to have kept failing (steps retried on the
second exact backend, or flown on the previous plan): ``vsmpc run`` and ``vsmpc sweep`` warn."""


def solver_warning(m: dict[str, Any], solver: str) -> str | None:
    """The warning for the metrics ``m`` of a run whose chosen ``solver`` kept failing (more than
    :data:`SOLVER_WARNING` of its steps solved by another solver or not at all), else None."""
    by = m.get("steps_solved_by")
    if not isinstance(by, dict) or solver not in by:
        return None
    steps = sum(int(v) for v in by.values())
    others = steps - int(by[solver])
    if steps == 0 or others <= SOLVER_WARNING * steps:
        return None
    parts = ", ".join(f"{name} {n}" for name, n in by.items() if name != solver and n)
    return (
        f"the chosen solver {solver} failed on {others} of {steps} steps ({others / steps:.0%}); "
        f"steps solved by: {parts} (a damaged install or an ill-posed scenario: see the status flags)"
    )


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


PARTIAL = ".vsmpc-partial"
"""Marker file of a run folder being written (it holds the writer's process id)."""


def check_out_dir(out: Path, force: bool) -> None:
    """Refuse ``out`` before any work is done: an existing one without ``force``, and with ``force``
    anything but an empty folder or a run folder (:func:`is_run_folder`), which are all it replaces."""
    if out.is_symlink():
        raise InputError("--out", str(out), "is a symbolic link (give the folder itself)")
    if out.exists() and not out.is_dir():
        from vsmpc.reading import kind_of

        what = "a file" if out.is_file() else kind_of(out.stat().st_mode)
        raise InputError("--out", str(out), f"is {what}, not a folder: give a folder for the run; nothing was touched")
    if out.exists() and not force:
        raise InputError("--out", str(out), "folder exists (use --force to replace it)")
    if out.exists() and not (is_run_folder(out) or not any(out.iterdir())):
        raise InputError(
            "--out",
            str(out),
            "is not a vsmpc run folder: --force replaces only run folders "
            "(run.npz, summary.json, figures) and empty folders; nothing was touched",
        )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def clean_stale(out: Path) -> list[Path]:
    """Remove the temporary folders of runs into ``out`` whose writer died (SIGKILL); returns them."""
    removed = []
    for tmp in out.parent.glob(f".{out.name}.*"):
        marker = tmp / PARTIAL
        try:
            from vsmpc.reading import MARKER_BYTES, read_bytes

            pid = int(read_bytes(marker, str(marker), MARKER_BYTES).strip())
        except (OSError, ValueError):  # not ours (InputError is a ValueError): left alone
            continue
        if not _alive(pid):
            shutil.rmtree(tmp, ignore_errors=True)
            removed.append(tmp)
    return removed


class Staging:
    """The temporary folder of a run being written, created next to ``out`` before the run starts.

    ``open()`` checks ``out`` (:func:`check_out_dir`), creates the parent and the temporary folder
    (so an unwritable place fails before the simulation, not after it) and removes stale ones;
    ``commit()`` renames it into place; ``discard()`` (also on any exception) removes it.
    """

    def __init__(self, out: str | Path, force: bool = False) -> None:
        self.out, self.force = Path(out), force
        self.tmp: Path | None = None
        self.replaces = False
        self.stale: list[Path] = []

    def open(self) -> Path:
        out = self.out
        check_out_dir(out, self.force)
        self.replaces = out.exists()
        out.parent.mkdir(parents=True, exist_ok=True)
        self.stale = clean_stale(out)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
        self.tmp.chmod(0o777 & ~umask())  # mkdtemp makes it 0700; a run folder gets the usual permissions
        (self.tmp / PARTIAL).write_text(str(os.getpid()))
        return self.tmp

    def commit(self) -> Path:
        out, tmp = self.out, self.tmp
        assert tmp is not None, "open() first"
        (tmp / PARTIAL).unlink()
        if out.exists() and not self.replaces:
            raise InputError(
                "--out",
                str(out),
                "appeared while the run was running (another command?); this run's result was not written",
            )
        if self.replaces and out.exists():
            if not (is_run_folder(out) or (out.is_dir() and not any(out.iterdir()))):
                raise InputError(
                    "--out",
                    str(out),
                    "changed while the run was running and is no longer a run folder; nothing was replaced",
                )
            old = out.with_name(f".{out.name}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old)
        else:
            try:
                os.rename(tmp, out)
            except OSError as exc:  # the target appeared between the check and the rename
                if out.exists():
                    raise InputError(
                        "--out", str(out), "appeared while the run was running; this run's result was not written"
                    ) from None
                raise exc
        self.tmp = None
        return out

    def discard(self) -> None:
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None


def write_into(folder: Path, log: RunLog, extra: dict[str, Any] | None = None) -> None:
    """``run.npz`` and ``summary.json`` (strict JSON: no NaN or Infinity) into ``folder``."""
    from vsmpc.npz import save_compressed

    save_compressed(folder / "run.npz", log.arrays)
    doc = summary(log) | (extra or {})
    (folder / "summary.json").write_text(dumps(doc, indent=2) + "\n", encoding="utf-8")


def write_run(
    log: RunLog,
    out: str | Path,
    *,
    force: bool = False,
    extra: dict[str, Any] | None = None,
    also: Callable[[Path], None] | None = None,
    staging: Staging | None = None,
) -> Path:
    """Write ``run.npz`` and ``summary.json`` into ``out`` atomically; returns ``out``.

    ``also(folder)``, if given, writes more files (figures, animation) into the temporary folder
    before it is renamed into place, so they are part of the same atomic step. ``staging``, an
    already opened :class:`Staging` for ``out``, is used instead of opening one here.
    """
    _check_log(log)  # before the folder is touched
    stage = staging if staging is not None else Staging(out, force)
    try:
        tmp = stage.tmp if stage.tmp is not None else stage.open()
        with naming(stage.out, tmp):  # a full disk names the run folder, not the temporary one
            write_into(tmp, log, extra)
            if also is not None:
                also(tmp)
            for f in tmp.iterdir():  # figures and animations carry vsmpc's mark (vsmpc.marks)
                if f.suffix in (".png", ".gif", ".mp4"):
                    mark(f)
        return stage.commit()
    finally:
        stage.discard()


def finite_json(obj: Any) -> Any:
    """``obj`` with every float that is NaN or infinite replaced by None (JSON has no such numbers)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON (``allow_nan=False``) of ``obj`` with non-finite floats as null."""
    return json.dumps(finite_json(obj), allow_nan=False, **kwargs)


def read_arrays(folder: str | Path) -> dict[str, NDArray[Any]]:
    """The arrays of ``run.npz`` in a run folder (InputError if missing, corrupt or oversized), unchecked
    against the run's scenario (:func:`check_run_arrays` does that; :func:`read_run` reads the whole run).
    What :func:`read_run` returned before it returned a :class:`~vsmpc.runlog.RunLog`."""
    from vsmpc.npz import load_checked
    from vsmpc.runlog import schema

    path = Path(folder) / "run.npz"

    def shape_ok(name: str, shape: tuple[int, ...]) -> str | None:
        return None if len(shape) <= 4 else "too many dimensions"

    return load_checked(path, "RUN_DIR", list(schema()), shape_ok, what="run.npz")


SUMMARY_KEYS = ("scenario", "seed", "horizon", "solver", "controller", "steps", "horizon_check", "versions", "metrics")
"""The entries of ``summary.json`` that :func:`summary` writes itself; the others are the log's ``meta``."""


def read_run(folder: str | Path) -> RunLog:
    """The run in a run folder (``run.npz`` and ``summary.json``) as a :class:`~vsmpc.runlog.RunLog`, as
    :func:`vsmpc.simulate` returned it: its scenario, horizon, solver, controller, seed, arrays (checked
    against the scenario by :func:`check_run_arrays`), ``wall_time`` and the other entries of
    ``summary.json`` in ``meta``. InputError naming ``RUN_DIR`` for a missing or corrupt folder.

    ``read_run(folder)["t"]`` still gives an array, as when this returned the dict of arrays
    (:func:`read_arrays`); ``log.to_dataframe()`` and ``log.to_xarray()`` are tables of it (:mod:`vsmpc.frames`).
    """
    from vsmpc.scenario_file import from_dict

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("RUN_DIR", str(folder), "not a folder")
    arrays = read_arrays(folder)
    try:
        doc = read_summary(folder)  # bounded: a regular file of at most SUMMARY_BYTES
        s = from_dict(doc["scenario"], name=str(doc["scenario"].get("name", "scenario")))
        horizon, solver, controller = int(doc["horizon"]), str(doc["solver"]), str(doc.get("controller", "mpc"))
        seed = doc.get("seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
            raise ValueError("seed")
        wall = doc.get("metrics", {}).get("wall_time")
        wall_time = float(wall) if isinstance(wall, (int, float)) and not isinstance(wall, bool) else math.nan
    except InputError:
        raise
    except Exception as exc:
        raise InputError("RUN_DIR", str(folder), f"cannot read summary.json: {exc.__class__.__name__}") from None
    check_run_arrays(arrays, s.n_robots, "RUN_DIR", s)
    meta = {k: v for k, v in doc.items() if k not in SUMMARY_KEYS}
    return RunLog(s, horizon, solver, seed, arrays, wall_time, meta, controller)


def check_run_arrays(arrays: dict[str, NDArray[Any]], n_robots: int, where: str, scenario: Any = None) -> None:
    """Every array a run folder needs, with its dtype, shape and finiteness (InputError naming it);
    with ``scenario``, also the arrays its models add."""
    from vsmpc.models import log_arrays

    if "t" not in arrays or arrays["t"].ndim != 1 or arrays["t"].size < 1:
        raise InputError(f"{where}: run.npz[t]", arrays.get("t", np.empty(0)).shape, "expected (K,) with K >= 1")
    k, nr, nt = arrays["t"].size, n_robots, n_robots + 1
    shapes: dict[str, tuple[tuple[int, ...], str]] = {
        "t": ((k,), "f"),
        "camera": ((k, 2), "f"),
        "camera_model": ((k, 2), "f"),
        "landmark": ((2,), "f"),
        "robots": ((k, nr, 2), "f"),
        "robots_model": ((k, nr, 2), "f"),
        "robots_desired": ((k, nr, 2), "f"),
        "robots_nominal": ((k, nr, 2), "f"),
        "u_camera": ((k, 2), "f"),
        "uncertainty": ((k, nt), "f"),
        "uncertainty_predicted": ((k, nt), "f"),
        "covariance": ((k, nt, 2, 2), "f"),
        "threshold": ((nt,), "f"),
        "n_min": ((nt,), "f"),
        "selected": ((k,), "i"),
        "seen": ((k, nt), "b"),
        "measurement": ((k, nt, 2), "f"),
        "measurement_sigma": ((k,), "f"),
        "solve_time": ((k,), "f"),
        "solver_status": ((k,), "i"),
        "objective": ((k,), "n"),
        "violation": ((k,), "n"),
        "iterations": ((k,), "i"),
        "search": ((k,), "b"),
    }
    positive = ["uncertainty", "threshold"]
    if scenario is not None:
        for extra in log_arrays(scenario):
            shapes[extra.name] = (extra.full_shape(k, nr), "f")
            if extra.positive:
                positive.append(extra.name)
    for name, a in arrays.items():
        if name not in shapes:
            continue
        shape, kind = shapes[name]
        if a.shape != shape:
            raise InputError(f"{where}: run.npz[{name}]", a.shape, f"expected shape {shape}")
        ok = {
            "f": np.issubdtype(a.dtype, np.floating),
            "n": np.issubdtype(a.dtype, np.floating),
            "i": np.issubdtype(a.dtype, np.integer),
            "b": a.dtype == np.bool_,
        }[kind]
        if not ok:
            raise InputError(f"{where}: run.npz[{name}]", str(a.dtype), "wrong type")
        if kind == "f" and not np.all(np.isfinite(a)):
            raise InputError(f"{where}: run.npz[{name}]", "nan/inf", "values must be finite")
    if "selected" in arrays and not np.all((arrays["selected"] >= -1) & (arrays["selected"] < nt)):
        raise InputError(f"{where}: run.npz[selected]", "out of range", f"targets are -1 … {nt - 1}")
    for name in positive:
        if name in arrays and not np.all(arrays[name] > 0):
            what = "variances" if name in ("uncertainty", "threshold") else "values"
            raise InputError(f"{where}: run.npz[{name}]", "<= 0", f"{what} must be > 0")
