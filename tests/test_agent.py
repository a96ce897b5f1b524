"""The agent apart from the world: it reads only measurements, a run replays from its log, and an
outside source of measurements (a fake external clock and camera) drives it."""

from __future__ import annotations

import ast
import dataclasses
import runpy
from pathlib import Path

import numpy as np
import pytest

import vsmpc
from vsmpc.cli import main
from vsmpc.errors import InputError
from vsmpc.messages import Measurement
from vsmpc.scenario_file import packaged_names

SRC = Path(__file__).resolve().parents[1] / "src" / "vsmpc"
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("name", packaged_names())
def test_every_packaged_scenario_replays_bit_for_bit_from_its_run_folder(name, tmp_path):
    out = tmp_path / name
    assert main(["run", name, "--steps", "200", "--no-figures", "--quiet", "--out", str(out)]) == 0
    again = vsmpc.replay(out)
    logged = dict(np.load(out / "run.npz"))
    assert not again.differences(logged)
    assert len(again.commands) == 200 and set(again.arrays) >= {"selected", "u_camera", "camera_model"}
    for extra in ("camera_acceleration", "robots_input", "climb_rate"):  # the models' commands too
        if extra in logged:
            assert np.array_equal(again.arrays[extra], logged[extra])


@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("crowd", {"selection": "lookahead", "search": True}),
        ("three-robots", {"estimator": "kalman"}),
        ("unicycles", {"estimator": "kalman", "selection": "lookahead"}),
        ("paper", {"estimator": "oracle"}),
    ],
)
def test_replay_holds_for_every_estimator_and_policy(name, options):
    s = vsmpc.load(name)
    est = options.pop("estimator", "paper")
    s = s.with_(
        estimator=dataclasses.replace(s.estimator, kind=est), controller=dataclasses.replace(s.controller, **options)
    )
    log = vsmpc.simulate(s, seed=3, steps=250)
    assert not vsmpc.replay(log).differences(log.arrays)


@pytest.mark.parametrize("controller", ["round-robin", "greedy"])
def test_the_baselines_replay_too(controller):
    log = vsmpc.simulate(vsmpc.load("patrol"), seed=1, steps=150, controller=controller)
    assert not vsmpc.replay(log).differences(log.arrays)


def test_a_replay_that_differs_says_where():
    log = vsmpc.simulate(vsmpc.paper_scenario(), seed=0, steps=120)
    other = vsmpc.replay(log, selection="round-robin")
    assert "selected" in other.differences(log.arrays)


def test_the_log_holds_what_the_world_measured():
    s = vsmpc.paper_scenario()
    log = vsmpc.simulate(s, seed=2, steps=80)
    noise = vsmpc.simulation.draw_noise(2, 80, s.n_robots).measurements
    rel = np.concatenate([(log["camera"] - np.array(s.landmark))[:, None], log["robots"] - log["camera"][:, None]], 1)
    assert np.allclose(log["measurement"], rel + s.sensor.sigma * noise, atol=1e-14, rtol=0)
    assert np.all(log["measurement_sigma"] == s.sensor.sigma)
    inside = np.all(np.abs(log["measurement"]) <= 0.08, axis=-1)
    assert np.array_equal(log["seen"], inside)


def test_nothing_of_the_agent_reads_the_world():
    """The agent's side imports no simulator: its modules never name the world, the noise or the loop."""
    agent_side = [
        SRC / "agent.py",
        *sorted((SRC / "controllers").glob("*.py")),
        *sorted((SRC / "estimators").glob("*.py")),
    ]
    for path in agent_side:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module not in ("vsmpc.world", "vsmpc.noise", "vsmpc.closed_loop", "vsmpc.simulation"), path


def test_the_agent_runs_on_measurements_alone():
    """An agent and a world never introduced to each other: measurements go one way, commands the other."""
    s = vsmpc.load("three-robots")
    loop = vsmpc.ClosedLoop(s, seed=5, steps=100)
    ref = []
    while not loop.done:
        ref.append(loop.step().command)
    world = vsmpc.World(s)
    world.reset(vsmpc.simulation.draw_noise(5, 100, s.n_robots))
    from vsmpc.validation import check_runnable

    agent = vsmpc.Agent(s, loop.horizon, check_runnable(s, loop.horizon, 100))
    for k in range(100):
        cmd = agent.act(agent.observe(k, world.measure(k)))
        world.apply(cmd)
        agent.propagate(cmd)
        assert cmd.target == ref[k].target and np.array_equal(cmd.velocity, ref[k].velocity)
        assert np.array_equal(cmd.robots, ref[k].robots)


def test_the_oracle_takes_the_truth_and_hardware_gives_none():
    s = vsmpc.paper_scenario().with_(estimator=vsmpc.scenario.EstimatorSettings(kind="oracle"))
    log = vsmpc.simulate(s, seed=1, steps=100)
    assert np.array_equal(log["camera_model"], log["camera"]) and np.array_equal(log["robots_model"], log["robots"])
    paper = vsmpc.simulate(vsmpc.paper_scenario(), seed=1, steps=100)
    assert np.array_equal(log["seen"][0], paper["seen"][0])  # the same world, the same first sighting
    from vsmpc.estimators import make_estimator
    from vsmpc.models import camera_model, robot_model

    oracle = make_estimator("oracle", s, camera_model(s), robot_model(s))
    with pytest.raises(InputError, match=r"^estimator\.kind: needs the real positions"):
        oracle.correct(Measurement(np.zeros((3, 2)), np.zeros(3, dtype=bool)))


def test_replay_refuses_a_folder_without_measurements(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "--steps", "20", "--no-figures", "--quiet", "--out", str(out)]) == 0
    arrays = dict(np.load(out / "run.npz"))
    del arrays["measurement"]
    np.savez(out / "run.npz", **arrays)
    with pytest.raises(InputError, match="no measurements"):
        vsmpc.replay(out)


def test_the_hardware_example_runs_with_its_fake_clock_and_camera(capsys):
    runpy.run_path(str(EXAMPLES / "hardware_loop.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "commands equal to the simulated run's: True" in out


def test_the_layout_names_targets_and_states_apart():
    from vsmpc.layout import Layout

    paper = Layout(n_robots=2)
    assert paper.target_names() == ["landmark", "robot 1", "robot 2"]
    assert paper.state_names() == ["camera", "robot 1", "robot 2"]
    assert [t.state for t in paper.targets] == [0, 1, 2]  # the landmark corrects the camera's state
    assert paper.labels()[0] == "camera/landmark"
    fleet = Layout(n_robots=2, n_cameras=2, n_landmarks=3)  # more cameras and landmarks are additions
    assert fleet.target_names()[:3] == ["landmark", "landmark", "landmark"] and fleet.n_targets == 5
    assert fleet.state_names() == ["camera", "camera", "robot 1", "robot 2"]
    assert [t.state for t in fleet.targets[3:]] == [2, 3]
    obs = vsmpc.ClosedLoop(vsmpc.paper_scenario(), steps=3).observation
    assert obs.layout == paper
