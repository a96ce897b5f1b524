"""Monte Carlo sweeps of a fleet (:mod:`vsmpc.sweep` on a :class:`~vsmpc.fleet.scenario.FleetScenario`).

``vsmpc sweep FLEET_FILE`` and :func:`vsmpc.sweep.run_sweep` take a fleet as they take one camera's scenario:
cells over ``--horizon`` (``auto``: :func:`~vsmpc.fleet.scenario.fleet_horizon`), ``--solver`` (``dp`` or ``qp``,
each camera's MPC) and ``--set`` on the fleet file's TOML fields (``controller.selection`` is the fleet's
assignment: paper, lookahead, round-robin, greedy; ``estimator.kind`` paper or kalman; ``cameras.1.sigma``;
``cameras.0.sensor.sigma``; ``landmarks.0.position.0``), each cell run with every seed, resumable, paired by seed.

A run is :class:`~vsmpc.fleet.loop.FleetLoop` of the cell (kept per worker and cell, started with
``reset(seed=)``: the same run as a new loop: :func:`~vsmpc.fleet.loop.run_fleet_log`). A row's ``metrics``
are :func:`vsmpc.fleet.log.fleet_metrics` without its wall-clock entries (``wall_time``, ``solve_time_median``:
in ``timing``), written as strict JSON (a non-finite number, the closest approach of a single camera, as null).

``summary.csv`` of a fleet sweep, one row per cell (:func:`summarise_fleet_cell`): the cell's parameters;
``runs``, ``errors``, ``ok``; ``success``, ``strict``, ``held`` with their rates and 95 % Wilson intervals
(``held_runs``); ``track_median_m``, ``track_p95_m``, ``track_max_m`` (per run, the largest distance of a robot
from its nominal loop); ``ratio_median``, ``ratio_max`` (per run, the largest p/p_max of a camera or robot);
``held_ratio_median`` (per run, the largest real error over |δ⁻|); ``camera_path_median_m`` (the cameras'
paths summed) and ``camera_path_median_m_camera<c>``; ``closest_median_m``, ``closest_min_m`` (the closest
approach between two cameras); ``landmark_sightings_camera<c>``, ``search_steps_camera<c>`` and
``sightings_robot<i>`` (steps × cameras that saw robot i): means per run; ``failed_steps`` (camera steps that fell
back, all runs); ``solve_median_us`` (the median over runs of each run's median step solve time, all cameras),
``wall_mean_s``: the two wall-clock columns; ``horizon_resolved``.

Options that mean nothing for a fleet are InputErrors before anything runs: a controller other than ``mpc`` (the
baselines are assignments), the ``compiled`` engine on a cell it does not run (:mod:`vsmpc.fleet.engine`), a
solver other than ``dp``/``qp``, an estimator other than paper/kalman, an assignment the fleet does not know.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial
from typing import Any

import numpy as np

from vsmpc.errors import InputError
from vsmpc.fleet.scenario import FleetScenario

FLEET_SOLVERS = ("dp", "qp")
"""The MPC backends a fleet's cameras fly with."""
FLEET_ESTIMATORS = ("paper", "kalman")
"""The fleet's estimators (:func:`vsmpc.fleet.estimation.make_fleet_estimator`)."""

METRIC_LISTS = (
    "tracking_error_nominal",
    "max_uncertainty_ratio_cameras",
    "max_uncertainty_ratio_robots",
    "camera_distance",
    "landmark_sightings",
    "search_steps",
)
"""The per-camera or per-robot lists of numbers an ``ok`` row of a fleet sweep has (:func:`check_metrics`)."""

PER_ROBOT = ("tracking_error_nominal", "held_ratio_robots", "max_uncertainty_ratio_robots")
"""The metrics with one entry per robot; the fleet's other list metrics have one per camera."""


def is_fleet_metrics(m: Any) -> bool:
    """Whether the metrics of a row are a fleet run's (:func:`vsmpc.fleet.log.fleet_metrics`)."""
    return isinstance(m, dict) and "max_uncertainty_ratio_cameras" in m


# ----------------------------------------------------------------------------------------
# What a fleet sweep refuses


def check_controllers(controllers: Sequence[str]) -> None:
    """A fleet flies the MPC on every camera: a controller axis of baselines is refused."""
    others = [c for c in controllers if c != "mpc"]
    if others:
        raise InputError(
            "--controller",
            ",".join(controllers),
            "a fleet flies the MPC on every camera; the baselines are assignments "
            "(--selection round-robin,greedy or --set controller.selection=...)",
        )


def check_engine(engine: str) -> None:
    """``--engine``: ``auto``, ``compiled`` (:mod:`vsmpc.fleet.engine`) or ``python`` (the engines' names are
    :data:`vsmpc.engine.ENGINES`, named here so that the sweep's settings need nothing of the compiled loop)."""
    if engine not in ("auto", "compiled", "python"):
        raise InputError("--engine", engine, "unknown engine (known: auto, compiled, python)")


def check_fleet_engine(task: Any) -> None:
    """``compiled`` for a fleet cell the compiled fleet loop cannot run is an InputError
    (:func:`vsmpc.fleet.scenario.compiled_refusal`)."""
    from vsmpc.fleet.scenario import compiled_refusal, compiled_refused

    check_engine(task.engine)
    why = compiled_refusal(task.scenario, task.solver, task.scenario.estimator.kind)
    if task.engine == "compiled" and why is not None:
        raise compiled_refused(why)


def check_fleet_cell(f: FleetScenario, horizon: int, steps: int, solver: str) -> None:
    """The run checks of a fleet cell (:meth:`vsmpc.sweep.Sweep.tasks`): its solver, estimator and assignment,
    and :func:`vsmpc.validation.check_cell` of every camera's view (the field named as the fleet file names it)."""
    from vsmpc.fleet.scenario import ASSIGNMENTS, _renamed, check_fleet_memory
    from vsmpc.validation import check_cell

    if solver not in FLEET_SOLVERS:
        raise InputError("--solver", solver, "a fleet's cameras fly with dp or qp")
    if f.estimator.kind not in FLEET_ESTIMATORS:
        raise InputError("estimator.kind", f.estimator.kind, "a fleet runs the paper or kalman estimator")
    if f.controller.selection not in ASSIGNMENTS:
        raise InputError(
            "controller.selection", f.controller.selection, f"a fleet's assignment is one of {', '.join(ASSIGNMENTS)}"
        )
    for c in range(f.n_cameras):
        try:
            check_cell(f.view(c), horizon, steps, solver)
        except InputError as exc:
            raise _renamed(exc, c, None) from None
    check_fleet_memory(f, steps, horizon, solver)


# ----------------------------------------------------------------------------------------
# Rows


def _numbers(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)


def check_metrics(m: dict[str, Any]) -> None:
    """ValueError unless the metrics of an ``ok`` row are a fleet run's as the summary reads them: the lists of
    :data:`METRIC_LISTS`, ``steps_seen_by_camera`` (one list per camera), ``closest_approach`` and
    ``failed_steps``."""
    for k in METRIC_LISTS:
        if not _numbers(m.get(k)):
            raise ValueError(f"no metrics.{k}")
    seen = m.get("steps_seen_by_camera")
    if not (isinstance(seen, list) and seen and all(_numbers(row) for row in seen)):
        raise ValueError("no metrics.steps_seen_by_camera")
    closest = m.get("closest_approach")
    if not isinstance(closest, dict) or not (closest.get("distance") is None or _numbers([closest["distance"]])):
        raise ValueError("no metrics.closest_approach")
    if not _numbers([m.get("failed_steps")]):
        raise ValueError("no metrics.failed_steps")


def metric_columns(name: str, value: Any) -> dict[str, Any]:
    """The columns of the fleet metric ``name`` of a row (:func:`vsmpc.sweep.rows_frame`): itself, one per camera
    (``camera_distance_camera1``) or robot (``tracking_error_nominal_robot1``), one per camera and robot
    (``steps_seen_by_camera_camera1_robot1``) or per key (``closest_approach_distance``,
    ``closest_approach_cameras_0``)."""
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k, v in value.items():
            if isinstance(v, list):
                out.update({f"{name}_{k}_{i}": x for i, x in enumerate(v)})
            else:
                out[f"{name}_{k}"] = v
        return out
    if isinstance(value, list):
        if value and isinstance(value[0], list):
            return {f"{name}_camera{c + 1}_robot{i + 1}": x for c, row in enumerate(value) for i, x in enumerate(row)}
        dim = "robot" if name in PER_ROBOT else "camera"
        return {f"{name}_{dim}{i + 1}": x for i, x in enumerate(value)}
    return {name: value}


# ----------------------------------------------------------------------------------------
# The summary of a fleet cell


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def summarise_fleet_cell(cell: dict[str, Any], rows: Sequence[dict[str, Any]], fleet: FleetScenario) -> dict[str, Any]:
    """The summary row of one fleet cell from its result rows (the columns of the module docstring)."""
    from vsmpc.stats import _pct, outcome_rates

    ok = [r for r in rows if r["status"] == "ok"]
    ms = [r["metrics"] for r in ok]
    out: dict[str, Any] = dict(cell)
    out["runs"], out["errors"], out["ok"] = len(rows), len(rows) - len(ok), len(ok)
    out.update(outcome_rates(ms))
    ratio = [max(m["max_uncertainty_ratio_cameras"] + m["max_uncertainty_ratio_robots"]) for m in ms]
    out["ratio_median"], out["ratio_max"] = _pct(ratio, 50), (max(ratio) if ratio else math.nan)
    held = [
        max(m["held_ratio_cameras"] + m["held_ratio_robots"])
        for m in ms
        if _numbers(m.get("held_ratio_cameras")) and _numbers(m.get("held_ratio_robots"))
    ]
    out["held_ratio_median"] = _pct(held, 50)
    out["camera_path_median_m"] = _pct([sum(m["camera_distance"]) for m in ms], 50)
    nc, nr = fleet.n_cameras, fleet.n_robots
    for c in range(nc):
        out[f"camera_path_median_m_camera{c + 1}"] = _pct([m["camera_distance"][c] for m in ms], 50)
    closest = [d for m in ms if isinstance(d := m["closest_approach"].get("distance"), (int, float))]
    out["closest_median_m"] = _pct(closest, 50)
    out["closest_min_m"] = min(closest) if closest else math.nan
    for c in range(nc):
        out[f"landmark_sightings_camera{c + 1}"] = _mean([m["landmark_sightings"][c] for m in ms])
    for c in range(nc):
        out[f"search_steps_camera{c + 1}"] = _mean([m["search_steps"][c] for m in ms])
    for i in range(nr):
        out[f"sightings_robot{i + 1}"] = _mean([sum(row[i] for row in m["steps_seen_by_camera"]) for m in ms])
    out["failed_steps"] = sum(int(m["failed_steps"]) for m in ms)
    timing = [r.get("timing", {}) for r in ok]
    out["solve_median_us"] = _pct([t["solve_time_median"] for t in timing if "solve_time_median" in t], 50) * 1e6
    out["wall_mean_s"] = _mean([t["wall_time"] for t in timing if "wall_time" in t])
    resolved = sorted({int(r["horizon"]) for r in rows if isinstance(r.get("horizon"), int)})
    out["horizon_resolved"] = "/".join(str(v) for v in resolved)
    return out


def format_fleet_table(table: Sequence[dict[str, Any]], params: Sequence[str]) -> str:
    """The summary of a fleet sweep as aligned text (the most useful columns; the CSV has all of them)."""
    from vsmpc.stats import _param_value, aligned, rate_text

    head = [
        *params,
        "runs",
        "err",
        "success [95% CI]",
        "strict [95% CI]",
        "held [95% CI]",
        "track med/p95/max [mm]",
        "max p/pmax med",
        "path med [m]",
        "closest med/min [m]",
        "failed",
        "solve med [us]",
    ]
    lines = []
    for r in table:
        rate = partial(rate_text, r)
        done = bool(r["ok"])
        closest = "-" if not done or math.isnan(r["closest_median_m"]) else f"{r['closest_median_m']:.3f}"
        if closest != "-":
            closest += f"/{r['closest_min_m']:.3f}"
        lines.append(
            [
                *(_param_value(r, p) for p in params),
                str(r["runs"]),
                str(r["errors"]),
                rate("success"),
                rate("strict"),
                rate("held"),
                f"{r['track_median_m'] * 1e3:.1f}/{r['track_p95_m'] * 1e3:.1f}/{r['track_max_m'] * 1e3:.1f}"
                if done
                else "-",
                f"{r['ratio_median']:.2f}" if done else "-",
                f"{r['camera_path_median_m']:.2f}" if done else "-",
                closest,
                str(r["failed_steps"]),
                f"{r['solve_median_us']:.0f}" if done and not math.isnan(r["solve_median_us"]) else "-",
            ]
        )
    return aligned(head, lines)


def failed_warning(rows: Sequence[dict[str, Any]]) -> str | None:
    """One line when camera steps of some runs fell back (their solver failed, ``failed_steps``), else None."""
    failing = [r for r in rows if r.get("status") == "ok" and r["metrics"].get("failed_steps")]
    if not failing:
        return None
    r = failing[0]
    total = sum(int(x["metrics"]["failed_steps"]) for x in failing)
    return (
        f"in {len(failing)} runs camera steps fell back (the solver failed: {total} camera steps in all, "
        f"rows' failed_steps); first: seed {r['seed']} {r['cell']}: {r['metrics']['failed_steps']} steps"
    )
