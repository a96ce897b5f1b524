"""One conformance test per registry, run over every registered member (as qpsolvers tests every solver).

A new backend, controller, selection policy, estimator or vehicle model gets these checks by
being registered. Backends are held to the exact QP's answer on the same recorded problems:
an exact backend must reach its objective and violation, an inexact one must never beat it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import vsmpc
from helpers import recorded_states
from vsmpc.backends import BACKENDS, make_backend
from vsmpc.controllers import CONTROLLERS, SELECTIONS, make_controller, make_selection
from vsmpc.errors import InputError
from vsmpc.estimators import ESTIMATORS, make_estimator
from vsmpc.registry import Registry
from vsmpc.runlog import Status
from vsmpc.sensing import Measurement
from vsmpc.solution import LeanBackend
from vsmpc.vehicles import CAMERA_MODELS, ROBOT_MODELS, camera_model, robot_model


def fast_settings(s: vsmpc.Scenario) -> vsmpc.Scenario:
    """Deterministic, in-process COBYLA (evaluation cap only) so the test is not timing-dependent."""
    return s.with_(solver=dataclasses.replace(s.solver, cobyla_max_time=0.0, cobyla_max_eval=400, cobyla_watchdog=0.0))


@pytest.fixture(scope="module", params=[1, 5, 22])
def reference(request):
    """Recorded states of a qp closed loop and the exact answer on each (the reference)."""
    n = request.param
    problem, data = recorded_states(n, steps=90)
    data = data[::6]
    exact = make_backend("qp", problem)
    return n, problem, data, [exact.solve(d) for d in data]


@pytest.mark.parametrize("name", BACKENDS.names())
def test_backend_conformance(name, reference):
    n, problem, data, ref = reference
    scenario = fast_settings(problem.scenario)
    backend = make_backend(name, problem, scenario)
    assert backend.name == name and isinstance(backend.exact, bool)
    backend.reset()
    w = problem.weight
    failed = 0
    for d, r in zip(data, ref, strict=True):
        sol = backend.solve(d)
        assert sol.backend == name and sol.u.shape == (n, 2) and isinstance(sol.status, int)
        if sol.status & Status.FAILED:  # allowed (the controller then falls back), never for an exact one
            assert not backend.exact
            failed += 1
            continue
        assert np.all(np.isfinite(sol.u))
        assert np.all(sol.u >= problem.u_min - 1e-12) and np.all(sol.u <= problem.u_max + 1e-12)  # (16)
        res = sol.residuals(problem, d)  # the backend's own numbers, recomputed on the paper's formulation
        assert res.objective == pytest.approx(sol.objective, rel=1e-9, abs=1e-12)
        assert res.violation == pytest.approx(sol.violation, rel=1e-9, abs=1e-9)
        assert bool(sol.status & Status.VIOLATION) == (sol.violation > 1e-9)
        penalised, best = sol.objective + w * sol.violation, r.objective + w * r.violation
        if backend.exact:
            assert sol.violation == pytest.approx(r.violation, abs=1e-7)
            assert sol.objective == pytest.approx(r.objective, rel=1e-7, abs=1e-9)
        else:  # an inexact backend may be worse, never better than the exact optimum
            assert penalised >= best - 1e-7 * max(1.0, abs(best))
        if isinstance(backend, LeanBackend):  # its lean step is its solve, up to rounding
            lean = backend.solve_step(d.camera_model, d.robots_pred, d.selected)
            assert np.max(np.abs(lean.u - sol.u)) <= 1e-12 and lean.status == sol.status
            assert lean.objective == pytest.approx(sol.objective, rel=1e-12, abs=1e-12)
            assert lean.violation == pytest.approx(sol.violation, abs=1e-12)
            assert lean.bound_violation == pytest.approx(sol.bound_violation, abs=1e-12)
    assert failed <= len(data) // 2


def test_backend_registry_errors_name_the_field():
    with pytest.raises(InputError, match=r"solver: unknown solver \(known: dp, qp, cobyla"):
        BACKENDS.get("gurobi")
    with pytest.raises(ValueError, match="registered already"):
        BACKENDS.register("qp", BACKENDS.get("qp"))


def test_registry_lists_in_order_and_rejects_unhashable_names():
    reg: Registry = Registry("thing", "things.kind")
    reg.register("a", int)
    reg.register("b", float)
    assert reg.names() == ("a", "b") and list(reg) == ["a", "b"] and "a" in reg
    with pytest.raises(InputError, match=r"things.kind: unknown thing \(known: a, b\)"):
        reg.get(["a"])  # type: ignore[arg-type]


@pytest.mark.parametrize("name", CONTROLLERS.names())
def test_controller_conformance(name):
    """Every controller runs a whole short loop: valid targets, finite velocities within (16)."""
    s = vsmpc.paper_scenario()
    ctrl = make_controller(name, s, 22)
    assert ctrl.name and ctrl.solver
    log = vsmpc.simulate(s, steps=120, seed=0, controller=ctrl)
    assert log.controller == ctrl.name and log.solver == ctrl.solver
    assert np.all((log["selected"] >= 0) & (log["selected"] <= s.n_robots))
    u = log["u_camera"]
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= 2.0 + 1e-12)
    assert log["seen"].any(axis=0).all()  # every target corrected at least once in 120 steps
    again = vsmpc.simulate(s, steps=120, seed=0, controller=ctrl)  # reset() makes a run repeatable
    assert np.array_equal(again["u_camera"], u) and np.array_equal(again["selected"], log["selected"])


@pytest.mark.parametrize("name", SELECTIONS.names())
def test_selection_conformance(name):
    """Every policy, driving the MPC, returns a valid target each step and is repeatable after reset."""
    s = vsmpc.paper_scenario()
    policy = make_selection(name, s)
    assert policy.name == name
    a = vsmpc.simulate(s, steps=100, seed=1, selection=policy)
    b = vsmpc.simulate(s, steps=100, seed=1, selection=policy)
    assert np.array_equal(a["selected"], b["selected"])
    assert set(np.unique(a["selected"])) <= {0, 1, 2}


@pytest.mark.parametrize("name", ESTIMATORS.names())
def test_estimator_conformance(name):
    s = vsmpc.paper_scenario()
    cam, rob = camera_model(s), robot_model(s)
    est = make_estimator(name, s, cam, rob)
    assert est.name == name
    nt = s.n_robots + 1
    assert np.array_equal(est.camera_model, cam.start) and np.array_equal(est.robots_model, rob.start)
    assert est.uncertainty.shape == est.thresholds.shape == est.n_min.shape == (nt,)
    assert np.all(est.uncertainty > 0) and np.all(est.thresholds > est.uncertainty)
    # nothing seen: models unchanged, predictions grow with the horizon
    before = (est.camera_model.copy(), est.robots_model.copy())
    seen = est.correct(Measurement(np.full((nt, 2), 9.0), np.zeros(nt, dtype=bool)))
    assert not seen.any()
    assert np.array_equal(est.camera_model, before[0]) and np.array_equal(est.robots_model, before[1])
    assert np.all(est.predict(10) >= est.predict(1)) and np.all(est.predict(1) >= est.uncertainty)
    # zero inputs: the models stay, the uncertainties grow
    p = est.uncertainty.copy()
    est.propagate(np.zeros(2), np.zeros((s.n_robots, 2)))
    assert np.array_equal(est.camera_model, before[0]) and np.all(est.uncertainty > p)
    # every target seen: each model moves towards its measurement (the paper's estimator onto it),
    # the uncertainties drop
    values = np.array([[0.01, -0.02], [0.03, 0.0], [-0.01, 0.02]])
    p = est.uncertainty.copy()
    cam_before, rel_before = est.camera_model.copy(), est.robots_model - est.camera_model
    est.correct(Measurement(values, np.ones(nt, dtype=bool)))
    miss_cam = np.linalg.norm(est.camera_model - (values[0] + s.landmark))
    assert miss_cam < np.linalg.norm(cam_before - (values[0] + s.landmark))
    miss_rel = np.linalg.norm(est.robots_model - est.camera_model - values[1:], axis=1)
    assert np.all(miss_rel < np.linalg.norm(rel_before - values[1:], axis=1))
    if name == "paper":
        assert miss_cam <= 1e-15 and np.all(miss_rel <= 1e-15)
    assert np.all(est.uncertainty < p)
    assert est.covariance.shape == (nt, 2, 2) and np.all(np.linalg.eigvalsh(est.covariance) > 0)
    est.reset()
    assert np.array_equal(est.camera_model, cam.start)


MODEL_SCENARIOS = {"single-integrator": "paper", "double-integrator": "agile-uav", "point": "paper",
                   "unicycle": "unicycles"}
"""A packaged scenario for every vehicle model (a new model needs one here, which the test asks for)."""


@pytest.mark.parametrize("name", CAMERA_MODELS.names())
def test_camera_model_conformance(name):
    s = vsmpc.load(MODEL_SCENARIOS[name])
    cam = CAMERA_MODELS.get(name)(s)
    assert cam.name == name and cam.velocity_min.shape == cam.velocity_max.shape == (2,)
    assert cam.command_min.shape == cam.command_max.shape == (2,)
    u = np.random.default_rng(0).uniform(-1, 1, (7, 2))  # within the bounds, and v stays within (16)
    v0 = cam.start_velocity
    path = cam.positions(cam.start, u, v0)
    x, v = cam.start, v0
    for k in range(7):  # the MPC's prediction is the model stepped N times through its actuator
        applied, v, command = cam.actuate(v, u[k])
        assert np.array_equal(command, u[k])
        x = cam.step(x, applied)
        assert np.allclose(path[k], x, atol=1e-12)
    assert not np.allclose(cam.step(cam.start, u[0], np.ones(2)), cam.step(cam.start, u[0]))
    # a command beyond every bound is clipped so that the velocity state stays within (16)
    applied, v_next, command = cam.actuate(v0, np.array([1e6, -1e6]))
    assert np.all(command <= cam.command_max) and np.all(command >= cam.command_min)
    assert np.all(applied <= cam.velocity_max) and np.all(applied >= cam.velocity_min)
    if v_next is not None:
        assert np.all(v_next <= cam.velocity_max) and np.all(v_next >= cam.velocity_min)


@pytest.mark.parametrize("name", ROBOT_MODELS.names())
def test_robot_model_conformance(name):
    s = vsmpc.load(MODEL_SCENARIOS[name])
    rob = ROBOT_MODELS.get(name)(s)
    assert rob.name == name and rob.start.shape == (s.n_robots, 2) and rob.gains.shape == (s.n_robots,)
    desired = np.repeat(rob.start[None] + 0.1, 50, axis=0)
    nominal = rob.nominal(desired)
    assert nominal.shape == desired.shape and np.array_equal(nominal[0], rob.start)
    assert np.linalg.norm(nominal[-1] - desired[-1]) < np.linalg.norm(nominal[0] - desired[0])  # tracks
    heading = rob.start_heading if rob.has_heading else None
    u = rob.control(desired[0], rob.start, heading)
    assert u.shape == (s.n_robots, 2) and np.allclose(rob.step(rob.start, u, headings=heading), nominal[1])
    noise = rob.scale_noise(np.ones((1, s.n_robots, 2)))[0]
    assert not np.allclose(rob.step(rob.start, u, noise, headings=heading), nominal[1])
    # the predictor is the model stepped N times under the law
    window = np.repeat(desired[:1], 5, axis=0)
    pred = rob.predictor(5)(rob.start, window, None, heading) if rob.has_heading else rob.predictor(5)(rob.start,
                                                                                                        window)
    assert np.allclose(pred, nominal[1:6], atol=1e-12)
