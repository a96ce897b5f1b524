"""Camera controllers: the paper's MPC (problem, backend, warm start, fallback) and a factory.

Every controller has ``plan(obs)`` and ``reset()``: the simulation calls ``plan`` once per step
with an :class:`Observation` (the models after correction, the target selected by (20),
r*(t_k … t_{k+N−1}), which targets were just seen, p_j/p_max_j). The baselines of
:mod:`vsmpc.schedulers` have the same interface, so runs and sweeps compare them.

A controller answers, at each step, with a :class:`~vsmpc.solution.Solution` whose first
velocity is applied. A backend that raises, returns NaN or reports failure never stops the run:
the step falls back to the previous plan shifted by one step, or, with no plan yet, to the
velocity nearest zero within the bounds (16); the step's status gets FAILED | FALLBACK.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends import make_backend
from vsmpc.problem import MPCProblem
from vsmpc.scenario import Scenario
from vsmpc.solution import Backend, Solution, Status, finish

FloatArray = NDArray[np.float64]


CONTROLLERS = ("mpc", "round-robin", "greedy")


@dataclass(frozen=True, slots=True)
class Observation:
    """What a controller is given at step k, after the step's correction (NOTES step 1).

    Attributes:
        k: step index.
        camera_model: c_m(t_k) [m], (2,).
        robots_model: r_im(t_k) [m], (N_r, 2).
        selected: the target j selected by (20).
        desired_window: r_i*(t_k … t_{k+N−1}) [m], (N, N_r, 2).
        seen: which targets were seen at t_k, (N_r+1,) (None: none).
        ratio: p_j/p_max_j after correction, (N_r+1,) (None: unknown).
    """

    k: int
    camera_model: FloatArray
    robots_model: FloatArray
    selected: int
    desired_window: FloatArray
    seen: NDArray[np.bool_] | None = None
    ratio: FloatArray | None = None


class Controller(Protocol):
    """What the closed loop needs from a camera controller."""

    name: str

    def reset(self) -> None: ...

    def plan(self, obs: Observation) -> Solution: ...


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

    def plan(self, obs: Observation) -> Solution:
        """Solve the MPC for the target selected by (20); ``obs.seen`` and ``obs.ratio`` are unused."""
        p = self.problem
        data = p.update(obs.k, obs.camera_model, obs.robots_model, obs.selected, obs.desired_window)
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
            sol = finish(p, data, fallback, solve_time=elapsed, status=int(Status.FAILED | Status.FALLBACK),
                         iterations=0 if sol is None else sol.iterations, backend=self.name)
        self.previous = sol.u
        return sol
