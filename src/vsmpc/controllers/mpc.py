"""The paper's camera controller: a selection policy (rule (20) by default) and the MPC (13)–(16), (21).

The MPC problem is built once (:class:`~vsmpc.problem.MPCProblem`); each step updates its vectors
for the selected target and hands them to a backend (:mod:`vsmpc.backends`). A backend that
raises, returns NaN or reports failure never stops the run: the step falls back to the previous
plan shifted by one step, or, with no plan yet, to the velocity nearest zero within the bounds
(16); the step's status gets FAILED | FALLBACK, and keeps the backend's TIME_CAP, EVAL_CAP and
OVERRUN flags (a hung COBYLA call killed by its watchdog is FAILED | FALLBACK | OVERRUN).
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends import make_backend
from vsmpc.controllers.base import Observation, SelectionPolicy, shift
from vsmpc.controllers.selection import PaperSelection
from vsmpc.problem import MPCProblem
from vsmpc.scenario import Scenario
from vsmpc.solution import Backend, Solution, Status, finish

FloatArray = NDArray[np.float64]


class MPCController:
    """The MPC with one backend (``qp``, ``cobyla``, …) and one selection policy (``paper``: (20))."""

    name = "mpc"

    def __init__(
        self,
        scenario: Scenario,
        horizon: int,
        solver: str = "qp",
        backend: Backend | None = None,
        selection: SelectionPolicy | None = None,
    ) -> None:
        self.problem = MPCProblem(scenario, horizon)
        self.backend = backend if backend is not None else make_backend(solver, self.problem, scenario)
        self.selection: SelectionPolicy = selection if selection is not None else PaperSelection()
        self.previous: FloatArray | None = None

    @property
    def solver(self) -> str:
        return self.backend.name

    def reset(self) -> None:
        self.previous = None
        self.backend.reset()
        self.selection.reset()

    def select(self, obs: Observation) -> int:
        return self.selection.select(obs)

    def plan(self, obs: Observation, target: int) -> Solution:
        """Solve the MPC with the tight box (δ⁻) on ``target`` and δ⁺ on the others, (22)."""
        p = self.problem
        data = p.update(obs.k, obs.camera_model, obs.robots_model, target, obs.desired_window)
        warm = None if self.previous is None else shift(self.previous)
        start = time.perf_counter()
        sol: Solution | None
        try:
            sol = self.backend.solve(data, warm)
        except Exception:  # a faulty backend costs one step, never the run
            sol = None
        if sol is None or sol.status & Status.FAILED or not np.all(np.isfinite(sol.u)):
            fallback = warm if warm is not None else np.zeros((p.horizon, 2))  # clipped to (16) by finish
            elapsed = time.perf_counter() - start if sol is None else sol.solve_time
            kept = 0 if sol is None else sol.status & (Status.TIME_CAP | Status.EVAL_CAP | Status.OVERRUN)
            sol = finish(p, data, fallback, solve_time=elapsed, status=int(Status.FAILED | Status.FALLBACK | kept),
                         iterations=0 if sol is None else sol.iterations, backend=self.solver)
        self.previous = sol.u
        return sol
