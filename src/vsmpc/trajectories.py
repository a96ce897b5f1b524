"""Desired robot trajectories r_i*(t) and their velocities v_i*(t).

A trajectory is anything with ``position(t)`` and ``velocity(t)`` taking an array of times
``t`` [s] of shape (T,) and returning world-frame arrays of shape (T, 2) in [m] and [m/s].
The MPC's prediction and the simulation both sample the same trajectory object at the same
times t_k = k·τ (see :func:`vsmpc.dynamics.desired_table`), so they never disagree.

The paper (Sect. IV-A.2, eqs (29)–(30)) uses circles: r_1* with centre (0.5, 0.9) and desired
velocity 0.2 (cos t, sin t), r_2* with centre (1, 0.5) and velocity −0.2 (cos t, sin t); both
are counter-clockwise circles of radius 0.2 m at 1 rad/s through the robots' initial
positions. (29)–(30) are the discrete sum of that velocity; we use the exact circle (NOTES).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@runtime_checkable
class Trajectory(Protocol):
    """A desired trajectory: world-frame position [m] and velocity [m/s] at times t [s]."""

    @property
    def kind(self) -> str:
        """The trajectory's kind, as in the scenario file (``"circle"``)."""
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

    centre: tuple[float, float]
    radius: float
    angular_speed: float
    direction: Literal["ccw", "cw"] = "ccw"
    phase: float = 0.0
    kind: str = "circle"

    @property
    def _sign(self) -> float:
        return 1.0 if self.direction == "ccw" else -1.0

    def _theta(self, t: FloatArray) -> FloatArray:
        return self.phase + self._sign * self.angular_speed * np.asarray(t, dtype=float)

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


def phase_through(centre: tuple[float, float], point: tuple[float, float]) -> float:
    """The angle θ [rad] of ``point`` seen from ``centre`` (the phase of a circle through it)."""
    return math.atan2(point[1] - centre[1], point[0] - centre[0])
