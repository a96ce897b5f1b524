"""The steppable closed loop: the simulated world and the agent, each called once per step, and the log.

One step k (docs/interpretation.md §1) is three calls and a record:

1. ``world.measure(k)`` (9)–(11) and ``agent.observe(k, measurement)``: the estimator corrects the
   models in view (12), (17) and predicts the uncertainties N steps ahead (19); the log records
   the state here, after correction, and :attr:`ClosedLoop.observation` shows it;
2. ``agent.act(observation)``: the controller's selection policy picks a target ((20) for the
   paper's MPC) unless the step overrides it, the controller plans the camera's commands for it
   (the MPC (13)–(16), (21) with tolerances (22)) unless the step overrides the velocity, and the
   robots' law (8) gives their inputs from the corrected models;
3. ``world.apply(command)`` moves the real states with noise (1), and ``agent.propagate(command)``
   the models (3) and uncertainties (18).

The agent (:class:`~vsmpc.agent.Agent`) never reads the world: what it needs travels in the
measurement (:mod:`vsmpc.messages`), so the same agent runs on a replayed log or on hardware.

Usage::

    loop = ClosedLoop(paper_scenario(), horizon=22, seed=0)   # solver "dp", the default
    while not loop.done:
        loop.step()
    log = loop.log()   # equal, array by array, to simulate(...) with the same arguments

``reset(seed=...)`` starts a new run with the noise of another seed (as Gymnasium's ``reset``);
``step(target=j)`` flies to target j this step instead of the policy's choice, and
``step(velocity=u)`` applies the camera velocity u (clipped to (16)) without asking the controller;
``run()`` runs the remaining steps.

Where it supports the loop's models, estimator, controller and policy, the loop runs on the compiled
engine (:mod:`vsmpc.engine`): the same step as one compiled function, the same log bit for bit;
``engine="python"`` forces these objects' own calls, ``engine="compiled"`` refuses a loop the engine
cannot run.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.agent import NO_TARGET, Agent, check_parts, check_target
from vsmpc.controllers import Controller, Observation, SelectionPolicy
from vsmpc.engine import ENGINES, CompiledLoop
from vsmpc.engine import refusal as engine_refusal
from vsmpc.errors import InputError
from vsmpc.estimators import Estimator
from vsmpc.horizon import resolve
from vsmpc.layout import Layout
from vsmpc.messages import Command, Measurement
from vsmpc.models import camera_model, log_arrays, robot_model, sensor_model
from vsmpc.models.spec import LogArray
from vsmpc.noise import Noise, check_seed, draw_noise
from vsmpc.runlog import RunLog
from vsmpc.scenario import MAX_STEPS, Scenario
from vsmpc.solution import Solution
from vsmpc.validation import check_runnable
from vsmpc.world import World

FloatArray = NDArray[np.float64]

__all__ = ["NO_TARGET", "ClosedLoop", "StepRecord", "as_scenario"]


def as_scenario(scenario: Any, field: str = "scenario") -> Scenario:
    """``scenario`` itself, or the scenario a name or path names (:func:`vsmpc.load`: ``"paper"``,
    ``"crowd"``, a TOML file), as the command line reads it; anything else is an InputError naming ``field``."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, os.PathLike)):
        from vsmpc.scenario_file import load

        return load(scenario)
    problem = "expected a Scenario, the name of a packaged scenario (paper, crowd, ...) or a scenario file"
    raise InputError(field, scenario, problem + (" (got None)" if scenario is None else ""))


def _check_noise(noise: Any, steps: int, n_robots: int) -> Noise:
    """``noise`` if it is a :class:`~vsmpc.noise.Noise` of K steps and N_r robots (its draws are checked when
    it is built), else InputError naming ``noise``."""
    if not isinstance(noise, Noise):
        raise InputError("noise", noise, "expected a vsmpc.noise.Noise (camera, robots, measurements draws)")
    expected = {"camera": (steps, 2), "robots": (steps, n_robots, 2), "measurements": (steps, n_robots + 1, 2)}
    for name, shape in expected.items():
        got = getattr(noise, name).shape
        if got != shape:
            raise InputError(f"noise[{name}]", got, f"expected shape {shape} (K = {steps} steps, N_r = {n_robots})")
    return noise


@dataclass(frozen=True, slots=True)
class StepRecord:
    """What one :meth:`ClosedLoop.step` did.

    Attributes:
        k: the step's index.
        target: the target flown to (``NO_TARGET`` for a velocity override without a target).
        u_camera: the applied camera velocity [m/s], (2,).
        solution: the controller's plan (None when the velocity was overridden).
        command: the agent's whole command of the step.
    """

    k: int
    target: int
    u_camera: FloatArray
    solution: Solution | None
    command: Command | None = None


class ClosedLoop:
    """The paper's closed loop, one step at a time.

    Every argument is checked here, once: a wrong type or value is an :class:`~vsmpc.errors.InputError`
    naming the argument and the value, before anything runs.

    Args:
        scenario: the scenario (validated), or the name of a packaged one or a scenario file (as
            :func:`vsmpc.load` reads it).
        horizon: prediction horizon N (default: the scenario's; ``"auto"`` by (27)).
        solver: the MPC backend (``dp``, ``qp``, ``cobyla``), for the ``mpc`` controller; by default the
            command line's choice, ``dp``, or ``qp`` for models ``dp`` cannot fly (a double integrator, a
            chosen altitude).
        seed: seed of the run's noise (common random numbers).
        steps: number of steps K (default: the scenario's).
        noise: standard normal draws to use instead of those of ``seed`` (a :class:`~vsmpc.noise.Noise`
            of K steps and the scenario's robots).
        controller: a controller name (``mpc``, ``round-robin``, ``greedy``) or object.
        selection: a selection policy name or object replacing the controller's own.
        estimator: an estimator name (``paper``, ``kalman``, ``oracle``) or object (default: the
            scenario's ``[estimator] kind``).
        engine: ``auto`` (the compiled engine where it supports the loop, the default), ``compiled``
            or ``python`` (:mod:`vsmpc.engine`).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        horizon: int | None = None,
        solver: str | None = None,
        seed: int | None = 0,
        steps: int | None = None,
        noise: Noise | None = None,
        controller: Controller | str | None = None,
        selection: SelectionPolicy | str | None = None,
        estimator: Estimator | str | None = None,
        engine: str = "auto",
    ) -> None:
        s = as_scenario(scenario)
        if not isinstance(engine, str) or engine not in ENGINES:
            raise InputError("engine", engine, f"unknown engine (known: {', '.join(ENGINES)})")
        check_parts(controller, selection, estimator)
        if solver is None:  # as the command line: dp, or qp for models dp cannot fly
            from vsmpc.models import default_solver

            solver = default_solver(s)
        if not isinstance(solver, str):  # a name is checked by the backends' registry when it is built
            from vsmpc.plugins import BACKENDS

            BACKENDS.check(solver, "solver")
        if isinstance(horizon, str) and horizon == "auto":
            n: Any = resolve(s.with_(horizon="auto"))
        else:
            n = resolve(s) if horizon is None else horizon
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError("horizon", n, "must be an integer >= 1 (or 'auto')")
        k_steps = s.steps if steps is None else steps
        if isinstance(k_steps, bool) or not isinstance(k_steps, (int, np.integer)) or k_steps < 1:
            raise InputError("steps", k_steps, "must be an integer >= 1")
        if k_steps > MAX_STEPS:
            raise InputError("steps", k_steps, f"must be <= {MAX_STEPS}")
        if seed is not None:
            check_seed(seed)
        if noise is not None:
            _check_noise(noise, int(k_steps), s.n_robots)
        mpc = controller is None or (isinstance(controller, str) and controller == "mpc")
        desired = check_runnable(s, int(n), int(k_steps), solver if mpc else "baseline")
        self.scenario = s
        self.horizon = int(n)
        self.steps = int(k_steps)
        models = (camera_model(s), robot_model(s), sensor_model(s))
        self.camera_vehicle, self.robot_vehicles, self.sensor = models
        self.world = World(s, models)
        self.agent = Agent(
            s,
            self.horizon,
            desired,
            solver=solver,
            controller=controller,
            selection=selection,
            estimator=estimator,
            models=models,
        )
        self.desired = desired
        """r_i*(t_k) for k = 0 … K+N−1 [m], (K+N, N_r, 2): sampled once, shared by the MPC and the robots."""
        self._extras: tuple[LogArray, ...] = log_arrays(s)
        self._engine: CompiledLoop | None = None
        if engine != "python":
            reason = engine_refusal(self)
            if reason is not None and engine == "compiled":
                raise InputError("engine", engine, f"the compiled engine does not run {reason}: use engine 'python'")
            if reason is None:
                self._engine = CompiledLoop(self)
        self.startup_time = 0.0
        """Seconds spent loading (or, on a first run, compiling) the compiled code before the first step, at the
        last :meth:`reset` or construction (for the compiled loop: its whole reset, with step 0's observation,
        well under a millisecond once loaded): reported apart from the steps' ``wall_time``
        (``summary.json``'s ``startup_time``)."""
        if self._engine is None:
            started = time.perf_counter()
            self.agent.prepare()  # the compiled engine loads its own kernels at reset
            self.startup_time = time.perf_counter() - started
        self.seed = seed
        self.noise: Noise | None = None
        self.reset(seed=seed, noise=noise)

    @property
    def engine(self) -> str:
        """``compiled`` or ``python``: the engine this loop runs on."""
        return "python" if self._engine is None else "compiled"

    @property
    def estimator(self) -> Estimator:
        """The agent's estimator."""
        return self.agent.estimator

    @property
    def controller(self) -> Controller:
        """The agent's controller."""
        return self.agent.controller

    # ------------------------------------------------------------------ state
    @property
    def done(self) -> bool:
        """True once all K steps have run."""
        return self.k >= self.steps

    @property
    def observation(self) -> Observation:
        """The state of step k after its correction (what the controller is given), as read-only views
        (:meth:`~vsmpc.controllers.Observation.read_only`: its arrays are the estimator's)."""
        return self._current().read_only()

    def _current(self) -> Observation:
        if self._obs is None:
            raise RuntimeError("the run is over: call reset() to start another")
        return self._obs

    def reset(self, *, seed: int | None = None, noise: Noise | None = None) -> Observation:
        """Start a run again from t_0: with ``noise``, with the draws of ``seed``, or (neither) with
        the same noise as the last run. Returns the first observation."""
        if noise is not None:
            self.noise = _check_noise(noise, self.steps, self.scenario.n_robots)
        elif seed is not None or self.noise is None:
            self.seed = 0 if seed is None else seed
            self.noise = draw_noise(self.seed, self.steps, self.scenario.n_robots)
        self.world.reset(self.noise)
        self.agent.reset()
        self.k = 0
        self._log = _empty_log(self.steps, self.scenario.n_robots, self._extras)
        self._wall = 0.0
        self._overrides: list[tuple[int | None, Any]] = []
        self._python = self._engine is None
        start = time.perf_counter()
        if self._python:
            self._observe()
        else:
            assert self._engine is not None
            self._engine.reset()
            self._engine.run(self.k)  # loads the compiled run now (no step): no step's time includes it
            self._from_engine()
            self.startup_time = time.perf_counter() - start  # the compiled code's load (or compile), apart
            return self.observation
        self._wall += time.perf_counter() - start
        return self.observation

    def _from_engine(self) -> None:
        """The loop's public state (k, observation, world and estimator attributes) from the engine's arrays."""
        assert self._engine is not None
        self.k = self._engine.k
        self._engine.sync()
        self._obs = None if self.done else self._engine.observation()

    def run(self, progress: Any = None, chunk: int = 25) -> None:
        """Run the remaining steps (``progress(k)`` called after each, in chunks of ``chunk`` steps on the
        compiled engine)."""
        if progress is not None and not callable(progress):
            raise InputError("progress", progress, "expected a function progress(k), or None")
        if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
            raise InputError("chunk", chunk, "must be an integer >= 1")
        while not self.done:
            if self._python:
                record = self.step()
                if progress is not None:
                    progress(record.k)
                continue
            start, k0 = time.perf_counter(), self.k
            assert self._engine is not None
            k_end = self.steps if progress is None else min(self.steps, k0 + chunk)
            failed = self._engine.run(k_end)
            self._overrides.extend([(None, None)] * ((failed if failed >= 0 else k_end) - k0))
            self._wall += time.perf_counter() - start
            if failed >= 0:
                self._to_python(failed)
                continue
            self._from_engine()
            if progress is not None:
                for k in range(k0, k_end):
                    progress(k)

    def _to_python(self, k: int) -> None:
        """The engine met a step it leaves to Python (a plan that is not finite): run the run again on the Python
        loop up to step k, with the same overrides, and go on there."""
        overrides = self._overrides[:k]
        self.agent.prepare()
        self.world.reset(self.noise)  # type: ignore[arg-type]
        self.agent.reset()
        self._python, self.k = True, 0
        self._log = _empty_log(self.steps, self.scenario.n_robots, self._extras)
        self._observe()
        self._overrides = []
        for target, velocity in overrides:
            self.step(target=target, velocity=velocity)

    def _observe(self) -> None:
        """Measure and correct at t_k, record the state, predict (19): the observation of step k."""
        k, log = self.k, self._log
        m = self.world.measure(k)
        self._obs = obs = self.agent.observe(k, m)
        est = self.agent.estimator
        log["camera"][k], log["camera_model"][k] = self.world.camera, obs.camera_model
        log["robots"][k], log["robots_model"][k] = self.world.robots, obs.robots_model
        log["uncertainty"][k], log["seen"][k], log["covariance"][k] = obs.uncertainty, obs.seen, est.covariance
        log["measurement"][k], log["measurement_sigma"][k] = m.values, _sigma(m, self.sensor.sigma)
        for a in self._extras:
            if a.role == "state":
                log[a.name][k] = m.known[a.name]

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
        obs, k, log = self._current(), self.k, self._log
        if target is not None:
            target = self._check_target(target)
        if not self._python:
            return self._engine_step(k, target, velocity, start)
        cmd = self.agent.act(obs, target=target, velocity=velocity)  # checks the policy's answer
        self._overrides.append((target, velocity))
        sol = cmd.solution
        if sol is not None:
            log["solve_time"][k], log["solver_status"][k], log["iterations"][k] = (
                sol.solve_time,
                sol.status,
                sol.iterations,
            )
            log["objective"][k], log["violation"][k] = sol.objective, sol.violation
        else:
            log["solve_time"][k], log["solver_status"][k], log["iterations"][k] = 0.0, 0, 0
            log["objective"][k], log["violation"][k] = np.nan, np.nan
        for name, value in self.agent.input_arrays(cmd).items():  # the models' commands
            log[name][k] = value
        self.world.apply(cmd)
        self.agent.propagate(cmd)
        log["uncertainty_predicted"][k], log["selected"][k], log["u_camera"][k] = (
            obs.uncertainty_predicted,
            cmd.target,
            cmd.velocity,
        )
        log["search"][k] = cmd.search
        self.k += 1
        if self.done:
            self._obs = None
        else:
            self._observe()
        self._wall += time.perf_counter() - start
        return StepRecord(k, cmd.target, cmd.velocity, sol, cmd)

    def _engine_step(self, k: int, target: int | None, velocity: Any, start: float) -> StepRecord:
        """One step on the compiled engine, with the overrides of :meth:`step`."""
        assert self._engine is not None
        v = None
        if velocity is not None:
            if not self.camera_vehicle.velocity_input:  # as the agent refuses it
                self.agent.act(self._current(), target=target, velocity=velocity)
            v = self.agent._check_velocity(velocity)
            override = -2 if target is None else 1000 + target
        else:
            override = -3 if target is None else target
        failed = self._engine.run(k + 1, override, v)
        self._wall += time.perf_counter() - start
        if failed >= 0:
            self._to_python(failed)
            return self.step(target=target, velocity=velocity)
        self._overrides.append((target, velocity))
        self._from_engine()
        log = self._log
        u, j = log["u_camera"][k].copy(), int(log["selected"][k])
        sol = None
        if velocity is None:
            plan = self._engine.plan.copy() if self.controller.name == "mpc" else u[None].copy()
            sol = Solution(
                plan,
                float(log["objective"][k]),
                float(log["violation"][k]),
                0.0,
                float(log["solve_time"][k]),
                int(log["solver_status"][k]),
                0,
                self.controller.solver,
            )
        cmd = Command(k, j, u, self._engine.last_robot_inputs(), u, {}, sol, bool(log["search"][k]))
        return StepRecord(k, j, u, sol, cmd)

    def _check_target(self, target: Any) -> int:
        return check_target(target, Layout(self.scenario.n_robots).n_targets)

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
        retry = getattr(c, "retry_solver", None)  # the backend a failed step is retried on (metrics' steps_solved_by)
        return RunLog(
            scenario=s,
            horizon=self.horizon,
            solver=c.solver,
            seed=self.seed,
            arrays=arrays,
            wall_time=self._wall,
            meta={"startup_time": self.startup_time, **({"retry_solver": retry} if isinstance(retry, str) else {})},
            controller=c.name,
        )


def _sigma(m: Measurement, nominal: float) -> float:
    return nominal if m.sigma is None else m.sigma


def _empty_log(steps: int, n_robots: int, extras: tuple[LogArray, ...] = ()) -> dict[str, NDArray[Any]]:
    k, nr = steps, n_robots
    more = {a.name: np.empty(a.full_shape(k, nr)) for a in extras}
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
        "measurement": np.empty((k, nr + 1, 2)),
        "measurement_sigma": np.empty(k),
        "solve_time": np.empty(k),
        "solver_status": np.empty(k, dtype=np.int64),
        "objective": np.empty(k),
        "violation": np.empty(k),
        "iterations": np.empty(k, dtype=np.int64),
        "search": np.empty(k, dtype=bool),
    }
