"""Solver backends of the MPC problem: each takes the same problem and returns a Solution.

:data:`BACKENDS` maps a name to a factory ``(problem, solver settings) -> Backend``. The factory
picks the backend's own settings out of the scenario's ``[solver]`` table
(:class:`~vsmpc.scenario.SolverSettings`) and hands them to the backend, which never reads the
scenario itself. A new backend is one new module and one ``BACKENDS.register`` line here; the
conformance test (``tests/test_backends.py``) runs every registered backend on the same problems
with the exact QP's answer as the reference.
"""

from __future__ import annotations

from collections.abc import Callable

from vsmpc.problem import MPCProblem
from vsmpc.registry import Registry
from vsmpc.scenario import Scenario, SolverSettings
from vsmpc.solution import Backend

BackendFactory = Callable[[MPCProblem, SolverSettings], Backend]


def _qp(problem: MPCProblem, settings: SolverSettings) -> Backend:
    if problem.general:  # a double integrator or a chosen altitude: one dense QP (docs/interpretation.md §13)
        from vsmpc.backends.qp_dense import DenseQPBackend

        return DenseQPBackend(problem)
    from vsmpc.backends.qp import QPBackend

    return QPBackend(problem)


def _dp(problem: MPCProblem, settings: SolverSettings) -> Backend:
    from vsmpc.backends.dp import DPBackend

    return DPBackend(problem)


def _cobyla(problem: MPCProblem, settings: SolverSettings) -> Backend:
    from vsmpc.backends.cobyla import CobylaBackend, CobylaSettings

    if problem.general:
        from vsmpc.errors import InputError

        raise InputError("solver", "cobyla", "solves the paper's single-integrator camera at a fixed altitude "
                         "only: use solver 'qp' for this scenario")
    return CobylaBackend(problem, CobylaSettings.from_solver_settings(settings))


BACKENDS: Registry[BackendFactory] = Registry("solver", "solver")
"""MPC backends by name (imported on first use: numba, NLopt and DAQP load only when asked for)."""
BACKENDS.register("dp", _dp)
BACKENDS.register("qp", _qp)
BACKENDS.register("cobyla", _cobyla)

DEFAULT_SOLVER = "dp"
"""The backend of every command and function unless told otherwise: the exact chain solver."""


def default_solver(scenario: Scenario) -> str:
    """The solver a command uses when none is named: ``dp``, or ``qp`` for a scenario whose camera
    ``dp`` cannot fly (a double integrator, or an altitude the MPC chooses)."""
    from vsmpc.scenario_models import per_axis_refusal

    return "qp" if per_axis_refusal(scenario) is not None else DEFAULT_SOLVER

SECOND_EXACT: dict[str, str] = {"dp": "qp", "qp": "dp"}
"""The exact backend a failed step is retried on (:class:`~vsmpc.controllers.mpc.MPCController`).
COBYLA has none: its failures fall back to the shifted plan, as the paper's controller would."""


def make_backend(name: str, problem: MPCProblem, scenario: Scenario | None = None) -> Backend:
    """The backend called ``name`` (``dp``, ``qp`` or ``cobyla``) for ``problem``, with the settings of
    ``scenario.solver`` (default: the problem's scenario)."""
    factory = BACKENDS.get(name)
    return factory(problem, (scenario or problem.scenario).solver)
