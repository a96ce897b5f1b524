"""The steppable closed loop: equal to simulate(), observation, overrides, reset, partial logs."""

from __future__ import annotations

import numpy as np
import pytest

import vsmpc
from vsmpc.closed_loop import NO_TARGET
from vsmpc.controllers import Observation
from vsmpc.errors import InputError
from vsmpc.scenario_file import load

SKIP = {"solve_time"}


def assert_same_log(a: vsmpc.RunLog, b: vsmpc.RunLog) -> None:
    assert a.arrays.keys() == b.arrays.keys()
    for key in a.arrays:
        if key not in SKIP:
            assert a[key].dtype == b[key].dtype, key
            assert np.array_equal(a[key], b[key], equal_nan=True), key
    assert (a.horizon, a.solver, a.seed, a.controller) == (b.horizon, b.solver, b.seed, b.controller)


@pytest.mark.parametrize(("horizon", "seed"), [(22, 0), (1, 3)])
def test_loop_equals_simulate_paper(horizon, seed):
    loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), horizon=horizon, solver="qp", seed=seed)
    while not loop.done:
        loop.step()
    assert_same_log(loop.log(), vsmpc.simulate(vsmpc.paper_scenario(), horizon=horizon, solver="qp", seed=seed))


@pytest.mark.parametrize("controller", ["round-robin", "greedy"])
def test_loop_equals_simulate_baselines(controller):
    s = load("three-robots")
    loop = vsmpc.ClosedLoop(s, seed=1, steps=120, controller=controller)
    while not loop.done:
        loop.step()
    assert_same_log(loop.log(), vsmpc.simulate(s, seed=1, steps=120, controller=controller))


def test_observation_is_the_logged_state_after_correction():
    loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=0, steps=40)
    observations = []
    while not loop.done:
        observations.append(loop.observation)
        loop.step()
    log = loop.log()
    for k, obs in enumerate(observations):
        assert isinstance(obs, Observation) and obs.k == k
        assert np.array_equal(obs.camera_model, log["camera_model"][k])
        assert np.array_equal(obs.robots_model, log["robots_model"][k])
        assert np.array_equal(obs.uncertainty, log["uncertainty"][k])
        assert np.array_equal(obs.uncertainty_predicted, log["uncertainty_predicted"][k])
        assert np.array_equal(obs.seen, log["seen"][k])
        assert np.array_equal(obs.ratio, log["uncertainty"][k] / log["threshold"])
        assert obs.desired_window.shape == (22, 2, 2)
    with pytest.raises(RuntimeError):
        loop.step()
    with pytest.raises(RuntimeError):
        _ = loop.observation


def test_partial_log_is_a_prefix_of_the_whole():
    whole = vsmpc.simulate(vsmpc.paper_scenario(), seed=4, steps=60)
    loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=4, steps=60)
    for _ in range(25):
        loop.step()
    part = loop.log()
    assert part["t"].size == 25 and part["camera"].shape == (25, 2)
    for key, a in part.arrays.items():
        if key in SKIP:
            continue
        ref = whole[key]
        if a.ndim and ref.ndim and ref.shape[0] == 60:
            assert np.array_equal(a, ref[:25], equal_nan=True), key
        else:
            assert np.array_equal(a, ref), key


def test_reset_with_a_seed_equals_a_fresh_loop_and_reset_replays():
    s = vsmpc.paper_scenario()
    loop = vsmpc.ClosedLoop(s, seed=0, steps=50)
    while not loop.done:
        loop.step()
    first = loop.log()
    loop.reset(seed=7)
    while not loop.done:
        loop.step()
    assert_same_log(loop.log(), vsmpc.simulate(s, seed=7, steps=50))
    assert not np.array_equal(loop.log()["camera"], first["camera"])
    loop.reset()  # same noise again
    while not loop.done:
        loop.step()
    assert_same_log(loop.log(), vsmpc.simulate(s, seed=7, steps=50))


def test_target_override_flies_to_the_target():
    """Forcing robot 2 for every step: the MPC flies there and corrects it, and the log says so."""
    loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=0, steps=80)
    while not loop.done:
        loop.step(target=2)
    log = loop.log()
    assert np.all(log["selected"] == 2)
    assert log["seen"][40:, 2].mean() > 0.8  # arrived and stays on it
    assert log["seen"][40:, 1].sum() == 0  # the others are never looked at


def test_velocity_override_is_applied_and_clipped():
    s = vsmpc.paper_scenario()
    loop = vsmpc.ClosedLoop(s, seed=0, steps=10)
    c0 = loop.observation.camera_model.copy()
    record = loop.step(velocity=[5.0, -0.5])
    assert record.solution is None and record.target == NO_TARGET
    assert np.array_equal(record.u_camera, [2.0, -0.5])  # clipped to (16)
    log = loop.log()
    assert log["selected"][0] == NO_TARGET and log["solver_status"][0] == 0
    # the camera model moved by tau u (3): the landmark is out of view at step 1 in seed 0
    assert not loop.observation.seen[0]
    assert np.allclose(loop.observation.camera_model, c0 + s.tau * np.array([2.0, -0.5]))
    record = loop.step(target=1, velocity=[0.0, 0.0])
    assert record.target == 1 and loop.log()["selected"][1] == 1


@pytest.mark.parametrize("bad", [-1, 3, 1.5, True])
def test_bad_target_is_an_input_error(bad):
    loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=0, steps=5)
    with pytest.raises(InputError, match="target"):
        loop.step(target=bad)


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [1.0], "fast", [[1.0, 2.0]]])
def test_bad_velocity_is_an_input_error(bad):
    loop = vsmpc.ClosedLoop(vsmpc.paper_scenario(), seed=0, steps=5)
    with pytest.raises(InputError, match="velocity"):
        loop.step(velocity=bad)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"horizon": 0}, "horizon"),
        ({"steps": 0}, "steps"),
        ({"horizon": 2.5}, "horizon"),
        ({"solver": "gurobi"}, "solver"),
        ({"controller": "random"}, "controller"),
        ({"selection": "lazy"}, "controller.selection"),
        ({"estimator": "ukf"}, "estimator.kind"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(InputError) as info:
        vsmpc.ClosedLoop(vsmpc.paper_scenario(), **kwargs)
    assert info.value.field == field


class Laziest:
    """A custom policy: stay on the landmark unless a robot's p_j is past its threshold now."""

    name = "laziest"

    def reset(self) -> None:
        self.calls = 0

    def select(self, obs: Observation) -> int:
        self.calls += 1
        over = np.flatnonzero(obs.ratio[1:] >= 1.0)
        return int(over[0]) + 1 if over.size else 0


def test_custom_selection_policy_drives_the_mpc():
    policy = Laziest()
    log = vsmpc.simulate(vsmpc.paper_scenario(), seed=0, steps=150, selection=policy)
    assert policy.calls == 150
    ratio = log["uncertainty"] / log["threshold"]
    for k in range(150):  # the policy's rule, checked from the log
        over = np.flatnonzero(ratio[k, 1:] >= 1.0)
        assert log["selected"][k] == (over[0] + 1 if over.size else 0)
    assert log["seen"][:, 0].sum() > 50


def test_mpc_with_round_robin_selection_visits_in_order():
    log = vsmpc.simulate(vsmpc.paper_scenario(), seed=0, steps=375, selection="round-robin")
    sel = log["selected"]
    changes = sel[1:][sel[1:] != sel[:-1]]
    assert changes.size >= 6
    order = np.concatenate([[sel[0]], changes])
    assert np.array_equal(order, np.arange(order.size) % 3)
