"""Camera controllers: the paper's MPC (problem, backend, warm start, fallback) and a factory.

Every controller has ``plan(k, camera_model, robots_model, selected, desired_window, seen, ratio)``
and ``reset()``: the simulation calls ``plan`` once per step with the models after correction, the
target selected by (20), r*(t_k … t_{k+N−1}), which targets were just seen and p_j/p_max_j. The
baselines of :mod:`vsmpc.schedulers` have the same interface, so runs and sweeps compare them.

A controller answers, at each step, with a :class:`~vsmpc.solution.Solution` whose first
velocity is applied. A backend that raises, returns NaN or reports failure never stops the run:
the step falls back to the previous plan shifted by one step, or, with no plan yet, to the
velocity nearest zero within the bounds (16); the step's status gets FAILED | FALLBACK.
"""

from __future__ import annotations

import time
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends import make_backend
from vsmpc.problem import MPCProblem
from vsmpc.scenario import Scenario
from vsmpc.solution import Backend, Solution, Status, finish

FloatArray = NDArray[np.float64]


CONTROLLERS = ("mpc", "round-robin", "greedy")


class Controller(Protocol):
    """What the closed loop needs from a camera controller."""

    name: str

    def reset(self) -> None: ...

    def plan(
        self,
        k: int,
        camera_model: FloatArray,
        robots_model: FloatArray,
        selected: int,
        desired_window: FloatArray,
        seen: NDArray[np.bool_] | None = None,
        ratio: FloatArray | None = None,
    ) -> Solution: ...


def make_controller(name: str, scenario: Scenario, horizon: int, solver: str = "qp") -> Controller:
    """``mpc`` (with ``solver``), ``round-robin`` or ``greedy``."""
    if name == "mpc":
        return MPCController(scenario, horizon, solver)
    from vsmpc.schedulers import Greedy, RoundRobin

    if name == "round-robin":
        return RoundRobin(scenario)
    if name == "greedy":
        return Greedy(scenario)
    from vsmpc.errors import InputError

    raise InputError("--controller", name, f"unknown controller (known: {', '.join(CONTROLLERS)})")


def shift(plan: FloatArray) -> FloatArray:
    """The plan one step later: drop the applied velocity, repeat the last one."""
    return np.concatenate([plan[1:], plan[-1:]], axis=0)


class MPCController:
    """The paper's MPC camera controller with one of the backends (``qp`` or ``cobyla``)."""

    def __init__(self, scenario: Scenario, horizon: int, solver: str = "qp", backend: Backend | None = None) -> None:
        self.problem = MPCProblem(scenario, horizon)
        self.backend = backend if backend is not None else make_backend(solver, self.problem)
        self.name = self.backend.name
        self.previous: FloatArray | None = None

    def reset(self) -> None:
        self.previous = None

    def plan(
        self,
        k: int,
        camera_model: FloatArray,
        robots_model: FloatArray,
        selected: int,
        desired_window: FloatArray,
        seen: NDArray[np.bool_] | None = None,
        ratio: FloatArray | None = None,
    ) -> Solution:
        """Solve the MPC for the target ``selected`` by (20); ``seen`` and ``ratio`` are unused."""
        p = self.problem
        data = p.update(k, camera_model, robots_model, selected, desired_window)
        warm = None if self.previous is None else shift(self.previous)
        start = time.perf_counter()
        try:
            sol = self.backend.solve(data, warm)
        except Exception:  # a faulty backend costs one step, never the run
            sol = Solution(warm if warm is not None else np.zeros((p.horizon, 2)), np.nan, np.nan, np.nan,
                           time.perf_counter() - start, int(Status.FAILED), 0, self.name)
        if sol.status & Status.FAILED or not np.all(np.isfinite(sol.u)):
            fallback = warm if warm is not None else np.zeros((p.horizon, 2))
            sol = finish(p, data, fallback, solve_time=sol.solve_time,
                         status=int(Status.FAILED | Status.FALLBACK), iterations=sol.iterations, backend=self.name)
        self.previous = sol.u
        return sol
