"""The compiled closed loop's kernels: one step of the paper's loop, every part in numba.

Each function here is a Python component's arithmetic written again as loops, expression for
expression, so that the compiled loop's log equals the Python loop's bit for bit (the tests compare
every array): the world's measurement and motion (:mod:`vsmpc.world`, the paper's models), the
paper's estimator and the per-axis Kalman filter (:mod:`vsmpc.estimators`), rule (20), round-robin,
greedy and the look-ahead (:mod:`vsmpc.controllers`), the search on a miss, the baselines' full-speed
flight, and the MPC through the ``dp`` backend's own compiled step (``_lean_step``). Where the Python
code calls BLAS or LAPACK (the robots' prediction operator, the Kalman filter's products and solve),
these call the same routines: numba's ``np.dot`` on the same shapes for the prediction operator (a
test holds it to numpy's product bit for bit), and for the Kalman filter's fusion and the search's
table of cells, which run once a sighting or once a search phase, the Python functions themselves in
object mode.

Constants that the Python code computes once (σ² terms, the prediction operator, the permutation
tables of the look-ahead, the search's cell spacing) are computed there and passed in, so they are
the same numbers.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from vsmpc.backends.dp import _lean_step
from vsmpc.compiled import jit, monotonic_ns, point_prediction
from vsmpc.controllers.lookahead import _evaluate, _legs
from vsmpc.controllers.search import square_rings as _square_rings
from vsmpc.estimators.kalman import fuse

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

# estimators, selections, controllers (codes shared with vsmpc.engine)
PAPER, KALMAN = 0, 1
RULE_20, ROUND_ROBIN, GREEDY, LOOKAHEAD = 0, 1, 2, 3
MPC_DP, FULL_SPEED = 0, 1
VIOLATION_FLAG = 1
VIOLATION_TOL = 1e-9

# entries of the integer state
I_K, I_RR, I_LA, I_S_TARGET, I_S_WAITING, I_S_NCELLS, I_S_INDEX, I_S_PHASES, I_S_FOUND, I_S_PLACE, I_FAIL = range(11)
N_ISTATE = 11


# ----------------------------------------------------------------------------------------------- world
@jit
def measure(
    k: int,
    camera: FloatArray,
    robots: FloatArray,
    z: FloatArray,
    sigma_s: float,
    landmark: FloatArray,
    fov_min: FloatArray,
    fov_max: FloatArray,
    values: FloatArray,
    seen: BoolArray,
) -> None:
    """(9)–(12) as the square sensor does: values = relative position + σ_s z, in view on both axes."""
    nt = values.shape[0]
    for j in range(nt):
        for ax in range(2):
            noise = sigma_s * z[k, j, ax]
            if j == 0:
                values[0, ax] = camera[ax] - landmark[ax] + noise
            else:
                values[j, ax] = robots[j - 1, ax] - camera[ax] + noise
        inside = True
        for ax in range(2):
            if not (values[j, ax] >= fov_min[ax]) or not (values[j, ax] <= fov_max[ax]):
                inside = False
        seen[j] = inside


# ----------------------------------------------------------------------------------------------- estimators
@jit
def paper_correct(
    values: FloatArray,
    seen: BoolArray,
    landmark: FloatArray,
    sigma_s2: float,
    cm: FloatArray,
    rm: FloatArray,
    p: FloatArray,
) -> None:
    """(12), (17), landmark first: c_m ← s̄_c + m, r_im ← s̄_i + c_m (the corrected c_m), p_j ← σ_s²."""
    if seen[0]:
        for ax in range(2):
            cm[ax] = values[0, ax] + landmark[ax]
    for i in range(rm.shape[0]):
        if seen[i + 1]:
            for ax in range(2):
                rm[i, ax] = values[i + 1, ax] + cm[ax]
    for j in range(p.size):
        if seen[j]:
            p[j] = sigma_s2


@jit
def kalman_correct(
    values: FloatArray,
    seen: BoolArray,
    landmark: FloatArray,
    r: float,
    mean: FloatArray,
    P: FloatArray,
    eye: FloatArray,
) -> FloatArray:
    """:meth:`vsmpc.estimators.kalman.KalmanEstimator.correct`: the estimator's own
    :func:`~vsmpc.estimators.kalman.fuse`, called in object mode (numpy's BLAS and LAPACK, bit for bit, a
    few µs a sighting). Updates ``mean`` in place and returns the new P."""
    if not seen.any():
        return P
    with numba.objmode(new_mean="float64[:, :]", new_p="float64[:, :]"):
        new_mean, new_p = fuse(mean, P, values, seen, landmark, r, eye)
    mean[:, :] = new_mean
    return new_p


@jit
def kalman_publish(
    P: FloatArray, cm: FloatArray, rm: FloatArray, mean: FloatArray, p: FloatArray, covariance: FloatArray
) -> None:
    """The views of the filter: models, visibility variances (P_00; P_ii + P_00 − 2 P_0i), marginal covariances."""
    n = P.shape[0]
    d = np.empty(n)
    for j in range(n):
        d[j] = P[j, j]
    for j in range(n):
        p[j] = d[j] + d[0] - 2.0 * P[0, j]
    p[0] = d[0]
    for ax in range(2):
        cm[ax] = mean[0, ax]
    for i in range(rm.shape[0]):
        for ax in range(2):
            rm[i, ax] = mean[i + 1, ax]
    for j in range(n):
        covariance[j, 0, 0] = d[j] * 1.0
        covariance[j, 0, 1] = d[j] * 0.0
        covariance[j, 1, 0] = d[j] * 0.0
        covariance[j, 1, 1] = d[j] * 1.0


@jit
def paper_covariance(p: FloatArray, covariance: FloatArray) -> None:
    """p_j · I (the paper's estimator's covariance)."""
    for j in range(p.size):
        covariance[j, 0, 0] = p[j] * 1.0
        covariance[j, 0, 1] = p[j] * 0.0
        covariance[j, 1, 0] = p[j] * 0.0
        covariance[j, 1, 1] = p[j] * 1.0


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


@jit
def viewpoints(views: FloatArray, rm: FloatArray, places: FloatArray) -> None:
    """Every target's viewpoint: m + centre for the landmark, r_jm − centre for robot j (``views`` = landmark
    viewpoint, centre)."""
    for ax in range(2):
        places[0, ax] = views[0, ax]
    for i in range(rm.shape[0]):
        for ax in range(2):
            places[i + 1, ax] = rm[i, ax] - views[1, ax]


@jit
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
) -> tuple[int, bool]:
    """:meth:`vsmpc.controllers.lookahead.LookaheadSelection._choose` (``current`` −1 for none)."""
    deadline = (alpha * p_max - p) / growth
    by = np.argsort(deadline, kind="mergesort")
    if current >= 0:
        keep = np.empty(by.size - 1, dtype=np.int64)
        q = 0
        for b in by:
            if b != current:
                keep[q] = b
                q += 1
        by = keep
    h = min(urgent, by.size)
    count = counts[h]
    orders = np.empty((count, by.size), dtype=np.int64)
    for o in range(count):
        for q in range(h):
            orders[o, q] = by[perms[h, o, q]]
        for q in range(h, by.size):
            orders[o, q] = by[q]
    best_stay, best, feasible = _evaluate(deadline, first, between, orders)
    if current >= 0 and best_stay >= margin:
        return current, True
    return int(orders[best, 0]), feasible


@jit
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
) -> int:
    """:meth:`vsmpc.controllers.lookahead.LookaheadSelection.select` (its target in ``istate[I_LA]``)."""
    current = istate[I_LA]
    if current >= 0 and not seen[current]:
        return current
    viewpoints(views, rm, places)
    first, between = _legs(cm, places, half_view, step_length, settle)
    choice, feasible = lookahead_choose(current, alpha, p, p_max, growth, first, between, perms, counts, urgent, margin)
    if not feasible:
        choice, feasible = lookahead_choose(
            current, 1.0, p, p_max, growth, first, between, perms, counts, urgent, margin
        )
    istate[I_LA] = choice
    return choice


# ----------------------------------------------------------------------------------------------- the search
@jit
def square_rings(rings: int) -> FloatArray:
    """:func:`vsmpc.controllers.search.square_rings` itself (object mode: once a search phase)."""
    with numba.objmode(out="float64[:, :]"):
        out = _square_rings(rings)
    return out


@jit
def _viewpoint(views: FloatArray, rm: FloatArray, target: int, out: FloatArray) -> None:
    for ax in range(2):
        out[ax] = views[0, ax] if target == 0 else rm[target - 1, ax] - views[1, ax]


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
    holds found (0:2) and the last place (2:4); ``cells`` the current table (possibly reallocated)."""
    place = np.empty(2)
    if target != istate[I_S_TARGET] or seen[target]:
        old = istate[I_S_TARGET]
        if learn and old > 0 and seen[old] and istate[I_S_NCELLS] >= 0 and istate[I_S_PLACE] == 1:
            _viewpoint(views, rm, old, place)
            for ax in range(2):
                fstate[ax] = place[ax] - fstate[2 + ax]
            istate[I_S_FOUND] = 1
        istate[I_S_TARGET], istate[I_S_WAITING], istate[I_S_NCELLS] = target, 0, -1
        if seen[target]:
            return False, cells
    _viewpoint(views, rm, target, place)
    fstate[2], fstate[3] = place[0], place[1]
    istate[I_S_PLACE] = 1
    if istate[I_S_NCELLS] < 0:
        on = True
        for ax in range(2):
            if not (abs(cm[ax] - place[ax]) <= half_view[ax]):
                on = False
        istate[I_S_WAITING] = istate[I_S_WAITING] + 1 if on else 0
        if istate[I_S_WAITING] < after:
            return False, cells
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
        return False, cells
    for ax in range(2):
        offset[ax] = cells[istate[I_S_INDEX], ax]
    return True, cells


# ----------------------------------------------------------------------------------------------- the MPC
@jit
def predict_point_robots(
    rm: FloatArray,
    window: FloatArray,
    gains: FloatArray,
    tau: float,
    operator: bool,
    ops: FloatArray,
    powers: FloatArray,
    groups: IntArray,
    out: FloatArray,
) -> None:
    """:class:`vsmpc.models.robot.point.PointPredictor`: the closed-form operator of each gain group (a BLAS
    product, the same shapes as the Python predictor), or the compiled recursion."""
    n, nr = window.shape[0], window.shape[1]
    if not operator:
        point_prediction(rm, window, gains, tau, out)
        return
    n_groups = ops.shape[0]
    if n_groups == 1:
        forced = np.dot(ops[0], window.reshape(n, nr * 2))
        for t in range(n):
            for i in range(nr):
                for ax in range(2):
                    out[t, i, ax] = forced[t, i * 2 + ax] + powers[0, t] * rm[i, ax]
        return
    for g in range(n_groups):
        members = np.nonzero(groups == g)[0]
        size = members.size
        w = np.empty((n, size, 2))
        for t in range(n):
            for q in range(size):
                for ax in range(2):
                    w[t, q, ax] = window[t, members[q], ax]
        forced = np.dot(ops[g], w.reshape(n, size * 2))
        for t in range(n):
            for q in range(size):
                for ax in range(2):
                    out[t, members[q], ax] = powers[g, t] * rm[members[q], ax] + forced[t, q * 2 + ax]


@jit
def full_speed(
    target: int,
    cm: FloatArray,
    rm: FloatArray,
    desired_now: FloatArray,
    landmark: FloatArray,
    gains: FloatArray,
    tau: float,
    u_min: FloatArray,
    u_max: FloatArray,
    u: FloatArray,
) -> None:
    """:class:`vsmpc.controllers.full_speed.FullSpeedController`: full speed at the target's model one step ahead."""
    for ax in range(2):
        if target == 0:
            goal = landmark[ax]
        else:
            i = target - 1
            goal = rm[i, ax] + tau * gains[i] * (desired_now[i, ax] - rm[i, ax])
        u[ax] = min(max((goal - cm[ax]) / tau, u_min[ax]), u_max[ax])


# ----------------------------------------------------------------------------------------------- the loop
@jit
def observe(k: int, s_int: IntArray, world: tuple, est: tuple, const: tuple, log: tuple) -> None:
    """Measure and correct at t_k, predict (19), record the state: :meth:`vsmpc.closed_loop.ClosedLoop._observe`."""
    camera, robots = world
    kind, cm, rm, p, seen, mean, P, covariance, predicted, values = est
    (z, sigma_s, sigma_s2, landmark, fov_min, fov_max, eye, add_n, _thresholds) = const
    (l_camera, l_cm, l_robots, l_rm, l_p, l_seen, l_cov, l_meas, l_sigma) = log
    measure(k, camera, robots, z, sigma_s, landmark, fov_min, fov_max, values, seen)
    if kind == PAPER:
        paper_correct(values, seen, landmark, sigma_s2, cm, rm, p)
        paper_covariance(p, covariance)
        for j in range(p.size):
            predicted[j] = sigma_s2 if seen[j] else p[j] + add_n[j]
    else:
        P[:, :] = kalman_correct(values, seen, landmark, sigma_s2, mean, P, eye)
        kalman_publish(P, cm, rm, mean, p, covariance)
        for j in range(p.size):
            predicted[j] = p[j] + add_n[j]
    l_camera[k], l_cm[k], l_robots[k], l_rm[k] = camera, cm, robots, rm
    l_p[k], l_seen[k], l_cov[k], l_meas[k] = p, seen, covariance, values
    l_sigma[k] = sigma_s
    s_int[I_K] = k


@jit
def run(
    k_end: int,
    override: int,
    velocity: FloatArray,
    s_int: IntArray,
    s_float: FloatArray,
    cells: FloatArray,
    world: tuple,
    est: tuple,
    obs_const: tuple,
    step_const: tuple,
    sel_const: tuple,
    mpc: tuple,
    obs_log: tuple,
    step_log: tuple,
    plan: FloatArray,
) -> tuple[int, FloatArray]:
    """Steps k … k_end − 1 from the state after step k's observation, each observing the next.

    ``override``: −3 none; −2 the velocity ``velocity`` with no target; ≥ 0 that target (with −2 and a
    target: ``velocity`` and ``override`` ≥ 0 are given together as override = target + 1000). Returns
    (the step at which the run needs the Python loop, −1 when none; the search's cells table)."""
    camera, robots = world
    kind, cm, rm, p, seen, mean, P, covariance, predicted, _values = est
    (
        tau,
        steps,
        horizon,
        desired,
        gains,
        n_camera,
        n_robots,
        u_min,
        u_max,
        growth,
        process,
        controller,
        selection,
        search,
        p_max,
    ) = step_const
    (views, half_view, step_length, settle, alpha, margin, urgent, perms, counts, cell, after, reach, learn) = sel_const
    (vec, num, ws, work, pred, operator, ops, powers, groups) = mpc
    (l_time, l_status, l_iter, l_obj, l_viol, l_pred, l_sel, l_u, l_search) = step_log
    landmark = views[2]
    places = np.empty((p.size, 2))
    offset = np.empty(2)
    u = np.empty(2)
    for k in range(s_int[I_K], k_end):
        # act: the controller's target and plan, or the step's override
        target, searching = -1, False
        if override == -2 or override >= 1000:
            target = -1 if override == -2 else override - 1000
            for ax in range(2):
                u[ax] = velocity[ax]
            l_time[k], l_status[k], l_iter[k], l_obj[k], l_viol[k] = 0.0, 0, 0, np.nan, np.nan
        else:
            if override >= 0:
                target = override
            elif selection == RULE_20:
                target = rule_20(predicted, p_max)
            elif selection == ROUND_ROBIN:
                if seen[s_int[I_RR]]:
                    s_int[I_RR] = (s_int[I_RR] + 1) % p.size
                target = s_int[I_RR]
            elif selection == GREEDY:
                target = greedy(p, p_max)
            else:
                target = lookahead(
                    s_int,
                    seen,
                    cm,
                    rm,
                    p,
                    p_max,
                    growth,
                    views,
                    half_view,
                    step_length,
                    settle,
                    alpha,
                    margin,
                    urgent,
                    perms,
                    counts,
                    places,
                )
            start = monotonic_ns()
            if controller == FULL_SPEED:
                full_speed(target, cm, rm, desired[k], landmark, gains, tau, u_min, u_max, u)
                l_time[k] = (monotonic_ns() - start) * 1e-9
                l_status[k], l_iter[k], l_obj[k], l_viol[k] = 0, 0, np.nan, np.nan
            else:
                c0, r0 = cm, rm
                if search:
                    searching, cells = search_offset(
                        s_int,
                        s_float,
                        cells,
                        seen,
                        cm,
                        rm,
                        p,
                        target,
                        views,
                        half_view,
                        cell,
                        after,
                        reach,
                        learn,
                        offset,
                    )
                    if searching:
                        if target == 0:
                            c0 = cm - offset
                        else:
                            r0 = rm.copy()
                            for ax in range(2):
                                r0[target - 1, ax] += offset[ax]
                predict_point_robots(r0, desired[k : k + horizon], gains, tau, operator, ops, powers, groups, pred)
                start = monotonic_ns()
                objective, violation, _ = _lean_step(pred, target, c0, vec, num, ws, work, plan)
                l_time[k] = (monotonic_ns() - start) * 1e-9
                for t in range(plan.shape[0]):
                    for ax in range(2):
                        if not np.isfinite(plan[t, ax]):
                            s_int[I_FAIL] = k
                            return k, cells
                l_status[k] = VIOLATION_FLAG if violation > VIOLATION_TOL else 0
                l_iter[k], l_obj[k], l_viol[k] = 0, objective, violation
                for ax in range(2):
                    u[ax] = plan[0, ax]
        # the camera's actuator (16), the robots' law (8)
        for ax in range(2):
            u[ax] = min(max(u[ax], u_min[ax]), u_max[ax])
        u_robots = s_float[4:].reshape(rm.shape)  # the step's robot inputs, kept for the caller
        for i in range(rm.shape[0]):
            for ax in range(2):
                u_robots[i, ax] = gains[i] * (desired[k, i, ax] - rm[i, ax])
        # the world moves with its noise (1), the estimator its models (3) and uncertainties (18)
        for ax in range(2):
            camera[ax] = camera[ax] + tau * (u[ax] + n_camera[k, ax])
        for i in range(rm.shape[0]):
            for ax in range(2):
                robots[i, ax] = robots[i, ax] + tau * (u_robots[i, ax] + n_robots[k, i, ax])
        if kind == PAPER:
            for ax in range(2):
                cm[ax] = cm[ax] + tau * u[ax]
            for i in range(rm.shape[0]):
                for ax in range(2):
                    rm[i, ax] = rm[i, ax] + tau * u_robots[i, ax]
            for j in range(p.size):
                p[j] = p[j] + growth[j]
        else:
            for ax in range(2):
                mean[0, ax] = mean[0, ax] + tau * u[ax]
            for i in range(rm.shape[0]):
                for ax in range(2):
                    mean[i + 1, ax] = mean[i + 1, ax] + tau * u_robots[i, ax]
            P[:, :] = P + process
            kalman_publish(P, cm, rm, mean, p, covariance)
        l_pred[k], l_sel[k], l_u[k] = predicted, target, u
        l_search[k] = searching
        override = -3
        if k + 1 < steps:
            observe(k + 1, s_int, world, est, obs_const, obs_log)
        else:
            s_int[I_K] = k + 1
    return -1, cells
