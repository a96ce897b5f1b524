"""Solver backends of the MPC problem: each takes the same problem and returns a Solution.

:data:`~vsmpc.plugins.BACKENDS` maps a name to a factory ``(problem, solver settings) -> Backend``
(:func:`make_dp`, :func:`make_qp`, :func:`make_cobyla` here). The factory picks the backend's own settings out of
the scenario's ``[solver]`` table (:class:`~vsmpc.scenario.SolverSettings`) and hands them to the
backend, which never reads the scenario itself. A new backend is one new module and one
``BACKENDS.register`` line in :mod:`vsmpc.plugins` (or an entry point ``solver.NAME``); the
conformance check :func:`vsmpc.testing.check_backend` runs every registered backend on the same
problems with the exact QP's answer as the reference.
"""

from __future__ import annotations

from vsmpc.errors import InputError
from vsmpc.plugins import BACKENDS, DEFAULT_SOLVER, SECOND_EXACT
from vsmpc.problem import MPCProblem
from vsmpc.scenario import Scenario, SolverSettings
from vsmpc.solution import Backend

__all__ = [
    "BACKENDS",
    "DEFAULT_SOLVER",
    "SECOND_EXACT",
    "default_solver",
    "make_backend",
    "make_cobyla",
    "make_dp",
    "make_qp",
]


def make_qp(problem: MPCProblem, settings: SolverSettings) -> Backend:
    """DAQP on the paper's per-axis QP, or on the dense QP in the states when a model adds to the
    problem (docs/interpretation.md §13)."""
    if not problem.chain:
        from vsmpc.backends.qp_dense import DenseQPBackend

        return DenseQPBackend(problem)
    from vsmpc.backends.qp import QPBackend

    return QPBackend(problem)


def make_dp(problem: MPCProblem, settings: SolverSettings) -> Backend:
    """The chain dynamic programme (numba)."""
    from vsmpc.backends.dp import DPBackend

    return DPBackend(problem)


def make_cobyla(problem: MPCProblem, settings: SolverSettings) -> Backend:
    """NLopt's COBYLA on the paper's formulation."""
    from vsmpc.backends.cobyla import CobylaBackend, CobylaSettings

    if not problem.chain:
        raise InputError(
            "solver",
            "cobyla",
            "solves the paper's single-integrator camera at a fixed altitude only: use solver 'qp' for this scenario",
        )
    return CobylaBackend(problem, CobylaSettings.from_solver_settings(settings))


def default_solver(scenario: Scenario) -> str:
    """The solver a command uses when none is named: ``dp`` (:data:`DEFAULT_SOLVER`), or ``qp`` for a
    scenario whose models ``dp`` cannot fly (:func:`vsmpc.models.default_solver`)."""
    from vsmpc.models import default_solver as by_models

    return by_models(scenario)


def make_backend(name: str, problem: MPCProblem, scenario: Scenario | None = None) -> Backend:
    """The backend called ``name`` (``dp``, ``qp`` or ``cobyla``) for ``problem``, with the settings of
    ``scenario.solver`` (default: the problem's scenario)."""
    factory = BACKENDS.get(name)
    return factory(problem, (scenario or problem.scenario).solver)
