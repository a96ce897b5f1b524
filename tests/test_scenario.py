"""Scenario loading, validation and the embedded paper default."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vsmpc.errors import InputError
from vsmpc.scenario import paper_scenario
from vsmpc.scenario_file import from_dict, load, to_dict

ROOT = Path(__file__).resolve().parents[1]


def test_packaged_paper_toml_equals_embedded_default():
    assert load(ROOT / "scenarios" / "paper.toml") == paper_scenario()
    assert load("paper") == paper_scenario()


def test_to_dict_round_trip():
    s = paper_scenario()
    assert from_dict(to_dict(s)) == s


def test_paper_values():
    s = paper_scenario()
    assert s.tau == 0.04 and s.steps == 375 and s.horizon == 22
    assert s.camera.position == (0.7, 0.6) and s.landmark == (0.5, 0.5)
    assert [r.sigma for r in s.robots] == [0.09, 0.08]
    # desired circles pass through the initial positions (r*(t0) = r(t0)) with the paper's velocities
    import numpy as np

    for robot, sign in zip(s.robots, (1.0, -1.0), strict=True):
        t = np.array([0.0, 0.7, 2.0])
        assert np.allclose(robot.trajectory.position(np.array([0.0]))[0], robot.position)
        v = robot.trajectory.velocity(t)
        assert np.allclose(v, sign * 0.2 * np.stack([np.cos(t), np.sin(t)], axis=1))


def test_phase_derived_from_initial_position_when_absent():
    d = to_dict(paper_scenario())
    for r in d["robots"]:
        del r["trajectory"]["phase"]
    s = from_dict(d)
    assert s == paper_scenario()


def _bad(mutate):
    d = to_dict(paper_scenario())
    mutate(d)
    with pytest.raises(InputError) as info:
        from_dict(d)
    return str(info.value)


@pytest.mark.parametrize(
    ("mutate", "fragment"),
    [
        (lambda d: d["camera"].update(sigma=-0.1), "camera.sigma"),
        (lambda d: d["camera"].update(sigma=0), "camera.sigma"),
        (lambda d: d["robots"][1].update(sigma=math.nan), "robots[1].sigma"),
        (lambda d: d["sensor"].update(sigma=math.inf), "sensor.sigma"),
        (lambda d: d["sensor"].update(fov_min=[0.1, -0.08]), "sensor.fov_min[0]"),
        (lambda d: d["camera"].update(velocity_min=[2.0, -2.0]), "camera.velocity_min[0]"),
        (lambda d: d["simulation"].update(horizon=0), "simulation.horizon"),
        (lambda d: d["simulation"].update(tau=0), "simulation.tau"),
        (lambda d: d.update(robots=[]), "robots"),
        (lambda d: d["camera"].update(speed=3), "camera.speed"),
        (lambda d: d["camera"].pop("sigma"), "camera.sigma"),
        (lambda d: d["robots"][0]["trajectory"].update(kind="spiral"), "robots[0].trajectory.kind"),
        (lambda d: d["robots"][0].update(position=[1.0]), "robots[0].position"),
        (lambda d: d["robots"][0].update(gain="fast"), "robots[0].gain"),
        (lambda d: d["tolerance"].update(delta_minus=-0.2), "tolerance.delta_minus"),
        (lambda d: d["simulation"].update(steps=1.5), "simulation.steps"),
    ],
)
def test_bad_fields_name_the_field_and_value(mutate, fragment):
    message = _bad(mutate)
    assert message.startswith(fragment + ":")
    assert ("got" in message) != ("missing" in message)  # the value, unless there is none


def test_malformed_toml_is_an_input_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[camera\nposition = [0, 0]\n")
    with pytest.raises(InputError, match="malformed TOML"):
        load(path)
    with pytest.raises(InputError, match="cannot read"):
        load(tmp_path / "missing.toml")


@given(sigma=st.floats(allow_nan=True, allow_infinity=True))
def test_any_robot_sigma_is_accepted_or_rejected_cleanly(sigma):
    d = to_dict(paper_scenario())
    d["robots"][0]["sigma"] = sigma
    if math.isfinite(sigma) and MIN_SIGMA <= sigma <= MAX_SPEED:
        assert from_dict(d).robots[0].sigma == sigma
    else:
        with pytest.raises(InputError, match=r"robots\[0\]\.sigma"):
            from_dict(d)


def test_scenarios_are_immutable():
    s = paper_scenario()
    with pytest.raises(AttributeError):
        s.tau = 1.0  # type: ignore[misc]


# ---------------------------------------------------------------- scenarios built in code are validated
def _paper_with(**robot0):
    import dataclasses

    s = paper_scenario()
    return s.with_(robots=(dataclasses.replace(s.robots[0], **robot0), s.robots[1]))


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: _paper_with(sigma=-1.0), "robots[0].sigma"),
        (lambda: _paper_with(gain=float("nan")), "robots[0].gain"),
        (lambda: _paper_with(position=(0.5, float("inf"))), "robots[0].position[1]"),
        (lambda: paper_scenario().with_(tau=0.0), "simulation.tau"),
        (lambda: paper_scenario().with_(steps=2.5), "simulation.steps"),
        (lambda: paper_scenario().with_(horizon=0), "simulation.horizon"),
        (lambda: paper_scenario().with_(landmark=(float("nan"), 0.5)), "landmark.position[0]"),
        (lambda: paper_scenario().with_(robots=()), "robots"),
    ],
)
def test_scenarios_built_in_code_are_validated(build, field):
    with pytest.raises(InputError) as info:
        build()
    assert info.value.field == field


def test_a_trajectory_built_in_code_is_validated():
    import dataclasses

    s = paper_scenario()
    bad = dataclasses.replace(s.robots[0].trajectory, radius=-0.2)
    with pytest.raises(InputError, match=r"robots\[0\]\.trajectory\.radius: must be > 0"):
        _paper_with(trajectory=bad)
    bad = dataclasses.replace(s.robots[0].trajectory, centre=(0.5, float("nan")))
    with pytest.raises(InputError, match=r"robots\[0\]\.trajectory\.centre\[1\]: must be finite"):
        _paper_with(trajectory=bad)


from hypothesis import example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from vsmpc.scenario import MAX_SPEED, MIN_SIGMA  # noqa: E402


@settings(max_examples=150, deadline=None)
@given(sigma=st.floats(allow_nan=True, allow_infinity=True), gain=st.floats(allow_nan=True, allow_infinity=True))
@example(sigma=1.0, gain=5e-324)  # τ k rounds to 0 (found by hypothesis in the wheel's test run): refused
def test_sigma_and_gain_are_accepted_iff_finite_and_in_range(sigma, gain):
    """σ_i ∈ [1e-9, 1e3] m/s, 0 < k_i < 2/τ (law (8) stable), everything else refused naming the field."""
    import math

    tau = paper_scenario().tau
    valid = math.isfinite(sigma) and MIN_SIGMA <= sigma <= MAX_SPEED and math.isfinite(gain) and 0 < gain * tau < 2
    try:
        s = _paper_with(sigma=sigma, gain=gain)
    except InputError as exc:
        assert not valid and exc.field in ("robots[0].sigma", "robots[0].gain")
    else:
        assert valid and s.robots[0].sigma == sigma


# ---------------------------------------------------------------- Scenario.save: a scenario built in code as a file
import dataclasses  # noqa: E402
import tempfile  # noqa: E402
import tomllib  # noqa: E402

from vsmpc.marks import toml_mark  # noqa: E402
from vsmpc.outputs import written_by_vsmpc  # noqa: E402
from vsmpc.plugins import ESTIMATORS, SELECTIONS  # noqa: E402
from vsmpc.scenario import ControllerSettings, EstimatorSettings, Scenario, Tolerance  # noqa: E402
from vsmpc.scenario_file import dumps, packaged_names  # noqa: E402
from vsmpc.trajectories import Circle, Line, Lissajous, Static, Waypoints  # noqa: E402

_coord = st.floats(-3.0, 3.0, allow_nan=False, allow_subnormal=False)
_pair = st.tuples(_coord, _coord)
_trajectory = st.one_of(
    st.builds(Line, start=_pair, velocity=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))),
    st.builds(Static, position=_pair),
    st.builds(
        Circle,
        centre=_pair,
        radius=st.floats(0.01, 1.0),
        angular_speed=st.floats(0.01, 3.0),
        direction=st.sampled_from(["ccw", "cw"]),
        phase=st.floats(-7.0, 7.0),
    ),
    st.builds(
        Lissajous,
        centre=_pair,
        amplitude=_pair,
        frequency=st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2.0)),
        phase=_pair,
    ),
    st.builds(
        Waypoints,
        points=st.lists(_pair, min_size=2, max_size=5, unique=True).map(tuple),
        speed=st.floats(0.01, 1.0),
        closed=st.booleans(),
        end=st.sampled_from(["stop", "reverse"]),
    ),
)


@st.composite
def _changed_scenarios(draw: st.DrawFn) -> Scenario:
    """A packaged scenario with some fields changed at random (``Scenario.with_``), valid."""
    s = load(draw(st.sampled_from(packaged_names())))
    changes: dict[str, object] = {}
    if draw(st.booleans()):
        changes["name"] = draw(st.text(st.characters(codec="utf-8", categories=["L", "N", "P", "Zs"]), min_size=1))
    if draw(st.booleans()):
        changes["steps"] = draw(st.integers(1, 5000))
    if draw(st.booleans()):
        changes["tau"] = draw(st.floats(0.001, 0.2))
    if draw(st.booleans()):
        changes["horizon"] = draw(st.one_of(st.just("auto"), st.integers(1, 60)))
    if draw(st.booleans()):
        changes["landmark"] = draw(_pair)
    if draw(st.booleans()):
        minus = draw(st.floats(-0.05, 0.5))
        changes["tolerance"] = Tolerance(delta_plus=minus + draw(st.floats(0.01, 3.0)), delta_minus=minus)
    if draw(st.booleans()):
        changes["controller"] = ControllerSettings(
            selection=draw(st.sampled_from(SELECTIONS.names())),
            search=draw(st.booleans()),
            search_after=draw(st.integers(1, 50)),
            search_spacing=draw(st.floats(0.05, 1.0)),
        )
    if draw(st.booleans()):
        changes["estimator"] = EstimatorSettings(kind=draw(st.sampled_from(ESTIMATORS.names())))
    if draw(st.booleans()):
        i = draw(st.integers(0, s.n_robots - 1))
        robot = dataclasses.replace(s.robots[i], trajectory=draw(_trajectory), sigma=draw(st.floats(0.001, 0.5)))
        changes["robots"] = (*s.robots[:i], robot, *s.robots[i + 1 :])
    try:
        return s.with_(**changes)
    except InputError:
        from hypothesis import reject

        reject()


@settings(max_examples=60, deadline=None)
@given(_changed_scenarios())
def test_a_saved_scenario_reads_back_equal(s):
    assert from_dict(tomllib.loads(dumps(s))) == s
    with tempfile.TemporaryDirectory() as d:
        path = s.save(Path(d) / "mine.toml")
        assert load(path) == s
        assert path.read_text(encoding="utf-8").startswith(toml_mark() + "\n")
        assert written_by_vsmpc(path)
        assert s.save(path) == path  # a file vsmpc wrote is replaced
        assert load(path) == s


def test_save_never_replaces_a_file_vsmpc_did_not_write(tmp_path):
    mine = tmp_path / "mine.toml"
    mine.write_text("# my notes\n[simulation]\ntau = 0.04\n")
    with pytest.raises(InputError, match="not written by vsmpc") as info:
        paper_scenario().save(mine)
    assert info.value.field == "path"
    assert mine.read_text() == "# my notes\n[simulation]\ntau = 0.04\n"
    (tmp_path / "folder.toml").mkdir()
    with pytest.raises(InputError, match="is a folder"):
        paper_scenario().save(tmp_path / "folder.toml")
    with pytest.raises(InputError, match="folder does not exist"):
        paper_scenario().save(tmp_path / "absent" / "s.toml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.toml", "mine.toml"]  # no temporary file left


def test_save_replaces_an_unchanged_copy_of_a_packaged_scenario(tmp_path):
    copy = tmp_path / "paper.toml"
    copy.write_bytes((Path(__file__).parents[1] / "src" / "vsmpc" / "scenarios" / "paper.toml").read_bytes())
    s = paper_scenario().with_(steps=50)
    s.save(copy)
    assert load(copy) == s


def test_saving_then_running_the_file_is_bit_identical_to_the_code_built_run(tmp_path, capsys):
    from vsmpc.cli import main
    from vsmpc.results import read_run
    from vsmpc.simulation import simulate

    base = paper_scenario()
    line = Line(start=(0.2, 0.3), velocity=(0.03, 0.0))
    third = dataclasses.replace(base.robots[0], position=(0.2, 0.3), trajectory=line)
    fourth = dataclasses.replace(base.robots[1], position=(1.2, 0.2), trajectory=Static(position=(1.2, 0.2)))
    s = base.with_(name="built in code", robots=(*base.robots, third, fourth), horizon="auto", steps=30)
    path = s.save(tmp_path / "built.toml")
    assert main(["run", str(path), "--seed", "4", "--out", str(tmp_path / "run"), "--no-figures"]) == 0
    ran = read_run(tmp_path / "run")
    assert ran.scenario == s
    log = simulate(s, seed=4, solver=ran.solver)
    assert (ran.horizon, ran.seed) == (log.horizon, 4)
    assert set(ran.arrays) == set(log.arrays)
    for name, a in log.arrays.items():
        if name != "solve_time":  # a clock
            b = ran[name]
            assert (a.dtype, a.shape, a.tobytes()) == (b.dtype, b.shape, b.tobytes()), name
