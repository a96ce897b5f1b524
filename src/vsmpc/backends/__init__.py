"""Solver backends of the MPC problem: each takes the same problem and returns a Solution."""

from __future__ import annotations

from collections.abc import Callable

from vsmpc.errors import InputError
from vsmpc.problem import MPCProblem
from vsmpc.solution import Backend


def _qp(problem: MPCProblem) -> Backend:
    from vsmpc.backends.qp import QPBackend

    return QPBackend(problem)


def _cobyla(problem: MPCProblem) -> Backend:
    from vsmpc.backends.cobyla import CobylaBackend

    return CobylaBackend(problem)


BACKENDS: dict[str, Callable[[MPCProblem], Backend]] = {"qp": _qp, "cobyla": _cobyla}


def make_backend(name: str, problem: MPCProblem) -> Backend:
    """The backend called ``name`` (``qp`` or ``cobyla``) for ``problem``."""
    if name not in BACKENDS:
        raise InputError("--solver", name, f"unknown solver (known: {', '.join(BACKENDS)})")
    return BACKENDS[name](problem)
