"""A fleet run's log, its metrics and its run folder (``run.npz``, ``summary.json``).

Arrays (K steps, N_c cameras, N_r robots, N_l landmarks): ``cameras``, ``cameras_model``, ``u_cameras``
(K, N_c, 2); ``robots``, ``robots_model``, ``robots_desired``, ``robots_nominal`` (K, N_r, 2); ``uncertainty``
(K, N_c + N_r) the fleet's p (each camera's, then each robot's; the filter's robot entry is its least
relative variance over the cameras) and ``threshold`` (N_c + N_r,); ``uncertainty_views``,
``uncertainty_predicted`` (K, N_c, N_r + 1) and ``threshold_views`` (N_c, N_r + 1), each camera's view;
``covariance`` (K, N_c + N_r, 2, 2); ``assigned`` (K, N_c) the target each camera flew to (0 its landmark need,
i robot i) and ``landmark_used`` (K, N_c); ``seen_landmarks`` (K, N_c, N_l), ``seen_robots`` (K, N_c, N_r) and
the measurements; ``solve_time``, ``solver_status``, ``violation``, ``search`` (K, N_c); ``landmarks`` (N_l, 2).

Metrics (docs/interpretation.md §18), as one camera's (:mod:`vsmpc.results`) over the fleet: **success** (every
robot within 0.1 m of its nominal loop, every p below 3 p_max), **strict** (every p ≤ p_max throughout),
**held** (every camera's |c − c_m| and, for every robot, the least over the cameras of
|(r_i − c) − (r_im − c_m)| within |δ⁻| on each axis at every step: from the real states), each camera's path
length, and the **closest approach** between two cameras (their real positions at the same step).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.fleet.scenario import FleetScenario

FLEET_ARRAYS = (
    "t",
    "landmarks",
    "robots_desired",
    "robots_nominal",
    "threshold",
    "threshold_views",
    "cameras",
    "cameras_model",
    "u_cameras",
    "robots",
    "robots_model",
    "uncertainty",
    "uncertainty_views",
    "uncertainty_predicted",
    "covariance",
    "assigned",
    "landmark_used",
    "seen_landmarks",
    "seen_robots",
    "measurement_landmarks",
    "measurement_robots",
    "measurement_sigma",
    "solve_time",
    "solver_status",
    "violation",
    "search",
)
"""The arrays of a fleet run's ``run.npz`` (the module docstring)."""

SUCCESS_DISTANCE = 0.1
DIVERGENCE_RATIO = 3.0


@dataclass
class FleetLog:
    """The arrays of a fleet run and how it was run."""

    fleet: FleetScenario
    horizon: int
    solver: str
    seed: int
    arrays: dict[str, NDArray[Any]]
    wall_time: float = 0.0
    assignment: str = "paper"
    estimator: str = "paper"
    shares: list[list[int]] = field(default_factory=list)


def held_ratios(a: dict[str, NDArray[Any]], delta_minus: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(each camera's largest |c − c_m|_∞ / |δ⁻|, each robot's largest least-over-cameras relative error / |δ⁻|)."""
    cam = a["cameras"] - a["cameras_model"]  # (K, N_c, 2)
    rob = a["robots"] - a["robots_model"]  # (K, N_r, 2)
    d = abs(float(delta_minus))
    cam_err = np.abs(cam).max(axis=(0, 2))
    rob_err = _least_relative(np.ascontiguousarray(cam), np.ascontiguousarray(rob))
    if d == 0.0:
        return np.where(cam_err > 0, np.inf, 0.0), np.where(rob_err > 0, np.inf, 0.0)
    return cam_err / d, rob_err / d


def _least_relative(cam: NDArray[np.float64], rob: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each robot's largest over the steps of its least over the cameras of |(r_i − r_im) − (c − c_m)|_∞ (N_r,):
    compiled where numba is (max, min and |·| are exact: the same numbers as NumPy's reductions)."""
    from vsmpc.compiled import NUMBA_ERROR, least_relative

    if NUMBA_ERROR is None:
        out = np.empty(rob.shape[1])
        least_relative(cam, rob, out)
        return out
    rel = np.abs(rob[:, None, :, :] - cam[:, :, None, :]).max(axis=-1)  # (K, N_c, N_r)
    return np.asarray(rel.min(axis=1).max(axis=0), dtype=np.float64)


def closest_approach(cameras: NDArray[Any]) -> tuple[float, int, int, int]:
    """(least distance [m] between two cameras at the same step, step, camera a, camera b); inf for one camera."""
    _, nc, _ = cameras.shape
    if nc < 2:
        return float("inf"), -1, -1, -1
    iu = np.triu_indices(nc, 1)
    pairs = np.linalg.norm(cameras[:, iu[0]] - cameras[:, iu[1]], axis=-1)  # (K, P): the pairs a < b only
    flat = int(np.argmin(pairs))
    step, p = divmod(flat, pairs.shape[1])
    return float(pairs[step, p]), step, int(iu[0][p]), int(iu[1][p])


def served(a: dict[str, NDArray[Any]]) -> NDArray[np.int64]:
    """Steps each camera saw each robot, (N_c, N_r)."""
    return np.asarray(a["seen_robots"].sum(axis=0), dtype=np.int64)


def fleet_metrics(log: FleetLog) -> dict[str, Any]:
    """The metrics of a fleet run's ``summary.json``."""
    a = log.arrays
    err_nominal = np.linalg.norm(a["robots"] - a["robots_nominal"], axis=-1).max(axis=0)
    ratio = (a["uncertainty"] / a["threshold"]).max(axis=0)
    success = bool(np.all(err_nominal <= SUCCESS_DISTANCE) and np.all(ratio < DIVERGENCE_RATIO))
    strict = bool(success and np.all(ratio <= 1.0))
    cam_held, rob_held = held_ratios(a, log.fleet.tolerance.delta_minus)
    paths = np.linalg.norm(np.diff(a["cameras"], axis=0), axis=-1).sum(axis=0)
    dist, step, ca, cb = closest_approach(a["cameras"])
    nc = log.fleet.n_cameras
    st = a["solve_time"].sum(axis=1)
    return {
        "success": success,
        "strict": strict,
        "held": bool(np.all(cam_held <= 1.0) and np.all(rob_held <= 1.0)),
        "held_ratio_cameras": [float(v) for v in cam_held],
        "held_ratio_robots": [float(v) for v in rob_held],
        "tracking_error_nominal": [float(v) for v in err_nominal],
        "max_uncertainty_ratio_cameras": [float(v) for v in ratio[:nc]],
        "max_uncertainty_ratio_robots": [float(v) for v in ratio[nc:]],
        "camera_distance": [float(v) for v in paths],
        "closest_approach": {"distance": dist, "step": step, "cameras": [ca, cb]},
        "steps_seen_by_camera": served(a).tolist(),
        "landmark_sightings": [int(v) for v in a["seen_landmarks"].any(axis=2).sum(axis=0)],
        "search_steps": [int(v) for v in a["search"].sum(axis=0)],
        "failed_steps": int(np.count_nonzero(a["solver_status"] & 16)),
        "solve_time_median": float(np.median(st)),
        "wall_time": log.wall_time,
    }


def fleet_summary(log: FleetLog) -> dict[str, Any]:
    from vsmpc.fleet.file import to_dict
    from vsmpc.results import versions

    return {
        "scenario": to_dict(log.fleet),
        "fleet": {"cameras": log.fleet.n_cameras, "landmarks": log.fleet.n_landmarks, "shares": log.shares},
        "seed": log.seed,
        "horizon": log.horizon,
        "solver": log.solver,
        "controller": "mpc",
        "assignment": log.assignment,
        "estimator": log.estimator,
        "steps": int(log.arrays["t"].size),
        "versions": versions(),
        "metrics": fleet_metrics(log),
    }


def write_fleet_run(log: FleetLog, out: str | Path, *, force: bool = False, also: Any = None) -> Path:
    """``run.npz`` and ``summary.json`` of a fleet run into ``out``, atomically, by the rules of a run folder
    (:func:`vsmpc.results.write_run`: a folder vsmpc did not write is never replaced)."""
    from vsmpc.atomic import naming
    from vsmpc.marks import mark
    from vsmpc.npz import save_compressed
    from vsmpc.results import Staging, dumps

    stage = Staging(out, force)
    try:
        tmp = stage.open()
        with naming(stage.out, tmp):
            save_compressed(tmp / "run.npz", log.arrays)
            (tmp / "summary.json").write_text(dumps(fleet_summary(log), indent=2) + "\n", encoding="utf-8")
            if also is not None:
                also(tmp)
            for f in tmp.iterdir():
                if f.suffix in (".png", ".gif", ".mp4"):
                    mark(f)
        return stage.commit()
    finally:
        stage.discard()


def read_fleet_run(folder: str | Path) -> FleetLog:
    """A fleet run folder back as a :class:`FleetLog` (its scenario from ``summary.json``)."""
    from vsmpc.errors import InputError
    from vsmpc.fleet.file import from_dict
    from vsmpc.npz import load_checked
    from vsmpc.reading import SUMMARY_BYTES, read_text

    folder = Path(folder)
    doc = json.loads(read_text(folder / "summary.json", "summary.json", SUMMARY_BYTES, what="file"))
    if not isinstance(doc, dict) or "fleet" not in doc:
        raise InputError("run", str(folder), "not a fleet run folder (its summary.json has no 'fleet')")
    fleet = from_dict(doc["scenario"], doc["scenario"].get("name", "scenario"))
    if not isinstance(fleet, FleetScenario):
        raise InputError("run", str(folder), "its scenario is not a fleet")

    def shape_ok(name: str, shape: tuple[int, ...]) -> str | None:
        return None if len(shape) <= 4 else "too many dimensions"

    arrays = load_checked(folder / "run.npz", "RUN_DIR", list(FLEET_ARRAYS), shape_ok, FLEET_ARRAYS, what="run.npz")
    return FleetLog(
        fleet,
        int(doc["horizon"]),
        str(doc["solver"]),
        int(doc["seed"]),
        arrays,
        float(doc["metrics"].get("wall_time", 0.0)),
        str(doc.get("assignment", "paper")),
        str(doc.get("estimator", "paper")),
        [list(s) for s in doc["fleet"].get("shares", [])],
    )


def is_fleet_folder(folder: str | Path) -> bool:
    """True when ``folder`` holds a fleet run's summary.json."""
    p = Path(folder) / "summary.json"
    try:
        return p.is_file() and '"fleet"' in p.read_text(encoding="utf-8")[:2_000_000]
    except OSError:
        return False


def fleet_nees(arrays: dict[str, NDArray[Any]]) -> NDArray[np.float64]:
    """ε(t_k) = eᵀ P⁻¹ e of every state (each camera, then each robot), (K, N_c + N_r): e = real − model, P the
    logged marginal covariance (:func:`vsmpc.consistency.nees` for a fleet; its band is
    :func:`vsmpc.consistency.band`)."""
    err = np.concatenate(
        [arrays["cameras"] - arrays["cameras_model"], arrays["robots"] - arrays["robots_model"]], axis=1
    )
    p = arrays["covariance"]
    a, b, c, d = p[..., 0, 0], p[..., 0, 1], p[..., 1, 0], p[..., 1, 1]
    det = a * d - b * c
    ex, ey = err[..., 0], err[..., 1]
    return np.asarray((d * ex * ex - (b + c) * ex * ey + a * ey * ey) / det, dtype=np.float64)


COMPARED = ("u_cameras", "assigned", "landmark_used", "cameras_model", "robots_model", "uncertainty", "search")
"""The arrays a replay answers again: the agent's, not the world's."""


@dataclass
class FleetReplay:
    """The replayed log and the run it replays."""

    log: FleetLog
    original: FleetLog

    @property
    def arrays(self) -> dict[str, NDArray[Any]]:
        """The agent's replayed arrays (:data:`COMPARED`)."""
        return {n: self.log.arrays[n] for n in COMPARED}

    def differences(self, logged: dict[str, NDArray[Any]] | None = None) -> list[str]:
        """The agent's arrays (:data:`COMPARED`) that differ from the run's (or from ``logged``); empty: the
        same run."""
        theirs = self.original.arrays if logged is None else logged
        return [n for n in COMPARED if n in theirs and not np.array_equal(self.log.arrays[n], theirs[n])]
