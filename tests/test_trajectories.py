"""Trajectory kinds: velocity is the derivative of position, continuity, periodicity; bad entries."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsmpc.errors import InputError
from vsmpc.scenario import paper_scenario
from vsmpc.scenario_file import from_dict, to_dict
from vsmpc.trajectories import Circle, Line, Lissajous, Static, Waypoints

KINDS = {
    "circle": Circle(centre=(0.5, 0.9), radius=0.2, angular_speed=1.0, direction="cw", phase=0.3),
    "line": Line(start=(0.1, -0.2), velocity=(0.05, 0.1)),
    "static": Static(position=(0.3, 0.4)),
    "lissajous": Lissajous(centre=(0.5, 0.5), amplitude=(0.3, 0.2), frequency=(1.0, 2.0), phase=(0.0, 0.5)),
    "closed-loop": Waypoints(points=((0, 0), (1, 0), (1, 1)), speed=0.5, closed=True),
    "reverse": Waypoints(points=((0, 0), (0, 0.6)), speed=0.2, end="reverse"),
    "stop": Waypoints(points=((0, 0), (0.5, 0), (0.5, 0.5)), speed=0.25),
    "timed": Waypoints(points=((0, 0), (0.5, 0), (0.5, 0.5)), times=(1.0, 2.0, 4.0)),
    "timed-closed": Waypoints(points=((0, 0), (0.5, 0), (0.5, 0.5)), times=(0.0, 1.0, 3.0, 4.5), closed=True),
}


def _away_from_corners(traj, t, h):
    """Times whose ±h neighbourhood holds no corner of a polyline's piecewise-constant velocity."""
    if not isinstance(traj, Waypoints):
        return t
    v_lo, v_hi = traj.velocity(t - h), traj.velocity(t + h)
    return t[np.all(np.isclose(v_lo, v_hi), axis=1)]


@pytest.mark.parametrize("name", sorted(KINDS))
def test_velocity_is_derivative_of_position(name):
    traj = KINDS[name]
    h = 1e-6
    t = _away_from_corners(traj, np.linspace(0.013, 17.0, 400), 1e-4)
    assert t.size > 300
    fd = (traj.position(t + h) - traj.position(t - h)) / (2 * h)
    assert np.allclose(fd, traj.velocity(t), atol=1e-6)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_position_is_continuous(name):
    traj = KINDS[name]
    t = np.linspace(0.0, 20.0, 200_001)  # 1e-4 s apart
    step = np.linalg.norm(np.diff(traj.position(t), axis=0), axis=1)
    speed = np.linalg.norm(traj.velocity(t), axis=1).max()
    assert step.max() <= speed * 1e-4 * 1.01 + 1e-12


@pytest.mark.parametrize("name", sorted(KINDS))
def test_periodicity(name):
    traj = KINDS[name]
    period = traj.period
    t = np.linspace(0.0, 10.0, 101)
    if period is None:
        assert name in {"line", "stop", "timed"}
        return
    assert name not in {"line", "stop", "timed"}
    shift = traj.position(t + period) if period else traj.position(t + 3.7)
    assert np.allclose(shift, traj.position(t), atol=1e-9)


def test_known_periods():
    assert KINDS["circle"].period == pytest.approx(2 * np.pi)
    assert KINDS["lissajous"].period == pytest.approx(2 * np.pi)
    assert KINDS["closed-loop"].period == pytest.approx((1 + 1 + np.sqrt(2)) / 0.5)
    assert KINDS["reverse"].period == pytest.approx(6.0)
    assert KINDS["timed-closed"].period == pytest.approx(4.5)
    assert Lissajous((0, 0), (1, 1), (1.0, np.sqrt(2))).period is None


def test_waypoint_end_behaviour():
    stop, timed = KINDS["stop"], KINDS["timed"]
    assert np.allclose(stop.position(np.array([100.0])), [[0.5, 0.5]])
    assert np.allclose(stop.velocity(np.array([100.0])), 0.0)
    assert np.allclose(timed.position(np.array([0.0, 0.5])), 0.0)  # waits at the first point
    assert np.allclose(timed.position(np.array([1.5, 3.0])), [[0.25, 0.0], [0.5, 0.25]])
    rev = KINDS["reverse"]
    assert np.allclose(rev.position(np.array([3.0, 4.5, 6.0])), [[0, 0.6], [0, 0.3], [0, 0]])
    assert np.allclose(rev.velocity(np.array([1.0, 4.0])), [[0, 0.2], [0, -0.2]])


@given(
    radius=st.floats(0.01, 2.0),
    omega=st.floats(0.05, 5.0),
    phase=st.floats(-4.0, 4.0),
    t=st.floats(0.0, 100.0),
)
@settings(max_examples=50, deadline=None)
def test_circle_stays_on_circle_with_tangent_speed(radius, omega, phase, t):
    c = Circle(centre=(0.1, 0.2), radius=radius, angular_speed=omega, phase=phase)
    p, v = c.position(np.array([t]))[0], c.velocity(np.array([t]))[0]
    assert np.hypot(*(p - (0.1, 0.2))) == pytest.approx(radius, rel=1e-9)
    assert np.hypot(*v) == pytest.approx(radius * omega, rel=1e-9)
    assert abs(np.dot(p - (0.1, 0.2), v)) <= 1e-9 * max(1.0, radius**2 * omega)


def _robot(traj):
    return {"sigma": 0.08, "gain": 1.0, "trajectory": traj}


def test_all_kinds_load_from_tables():
    d = to_dict(paper_scenario())
    d["robots"] = [_robot(t.to_dict()) for t in KINDS.values()]
    s = from_dict(d)
    assert [r.trajectory for r in s.robots] == list(KINDS.values())
    assert s.robots[1].position == (0.1, -0.2)  # defaults to r*(0)
    assert from_dict(to_dict(s)) == s


BAD = [
    ({"kind": "spiral"}, "robots[0].trajectory.kind"),
    ({"kind": "circle", "centre": [0, 0], "radius": -1, "angular_speed": 1}, "robots[0].trajectory.radius"),
    (
        {"kind": "circle", "centre": [0, 0], "radius": 1, "angular_speed": 1, "direction": "up"},
        "robots[0].trajectory.direction",
    ),
    ({"kind": "circle", "centre": [0], "radius": 1, "angular_speed": 1}, "robots[0].trajectory.centre"),
    ({"kind": "line", "start": [0, 0]}, "robots[0].trajectory.velocity: missing"),
    ({"kind": "static", "position": [0, "x"]}, "robots[0].trajectory.position[1]"),
    (
        {"kind": "lissajous", "centre": [0, 0], "amplitude": [1, 1], "frequency": [1, float("nan")]},
        "robots[0].trajectory.frequency[1]",
    ),
    ({"kind": "waypoints", "points": [[0, 0]], "speed": 1}, "robots[0].trajectory.points"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]]}, "exactly one of 'speed'"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]], "speed": 1, "times": [0, 1]}, "exactly one of 'speed'"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]], "times": [0, 0]}, "robots[0].trajectory.times[1]"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]], "times": [0, 1], "closed": True}, "robots[0].trajectory.times"),
    ({"kind": "waypoints", "points": [[0, 0], [0, 0], [1, 1]], "speed": 1}, "robots[0].trajectory.points[1]"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]], "speed": 1, "end": "loop"}, "robots[0].trajectory.end"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]], "speed": 0}, "robots[0].trajectory.speed"),
    (
        {"kind": "circle", "centre": [0, 0], "radius": 1, "angular_speed": 1, "colour": "red"},
        "robots[0].trajectory.colour: unknown key",
    ),
]


@pytest.mark.parametrize(("table", "fragment"), BAD)
def test_malformed_trajectory_entries(table, fragment):
    d = to_dict(paper_scenario())
    d["robots"] = [_robot(table)]
    with pytest.raises(InputError) as info:
        from_dict(d)
    assert fragment in str(info.value)


# ---------------------------------------------------------------- constructor arguments are the file keys
@pytest.mark.parametrize(
    ("new", "old", "table"),
    [
        (
            lambda: Line(start=(0.1, 0.2), velocity=(0.3, -0.4)),
            lambda: Line(start=(0.1, 0.2), velocity_=(0.3, -0.4)),
            {"kind": "line", "start": [0.1, 0.2], "velocity": [0.3, -0.4]},
        ),
        (
            lambda: Static(position=(0.5, 0.6)),
            lambda: Static(point=(0.5, 0.6)),
            {"kind": "static", "position": [0.5, 0.6]},
        ),
    ],
)
def test_constructors_take_the_file_keys_and_the_old_names_warn(new, old, table):
    import dataclasses
    import warnings

    from vsmpc.tables import Table
    from vsmpc.trajectory_file import trajectory_from_table

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new names warn about nothing
        traj = new()
        assert trajectory_from_table(Table(dict(table), "t"), None) == traj
        assert dataclasses.replace(traj) == traj  # replace() passes the stored field, silently
    assert traj.to_dict() == table
    new_name = next(k for k in table if k not in ("kind", "start"))
    with pytest.warns(DeprecationWarning, match=rf"use {type(traj).__name__}\({new_name}=\.\.\.\)") as record:
        assert old() == traj
    assert record[0].filename == __file__  # the warning points at the caller's line


def test_renamed_arguments_given_twice_or_not_at_all_are_type_errors():
    with pytest.raises(TypeError, match="'velocity' twice"):
        Line(start=(0, 0), velocity=(1, 0), velocity_=(1, 0))
    with pytest.raises(TypeError, match="'position' twice"):
        Static(position=(0, 0), point=(0, 0))
    with pytest.raises(TypeError, match="missing 1 required argument: 'velocity'"):
        Line(start=(0, 0))
    with pytest.raises(TypeError, match="missing 1 required argument: 'position'"):
        Static()


def test_renamed_trajectories_keep_their_attributes_positional_form_and_repr():
    line, static = Line((0.1, 0.2), (0.3, 0.4)), Static((0.5, 0.6))
    assert line.velocity_ == (0.3, 0.4) and static.point == (0.5, 0.6)  # the vectors, by their old attribute names
    assert np.array_equal(line.velocity(np.array([0.0, 1.0])), [[0.3, 0.4], [0.3, 0.4]])
    assert np.array_equal(static.position(np.array([0.0, 1.0])), [[0.5, 0.6], [0.5, 0.6]])
    assert repr(line) == "Line(start=(0.1, 0.2), velocity=(0.3, 0.4))"
    assert repr(static) == "Static(position=(0.5, 0.6))"
    assert eval(repr(line)) == line and eval(repr(static)) == static
    assert hash(line) == hash(Line(start=(0.1, 0.2), velocity=(0.3, 0.4)))
    with pytest.raises(AttributeError):
        line.start = (0.0, 0.0)  # type: ignore[misc]


def test_a_lissajous_whose_frequencies_overflow_their_ratio_has_no_period_and_is_one_input_error():
    """Frequencies 1 and 5e-324 (found by the scenario round-trip property test): their ratio is infinite;
    the period is None, not an OverflowError, and the scenario refuses the subnormal frequency in one line."""
    import dataclasses

    import pytest

    import vsmpc
    from vsmpc.errors import InputError
    from vsmpc.trajectories import Lissajous

    odd = Lissajous((0.5, 0.5), (0.1, 0.1), (1.0, 5e-324))
    assert odd.period is None
    s = vsmpc.paper_scenario()
    with pytest.raises(InputError, match=r"frequency\[1\]"):
        s.with_(robots=(dataclasses.replace(s.robots[0], trajectory=odd), s.robots[1]))
