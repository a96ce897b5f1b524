"""The Gymnasium environments: the environment checker, bit-identity with `vsmpc run`, episodes."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vsmpc
import vsmpc.envs  # registers the environments
from vsmpc.controllers import PaperSelection
from vsmpc.envs import CameraVelocityEnv, TargetSelectionEnv
from vsmpc.scenario_file import load


@pytest.mark.parametrize("env_class", [TargetSelectionEnv, CameraVelocityEnv])
@pytest.mark.parametrize("scenario", ["paper", "crowd"])
def test_environments_pass_the_gymnasium_checker(env_class, scenario):
    env = env_class(scenario=load(scenario), steps=40)
    check_env(env, skip_render_check=True)


def test_target_selection_with_rule_20_reproduces_vsmpc_run_bit_for_bit():
    s = vsmpc.paper_scenario()
    env = TargetSelectionEnv(scenario=s)
    env.reset(seed=3)
    policy = PaperSelection()
    rewards, done = [], False
    while not done:
        _, reward, terminated, truncated, _ = env.step(policy.select(env.loop.observation))
        rewards.append(reward)
        done = terminated or truncated
    log, ref = env.loop.log(), vsmpc.simulate(s, seed=3)
    for name, a in ref.arrays.items():
        if name != "solve_time":
            assert np.array_equal(log[name], a, equal_nan=True), name
    assert truncated and not terminated and max(rewards) == 0.0  # seed 3 at N = 22 is strict


def test_registered_ids_and_a_random_policy_episode():
    import gymnasium

    env = gymnasium.make("vsmpc/CameraVelocity-v0", steps=60)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"camera_model", "robots_model", "uncertainty_ratio", "seen"} and info["seed"] == 0
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert steps <= 60 and total <= 0.0
    again = gymnasium.make("vsmpc/TargetSelection-v0", steps=10)
    a, _ = again.reset(seed=5)
    b, _ = again.reset(seed=5)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_the_example_runs_both_policies(capsys):
    import runpy
    import sys
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "gym_policies.py"
    argv = sys.argv
    try:
        sys.argv = [str(example), "2"]
        runpy.run_path(str(example), run_name="__main__")
    finally:
        sys.argv = argv
    out = capsys.readouterr().out
    assert "random: mean return" in out and "paper: mean return" in out


@pytest.mark.parametrize("scenario", ["agile-uav", "unicycles", "altitude"])
def test_target_selection_flies_the_vehicle_models(scenario):
    """Its solver defaults to the scenario's (qp for the double integrator and the chosen altitude)."""
    env = TargetSelectionEnv(scenario=load(scenario), steps=30)
    check_env(env, skip_render_check=True)


def test_camera_velocity_refuses_a_double_integrator():
    with pytest.raises(vsmpc.InputError, match=r"^camera.model: .*single-integrator"):
        CameraVelocityEnv(scenario=load("agile-uav"), steps=10)


# ---------------------------------------------------------------------- actions checked against the space
OUTSIDE_DISCRETE = [1.5, 1.0, True, False, np.bool_(True), "2", ["1", "0"], "a", np.nan, np.array([1, 0]), None]
OUTSIDE_DISCRETE += [object(), 3, -1, 10**30, np.array(1.0), np.float64(1.0), [1], (1,), {1: 1}]


@pytest.mark.parametrize("action", OUTSIDE_DISCRETE, ids=repr)
def test_target_selection_refuses_an_action_outside_its_space(action):
    """1.5 (run as 1), True, "2" and ["1", "0"] were accepted; "a", NaN, arrays, None and objects were tracebacks."""
    import gymnasium

    from vsmpc.envs import InvalidAction

    env = TargetSelectionEnv(steps=5)
    env.reset(seed=0)
    with pytest.raises(InvalidAction, match=r"^action .* is not in the action space Discrete\(3\)$") as err:
        env.step(action)
    assert isinstance(err.value, gymnasium.error.InvalidAction) and isinstance(err.value, ValueError)
    assert err.value.action is action and err.value.space is env.action_space
    assert env.loop.k == 0  # the step was not taken


@pytest.mark.parametrize("action", [2, np.int64(2), np.int8(2), np.array(2), np.array(2, dtype=np.uint16)], ids=repr)
def test_target_selection_takes_ints_and_numpy_integers(action):
    env = TargetSelectionEnv(steps=5)
    env.reset(seed=0)
    _, _, _, _, info = env.step(action)
    assert info["target"] == 2 and type(info["target"]) is int


OUTSIDE_BOX = [1.5, True, "2", ["1", "0"], [True, False], "a", np.nan, [np.nan, 0.0], None, object(), [3.0, 0.0]]
OUTSIDE_BOX += [np.array([2.5, 0.0]), np.array([0.0, 0.0, 0.0]), np.array([[0.0, 0.0]]), np.array([True, False])]
OUTSIDE_BOX += [np.array(["1", "0"]), np.array([1j, 0]), [0.0, np.inf], [0.0, "0"], np.array([0.0, 0.0], dtype=object)]


@pytest.mark.parametrize("action", OUTSIDE_BOX, ids=repr)
def test_camera_velocity_refuses_an_action_outside_its_space(action):
    from vsmpc.envs import InvalidAction

    env = CameraVelocityEnv(steps=5)
    env.reset(seed=0)
    with pytest.raises(InvalidAction, match=r"is not in the action space Box\(-2.0, 2.0, \(2,\), float64\)$"):
        env.step(action)
    assert env.loop.k == 0


@pytest.mark.parametrize(
    "action",
    [[0.5, -0.5], (0.5, -0.5), np.array([0.5, -0.5]), np.array([0.5, -0.5], dtype=np.float32), np.array([1, -1])],
    ids=repr,
)
def test_camera_velocity_takes_real_arrays_and_sequences(action):
    env = CameraVelocityEnv(steps=5)
    env.reset(seed=0)
    _, _, _, _, info = env.step(action)
    assert np.array_equal(info["u_camera"], np.asarray(action, dtype=np.float64))


def test_the_environments_take_a_packaged_scenario_name_and_refuse_other_types():
    env = TargetSelectionEnv(scenario="crowd", steps=5)
    assert env.scenario == load("crowd") and env.action_space.n == load("crowd").n_robots + 1
    import gymnasium

    made = gymnasium.make("vsmpc/CameraVelocity-v0", scenario="paper", steps=5)
    made.reset(seed=1)
    for bad in (3, 1.5, ["paper"], object()):
        with pytest.raises(vsmpc.InputError, match=r"^scenario: expected a Scenario, the name of a packaged"):
            TargetSelectionEnv(scenario=bad, steps=5)
    with pytest.raises(vsmpc.InputError, match=r"^scenario: cannot read file"):
        CameraVelocityEnv(scenario="no-such-scenario")


@pytest.mark.parametrize("seed", [-1, 2**63, 1.5, "1", True])
def test_reset_refuses_a_seed_in_one_line(seed):
    env = TargetSelectionEnv(steps=5)
    with pytest.raises(vsmpc.InputError, match=r"^seed: must be an integer from 0 to 2\*\*63 - 1"):
        env.reset(seed=seed)


def test_reset_takes_a_numpy_integer_seed_as_vsmpc_run_does():
    env = TargetSelectionEnv(steps=5)
    a, info = env.reset(seed=np.int64(3))
    b, _ = env.reset(seed=3)
    assert info["seed"] == 3 and all(np.array_equal(a[k], b[k]) for k in a)
