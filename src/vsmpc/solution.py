"""The result every backend returns, and the backend interface (as qpsolvers does)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntFlag
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from vsmpc.problem import VIOLATION_TOL, Evaluation, MPCProblem, StepData

FloatArray = NDArray[np.float64]


class Status(IntFlag):
    """Flags of a solve, stored per step as ``solver_status`` in the run log.

    0 means solved with every box (21) satisfied. Flags add up, e.g. a COBYLA call that hit its
    time cap and returned an infeasible point is ``VIOLATION | TIME_CAP`` = 3.
    """

    OK = 0
    VIOLATION = 1
    """The plan violates the boxes (21) (the exact penalty's minimal violation, or COBYLA's)."""
    TIME_CAP = 2
    """The solver stopped at its time cap (NLopt ``MAXTIME_REACHED``)."""
    EVAL_CAP = 4
    """The solver stopped at its evaluation/iteration cap."""
    OVERRUN = 8
    """The call took more than 10 % longer than its time cap."""
    FAILED = 16
    """The solver raised, returned NaN, or reported failure."""
    FALLBACK = 32
    """The applied velocity came from the fallback plan, not from this solve."""


@dataclass(frozen=True)
class Solution:
    """A backend's answer for one step.

    Attributes:
        u: the planned camera velocities u_c(t_k … t_{k+N−1}) [m/s], (N, 2).
        objective: J of (14) at ``u`` [m²].
        violation: L1 violation of the boxes (21) at ``u`` [m].
        bound_violation: largest violation of (16) before clipping [m/s].
        solve_time: wall time of the solver call(s) [s].
        status: :class:`Status` flags.
        iterations: solver iterations (DAQP) or evaluations (COBYLA).
        backend: the backend's name.
        target: the target the controller flies to, when it chooses its own (baselines); −1 when
            it follows the selection (20) it was given (the MPC).
    """

    u: FloatArray
    objective: float
    violation: float
    bound_violation: float
    solve_time: float
    status: int
    iterations: int
    backend: str
    target: int = -1

    def residuals(self, problem: MPCProblem, data: StepData) -> Evaluation:
        """Recompute objective and violations from ``u`` on the paper's formulation."""
        return problem.evaluate(data, self.u)


class Backend(Protocol):
    """A solver of :class:`~vsmpc.problem.MPCProblem`: built once, called every step."""

    name: str

    def solve(self, data: StepData, warm: FloatArray | None = None) -> Solution:
        """Solve the step; ``warm`` is a plan (N, 2) to start from, if the solver can use one."""
        ...


def finish(
    problem: MPCProblem,
    data: StepData,
    u: FloatArray,
    *,
    solve_time: float,
    status: int,
    iterations: int,
    backend: str,
) -> Solution:
    """Clip ``u`` to (16), evaluate it, and add the VIOLATION/FAILED flags it deserves."""
    if not np.all(np.isfinite(u)):
        return Solution(u, np.nan, np.nan, np.nan, solve_time, status | Status.FAILED, iterations, backend)
    bound = float(max(np.max(problem.u_min - u), np.max(u - problem.u_max), 0.0))
    if bound > 0:
        u = np.clip(u, problem.u_min, problem.u_max)
    c = problem.camera_positions(data.camera_model, u)
    objective, violation = problem.fast_evaluate(data, c)
    if violation > VIOLATION_TOL:
        status |= Status.VIOLATION
    return Solution(u, objective, violation, bound, solve_time, int(status), iterations, backend)
