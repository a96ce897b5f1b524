"""Routes of the selection policies: the look-ahead's leg times and visiting orders, the search's square of cells.

The leg times are the camera model's (:meth:`vsmpc.models.vehicle.CameraModel.leg_steps`): :func:`legs`
for the paper's camera (distance over the slowest speed), :func:`accel_legs` for the double integrator
(the time-optimal flight under its acceleration bounds, from its current velocity).

The numeric cores of :class:`~vsmpc.controllers.lookahead.LookaheadSelection` and
:class:`~vsmpc.controllers.search.Search`, here (importing nothing of the package but
:mod:`vsmpc.compiled`) so that the compiled loop (:mod:`vsmpc.engine.policies`) calls the same
functions as the Python policies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.compiled import bare_jit, jit

FloatArray = NDArray[np.float64]


@jit
def legs(
    here: FloatArray, places: FloatArray, half_view: FloatArray, step: FloatArray, settle: float
) -> tuple[FloatArray, FloatArray]:
    """Leg times [steps] from the camera to every target, (n,), and between targets, (n, n): per axis the
    distance until the target is within half the field of view, over the step length, the slower
    axis, plus ``settle`` (:func:`legs_into` into new arrays)."""
    n = places.shape[0]
    first = np.empty(n)
    between = np.empty((n, n))
    legs_into(here, places, half_view, step, settle, first, between)
    return first, between


@bare_jit
def legs_into(
    here: FloatArray,
    places: FloatArray,
    half_view: FloatArray,
    step: FloatArray,
    settle: float,
    first: FloatArray,
    between: FloatArray,
) -> None:
    """:func:`legs` into ``first`` (n,) and ``between`` (n, n)."""
    n = places.shape[0]
    for a in range(n + 1):
        for b in range(n):
            worst = 0.0
            for ax in range(2):
                start = here[ax] if a == n else places[a, ax]
                d = (abs(places[b, ax] - start) - half_view[ax]) / step[ax]
                worst = max(worst, d)
            if a == n:
                first[b] = worst + settle
            else:
                between[a, b] = worst + settle


@jit
def stop_time(distance: float, velocity: float, speed: float, accel: float) -> float:
    """The least time [s] for a double integrator to cover ``distance`` ≥ 0 [m] along an axis and stop
    there, from ``velocity`` [m/s] (> 0 towards the goal), with ``|a|`` ≤ ``accel`` and ``|v|`` ≤ ``speed``:
    the bang-bang profile (brake first if moving away or too fast to stop in time; then accelerate,
    cruise at ``speed`` if the distance allows, and brake)."""
    t = 0.0
    d, u = distance, velocity
    if u < 0.0:  # moving away: stop first, further from the goal
        t += -u / accel
        d += u * u / (2.0 * accel)
        u = 0.0
    stop = u * u / (2.0 * accel)
    if stop > d:  # too fast to stop on the goal: stop beyond it, then come back from rest
        t += u / accel
        d = stop - d
        u = 0.0
    peak2 = accel * d + 0.5 * u * u  # the peak velocity² of accelerate-then-brake
    if peak2 <= speed * speed:
        peak = max(np.sqrt(peak2), u)  # (≥ u exactly here: the rounding of a tiny u aside)
        return t + (peak - u) / accel + peak / accel
    ramps = (2.0 * speed * speed - u * u) / (2.0 * accel)  # the distance of both ramps
    return t + (speed - u) / accel + speed / accel + (d - ramps) / speed


@jit
def accel_legs(
    here: FloatArray,
    velocity: FloatArray,
    places: FloatArray,
    half_view: FloatArray,
    speed: FloatArray,
    accel: FloatArray,
    tau: float,
    settle: float,
) -> tuple[FloatArray, FloatArray]:
    """:func:`legs` for a camera whose acceleration is bounded (the double integrator): per axis the least
    time to bring the target within half the field of view and stop there (:func:`stop_time`), from the
    camera's ``velocity`` for the first leg and from rest between targets, over τ, the slower axis, plus
    ``settle``. ``speed`` and ``accel`` are per axis (the smaller magnitude of each pair of bounds)."""
    n = places.shape[0]
    first = np.empty(n)
    between = np.empty((n, n))
    for a in range(n + 1):
        for b in range(n):
            worst = 0.0
            for ax in range(2):
                start = here[ax] if a == n else places[a, ax]
                gap = places[b, ax] - start
                d = abs(gap) - half_view[ax]
                if d <= 0.0:
                    continue
                u = 0.0
                if a == n:
                    u = velocity[ax] if gap > 0.0 else -velocity[ax]
                worst = max(worst, stop_time(d, u, speed[ax], accel[ax]) / tau)
            if a == n:
                first[b] = worst + settle
            else:
                between[a, b] = worst + settle
    return first, between


@bare_jit
def evaluate_orders(
    deadline: FloatArray, first: FloatArray, between: FloatArray, orders: NDArray[np.int64]
) -> tuple[float, int, bool]:
    """Over the visiting ``orders`` (P, m): the best slack when leaving one step later, the index of
    the order to start (least total time among those meeting every deadline, else largest slack),
    and whether any meets every deadline."""
    best_stay = -np.inf
    best, best_feasible, best_value = 0, False, np.inf
    for o in range(orders.shape[0]):
        t, slack, prev = 0.0, np.inf, -1
        for q in range(orders.shape[1]):
            j = orders[o, q]
            t += first[j] if prev < 0 else between[prev, j]
            slack = min(slack, deadline[j] - t)
            prev = j
        best_stay = max(best_stay, slack - 1.0)  # the same order, leaving one step later
        feasible = slack >= 0
        value = t if feasible else -slack
        if (feasible and not best_feasible) or (feasible == best_feasible and value < best_value):
            best, best_feasible, best_value = o, feasible, value
    return best_stay, best, best_feasible


def permutation_table(urgent: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every permutation of range(h) for h = 0 … ``urgent`` in itertools' order, padded: (urgent+1, P, urgent),
    and how many there are for each h."""
    import itertools

    tables = [
        np.array(list(itertools.permutations(range(h))), dtype=np.int64).reshape(-1, h)
        if h
        else np.zeros((1, 0), dtype=np.int64)
        for h in range(urgent + 1)
    ]
    size = max(t.shape[0] for t in tables)
    out = np.zeros((urgent + 1, size, max(urgent, 1)), dtype=np.int64)
    for h, table in enumerate(tables):
        out[h, : table.shape[0], :h] = table
    return out, np.array([t.shape[0] for t in tables], dtype=np.int64)


@jit
def deadline_orders(
    deadline: FloatArray, exclude: int, perms: NDArray[np.int64], counts: NDArray[np.int64], urgent: int
) -> NDArray[np.int64]:
    """The look-ahead's visiting orders of the targets but ``exclude`` (−1: none): every permutation of the
    ``urgent`` most urgent, the others after them by deadline (:func:`permutation_table`; :func:`orders_into`
    into a new array)."""
    n = deadline.size
    m = n - 1 if exclude >= 0 else n
    orders = np.empty((counts[min(urgent, m)], m), dtype=np.int64)
    orders_into(deadline, exclude, perms, counts, urgent, np.empty((2, n), dtype=np.int64), orders)
    return orders


@bare_jit
def _before(a: float, b: float) -> bool:
    """NumPy's sort order: ``a`` < ``b``, NaN after every number."""
    return a < b or (np.isnan(b) and not np.isnan(a))


@bare_jit
def stable_order(values: FloatArray, out: NDArray[np.int64], tmp: NDArray[np.int64]) -> None:
    """``np.argsort(values, kind="stable")`` into ``out`` (n,), NaN last, by a bottom-up merge sort with the
    workspace ``tmp`` (n,). A stable sort's result is unique (ties keep their order), so it is NumPy's and
    numba's ``mergesort`` index by index."""
    n = values.size
    for i in range(n):
        out[i] = i
    width = 1
    src, dst = out, tmp
    in_out = True  # whether src is out
    while width < n:
        for lo in range(0, n, 2 * width):
            mid, hi = min(lo + width, n), min(lo + 2 * width, n)
            i, j = lo, mid
            for k in range(lo, hi):
                if i < mid and (j >= hi or not _before(values[src[j]], values[src[i]])):
                    dst[k] = src[i]
                    i += 1
                else:
                    dst[k] = src[j]
                    j += 1
        src, dst = dst, src
        in_out = not in_out
        width *= 2
    if not in_out:
        for i in range(n):
            out[i] = tmp[i]


@bare_jit
def orders_into(
    deadline: FloatArray,
    exclude: int,
    perms: NDArray[np.int64],
    counts: NDArray[np.int64],
    urgent: int,
    work: NDArray[np.int64],
    orders: NDArray[np.int64],
) -> int:
    """:func:`deadline_orders` into the first rows of ``orders`` (at least (P, m) for m targets left), with the
    workspace ``work`` (2, n); returns the number of orders (their rows ``orders[:count, :m]``)."""
    n = deadline.size
    by, tmp = work[0], work[1]
    stable_order(deadline, by, tmp)
    m = n
    if exclude >= 0:
        q = 0
        for i in range(n):
            if by[i] != exclude:
                by[q] = by[i]
                q += 1
        m = q
    h = min(urgent, m)
    count = counts[h]
    for o in range(count):
        for q in range(h):
            orders[o, q] = by[perms[h, o, q]]
        for q in range(h, m):
            orders[o, q] = by[q]
    return count


@jit
def search_budget(
    current: int,
    left: float,
    deadline: FloatArray,
    first: FloatArray,
    between: FloatArray,
    perms: NDArray[np.int64],
    counts: NDArray[np.int64],
    urgent: int,
) -> int:
    """The target to fly while a search for ``current`` may take ``left`` more steps: the search's steps in
    the look-ahead's deadline budget (``deadline`` at the thresholds themselves, [steps]).

    Go on searching (``current``) when some order of the other targets, started from ``current``'s
    viewpoint once the search has ended, meets every deadline; otherwise leave the search for the first
    target of the order of least total time that meets every deadline from here with ``current``
    among them at the cost of a whole search again (its legs lengthened by ``left``: it was not where
    its model says); when no order does, search on (:func:`search_budget_into` with new workspaces)."""
    n = deadline.size
    return search_budget_into(
        current, left, deadline, first, between, perms, counts, urgent, np.empty((2, n)), np.empty((n, n)),
        np.empty((2, n), dtype=np.int64), np.empty((perms.shape[1], n), dtype=np.int64),
    )  # fmt: skip


@bare_jit
def search_budget_into(
    current: int,
    left: float,
    deadline: FloatArray,
    first: FloatArray,
    between: FloatArray,
    perms: NDArray[np.int64],
    counts: NDArray[np.int64],
    urgent: int,
    vec: FloatArray,
    mat: FloatArray,
    work: NDArray[np.int64],
    orders: NDArray[np.int64],
) -> int:
    """:func:`search_budget` with workspaces: ``vec`` (2, n), ``mat`` (n, n), ``work`` (2, n) and ``orders``
    (P, n) for P orders at most (``perms.shape[1]``)."""
    n = deadline.size
    if n < 2:
        return current
    count = orders_into(deadline, current, perms, counts, urgent, work, orders)
    after = vec[0, :n]
    for j in range(n):
        after[j] = left + between[current, j]
    _, _, feasible = evaluate_orders(deadline, after, between, orders[:count, : n - 1])
    if feasible:
        return current
    first_again, between_again = vec[1, :n], mat[:n, :n]
    for i in range(n):
        first_again[i] = first[i]
        for j in range(n):
            between_again[i, j] = between[i, j]
    first_again[current] += left
    for i in range(n):
        between_again[i, current] += left
    count = orders_into(deadline, -1, perms, counts, urgent, work, orders)
    _, best, feasible = evaluate_orders(deadline, first_again, between_again, orders[:count, :n])
    if not feasible:
        return current
    return int(orders[best, 0])


def square_rings(rings: int) -> FloatArray:
    """Offsets of an expanding square in cell units, ring 1 … ``rings`` (8r cells each, the nearest
    first), (M, 2)."""
    out = []
    for r in range(1, rings + 1):
        side = range(-r, r + 1)
        ring = (
            [(r, y) for y in side]
            + [(x, r) for x in reversed(side)][1:]
            + [(-r, y) for y in reversed(side)][1:]
            + [(x, -r) for x in side][1:-1]
        )
        out.extend(sorted(ring, key=lambda c: c[0] ** 2 + c[1] ** 2))  # the nearest cells of a ring first
    return np.array(out, dtype=float).reshape(-1, 2)
