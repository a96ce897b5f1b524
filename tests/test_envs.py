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
