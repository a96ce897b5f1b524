"""The public API driven with arbitrary values (issue 27): ``ClosedLoop(...)`` with any scenario, horizon,
solver, controller, selection, estimator, steps, seed and noise and a policy answering anything,
``Scenario.with_(**anything)``, and the two environments' ``reset``/``step`` with any action.

Each example ends in an :class:`~vsmpc.errors.InputError` of one line (for actions, Gymnasium's
``InvalidAction``) or in a valid run whose logged states are all finite; any other exception fails.
About 20 s in all on one core; ``VSMPC_FUZZ_SCALE=50`` runs 50 times as many examples.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import vsmpc
from vsmpc import ClosedLoop, InputError
from vsmpc.noise import Noise, draw_noise
from vsmpc.scenario import paper_scenario

S = paper_scenario()
SCALE = int(os.environ.get("VSMPC_FUZZ_SCALE", "1"))


def fuzz(examples: int) -> Any:
    return settings(max_examples=examples * SCALE, deadline=None, suppress_health_check=[HealthCheck.too_slow])


STATES = ("camera", "robots", "camera_model", "robots_model", "uncertainty", "covariance", "u_camera")
"""The logged states that must be finite in every valid run."""

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.complex_numbers(max_magnitude=1e3),
    st.text(max_size=6),
    st.sampled_from([b"paper", (1, 2), [1.0, 2.0], {"a": 1}, object(), np.array([1, 2]), np.zeros((2, 2)), ...]),
    st.sampled_from([np.int64(1), np.float32(1.5), np.bool_(True), np.array(2), np.array(np.nan), float("nan")]),
)
"""Values of every type, valid for no argument or by chance."""

targets = st.one_of(st.integers(min_value=-3, max_value=5), junk, st.sampled_from([0.0, 1.0, 2.0, np.int8(1)]))
"""What a policy might answer, or an override might be: targets, near misses and junk."""


class Answering:
    """A selection policy whose ``select`` answers the given values in turn."""

    name = "fuzzed"

    def __init__(self, answers: list[Any]) -> None:
        self.answers = answers or [0]
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def select(self, obs: Any) -> Any:
        answer = self.answers[self.k % len(self.answers)]
        self.k += 1
        return answer


def assert_one_line(err: BaseException) -> None:
    text = str(err)
    assert text and "\n" not in text, text


def assert_finite(log: vsmpc.RunLog) -> None:
    for name in STATES:
        assert np.all(np.isfinite(log[name])), name


@st.composite
def noises(draw: st.DrawFn, steps: Any) -> Any:
    """None, the draws of a seed (of the run's K or another), draws with a bad value, or junk."""
    kind = draw(st.sampled_from(["none", "none", "seed", "seed", "other", "bad", "junk"]))
    k = steps if isinstance(steps, int) and not isinstance(steps, bool) and 1 <= steps <= 8 else 3
    if kind == "none":
        return None
    if kind == "seed":
        return draw_noise(draw(st.integers(0, 10)), k, 2)
    if kind == "other":
        return draw_noise(0, draw(st.integers(1, 5)), draw(st.integers(1, 3)))
    if kind == "bad":  # built here: the Noise itself may refuse it
        value = draw(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(1e300), junk))
        n = draw_noise(0, k, 2)
        camera = n.camera.astype(object)
        camera[0, 0] = value
        return lambda: Noise(camera, n.robots, n.measurements)
    return draw(junk)


VALID: dict[str, Any] = {
    "scenario": st.sampled_from([S, "paper", "crowd"]),
    "horizon": st.one_of(st.none(), st.integers(1, 30), st.just("auto")),
    "solver": st.sampled_from(["dp", "qp"]),
    "controller": st.sampled_from([None, "mpc", "round-robin", "greedy"]),
    "selection": st.one_of(
        st.sampled_from([None, "paper", "lookahead", "round-robin", "greedy"]),
        st.lists(targets, min_size=1, max_size=4).map(Answering),
        st.lists(st.integers(0, 2), min_size=1, max_size=4).map(Answering),
    ),
    "estimator": st.sampled_from([None, "paper", "kalman", "oracle"]),
    "steps": st.integers(1, 6),
    "seed": st.integers(0, 2**63 - 1),
    "engine": st.sampled_from(["auto", "python"]),
}
"""A valid value of each argument (a policy's answers may still be anything)."""

WRONG: dict[str, Any] = {
    "scenario": st.one_of(st.sampled_from(["nope", "", None, 3]), junk),
    "horizon": st.one_of(st.sampled_from([0, -1, 10**5, 2.5, "22"]), junk),
    "solver": st.one_of(st.sampled_from(["nope", "DP", ""]), junk),
    "controller": st.one_of(st.sampled_from(["nope", Answering([0])]), junk),
    "selection": st.one_of(st.sampled_from(["nope", ""]), junk),
    "estimator": st.one_of(st.sampled_from(["nope", Answering([0])]), junk),
    "steps": st.one_of(st.sampled_from([0, -1, 10**12, 2.0, "3", True]), junk),
    "seed": st.one_of(st.sampled_from([-1, 2**63, 1.5, "0"]), junk),
    "engine": st.one_of(st.sampled_from(["compiled", "nope"]), junk),
}
"""Values (mostly) wrong for each argument."""


@st.composite
def loop_arguments(draw: st.DrawFn) -> dict[str, Any]:
    """Every argument valid but up to three (none in about a third of the examples), and a noise."""
    wrong = draw(st.one_of(st.just(set()), st.sets(st.sampled_from(sorted(VALID)), max_size=3)))
    args = {name: draw(WRONG[name] if name in wrong else VALID[name]) for name in VALID}
    args["noise"] = draw(noises(args["steps"]))
    return args


@fuzz(200)
@given(args=loop_arguments(), overrides=st.lists(st.one_of(st.none(), targets), max_size=6))
def test_closed_loop_with_arbitrary_arguments_is_an_input_error_or_a_finite_run(args, overrides):
    scenario = args.pop("scenario")
    try:
        if callable(args["noise"]):
            args["noise"] = args["noise"]()
        loop = ClosedLoop(scenario, **args)
        for target in overrides:
            if loop.done:
                break
            loop.step(target=target)
        loop.run()
    except InputError as err:
        assert_one_line(err)
        event("InputError")
        return
    event("valid run")
    log = loop.log()
    assert log["t"].size == loop.steps
    assert_finite(log)
    assert np.all((log["selected"] >= 0) & (log["selected"] <= loop.scenario.n_robots))


def records() -> dict[str, Any]:
    return {
        "camera": S.camera,
        "sensor": S.sensor,
        "robots": S.robots[0],
        "tolerance": S.tolerance,
        "solver": S.solver,
        "controller": S.controller,
        "estimator": S.estimator,
    }


@st.composite
def scenario_changes(draw: st.DrawFn) -> dict[str, Any]:
    """Top-level changes: junk, a valid value, a record with one field replaced by junk, or an unknown name."""
    names = [f.name for f in dataclasses.fields(S)]
    keys = draw(st.lists(st.one_of(st.sampled_from(names), st.sampled_from(["robot", "Tau", "x"])), max_size=3))
    changes: dict[str, Any] = {}
    for key in keys:
        how = draw(st.sampled_from(["junk", "same", "record"]))
        record = records().get(key)
        if how == "record" and record is not None:
            field = draw(st.sampled_from([f.name for f in dataclasses.fields(record)]))
            value = draw(st.one_of(junk, st.tuples(junk, junk)))
            replaced = dataclasses.replace(record, **{field: value})
            changes[key] = (replaced, *S.robots[1:]) if key == "robots" else replaced
        elif how == "same" and hasattr(S, key):
            changes[key] = getattr(S, key)
        else:
            changes[key] = draw(junk)
    return changes


@fuzz(300)
@given(changes=scenario_changes())
def test_with_arbitrary_changes_is_an_input_error_or_a_valid_scenario(changes):
    try:
        s = S.with_(**changes)
    except InputError as err:
        assert_one_line(err)
        event("InputError")
        return
    event("valid scenario")
    assert isinstance(s, vsmpc.Scenario) and vsmpc.scenario.validate(s) is s


_ENVS: dict[str, Any] = {}


def env(kind: str) -> Any:
    """One environment of each kind for the whole module (built on first use)."""
    if kind not in _ENVS:
        from vsmpc.envs import CameraVelocityEnv, TargetSelectionEnv

        _ENVS[kind] = (TargetSelectionEnv if kind == "target" else CameraVelocityEnv)(steps=8)
    return _ENVS[kind]


actions = st.one_of(
    targets,
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), junk), max_size=3),
    st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
    st.builds(np.array, st.lists(st.floats(-3, 3), min_size=2, max_size=2)),
    st.builds(lambda a, b: np.array([a, b], dtype=np.float32), st.floats(-3, 3, width=32), st.floats(-3, 3, width=32)),
)


@pytest.mark.parametrize("kind", ["target", "velocity"])
@fuzz(100)
@given(seed=st.one_of(st.none(), st.integers(0, 2**64), junk), moves=st.lists(actions, min_size=1, max_size=10))
def test_environments_with_arbitrary_actions_raise_invalid_action_or_step(kind, seed, moves):
    from vsmpc.envs import InvalidAction

    e = env(kind)
    try:
        e.reset(seed=seed)
    except InputError as err:
        assert_one_line(err)
        e.reset(seed=0)
    for action in moves:
        k = e.loop.k
        try:
            obs, reward, terminated, truncated, _ = e.step(action)
        except InvalidAction as err:
            assert_one_line(err)
            assert e.loop.k == k  # refused before the step
            event("InvalidAction")
            continue
        event("step")
        assert e.action_space.contains(_as_action(action, kind)) and e.loop.k == k + 1
        assert math.isfinite(reward) and all(np.all(np.isfinite(v)) for v in obs.values())
        if terminated or truncated:
            e.reset(seed=1)
    assert_finite(e.loop.log()) if e.loop.k else None


def _as_action(action: Any, kind: str) -> Any:
    if kind == "target":
        return np.int64(action)
    return np.asarray(action, dtype=np.float64)
