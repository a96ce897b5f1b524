"""A look-ahead selection policy: revisit deadlines and visiting orders (beyond rule (20)).

Strictness, p_j ≤ p_max_j throughout, holds if and only if every target is seen again before its
uncertainty crosses its threshold: a revisit-deadline problem (persistent monitoring; the TSP with
deadlines). Each step the policy

1. gives every target a deadline: the steps until its uncertainty, growing by g_j a step from its
   value now, reaches α·p_max_j (the paper's growth g_j = τ²σ_j², (18));
2. estimates the leg time between two targets from the camera's speed bounds: per axis the
   distance to bring the target within half the field of view, over τ u_max, the slower axis,
   plus ``settle`` steps (tuned against the MPC's transits, :func:`transit_steps`, which took 4–6
   steps from a switch to the sighting on the tuning seeds);
3. enumerates visiting orders: every permutation of the ``urgent`` most urgent targets, the others
   after them by deadline; an order's slack is the least (deadline − arrival) along it;
4. keeps the selected target until it is seen (as round-robin); once seen, stays on it while some
   order leaving one step later still keeps ``margin`` × (N_r + 1) steps of slack (the errors of
   the leg estimates add up along an order); otherwise starts the order of least total time among
   those that meet every deadline, or, when none does, first with the deadlines at the thresholds
   themselves (α = 1), then the order of largest slack.

The defaults (α = 0.9, margin 0.6 steps per target, settle 1, urgent 5) were tuned on seeds 0–99
of the four packaged scenarios (the search's M on seeds 0–299, its cell spacing on seeds
700–1699); the README's tables use seeds 1700–2699, which no tuning or earlier evaluation saw
(docs/scheduling-history.md keeps the earlier versions' tables). The evaluation of the orders
is compiled (numba); the policy's cost per step is in ``benchmarks/bench_selection.py``.

Where the camera must be to see target j: its model position seen through the centre of the field
of view, c = m + (s_min + s_max)/2 for the landmark, c = r_jm − (s_min + s_max)/2 for robot j.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from vsmpc.controllers.base import Observation, Viewpoints
from vsmpc.controllers.routes import evaluate_orders as _evaluate
from vsmpc.controllers.routes import legs as _legs
from vsmpc.scenario import Scenario
from vsmpc.uncertainty import sigmas

FloatArray = NDArray[np.float64]


class LookaheadSelection:
    """The look-ahead policy of the module docstring.

    Args:
        alpha: deadlines are set where p_j reaches α·p_max_j.
        margin: slack [steps] per target an order must keep for the camera to stay on its current target.
        settle: steps added to each leg for the MPC to centre the target.
        urgent: how many of the most urgent targets are permuted (the rest follow by deadline).
    """

    name = "lookahead"

    def __init__(
        self, scenario: Scenario, alpha: float = 0.9, margin: float = 0.6, settle: float = 1.0, urgent: int = 5
    ) -> None:
        s = scenario
        self.alpha, self.settle, self.urgent = alpha, settle, urgent
        self.margin = margin * (s.n_robots + 1)
        """Slack [steps] an order must keep for the camera to stay: ``margin`` per target (the errors of
        the leg estimates add up along an order)."""
        self.growth = s.tau**2 * sigmas(s) ** 2
        """g_j: growth of p_j per step, (18) [m²], unless the observation brings the estimator's own
        (``uncertainty_growth``: the Kalman filter's relative variances grow by τ²(σ_c² + σ_i²))."""
        self.step_length = s.tau * np.minimum(-np.array(s.camera.velocity_min), np.array(s.camera.velocity_max))
        """The distance the camera surely covers per step, per axis [m]."""
        self.views = Viewpoints.from_scenario(s)
        self.target: int | None = None
        self._perm_cache: dict[int, NDArray[np.int64]] = {}

    def reset(self) -> None:
        self.target = None

    def select(self, obs: Observation) -> int:
        if self.target is not None and not obs.seen[self.target]:
            return self.target  # keep the chosen target until it is seen
        v = self.views
        legs = _legs(obs.camera_model, v.all(obs), v.half_view, self.step_length, self.settle)  # once a step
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
