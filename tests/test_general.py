"""Beyond the paper: baselines, 1 and 50 robots, the example scenarios, numeric d_max elsewhere."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsmpc.horizon import report
from vsmpc.models.sensor import in_view
from vsmpc.results import metrics
from vsmpc.scenario import Robot, paper_scenario
from vsmpc.scenario_file import load
from vsmpc.simulation import draw_noise, simulate
from vsmpc.trajectories import Circle, Static


def _spread(n: int):
    """n copies of the paper's circles on a grid 0.6 m apart."""
    s = paper_scenario()
    robots = []
    for i in range(n):
        base = s.robots[i % 2]
        dx, dy = 0.6 * (i // 2 % 5), 0.6 * (i // 10)
        c = base.trajectory
        assert isinstance(c, Circle)
        traj = Circle((c.centre[0] + dx, c.centre[1] + dy), c.radius, c.angular_speed, c.direction, c.phase)
        robots.append(Robot((base.position[0] + dx, base.position[1] + dy), base.sigma, base.gain, traj))
    return s.with_(robots=tuple(robots))


@pytest.mark.parametrize("controller", ["round-robin", "greedy"])
def test_baselines_respect_bounds_and_correct_targets(controller):
    s = paper_scenario()
    log = simulate(s, controller=controller, seed=4, steps=300)
    assert np.all(log["u_camera"] >= -2.0) and np.all(log["u_camera"] <= 2.0)
    assert log["seen"].any(axis=0).all()  # every target corrected at least once
    assert np.all(log["seen"].sum(axis=0) >= 5)
    # corrections only when the noisy measurement is in view, as for the MPC
    noise = draw_noise(4, 300, 2)
    s_c = log["camera"] - np.array(s.landmark) + s.sensor.sigma * noise.measurements[:, 0]
    assert np.array_equal(log["seen"][:, 0], in_view(s_c, np.array(s.sensor.fov_min), np.array(s.sensor.fov_max)))
    assert log.controller == controller


def test_round_robin_visits_in_order():
    log = simulate(paper_scenario(), controller="round-robin", seed=0, steps=375)
    sel = log["selected"]
    changes = sel[1:][sel[1:] != sel[:-1]]
    assert np.array_equal(changes[:6], [1, 2, 0, 1, 2, 0])


def test_greedy_targets_the_largest_ratio():
    log = simulate(paper_scenario(), controller="greedy", seed=1, steps=200)
    ratio = log["uncertainty"] / log["threshold"]
    assert np.array_equal(log["selected"], np.argmax(ratio, axis=1))


def test_one_robot_end_to_end():
    s = paper_scenario()
    s1 = s.with_(robots=s.robots[:1])
    rep = report(s1)
    assert rep.leg_r is None and rep.d_max == pytest.approx(0.2 + math.dist((0.5, 0.9), (0.5, 0.5)), abs=1e-6)
    log = simulate(s1, horizon=rep.n_auto, seed=0)
    assert metrics(log)["success"]


@pytest.mark.slow
def test_fifty_robots_end_to_end():
    s = _spread(50)
    # the 50 robots span 3 m: δ⁺ = 2 would make the non-selected boxes (21) conflict (run warns)
    assert report(s).span > s.sensor.fov_max[0] + s.tolerance.delta_plus
    s = s.with_(tolerance=s.tolerance.__class__(delta_plus=10.0, delta_minus=-0.08))
    log = simulate(s, horizon=10, seed=0, steps=40)
    assert log["robots"].shape == (40, 50, 2)
    assert np.all(np.abs(log["u_camera"]) <= 2.0)
    assert np.all(np.isfinite(log["u_camera"]))
    assert log["seen"].any()  # some target corrected within 40 steps


def test_static_robot_horizon():
    s = paper_scenario()
    static = Robot((1.0, 1.0), 0.05, 1.0, Static((1.0, 1.0)))
    s2 = s.with_(robots=(s.robots[0], static))
    rep = report(s2)
    # d_m: landmark to robot 1's circle (0.6) or to the static point (0.7071); d_r: circle to point
    assert rep.d_m == pytest.approx(math.dist((0.5, 0.5), (1.0, 1.0)), abs=1e-9)
    assert rep.d_r == pytest.approx(0.2 + math.dist((0.5, 0.9), (1.0, 1.0)), abs=2e-6)


@pytest.mark.parametrize("name", ["three-robots", "patrol", "crowd"])
def test_example_scenarios_pass_the_rule_and_run(name):
    s = load(name)
    rep = report(s)
    assert rep.corrected_check and s.horizon == "auto"
    log = simulate(s, seed=0, steps=60)
    assert log["robots"].shape[1] == s.n_robots
    assert log["seen"].any()
