"""The compiled loop's selection policies: rule (20), greedy and the look-ahead
(:mod:`vsmpc.controllers`), and the search on a miss (:mod:`vsmpc.controllers.search`), written again as
loops expression for expression (see :mod:`vsmpc.engine.kernels`), calling the look-ahead's own compiled
scoring."""

from __future__ import annotations

import math

import numba
import numpy as np

from vsmpc.compiled import bare_jit, jit
from vsmpc.controllers.routes import evaluate_orders as _evaluate
from vsmpc.controllers.routes import legs_into as _legs_into
from vsmpc.controllers.routes import orders_into as _orders_into
from vsmpc.controllers.routes import search_budget_into as _search_budget_into
from vsmpc.controllers.routes import square_rings as _square_rings
from vsmpc.engine.state import (
    I_LA,
    I_S_FOUND,
    I_S_INDEX,
    I_S_NCELLS,
    I_S_PHASES,
    I_S_PLACE,
    I_S_TARGET,
    I_S_WAITING,
    BoolArray,
    FloatArray,
    IntArray,
)


# ----------------------------------------------------------------------------------------------- selection
@jit
def rule_20(predicted: FloatArray, p_max: FloatArray) -> int:
    """(20) read as its prose: the largest excess if any, else the smallest prediction; ties to the lowest index."""
    best, best_value = 0, predicted[0] - p_max[0]
    for j in range(1, predicted.size):
        e = predicted[j] - p_max[j]
        if e > best_value:
            best, best_value = j, e
    if best_value >= 0:
        return best
    low, low_value = 0, predicted[0]
    for j in range(1, predicted.size):
        if predicted[j] < low_value:
            low, low_value = j, predicted[j]
    return low


@jit
def greedy(p: FloatArray, p_max: FloatArray) -> int:
    """The largest p_j / p_max_j now (ties to the lowest index)."""
    best, best_value = 0, p[0] / p_max[0]
    for j in range(1, p.size):
        v = p[j] / p_max[j]
        if v > best_value:
            best, best_value = j, v
    return best


@bare_jit
def viewpoints(views: FloatArray, rm: FloatArray, places: FloatArray) -> None:
    """Every target's viewpoint: m + centre for the landmark, r_jm − centre for robot j (``views`` = landmark
    viewpoint, centre)."""
    for ax in range(2):
        places[0, ax] = views[0, ax]
    for i in range(rm.shape[0]):
        for ax in range(2):
            places[i + 1, ax] = rm[i, ax] - views[1, ax]


@jit
def lookahead_workspace(targets: int, perms: IntArray) -> tuple[FloatArray, FloatArray, IntArray, IntArray]:
    """The workspaces :func:`lookahead` takes for up to ``targets`` targets (``perms``: the permutation table):
    ``vec`` (4, n), ``mat`` (2, n, n), ``work`` (2, n) and ``orders`` (P, n)."""
    n = max(targets, 1)
    return (
        np.empty((4, n)),
        np.empty((2, n, n)),
        np.empty((2, n), dtype=np.int64),
        np.empty((max(perms.shape[1], 1), n), dtype=np.int64),
    )


@bare_jit
def deadlines(alpha: float, p: FloatArray, p_max: FloatArray, growth: FloatArray, out: FloatArray) -> None:
    """Each target's steps until its uncertainty reaches ``alpha`` p_max, (α p_max − p) / growth, into ``out``."""
    for j in range(p.size):
        out[j] = (alpha * p_max[j] - p[j]) / growth[j]


@bare_jit
def lookahead_choose(
    current: int,
    alpha: float,
    p: FloatArray,
    p_max: FloatArray,
    growth: FloatArray,
    first: FloatArray,
    between: FloatArray,
    perms: IntArray,
    counts: IntArray,
    urgent: int,
    margin: float,
    deadline: FloatArray,
    work: IntArray,
    orders: IntArray,
) -> tuple[int, bool]:
    """:meth:`vsmpc.controllers.lookahead.LookaheadSelection._choose` (``current`` −1 for none), its deadlines
    into ``deadline`` (n,), its orders into ``orders`` (:func:`~vsmpc.controllers.routes.orders_into`)."""
    n = p.size
    deadlines(alpha, p, p_max, growth, deadline)
    count = _orders_into(deadline, current, perms, counts, urgent, work, orders)
    m = n - 1 if current >= 0 else n
    best_stay, best, feasible = _evaluate(deadline, first, between, orders[:count, :m])
    if current >= 0 and best_stay >= margin:
        return current, True
    return int(orders[best, 0]), feasible


@bare_jit
def lookahead(
    istate: IntArray,
    seen: BoolArray,
    cm: FloatArray,
    rm: FloatArray,
    p: FloatArray,
    p_max: FloatArray,
    growth: FloatArray,
    views: FloatArray,
    half_view: FloatArray,
    step_length: FloatArray,
    settle: float,
    alpha: float,
    margin: float,
    urgent: int,
    perms: IntArray,
    counts: IntArray,
    places: FloatArray,
    search: bool,
    cell_steps: float,
    vec: FloatArray,
    mat: FloatArray,
    work: IntArray,
    orders: IntArray,
) -> int:
    """:meth:`vsmpc.controllers.lookahead.LookaheadSelection.select` (its target in ``istate[I_LA]``), with the
    workspaces of :func:`lookahead_workspace` (for at least this call's n targets): it allocates nothing."""
    current = istate[I_LA]
    n = p.size
    first, deadline, between = vec[0, :n], vec[1, :n], mat[0, :n, :n]
    if current >= 0 and not seen[current]:
        if not (search and istate[I_S_NCELLS] >= 0 and istate[I_S_TARGET] == current):
            return current
        viewpoints(views, rm, places)  # a search for it: its steps in the budget
        _legs_into(cm, places, half_view, step_length, settle, first, between)
        left = (istate[I_S_NCELLS] - istate[I_S_INDEX]) * cell_steps
        deadlines(1.0, p, p_max, growth, deadline)
        choice = _search_budget_into(
            current, left, deadline, first, between, perms, counts, urgent, vec[2:], mat[1], work, orders
        )
        istate[I_LA] = choice
        return choice
    viewpoints(views, rm, places)
    _legs_into(cm, places, half_view, step_length, settle, first, between)
    choice, feasible = lookahead_choose(
        current, alpha, p, p_max, growth, first, between, perms, counts, urgent, margin, deadline, work, orders
    )
    if not feasible:
        choice, feasible = lookahead_choose(
            current, 1.0, p, p_max, growth, first, between, perms, counts, urgent, margin, deadline, work, orders
        )
    istate[I_LA] = choice
    return choice


# ----------------------------------------------------------------------------------------------- the search
@jit
def square_rings(rings: int) -> FloatArray:
    """:func:`vsmpc.controllers.routes.square_rings` itself (object mode: once a search phase)."""
    with numba.objmode(out="float64[:, :]"):
        out = _square_rings(rings)
    return out


@bare_jit
def _viewpoint(views: FloatArray, rm: FloatArray, target: int) -> tuple[float, float]:
    """The target's viewpoint (x, y): a pair, not an array, so that a call allocates nothing."""
    if target == 0:
        return views[0, 0], views[0, 1]
    return rm[target - 1, 0] - views[1, 0], rm[target - 1, 1] - views[1, 1]


NEW_TABLE = -1
"""What :func:`search_step` returns when a search phase starts: the caller builds its cells
(:func:`search_table`) and walks them (:func:`search_walk`)."""


@jit
def search_offset(
    istate: IntArray,
    fstate: FloatArray,
    cells: FloatArray,
    seen: BoolArray,
    cm: FloatArray,
    rm: FloatArray,
    p: FloatArray,
    target: int,
    views: FloatArray,
    half_view: FloatArray,
    cell: FloatArray,
    after: int,
    reach: float,
    learn: bool,
    offset: FloatArray,
) -> tuple[bool, FloatArray]:
    """:meth:`vsmpc.controllers.search.Search.offset`: (whether to fly a cell, the cells' table). ``fstate``
    holds found (0:2) and the last place (2:4); ``cells`` the current table (possibly reallocated): the step
    (:func:`search_step`, which allocates nothing), and when a search phase starts its new table."""
    status = search_step(istate, fstate, cells, seen, cm, rm, p, target, views, half_view, cell, after, learn, offset)
    if status != NEW_TABLE:
        return status == 1, cells
    cells = search_table(istate, fstate, p, target, cell, reach, learn)
    return search_walk(istate, cells, cm, _viewpoint(views, rm, target), half_view, offset), cells


@bare_jit
def search_step(
    istate: IntArray,
    fstate: FloatArray,
    cells: FloatArray,
    seen: BoolArray,
    cm: FloatArray,
    rm: FloatArray,
    p: FloatArray,
    target: int,
    views: FloatArray,
    half_view: FloatArray,
    cell: FloatArray,
    after: int,
    learn: bool,
    offset: FloatArray,
) -> int:
    """:func:`search_offset` up to a new table: 1 to fly the cell ``offset``, 0 not to, :data:`NEW_TABLE` when a
    search phase starts (its cells are not built here: a bare kernel allocates nothing)."""
    if target != istate[I_S_TARGET] or seen[target]:
        old = istate[I_S_TARGET]
        if learn and old > 0 and seen[old] and istate[I_S_NCELLS] >= 0 and istate[I_S_PLACE] == 1:
            was = _viewpoint(views, rm, old)
            for ax in range(2):
                fstate[ax] = was[ax] - fstate[2 + ax]
            istate[I_S_FOUND] = 1
        istate[I_S_TARGET], istate[I_S_WAITING], istate[I_S_NCELLS] = target, 0, -1
        if seen[target]:
            return 0
    place = _viewpoint(views, rm, target)
    fstate[2], fstate[3] = place[0], place[1]
    istate[I_S_PLACE] = 1
    if istate[I_S_NCELLS] < 0:
        on = True
        for ax in range(2):
            if not (abs(cm[ax] - place[ax]) <= half_view[ax]):
                on = False
        istate[I_S_WAITING] = istate[I_S_WAITING] + 1 if on else 0
        if istate[I_S_WAITING] < after:
            return 0
        return NEW_TABLE
    return 1 if search_walk(istate, cells, cm, place, half_view, offset) else 0


@jit
def search_table(
    istate: IntArray, fstate: FloatArray, p: FloatArray, target: int, cell: FloatArray, reach: float, learn: bool
) -> FloatArray:
    """A search phase's cells (expanding squares out to ``reach`` √p of the target, the learnt offset first),
    counted in ``istate``."""
    radius = reach * math.sqrt(p[target])
    rings = max(1, math.ceil(radius / min(cell[0], cell[1])))
    pattern = square_rings(rings)
    extra = 1 if (learn and istate[I_S_FOUND] == 1 and target > 0) else 0
    cells = np.empty((pattern.shape[0] + extra, 2))
    if extra:
        cells[0, 0], cells[0, 1] = fstate[0], fstate[1]
    for q in range(pattern.shape[0]):
        for ax in range(2):
            cells[q + extra, ax] = pattern[q, ax] * cell[ax]
    istate[I_S_NCELLS], istate[I_S_INDEX] = cells.shape[0], 0
    istate[I_S_PHASES] += 1
    return cells


@bare_jit
def search_walk(
    istate: IntArray,
    cells: FloatArray,
    cm: FloatArray,
    place: tuple[float, float],
    half_view: FloatArray,
    offset: FloatArray,
) -> bool:
    """Past the cells the camera is over already; whether a cell is left (its offset into ``offset``)."""
    while istate[I_S_INDEX] < istate[I_S_NCELLS]:
        q = istate[I_S_INDEX]
        near = True
        for ax in range(2):
            if not (abs(cm[ax] - (place[ax] + cells[q, ax])) <= half_view[ax] / 2):
                near = False
        if not near:
            break
        istate[I_S_INDEX] += 1
    if istate[I_S_INDEX] >= istate[I_S_NCELLS]:
        istate[I_S_NCELLS], istate[I_S_WAITING] = -1, 0
        return False
    for ax in range(2):
        offset[ax] = cells[istate[I_S_INDEX], ax]
    return True
