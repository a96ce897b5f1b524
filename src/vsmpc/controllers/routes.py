"""Routes of the selection policies: the look-ahead's leg times and visiting orders, the search's square of cells.

The numeric cores of :class:`~vsmpc.controllers.lookahead.LookaheadSelection` and
:class:`~vsmpc.controllers.search.Search`, here (importing nothing of the package but
:mod:`vsmpc.compiled`) so that the compiled loop (:mod:`vsmpc.engine.policies`) calls the same
functions as the Python policies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.compiled import jit

FloatArray = NDArray[np.float64]


@jit
def legs(
    here: FloatArray, places: FloatArray, half_view: FloatArray, step: FloatArray, settle: float
) -> tuple[FloatArray, FloatArray]:
    """Leg times [steps] from the camera to every target, (n,), and between targets, (n, n): per axis the
    distance until the target is within half the field of view, over the step length, the slower
    axis, plus ``settle``."""
    n = places.shape[0]
    first = np.empty(n)
    between = np.empty((n, n))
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
    return first, between


@jit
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
