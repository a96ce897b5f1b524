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
    fields = {"camera_model", "robots_model", "uncertainty", "uncertainty_predicted", "thresholds"}
    assert set(obs) == fields | {"uncertainty_growth", "uncertainty_ratio", "seen"} and info["seed"] == 0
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
def _id(value: object) -> str:
    """A test id that is the same in every process (an object's repr carries its address)."""
    return "object()" if type(value) is object else repr(value)


OUTSIDE_DISCRETE = [1.5, 1.0, True, False, np.bool_(True), "2", ["1", "0"], "a", np.nan, np.array([1, 0]), None]
OUTSIDE_DISCRETE += [object(), 3, -1, 10**30, np.array(1.0), np.float64(1.0), [1], (1,), {1: 1}]


@pytest.mark.parametrize("action", OUTSIDE_DISCRETE, ids=_id)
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


@pytest.mark.parametrize("action", [2, np.int64(2), np.int8(2), np.array(2), np.array(2, dtype=np.uint16)], ids=_id)
def test_target_selection_takes_ints_and_numpy_integers(action):
    env = TargetSelectionEnv(steps=5)
    env.reset(seed=0)
    _, _, _, _, info = env.step(action)
    assert info["target"] == 2 and type(info["target"]) is int


OUTSIDE_BOX = [1.5, True, "2", ["1", "0"], [True, False], "a", np.nan, [np.nan, 0.0], None, object(), [3.0, 0.0]]
OUTSIDE_BOX += [np.array([2.5, 0.0]), np.array([0.0, 0.0, 0.0]), np.array([[0.0, 0.0]]), np.array([True, False])]
OUTSIDE_BOX += [np.array(["1", "0"]), np.array([1j, 0]), [0.0, np.inf], [0.0, "0"], np.array([0.0, 0.0], dtype=object)]


@pytest.mark.parametrize("action", OUTSIDE_BOX, ids=_id)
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
    ids=_id,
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


# ---------------------------------------------------------------------- a Gymnasium citizen (issue 25)
def _episode(env, act, seed):
    """Steps of one episode: (observations before each step, the last info)."""
    obs, _ = env.reset(seed=seed)
    seen = []
    while True:
        seen.append(obs)
        obs, _, terminated, truncated, info = env.step(act(obs))
        if terminated or truncated:
            return seen, info


@pytest.mark.parametrize("env_id", ["vsmpc/TargetSelection-v0", "vsmpc/CameraVelocity-v0"])
def test_make_with_render_mode_rgb_array_returns_frames_of_the_top_view(env_id):
    import gymnasium

    env = gymnasium.make(env_id, render_mode="rgb_array", steps=12)
    assert env.spec.max_episode_steps == 375 and env.metadata["render_fps"] == 25
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (650, 800, 3) and first.dtype == np.uint8 and first.min() < 128 < first.max()
    for _ in range(10):
        env.step(env.action_space.sample())
    later = env.render()
    assert later.shape == first.shape and not np.array_equal(first, later)  # the paths so far are drawn
    assert env.unwrapped.view().steps == 11 and env.unwrapped._figure is not None
    env.close()
    assert env.unwrapped._figure is None


def test_the_frame_is_the_top_view_figure_of_the_run_so_far():
    """After the last step the frame is top_view_figure of the run's log (the same drawing code), drawn again."""
    from vsmpc import plotting

    env = TargetSelectionEnv(steps=8, render_mode="rgb_array")
    _episode(env, lambda obs: 0, 2)
    frame = env.render()
    view = env.view()
    log = env.loop.log().arrays
    for name in ("camera", "camera_model", "robots", "robots_model", "seen", "robots_desired"):
        assert np.array_equal(view.arrays[name], log[name]), name
    fig = plotting.top_view_figure(view)
    fig.canvas.draw()
    assert np.array_equal(frame, np.asarray(fig.canvas.buffer_rgba())[..., :3])


def test_human_render_mode_draws_a_pyplot_figure_and_close_frees_it():
    import matplotlib
    import matplotlib.pyplot as plt

    assert matplotlib.get_backend().lower() == "agg"  # conftest: no window in the tests
    env = TargetSelectionEnv(steps=3, render_mode="human")
    env.reset(seed=0)
    fig = env._figure
    assert fig is not None and plt.fignum_exists(fig.number) and env.render() is None
    env.step(1)
    env.close()
    assert env._figure is None and not plt.fignum_exists(fig.number)


def test_render_without_a_mode_warns_and_a_wrong_mode_is_refused():
    env = TargetSelectionEnv(steps=3)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    with pytest.raises(vsmpc.InputError, match=r"^render_mode: "):
        TargetSelectionEnv(steps=3, render_mode="ansi")


SB3_LIKE = {"dtype": np.float32, "flatten": True}


@pytest.mark.parametrize("env_class", [TargetSelectionEnv, CameraVelocityEnv])
@pytest.mark.parametrize("options", [{}, SB3_LIKE, {"dtype": np.float32}], ids=["default", "sb3", "float32"])
def test_the_gymnasium_checker_with_rendering_warns_about_nothing(env_class, options):
    import warnings

    import gymnasium

    velocity = env_class is CameraVelocityEnv
    if velocity and options:
        options = {**options, "normalize_actions": True}
    env_id = "vsmpc/CameraVelocity-v0" if velocity else "vsmpc/TargetSelection-v0"
    env = gymnasium.make(env_id, steps=20, render_mode="rgb_array", **options).unwrapped  # a spec: every mode checked
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    messages = [str(w.message) for w in caught]
    if velocity and not options:  # the bounds (16) in m/s: Gymnasium recommends the normalised option
        assert len(messages) == 1 and "symmetric and normalized space" in messages[0]
    else:
        assert messages == []


@pytest.mark.parametrize("scenario", ["crowd", "agile-uav", "altitude", "unicycles"])
def test_the_gymnasium_checker_on_other_scenarios_in_the_sb3_configuration(scenario):
    import warnings

    import gymnasium

    made = gymnasium.make("vsmpc/TargetSelection-v0", scenario=scenario, steps=20, render_mode="rgb_array", **SB3_LIKE)
    env = made.unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []
    obs, _ = env.reset(seed=0)
    assert all(np.ndim(v) == 1 for v in obs.values())


def test_crowd_by_name_through_make():
    import gymnasium

    env = gymnasium.make("vsmpc/TargetSelection-v0", scenario="crowd", steps=5)
    obs, _ = env.reset(seed=0)
    assert env.action_space.n == 11 and obs["uncertainty"].shape == (11,) and obs["robots_model"].shape == (10, 2)


@pytest.mark.parametrize("seed", [0, 1, 2, 5])
def test_rule_20_from_the_observation_alone_is_the_envs_own_choice(seed):
    """select(p_j(t_{k+N}), p_max_j) of the observation's fields equals PaperSelection on the loop's own observation
    at every step, and the episode it plays is `vsmpc run --seed s` bit for bit."""
    from vsmpc.uncertainty import select

    env = TargetSelectionEnv()
    own = PaperSelection()

    def act(obs):
        j = select(obs["uncertainty_predicted"], obs["thresholds"])
        assert j == own.select(env.loop.observation)
        loop_obs = env.loop.observation
        assert np.array_equal(obs["uncertainty"], loop_obs.uncertainty)
        assert np.array_equal(obs["uncertainty_growth"], loop_obs.uncertainty_growth)
        return j

    _, info = _episode(env, act, seed)
    ref = vsmpc.simulate(env.scenario, seed=seed)
    assert np.array_equal(env.loop.log()["selected"], ref.arrays["selected"])
    assert np.array_equal(env.loop.log()["uncertainty"], ref.arrays["uncertainty"])
    summary = vsmpc.results.metrics(ref)
    assert info["is_success"] == summary["strict"] and info["lost"] is False


def test_the_observation_fields_against_the_estimator():
    """Thresholds p_max_j (23), growth τ²σ_j² (18), and (19): p_j(t_{k+N}) = σ_s² if seen, else p_j(t_k) + N·growth."""
    env = TargetSelectionEnv(steps=30)
    obs, _ = env.reset(seed=0)
    est, s = env.loop.estimator, env.scenario
    assert np.array_equal(obs["thresholds"], est.thresholds)
    sig = np.array([s.camera.sigma, *(r.sigma for r in s.robots)])
    assert np.allclose(obs["uncertainty_growth"], s.tau**2 * sig**2, rtol=1e-12, atol=0)
    for _ in range(5):
        obs, *_ = env.step(1)
    n = env.loop.horizon
    seen = obs["seen"].astype(bool)
    assert seen.any() and not seen.all()
    sigma_s2 = env.scenario.sensor.sigma**2
    predicted = np.where(seen, sigma_s2, obs["uncertainty"] + n * obs["uncertainty_growth"])  # (19)
    assert np.allclose(obs["uncertainty_predicted"], predicted, rtol=1e-12, atol=0)
    assert np.allclose(obs["uncertainty_ratio"], obs["uncertainty"] / obs["thresholds"])
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("seed", [0, 4])
def test_the_lookahead_as_a_function_of_the_observation(seed):
    """LookaheadSelection on as_observation(obs) chooses at every step what it chooses on the loop's observation."""
    from vsmpc.controllers.lookahead import LookaheadSelection
    from vsmpc.envs import as_observation

    env = TargetSelectionEnv(steps=200)
    mine, theirs = LookaheadSelection(env.scenario), LookaheadSelection(env.scenario)

    def act(obs):
        j = mine.select(as_observation(obs))
        assert j == theirs.select(env.loop.observation)
        return j

    seen, _ = _episode(env, act, seed)
    assert len({int(np.argmax(o["seen"])) for o in seen if o["seen"].any()}) == 3  # every target was visited


@pytest.mark.parametrize("scenario", ["agile-uav", "altitude"])
def test_as_observation_carries_the_on_board_states(scenario):
    from vsmpc.envs import as_observation

    env = TargetSelectionEnv(scenario=scenario, steps=5, **SB3_LIKE)
    obs, _ = env.reset(seed=0)
    back, loop_obs = as_observation(obs), env.loop.observation
    assert set(back.known) == set(loop_obs.known)
    assert back.robots_model.shape == loop_obs.robots_model.shape
    for name, v in loop_obs.known.items():
        assert np.allclose(back.known[name], v, rtol=1e-6) and np.shape(back.known[name]) == np.shape(v)


def test_is_success_and_lost_in_the_last_info_only():
    env = TargetSelectionEnv(steps=60)
    env.reset(seed=0)
    for _ in range(59):
        *_, info = env.step(1)
        assert "is_success" not in info and "lost" not in info
    *_, terminated, truncated, info = env.step(1)
    assert truncated and not terminated and info["lost"] is False
    assert info["is_success"] is False  # the landmark was never corrected: p_0 over p_max_0
    assert info["is_success"] == vsmpc.results.metrics(env.loop.log())["strict"]


def test_a_lost_robot_ends_the_episode_with_lost_and_no_success():
    env = CameraVelocityEnv(normalize_actions=True)
    env.reset(seed=0)
    steps = 0
    while True:
        *_, terminated, truncated, info = env.step(np.array([-1.0, -1.0]))  # fly away, never correct a robot
        steps += 1
        if terminated or truncated:
            break
    assert terminated and info["lost"] is True and info["is_success"] is False and steps < 375


def test_normalised_actions_map_onto_the_bounds_16():
    env = CameraVelocityEnv(steps=5, dtype=np.float32, normalize_actions=True)
    assert env.action_space == gymnasium_box(-1.0, 1.0, np.float32)
    obs, _ = env.reset(seed=0)
    assert all(v.dtype == (np.int8 if k == "seen" else np.float32) for k, v in obs.items())
    cam = env.scenario.camera
    lo, hi = np.array(cam.velocity_min), np.array(cam.velocity_max)
    middle = [(lo[0] + hi[0]) / 2, lo[1] + 0.75 * (hi[1] - lo[1])]
    for a, u in (([-1.0, -1.0], lo), ([1.0, 1.0], hi), ([0.0, 0.5], middle)):
        *_, info = env.step(np.array(a, dtype=np.float32))
        assert np.allclose(info["u_camera"], u, rtol=0, atol=1e-12)
    from vsmpc.envs import InvalidAction

    with pytest.raises(InvalidAction, match=r"is not in the action space Box\(-1.0, 1.0, \(2,\), float32\)$"):
        env.step(np.array([1.5, 0.0]))


def gymnasium_box(lo, hi, dtype):
    from gymnasium import spaces

    return spaces.Box(lo, hi, (2,), dtype)


def test_flattened_and_float32_observations_are_the_defaults_cast():
    a = TargetSelectionEnv(steps=10, scenario="crowd")
    b = TargetSelectionEnv(steps=10, scenario="crowd", **SB3_LIKE)
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    for _ in range(5):
        oa, *_ = a.step(2)
        ob, *_ = b.step(2)
    assert set(oa) == set(ob) and ob["robots_model"].shape == (20,)
    for k in oa:
        assert np.array_equal(ob[k], oa[k].reshape(ob[k].shape).astype(ob[k].dtype)), k
    with pytest.raises(vsmpc.InputError, match=r"^dtype: "):
        TargetSelectionEnv(steps=3, dtype=np.int32)
    with pytest.raises(vsmpc.InputError, match=r"^normalize_actions: "):
        CameraVelocityEnv(steps=3, normalize_actions="yes")


def test_the_ppo_example_evaluates_its_rules_without_stable_baselines3():
    """examples/train_ppo.py needs SB3 and torch (not dependencies) only for PPO: its rule-(20) and look-ahead
    evaluation is run here on two short episodes of the seeds it keeps out of training."""
    import runpy
    from pathlib import Path

    import gymnasium

    example = runpy.run_path(str(Path(__file__).parents[1] / "examples" / "train_ppo.py"), run_name="train_ppo")
    env = gymnasium.make(example["ENV_ID"], steps=40)
    first = example["EVAL_SEED"]
    runs = [example["episode"](env, seed, example["rule_20"]) for seed in (first, first + 1)]
    assert all(r == (0.0, True, False) for r in runs)
    assert example["TRAIN_SEED"] > example["EVAL_SEED"] + 1000  # training never resets to an evaluation seed first
