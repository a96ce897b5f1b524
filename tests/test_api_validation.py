"""The Python API validates what it is given, once, at its edge (issue 27): each case an InputError of one
line naming the field and the value, or a run that works; never a traceback from deep inside.

- the value a selection policy returns (and ``ClosedLoop.step(target=...)``): an integer-valued number that
  is a target, else an InputError naming the policy and the value; a policy is given read-only views;
- ``ClosedLoop``'s arguments: the scenario (a name is loaded as the command line does), the estimator,
  selection and controller objects, noise objects (type, shape, length, NaN or absurd draws);
- ``metrics()`` and ``write_run()`` of a 0-step log; ``Scenario.with_`` with a wrong field or type.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import vsmpc
from vsmpc import ClosedLoop, InputError
from vsmpc.agent import check_target
from vsmpc.controllers import PaperSelection
from vsmpc.noise import MAX_DRAW, Noise, draw_noise
from vsmpc.results import metrics, write_run
from vsmpc.scenario import paper_scenario

S = paper_scenario()


def one_line(err: pytest.ExceptionInfo[InputError]) -> str:
    text = str(err.value)
    assert "\n" not in text and "Traceback" not in text
    return text


class Fixed:
    """A selection policy that returns ``value`` at every step."""

    name = "fixed"

    def __init__(self, value):
        self.value = value

    def reset(self):
        pass

    def select(self, obs):
        return self.value


# ---------------------------------------------------------------------- 1. the policy's answer
@pytest.mark.parametrize("solver", ["dp", "qp"])
@pytest.mark.parametrize("value", [10**6, 99, 3, -1, 1.5, "a", None, np.nan, np.inf, True, np.bool_(False), [1], 2j])
def test_a_policy_answer_that_is_not_a_target_is_an_input_error_naming_the_policy(value, solver):
    """10**6 crashed dp (segfault), 99 ran on with garbage, -1 flew qp to robot 2; the rest were IndexErrors."""
    loop = ClosedLoop(S, steps=3, solver=solver, selection=Fixed(value))
    assert loop.engine == "python"  # a user's policy never runs on the compiled engine
    with pytest.raises(InputError) as err:
        loop.step()
    text = one_line(err)
    assert text.startswith("selection: the selection policy 'fixed' returned")
    assert "0 (landmark) to 2 (robot 2)" in text and repr(value)[:10] in text
    assert loop.k == 0  # nothing was applied
    loop.step(target=1)  # the loop goes on with an override
    assert loop.k == 1 and loop.log()["selected"].tolist() == [1]


@pytest.mark.parametrize("value", [np.int64(2), np.int32(1), 2.0, np.float64(1.0), np.array(2), 0])
def test_integer_valued_answers_are_accepted_as_ints(value):
    log = vsmpc.simulate(S, steps=4, selection=Fixed(value))
    assert log["selected"].tolist() == [int(value)] * 4


def test_a_subclass_of_a_builtin_policy_runs_on_python_and_is_checked():
    """The engine takes its policies by exact class: a subclass runs the Python loop, where the check is."""

    class Bad(PaperSelection):
        name = "bad"

        def select(self, obs):
            return 99

    loop = ClosedLoop(S, steps=3, selection=Bad())
    assert loop.engine == "python"
    with pytest.raises(InputError, match=r"^selection: the selection policy 'bad' returned a target that does"):
        loop.step()
    assert ClosedLoop(S, steps=3, selection=PaperSelection()).engine == "compiled"


def test_a_policy_without_a_name_is_named_by_its_class():
    class Anonymous:
        def reset(self):
            pass

        def select(self, obs):
            return "x"

    with pytest.raises(InputError, match=r"policy 'Anonymous' returned no target"):
        vsmpc.simulate(S, steps=2, selection=Anonymous())


@pytest.mark.parametrize("bad", [99, -1, 1.5, "1", np.nan, True, [1]])
def test_step_target_overrides_are_checked_on_both_engines(bad):
    for engine in ("auto", "python"):
        loop = ClosedLoop(S, steps=3, engine=engine)
        with pytest.raises(InputError, match=r"^target: must be an integer from 0 \(landmark\) to 2"):
            loop.step(target=bad)
        assert loop.k == 0
        loop.step(target=np.int64(2))
        assert loop.log()["selected"].tolist() == [2]


def test_check_target_converts_and_refuses():
    assert check_target(np.array(1), 3) == 1 and type(check_target(np.int8(2), 3)) is int
    assert check_target(2.0, 3) == 2
    for bad in (3, -1, 0.5, True, np.bool_(True), "0", None, np.array([1]), float("nan"), 10**30):
        with pytest.raises(InputError):
            check_target(bad, 3)


def test_a_policy_that_edits_the_observation_in_place_cannot_change_the_run():
    """The observation's arrays are the estimator's: a policy is given read-only views."""

    class Editor:
        name = "editor"

        def reset(self):
            pass

        def select(self, obs):
            obs.uncertainty[:] = 0.0
            return 0

    with pytest.raises(ValueError, match="read-only"):
        vsmpc.simulate(S, steps=2, selection=Editor())

    seen = []

    class Reader:
        name = "reader"

        def reset(self):
            pass

        def select(self, obs):
            arrays = [obs.camera_model, obs.robots_model, obs.uncertainty, obs.uncertainty_predicted]
            arrays += [obs.thresholds, obs.seen, obs.desired_window]
            seen.append(all(not a.flags.writeable for a in arrays))
            with pytest.raises(TypeError):
                obs.known["x"] = 1  # type: ignore[index]
            return PaperSelection().select(obs)

    a = vsmpc.simulate(S, steps=30, selection=Reader())
    b = vsmpc.simulate(S, steps=30)
    assert all(seen) and len(seen) == 30
    for name in b.arrays:
        if name != "solve_time":
            assert np.array_equal(a[name], b[name], equal_nan=True), name


def test_the_builtin_policies_do_not_edit_the_observation():
    """They are given the observation itself (no views): check that none of them writes into it."""
    from vsmpc.controllers import make_selection

    loop = ClosedLoop(S, steps=40, engine="python")
    policies = [make_selection(name, S) for name in ("paper", "lookahead", "round-robin", "greedy")]
    while not loop.done:
        obs = loop._current()
        before = [a.copy() for a in (obs.camera_model, obs.robots_model, obs.uncertainty, obs.desired_window)]
        for p in policies:
            p.select(obs)
        after = (obs.camera_model, obs.robots_model, obs.uncertainty, obs.desired_window)
        assert all(np.array_equal(x, y) for x, y in zip(before, after, strict=True))
        loop.step()


def test_the_public_observation_is_read_only_on_both_engines():
    for engine in ("compiled", "python"):
        loop = ClosedLoop(S, steps=3, engine=engine)
        obs = loop.observation
        with pytest.raises(ValueError, match="read-only"):
            obs.uncertainty[0] = 0.0
        with pytest.raises(ValueError, match="read-only"):
            obs.desired_window[0, 0, 0] = 0.0
        assert loop.reset().uncertainty.flags.writeable is False


def test_a_controller_object_is_given_read_only_views_and_its_plan_is_checked():
    from vsmpc.controllers.full_speed import FullSpeedController
    from vsmpc.controllers.selection import GreedySelection
    from vsmpc.solution import Solution

    class Mine(FullSpeedController):
        def plan(self, obs, target):
            assert not obs.robots_model.flags.writeable
            sol = super().plan(obs, target)
            return dataclasses.replace(sol, u=sol.u * np.nan) if obs.k == 2 else sol

    loop = ClosedLoop(S, steps=5, controller=Mine(S, GreedySelection()))
    loop.step()
    loop.step()
    with pytest.raises(InputError, match=r"^controller: the controller 'greedy' planned no finite first command"):
        loop.step()
    assert isinstance(loop.log()["u_camera"], np.ndarray) and loop.k == 2
    assert Solution  # the type the check asks for


# ---------------------------------------------------------------------- 2. ClosedLoop's arguments
def test_a_scenario_name_or_path_is_loaded_as_the_command_line_does(tmp_path):
    a = ClosedLoop("crowd", steps=3)
    assert a.scenario == vsmpc.load("crowd")
    path = tmp_path / "mine.toml"
    from vsmpc.scenario_file import PACKAGED

    path.write_text((PACKAGED / "paper.toml").read_text())
    assert ClosedLoop(path, steps=2).scenario == vsmpc.load(path)
    log = vsmpc.simulate("paper", steps=5)
    assert np.array_equal(log["camera"], vsmpc.simulate(S, steps=5)["camera"])


@pytest.mark.parametrize(
    ("kwargs", "start"),
    [
        ({"scenario": None}, "scenario: expected a Scenario"),
        ({"scenario": 3}, "scenario: expected a Scenario"),
        ({"scenario": "no-such-scenario"}, "scenario: cannot read file"),
        ({"estimator": 3}, "estimator: expected an estimator name"),
        ({"selection": 3}, "selection: expected a selection policy name"),
        ({"controller": 3}, "controller: expected a controller name"),
        ({"controller": object()}, "controller: expected a controller name"),
        ({"estimator": "nope"}, "estimator.kind: unknown estimator"),
        ({"selection": "nope"}, "controller.selection: unknown selection policy"),
        ({"controller": "nope"}, "controller: unknown controller"),
        ({"controller": PaperSelection}, "controller: expected a controller name"),
        ({"selection": PaperSelection}, "selection: expected a selection policy name (paper"),
        ({"engine": ["auto"]}, "engine: unknown engine"),
        ({"engine": np.array([1, 2])}, "engine: unknown engine"),
        ({"horizon": "22"}, "horizon: must be an integer >= 1"),
        ({"horizon": 0}, "horizon: must be an integer >= 1"),
        ({"steps": 0}, "steps: must be an integer >= 1"),
        ({"steps": 2.0}, "steps: must be an integer >= 1"),
        ({"steps": 10**12}, "steps: must be <= "),
        ({"seed": -1}, "seed: must be an integer from 0"),
        ({"seed": "1"}, "seed: must be an integer from 0"),
        ({"solver": 3}, "solver: unknown solver"),
    ],
)
def test_wrong_closed_loop_arguments_are_one_input_error(kwargs, start):
    args = {"scenario": S, "steps": 3, **kwargs}
    scenario = args.pop("scenario")
    with pytest.raises(InputError) as err:
        ClosedLoop(scenario, **args)
    assert one_line(err).startswith(start)


def test_an_estimator_object_missing_part_of_its_protocol_names_what_is_missing():
    class Half:
        def reset(self):
            pass

    with pytest.raises(InputError, match=r"^estimator: expected .*: this one has no correct\(\), predict\(\)"):
        ClosedLoop(S, steps=3, estimator=Half())


def test_a_selection_with_a_controller_object_is_refused_not_ignored():
    from vsmpc.controllers.full_speed import FullSpeedController
    from vsmpc.controllers.selection import GreedySelection

    with pytest.raises(InputError, match=r"^selection: a controller object has its own selection policy"):
        ClosedLoop(S, steps=3, controller=FullSpeedController(S, GreedySelection()), selection="paper")


def test_horizon_auto_is_accepted():
    assert ClosedLoop(S, steps=2, horizon="auto").horizon == vsmpc.horizon.resolve(S.with_(horizon="auto"))


def test_run_refuses_a_chunk_that_would_never_end_and_a_progress_that_is_not_callable():
    loop = ClosedLoop(S, steps=3)
    with pytest.raises(InputError, match=r"^chunk: must be an integer >= 1"):
        loop.run(progress=print, chunk=0)
    with pytest.raises(InputError, match=r"^progress: expected a function"):
        loop.run(progress=3)
    assert loop.k == 0


# ---------------------------------------------------------------------- noise objects
def paper_noise(steps: int = 3) -> Noise:
    return draw_noise(0, steps, 2)


@pytest.mark.parametrize(
    ("make", "start"),
    [
        (lambda n: 3, "noise: expected a vsmpc.noise.Noise"),
        (lambda n: {"camera": n.camera}, "noise: expected a vsmpc.noise.Noise"),
        (lambda n: paper_noise(5), "noise[camera]: expected shape (3, 2)"),
        (lambda n: draw_noise(0, 3, 3), "noise[robots]: expected shape (3, 2, 2)"),
    ],
)
def test_a_noise_object_of_the_wrong_type_length_or_robots_is_refused(make, start):
    with pytest.raises(InputError) as err:
        ClosedLoop(S, steps=3, noise=make(paper_noise()))
    assert one_line(err).startswith(start)
    loop = ClosedLoop(S, steps=3)
    with pytest.raises(InputError):
        loop.reset(noise=make(paper_noise()))
    loop.run()  # the loop was left as it was


@pytest.mark.parametrize(
    ("fields", "start"),
    [
        ({"camera": np.full((3, 2), np.nan)}, "noise[camera]: draws must be finite"),
        ({"robots": np.full((3, 2, 2), 1e300)}, "noise[robots]: draws must be finite"),
        ({"measurements": np.full((3, 3, 2), -np.inf)}, "noise[measurements]: draws must be finite"),
        ({"camera": np.full((3, 2), MAX_DRAW * 1.01)}, "noise[camera]: draws must be finite"),
        ({"camera": np.zeros((3, 3))}, "noise[camera]: expected shape (3, 2)"),
        ({"robots": np.zeros((3, 2))}, "noise[robots]: expected an array of 3 dimensions"),
        ({"measurements": np.zeros((3, 2, 2))}, "noise[measurements]: expected shape (3, 3, 2)"),
        ({"camera": np.zeros((4, 2))}, "noise[robots]: expected shape (4, 2, 2)"),
        ({"camera": "abc"}, "noise[camera]: expected an array of real numbers"),
        ({"camera": None}, "noise[camera]: expected an array of real numbers"),
        ({"camera": np.zeros((3, 2), dtype=bool)}, "noise[camera]: expected an array of real numbers"),
        ({"camera": np.zeros((3, 2), dtype=complex)}, "noise[camera]: expected an array of real numbers"),
        ({"camera": [[1.0, 2.0], [3.0]]}, "noise[camera]: expected an array of real numbers"),
    ],
)
def test_noise_draws_are_checked_when_built(fields, start):
    n = paper_noise()
    with pytest.raises(InputError) as err:
        Noise(**{"camera": n.camera, "robots": n.robots, "measurements": n.measurements, **fields})
    assert one_line(err).startswith(start)


def test_noise_of_other_real_dtypes_is_converted_and_float64_is_kept_as_it_is():
    n = paper_noise()
    same = Noise(n.camera, n.robots, n.measurements)
    assert same.camera is n.camera and same.robots is n.robots
    other = Noise(n.camera.astype(np.float32), n.robots.tolist(), np.zeros((3, 3, 2), dtype=np.int16))
    assert other.camera.dtype == np.float64 and other.robots.dtype == np.float64 and other.measurements.dtype == float
    log = vsmpc.simulate(S, steps=3, noise=other)
    assert np.all(np.isfinite(log["camera"]))


def test_the_largest_allowed_draws_give_finite_states():
    n = Noise(np.full((40, 2), MAX_DRAW), np.full((40, 2, 2), -MAX_DRAW), np.full((40, 3, 2), MAX_DRAW))
    log = vsmpc.simulate(S, steps=40, noise=n)
    for name in ("camera", "robots", "camera_model", "robots_model", "uncertainty", "u_camera"):
        assert np.all(np.isfinite(log[name])), name


# ---------------------------------------------------------------------- results of a 0-step log
def test_metrics_and_write_run_of_a_0_step_log_are_input_errors(tmp_path):
    log = ClosedLoop(S, steps=3).log()
    assert log["t"].size == 0
    with pytest.raises(InputError, match=r"^log: a run log needs at least one step"):
        metrics(log)
    out = tmp_path / "run"
    with pytest.raises(InputError, match=r"^log: a run log needs at least one step"):
        write_run(log, out)
    assert list(tmp_path.iterdir()) == []  # nothing was created, not even a temporary folder
    with pytest.raises(InputError, match=r"^log: expected a RunLog"):
        metrics({"t": np.zeros(3)})  # type: ignore[arg-type]
    loop = ClosedLoop(S, steps=3)
    loop.step()
    assert metrics(loop.log())["steps_seen"] is not None  # one step is enough
    assert write_run(loop.log(), out) == out


def test_replay_refuses_what_is_not_a_run():
    with pytest.raises(InputError, match=r"^source: expected a RunLog or a run folder"):
        vsmpc.replay(3)  # type: ignore[arg-type]
    log = vsmpc.simulate(S, steps=3)
    with pytest.raises(InputError, match=r"^selectoin: not an agent option"):
        vsmpc.replay(log, selectoin="paper")
    assert vsmpc.replay(log).differences(log.arrays) == []


# ---------------------------------------------------------------------- Scenario.with_
@pytest.mark.parametrize(
    ("changes", "start"),
    [
        ({"robots": (1, 2)}, "robots[0]: expected a Robot"),
        ({"robots": [S.robots[0]]}, "robots: expected a tuple of Robot"),
        ({"robots": ()}, "robots: at least one robot"),
        ({"unknown_field": 1}, "unknown_field: not a field of Scenario"),
        ({"sensor": "square"}, "sensor: expected a Sensor"),
        ({"camera": None}, "camera: expected a Camera"),
        ({"tolerance": "x"}, "tolerance: expected a Tolerance"),
        ({"solver": "dp"}, "solver: expected a SolverSettings"),
        ({"estimator": "kalman"}, "estimator: expected an EstimatorSettings"),
        ({"controller": "mpc"}, "controller: expected a ControllerSettings"),
        ({"horizon": np.array([1, 2])}, "simulation.horizon: expected an integer"),
        ({"horizon": "Auto"}, "simulation.horizon: expected an integer"),
        ({"tau": None}, "simulation.tau: expected a number"),
        ({"landmark": "ab"}, "landmark.position: expected a pair"),
    ],
)
def test_with_refuses_wrong_fields_and_types_in_one_line(changes, start):
    with pytest.raises(InputError) as err:
        S.with_(**changes)
    assert one_line(err).startswith(start)


def test_with_penalty_weight_array_is_an_input_error():
    with pytest.raises(InputError, match=r"^solver.penalty_weight: expected a number"):
        S.with_(solver=dataclasses.replace(S.solver, penalty_weight=np.array([1.0, 2.0])))
