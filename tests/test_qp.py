"""The exact QP backend: exact penalty, bounds, agreement with Clarabel, not worse than COBYLA."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import hard_qp, recorded_states
from vsmpc.backends.cobyla import CobylaBackend
from vsmpc.backends.qp import QPBackend
from vsmpc.problem import VIOLATION_TOL, penalty_weight
from vsmpc.scenario import paper_scenario
from vsmpc.solution import Status


@pytest.fixture(scope="module")
def states22():
    return recorded_states(22, steps=150)


def test_exact_penalty_equals_hard_qp_when_feasible(states22):
    problem, data = states22
    backend = QPBackend(problem)
    feasible = 0
    for d in data:
        sol = backend.solve(d)
        ref = hard_qp(problem, d)
        if ref is None:
            assert sol.violation > VIOLATION_TOL  # hard infeasible: the soft plan must violate
            continue
        feasible += 1
        assert sol.violation <= VIOLATION_TOL
        assert np.allclose(sol.u, ref, atol=1e-6)
        assert sol.objective == pytest.approx(problem.evaluate(d, ref).objective, rel=1e-9)
    assert feasible >= 20  # the recorded loop has dwell phases where the hard problem is feasible


def test_velocity_bounds_hold_and_status_is_truthful(states22):
    problem, data = states22
    backend = QPBackend(problem)
    for d in data:
        sol = backend.solve(d)
        assert np.all(sol.u >= problem.u_min) and np.all(sol.u <= problem.u_max)
        assert sol.bound_violation < 1e-7
        assert bool(sol.status & Status.VIOLATION) == (sol.violation > VIOLATION_TOL)
        assert not sol.status & Status.FAILED
        ev = sol.residuals(problem, d)
        assert ev.objective == pytest.approx(sol.objective) and ev.violation == pytest.approx(sol.violation)


def test_minimal_violation_when_infeasible(states22):
    """When the hard problem is infeasible the soft QP's violation of the selected box is minimal:
    no plan within the bounds does better, e.g. flying straight at full speed towards the box."""
    problem, data = states22
    backend = QPBackend(problem)
    checked = 0
    for d in data:
        sol = backend.solve(d)
        if sol.violation <= VIOLATION_TOL:
            continue
        target = 0.5 * (d.lower[d.selected] + d.upper[d.selected])  # (N, 2)
        dash = np.clip((target[0] - d.camera_model) / problem.tau, problem.u_min, problem.u_max)
        plan = np.repeat(dash[None], problem.horizon, axis=0)
        assert sol.violation <= problem.evaluate(d, plan).violation + 1e-9
        checked += 1
    assert checked > 10


def test_qp_not_worse_than_cobyla():
    problem, data = recorded_states(5, steps=80)
    qp, cob = QPBackend(problem), CobylaBackend(problem)
    both_feasible = 0
    for d in data[::2]:
        a, b = qp.solve(d), cob.solve(d)
        if a.violation <= VIOLATION_TOL and b.violation <= VIOLATION_TOL:
            both_feasible += 1
            assert a.objective <= b.objective * (1 + 1e-9) + 1e-12
        else:
            assert a.violation <= b.violation + 1e-9
    assert both_feasible > 0


def test_penalty_weight_auto_and_explicit():
    s = paper_scenario()
    assert penalty_weight(s, 22) >= 1e3
    assert penalty_weight(s, 200) > penalty_weight(s, 22)
    s2 = s.with_(solver=s.solver.__class__(penalty_weight=5e4))
    assert penalty_weight(s2, 22) == 5e4


def test_fast_evaluate_equals_paper_formulation(states22):
    problem, data = states22
    rng = np.random.default_rng(0)
    for d in data[::5]:
        u = rng.uniform(-2.0, 2.0, size=(problem.horizon, 2))
        c = problem.camera_positions(d.camera_model, u)
        obj, viol = problem.fast_evaluate(d, c)
        ref = problem.evaluate(d, u)
        assert obj == pytest.approx(ref.objective, rel=1e-12, abs=1e-12)
        assert viol == pytest.approx(ref.violation, rel=1e-12, abs=1e-12)


def test_non_selected_boxes_added_when_they_bind():
    """Two robots 4 m apart: with delta+ = 2 the far robot's box binds; the lazy QP must match Clarabel."""
    from helpers import hard_qp
    from vsmpc.dynamics import desired_table
    from vsmpc.problem import MPCProblem
    from vsmpc.scenario import Robot
    from vsmpc.trajectories import Static

    s = paper_scenario()
    robots = (Robot((0.5, 0.5), 0.09, 1.0, Static((0.5, 0.5))), Robot((4.0, 0.5), 0.08, 1.0, Static((4.0, 0.5))))
    s = s.with_(robots=robots, landmark=(2.2, 0.5), camera=s.camera.__class__((2.2, 0.5), (-2, -2), (2, 2), 0.07))
    problem = MPCProblem(s, 10)
    backend = QPBackend(problem)
    window = desired_table(tuple(r.trajectory for r in s.robots), s.tau, 10)
    rm = np.array([r.position for r in s.robots])
    d = problem.update(0, np.array([2.2, 0.5]), rm, 1, window)  # fly to robot 1 at x = 0.5
    assert d.others_active[0]
    sol = backend.solve(d)
    ref = hard_qp(problem, d)
    assert ref is None  # zero-width selected box far away: the hard problem is infeasible
    # robot 2's box (x >= 4 - 2.08) stops the camera at x = 1.92: it may not fly on to robot 1
    c = problem.camera_positions(d.camera_model, sol.u)
    assert c[:, 0].min() == pytest.approx(4.0 - 0.08 - 2.0, abs=1e-7)
    assert problem.evaluate(d, sol.u).violation == pytest.approx(sol.violation, rel=1e-9)
