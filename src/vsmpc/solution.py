"""The result every backend returns, and the backend interface (as qpsolvers does).

A backend is built once per problem (its settings are its own, given at construction) and
called every step with that step's :class:`~vsmpc.problem.StepData`; it returns a
:class:`Solution` with its timings, status flags (:class:`~vsmpc.runlog.Status`) and a way to
recompute its own residuals on the paper's formulation (:meth:`Solution.residuals`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from vsmpc.problem import VIOLATION_TOL, Evaluation, MPCProblem, StepData
from vsmpc.runlog import Status

__all__ = ["Backend", "LeanBackend", "Solution", "Status", "finish"]

FloatArray = NDArray[np.float64]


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
        inputs: the planned inputs the problem's parts add, by name, each (N, …) (a chosen altitude's
            climb rates ``climb_rate`` [m/s]); empty for the paper's problem.
    """

    u: FloatArray
    objective: float
    violation: float
    bound_violation: float
    solve_time: float
    status: int
    iterations: int
    backend: str
    inputs: Mapping[str, FloatArray] = field(default_factory=dict)

    def residuals(self, problem: MPCProblem, data: StepData) -> Evaluation:
        """Recompute objective and violations from ``u`` on the paper's formulation."""
        return problem.evaluate(data, self.u, self.inputs)


class Backend(Protocol):
    """A solver of :class:`~vsmpc.problem.MPCProblem`: built once, called every step.

    Attributes:
        name: the backend's registry name.
        exact: True when the backend solves the problem to optimality (the conformance tests then
            hold its objective to the exact QP's; an inexact one must only never beat it).
    """

    name: str
    exact: bool

    def reset(self) -> None:
        """Forget what was kept from earlier calls (warm-start workspaces): a new run starts cold."""
        ...

    def solve(self, data: StepData, warm: FloatArray | None = None) -> Solution:
        """Solve the step; ``warm`` is a plan (N, 2) to start from, if the solver can use one."""
        ...


@runtime_checkable
class LeanBackend(Backend, Protocol):
    """A backend that also solves a step straight from the robots' predicted models (the vector
    update fused with its solve, :class:`~vsmpc.backends.dp.DPBackend`). The MPC controller then calls
    :meth:`solve_step` instead of ``problem.update`` + :meth:`solve`; the conformance test holds the
    two to the same plan."""

    def solve_step(self, camera_model: FloatArray, robots_pred: FloatArray, selected: int) -> Solution:
        """The step's plan for target ``selected`` from c_m(t_k) (2,) and r_im(t_{k+1..k+N}) (N, N_r, 2)."""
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
    inputs: Mapping[str, FloatArray] | None = None,
) -> Solution:
    """Clip ``u`` to (16) (to the command bounds), evaluate it, and add the VIOLATION/FAILED flags
    it deserves. ``inputs``: the planned inputs of the problem's parts (each clipped to its bounds;
    zeros for those not given)."""
    plan = {**problem.default_plan(), **(inputs or {})} if problem.parts else {}
    if not np.all(np.isfinite(u)) or not all(np.all(np.isfinite(v)) for v in plan.values()):
        return Solution(u, np.nan, np.nan, np.nan, solve_time, status | Status.FAILED, iterations, backend, plan)
    bound = float(max(np.max(problem.u_min - u), np.max(u - problem.u_max), 0.0))
    if bound > 0:
        u = np.clip(u, problem.u_min, problem.u_max)
    for part in problem.parts:
        plan, excess = part.clip(plan)
        bound = max(bound, excess)
    c = problem.camera_positions(data.camera_model, u, data.state)
    objective, violation = problem.fast_evaluate(data, c, plan)
    if violation > VIOLATION_TOL:
        status |= Status.VIOLATION
    return Solution(u, objective, violation, bound, solve_time, int(status), iterations, backend, plan)
