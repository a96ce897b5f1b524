"""The closed loop of a fleet: the world, the fleet's estimator, the assignment and one MPC per camera; a replay.

One step k, as one camera's (:mod:`vsmpc.closed_loop`), with every camera in it:

1. every camera measures (9)–(12); the estimator corrects (12), (17) and predicts (19) each camera's view;
2. the assignment gives each camera a target (:mod:`vsmpc.fleet.assignment`); camera c's own landmark need
   flies to the landmark whose viewpoint is nearest to its model (chosen when it takes the landmark and kept
   until it sees one); each camera's MPC (the paper's problem over its view: its boxes, its landmark, every
   robot) plans its commands, with the search's offset when it searches; the robots' law (8) gives their inputs;
3. the world moves (1); the estimator propagates (3), (18).

``FleetLoop(fleet, seed=0).run()`` then ``.log()``; ``reset(seed=)`` and ``step(targets=)`` as Gymnasium's
contract (``targets``: one target per camera overriding the assignment, the PettingZoo environment's actions).
``run()`` from a run's start goes through the compiled fleet loop (:mod:`vsmpc.fleet.engine`) where it runs the
fleet's models (``engine="auto"``, the default; ``"python"`` forces these steps); the log is the same bit for bit.
"""

from __future__ import annotations

import dataclasses
import functools
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.controllers.base import Observation
from vsmpc.controllers.mpc import MPCController
from vsmpc.controllers.search import Search
from vsmpc.errors import InputError
from vsmpc.fleet.assignment import FleetAssignment, make_assignment
from vsmpc.fleet.estimation import make_fleet_estimator
from vsmpc.fleet.log import FleetLog, FleetReplay, read_fleet_run
from vsmpc.fleet.scenario import FleetScenario, check_fleet_memory, compiled_refusal, compiled_refused, fleet_horizon
from vsmpc.fleet.world import FleetModels, FleetNoise, FleetWorld, LoggedFleet, draw_fleet_noise
from vsmpc.noise import check_seed
from vsmpc.scenario import MAX_STEPS

FloatArray = NDArray[np.float64]


class FleetLoop:
    """A fleet's closed loop, one step at a time.

    Args:
        fleet: the fleet scenario.
        horizon: N (default: the scenario's, :func:`fleet_horizon`).
        solver: each camera's MPC backend (``dp`` by default, ``qp``).
        seed: the run's noise seed. steps: K (default: the scenario's).
        assignment: ``paper``, ``lookahead``, ``round-robin`` or ``greedy`` (default: the scenario's
            ``[controller] selection``).
        estimator: ``paper`` or ``kalman`` (default: the scenario's).
        world: the measurement source (default: the simulated world).
    """

    def __init__(
        self,
        fleet: FleetScenario,
        *,
        horizon: int | None = None,
        solver: str | None = None,
        seed: int = 0,
        steps: int | None = None,
        assignment: str | None = None,
        estimator: str | None = None,
        world: Any = None,
        engine: str = "auto",
    ) -> None:
        if engine not in ("auto", "compiled", "python"):
            raise InputError("engine", engine, "unknown engine (known: auto, compiled, python)")
        if not isinstance(fleet, FleetScenario):
            raise InputError("scenario", fleet, "expected a FleetScenario")
        f = fleet
        n = fleet_horizon(f) if horizon is None else horizon
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError("horizon", n, "must be an integer >= 1")
        k_steps = f.steps if steps is None else steps
        if isinstance(k_steps, bool) or not isinstance(k_steps, (int, np.integer)) or not 1 <= k_steps <= MAX_STEPS:
            raise InputError("steps", k_steps, f"must be an integer from 1 to {MAX_STEPS}")
        check_seed(seed)
        self.fleet, self.horizon, self.steps = f, int(n), int(k_steps)
        self.solver = solver or "dp"
        from vsmpc.validation import check_runnable

        check_fleet_memory(f, self.steps, self.horizon, self.solver)  # before any camera's paths are computed
        for c in range(f.n_cameras):  # every camera's problem runnable (its field named as the fleet's)
            try:
                table = check_runnable(f.view(c), self.horizon, self.steps, self.solver)
            except InputError as exc:
                from vsmpc.fleet.scenario import _renamed

                raise _renamed(exc, c, None) from None
        self.desired = table
        """r_i*(t_k), k = 0 … K+N−1 [m], (K+N, N_r, 2)."""
        self.models = FleetModels(f)
        self.world = FleetWorld(f, self.models) if world is None else world
        """The source of measurements: the simulated :class:`~vsmpc.fleet.world.FleetWorld`, or anything with its
        ``reset(noise)``, ``measure(k)``, ``apply(k, u_cameras, u_robots, inputs)`` and ``cameras``/``robots``
        (a run's log: :func:`replay_fleet`)."""
        self.estimator = make_fleet_estimator(estimator or f.estimator.kind, f, self.models)
        self.assignment_name = assignment or f.controller.selection
        self.assignment = make_assignment(self.assignment_name, f, self.desired)
        quiet = dataclasses.replace(f.controller, search=False)  # the search is the assignment's, per camera
        self.controllers = [
            [
                MPCController(f.view(c, lm).with_(controller=quiet), self.horizon, self.solver)
                for lm in range(f.n_landmarks)
            ]
            for c in range(f.n_cameras)
        ]
        self.landmark_positions = np.array(f.landmarks, dtype=float)
        self._viewpoints = [
            self.landmark_positions + self.assignment.viewpoints[c][0].centre for c in range(f.n_cameras)
        ]
        """Each landmark's viewpoint for camera c [m], (N_l, 2): where c sees it through its view's centre."""
        self.seed = seed
        self.engine_name = engine
        self._compiled: Any = None
        self._nominal: NDArray[Any] | None = None
        """The robots' nominal loops of the last log (they depend on the desired paths alone)."""
        self.reset(seed=seed)
        if engine == "compiled":
            _ = self.engine  # what the compiled fleet loop does not run: an InputError now

    # ------------------------------------------------------------------ state
    @property
    def done(self) -> bool:
        return self.k >= self.steps

    def reset(self, *, seed: int | None = None, noise: FleetNoise | None = None) -> list[Observation]:
        """A new run from t_0 with the noise of ``seed`` (or ``noise``); returns each camera's first view."""
        f = self.fleet
        if noise is None:
            self.seed = self.seed if seed is None else check_seed(seed)
            noise = draw_fleet_noise(self.seed, self.steps, f.n_cameras, f.n_robots, f.n_landmarks)
        self.noise = noise
        self.world.reset(noise)
        self.estimator.reset()
        self.assignment.reset()
        for row in self.controllers:
            for ctrl in row:
                ctrl.reset()
        self.k = 0
        self.targets = [-1] * f.n_cameras
        self.landmark = [self._nearest(c, f.cameras[c].position) for c in range(f.n_cameras)]
        self._log = _empty(self.steps, f.n_cameras, f.n_robots, f.n_landmarks)
        self._wall = 0.0
        self._observe()
        return self.views

    def _nearest(self, c: int, where: Any) -> int:
        """The landmark whose viewpoint is nearest (∞-norm) to ``where``, the lowest index on a tie."""
        if self.landmark_positions.shape[0] == 1:
            return 0
        vp = self._viewpoints[c]
        return int(np.abs(vp - np.asarray(where, dtype=float)).max(axis=1).argmin())

    def _observe(self) -> None:
        k, f, log, est = self.k, self.fleet, self._log, self.estimator
        m = self.world.measure(k)
        est.correct(m)
        unc, thr = est.views()
        pred = est.predict(self.horizon)
        seen = est.seen_views()
        growth = est.growth()
        window = self.desired[k : k + self.horizon]
        self.views = [
            Observation(
                k,
                est.cameras_model[c],
                est.robots_model,
                unc[c],
                pred[c],
                thr[c],
                seen[c],
                window,
                growth[c],
                m.known[c],
            )
            for c in range(f.n_cameras)
        ]
        log["cameras"][k], log["cameras_model"][k] = self.world.cameras, est.cameras_model
        log["robots"][k], log["robots_model"][k] = self.world.robots, est.robots_model
        log["uncertainty"][k], log["covariance"][k] = est.uncertainty, est.covariance
        log["uncertainty_views"][k], log["uncertainty_predicted"][k] = unc, pred
        log["seen_landmarks"][k], log["seen_robots"][k] = m.seen_landmarks, m.seen_robots
        log["measurement_landmarks"][k], log["measurement_robots"][k] = m.landmarks, m.robots
        log["measurement_sigma"][k] = m.sigma

    # ------------------------------------------------------------------ one step
    def step(self, targets: Any = None) -> list[int]:
        """Run step k (each camera to its assigned target, or to ``targets[c]``) and observe step k+1; returns the
        targets flown to."""
        if self.done:
            raise RuntimeError("the run is over: call reset() to start another")
        start = time.perf_counter()
        f, k, log, views = self.fleet, self.k, self._log, self.views
        # the landmark each camera's own need would fly to if taken now: the one it flies to while it does, else
        # the nearest; the assignment plans its legs with the landmark the camera would then fly to
        ahead = [
            self.landmark[c]
            if self.targets[c] == 0 and not views[c].seen[0]
            else self._nearest(c, views[c].camera_model)
            for c in range(f.n_cameras)
        ]
        if targets is None:
            chosen = self.assignment.assign(views, ahead)
        else:
            if isinstance(targets, (str, bytes)) or not hasattr(targets, "__len__") or len(targets) != f.n_cameras:
                raise InputError("targets", targets, f"expected one target per camera ({f.n_cameras})")
            chosen = [self._check(c, t) for c, t in enumerate(targets)]
        for c, j in enumerate(chosen):  # the landmark a camera's own need flies to: nearest, kept while flown to
            if j == 0:
                self.landmark[c] = ahead[c]
        self.targets = list(chosen)
        if targets is None:
            offsets = self.assignment.offsets(views, self.landmark, chosen)
        else:  # given targets: the search of each camera's whole view (the paper assignment's, the same for it)
            offsets = FleetAssignment.offsets(self.assignment, views, self.landmark, chosen)
        means = np.empty((f.n_cameras, 2))
        applied = np.empty((f.n_cameras, 2))
        inputs: list[dict[str, float]] = []
        shared = None  # the robots' predicted models: the same for every camera whose robots are not shifted
        for c, j in enumerate(chosen):
            off = offsets[c]
            obs = views[c] if off is None else Search.shifted(views[c], j, off)
            ctrl = self.controllers[c][self.landmark[c]]
            pred = None
            if ctrl.lean and (offsets[c] is None or j == 0):
                if shared is None:
                    shared = ctrl.problem.predict_robots(obs.robots_model, obs.desired_window, state=obs.known)
                pred = shared
            sol = ctrl.plan(obs, j, pred)
            mean, _, app = self.models.cameras[c].actuate(obs.known, sol.u[0])
            means[c], applied[c] = mean, app
            first = {name: plan[0] for name, plan in sol.inputs.items()}
            inputs.append(self.models.sensors[c][0].advance(obs.known, first)[1])
            log["solve_time"][k, c], log["solver_status"][k, c] = sol.solve_time, sol.status
            log["violation"][k, c] = sol.violation
        u_robots = self.models.robots.control(self.desired[k], self.estimator.robots_model, views[0].known)
        self.world.apply(k, applied, u_robots, inputs)
        self.estimator.propagate(means, u_robots)
        log["assigned"][k], log["landmark_used"][k], log["u_cameras"][k] = chosen, self.landmark, means
        log["search"][k] = [o is not None for o in offsets]
        self.k += 1
        if not self.done:
            self._observe()
        self._wall += time.perf_counter() - start
        return list(chosen)

    def _check(self, c: int, t: Any) -> int:
        from vsmpc.agent import check_target

        return check_target(t, self.fleet.n_robots + 1, f"targets[{c}]")

    @property
    def engine(self) -> str:
        """The engine :meth:`run` uses from a run's start: ``compiled`` (:mod:`vsmpc.fleet.engine`) where it
        runs the loop's models and ``engine`` is not ``python``, else ``python``."""
        if self.engine_name == "python":
            return "python"
        from vsmpc.compiled import NUMBA_ERROR

        why = compiled_refusal(self.fleet, self.solver, self.estimator.name)
        if NUMBA_ERROR is not None:
            why = f"anything: numba cannot be imported ({NUMBA_ERROR})"
        elif why is None and type(self.world) is not FleetWorld:
            why = "a world other than the simulated one (a log's)"
        if why is not None:
            if self.engine_name == "compiled":
                raise compiled_refused(why)
            return "python"
        return "compiled"

    def run(self, progress: Any = None, *, copy: bool = True) -> FleetLog:
        """Run the remaining steps (``progress(k)`` after each) and return the log (``copy``: as :meth:`log`).
        From a run's start the compiled fleet engine runs it where it can (:attr:`engine`; the same log bit for
        bit)."""
        if self.k == 0 and self.engine == "compiled":  # a run from its start (every step advances k)
            from vsmpc.fleet.engine import CompiledFleet

            if self._compiled is None:
                self._compiled = CompiledFleet(self)
            start = time.perf_counter()
            if self._compiled.run(progress):
                self._wall += time.perf_counter() - start
                return self.log(copy=copy)
            self.reset(noise=self.noise)  # a plan that is not finite: the Python loop runs the run again
        while not self.done:
            self.step()
            if progress is not None:
                progress(self.k - 1)
        return self.log(copy=copy)

    def log(self, *, copy: bool = True) -> FleetLog:
        """The log of the steps done so far. ``copy=False``: the step arrays are views of the loop's own, valid
        until its next reset (for a caller that reads them at once, as a sweep's metrics do: no 2.5 MB copy a
        ``fleet`` run)."""
        k, f = self.k, self.fleet
        desired = self.desired[:k]
        if self._nominal is None or self._nominal.shape[0] != k:  # the desired paths alone set it
            self._nominal = self.models.robots.nominal(desired)
        arrays: dict[str, NDArray[Any]] = {
            "t": f.tau * np.arange(k),
            "landmarks": self.landmark_positions.copy(),
            "robots_desired": desired.copy() if copy else desired,
            "robots_nominal": self._nominal.copy() if copy else self._nominal,
            "threshold": self.estimator.thresholds.copy(),
            "threshold_views": self.estimator.views()[1].copy(),
            **{name: a[:k].copy() if copy else a[:k] for name, a in self._log.items()},
        }
        return FleetLog(
            fleet=f,
            horizon=self.horizon,
            solver=self.solver,
            seed=self.seed,
            arrays=arrays,
            wall_time=self._wall,
            assignment=self.assignment_name,
            estimator=self.estimator.name,
            shares=[list(s) for s in getattr(self.assignment, "shares", [])],
        )


def _empty(k: int, nc: int, nr: int, nl: int) -> dict[str, NDArray[Any]]:
    return {
        "cameras": np.empty((k, nc, 2)),
        "cameras_model": np.empty((k, nc, 2)),
        "u_cameras": np.empty((k, nc, 2)),
        "robots": np.empty((k, nr, 2)),
        "robots_model": np.empty((k, nr, 2)),
        "uncertainty": np.empty((k, nc + nr)),
        "uncertainty_views": np.empty((k, nc, nr + 1)),
        "uncertainty_predicted": np.empty((k, nc, nr + 1)),
        "covariance": np.empty((k, nc + nr, 2, 2)),
        "assigned": np.empty((k, nc), dtype=np.int64),
        "landmark_used": np.empty((k, nc), dtype=np.int64),
        "seen_landmarks": np.empty((k, nc, nl), dtype=bool),
        "seen_robots": np.empty((k, nc, nr), dtype=bool),
        "measurement_landmarks": np.empty((k, nc, nl, 2)),
        "measurement_robots": np.empty((k, nc, nr, 2)),
        "measurement_sigma": np.empty((k, nc)),
        "solve_time": np.empty((k, nc)),
        "solver_status": np.empty((k, nc), dtype=np.int64),
        "violation": np.empty((k, nc)),
        "search": np.empty((k, nc), dtype=bool),
    }


# ----------------------------------------------------------------------------------------
# One run of a sweep, in a worker (vsmpc.fleet.sweep)


def run_fleet_metrics(task: Any) -> dict[str, Any]:
    """:func:`vsmpc.fleet.log.fleet_metrics` of one fleet task (what :func:`vsmpc.sweep.run_metrics` returns for a
    fleet; :func:`vsmpc.sweep.run_row` moves its wall-clock entries to ``timing``)."""
    from vsmpc.fleet.log import fleet_metrics

    return fleet_metrics(run_fleet_log(task, copy=False))


def run_fleet_log(task: Any, *, copy: bool = True) -> FleetLog:
    """The log of one fleet task (a :class:`vsmpc.sweep.Task`): the worker's loop of the cell, reset to the
    task's seed (``copy=False``: views of the loop's arrays, valid until its next run: :meth:`FleetLoop.log`)."""
    if not isinstance(task.scenario, FleetScenario):
        raise InputError("scenario", task.scenario, "expected a FleetScenario")
    loop = _fleet_loop(task.scenario, task.horizon, task.solver, task.steps, task.engine, threading.get_ident())
    loop.reset(seed=task.seed)
    return loop.run(copy=copy)


@functools.lru_cache(maxsize=8)
def _fleet_loop(
    fleet: FleetScenario, horizon: int, solver: str, steps: int | None, engine: str, thread: int
) -> FleetLoop:
    """The cell's fleet loop of this thread (never shared between two Dask tasks running at once)."""
    return FleetLoop(fleet, horizon=horizon, solver=solver, steps=steps, engine=engine)


# ----------------------------------------------------------------------------------------
# A replay: a run's logged measurements fed to a fresh fleet agent


def replay_fleet(source: FleetLog | str | Path) -> FleetReplay:
    """Feed a fleet run (a :class:`FleetLog` or a fleet run folder) back to a fresh fleet agent."""
    if isinstance(source, (str, Path)):
        source = read_fleet_run(source)
    if not isinstance(source, FleetLog):
        raise InputError("source", source, "expected a FleetLog or a fleet run folder")
    a = source.arrays
    if source.fleet.estimator.kind != source.estimator:
        fleet = source.fleet.with_(estimator=source.fleet.estimator.__class__(kind=source.estimator))
    else:
        fleet = source.fleet
    steps = int(a["t"].size)
    loop = FleetLoop(
        fleet,
        horizon=source.horizon,
        solver=source.solver,
        seed=source.seed,
        steps=steps,
        assignment=source.assignment,
        world=LoggedFleet(a),
    )
    return FleetReplay(loop.run(), source)
