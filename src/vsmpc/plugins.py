"""Every registry of plug-ins in one light module: names and where each member lives, imported on use.

- :data:`BACKENDS` (``solver``): a factory ``(problem, solver settings) -> Backend``;
- :data:`CONTROLLERS` (``controller``): a factory ``(scenario, horizon, solver, selection) -> Controller``;
- :data:`SELECTIONS` (``controller.selection``): a factory ``(scenario) -> SelectionPolicy``;
- :data:`ESTIMATORS` (``estimator.kind``): a factory ``(scenario, camera model, robot model) -> Estimator``;
- the model registries :data:`~vsmpc.models.CAMERA_MODELS`, :data:`~vsmpc.models.ROBOT_MODELS` and
  :data:`~vsmpc.models.SENSOR_MODELS` (one module per model, :mod:`vsmpc.models`).

A built-in member is one line here (``"module:attribute"``, imported the first time it is used); a
member of another distribution is an entry point of the group ``vsmpc.plugins`` named
``<kind>.<name>`` (kinds: :data:`vsmpc.registry.KINDS`). Either way it is valid in scenario files,
on the command line (``--solver``, ``--controller``, ``--selection``, ``--estimator``) and in sweeps,
and the conformance checks of :mod:`vsmpc.testing` apply to it. Importing this module imports no
member, so checking a scenario's names or building the command line stays light.
"""

from __future__ import annotations

from typing import Any

from vsmpc.models import CAMERA_MODELS, ROBOT_MODELS, SENSOR_MODELS
from vsmpc.registry import Registry

BACKENDS: Registry[Any] = Registry("solver", "solver", plugin="solver")
"""MPC backends by name: a factory ``(problem, solver settings) -> Backend``."""
BACKENDS.register("dp", "vsmpc.backends:make_dp", "exact chain solver (numba)")
BACKENDS.register("qp", "vsmpc.backends:make_qp", "exact convex QP (DAQP)")
BACKENDS.register("cobyla", "vsmpc.backends:make_cobyla", "the paper's NLopt COBYLA")

CONTROLLERS: Registry[Any] = Registry("controller", "controller", plugin="controller")
"""Camera controllers by name: a factory ``(scenario, horizon, solver, selection) -> Controller``."""
CONTROLLERS.register("mpc", "vsmpc.controllers.mpc:make", "the paper's MPC (13)-(16), (21)")
CONTROLLERS.register(
    "round-robin", "vsmpc.controllers.full_speed:round_robin", "baseline: full speed to the targets in turn"
)
CONTROLLERS.register(
    "greedy", "vsmpc.controllers.full_speed:greedy", "baseline: full speed to the target of largest p_j/p_max_j"
)

SELECTIONS: Registry[Any] = Registry("selection policy", "controller.selection", plugin="selection")
"""Selection policies by name: a factory from the scenario."""
SELECTIONS.register("paper", "vsmpc.controllers.selection:paper", "rule (20)")
SELECTIONS.register("round-robin", "vsmpc.controllers.selection:round_robin", "the targets in turn")
SELECTIONS.register("greedy", "vsmpc.controllers.selection:greedy", "the largest p_j/p_max_j now")
SELECTIONS.register(
    "lookahead", "vsmpc.controllers.lookahead:LookaheadSelection", "revisit deadlines and visiting orders"
)

ESTIMATORS: Registry[Any] = Registry("estimator", "estimator.kind", plugin="estimator")
"""Estimators by name: a factory ``(scenario, camera model, robot model) -> Estimator``."""
ESTIMATORS.register("paper", "vsmpc.estimators.paper:PaperEstimator", "the paper's scalar uncertainties (17)-(19)")
ESTIMATORS.register(
    "kalman", "vsmpc.estimators.kalman_joint:make_kalman", "a joint Kalman filter over camera and robots"
)
ESTIMATORS.register(
    "oracle",
    "vsmpc.estimators.oracle:OracleEstimator",
    "the real positions as models (upper-bound studies, simulation only)",
)

DEFAULT_SOLVER = "dp"
"""The backend of every command and function unless told otherwise: the exact chain solver."""

SECOND_EXACT: dict[str, str] = {"dp": "qp", "qp": "dp"}
"""The exact backend a failed step is retried on (:class:`~vsmpc.controllers.mpc.MPCController`; also
``vsmpc.backends.SECOND_EXACT``). COBYLA has none: its failures fall back to the shifted plan, as the
paper's controller would."""

REGISTRIES: dict[str, Registry[Any]] = {
    "solver": BACKENDS,
    "controller": CONTROLLERS,
    "selection": SELECTIONS,
    "estimator": ESTIMATORS,
    "camera": CAMERA_MODELS,
    "robot": ROBOT_MODELS,
    "sensor": SENSOR_MODELS,
}
"""Every registry by its entry-point kind (:data:`vsmpc.registry.KINDS`)."""

SET_BY = {
    "solver": ("BACKENDS", "`--solver`"),
    "controller": ("CONTROLLERS", "`--controller`"),
    "selection": ("SELECTIONS", "`[controller] selection`, `--selection`"),
    "estimator": ("ESTIMATORS", "`[estimator] kind`, `--estimator`"),
    "camera": ("CAMERA_MODELS", "`[camera] model`"),
    "robot": ("ROBOT_MODELS", "`[[robots]] model`"),
    "sensor": ("SENSOR_MODELS", "`[sensor] model`"),
}
"""Each registry's name in :mod:`vsmpc` and where a user names its members."""


def markdown_table() -> str:
    """The README's plug-in table: one row per registry, with where its members are named and their
    names (from the registries themselves; a test holds the README to it)."""
    lines = ["| registry | named by | members |", "|---|---|---|"]
    for kind, reg in REGISTRIES.items():
        name, where = SET_BY[kind]
        lines.append(f"| `vsmpc.{name}` | {where} | {', '.join(f'`{n}`' for n in reg.names())} |")
    return "\n".join(lines)


def table() -> list[dict[str, str]]:
    """One row per member of every registry: kind, name, field, what it is, where it lives, where it
    came from (the docs' plug-in table; imports the members to read their summaries)."""
    rows = []
    for kind, reg in REGISTRIES.items():
        for name in reg.names():
            rows.append(
                {
                    "kind": kind,
                    "name": name,
                    "field": reg.field,
                    "summary": reg.summary(name),
                    "target": reg.target(name),
                    "origin": reg.origin(name),
                }
            )
    return rows
