"""The compiled fleet loop's kernels (:mod:`vsmpc.fleet.engine` drives them): one run's steps over arrays.

The single camera's kernels (:mod:`vsmpc.engine`) are called per camera: the look-ahead and the search
(:mod:`vsmpc.engine.policies`) on each camera's share or view, the robots' prediction, and each camera's MPC
through the ``dp`` backend's compiled step, whose parts that depend on the robots alone are computed once a step
for every camera (:func:`_shared_parts`). The fleet's own parts (the measurement of every camera, the paper's
estimator camera by camera, the assignments ``paper``, ``greedy``, ``round-robin`` and ``lookahead``, the landmark
each camera flies to, the motion) are written again as loops, expression for expression, so that the log is the
Python loop's bit for bit. The kernels that allocate nothing run without numba's reference counts
(:func:`vsmpc.compiled.bare_jit`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends.dp import (
    _DELTA_MINUS,
    _DELTA_PLUS,
    _FOV_MAX,
    _FOV_MIN,
    _LANDMARK,
    _LM_HI,
    _LM_LO,
    _TAU,
    _U_MAX,
    _U_MIN,
    _box,
    _lean_solve,
    _lean_step,
    cuts,
)
from vsmpc.compiled import bare_jit, jit, monotonic_ns
from vsmpc.engine.policies import lookahead, lookahead_workspace, search_offset
from vsmpc.engine.prediction import forced_prediction, predict_point_robots, start_prediction
from vsmpc.engine.state import I_S_NCELLS, I_S_PHASES, VIOLATION_FLAG, VIOLATION_TOL

FloatArray = NDArray[np.float64]

PAPER_A, GREEDY_A, ROUND_ROBIN_A, LOOKAHEAD_A = 0, 1, 2, 3
"""The assignments' codes in the kernels."""


@jit
def forced_windows(desired: FloatArray, ops: FloatArray, groups: Any, table: FloatArray) -> None:
    """The forced part of the robots' prediction (:func:`~vsmpc.engine.prediction.forced_prediction`) of the desired
    window at every step k into ``table[k]``."""
    for k in range(table.shape[0]):
        forced_prediction(desired[k : k + table.shape[1]], ops, groups, table[k])


@bare_jit
def _nearest(vp: FloatArray, x: FloatArray) -> int:
    """The landmark whose viewpoint ``vp`` (N_l, 2) is nearest to ``x`` in the ∞-norm, the lowest on a tie."""
    best, best_d = 0, np.inf
    for lm in range(vp.shape[0]):
        d = max(abs(vp[lm, 0] - x[0]), abs(vp[lm, 1] - x[1]))
        if d < best_d:
            best, best_d = lm, d
    return best


@bare_jit
def _measure(out: FloatArray, x: FloatArray, y: FloatArray, sigma: float, z: FloatArray, lo: Any, hi: Any) -> bool:
    """s̄ = (x − y) + σ z into ``out`` (2,), and whether it is in the field of view [lo, hi] (12)."""
    inside = True
    for ax in range(2):
        out[ax] = (x[ax] - y[ax]) + sigma * z[ax]
        if not (out[ax] >= lo[ax]) or not (out[ax] <= hi[ax]):
            inside = False
    return inside


@bare_jit
def _views(
    p_cam: Any, p_rob: Any, seen_c: Any, seen_r: Any, horizon: int, growth: Any, unc: Any, pred: Any, seen: Any
) -> None:
    """Each camera's view (:meth:`~vsmpc.fleet.estimation.FleetPaperEstimator.views`, ``seen_views``) and its
    prediction (19), (N_c, N_r+1)."""
    for c in range(unc.shape[0]):
        unc[c, 0] = p_cam[c]
        seen[c, 0] = seen_c[c]
        for i in range(p_rob.size):
            unc[c, i + 1] = p_rob[i]
            seen[c, i + 1] = seen_r[i]
        for j in range(unc.shape[1]):
            pred[c, j] = unc[c, j] if seen[c, j] else unc[c, j] + horizon * growth[c, j]


@bare_jit
def _observe(k: int, state: tuple, noise: tuple, consts: tuple, log: tuple, unc: Any, pred: Any, seen: Any) -> None:
    """The world's measurement of every camera (:meth:`~vsmpc.models.sensor.square.SquareCamera.measure_fleet`),
    the paper's estimator's correction camera by camera (:meth:`~vsmpc.fleet.estimation.FleetPaperEstimator.correct`),
    each camera's view and its prediction (19), and the step's log."""
    cams, robots, cm, rm, p_cam, p_rob, seen_c, seen_r, _, _, _ = state
    _, _, z_lm, z_rob = noise
    _, horizon, _, _, _, _, sigma, lo, hi, landmarks, _, _, growth, _, _ = consts
    l_cam, l_cm, _, l_rob, l_rm, l_unc, l_views, l_pred, l_cov, _, _, l_sl, l_sr, l_ml, l_mr, l_ms = log[:16]
    nc, nr, nl = cams.shape[0], robots.shape[0], landmarks.shape[0]
    lms = l_ml[k]
    rob = l_mr[k]
    sl = l_sl[k]
    sr = l_sr[k]
    for c in range(nc):
        for lm in range(nl):
            sl[c, lm] = _measure(lms[c, lm], cams[c], landmarks[lm], sigma[c], z_lm[k, c, lm], lo[c], hi[c])
        for i in range(nr):
            sr[c, i] = _measure(rob[c, i], robots[i], cams[c], sigma[c], z_rob[k, c, i], lo[c], hi[c])
    # the correction: a camera by the first landmark it sees; a robot through the seeing camera of least p
    for c in range(nc):
        seen_c[c] = False
        for lm in range(nl):
            if sl[c, lm]:
                seen_c[c] = True
                for ax in range(2):
                    cm[c, ax] = lms[c, lm, ax] + landmarks[lm, ax]
                break
    for c in range(nc):
        if seen_c[c]:
            p_cam[c] = sigma[c] ** 2
    for i in range(nr):
        seen_r[i] = False
        who, best = 0, np.inf
        for c in range(nc):
            if sr[c, i]:
                seen_r[i] = True
                if p_cam[c] < best:
                    who, best = c, p_cam[c]
        if seen_r[i]:
            for ax in range(2):
                rm[i, ax] = rob[who, i, ax] + cm[who, ax]
            p_rob[i] = sigma[who] ** 2
    # each camera's view, its prediction (19) and the log
    _views(p_cam, p_rob, seen_c, seen_r, horizon, growth, unc, pred, seen)
    for ax in range(2):  # element by element: a copy of a whole row would allocate (the kernel is bare)
        for c in range(nc):
            l_cam[k, c, ax], l_cm[k, c, ax] = cams[c, ax], cm[c, ax]
        for i in range(nr):
            l_rob[k, i, ax], l_rm[k, i, ax] = robots[i, ax], rm[i, ax]
    for c in range(nc):
        l_unc[k, c] = p_cam[c]
        l_ms[k, c] = sigma[c]
    for i in range(nr):
        l_unc[k, nc + i] = p_rob[i]
    for s in range(nc + nr):
        pv = l_unc[k, s]
        l_cov[k, s, 0, 0], l_cov[k, s, 0, 1], l_cov[k, s, 1, 0], l_cov[k, s, 1, 1] = pv, pv * 0.0, pv * 0.0, pv
    for c in range(nc):
        for j in range(unc.shape[1]):
            l_views[k, c, j], l_pred[k, c, j] = unc[c, j], pred[c, j]


@bare_jit
def _shared_parts(pred: Any, vec: Any, num: Any, totals: Any, ext: Any, idx: Any) -> bool:
    """What :func:`~vsmpc.backends.dp._lean_step` computes from the robots' predictions alone, once for every
    camera that shares them: Σ_i r_im per axis and step (``totals``, (2, N)); the robots' δ⁺ boxes' largest and
    second largest lower bound, smallest and second smallest upper bound (``ext``, (2, N, 4)), with the robot of
    the largest lower and of the smallest upper bound (``idx``, (2, N, 2), the first on a tie), with the field of
    view and δ⁺ of ``vec`` and ``num`` (a camera's, as ``_lean_step`` takes them); returns whether every sum is
    finite (else a camera takes ``_lean_step`` itself).

    Each step's sum and extremes take the robots in ``_lean_step``'s order (the same additions and comparisons,
    so the same numbers); the steps are the inner loop, so that the steps' sums, each a chain of additions,
    proceed side by side. Σ |r_im|², the objective's constant, is left out: the fleet logs no objective."""
    lm_lo, lm_hi, fov_min, fov_max, delta_plus = (
        vec[_LM_LO],
        vec[_LM_HI],
        vec[_FOV_MIN],
        vec[_FOV_MAX],
        num[_DELTA_PLUS],
    )
    n, nr = pred.shape[0], pred.shape[1]
    for ax in range(2):
        for t in range(n):
            totals[ax, t] = 0.0
            ext[ax, t, 0], ext[ax, t, 1], ext[ax, t, 2], ext[ax, t, 3] = -np.inf, -np.inf, np.inf, np.inf
            idx[ax, t, 0], idx[ax, t, 1] = -1, -1
        for i in range(nr):
            for t in range(n):
                totals[ax, t] += pred[t, i, ax]
                b_lo, b_hi = _box(i + 1, t, ax, pred, lm_lo, lm_hi, fov_min, fov_max, delta_plus)
                if b_lo > ext[ax, t, 0]:
                    ext[ax, t, 1], ext[ax, t, 0], idx[ax, t, 0] = ext[ax, t, 0], b_lo, i
                elif b_lo > ext[ax, t, 1]:
                    ext[ax, t, 1] = b_lo
                if b_hi < ext[ax, t, 2]:
                    ext[ax, t, 3], ext[ax, t, 2], idx[ax, t, 1] = ext[ax, t, 2], b_hi, i
                elif b_hi < ext[ax, t, 3]:
                    ext[ax, t, 3] = b_hi
    finite = True
    for ax in range(2):
        for t in range(n):
            if not np.isfinite(totals[ax, t]):
                finite = False
    return finite


@bare_jit
def _shared_lean_step(
    pred: Any,
    selected: int,
    c0: Any,
    vec: Any,
    num: Any,
    ws: Any,
    work: Any,
    u: Any,
    totals: Any,
    ext: Any,
    idx: Any,
) -> float:
    """:func:`~vsmpc.backends.dp._lean_step` from :func:`_shared_parts`: the same linear terms and boxes (the δ⁺
    intersection over the targets but ``selected``: the landmark's box unless it is selected, and the robots'
    extremes without the selected robot, the same maximum and minimum), then the same chain DP into ``u``;
    returns the plan's L1 violation of (21) (its objective is not computed whole: the fleet logs none)."""
    landmark, lm_lo, lm_hi, fov_min, fov_max = vec[_LANDMARK], vec[_LM_LO], vec[_LM_HI], vec[_FOV_MIN], vec[_FOV_MAX]
    u_min, u_max = vec[_U_MIN], vec[_U_MAX]
    delta_minus, delta_plus, tau = num[_DELTA_MINUS], num[_DELTA_PLUS], num[_TAU]
    f, lo, hi, olo, ohi = ws[0], ws[1], ws[2], ws[3], ws[4]
    active_x, active_y = False, False
    for ax in range(2):
        for t in range(pred.shape[0]):
            f[ax, t] = -2.0 * (totals[ax, t] + landmark[ax])
            lo[ax, t], hi[ax, t] = _box(selected, t, ax, pred, lm_lo, lm_hi, fov_min, fov_max, delta_minus)
            o_lo, o_hi = -np.inf, np.inf
            if selected != 0:  # the landmark's δ⁺ box
                b_lo, b_hi = _box(0, t, ax, pred, lm_lo, lm_hi, fov_min, fov_max, delta_plus)
                o_lo = max(o_lo, b_lo)
                o_hi = min(o_hi, b_hi)
            o_lo = max(o_lo, ext[ax, t, 1] if selected - 1 == idx[ax, t, 0] else ext[ax, t, 0])
            o_hi = min(o_hi, ext[ax, t, 3] if selected - 1 == idx[ax, t, 1] else ext[ax, t, 2])
            olo[ax, t], ohi[ax, t] = o_lo, o_hi
            if cuts(o_lo, o_hi, c0[ax], tau, t, u_min[ax], u_max[ax]):
                active_x, active_y = active_x or ax == 0, active_y or ax == 1
    return _lean_solve(pred, selected, c0, vec, num, ws, work, u, active_x, active_y, 0.0)[1]


@jit
def _in_turn(code: int, unc: Any, pred: Any, thr: Any, chosen: Any) -> None:
    """:func:`vsmpc.fleet.assignment.in_turn` with rule (20) (``paper``) or the greedy rule."""
    nc, nt = unc.shape[0], unc.shape[1]
    taken = np.zeros(nt, dtype=np.bool_)
    for c in range(nc):
        j = 0
        if code == PAPER_A:
            best = -np.inf
            for q in range(nt):
                e = pred[c, q] - thr[c, q] if (q == 0 or not taken[q]) else -np.inf
                if e > best or q == 0:
                    j, best = q, e
            if not best >= 0:
                low = np.inf
                for q in range(nt):
                    v = pred[c, q] if (q == 0 or not taken[q]) else np.inf
                    if v < low or q == 0:
                        j, low = q, v
        else:
            best = -np.inf
            for q in range(nt):
                v = unc[c, q] / thr[c, q] if (q == 0 or not taken[q]) else -np.inf
                if v > best or q == 0:
                    j, best = q, v
        if j > 0:
            taken[j] = True
        chosen[c] = j


@jit
def _predict(
    k: int,
    rm: FloatArray,
    forced: FloatArray,
    desired: FloatArray,
    gains: FloatArray,
    tau: float,
    operator: bool,
    ops: FloatArray,
    powers: FloatArray,
    groups: Any,
    out: FloatArray,
) -> None:
    """The robots' predictions over the horizon from step k and their models ``rm`` into ``out``: from the kept
    forced part of step k (:func:`forced_windows`) where the loop keeps them, else computed whole."""
    if forced.shape[0]:
        start_prediction(rm, forced[k], powers, groups, out)
    else:
        predict_point_robots(rm, desired[k : k + out.shape[0]], gains, tau, operator, ops, powers, groups, out)


@jit
def run_steps(
    k0: int,
    k_end: int,
    k_steps: int,
    code: int,
    search_on: bool,
    istate: Any,
    fstate: Any,
    cells: Any,
    state: tuple,
    noise: tuple,
    consts: tuple,
    select: tuple,
    mpc: tuple,
    forced: FloatArray,
    log: tuple,
) -> int:
    """Steps k0 … k_end − 1 from the state after step k0's observation, each observing the next; returns the step
    whose plan was not finite (−1: none)."""
    cams, robots, cm, rm, p_cam, p_rob, seen_c, seen_r, landmark, targets, rr = state
    n_cam, n_rob, _, _ = noise
    tau, horizon, desired, gains, u_min, u_max, _, _, _, _, vp, thr, growth, g_cam, g_rob = consts
    (views, half, step_length, s_half, cell, after, reach, learn, share, share_n,
     margin, cell_steps, settle, alpha, urgent, perms, counts) = select  # fmt: skip
    vec, num, ws, work, operator, ops, powers, groups, same_boxes = mpc
    l_u, l_assigned, l_landmark = log[2], log[9], log[10]
    l_time, l_status, l_viol, l_search = log[16], log[17], log[18], log[19]
    nc, nr = cams.shape[0], robots.shape[0]
    nt = nr + 1
    unc = np.empty((nc, nt))
    pred = np.empty((nc, nt))
    seen = np.empty((nc, nt), dtype=np.bool_)
    _views(p_cam, p_rob, seen_c, seen_r, horizon, growth, unc, pred, seen)  # step k0's (logged already)
    ahead = np.empty(nc, dtype=np.int64)
    chosen = np.empty(nc, dtype=np.int64)
    size = share.shape[1]
    sh_seen = np.empty((nc, size), dtype=np.bool_)  # each camera's share of its view (the look-ahead's)
    sh_p = np.empty((nc, size))
    sh_thr = np.empty((nc, size))
    sh_g = np.empty((nc, size))
    sh_rm = np.empty((nc, max(size - 1, 1), 2))
    local = np.zeros(nc, dtype=np.int64)  # the look-ahead's target in the share
    places = np.empty((size, 2))
    la_vec, la_mat, la_work, la_orders = lookahead_workspace(size, perms)
    offsets = np.zeros((nc, 2))
    searching = np.zeros(nc, dtype=np.bool_)
    shared = np.empty((horizon, nr, 2))
    own = np.empty((horizon, nr, 2))
    r0 = np.empty((nr, 2))
    plan = np.empty((horizon, 2))
    means = np.empty((nc, 2))
    u_r = np.empty((nr, 2))
    offset = np.empty(2)
    no_cells = np.zeros((1, 2))
    totals = np.empty((2, horizon))
    ext = np.empty((2, horizon, 4))
    idx = np.empty((2, horizon, 2), dtype=np.int64)
    finite = False
    for k in range(k0, k_end):
        for c in range(nc):
            if targets[c] == 0 and not seen[c, 0]:
                ahead[c] = landmark[c]
            else:
                ahead[c] = _nearest(vp[c], cm[c])
        # the assignment
        if code == PAPER_A or code == GREEDY_A:
            _in_turn(code, unc, pred, thr, chosen)
        elif code == ROUND_ROBIN_A:
            for c in range(nc):
                if seen[c, share[c, rr[c]]]:
                    rr[c] = (rr[c] + 1) % share_n[c]
                chosen[c] = share[c, rr[c]]
        else:
            for c in range(nc):
                m = share_n[c]
                for q in range(m):
                    t = share[c, q]
                    sh_seen[c, q], sh_p[c, q], sh_thr[c, q], sh_g[c, q] = seen[c, t], unc[c, t], thr[c, t], growth[c, t]
                    if q > 0:
                        for ax in range(2):
                            sh_rm[c, q - 1, ax] = rm[t - 1, ax]
                local[c] = lookahead(
                    istate[c], sh_seen[c, :m], cm[c], sh_rm[c, : m - 1], sh_p[c, :m], sh_thr[c, :m], sh_g[c, :m],
                    views[c, ahead[c]], half[c], step_length[c], settle, alpha, margin[c], urgent, perms, counts,
                    places[:m], search_on, cell_steps[c], la_vec, la_mat, la_work, la_orders,
                )  # fmt: skip
                chosen[c] = share[c, local[c]]
        for c in range(nc):
            if chosen[c] == 0:
                landmark[c] = ahead[c]
            targets[c] = chosen[c]
        # the searches
        for c in range(nc):
            searching[c] = False
            if not search_on:
                continue
            if code == LOOKAHEAD_A:  # on the share the look-ahead saw (nothing changed since)
                m = share_n[c]
                t_seen, t_rm, t_p, t = sh_seen[c, :m], sh_rm[c, : m - 1], sh_p[c, :m], local[c]
            else:
                t_seen, t_rm, t_p, t = seen[c], rm, unc[c], chosen[c]
            # the list's table is read only during a phase and written only when one starts (a new table)
            table = cells[c] if istate[c, I_S_NCELLS] >= 0 else no_cells
            phases = istate[c, I_S_PHASES]
            found, table = search_offset(
                istate[c], fstate[c], table, t_seen, cm[c], t_rm, t_p, t, views[c, landmark[c]], s_half[c], cell[c],
                after, reach, learn, offset,
            )  # fmt: skip
            if istate[c, I_S_PHASES] != phases:
                cells[c] = table
            searching[c] = found
            if found:
                offsets[c, 0], offsets[c, 1] = offset[0], offset[1]
        # each camera's MPC
        have_shared = False
        for c in range(nc):
            j = chosen[c]
            lm = landmark[c]
            c0 = cm[c]
            if searching[c] and j == 0:
                c0 = cm[c] - offsets[c]
            if not searching[c] or j == 0:
                if not have_shared:
                    _predict(k, rm, forced, desired, gains, tau, operator, ops, powers, groups, shared)
                    finite = _shared_parts(shared, vec[0, 0], num[0, 0], totals, ext, idx)
                    have_shared = True
                robots_pred = shared
            else:
                for i in range(nr):
                    for ax in range(2):
                        r0[i, ax] = rm[i, ax]
                for ax in range(2):
                    r0[j - 1, ax] += offsets[c, ax]
                _predict(k, r0, forced, desired, gains, tau, operator, ops, powers, groups, own)
                robots_pred = own
            start = monotonic_ns()
            if robots_pred is shared and same_boxes[c, lm] and finite:  # the shared parts hold
                violation = _shared_lean_step(shared, j, c0, vec[c, lm], num[c, lm], ws, work, plan, totals, ext, idx)
            else:
                _, violation, _ = _lean_step(robots_pred, j, c0, vec[c, lm], num[c, lm], ws, work, plan)
            l_time[k, c] = (monotonic_ns() - start) * 1e-9
            for t in range(horizon):
                for ax in range(2):
                    if not np.isfinite(plan[t, ax]):
                        return k
            l_status[k, c] = VIOLATION_FLAG if violation > VIOLATION_TOL else 0
            l_viol[k, c] = violation
            for ax in range(2):
                means[c, ax] = min(max(plan[0, ax], u_min[c, ax]), u_max[c, ax])
        # the robots' law (8), the world (1), the estimator (3), (18)
        for i in range(nr):
            for ax in range(2):
                u_r[i, ax] = gains[i] * (desired[k, i, ax] - rm[i, ax])
        for c in range(nc):
            for ax in range(2):
                applied = min(max(means[c, ax], u_min[c, ax]), u_max[c, ax])
                cams[c, ax] = cams[c, ax] + tau * (applied + n_cam[k, c, ax])
        for i in range(nr):
            for ax in range(2):
                robots[i, ax] = robots[i, ax] + tau * (u_r[i, ax] + n_rob[k, i, ax])
        for c in range(nc):
            for ax in range(2):
                cm[c, ax] = cm[c, ax] + tau * means[c, ax]
            p_cam[c] = p_cam[c] + g_cam[c]
        for i in range(nr):
            for ax in range(2):
                rm[i, ax] = rm[i, ax] + tau * u_r[i, ax]
            p_rob[i] = p_rob[i] + g_rob[i]
        for c in range(nc):
            l_assigned[k, c], l_landmark[k, c], l_search[k, c] = chosen[c], landmark[c], searching[c]
            l_u[k, c, 0], l_u[k, c, 1] = means[c, 0], means[c, 1]
        if k + 1 < k_steps:
            _observe(k + 1, state, noise, consts, log, unc, pred, seen)
    return -1
