"""A search on a miss: when the target is not where its model says (beyond the paper).

The paper's scheme has no answer when the camera arrives on the selected target's model and does
not see the target: it waits there while the error grows. With ``[controller] search = true`` the
MPC controller, after ``search_after`` steps sitting on the model (the camera model within half
the field of view of where the target would be seen) without a sighting, sweeps an expanding
square of cells around the model. The cells are ``spacing`` = 0.6 fields of view apart, ring after
ring, out to ``reach`` standard deviations of the target's uncertainty (√p_j), and at least one
ring.

Why 0.6, and not cells that tile the plane (about 1): a miss leaves the target just beyond the
view's edge, or near the model when the camera sat off-centre on it. With half-view h, ring 1 at
1.2 h sees from 0.2 h to 2.2 h off the model on its axis, so both lie inside a cell's view rather
than at its edge, and each cell is closer: 1.2 h from the model and 1.7 h from the next edge cell,
about 1.2 and 1.7 steps at full speed in the packaged scenarios (h = 0.08 m, τu_max = 0.08 m).
Ring r sees from (1.2 r − 1) h to (1.2 r + 1) h, so the rings overlap and leave no gap. The first
version's 0.9 put ring 1's view from 0.8 h to 2.8 h. Of the 11 `three-robots` runs of seeds
700–1699 that crossed a threshold with it (look-ahead + search, the paper's estimator), 5 had the
missed robot's model off by 1.0–1.24 h on its larger axis, at the edge of ring 1's view, and 6 by
less than h (0.23–0.64 h), where no cell of ring 1 sees on that axis; the phases took 5–8 steps.
With 0.6, 1 of those 1000 runs crossed a threshold. docs/results/scheduling.md has the other
scenarios and the held-out seeds.

The MPC flies the search through its boxes: each cell is given to it as the target's model
shifted by the cell's offset (for the landmark, the camera model shifted the other way). The
search ends when the target is seen, or when the last cell is reached; then the camera waits on
the model again and may search again.

Misses share a cause. A robot model is the robot's measurement plus the camera model of that
moment, so the robot models taken while the camera model was off by e are all off by about e, in the
same direction: on the tuning seeds of ``crowd`` the consecutive misses of one run lay within a
few centimetres of each other. So the search remembers where it last found a robot, as the jump of
that robot's model when it was seen (``learn``, on by default), and the next search of a robot
tries that offset first, before the rings. The search only moves where the MPC aims; the models, the
estimator and the robots are untouched. Off by default, so the paper's runs stay the paper's.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from vsmpc.controllers.base import Observation, Viewpoints
from vsmpc.controllers.routes import square_rings
from vsmpc.scenario import ControllerSettings, Scenario

FloatArray = NDArray[np.float64]


class Search:
    """The search state of one run (see the module docstring).

    Args:
        after: M, the steps on the model without a sighting before a search starts.
        reach: the square reaches out to this many standard deviations √p_j (at least one ring).
        learn: try first the offset at which the last search found a robot.
        spacing: the distance between neighbouring cells, in fields of view (see the module docstring).
    """

    def __init__(
        self,
        scenario: Scenario,
        after: int = ControllerSettings.search_after,
        reach: float = 3.0,
        learn: bool = True,
        spacing: float = ControllerSettings.search_spacing,
    ) -> None:
        s = scenario
        self.after, self.reach, self.learn = after, reach, learn
        self.views = Viewpoints.from_scenario(s)
        self.half_view = self.views.half_view
        self.cell = spacing * 2 * self.half_view
        """The cell spacing per axis [m]."""
        self.reset()

    def reset(self) -> None:
        self.target: int | None = None
        self.waiting = 0
        self.cells: FloatArray | None = None
        self.index = 0
        self.phases = 0
        self.found: FloatArray | None = None
        """Where the last search found its target, from the model it was searched around [m] (the jump of
        the target's viewpoint when it was seen): tried first by the next search."""
        self._place: FloatArray | None = None

    @property
    def active(self) -> bool:
        return self.cells is not None

    def offset(self, obs: Observation, target: int) -> FloatArray | None:
        """The offset [m] of the cell to fly to from the target's model, or None when not searching."""
        if target != self.target or obs.seen[target]:
            old = self.target
            if (
                self.learn
                and old is not None
                and old > 0
                and obs.seen[old]
                and self.cells is not None
                and self._place is not None
            ):
                self.found = self.views.of(obs, old) - self._place  # the model's jump when the target was seen
            self.target, self.waiting, self.cells = target, 0, None
            if obs.seen[target]:
                return None
        place = self.views.of(obs, target)
        self._place = place
        if self.cells is None:
            on = bool(np.all(np.abs(obs.camera_model - place) <= self.half_view))
            self.waiting = self.waiting + 1 if on else 0
            if self.waiting < self.after:
                return None
            radius = self.reach * math.sqrt(float(obs.uncertainty[target]))
            rings = max(1, math.ceil(radius / float(np.min(self.cell))))
            self.cells, self.index = square_rings(rings) * self.cell, 0
            if self.learn and self.found is not None and target > 0:  # misses share a cause: look there first
                self.cells = np.concatenate([self.found[None], self.cells])
            self.phases += 1
        while self.index < len(self.cells) and np.all(
            np.abs(obs.camera_model - (place + self.cells[self.index])) <= self.half_view / 2
        ):
            self.index += 1
        if self.index >= len(self.cells):
            self.cells, self.waiting = None, 0
            return None
        return np.asarray(self.cells[self.index], dtype=np.float64)

    @staticmethod
    def shifted(obs: Observation, target: int, offset: FloatArray) -> Observation:
        """The observation the MPC is given to fly to the target's model plus ``offset``."""
        if target == 0:
            return dataclasses.replace(obs, camera_model=obs.camera_model - offset)
        robots = obs.robots_model.copy()
        robots[target - 1] += offset
        return dataclasses.replace(obs, robots_model=robots)
