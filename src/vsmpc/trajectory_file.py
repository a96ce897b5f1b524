"""The ``[robots.trajectory]`` tables of a scenario file: one per robot, of a kind of
:mod:`vsmpc.trajectories` (docs/guide/scenarios.md), each error naming the field
(``robots[1].trajectory.radius``)."""

from __future__ import annotations

from vsmpc.errors import InputError
from vsmpc.limits import check_number as _number
from vsmpc.tables import Table, Vec2
from vsmpc.trajectories import Circle, Line, Lissajous, Static, Trajectory, Waypoints, phase_through

KINDS = ("circle", "line", "waypoints", "lissajous", "static")


def trajectory_from_table(t: Table, start: Vec2 | None) -> Trajectory:
    """A ``[robots.trajectory]`` table; ``start`` (the robot's initial position, if given) sets a
    circle's phase when the table has none."""
    kind = t.raw("kind")
    traj: Trajectory
    if kind == "circle":
        centre = t.vec2("centre")
        direction = t.raw("direction", "ccw")
        if direction not in ("ccw", "cw"):
            raise InputError(t._key("direction"), direction, "expected 'ccw' or 'cw'")
        if t.has("phase"):
            phase = t.number("phase")
        else:
            phase = phase_through(centre, start) if start is not None else 0.0
        traj = Circle(
            centre=centre,
            radius=t.number("radius", positive=True),
            angular_speed=t.number("angular_speed", positive=True),
            direction=direction,
            phase=phase,
        )
    elif kind == "line":
        traj = Line(start=t.vec2("start"), velocity=t.vec2("velocity"))
    elif kind == "static":
        traj = Static(position=t.vec2("position"))
    elif kind == "lissajous":
        traj = Lissajous(
            centre=t.vec2("centre"),
            amplitude=t.vec2("amplitude"),
            frequency=t.vec2("frequency"),
            phase=t.vec2("phase", [0.0, 0.0]),
        )
    elif kind == "waypoints":
        traj = _waypoints(t)
    else:
        raise InputError(t._key("kind"), kind, f"unknown trajectory kind (known: {', '.join(KINDS)})")
    t.finish()
    return traj


def _waypoints(t: Table) -> Waypoints:
    raw = t.raw("points")
    name = t._key("points")
    if not isinstance(raw, list) or len(raw) < 2:
        raise InputError(name, raw, "expected a list of at least 2 points [[x, y], ...]")
    points = []
    for i, pt in enumerate(raw):
        if not isinstance(pt, (list, tuple)) or len(pt) != 2:
            raise InputError(f"{name}[{i}]", pt, "expected a pair [x, y]")
        points.append((_number(f"{name}[{i}][0]", pt[0]), _number(f"{name}[{i}][1]", pt[1])))
    for i in range(1, len(points)):
        if points[i] == points[i - 1]:
            raise InputError(f"{name}[{i}]", list(points[i]), "repeats the previous point")
    closed = t.raw("closed", False)
    if not isinstance(closed, bool):
        raise InputError(t._key("closed"), closed, "expected true or false")
    if closed and points[-1] == points[0]:
        raise InputError(name, raw, "a closed polyline must not repeat its first point at the end")
    end = t.raw("end", "stop")
    if end not in ("stop", "reverse"):
        raise InputError(t._key("end"), end, "expected 'stop' or 'reverse'")
    if t.has("speed") == t.has("times"):
        raise InputError(t._key("speed"), None, "give exactly one of 'speed' [m/s] and 'times' [s]")
    if t.has("speed"):
        return Waypoints(points=tuple(points), speed=t.number("speed", positive=True), closed=closed, end=end)
    times_raw = t.raw("times")
    tname = t._key("times")
    want = len(points) + (1 if closed else 0)
    if not isinstance(times_raw, list) or len(times_raw) != want:
        what = "one per point, and the return" if closed else "one per point"
        raise InputError(tname, times_raw, f"expected {want} times ({what})")
    times = [_number(f"{tname}[{i}]", v) for i, v in enumerate(times_raw)]
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            raise InputError(f"{tname}[{i}]", times[i], f"must be > {tname}[{i - 1}] = {times[i - 1]}")
    return Waypoints(points=tuple(points), times=tuple(times), closed=closed, end=end)
