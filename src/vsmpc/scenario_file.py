"""The scenario file format, both directions: TOML tables to a validated
:class:`~vsmpc.scenario.Scenario` (:func:`from_dict`, :func:`load`) and back (:func:`to_dict`,
:func:`dumps`; :meth:`Scenario.save <vsmpc.scenario.Scenario.save>` writes it, by the rule of
:mod:`vsmpc.outputs`: a scenario built in code saved as a file that reads back equal).

Every rejection is an :class:`~vsmpc.errors.InputError` naming the field with its path
(``robots[1].trajectory.radius``) and the offending value: unknown keys, missing keys, wrong
types, NaN/inf, out-of-range values, malformed trajectory entries. The ``[camera]``, ``[sensor]``
and ``[[robots]]`` tables are read by their model (:mod:`vsmpc.models`); the names of models,
estimators and selection policies are checked against their registries, which imports none of them.
"""

from __future__ import annotations

import difflib
import os
import tomllib
from pathlib import Path
from typing import Any, Literal

import numpy as np

from vsmpc import scenario_toml
from vsmpc.errors import InputError
from vsmpc.models import REGISTRIES, key_owner, other_keys
from vsmpc.models.spec import DEFAULT_CAMERA, DEFAULT_ROBOT, DEFAULT_SENSOR
from vsmpc.outputs import PACKAGED  # the packaged scenarios
from vsmpc.plugins import ESTIMATORS, SELECTIONS
from vsmpc.scenario import ControllerSettings, EstimatorSettings, Scenario, SolverSettings, Tolerance, check_number
from vsmpc.tables import Table
from vsmpc.trajectory_file import KINDS, trajectory_from_table

__all__ = ["KINDS", "PACKAGED", "dumps", "from_dict", "load", "packaged_names", "to_dict"]

_number = check_number


def _model_table(table: Table, kind: str, default: str, **common: Any) -> Any:
    """The record of a ``[camera]``, ``[sensor]`` or ``[[robots]]`` table, read by its model."""
    model = table.registered("model", default, REGISTRIES[kind])
    record = REGISTRIES[kind].get(model).read(table, **common)
    if any(k not in table.used for k in table.data):  # keys of another model first, in that model's order
        owned = other_keys(kind, model)
        table.finish(lambda key: key_owner(kind, key, model), lambda key: owned.index(key) if key in owned else 10**6)
    return record


FLEET_KEYS = ("cameras", "landmarks")
"""The top-level keys of a fleet scenario (:mod:`vsmpc.fleet.scenario`)."""


def from_dict(data: dict[str, Any], name: str = "scenario") -> Scenario:
    """Build and validate a :class:`Scenario` from the tables of a TOML document (of one camera: a fleet's
    ``[[cameras]]`` and ``[[landmarks]]`` are read by :func:`vsmpc.fleet.file.from_dict`)."""
    for key in FLEET_KEYS:
        if isinstance(data, dict) and key in data:
            raise InputError(
                key,
                None,
                "a fleet scenario ([[cameras]], [[landmarks]]): read it with vsmpc.fleet.load, run it with vsmpc run",
            )
    root = Table(data, "")
    sim = root.table("simulation")
    horizon_raw = sim.raw("horizon", "auto")
    horizon: int | Literal["auto"]
    if horizon_raw == "auto":
        horizon = "auto"
    else:
        horizon = sim.integer("horizon", minimum=1)
    tau = sim.number("tau", positive=True)
    steps = sim.integer("steps", minimum=1)
    sim.finish()

    camera = _model_table(root.table("camera"), "camera", DEFAULT_CAMERA)

    lm = root.table("landmark")
    landmark = lm.vec2("position")
    lm.finish()

    sensor = _model_table(root.table("sensor"), "sensor", DEFAULT_SENSOR)

    tol = root.table("tolerance")
    tolerance = Tolerance(delta_plus=tol.number("delta_plus"), delta_minus=tol.number("delta_minus"))
    tol.finish()

    solver = SolverSettings()
    if root.has("solver"):
        sol = root.table("solver")
        w = sol.raw("penalty_weight", "auto")
        weight: float | Literal["auto"] = "auto" if w == "auto" else _number("solver.penalty_weight", w, positive=True)
        solver = SolverSettings(
            penalty_weight=weight,
            cobyla_max_time=sol.number("cobyla_max_time", solver.cobyla_max_time),
            cobyla_max_eval=sol.integer("cobyla_max_eval", solver.cobyla_max_eval, minimum=1),
            cobyla_xtol_rel=sol.number("cobyla_xtol_rel", solver.cobyla_xtol_rel, positive=True),
            cobyla_xtol_abs=sol.number("cobyla_xtol_abs", solver.cobyla_xtol_abs, positive=True),
            cobyla_watchdog=sol.number("cobyla_watchdog", solver.cobyla_watchdog),
        )
        sol.finish()

    estimator = EstimatorSettings()
    if root.has("estimator"):
        est = root.table("estimator")
        start = est.raw("start_variance", None)
        estimator = EstimatorSettings(
            kind=est.registered("kind", estimator.kind, ESTIMATORS),
            start_variance=None if start is None else est.number("start_variance", positive=True),
        )
        est.finish()

    controller = ControllerSettings()
    if root.has("controller"):
        ct = root.table("controller")
        controller = ControllerSettings(
            selection=ct.registered("selection", controller.selection, SELECTIONS),
            search=ct.boolean("search", controller.search),
            search_after=ct.integer("search_after", controller.search_after, minimum=1),
            search_spacing=ct.number("search_spacing", controller.search_spacing, positive=True),
        )
        ct.finish()

    entries = root.raw("robots")
    if not isinstance(entries, list):
        raise InputError("robots", entries, "expected an array of tables [[robots]]")
    robots = []
    for i, entry in enumerate(entries):
        rt = Table(entry, f"robots[{i}]")
        given = rt.vec2("position") if rt.has("position") else None
        trajectory = trajectory_from_table(rt.table("trajectory"), given)
        start = trajectory.position(np.zeros(1))[0]
        position = given if given is not None else (float(start[0]), float(start[1]))
        robots.append(_model_table(rt, "robot", DEFAULT_ROBOT, trajectory=trajectory, position=position))
    scenario_name = root.raw("name", name)
    if not isinstance(scenario_name, str):
        raise InputError("name", scenario_name, "expected a string")
    root.finish()
    return Scenario(  # validated on construction
        name=scenario_name,
        tau=tau,
        steps=steps,
        horizon=horizon,
        camera=camera,
        landmark=landmark,
        sensor=sensor,
        tolerance=tolerance,
        robots=tuple(robots),
        solver=solver,
        estimator=estimator,
        controller=controller,
    )


"""The scenario files that come with vsmpc (``vsmpc scenarios`` lists them)."""


def to_dict(s: Scenario) -> dict[str, Any]:
    """The scenario as the tables of a TOML file, ``from_dict(to_dict(s)) == s``
    (:func:`vsmpc.scenario_toml.to_dict`)."""
    return scenario_toml.to_dict(s, REGISTRIES)


def dumps(s: Scenario) -> str:
    """The scenario file of ``s`` (:func:`vsmpc.scenario_toml.dumps`); ``load`` reads it back equal."""
    return scenario_toml.dumps(s, REGISTRIES)


def packaged_names() -> list[str]:
    """The names of the packaged scenarios (``paper``, ``three-robots``, …), sorted."""
    return sorted(f.stem for f in PACKAGED.glob("*.toml"))


def fleet_names() -> list[str]:
    """The names of the packaged fleet scenarios (``two-uavs``, ``fleet``, …), sorted."""
    return sorted(f.stem for f in (PACKAGED / "fleets").glob("*.toml"))


def load(path: str | os.PathLike[Any]) -> Scenario:
    """Load a scenario from a TOML file (or the name of a packaged one, e.g. ``paper``).

    The file must be a regular file of at most :data:`vsmpc.reading.SCENARIO_BYTES` in UTF-8 (a
    byte-order mark at its start is allowed), nesting at most :data:`vsmpc.reading.MAX_DEPTH` deep."""
    data, stem = read_document(path)
    return from_dict(data, name=stem)


def read_document(path: str | os.PathLike[Any]) -> tuple[dict[str, Any], str]:
    """The TOML document of a scenario file (or of a packaged scenario, fleets included) and its stem."""
    from vsmpc.reading import MAX_DEPTH, SCENARIO_BYTES, check_depth, read_text

    p = Path(path)
    if not p.exists() and not p.is_symlink() and not p.suffix:
        packaged = PACKAGED / f"{p.name}.toml"
        fleet = PACKAGED / "fleets" / f"{p.name}.toml"
        if packaged.exists():
            p = packaged
        elif fleet.exists():
            p = fleet
        else:
            names = packaged_names() + fleet_names()
            close = difflib.get_close_matches(p.name.replace("_", "-"), names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; packaged scenarios: {', '.join(names)}"
            raise InputError("scenario", str(path), f"cannot read file: FileNotFoundError{hint}")
    text = read_text(p, "scenario", SCENARIO_BYTES, what="file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), None, f"malformed TOML: {exc}") from None
    except RecursionError:
        raise InputError(str(path), None, f"malformed TOML: nested more than {MAX_DEPTH} levels deep") from None
    check_depth(data, str(path))
    return data, p.stem
