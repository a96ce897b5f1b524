"""Prediction matrices (7) and the robot model prediction against a step-by-step loop."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import paper_copies
from vsmpc import dynamics
from vsmpc.problem import MPCProblem
from vsmpc.scenario import paper_scenario


@pytest.mark.parametrize("n", [1, 3, 22])
def test_prediction_matrices_match_definition(n):
    tau = 0.04
    a, b = dynamics.prediction_matrices(n, tau)
    assert a.shape == (2 * n, 2) and b.shape == (2 * n, 2 * n)
    for row in range(2 * n):
        assert np.array_equal(a[row], np.eye(2)[row % 2])
        for col in range(2 * n):
            expected = tau if (row % 2 == col % 2 and col // 2 <= row // 2) else 0.0
            assert b[row, col] == expected
    # (4): c_m(t_{k+n}) = c_m(t_k) + τ Σ u, the same as iterating (3)
    rng = np.random.default_rng(1)
    c0, u = rng.normal(size=2), rng.normal(size=(n, 2))
    c, expected = a @ c0 + b @ u.ravel(), []
    x = c0
    for step in range(n):
        x = dynamics.step(x, u[step], tau)
        expected.append(x)
    assert np.allclose(c, np.ravel(expected))


@pytest.mark.parametrize("n", [1, 7, 22, 60, 150])  # 150: the O(N) recursion path
def test_robot_prediction_equals_step_loop(n):
    s = paper_scenario()
    problem = MPCProblem(s, n)
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, 30 + n)
    rm = np.array([[0.52, 0.69], [0.97, 0.73]])
    k = 30
    window = desired[k : k + n]
    pred = problem.predict_robots(rm, window)
    gain = np.array([r.gain for r in s.robots])
    x = rm.copy()
    for step in range(n):
        x = dynamics.step(x, dynamics.robot_control(gain, window[step], x), s.tau)
        assert np.allclose(pred[step], x, atol=1e-13)


def test_robot_prediction_with_different_gains():
    s = paper_scenario()
    robots = (s.robots[0], s.robots[1].__class__(**{**s.robots[1].__dict__, "gain": 2.5}))
    s2 = s.with_(robots=robots)
    n = 10
    problem = MPCProblem(s2, n)
    desired = dynamics.desired_table(tuple(r.trajectory for r in s2.robots), s2.tau, n)
    rm = np.array([[0.5, 0.7], [1.0, 0.7]])
    pred = problem.predict_robots(rm, desired)
    x = rm.copy()
    for step in range(n):
        x = dynamics.step(x, dynamics.robot_control(np.array([1.0, 2.5]), desired[step], x), s2.tau)
    assert np.allclose(pred[-1], x, atol=1e-13)


def test_nominal_loop_lags_the_circle():
    s = paper_scenario()
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, 375)
    nominal = dynamics.nominal_loop(np.array([r.position for r in s.robots]), np.ones(2), desired, s.tau)
    lag = np.linalg.norm(nominal[-100:] - desired[-100:], axis=-1)
    # first-order lag of a 0.2 m/s circle at 1 rad/s with k = 1: 0.2/sqrt(2) ≈ 0.14 m (docs/interpretation.md §9)
    assert np.allclose(lag, 0.2 / np.sqrt(2), atol=0.01)


def test_point_robots_nominal_is_the_nominal_loop_bit_for_bit():
    from vsmpc.models import robot_model

    s = paper_copies(5)
    robots = robot_model(s)
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, 375)
    ref = dynamics.nominal_loop(robots.start, robots.gains, desired, s.tau)
    assert np.array_equal(robots.nominal(desired), ref)
    assert robots.nominal(desired[:0]).shape == (0, 5, 2)
