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
