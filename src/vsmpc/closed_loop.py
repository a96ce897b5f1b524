"""The steppable closed loop: world, estimator and controller, each stepped once per step.

One step k (docs/interpretation.md §1):

1. the world measures (9)–(11) and the estimator corrects the models in view (12), (17); the log
   records the state here, after correction, and :attr:`ClosedLoop.observation` shows it;
2. the estimator predicts the uncertainties N steps ahead (19);
3. the controller's selection policy picks a target ((20) for the paper's MPC), unless the step
   overrides it;
4. the controller plans the camera velocities for it (the MPC (13)–(16), (21) with tolerances
   (22)), unless the step overrides the velocity; the first velocity is applied;
5. the robots' law (8) computes their inputs from the corrected models;
6. the world moves the real states with noise (1), the estimator its models (3) and
   uncertainties (18).

Usage::

    loop = ClosedLoop(paper_scenario(), horizon=22, seed=0)   # solver "dp", the default
    while not loop.done:
        loop.step()
    log = loop.log()   # equal, array by array, to simulate(...) with the same arguments

``reset(seed=...)`` starts a new run with the noise of another seed (as Gymnasium's ``reset``);
``step(target=j)`` flies to target j this step instead of the policy's choice, and
``step(velocity=u)`` applies the camera velocity u (clipped to (16)) without asking the controller.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends import DEFAULT_SOLVER
from vsmpc.controllers import Controller, Observation, SelectionPolicy, make_controller
from vsmpc.errors import InputError
from vsmpc.estimators import Estimator, make_estimator
from vsmpc.horizon import resolve
from vsmpc.noise import Noise, draw_noise
from vsmpc.runlog import RunLog
from vsmpc.scenario import Scenario
from vsmpc.sensing import AltitudeCamera, sensor_model
from vsmpc.solution import Solution
from vsmpc.validation import check_runnable
from vsmpc.vehicles import camera_model, robot_model
from vsmpc.world import World

FloatArray = NDArray[np.float64]

NO_TARGET = -1
"""``selected`` of a step whose velocity was given by the user with no target."""


@dataclass(frozen=True, slots=True)
class StepRecord:
    """What one :meth:`ClosedLoop.step` did.

    Attributes:
        k: the step's index.
        target: the target flown to (``NO_TARGET`` for a velocity override without a target).
        u_camera: the applied camera velocity [m/s], (2,).
        solution: the controller's plan (None when the velocity was overridden).
    """

    k: int
    target: int
    u_camera: FloatArray
    solution: Solution | None


class ClosedLoop:
    """The paper's closed loop, one step at a time.

    Args:
        scenario: the scenario (validated).
        horizon: prediction horizon N (default: the scenario's, ``"auto"`` by (27)).
        solver: the MPC backend (``dp``, the default, ``qp``, ``cobyla``), for the ``mpc`` controller.
        seed: seed of the run's noise (common random numbers).
        steps: number of steps K (default: the scenario's).
        noise: standard normal draws to use instead of those of ``seed``.
        controller: a controller name (``mpc``, ``round-robin``, ``greedy``) or object.
        selection: a selection policy name or object replacing the controller's own.
        estimator: an estimator name (``paper``, ``kalman``) or object (default: the scenario's
            ``[estimator] kind``).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        horizon: int | None = None,
        solver: str = DEFAULT_SOLVER,
        seed: int | None = 0,
        steps: int | None = None,
        noise: Noise | None = None,
        controller: Controller | str | None = None,
        selection: SelectionPolicy | str | None = None,
        estimator: Estimator | str | None = None,
    ) -> None:
        s = scenario
        n = resolve(s) if horizon is None else horizon
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError("horizon", n, "must be an integer >= 1")
        k_steps = s.steps if steps is None else steps
        if isinstance(k_steps, bool) or not isinstance(k_steps, (int, np.integer)) or k_steps < 1:
            raise InputError("steps", k_steps, "must be an integer >= 1")
        desired = check_runnable(s, int(n), int(k_steps), solver if controller in (None, "mpc") else "baseline")
        self.scenario = s
        self.horizon = int(n)
        self.steps = int(k_steps)
        self.camera_vehicle = camera_model(s)
        self.robot_vehicles = robot_model(s)
        self.sensor = sensor_model(s)
        self.world = World(s, self.camera_vehicle, self.robot_vehicles, self.sensor)
        if estimator is None or isinstance(estimator, str):
            name = s.estimator.kind if estimator is None else estimator
            self.estimator: Estimator = make_estimator(name, s, self.camera_vehicle, self.robot_vehicles)
        else:
            self.estimator = estimator
        if controller is None or isinstance(controller, str):
            self.controller: Controller = make_controller(controller or "mpc", s, self.horizon, solver, selection)
        else:
            self.controller = controller
        self.desired = desired
        """r_i*(t_k) for k = 0 … K+N−1 [m], (K+N, N_r, 2): sampled once, shared by the MPC and the robots."""
        self.seed = seed
        self.noise: Noise | None = None
        self.reset(seed=seed, noise=noise)

    # ------------------------------------------------------------------ state
    @property
    def done(self) -> bool:
        """True once all K steps have run."""
        return self.k >= self.steps

    @property
    def observation(self) -> Observation:
        """The state of step k after its correction (what the controller is given)."""
        if self._obs is None:
            raise RuntimeError("the run is over: call reset() to start another")
        return self._obs

    def reset(self, *, seed: int | None = None, noise: Noise | None = None) -> Observation:
        """Start a run again from t_0: with ``noise``, with the draws of ``seed``, or (neither) with
        the same noise as the last run. Returns the first observation."""
        if noise is not None:
            self.noise = noise
        elif seed is not None or self.noise is None:
            self.seed = 0 if seed is None else seed
            self.noise = draw_noise(self.seed, self.steps, self.scenario.n_robots)
        self.world.reset(self.noise)
        self.estimator.reset()
        self.controller.reset()
        self.k = 0
        v0 = self.camera_vehicle.start_velocity
        self.camera_velocity = None if v0 is None else v0.copy()
        """v(t_k) [m/s] of a double-integrator camera (a known state), else None."""
        self._log = _empty_log(self.steps, self.scenario.n_robots, self._extras())
        self._wall = 0.0
        start = time.perf_counter()
        self._observe()
        self._wall += time.perf_counter() - start
        return self.observation

    def _observe(self) -> None:
        """Measure and correct at t_k, record the state, predict (19): the observation of step k."""
        k, est, log = self.k, self.estimator, self._log
        seen = est.correct(self.world.measure(k))
        log["camera"][k], log["camera_model"][k] = self.world.camera, est.camera_model
        log["robots"][k], log["robots_model"][k] = self.world.robots, est.robots_model
        log["uncertainty"][k], log["seen"][k], log["covariance"][k] = est.uncertainty, seen, est.covariance
        if "robots_heading" in log:
            log["robots_heading"][k] = self.world.headings
        if "camera_velocity" in log:
            log["camera_velocity"][k] = self.camera_velocity
        if "altitude" in log:
            log["altitude"][k] = self.world.altitude
        predicted = est.predict(self.horizon)
        self._obs = Observation(k, est.camera_model, est.robots_model, est.uncertainty, predicted,
                                est.thresholds, seen, self.desired[k : k + self.horizon],
                                self.camera_velocity, est.robots_heading, self.world.altitude,
                                getattr(est, "growth", None))

    def _extras(self) -> tuple[str, ...]:
        """The log arrays the models beyond the paper's add (none for the paper's)."""
        extras = []
        if self.camera_velocity is not None:
            extras += ["camera_velocity", "camera_acceleration"]
        if self.robot_vehicles.has_heading:
            extras += ["robots_heading", "robots_input"]
        if isinstance(self.sensor, AltitudeCamera):
            extras += ["altitude", "climb_rate"]
        return tuple(extras)

    # ------------------------------------------------------------------ one step
    def step(self, *, target: int | None = None, velocity: Any = None) -> StepRecord:
        """Run step k and observe step k+1.

        Args:
            target: fly to this target (0 the landmark, i robot i) instead of the policy's choice.
            velocity: apply this camera velocity [m/s] (clipped to (16)) instead of the controller's
                plan; ``selected`` is then ``target``, or ``NO_TARGET`` without one.
        """
        if self.done:
            raise RuntimeError("the run is over: call reset() to start another")
        start = time.perf_counter()
        obs, k, log = self.observation, self.k, self._log
        if target is not None:
            target = self._check_target(target)
        sol: Solution | None = None
        if velocity is None:
            j = self.controller.select(obs) if target is None else target
            sol = self.controller.plan(obs, j)
            uc = sol.u[0]
            if self.camera_velocity is not None:  # a double integrator: the plan is accelerations
                uc, self.camera_velocity, accel = self.camera_vehicle.actuate(self.camera_velocity, uc)
                log["camera_acceleration"][k] = accel
            log["solve_time"][k], log["solver_status"][k], log["iterations"][k] = sol.solve_time, sol.status, \
                sol.iterations
            log["objective"][k], log["violation"][k] = sol.objective, sol.violation
        else:
            j = NO_TARGET if target is None else target
            if self.camera_velocity is not None:
                raise InputError("velocity", velocity, "a double-integrator camera takes its plan's accelerations; "
                                 "step(target=...) flies to a target")
            uc = self._check_velocity(velocity)
            log["solve_time"][k], log["solver_status"][k], log["iterations"][k] = 0.0, 0, 0
            log["objective"][k], log["violation"][k] = np.nan, np.nan
        ui = self.robot_vehicles.control(self.desired[k], obs.robots_model, obs.robots_heading)  # law (8)
        altitude = None
        if isinstance(self.sensor, AltitudeCamera):
            assert self.world.altitude is not None
            w = 0.0 if sol is None or sol.climb is None else float(sol.climb[0])
            altitude, log["climb_rate"][k] = self.sensor.climb(self.world.altitude, w)
        if "robots_input" in log:
            log["robots_input"][k] = ui
        self.world.advance(k, uc, ui, altitude)
        self.estimator.propagate(uc, ui)
        log["uncertainty_predicted"][k], log["selected"][k], log["u_camera"][k] = obs.uncertainty_predicted, j, uc
        log["search"][k] = sol is not None and self.controller.searching
        self.k += 1
        if self.done:
            self._obs = None
        else:
            self._observe()
        self._wall += time.perf_counter() - start
        return StepRecord(k, j, uc, sol)

    def _check_target(self, target: int) -> int:
        n = self.scenario.n_robots + 1
        if isinstance(target, bool) or not isinstance(target, (int, np.integer)) or not 0 <= target < n:
            raise InputError("target", target, f"must be an integer from 0 (landmark) to {n - 1}")
        return int(target)

    def _check_velocity(self, velocity: Any) -> FloatArray:
        try:
            u = np.asarray(velocity, dtype=float)
        except (TypeError, ValueError):
            u = np.full(1, np.nan)
        if u.shape != (2,) or not np.all(np.isfinite(u)):
            raise InputError("velocity", velocity, "expected a finite pair [u_x, u_y] in m/s")
        return np.clip(u, self.camera_vehicle.velocity_min, self.camera_vehicle.velocity_max)

    # ------------------------------------------------------------------ the log
    def log(self) -> RunLog:
        """The run log of the steps done so far (all K once :attr:`done`)."""
        k, s = self.k, self.scenario
        desired = self.desired[:k]
        arrays: dict[str, NDArray[Any]] = {
            "t": s.tau * np.arange(k),
            "landmark": np.array(s.landmark, dtype=float),
            "robots_desired": desired.copy(),
            "robots_nominal": self.robot_vehicles.nominal(desired),
            "threshold": self.estimator.thresholds.copy(),
            "n_min": self.estimator.n_min.copy(),
            **{name: a[:k].copy() for name, a in self._log.items()},
        }
        c = self.controller
        return RunLog(scenario=s, horizon=self.horizon, solver=c.solver, seed=self.seed, arrays=arrays,
                      wall_time=self._wall, controller=c.name)


_EXTRA_SHAPES: dict[str, tuple[int | str, ...]] = {
    "camera_velocity": (2,), "camera_acceleration": (2,), "robots_heading": ("nr",), "robots_input": ("nr", 2),
    "altitude": (), "climb_rate": ()}
"""The shapes (after K) of the log arrays the models beyond the paper add ("nr": N_r)."""


def _empty_log(steps: int, n_robots: int, extras: tuple[str, ...] = ()) -> dict[str, NDArray[Any]]:
    k, nr = steps, n_robots
    more = {name: np.empty((k, *(nr if d == "nr" else int(d) for d in _EXTRA_SHAPES[name]))) for name in extras}
    return {**_base_log(k, nr), **more}


def _base_log(k: int, nr: int) -> dict[str, NDArray[Any]]:
    return {
        "camera": np.empty((k, 2)),
        "camera_model": np.empty((k, 2)),
        "robots": np.empty((k, nr, 2)),
        "robots_model": np.empty((k, nr, 2)),
        "u_camera": np.empty((k, 2)),
        "uncertainty": np.empty((k, nr + 1)),
        "uncertainty_predicted": np.empty((k, nr + 1)),
        "covariance": np.empty((k, nr + 1, 2, 2)),
        "selected": np.empty(k, dtype=np.int64),
        "seen": np.empty((k, nr + 1), dtype=bool),
        "solve_time": np.empty(k),
        "solver_status": np.empty(k, dtype=np.int64),
        "objective": np.empty(k),
        "violation": np.empty(k),
        "iterations": np.empty(k, dtype=np.int64),
        "search": np.empty(k, dtype=bool),
    }
