"""Conformance checks of every kind of plug-in, public so that an outside plug-in's tests call them.

Each check builds the member from its registry by name (a built-in, or a plug-in registered in
code or through the entry-point group ``vsmpc.plugins``), runs it on reference problems and raises
``AssertionError`` naming what failed (as qpsolvers tests every solver on the same problems):

- :func:`check_backend`: held to the exact QP's answer on recorded states of real closed loops;
- :func:`check_estimator`: models, uncertainties and covariances behave (no sighting, propagation,
  every target seen);
- :func:`check_selection`, :func:`check_controller`: valid targets and commands, repeatable;
- :func:`check_model`: a camera, robot or sensor model: its table round trip, its runtime object
  against its own dynamics, its log arrays, a closed loop, and that the run replays bit for bit.

vsmpc's own tests call them for every registered name (``tests/test_registries.py``)::

    from vsmpc.testing import check_model
    check_model("robot", "legged", vsmpc.load("tests/legged.toml"))
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc import dynamics
from vsmpc.messages import Measurement
from vsmpc.models import REGISTRIES, log_arrays
from vsmpc.problem import MPCProblem, StepData
from vsmpc.runlog import Status
from vsmpc.scenario import Scenario, paper_scenario

FloatArray = NDArray[np.float64]

__all__ = ["check_backend", "check_controller", "check_estimator", "check_model", "check_selection", "recorded_states"]


def _check(condition: Any, what: str) -> None:
    if not condition:
        raise AssertionError(what)


def recorded_states(
    horizon: int, steps: int = 120, seed: int = 0, scenario: Scenario | None = None, solver: str | None = None
) -> tuple[MPCProblem, list[StepData]]:
    """(problem, [StepData …]) of every step of a real closed loop (the scenario's default solver)."""
    from vsmpc.backends import default_solver
    from vsmpc.simulation import simulate

    s = scenario or paper_scenario()
    log = simulate(s, horizon=horizon, seed=seed, steps=steps, solver=solver or default_solver(s))
    problem = MPCProblem(s, horizon)
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, steps + horizon)
    states = [a.name for a in log_arrays(s) if a.role == "state"]
    data = [
        problem.update(
            k,
            log["camera_model"][k],
            log["robots_model"][k],
            int(log["selected"][k]),
            desired[k : k + horizon],
            {name: log[name][k] for name in states},
        )
        for k in range(steps)
    ]
    return problem, data


def _fast(s: Scenario) -> Scenario:
    """Deterministic, in-process COBYLA (evaluation cap only) so a check does not depend on timing."""
    return s.with_(solver=dataclasses.replace(s.solver, cobyla_max_time=0.0, cobyla_max_eval=400, cobyla_watchdog=0.0))


def check_backend(
    name: str, horizons: tuple[int, ...] = (1, 5, 22), steps: int = 90, every: int = 6, scenario: Scenario | None = None
) -> None:
    """The backend ``name`` on recorded states of the paper's closed loop at each horizon: answers of the
    right shape within (16), residuals it reports equal to those recomputed, the exact QP's optimum for
    an exact backend (never better than it for an inexact one), its lean step equal to its solve."""
    from vsmpc.backends import make_backend
    from vsmpc.solution import LeanBackend

    for n in horizons:
        problem, data = recorded_states(n, steps=steps, scenario=scenario)
        data = data[::every]
        exact = make_backend("qp", problem)
        ref = [exact.solve(d) for d in data]
        backend = make_backend(name, problem, _fast(problem.scenario))
        _check(backend.name == name and isinstance(backend.exact, bool), f"{name}: its name and exact flag")
        backend.reset()
        w = problem.weight
        failed = 0
        for d, r in zip(data, ref, strict=True):
            sol = backend.solve(d)
            _check(
                sol.backend == name and sol.u.shape == (n, 2) and isinstance(sol.status, int),
                f"{name} (N={n}, k={d.k}): a Solution of shape (N, 2)",
            )
            if sol.status & Status.FAILED:  # allowed (the controller then falls back), never for an exact one
                _check(not backend.exact, f"{name} (N={n}, k={d.k}): an exact backend failed")
                failed += 1
                continue
            _check(np.all(np.isfinite(sol.u)), f"{name} (N={n}, k={d.k}): finite plan")
            _check(
                np.all(sol.u >= problem.u_min - 1e-12) and np.all(sol.u <= problem.u_max + 1e-12),
                f"{name} (N={n}, k={d.k}): the plan within (16)",
            )
            res = sol.residuals(problem, d)
            _check(
                abs(res.objective - sol.objective) <= 1e-9 * abs(res.objective) + 1e-12,
                f"{name} (N={n}, k={d.k}): its objective recomputed",
            )
            _check(
                abs(res.violation - sol.violation) <= 1e-9 * abs(res.violation) + 1e-9,
                f"{name} (N={n}, k={d.k}): its violation recomputed",
            )
            _check(
                bool(sol.status & Status.VIOLATION) == (sol.violation > 1e-9),
                f"{name} (N={n}, k={d.k}): the VIOLATION flag",
            )
            penalised, best = sol.objective + w * sol.violation, r.objective + w * r.violation
            if backend.exact:
                _check(abs(sol.violation - r.violation) <= 1e-7, f"{name} (N={n}, k={d.k}): the exact violation")
                _check(
                    abs(sol.objective - r.objective) <= 1e-7 * abs(r.objective) + 1e-9,
                    f"{name} (N={n}, k={d.k}): the exact objective",
                )
            else:  # an inexact backend may be worse, never better than the exact optimum
                _check(penalised >= best - 1e-7 * max(1.0, abs(best)), f"{name} (N={n}, k={d.k}): beats the optimum")
            if isinstance(backend, LeanBackend):  # its lean step is its solve, up to rounding
                lean = backend.solve_step(d.camera_model, d.robots_pred, d.selected)
                _check(
                    np.max(np.abs(lean.u - sol.u)) <= 1e-12 and lean.status == sol.status,
                    f"{name} (N={n}, k={d.k}): its lean step is its solve",
                )
                _check(
                    abs(lean.objective - sol.objective) <= 1e-12 * abs(sol.objective) + 1e-12
                    and abs(lean.violation - sol.violation) <= 1e-12
                    and abs(lean.bound_violation - sol.bound_violation) <= 1e-12,
                    f"{name} (N={n}, k={d.k}): its lean step's residuals",
                )
        _check(failed <= len(data) // 2, f"{name} (N={n}): failed on {failed} of {len(data)} steps")


def check_controller(name: str, scenario: Scenario | None = None, steps: int = 120) -> None:
    """The controller ``name`` flies a whole short loop: valid targets, finite velocities within (16),
    every target corrected at least once, and the run repeatable after ``reset``."""
    from vsmpc.controllers import make_controller
    from vsmpc.simulation import simulate

    s = scenario or paper_scenario()
    ctrl = make_controller(name, s, 22)
    _check(ctrl.name and ctrl.solver, f"{name}: a name and a solver")
    log = simulate(s, steps=steps, seed=0, controller=ctrl)
    _check(log.controller == ctrl.name and log.solver == ctrl.solver, f"{name}: the log names it")
    _check(np.all((log["selected"] >= 0) & (log["selected"] <= s.n_robots)), f"{name}: targets out of range")
    u = log["u_camera"]
    lo, hi = np.array(s.camera.velocity_min), np.array(s.camera.velocity_max)
    _check(
        np.all(np.isfinite(u)) and np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12),
        f"{name}: camera velocities finite and within (16)",
    )
    _check(log["seen"].any(axis=0).all(), f"{name}: some target never corrected in {steps} steps")
    again = simulate(s, steps=steps, seed=0, controller=ctrl)  # reset() makes a run repeatable
    _check(
        np.array_equal(again["u_camera"], u) and np.array_equal(again["selected"], log["selected"]),
        f"{name}: not repeatable after reset",
    )


def check_selection(name: str, scenario: Scenario | None = None, steps: int = 100) -> None:
    """The selection policy ``name``, driving the MPC, returns a valid target each step and is
    repeatable after ``reset``."""
    from vsmpc.controllers import make_selection
    from vsmpc.simulation import simulate

    s = scenario or paper_scenario()
    policy = make_selection(name, s)
    _check(policy.name == name, f"{name}: its name")
    a = simulate(s, steps=steps, seed=1, selection=policy)
    b = simulate(s, steps=steps, seed=1, selection=policy)
    _check(np.array_equal(a["selected"], b["selected"]), f"{name}: not repeatable after reset")
    _check(set(np.unique(a["selected"]).tolist()) <= set(range(s.n_robots + 1)), f"{name}: targets out of range")


def check_estimator(name: str, scenario: Scenario | None = None) -> None:
    """The estimator ``name``: starts at the real start, predictions grow with the horizon, nothing seen
    changes no model, propagation grows the uncertainties, every target seen pulls each model towards its
    measurement and lowers its uncertainty, covariances positive definite, ``reset`` restarts."""
    from vsmpc.estimators import make_estimator
    from vsmpc.models import camera_model, robot_model

    s = scenario or paper_scenario()
    cam, rob = camera_model(s), robot_model(s)
    est = make_estimator(name, s, cam, rob)
    _check(est.name == name, f"{name}: its name")
    nt = s.n_robots + 1
    truth = {"camera": cam.start.copy(), "robots": rob.start.copy()}
    known = {**cam.start_state(), **rob.start_state()}
    _check(
        np.array_equal(est.camera_model, cam.start) and np.array_equal(est.robots_model, rob.start),
        f"{name}: the models start at the real start",
    )
    _check(est.uncertainty.shape == est.thresholds.shape == est.n_min.shape == (nt,), f"{name}: shapes (N_r+1,)")
    _check(np.all(est.uncertainty > 0) and np.all(est.thresholds > est.uncertainty), f"{name}: 0 < p_j < p_max_j")
    before = (est.camera_model.copy(), est.robots_model.copy())
    seen = est.correct(Measurement(np.full((nt, 2), 9.0), np.zeros(nt, dtype=bool), None, known, truth))
    _check(not seen.any(), f"{name}: nothing in view, nothing seen")
    _check(
        np.array_equal(est.camera_model, before[0]) and np.array_equal(est.robots_model, before[1]),
        f"{name}: nothing seen changed a model",
    )
    _check(
        np.all(est.predict(10) >= est.predict(1)) and np.all(est.predict(1) >= est.uncertainty),
        f"{name}: predictions grow with the horizon",
    )
    p = est.uncertainty.copy()
    est.propagate(np.zeros(2), np.zeros((s.n_robots, 2)))
    _check(
        np.array_equal(est.camera_model, before[0]) and np.all(est.uncertainty > p),
        f"{name}: zero inputs keep the camera model and grow the uncertainties",
    )
    rng = np.random.default_rng(0)
    values = rng.uniform(-0.03, 0.03, (nt, 2))
    truth = {"camera": values[0] + np.array(s.landmark), "robots": values[1:] + values[0] + np.array(s.landmark)}
    p = est.uncertainty.copy()
    cam_before, rel_before = est.camera_model.copy(), est.robots_model - est.camera_model
    est.correct(Measurement(values, np.ones(nt, dtype=bool), None, known, truth))
    target = values[0] + np.array(s.landmark)
    _check(
        np.linalg.norm(est.camera_model - target) < np.linalg.norm(cam_before - target) + 1e-15,
        f"{name}: the landmark in view pulls the camera model towards its measurement",
    )
    miss_rel = np.linalg.norm(est.robots_model - est.camera_model - values[1:], axis=1)
    _check(
        np.all(miss_rel < np.linalg.norm(rel_before - values[1:], axis=1) + 1e-15),
        f"{name}: a robot in view pulls its model towards its measurement",
    )
    _check(np.all(est.uncertainty < p), f"{name}: a sighting lowers the uncertainty")
    _check(
        est.covariance.shape == (nt, 2, 2) and np.all(np.linalg.eigvalsh(est.covariance) > 0),
        f"{name}: covariances (N_r+1, 2, 2), positive definite",
    )
    est.reset()
    _check(np.array_equal(est.camera_model, cam.start), f"{name}: reset restarts the models")


def check_model(kind: str, name: str, scenario: Scenario, steps: int = 60) -> None:
    """The ``kind`` (``camera``, ``robot``, ``sensor``) model ``name`` on ``scenario`` (which uses it):
    its TOML table round-trips, its runtime object follows its own dynamics (the MPC's prediction is
    the model stepped, commands clipped by its actuator, the noise moves it), its log arrays are in
    every run with their declared shapes, finite, a closed loop runs and replays bit for bit."""
    from vsmpc.backends import default_solver
    from vsmpc.models import camera_model, robot_model, sensor_model
    from vsmpc.playback import replay
    from vsmpc.runlog import SCHEMA
    from vsmpc.scenario_file import from_dict, to_dict
    from vsmpc.simulation import simulate

    reg = REGISTRIES[kind]
    spec = reg.get(name)
    _check(spec.kind == kind and spec.name == name, f"{kind} model {name}: its kind and name")
    record: Any = {"camera": scenario.camera, "sensor": scenario.sensor}.get(kind) or scenario.robots[0]
    _check(record.model == name, f"{kind} model {name}: the scenario does not use it")
    _check(from_dict(to_dict(scenario), name=scenario.name) == scenario, f"{name}: its table does not round-trip")
    _check(all(k not in ("model",) for k in spec.keys), f"{name}: 'model' is not a key of its own")
    for a in spec.all_arrays:
        _check(a.name not in SCHEMA and a.role in ("state", "input"), f"{name}: its log array {a.name}")
    if kind == "camera":
        _check_camera(camera_model(scenario), name)
    elif kind == "robot":
        _check_robots(robot_model(scenario), scenario, name)
    else:
        _check_sensor(sensor_model(scenario), scenario, name)
    log = simulate(scenario, steps=steps, seed=0, solver=default_solver(scenario))
    for a in spec.arrays(record):
        _check(
            a.name in log.arrays and log[a.name].shape == a.full_shape(steps, scenario.n_robots),
            f"{name}: its log array {a.name} of shape {a.full_shape(steps, scenario.n_robots)}",
        )
        _check(np.all(np.isfinite(log[a.name])), f"{name}: its log array {a.name} is finite")
    _check(np.all(np.isfinite(log["camera"])) and np.all(np.isfinite(log["robots"])), f"{name}: a finite run")
    again = replay(log)
    _check(
        not again.differences(log.arrays),
        f"{name}: the run does not replay bit for bit: {', '.join(again.differences(log.arrays))}",
    )


def _check_camera(cam: Any, name: str) -> None:
    _check(cam.name == name and cam.velocity_min.shape == cam.velocity_max.shape == (2,), f"{name}: (2,) bounds")
    _check(cam.command_min.shape == cam.command_max.shape == (2,), f"{name}: (2,) command bounds")
    u = np.random.default_rng(0).uniform(-1, 1, (7, 2)) * 0.5 * np.minimum(-cam.command_min, cam.command_max)
    state = cam.start_state()
    path = cam.positions(cam.start, u, state)
    x = cam.start
    for k in range(7):  # the MPC's prediction is the model stepped N times through its actuator
        applied, new, command = cam.actuate(state, u[k])
        _check(np.array_equal(command, u[k]), f"{name}: a command within its bounds is applied as it is")
        x = cam.step(x, applied)
        state = {**state, **new}
        _check(np.allclose(path[k], x, atol=1e-12), f"{name}: its positions (4) are the model stepped")
    _check(not np.allclose(cam.step(cam.start, u[0], np.ones(2)), cam.step(cam.start, u[0])), f"{name}: noise moves it")
    state = cam.start_state()
    applied, new, command = cam.actuate(state, np.array([1e6, -1e6]))
    _check(np.all(command <= cam.command_max) and np.all(command >= cam.command_min), f"{name}: commands clipped")
    _check(np.all(applied <= cam.velocity_max) and np.all(applied >= cam.velocity_min), f"{name}: velocity within (16)")


def _check_robots(rob: Any, s: Scenario, name: str) -> None:
    _check(
        rob.name == name and rob.start.shape == (s.n_robots, 2) and rob.gains.shape == (s.n_robots,),
        f"{name}: start (N_r, 2), gains (N_r,)",
    )
    _check(rob.sigmas.shape == (s.n_robots,) and np.all(rob.sigmas > 0), f"{name}: noise bounds (N_r,) > 0")
    desired = np.repeat(rob.start[None] + 0.1, 50, axis=0)
    nominal = rob.nominal(desired)
    _check(nominal.shape == desired.shape and np.array_equal(nominal[0], rob.start), f"{name}: its nominal loop")
    _check(np.linalg.norm(nominal[-1] - desired[-1]) < np.linalg.norm(nominal[0] - desired[0]), f"{name}: it tracks")
    state = rob.start_state()
    u = rob.control(desired[0], rob.start, state)
    _check(
        u.shape == (s.n_robots, 2) and np.allclose(rob.step(rob.start, u, state=state), nominal[1]),
        f"{name}: its law and step make its nominal loop",
    )
    noise = rob.scale_noise(np.ones((1, s.n_robots, 2)))[0]
    _check(not np.allclose(rob.step(rob.start, u, noise, state=state), nominal[1]), f"{name}: noise moves it")
    cov = rob.process_covariance(state)
    _check(cov.shape == (s.n_robots, 2, 2) and np.allclose(cov, np.swapaxes(cov, 1, 2)), f"{name}: symmetric Q_i")
    eig = np.linalg.eigvalsh(cov)
    _check(
        np.all(eig <= ((s.tau * rob.sigmas) ** 2)[:, None] * (1 + 1e-12)) and np.all(eig >= 0),
        f"{name}: Q_i within the noise bound τ²σ_i² of (18)",
    )
    if rob.isotropic:
        _check(np.allclose(cov, (s.tau * rob.sigmas)[:, None, None] ** 2 * np.eye(2)), f"{name}: isotropic Q_i")
    window = np.repeat(desired[:1], 5, axis=0)  # the predictor is the model stepped N times under the law
    pred = rob.predictor(5)(rob.start, window, None, state)
    _check(np.allclose(pred, nominal[1:6], atol=1e-12), f"{name}: its predictor is the model stepped")


def _check_sensor(sen: Any, s: Scenario, name: str) -> None:
    state = sen.start_state()
    lo, hi = sen.fov(state)
    _check(np.all(np.asarray(lo) < np.asarray(hi)), f"{name}: an empty field of view")
    camera = np.array(s.camera.position, dtype=float)
    robots = np.array([r.position for r in s.robots], dtype=float)
    m = sen.measure(camera, robots, np.zeros((s.n_robots + 1, 2)), state)
    rel = np.concatenate([(camera - np.array(s.landmark))[None], robots - camera])
    _check(np.allclose(m.values, rel, atol=1e-12), f"{name}: noise-free measurements are (9), (10)")
    inside = np.all((m.values >= lo) & (m.values <= hi), axis=-1)
    _check(np.array_equal(m.seen, inside), f"{name}: seen is (12) on its field of view")
    noisy = sen.measure(camera, robots, np.ones((s.n_robots + 1, 2)), state)
    _check(not np.allclose(noisy.values, rel), f"{name}: its noise moves the measurements")
    new, applied = sen.advance(state, {})
    _check(isinstance(new, dict) and isinstance(applied, dict), f"{name}: advance gives its states and inputs")
