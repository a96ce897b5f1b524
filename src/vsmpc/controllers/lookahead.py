"""A look-ahead selection policy: revisit deadlines and visiting orders (beyond rule (20)).

Strictness, p_j ≤ p_max_j throughout, holds if and only if every target is seen again before its
uncertainty crosses its threshold: a revisit-deadline problem (persistent monitoring; the TSP with
deadlines). Each step the policy

1. gives every target a deadline: the steps until its uncertainty, growing by g_j a step from its
   value now, reaches α·p_max_j (the paper's growth g_j = τ²σ_j², (18));
2. asks the camera model for the leg time between two targets
   (:meth:`~vsmpc.models.vehicle.CameraModel.leg_steps`): for the paper's camera per axis the
   distance to bring the target within half the field of view, over τ u_max, the slower axis; for
   the double integrator the time-optimal flight under its acceleration bounds from its current
   velocity; with the field of view of the camera's altitude when the MPC chooses it; plus
   ``settle`` steps (tuned against the MPC's transits, :func:`transit_steps`, which took 4–6 steps
   from a switch to the sighting on the tuning seeds);
3. enumerates visiting orders: every permutation of the ``urgent`` most urgent targets, the others
   after them by deadline; an order's slack is the least (deadline − arrival) along it;
4. keeps the selected target until it is seen (as round-robin), with the search's steps in the
   budget: while the controller searches for it (:mod:`vsmpc.controllers.search`), it leaves the
   search for another target when no order of the others, after the search's remaining cells, meets
   every threshold but one from here does (:func:`~vsmpc.controllers.routes.search_budget`); once
   seen, stays on it while some
   order leaving one step later still keeps ``margin`` × (N_r + 1) steps of slack (the errors of
   the leg estimates add up along an order); otherwise starts the order of least total time among
   those that meet every deadline, or, when none does, first with the deadlines at the thresholds
   themselves (α = 1), then the order of largest slack.

The defaults (α = 0.9, margin 0.6 steps per target, settle 1, urgent 5) were tuned on seeds 0–99
of the four packaged scenarios (the search's M on seeds 0–299, its cell spacing on seeds
700–1699); the tables of docs/results/scheduling.md use seeds 1700–2699, which no tuning or earlier evaluation saw
(docs/scheduling-history.md keeps the earlier versions' tables). The evaluation of the orders
is compiled (numba); the policy's cost per step is in ``benchmarks/bench_selection.py``.

Where the camera must be to see target j: its model position seen through the centre of the field
of view, c = m + (s_min + s_max)/2 for the landmark, c = r_jm − (s_min + s_max)/2 for robot j.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.controllers.base import Observation, Viewpoints
from vsmpc.controllers.routes import evaluate_orders as _evaluate
from vsmpc.controllers.routes import permutation_table, search_budget
from vsmpc.scenario import Scenario
from vsmpc.uncertainty import sigmas

FloatArray = NDArray[np.float64]


class LookaheadSelection:
    """The look-ahead policy of the module docstring.

    Args:
        alpha: deadlines are set where p_j reaches α·p_max_j.
        margin: slack [steps] per target an order must keep for the camera to stay on its current target.
        settle: steps added to each leg for the MPC to centre the target (default: the camera model's
            ``settle_steps``, 1 for the paper's camera).
        urgent: how many of the most urgent targets are permuted (the rest follow by deadline).
    """

    name = "lookahead"

    def __init__(
        self,
        scenario: Scenario,
        alpha: float = 0.9,
        margin: float = 0.6,
        settle: float | None = None,
        urgent: int = 5,
    ) -> None:
        from vsmpc.models import camera_model, sensor_model

        s = scenario
        self.camera = camera_model(s)
        """The camera's vehicle model: its leg times (:meth:`~vsmpc.models.vehicle.CameraModel.leg_steps`)."""
        self.alpha, self.urgent = alpha, urgent
        self.settle = float(self.camera.settle_steps) if settle is None else settle
        self.margin = margin * (s.n_robots + 1)
        """Slack [steps] an order must keep for the camera to stay: ``margin`` per target (the errors of
        the leg estimates add up along an order)."""
        self.growth = s.tau**2 * sigmas(s) ** 2
        """g_j: growth of p_j per step, (18) [m²], unless the observation brings the estimator's own
        (``uncertainty_growth``: the Kalman filter's relative variances grow by τ²(σ_c² + σ_i²))."""
        self.sensor = sensor_model(s)
        self._view_varies = bool(self.sensor.start_state())  # a state of the sensor (an altitude) sets its view
        self.views = Viewpoints.from_scenario(s)
        self.search: Any = None
        """The controller's search on a miss, when it has one (:meth:`attach_search`)."""
        self.cell_steps = 0.0
        """Steps between two neighbouring cells of the search, by the camera model (its legs from rest)."""
        self._table = permutation_table(urgent)
        self.target: int | None = None
        self._perm_cache: dict[int, NDArray[np.int64]] = {}

    def reset(self) -> None:
        self.target = None

    @property
    def step_length(self) -> FloatArray | None:
        """The distance the paper's camera surely covers per step, per axis [m] (the camera model's; what the
        compiled engine's legs take), or None for a camera without one."""
        return getattr(self.camera, "step_length", None)

    def attach_search(self, search: Any) -> None:
        """Put the steps of the controller's ``search`` (:class:`~vsmpc.controllers.search.Search`) into the
        deadline budget: its remaining cells, each :attr:`cell_steps` apart (called by the MPC controller)."""
        if search is self.search:
            return
        self.search = search
        cells = np.array([[0.0, 0.0], np.asarray(search.cell, dtype=float)])
        _, between = self.camera.leg_steps(cells[0], cells, np.zeros(2), 0.0, {})
        self.cell_steps = float(between[0, 1])

    def _search_left(self) -> float | None:
        """The steps the running search for the selected target may still take, or None (no search)."""
        search = self.search
        if search is None or search.cells is None or search.target != self.target:
            return None
        return float((len(search.cells) - search.index) * self.cell_steps)

    def _legs(self, obs: Observation) -> tuple[FloatArray, FloatArray]:
        v = self.views
        half = v.half_view
        if self._view_varies:  # the view of the camera's altitude now
            lo, hi = self.sensor.fov(obs.known)
            half = (np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)) / 2
        return self.camera.leg_steps(obs.camera_model, v.all(obs), half, self.settle, obs.known)

    def select(self, obs: Observation) -> int:
        if self.target is not None and not obs.seen[self.target]:
            left = self._search_left()
            if left is None:
                return self.target  # keep the chosen target until it is seen
            first, between = self._legs(obs)  # a search for it: its steps in the budget
            growth = self.growth if obs.uncertainty_growth is None else obs.uncertainty_growth
            deadline = (1.0 * obs.thresholds - obs.uncertainty) / growth
            table, counts = self._table
            self.target = int(search_budget(self.target, left, deadline, first, between, table, counts, self.urgent))
            return self.target
        legs = self._legs(obs)  # once a step
        for alpha in (self.alpha, 1.0):  # the margin α < 1 first; if nothing meets it, the thresholds themselves
            choice = self._choose(obs, alpha, *legs)
            if choice[1]:
                break
        self.target = choice[0]
        return self.target

    def _choose(self, obs: Observation, alpha: float, first: FloatArray, between: FloatArray) -> tuple[int, bool]:
        """(the target to select, whether some order meets every deadline) with deadlines at α·p_max_j,
        given the leg times from the camera (``first``) and between targets (``between``)."""
        growth = self.growth if obs.uncertainty_growth is None else obs.uncertainty_growth  # the estimator's own
        deadline = (alpha * obs.thresholds - obs.uncertainty) / growth
        by_deadline = np.argsort(deadline, kind="stable")
        if self.target is not None:
            by_deadline = by_deadline[by_deadline != self.target]
        head, tail = by_deadline[: self.urgent], by_deadline[self.urgent :]
        perms = self._perms(head.size)
        orders = np.concatenate([head[perms], np.broadcast_to(tail, (perms.shape[0], tail.size))], axis=1)
        best_stay, best, feasible = _evaluate(deadline, first, between, orders)
        if self.target is not None and best_stay >= self.margin:
            return self.target, True  # some order still meets every deadline if we stay one more step
        return int(orders[best, 0]), feasible

    def _perms(self, h: int) -> NDArray[np.int64]:
        if h not in self._perm_cache:
            self._perm_cache[h] = np.array(list(itertools.permutations(range(h))), dtype=np.int64).reshape(-1, h)
        return self._perm_cache[h]


def transit_steps(log_selected: NDArray[np.int64], log_seen: NDArray[np.bool_]) -> list[int]:
    """Steps from each switch of the selected target to its first sighting, from a run log
    (what ``settle`` is calibrated against)."""
    out = []
    k, n = 1, log_selected.size
    while k < n:
        if log_selected[k] != log_selected[k - 1]:
            j, start = int(log_selected[k]), k
            while k < n and log_selected[k] == j and not log_seen[k, j]:
                k += 1
            if k < n and log_selected[k] == j:
                out.append(k - start)
        k += 1
    return out
