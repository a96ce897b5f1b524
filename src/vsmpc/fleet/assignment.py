"""Fleet assignments: which camera corrects which target, each step (docs/interpretation.md §18).

Each camera's view (:class:`~vsmpc.controllers.Observation`) has the single camera's layout: target 0 its
own need of a landmark (only it can serve it), target i robot i. An assignment returns one target per
camera; the loop then flies each camera's MPC to its target.

- ``paper``: rule (20) applied camera by camera, in their order, to the targets not yet taken by an earlier
  camera (its own landmark need is always free): the largest excess p_j(t_{k+N}) − p_max_j if some is ≥ 0,
  else the smallest p_j(t_{k+N}), ties to the lowest index.
- ``greedy``: camera by camera, the free target of largest p_j / p_max_j now.
- ``round-robin``: a fixed partition of the robots (:func:`partition`), and each camera cycles its own
  landmark need then its robots, staying on a target until it is seen.
- ``lookahead``: the same partition; each camera runs the single camera's deadline look-ahead
  (:class:`~vsmpc.controllers.lookahead.LookaheadSelection`: deadlines, the camera model's leg times,
  visiting orders, the search's steps in its budget) on its own landmark need and its robots.

The search on a miss (``[controller] search``) runs per camera on the targets its policy sees.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.controllers.base import Observation, Viewpoints
from vsmpc.controllers.search import Search
from vsmpc.errors import InputError
from vsmpc.fleet.scenario import ASSIGNMENTS, FleetScenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def partition(fleet: FleetScenario, desired: FloatArray) -> list[list[int]]:
    """A balanced partition of the robots (0-based) among the cameras, from the plan: each robot's mean desired
    position over the run, grouped around the cameras' start positions by a balanced k-means (every camera at
    least one robot while there are enough, at most ⌈N_r / N_c⌉; ten rounds, deterministic)."""
    centroids = desired.mean(axis=0)  # (N_r, 2)
    nr, nc = centroids.shape[0], fleet.n_cameras
    centres = np.array([c.position for c in fleet.cameras], dtype=float)
    cap = math.ceil(nr / nc)
    shares: list[list[int]] = [[] for _ in range(nc)]
    for _ in range(10):
        cost = np.linalg.norm(centroids[None, :, :] - centres[:, None, :], axis=-1)  # (N_c, N_r)
        shares = [[] for _ in range(nc)]
        free = set(range(nr))
        if nr >= nc:  # first every camera its nearest free robot, cameras in order of their best cost
            for c in np.argsort(cost.min(axis=1), kind="stable"):
                i = min(free, key=lambda r: (cost[c, r], r))
                shares[c].append(i)
                free.discard(i)
        for flat in np.argsort(cost, axis=None, kind="stable"):
            c, i = divmod(int(flat), nr)
            if i in free and len(shares[c]) < cap:
                shares[c].append(i)
                free.discard(i)
        new = np.array([centroids[s].mean(axis=0) if s else centres[c] for c, s in enumerate(shares)])
        if np.allclose(new, centres):
            break
        centres = new
    return [sorted(s) for s in shares]


class FleetAssignment:
    """The shared part of the assignments: the per-camera searches and the per-landmark viewpoints."""

    name = "base"

    def __init__(self, fleet: FleetScenario, desired: FloatArray) -> None:
        self.fleet = fleet
        c = fleet.controller
        self.search_on = bool(c.search)
        self.viewpoints = [
            [Viewpoints.from_scenario(fleet.view(cam, lm)) for lm in range(fleet.n_landmarks)]
            for cam in range(fleet.n_cameras)
        ]
        self.searches = [
            Search(fleet.view(cam), after=c.search_after, spacing=c.search_spacing) if self.search_on else None
            for cam in range(fleet.n_cameras)
        ]

    def reset(self) -> None:
        for s in self.searches:
            if s is not None:
                s.reset()

    def assign(self, views: list[Observation], landmarks: list[int]) -> list[int]:
        raise NotImplementedError

    def offsets(self, views: list[Observation], landmarks: list[int], targets: list[int]) -> list[FloatArray | None]:
        """Each camera's search offset from its target's model [m] (None: not searching)."""
        out: list[FloatArray | None] = []
        for c, s in enumerate(self.searches):
            if s is None:
                out.append(None)
                continue
            s.views = self.viewpoints[c][landmarks[c]]
            out.append(s.offset(views[c], targets[c]))
        return out


def in_turn(views: list[Observation], choose: Callable[[Observation, BoolArray], int]) -> list[int]:
    """Camera by camera, in their order, ``choose(view, free)`` among the targets not yet taken (``free``, (N_r+1,);
    a camera's own landmark need is always free to it); a robot chosen is taken for the cameras after."""
    taken = np.zeros(views[0].uncertainty.size, dtype=bool)
    out = []
    for obs in views:
        free = ~taken
        free[0] = True
        j = choose(obs, free)
        if j > 0:
            taken[j] = True
        out.append(j)
    return out


class PaperAssignment(FleetAssignment):
    """Rule (20) camera by camera over the targets not yet taken."""

    name = "paper"

    @staticmethod
    def _rule(obs: Observation, free: BoolArray) -> int:
        excess = np.where(free, obs.uncertainty_predicted - obs.thresholds, -np.inf)
        j = int(excess.argmax())
        if not excess[j] >= 0:
            j = int(np.where(free, obs.uncertainty_predicted, np.inf).argmin())
        return j

    def assign(self, views: list[Observation], landmarks: list[int]) -> list[int]:
        return in_turn(views, self._rule)


class GreedyAssignment(FleetAssignment):
    """Camera by camera, the free target of largest p_j / p_max_j."""

    name = "greedy"

    @staticmethod
    def _rule(obs: Observation, free: BoolArray) -> int:
        return int(np.where(free, obs.uncertainty / obs.thresholds, -np.inf).argmax())

    def assign(self, views: list[Observation], landmarks: list[int]) -> list[int]:
        return in_turn(views, self._rule)


class _Partitioned(FleetAssignment):
    """An assignment over a fixed partition of the robots: camera c's targets are 0 and 1 + its share."""

    def __init__(self, fleet: FleetScenario, desired: FloatArray) -> None:
        super().__init__(fleet, desired)
        self.shares = partition(fleet, desired)
        if any(not s for s in self.shares):
            raise InputError(
                "controller.selection",
                self.name,
                f"a partition needs at least one robot per camera ({fleet.n_robots} robots, {fleet.n_cameras} cameras)",
            )
        self.targets = [np.concatenate([[0], np.asarray(s, dtype=np.int64) + 1]) for s in self.shares]
        self._robots = [t[1:] - 1 for t in self.targets]


class RoundRobinAssignment(_Partitioned):
    """Each camera cycles its landmark need and its share of the robots, staying on a target until it is seen."""

    name = "round-robin"

    def reset(self) -> None:
        super().reset()
        self.position = [0] * self.fleet.n_cameras

    def assign(self, views: list[Observation], landmarks: list[int]) -> list[int]:
        out = []
        for c, obs in enumerate(views):
            order = self.targets[c]
            if obs.seen[order[self.position[c]]]:
                self.position[c] = (self.position[c] + 1) % order.size
            out.append(int(order[self.position[c]]))
        return out


class LookaheadAssignment(_Partitioned):
    """The single camera's look-ahead on each camera's landmark need and share of the robots."""

    name = "lookahead"

    def __init__(self, fleet: FleetScenario, desired: FloatArray) -> None:
        from vsmpc.controllers.lookahead import LookaheadSelection

        super().__init__(fleet, desired)
        c = fleet.controller
        self.own: list[list[Any]] = []  # per camera: (its share's scenario per landmark)
        self.policies = []
        self.share_searches: list[Search | None] = []
        for cam, share in enumerate(self.shares):
            robots = tuple(fleet.robots[i] for i in share)
            views = [fleet.view(cam, lm).with_(robots=robots) for lm in range(fleet.n_landmarks)]
            self.own.append([Viewpoints.from_scenario(v) for v in views])
            self.policies.append(LookaheadSelection(views[0]))
            search = Search(views[0], after=c.search_after, spacing=c.search_spacing) if self.search_on else None
            if search is not None:
                self.policies[-1].attach_search(search)
            self.share_searches.append(search)

    def reset(self) -> None:
        super().reset()
        for p in self.policies:
            p.reset()
        for s in self.share_searches:
            if s is not None:
                s.reset()

    def _share(self, c: int, obs: Observation) -> Observation:
        """Camera c's view restricted to its landmark need and its share of the robots."""
        t = self.targets[c]
        robots = self._robots[c]
        growth = None if obs.uncertainty_growth is None else obs.uncertainty_growth[t]
        return Observation(
            obs.k,
            obs.camera_model,
            obs.robots_model[robots],
            obs.uncertainty[t],
            obs.uncertainty_predicted[t],
            obs.thresholds[t],
            obs.seen[t],
            obs.desired_window[:, robots],
            growth,
            obs.known,
        )

    def assign(self, views: list[Observation], landmarks: list[int]) -> list[int]:
        self._shared = [self._share(c, obs) for c, obs in enumerate(views)]
        out = []
        for c, p in enumerate(self.policies):
            p.views = self.own[c][landmarks[c]]
            out.append(int(self.targets[c][p.select(self._shared[c])]))
        return out

    def offsets(self, views: list[Observation], landmarks: list[int], targets: list[int]) -> list[FloatArray | None]:
        out: list[FloatArray | None] = []
        for c, s in enumerate(self.share_searches):
            if s is None:
                out.append(None)
                continue
            s.views = self.own[c][landmarks[c]]
            local = int(np.flatnonzero(self.targets[c] == targets[c])[0])
            out.append(s.offset(self._shared[c], local))
        return out


_KINDS = {
    "paper": PaperAssignment,
    "lookahead": LookaheadAssignment,
    "round-robin": RoundRobinAssignment,
    "greedy": GreedyAssignment,
}


def make_assignment(name: str, fleet: FleetScenario, desired: FloatArray) -> FleetAssignment:
    """The fleet assignment ``name`` (:data:`ASSIGNMENTS`)."""
    if name not in _KINDS:
        raise InputError("selection", name, f"unknown fleet assignment (known: {', '.join(ASSIGNMENTS)})")
    return _KINDS[name](fleet, desired)
