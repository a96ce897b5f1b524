"""Baseline camera schedulers, behind the same interface as the MPC (see :mod:`vsmpc.controller`).

Both fly at full speed towards their target's *model* position (the landmark m, or the robot's
model one step ahead under (8)), with the velocity bounds (16): u = clip((goal − c_m)/τ, u⁻, u⁺),
which is full speed until the last step of the approach and then lands on the goal. No prediction,
no optimisation: they show what the MPC's anticipation buys.

- ``round-robin``: visits the targets in the fixed order landmark, robot 1, …, robot N_r, and
  dwells on each until it has been seen (and so corrected), then moves to the next.
- ``greedy``: always flies to the target with the largest p_j/p_max_j now (ties to the lowest
  index); a target just corrected drops to σ_s²/p_max_j, so it moves on by itself.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from vsmpc.controller import Observation
from vsmpc.scenario import Scenario
from vsmpc.solution import Solution, Status

FloatArray = NDArray[np.float64]


class _FullSpeed:
    name = "baseline"

    def __init__(self, scenario: Scenario) -> None:
        self.tau = scenario.tau
        self.landmark = np.array(scenario.landmark, dtype=float)
        self.u_min = np.array(scenario.camera.velocity_min, dtype=float)
        self.u_max = np.array(scenario.camera.velocity_max, dtype=float)
        self.gain = np.array([r.gain for r in scenario.robots])
        self.n_targets = scenario.n_robots + 1
        self.target = 0

    def reset(self) -> None:
        self.target = 0

    def goal(self, j: int, robots_model: FloatArray, desired_now: FloatArray) -> FloatArray:
        """Where c_m must be for target j to sit at the centre of the view next step."""
        if j == 0:
            return self.landmark
        i = j - 1
        return robots_model[i] + self.tau * self.gain[i] * (desired_now[i] - robots_model[i])

    def choose(self, seen: NDArray[np.bool_], ratio: FloatArray) -> int:
        raise NotImplementedError

    def plan(self, obs: Observation) -> Solution:
        start = time.perf_counter()
        seen = np.zeros(self.n_targets, dtype=bool) if obs.seen is None else obs.seen
        ratio = np.zeros(self.n_targets) if obs.ratio is None else obs.ratio
        self.target = self.choose(seen, ratio)
        goal = self.goal(self.target, obs.robots_model, obs.desired_window[0])
        u = np.clip((goal - obs.camera_model) / self.tau, self.u_min, self.u_max)[None]
        return Solution(u, np.nan, np.nan, 0.0, time.perf_counter() - start, int(Status.OK), 0, self.name,
                        target=self.target)


class RoundRobin(_FullSpeed):
    """Fixed order landmark, robot 1, …; dwell on a target until it is seen."""

    name = "round-robin"

    def choose(self, seen: NDArray[np.bool_], ratio: FloatArray) -> int:
        return (self.target + 1) % self.n_targets if seen[self.target] else self.target


class Greedy(_FullSpeed):
    """The target with the largest p_j/p_max_j now."""

    name = "greedy"

    def choose(self, seen: NDArray[np.bool_], ratio: FloatArray) -> int:
        return int(np.argmax(ratio))
