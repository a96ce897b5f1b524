"""The fleet's PettingZoo environment: the parallel API test, bit-identity with the paper assignment, actions."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from vsmpc.envs.fleet import FleetTargetEnv
from vsmpc.errors import InputError
from vsmpc.fleet.file import load
from vsmpc.fleet.loop import FleetLoop


def quiet(name, search=False):
    """The packaged fleet ``name`` with the search on a miss on or off."""
    f = load(name)
    return f.with_(controller=dataclasses.replace(f.controller, search=search))


def test_the_pettingzoo_parallel_api_test_passes():
    parallel_api_test(FleetTargetEnv("two-uavs", steps=30), num_cycles=30)


@pytest.mark.parametrize(
    ("name", "steps", "seed", "search"),
    [("two-uavs", 80, 0, False), ("two-uavs", 80, 5, True), ("fleet", 30, 2, True), ("fleet", 30, 2, False)],
)
def test_following_paper_target_reproduces_the_paper_assignment_bit_for_bit(name, steps, seed, search):
    fleet = quiet(name, search)
    env = FleetTargetEnv(fleet, steps=steps)
    _, infos = env.reset(seed=seed)
    assert env.agents == [f"camera_{c}" for c in range(fleet.n_cameras)]
    rewards, n = [], 0
    while env.agents:
        actions = {a: infos[a]["paper_target"] for a in env.agents}
        _, rew, term, trunc, infos = env.step(actions)
        assert all(i["followed_paper"] and i["k"] == n for i in infos.values())
        assert not any(term.values()) and all(trunc.values()) == (n == steps - 1)
        rewards.append([rew[a] for a in env.possible_agents])
        n += 1
    assert n == steps and all(i["paper_target"] == -1 and "is_success" in i for i in infos.values())
    log = env.log().arrays
    ref = FleetLoop(fleet, seed=seed, steps=steps, assignment="paper").run().arrays
    assert set(log) == set(ref)
    for key, a in ref.items():
        if key != "solve_time":
            assert np.array_equal(log[key], a), key
    assert len(np.unique(log["assigned"])) > 1  # the paper rule switched targets: the actions mattered
    # the reward is minus each camera's threshold excess of the next observation's view
    excess = np.maximum(log["uncertainty_views"][1:] / log["threshold_views"] - 1.0, 0.0).sum(axis=2)
    assert np.array_equal(np.array(rewards[:-1]), -excess)


def test_reset_with_a_seed_repeats_and_reset_without_follows_the_seed():
    env = FleetTargetEnv("two-uavs", steps=10)
    a, ia = env.reset(seed=3)
    b, ib = env.reset(seed=3)
    assert ia == ib and ia["camera_0"]["seed"] == 3
    assert set(a) == set(env.possible_agents) and all(np.array_equal(a[k], b[k]) for k in a)
    _, first = env.reset()
    env.reset(seed=3)
    _, again = env.reset()
    assert first["camera_0"]["seed"] == again["camera_0"]["seed"]


@pytest.mark.parametrize("bad", [-1, 11, 1.5, 2.0, "a", None, True, np.array([1]), np.array([[0, 1]]), np.float64(1)])
def test_invalid_actions_are_refused_naming_the_agent_and_no_step_is_taken(bad):
    env = FleetTargetEnv("two-uavs", steps=5)  # ten robots: Discrete(11)
    env.reset(seed=0)
    with pytest.raises(gymnasium.error.InvalidAction, match="camera_1") as info:
        env.step({"camera_0": 0, "camera_1": bad})
    assert isinstance(info.value, ValueError) and " ".join(repr(bad).split())[:20] in str(info.value)
    assert env.loop.k == 0
    env.step({"camera_0": np.int64(3), "camera_1": np.array(0)})  # NumPy integers and 0-d integer arrays are taken
    assert env.loop.k == 1


def test_malformed_action_dicts_and_non_fleets_are_input_errors():
    env = FleetTargetEnv("two-uavs", steps=5)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"camera_0": 0, "camera_1": 0})
    env.reset(seed=0)
    with pytest.raises(InputError, match="missing: camera_1"):
        env.step({"camera_0": 0})
    with pytest.raises(InputError, match="not live: camera_7"):
        env.step({"camera_0": 0, "camera_1": 0, "camera_7": 0})
    with pytest.raises(InputError, match="unknown agent"):
        env.action_space("camera_2")
    with pytest.raises(InputError, match="not a fleet"):
        FleetTargetEnv("paper")
    with pytest.raises(InputError, match="expected a FleetScenario"):
        FleetTargetEnv(3)  # type: ignore[arg-type]


def test_observations_and_state_stay_in_their_spaces_over_an_episode():
    env = FleetTargetEnv("fleet", steps=12)
    nr = env.fleet.n_robots
    space = env.observation_space("camera_0")
    assert space.shape == (2 + 2 * nr + 3 * (nr + 1),) and space.dtype == np.float64
    assert env.action_space("camera_3") == gymnasium.spaces.Discrete(nr + 1)
    obs, _ = env.reset(seed=1)
    for a in env.possible_agents:
        env.action_space(a).seed(7)
    while True:
        assert all(env.observation_space(a).contains(o) for a, o in obs.items())
        assert env.state_space.contains(env.state())
        if not env.agents:
            break
        obs, rew, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        assert all(isinstance(r, float) and r <= 0.0 for r in rew.values())
    log = env.log()
    assert log.arrays["t"].size == 12
    env.close()
