"""Runs and sweeps as tables: a :class:`~vsmpc.runlog.RunLog` as a pandas DataFrame or an xarray Dataset,
a sweep's rows as a DataFrame.

pandas and xarray are an optional extra, ``pip install 'vsmpc[frames]'``, imported only when a table is
asked for; without them the call is an ImportError of one line naming the extra.

- :func:`run_dataframe` (``log.to_dataframe()``): one row per step ``k`` (the index, named ``step``), the
  column ``t`` [s], then every per-step array of the log flattened into columns named
  ``<array>_<target or state>_<axis>``: ``camera_x``, ``robots_robot1_y``, ``uncertainty_landmark``,
  ``seen_robot2``, ``covariance_camera_xy``, ``selected``. Targets are ``landmark``, ``robot1`` … (the
  target axis of the log), states ``camera``, ``robot1`` …, robots ``robot1`` … (robot i of the figures).
  ``df.attrs`` holds ``units`` (column → unit, ``""`` for counts, flags and booleans), ``descriptions``
  (array → meaning, :func:`vsmpc.runlog.schema`), ``constants`` (the arrays without a step axis:
  ``landmark_x``, ``threshold_robot1``, ``n_min_landmark`` …) and the run's ``scenario``, ``seed``,
  ``horizon``, ``solver`` and ``controller``.
- :func:`run_dataset` (``log.to_xarray()``): every array as a variable on the dimensions ``t`` (the
  times t_k [s], with the coordinate ``step``), ``target``, ``robot``, ``state``, ``axis`` (``x``, ``y``)
  and ``axis2`` (the covariance's second axis); each variable's ``attrs`` carry ``units`` and
  ``description``, the dataset's the run's settings.
- :func:`vsmpc.sweep.rows_frame`: one row per run of a sweep folder: ``cell`` (the
  cell's key), one ``cell.<parameter>`` column per swept parameter, ``seed``, ``horizon``, ``solver``,
  ``status``, ``error``, then the metrics (:func:`vsmpc.results.metrics`) flattened as above
  (``success``, ``visits_robot1``, ``tracking_error_nominal_robot2``, ``status_counts_VIOLATION``,
  ``steps_solved_by_qp``) and the timings (``wall_time`` …); an error row has NaN metrics.

The module imports nothing of vsmpc: the log's schema comes in with the log (:meth:`RunLog.to_dataframe
<vsmpc.runlog.RunLog.to_dataframe>` passes :func:`vsmpc.runlog.schema`), so the run log and the sweep
sit above it.
"""

from __future__ import annotations

import importlib
import re
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

EXTRA = "frames"
"""The optional extra that brings pandas and xarray: ``pip install 'vsmpc[frames]'``."""

UNITS: dict[str, str] = {
    "t": "s",
    "camera": "m",
    "camera_model": "m",
    "landmark": "m",
    "robots": "m",
    "robots_model": "m",
    "robots_desired": "m",
    "robots_nominal": "m",
    "u_camera": "m/s",
    "uncertainty": "m²",
    "uncertainty_predicted": "m²",
    "covariance": "m²",
    "threshold": "m²",
    "n_min": "steps",
    "selected": "",
    "seen": "",
    "measurement": "m",
    "measurement_sigma": "m",
    "solve_time": "s",
    "solver_status": "",
    "objective": "m²",
    "violation": "m",
    "iterations": "",
    "search": "",
}
"""The unit of each array of :data:`vsmpc.runlog.SCHEMA` (``""``: a count, a flag, an index, a boolean)."""

METRIC_UNITS: dict[str, str] = {
    "tracking_error_nominal": "m",
    "tracking_error_desired": "m",
    "max_violation": "m",
    "camera_distance": "m",
    "wall_time": "s",
    "solve_time_median": "s",
    "solve_time_p99": "s",
    "solve_time_max": "s",
}
"""The unit of each metric of a sweep row that has one (the others are counts, ratios or booleans)."""

PER_ROBOT_METRICS = ("tracking_error_nominal", "tracking_error_desired")
"""The metrics with one entry per robot; the other list metrics have one per target."""

_UNIT = re.compile(r"\[([A-Za-z/²³·° ]{1,12})\]")


def need(module: str, what: str) -> ModuleType:
    """The module ``module`` (pandas, xarray), or an ImportError of one line naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{what} needs {module}: pip install 'vsmpc[{EXTRA}]'") from None


def _unit(name: str, doc: str) -> str:
    """The unit of the log array ``name``: :data:`UNITS`, else the units in brackets of its description."""
    if name in UNITS:
        return UNITS[name]
    return ", ".join(dict.fromkeys(_UNIT.findall(doc)))


def _dims(name: str, shape: str, doc: str, ndim: int) -> list[str]:
    """The dimension names of the log array ``name`` from its schema shape (``(K, N_t, 2)``)."""
    tokens = [t.strip() for t in shape.split(")")[0].strip("(").split(",") if t.strip()]
    tokens = tokens[:ndim] + ["?"] * (ndim - len(tokens))
    xy = name in UNITS or len(_UNIT.findall(doc)) <= 1  # a model's array of two quantities is no (x, y)
    out: list[str] = []
    for i, tok in enumerate(tokens):
        if tok == "K":
            out.append("t")
        elif tok in ("N_t", "N_r", "N_s"):
            out.append({"N_t": "target", "N_r": "robot", "N_s": "state"}[tok])
        elif tok == "2" and xy:
            out.append("axis" if "axis" not in out else "axis2")
        else:
            out.append(f"{name}_dim{i}")
    return out


def _labels(dim: str, size: int) -> list[str]:
    if dim == "target":
        return ["landmark", *(f"robot{i}" for i in range(1, size))]
    if dim == "state":
        return ["camera", *(f"robot{i}" for i in range(1, size))]
    if dim == "robot":
        return [f"robot{i}" for i in range(1, size + 1)]
    if dim in ("axis", "axis2"):
        return ["x", "y"][:size] if size <= 2 else [str(i) for i in range(size)]
    return [str(i) for i in range(size)]


def _described(log: Any, known: dict[str, tuple[str, str]]) -> list[tuple[str, NDArray[Any], list[str], str, str]]:
    """(name, array, dims, unit, description) of every array of the log but ``t``; ``known``: the schema."""
    order = {name: i for i, name in enumerate(known)}
    out = []
    for name in sorted(log.arrays, key=lambda n: (order.get(n, len(order)), n)):  # in the schema's order
        a = log.arrays[name]
        if name == "t":
            continue
        shape, doc = known.get(name, ("", ""))
        a = np.asarray(a)
        dims = _dims(name, shape, doc, a.ndim)
        if name not in known and a.ndim and a.shape[0] == log.arrays["t"].size:  # not in the schema: per step
            dims[0] = "t"
        out.append((name, a, dims, _unit(name, doc), doc))
    return out


def _settings(log: Any) -> dict[str, Any]:
    return {
        "scenario": log.scenario.name,
        "seed": log.seed,
        "horizon": log.horizon,
        "solver": log.solver,
        "controller": log.controller,
    }


def _flat(name: str, a: NDArray[Any], dims: list[str]) -> dict[str, NDArray[Any]]:
    """The columns of ``a`` with its leading step axis (if ``dims[0] == "t"``) kept, the others flattened."""
    rest = dims[1:] if dims and dims[0] == "t" else dims
    lead = a.shape[: len(dims) - len(rest)]
    if not rest:
        return {name: a}
    labels = [_labels(d, n) for d, n in zip(rest, a.shape[len(lead) :], strict=True)]
    out: dict[str, NDArray[Any]] = {}
    for index in np.ndindex(*a.shape[len(lead) :]):
        parts = [labels[i][j] for i, j in enumerate(index)]
        if rest[-2:] == ["axis", "axis2"]:  # covariance_camera_xy
            parts = [*parts[:-2], parts[-2] + parts[-1]]
        out["_".join([name, *parts])] = a[(slice(None),) * len(lead) + index]
    return out


def run_dataframe(log: Any, schema: dict[str, tuple[str, str]]) -> Any:
    """The run ``log`` (a :class:`~vsmpc.runlog.RunLog`) as a pandas DataFrame, one row per step (the
    module's docstring has its columns); ``schema``: the log's arrays, :func:`vsmpc.runlog.schema`."""
    pd = need("pandas", "RunLog.to_dataframe()")
    t = np.asarray(log.arrays["t"])
    columns: dict[str, NDArray[Any]] = {"t": t}
    units, descriptions, constants = {"t": "s"}, {"t": "t_k = k τ [s]"}, {}
    for name, a, dims, unit, doc in _described(log, schema):
        descriptions[name] = doc
        flat = _flat(name, a, dims)
        for col, values in flat.items():
            units[col] = unit
            if dims and dims[0] == "t":
                columns[col] = values
            else:
                constants[col] = values.item() if np.ndim(values) == 0 else values.tolist()
    frame = pd.DataFrame(columns, index=pd.RangeIndex(t.size, name="step"))
    frame.attrs.update(_settings(log), units=units, descriptions=descriptions, constants=constants)
    return frame


def run_dataset(log: Any, schema: dict[str, tuple[str, str]]) -> Any:
    """The run ``log`` (a :class:`~vsmpc.runlog.RunLog`) as an xarray Dataset (the module's docstring has
    its dimensions); ``schema``: the log's arrays, :func:`vsmpc.runlog.schema`."""
    xr = need("xarray", "RunLog.to_xarray()")
    t = np.asarray(log.arrays["t"])
    variables: dict[str, Any] = {}
    sizes: dict[str, int] = {}
    for name, a, dims, unit, doc in _described(log, schema):
        variables[name] = (dims, a, {"units": unit, "description": doc})
        sizes.update(zip(dims, a.shape, strict=True))
    coords: dict[str, Any] = {
        "t": ("t", t, {"units": "s", "description": "t_k = k τ [s]"}),
        "step": ("t", np.arange(t.size)),
    }
    for dim, n in sizes.items():
        if dim != "t":
            coords[dim] = (dim, _labels(dim, n))
    settings = {k: ("none" if v is None else v) for k, v in _settings(log).items()}  # netCDF has no None
    return xr.Dataset(variables, coords=coords, attrs=settings)


def metric_columns(name: str, value: Any, n_targets: int | None) -> dict[str, Any]:
    """The columns of the metric ``name`` of a sweep row: itself, or one per robot, target or key."""
    if isinstance(value, dict):
        return {f"{name}_{k}": v for k, v in value.items()}
    if isinstance(value, list):
        if name in PER_ROBOT_METRICS:
            labels = _labels("robot", len(value))
        elif n_targets is None or len(value) == n_targets:
            labels = _labels("target", len(value))
        else:
            labels = [str(i) for i in range(len(value))]
        return {f"{name}_{label}": v for label, v in zip(labels, value, strict=True)}
    return {name: value}
