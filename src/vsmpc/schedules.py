"""The schedules of the sufficient schedulability condition (:mod:`vsmpc.schedulability`).

An abstract model of the camera's visits: every sighting happens when the camera arrives, the camera
flies the legs' *upper* bounds (the camera model's ``leg_steps`` plus its ``settle_steps``, in whole
steps, fixed points over the targets' motion during a leg) and the deadlines are *lower* bounds. A
schedule (a short tour, either way, or one of :data:`RULES`) is flown until its state repeats (a
cycle: for ever) or, with each departure's own legs, over the run's K steps (docs/interpretation.md
§17).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.layout import target_name
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]
_EPS = 1e-9
_MAX_VISITS = 5000
RULES = ("earliest deadline", "least laxity")
"""Priority rules of a schedule besides a tour: moves that leave every other target reachable in time
first, then one more step on the current target (when as safe), then any move in time; among them the
earliest deadline (ties to the nearest), or the least laxity (deadline less arrival)."""


def deadline(p_max: FloatArray, p_from: FloatArray, growth: FloatArray, up: bool) -> FloatArray:
    """⌊(p_max − p_from)/g⌋ + 1, rounded outwards (``up``: an upper bound) or inwards; inf when g = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.floor((p_max - p_from) / growth + (_EPS if up else -_EPS)) + 1.0
    return np.where(growth > 0, x, np.inf)


def motion(points: list[FloatArray]) -> FloatArray:
    """δ_j: the most each target moves in one step, per axis [m], (n, 2)."""
    return np.array([np.abs(np.diff(p, axis=0)).max(axis=0) if len(p) > 1 else np.zeros(2) for p in points])


def _largest_legs(
    s: Scenario, points: list[FloatArray], half: FloatArray, half_first: FloatArray, settle: float
) -> tuple[FloatArray, FloatArray]:
    """Upper bounds [steps], the least ℓ = leg_steps(G + ℓ δ_j) (fixed point): between targets from rest,
    G the largest per-axis gap between their positions at one step, into a view ``half``; from c(t0)
    in its start state (either sign of the gap) into ``half_first``."""
    from vsmpc.models import camera_model

    cam, n, move = camera_model(s), len(points), motion(points)
    full = [np.broadcast_to(p, points[-1].shape) for p in points]
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    c0, state = np.asarray(cam.start, dtype=float), cam.start_state()
    out = []
    for gaps, into, first in (
        (np.array([np.abs(full[j] - full[i]).max(axis=0) for i, j in pairs]), move[[j for _, j in pairs]], False),
        (np.abs(np.array([p[0] for p in points]) - c0), move, True),
    ):
        legs = np.zeros(len(gaps))
        for _ in range(100):
            far = gaps + legs[:, None] * into
            if first:
                new = np.maximum(*(cam.leg_steps(np.zeros(2), f, half_first, settle, state)[0] for f in (far, -far)))
            else:
                new = cam.leg_steps(np.zeros(2), np.vstack([np.zeros((1, 2)), far]), half, settle, state)[1][0, 1:]
            done, legs = np.all(np.abs(new - legs) <= 1e-9 * np.maximum(new, 1.0)), np.where(new > 1e6, np.inf, new)
            if done or not np.isfinite(legs).all():  # converged, or a target faster than the camera
                break
        out.append(legs)
    between = np.zeros((n, n))
    between[tuple(np.array(pairs).T)] = out[0]
    return between, out[1]


def _tour(cost: FloatArray) -> list[int]:
    """A short closed tour through every target: nearest neighbour from each start, then 2-opt."""
    n, best = cost.shape[0], (math.inf, list(range(cost.shape[0])))
    for first in range(n):
        order = [first]
        while len(order) < n:
            order.append(min((j for j in range(n) if j not in order), key=lambda j: (cost[order[-1], j], j)))
        better = True
        while better:
            better = False
            for a in range(n - 1):
                for b in range(a + 2, n if a else n - 1):
                    i, j, k, m = order[a], order[a + 1], order[b], order[(b + 1) % n]
                    if cost[i, k] + cost[j, m] < cost[i, j] + cost[k, m] - _EPS:
                        order[a + 1 : b + 1], better = order[b:a:-1], True
        best = min(best, (sum(cost[order[m], order[(m + 1) % n]] for m in range(n)), order))
    return best[1]


def _fly(arrivals: Any, d0: list[float], d: list[float], policy: Any, steps: int | None) -> tuple[Any, ...]:
    """Fly a schedule: ``arrivals(at, t)`` the steps to every target leaving ``at`` (−1: c(t0)) at step t;
    ``policy`` a tour (a list, repeated) or one of :data:`RULES`. With ``steps`` None (legs that do not
    depend on t) until the state repeats, else until no target is due within the run. Returns (found,
    cycle, period, lead-in, gaps, visits, reason)."""
    n, due, t, at = len(d), list(d0), 0, -1
    visits: list[tuple[int, int]] = []
    states: dict[tuple[Any, ...], int] = {}
    while len(visits) < _MAX_VISITS and (steps is None or min(due) < steps):
        now, choice = arrivals(at, t), None
        if isinstance(policy, list):
            j = policy[len(visits) % len(policy)]
            choice = (t + now[j], j) if t + now[j] <= due[j] else None
        else:
            options = []
            for j in range(n):
                arrive = t + 1 if j == at else t + now[j]
                if arrive <= due[j]:
                    then = arrivals(j, int(arrive))
                    safe = all(k == j or arrive + then[k] <= due[k] or (steps and due[k] >= steps) for k in range(n))
                    if safe or j != at:
                        key = due[j] - (0 if policy == RULES[0] else arrive)
                        options.append((0 if safe and j != at else 1 if j == at else 2, key, arrive, j))
            choice = min(options)[2:] if options else None
        if choice is None or any(k != at and due[k] < t + 1 for k in range(n)):
            k = min(range(n), key=lambda k: due[k])
            return (
                False,
                (),
                0,
                len(visits),
                (),
                tuple(visits),
                f"{target_name(k)} is missed (due by step {due[k]:.0f})",
            )
        t, at = int(choice[0]), int(choice[1])
        due[at] = t + d[at]
        visits.append((at, t))
        state = (at, len(visits) % len(policy) if isinstance(policy, list) else 0, *(x - t for x in due))
        if steps is None and state in states:
            start = states[state]
            cycle, period = visits[start + 1 :], t - visits[start][1]
            times = [[v for target, v in cycle if target == k] for k in range(n)]
            gaps = tuple(
                max((b - a for a, b in zip(m, [*m[1:], m[0] + period], strict=True)), default=0) for m in times
            )
            return True, tuple(v for v, _ in cycle), period, start + 1, gaps, tuple(visits), ""
        states[state] = len(visits) - 1
    if steps is None:
        return False, (), 0, len(visits), (), tuple(visits), f"no repeating state within {_MAX_VISITS} visits"
    return True, (), 0, 0, (), tuple(visits), ""


def _departures(
    s: Scenario, points: list[FloatArray], half: FloatArray, half_first: FloatArray, settle: float, longest: int
) -> Any:
    """``arrivals(at, t)`` with each departure's legs: the least whole ℓ ≥ 1 with leg_steps ≤ ℓ from the
    viewpoint of ``at`` at step t (from rest) to each target's at t + ℓ."""
    from vsmpc.models import camera_model

    cam = camera_model(s)
    start = cam.start_state()
    rest = {k: np.zeros_like(np.asarray(v, dtype=float)) for k, v in start.items()}
    ells = np.arange(1, longest + 1)

    def arrivals(at: int, t: int) -> FloatArray:
        here = np.asarray(cam.start, dtype=float) if at < 0 else points[at][min(t, len(points[at]) - 1)]
        view, state = (half_first, start) if at < 0 else (half, rest)
        # one target at a time: leg_steps also times the legs between its places, quadratic in their number
        legs = [cam.leg_steps(here, p[np.minimum(t + ells, len(p) - 1)], view, settle, state)[0] for p in points]
        ok = np.asarray(legs) <= ells[None] + _EPS
        return np.where(ok.any(axis=1), ok.argmax(axis=1) + 1, np.inf)

    return arrivals


def sufficient(
    s: Scenario, points: list[FloatArray], k: int, terms: tuple[Any, ...], view: tuple[Any, ...]
) -> dict[str, Any]:
    """The sufficient condition with the sensor held at one state: a cycle, else a schedule of the run."""
    from vsmpc.models import camera_model

    (p_max, p0, growth), (state, half, box, sigma) = terms, view
    after = np.full_like(p0, sigma**2)  # a sighting's posterior is at most the measurement's variance
    low = deadline(p_max, after, growth, up=False)
    first_low = np.minimum(deadline(p_max, p0, growth, up=False), low)
    settle = float(getattr(camera_model(s), "settle_steps", 1.0))  # the look-ahead's
    legs, first = _largest_legs(s, [p[:k] for p in points], box, half, settle)
    whole = np.where(np.isfinite(legs), np.maximum(np.ceil(legs - _EPS), 1), 10**9).astype(np.int64)
    np.fill_diagonal(whole, 0)
    first_whole = np.where(np.isfinite(first), np.maximum(np.ceil(first - _EPS), 1), 10**9).astype(np.int64)
    d0, d = [float(v) for v in first_low], [float(v) for v in low]
    tour = _tour(whole.astype(float))
    home = int(np.argmin([first_whole[j] for j in tour]))
    policies = (tour[home:] + tour[:home], [*tour[home::-1], *tour[:home:-1]], *RULES)  # the tour both ways
    reason, run = "", ()
    for policy in policies:  # a cycle with each leg's bound over the run
        periodic, cycle, period, lead_in, gaps, _, missed = _fly(
            lambda at, t: first_whole if at < 0 else whole[at], d0, d, policy, None
        )
        if periodic:
            break
        reason = reason or f"with each leg's bound over the run, {missed}"
    if not periodic and min(d) >= 1 and np.isfinite(legs).all():
        moving = _departures(s, points, box, half, settle, int(whole.max()) + 1)
        for policy in policies:  # else a schedule of the run, with the legs of each departure
            done, *_, run, why = _fly(moving, d0, d, policy, k)
            if done:
                reason = ""
                break
        else:
            reason += f"; over the run's {k} steps with each departure's legs, {why}"
    return {
        "after_sighting": tuple(float(v) for v in after),
        "deadline_low": tuple(float(v) for v in low),
        "first_deadline_low": tuple(float(v) for v in first_low),
        "leg_max": tuple(tuple(int(v) for v in row) for row in whole),
        "first_leg_max": tuple(int(v) for v in first_whole),
        "sufficient_holds": not reason,
        "periodic": periodic,
        "cycle": cycle,
        "period": period,
        "lead_in": lead_in if periodic else 0,
        "gaps": gaps,
        "schedule": () if periodic or reason else run,
        "sensor_state": tuple(sorted(state.items())),
        "reason": reason,
    }
