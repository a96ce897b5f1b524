"""Baseline camera controllers: a selection policy and a full-speed flight, no prediction.

They fly at full speed towards their target's *model* position (the landmark m, or the robot's
model one step ahead under (8)), with the velocity bounds (16): u = clip((goal − c_m)/τ, u⁻, u⁺),
which is full speed until the last step of the approach and then lands on the goal. No
optimisation: they show what the MPC's anticipation buys. A camera whose command is not the
velocity is given the command towards that velocity by its model (a double integrator's
acceleration, a = clip((u − v)/τ, a⁻, a⁺)); an altitude stays where it is. ``round-robin`` and
``greedy`` are this
controller with the selection policies of the same names (:mod:`vsmpc.controllers.selection`).
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from vsmpc.controllers.base import Observation, SelectionPolicy
from vsmpc.controllers.selection import GreedySelection, RoundRobinSelection
from vsmpc.models import camera_model
from vsmpc.scenario import Scenario
from vsmpc.solution import Solution, Status

FloatArray = NDArray[np.float64]


class FullSpeedController:
    """Fly at full speed to the target its selection policy picks."""

    searching = False

    def __init__(self, scenario: Scenario, selection: SelectionPolicy) -> None:
        self.selection = selection
        self.name = self.solver = selection.name
        self.tau = scenario.tau
        self.landmark = np.array(scenario.landmark, dtype=float)
        self.u_min = np.array(scenario.camera.velocity_min, dtype=float)
        self.u_max = np.array(scenario.camera.velocity_max, dtype=float)
        self.gain = np.array([r.gain for r in scenario.robots])
        self.camera = camera_model(scenario)

    def reset(self) -> None:
        self.selection.reset()

    def select(self, obs: Observation) -> int:
        return self.selection.select(obs)

    def goal(self, j: int, robots_model: FloatArray, desired_now: FloatArray) -> FloatArray:
        """Where c_m must be for target j to sit at the centre of the view next step."""
        if j == 0:
            return self.landmark
        i = j - 1
        return robots_model[i] + self.tau * self.gain[i] * (desired_now[i] - robots_model[i])

    def plan(self, obs: Observation, target: int) -> Solution:
        start = time.perf_counter()
        goal = self.goal(target, obs.robots_model, obs.desired_window[0])
        u = np.clip((goal - obs.camera_model) / self.tau, self.u_min, self.u_max)[None]
        u = self.camera.command_towards(u, obs.known)  # the velocity itself for the paper's camera
        return Solution(u, np.nan, np.nan, 0.0, time.perf_counter() - start, int(Status.OK), 0, self.name)


def round_robin(
    scenario: Scenario, horizon: int, solver: str, selection: SelectionPolicy | None
) -> FullSpeedController:
    """The factory of the ``round-robin`` controller (``selection`` replaces its own)."""
    return FullSpeedController(scenario, selection or RoundRobinSelection())


def greedy(scenario: Scenario, horizon: int, solver: str, selection: SelectionPolicy | None) -> FullSpeedController:
    """The factory of the ``greedy`` controller (``selection`` replaces its own)."""
    return FullSpeedController(scenario, selection or GreedySelection())
