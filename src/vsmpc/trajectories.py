"""Desired robot trajectories r_i*(t) and their velocities v_i*(t).

A trajectory is anything with ``position(t)`` and ``velocity(t)`` taking an array of times
``t`` [s] of shape (T,) and returning world-frame arrays of shape (T, 2) in [m] and [m/s], and a
``period`` [s] (``None`` when not periodic). The MPC's prediction and the simulation both sample
the same trajectory object at the same times t_k = k·τ (see :func:`vsmpc.dynamics.desired_table`),
so they never disagree.

Kinds (the ``kind`` key of a ``[robots.trajectory]`` table):

- ``circle``: centre, radius, angular_speed [rad/s], direction (``ccw``/``cw``), phase [rad].
  The paper (Sect. IV-A.2, (29)–(30)) uses circles: r_1* with centre (0.5, 0.9) and desired
  velocity 0.2 (cos t, sin t), r_2* with centre (1, 0.5) and −0.2 (cos t, sin t): both
  counter-clockwise, radius 0.2 m, 1 rad/s, through the robots' initial positions; (29)–(30)
  are the discrete sum of that velocity, we use the exact circle (docs/interpretation.md §9).
- ``line``: start [m], velocity [m/s]: r*(t) = start + velocity·t, for ever.
- ``waypoints``: a polyline ``points`` travelled at constant ``speed`` [m/s], or reached at
  ``times`` [s] (increasing, one per point; before the first time the robot waits at the first
  point). ``closed = true`` returns to the first point and repeats (with ``times``, give one more
  time: the arrival back at the first point). An open polyline ends as ``end`` says: ``stop``
  (wait at the last point, the default) or ``reverse`` (back and forth for ever).
- ``lissajous``: r*(t) = centre + amplitude·sin(frequency·t + phase) per axis (frequency in rad/s).
- ``static``: a fixed ``position``.

Each constructor takes the keys of its table as its arguments (``Circle(centre=..., radius=...)``,
``Line(start=..., velocity=...)``, ``Static(position=...)``), so a table and the code that builds it
read alike; ``to_dict()`` gives the table back. The old names ``Line(velocity_=)`` and
``Static(point=)`` still work for this release, with a DeprecationWarning.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Vec2 = tuple[float, float]


@runtime_checkable
class Trajectory(Protocol):
    """A desired trajectory: world-frame position [m] and velocity [m/s] at times t [s]."""

    @property
    def kind(self) -> str:
        """The trajectory's kind, as in the scenario file (``"circle"``)."""
        ...

    @property
    def period(self) -> float | None:
        """Period [s] (0 for a static point), or None when the trajectory does not repeat."""
        ...

    def position(self, t: FloatArray) -> FloatArray:
        """r*(t), shape (T, 2) for t of shape (T,)."""
        ...

    def velocity(self, t: FloatArray) -> FloatArray:
        """v*(t) = dr*/dt, shape (T, 2) for t of shape (T,)."""
        ...

    def to_dict(self) -> dict[str, object]:
        """The TOML table that describes this trajectory."""
        ...


def _times(t: FloatArray) -> FloatArray:
    return np.atleast_1d(np.asarray(t, dtype=np.float64))


@dataclass(frozen=True)
class Circle:
    """A circle r*(t) = centre + radius·(cos θ(t), sin θ(t)), θ(t) = phase ± ω t.

    Attributes:
        centre: centre C [m], world frame.
        radius: radius R [m], > 0.
        angular_speed: ω [rad/s], > 0.
        direction: ``"ccw"`` (counter-clockwise, θ grows) or ``"cw"``.
        phase: θ(0) [rad]; the scenario loader derives it from the robot's initial position
            when the file leaves it out, so that r*(t0) = r(t0) as in the paper.
    """

    centre: Vec2
    radius: float
    angular_speed: float
    direction: Literal["ccw", "cw"] = "ccw"
    phase: float = 0.0
    kind: str = "circle"

    @property
    def period(self) -> float:
        return 2 * math.pi / self.angular_speed

    @property
    def _sign(self) -> float:
        return 1.0 if self.direction == "ccw" else -1.0

    def _theta(self, t: FloatArray) -> FloatArray:
        return self.phase + self._sign * self.angular_speed * _times(t)

    def position(self, t: FloatArray) -> FloatArray:
        theta = self._theta(t)
        out = np.empty((theta.size, 2))
        out[:, 0] = self.centre[0] + self.radius * np.cos(theta)
        out[:, 1] = self.centre[1] + self.radius * np.sin(theta)
        return out

    def velocity(self, t: FloatArray) -> FloatArray:
        theta = self._theta(t)
        speed = self._sign * self.angular_speed * self.radius
        out = np.empty((theta.size, 2))
        out[:, 0] = -speed * np.sin(theta)
        out[:, 1] = speed * np.cos(theta)
        return out

    def to_dict(self) -> dict[str, object]:
        return {
            "kind": "circle",
            "centre": list(self.centre),
            "radius": self.radius,
            "angular_speed": self.angular_speed,
            "direction": self.direction,
            "phase": self.phase,
        }


_UNSET: Any = object()
"""An argument not given (``None`` is no trajectory value, but a clearer default for the signatures)."""


def _renamed(cls: str, new: str, old: str, value: Any, old_value: Any, stored: Any) -> Any:
    """The value of the argument ``new`` of ``cls``'s constructor, which was called ``old`` before:
    ``old`` still works, with a DeprecationWarning naming ``new``; ``stored`` is the dataclass field's
    own name, which :func:`dataclasses.replace` passes."""
    given = [v for v in (value, old_value, stored) if v is not _UNSET]
    if len(given) > 1:
        raise TypeError(f"{cls}() got {new!r} twice (as {new!r} and its old name {old!r})")
    if not given:
        raise TypeError(f"{cls}() missing 1 required argument: {new!r}")
    if old_value is not _UNSET:
        warnings.warn(
            f"{cls}({old}=...) is deprecated: use {cls}({new}=...), the key of the scenario file; "
            f"{old}= goes in the next release",
            DeprecationWarning,
            stacklevel=3,
        )
    return given[0]


@dataclass(frozen=True, init=False, repr=False)
class Line:
    """r*(t) = start + velocity·t: a straight line at constant velocity [m], [m/s].

    ``Line(start=(x, y), velocity=(vx, vy))``, the keys of the file's ``line`` table. The velocity
    vector is the attribute :attr:`velocity_` (``velocity(t)`` is the trajectory's method).
    ``Line(velocity_=...)``, the old name of the argument, still works for this release, with a
    DeprecationWarning.
    """

    start: Vec2
    _velocity: Vec2
    kind: str = "line"

    def __init__(
        self,
        start: Vec2,
        velocity: Vec2 = _UNSET,
        kind: str = "line",
        *,
        velocity_: Vec2 = _UNSET,
        _velocity: Vec2 = _UNSET,
    ) -> None:
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "_velocity", _renamed("Line", "velocity", "velocity_", velocity, velocity_, _velocity))
        object.__setattr__(self, "kind", kind)

    def __repr__(self) -> str:
        return f"Line(start={self.start!r}, velocity={self._velocity!r})"

    @property
    def velocity_(self) -> Vec2:
        """The velocity vector [m/s] (the file's ``velocity``)."""
        return self._velocity

    @property
    def period(self) -> None:
        return None

    def position(self, t: FloatArray) -> FloatArray:
        return np.asarray(self.start) + _times(t)[:, None] * np.asarray(self._velocity)

    def velocity(self, t: FloatArray) -> FloatArray:
        return np.tile(np.asarray(self._velocity, dtype=float), (_times(t).size, 1))

    def to_dict(self) -> dict[str, object]:
        return {"kind": "line", "start": list(self.start), "velocity": list(self._velocity)}


@dataclass(frozen=True, init=False, repr=False)
class Static:
    """A robot asked to stay at ``position`` [m].

    ``Static(position=(x, y))``, the key of the file's ``static`` table. The point is the attribute
    :attr:`point` (``position(t)`` is the trajectory's method). ``Static(point=...)``, the old name
    of the argument, still works for this release, with a DeprecationWarning.
    """

    _position: Vec2
    kind: str = "static"

    def __init__(
        self, position: Vec2 = _UNSET, kind: str = "static", *, point: Vec2 = _UNSET, _position: Vec2 = _UNSET
    ) -> None:
        object.__setattr__(self, "_position", _renamed("Static", "position", "point", position, point, _position))
        object.__setattr__(self, "kind", kind)

    def __repr__(self) -> str:
        return f"Static(position={self._position!r})"

    @property
    def point(self) -> Vec2:
        """The point [m] (the file's ``position``)."""
        return self._position

    @property
    def period(self) -> float:
        return 0.0

    def position(self, t: FloatArray) -> FloatArray:
        return np.tile(np.asarray(self._position, dtype=float), (_times(t).size, 1))

    def velocity(self, t: FloatArray) -> FloatArray:
        return np.zeros((_times(t).size, 2))

    def to_dict(self) -> dict[str, object]:
        return {"kind": "static", "position": list(self._position)}


@dataclass(frozen=True)
class Lissajous:
    """r*(t) = centre + amplitude·sin(frequency·t + phase), per axis ([m], [rad/s], [rad])."""

    centre: Vec2
    amplitude: Vec2
    frequency: Vec2
    phase: Vec2 = (0.0, 0.0)
    kind: str = "lissajous"

    @property
    def period(self) -> float | None:
        """The common period when the two frequencies are commensurate (ratio p/q, q ≤ 64)."""
        fx, fy = self.frequency
        if fx == 0 or fy == 0:
            return 2 * math.pi / max(abs(fx), abs(fy)) if max(abs(fx), abs(fy)) > 0 else 0.0
        quotient = abs(fx) / abs(fy)
        if not math.isfinite(quotient) or quotient == 0.0:  # frequencies 1e300 apart: no common period to speak of
            return None
        ratio = Fraction(quotient).limit_denominator(64)
        if abs(float(ratio) - abs(fx) / abs(fy)) > 1e-12:
            return None
        return 2 * math.pi * ratio.numerator / abs(fx)  # fx/fy = p/q: T = 2π p/fx = 2π q/fy

    def _arg(self, t: FloatArray) -> FloatArray:
        return _times(t)[:, None] * np.asarray(self.frequency) + np.asarray(self.phase)

    def position(self, t: FloatArray) -> FloatArray:
        return np.asarray(self.centre) + np.asarray(self.amplitude) * np.sin(self._arg(t))

    def velocity(self, t: FloatArray) -> FloatArray:
        return np.asarray(self.amplitude) * np.asarray(self.frequency) * np.cos(self._arg(t))

    def to_dict(self) -> dict[str, object]:
        return {
            "kind": "lissajous",
            "centre": list(self.centre),
            "amplitude": list(self.amplitude),
            "frequency": list(self.frequency),
            "phase": list(self.phase),
        }


@dataclass(frozen=True)
class Waypoints:
    """A polyline through ``points`` [m], at constant ``speed`` [m/s] or reached at ``times`` [s].

    ``closed`` repeats the loop through the first point; an open one ends by ``end``: ``"stop"``
    (wait at the last point) or ``"reverse"`` (back and forth). Velocity is piecewise constant,
    position continuous. Exactly one of ``speed`` and ``times`` is set.
    """

    points: tuple[Vec2, ...]
    speed: float | None = None
    times: tuple[float, ...] | None = None
    closed: bool = False
    end: Literal["stop", "reverse"] = "stop"
    kind: str = "waypoints"

    def _knots(self) -> tuple[FloatArray, FloatArray]:
        """Vertices (V, 2) and their arrival times (V,), the closing vertex included."""
        pts = np.asarray(self.points, dtype=float)
        if self.closed:
            pts = np.vstack([pts, pts[:1]])
        if self.times is not None:
            return pts, np.asarray(self.times, dtype=float)
        assert self.speed is not None
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        return pts, np.concatenate([[0.0], np.cumsum(seg) / self.speed])

    @property
    def period(self) -> float | None:
        _, knots = self._knots()
        span = float(knots[-1] - knots[0])
        if self.closed:
            return span
        return 2 * span if self.end == "reverse" else None

    def _local_time(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Time along the polyline and the sign of travel (+1 forward, −1 back, 0 waiting)."""
        _, knots = self._knots()
        t0, span = knots[0], knots[-1] - knots[0]
        t = _times(t)
        rel = t - t0
        sign = np.where(rel >= 0, 1.0, 0.0)
        if self.closed:
            local = np.where(rel >= 0, np.mod(rel, span), 0.0)
        elif self.end == "reverse":
            phase = np.mod(np.maximum(rel, 0.0), 2 * span)
            back = phase > span
            local = np.where(back, 2 * span - phase, phase)
            sign = np.where(rel >= 0, np.where(back, -1.0, 1.0), 0.0)
        else:
            local = np.clip(rel, 0.0, span)
            sign = np.where((rel >= 0) & (rel < span), 1.0, 0.0)
        return t0 + local, sign

    def position(self, t: FloatArray) -> FloatArray:
        pts, knots = self._knots()
        local, _ = self._local_time(t)
        return np.stack([np.interp(local, knots, pts[:, 0]), np.interp(local, knots, pts[:, 1])], axis=1)

    def velocity(self, t: FloatArray) -> FloatArray:
        pts, knots = self._knots()
        local, sign = self._local_time(t)
        seg_v = np.diff(pts, axis=0) / np.diff(knots)[:, None]
        idx = np.clip(np.searchsorted(knots, local, side="right") - 1, 0, len(seg_v) - 1)
        return sign[:, None] * seg_v[idx]

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"kind": "waypoints", "points": [list(p) for p in self.points]}
        if self.speed is not None:
            out["speed"] = self.speed
        if self.times is not None:
            out["times"] = list(self.times)
        out["closed"] = self.closed
        out["end"] = self.end
        return out


def phase_through(centre: Vec2, point: Vec2) -> float:
    """The angle θ [rad] of ``point`` seen from ``centre`` (the phase of a circle through it)."""
    return math.atan2(point[1] - centre[1], point[0] - centre[0])
