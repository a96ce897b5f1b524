"""The paper's camera controller: a selection policy (rule (20) by default) and the MPC (13)–(16), (21).

The MPC problem is built once (:class:`~vsmpc.problem.MPCProblem`); each step updates its vectors
for the selected target and hands them to a backend (:mod:`vsmpc.backends`). A backend with a
lean step (:class:`~vsmpc.solution.LeanBackend`, the default ``dp``) gets the robots' predicted
models, written into a buffer of the controller, and does the vector update itself.

A backend that raises, returns NaN or reports failure never stops the run. The step is first
retried once, on the same data, on the second exact backend (``dp`` ↔ ``qp``,
:data:`~vsmpc.backends.SECOND_EXACT`); the step then has an exact plan and its status is RETRIED
(with the first backend's cap flags), not FAILED. If there is none (``cobyla``:
its failures are part of what a COBYLA run measures) or it fails too, the step falls back to the
previous plan shifted by one step, or, with no plan yet, to the velocity nearest zero within the
bounds (16); the step's status gets FAILED | FALLBACK, and keeps the backend's TIME_CAP, EVAL_CAP
and OVERRUN flags (a hung COBYLA call killed by its watchdog is FAILED | FALLBACK | OVERRUN).
The retry is what keeps a cold start from freezing: from a standstill DAQP can cycle on the same
data step after step (the ``crowd`` scenario with the landmark selected first), where the chain
solver has no iterations to cycle.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends import DEFAULT_SOLVER, SECOND_EXACT, make_backend
from vsmpc.controllers.base import Observation, SelectionPolicy, shift
from vsmpc.controllers.search import Search
from vsmpc.controllers.selection import PaperSelection
from vsmpc.models.vehicle import CameraModel, RobotModel, SensorModel
from vsmpc.problem import MPCProblem, StepData
from vsmpc.scenario import Scenario
from vsmpc.solution import Backend, LeanBackend, Solution, Status, finish

FloatArray = NDArray[np.float64]


_FAILED = int(Status.FAILED)


def _failed(sol: Solution | None) -> bool:
    return sol is None or bool(sol.status & _FAILED) or not np.isfinite(sol.u).all()


class MPCController:
    """The MPC with one backend (``dp``, ``qp``, ``cobyla``, …) and one selection policy (``paper``: (20)).

    Args:
        retry: the backend to retry a failed step on (default: :data:`~vsmpc.backends.SECOND_EXACT`
            of ``solver``; None for no retry).
        models: the runtime camera, robot and sensor models to share (default: built from the scenario).
    """

    name = "mpc"

    def __init__(
        self,
        scenario: Scenario,
        horizon: int,
        solver: str = DEFAULT_SOLVER,
        backend: Backend | None = None,
        selection: SelectionPolicy | None = None,
        retry: str | None = "auto",
        models: tuple[CameraModel, RobotModel, SensorModel] | None = None,
    ) -> None:
        self.problem = MPCProblem(scenario, horizon, *(models or ()))
        self.backend = backend if backend is not None else make_backend(solver, self.problem, scenario)
        self.selection: SelectionPolicy = selection if selection is not None else PaperSelection()
        self._retry_choice = retry
        self._retry: Backend | None = None  # built on the first failure
        c = scenario.controller
        self.search = Search(scenario, after=c.search_after, spacing=c.search_spacing) if c.search else None
        """The search on a miss (None: the paper's controller, no search)."""
        self.searching = False
        self._pred = np.empty((self.problem.horizon, self.problem.n_robots, 2))
        self.previous: FloatArray | None = None

    @property
    def backend(self) -> Backend:
        """The backend; it may be replaced between runs (e.g. by a wrapper that injects faults)."""
        return self._backend

    @backend.setter
    def backend(self, backend: Backend) -> None:
        self._backend = backend
        self._lean = isinstance(backend, LeanBackend)

    @property
    def lean(self) -> bool:
        """The backend has a lean step: :meth:`plan` takes the robots' predicted models (``robots_pred``)."""
        return self._lean

    @property
    def retry_solver(self) -> str | None:
        """Name of the backend a failed step is retried on (None: no retry)."""
        if self._retry_choice == "auto":
            if not self.problem.chain:  # only the dense QP solves it: no second exact backend
                return None
            return SECOND_EXACT.get(self.backend.name)
        return self._retry_choice

    @property
    def solver(self) -> str:
        return self.backend.name

    def prepare(self) -> None:
        """Load (or compile) the backend's compiled code before the first step (a backend's ``prepare()``,
        where it has one), so that no step's ``solve_time`` includes it. A backend that fails here (a damaged
        install) is not an error yet: each step that fails is retried on the second exact backend, and the
        run says so (:func:`vsmpc.results.solver_warning`)."""
        prepare = getattr(self.backend, "prepare", None)
        if prepare is not None:
            try:
                prepare()
            except Exception:  # the steps meet the same fault, and recover from it
                pass

    def reset(self) -> None:
        self.previous = None
        self.searching = False
        if self.search is not None:
            self.search.reset()
        self.backend.reset()
        if self._retry is not None:
            self._retry.reset()
        self.selection.reset()

    def select(self, obs: Observation) -> int:
        attach = getattr(self.selection, "attach_search", None)
        if self.search is not None and attach is not None:  # the search's steps in the policy's budget
            attach(self.search)
        return self.selection.select(obs)

    def plan(self, obs: Observation, target: int, robots_pred: FloatArray | None = None) -> Solution:
        """Solve the MPC with the tight box (δ⁻) on ``target`` and δ⁺ on the others, (22).

        ``robots_pred``: the robots' predicted models r_im(t_{k+1..k+N}) (N, N_r, 2) of ``obs`` when the caller
        has them already (a fleet's cameras share them), for a lean backend; computed here otherwise."""
        p = self.problem
        if self.search is not None:
            offset = self.search.offset(obs, target)
            self.searching = offset is not None
            if offset is not None:
                obs = Search.shifted(obs, target, offset)
        start = time.perf_counter()
        sol: Solution | None = None
        data: StepData | None = None
        try:
            if self._lean:  # no warm start: the lean backends have no iterations
                pred = (
                    p.predict_robots(obs.robots_model, obs.desired_window, out=self._pred, state=obs.known)
                    if robots_pred is None
                    else robots_pred
                )
                sol = self._backend.solve_step(obs.camera_model, pred, target)  # type: ignore[attr-defined]
            else:
                data = self._data(obs, target)
                sol = self._backend.solve(data, self._warm())
        except Exception:  # a faulty backend costs one step, never the run
            sol = None
        if _failed(sol):
            data = data if data is not None else self._data(obs, target)
            sol = self._recover(data, self._warm(), sol, time.perf_counter() - start)
        assert sol is not None
        self.previous = sol.u
        return sol

    def _data(self, obs: Observation, target: int) -> StepData:
        return self.problem.update(
            obs.k, obs.camera_model, obs.robots_model, target, obs.desired_window, state=obs.known
        )

    def _warm(self) -> FloatArray | None:
        """The previous plan shifted by one step (the warm start, and the fallback)."""
        return None if self.previous is None else shift(self.previous)

    def _recover(self, data: StepData, warm: FloatArray | None, failed: Solution | None, elapsed: float) -> Solution:
        """The plan of a step whose backend failed: the second exact backend's, else the fallback."""
        p = self.problem
        kept = 0 if failed is None else failed.status & (Status.TIME_CAP | Status.EVAL_CAP | Status.OVERRUN)
        iterations = 0 if failed is None else failed.iterations
        spent = elapsed if failed is None else failed.solve_time
        name = self.retry_solver
        if name is not None:
            second: Solution | None
            try:
                if self._retry is None or self._retry.name != name:
                    self._retry = make_backend(name, p, p.scenario)
                second = self._retry.solve(data, warm)
            except Exception:
                second = None
            if not _failed(second):
                assert second is not None
                return finish(
                    p,
                    data,
                    second.u,
                    solve_time=spent + second.solve_time,
                    status=int(Status.RETRIED | kept | second.status),
                    iterations=iterations + second.iterations,
                    backend=self.solver,
                    inputs=second.inputs,
                )
        fallback = warm if warm is not None else np.zeros((p.horizon, 2))  # clipped to (16) by finish
        return finish(
            p,
            data,
            fallback,
            solve_time=spent,
            status=int(Status.FAILED | Status.FALLBACK | kept),
            iterations=iterations,
            backend=self.solver,
        )


def make(scenario: Scenario, horizon: int, solver: str, selection: SelectionPolicy | None) -> MPCController:
    """The factory of the ``mpc`` controller: the MPC with ``selection``, else the scenario's
    ``[controller] selection`` (rule (20) by default)."""
    if selection is None and scenario.controller.selection != "paper":
        from vsmpc.controllers import make_selection

        selection = make_selection(scenario.controller.selection, scenario)
    return MPCController(scenario, horizon, solver, selection=selection)
