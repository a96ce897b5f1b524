"""The scenario file format, written: :func:`to_dict` (the TOML tables), :func:`dumps` (the file's text)
and :func:`save` (the file, by the rule of :mod:`vsmpc.outputs`).

Below :mod:`vsmpc.scenario` (so that ``Scenario.save`` calls down, never up); the reader is
:mod:`vsmpc.scenario_file`, which re-exports these.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from vsmpc.errors import InputError
from vsmpc.models.spec import DEFAULT_CAMERA, DEFAULT_ROBOT, DEFAULT_SENSOR

Scenario = Any
"""A :class:`vsmpc.scenario.Scenario` (not imported: that module imports this one)."""
Registries = Any
"""The model registries by kind (:data:`vsmpc.models.REGISTRIES`), given by the caller: this module sits
below the models' package, beside their records (:mod:`vsmpc.models.spec`)."""


def _model_dict(registries: Registries, record: Any, kind: str, default: str) -> dict[str, Any]:
    """A record's table, written by its model; ``model`` only when it is not the paper's."""
    table = registries[kind].get(record.model).write(record)
    return table if record.model == default else {"model": record.model, **table}


def to_dict(s: Scenario, registries: Registries) -> dict[str, Any]:
    """The scenario as the tables of a TOML file (``from_dict(to_dict(s)) == s``).

    A model's keys appear only when it is chosen, so the paper's scenario gives the same tables as
    before models existed (a sweep folder's settings still match)."""
    return {
        "name": s.name,
        "simulation": {"tau": s.tau, "steps": s.steps, "horizon": s.horizon},
        "camera": _model_dict(registries, s.camera, "camera", DEFAULT_CAMERA),
        "landmark": {"position": list(s.landmark)},
        "sensor": _model_dict(registries, s.sensor, "sensor", DEFAULT_SENSOR),
        "tolerance": {"delta_plus": s.tolerance.delta_plus, "delta_minus": s.tolerance.delta_minus},
        "solver": {
            "penalty_weight": s.solver.penalty_weight,
            "cobyla_max_time": s.solver.cobyla_max_time,
            "cobyla_max_eval": s.solver.cobyla_max_eval,
            "cobyla_xtol_rel": s.solver.cobyla_xtol_rel,
            "cobyla_xtol_abs": s.solver.cobyla_xtol_abs,
            "cobyla_watchdog": s.solver.cobyla_watchdog,
        },
        "estimator": {
            "kind": s.estimator.kind,
            **({} if s.estimator.start_variance is None else {"start_variance": s.estimator.start_variance}),
        },
        "controller": {
            "selection": s.controller.selection,
            "search": s.controller.search,
            "search_after": s.controller.search_after,
            "search_spacing": s.controller.search_spacing,
        },
        "robots": [_model_dict(registries, r, "robot", DEFAULT_ROBOT) for r in s.robots],
    }


def dumps(s: Scenario, registries: Registries) -> str:
    """The scenario file of ``s``: the TOML of :func:`to_dict` (written by ``tomli_w``) after the comment
    line ``# written by vsmpc <version>`` (:func:`vsmpc.marks.toml_mark`), by which vsmpc knows the file
    for one of its own (:mod:`vsmpc.outputs`). ``from_dict(tomllib.loads(dumps(s))) == s``."""
    import tomli_w

    from vsmpc.marks import toml_mark

    head = f"{toml_mark()}\n# scenario {s.name!r}: vsmpc run FILE runs it, vsmpc.load(FILE) reads it back\n\n"
    return head + _NUMBER_ARRAY.sub(_one_line, tomli_w.dumps(_plain(to_dict(s, registries))))


_NUMBER = r"[-+]?(?:inf|nan|[0-9][0-9_]*(?:\.[0-9_]+)?(?:[eE][-+]?[0-9_]+)?)"
_NUMBER_ARRAY = re.compile(rf"\[\n((?:[ ]+{_NUMBER},\n)+)[ ]*\]")
"""An array of numbers as ``tomli_w`` writes it, one number a line (a string in TOML holds no newline)."""


def _one_line(match: re.Match[str]) -> str:
    """``[0.5, 0.9]`` for the array of numbers ``match`` (as :data:`_NUMBER_ARRAY` finds it)."""
    return "[" + ", ".join(v.strip().rstrip(",") for v in match.group(1).splitlines()) + "]"


def _plain(value: Any) -> Any:
    """``value`` with tuples as lists and NumPy scalars as Python numbers (what ``tomli_w`` writes)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def save(s: Scenario, path: str | os.PathLike[str], registries: Registries) -> Path:
    """Write the scenario file of ``s`` (:func:`dumps`) to ``path``, atomically, by the rule of
    :mod:`vsmpc.outputs`; returns the path (:meth:`vsmpc.scenario.Scenario.save`).

    A new file is written; an existing one is replaced when vsmpc wrote it (a scenario it saved, its
    first line ``# written by vsmpc …``, or an unchanged copy of a packaged scenario), and any other
    is refused (InputError naming ``path``, nothing touched)."""
    from vsmpc.outputs import write_output

    if not isinstance(path, (str, os.PathLike)):
        raise InputError("path", path, "expected a file name")
    data = dumps(s, registries).encode("utf-8")
    return write_output(Path(path), lambda tmp: tmp.write_bytes(data), "path", own=True)
