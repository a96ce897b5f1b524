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

import numpy as np

from vsmpc.backends.dp import _lean_step
from vsmpc.compiled import jit, monotonic_ns
from vsmpc.engine.observation import kalman_publish, observe
from vsmpc.engine.policies import greedy, lookahead, lookahead_workspace, rule_20, search_offset
from vsmpc.engine.prediction import predict_point_robots
from vsmpc.engine.state import (
    FULL_SPEED,
    GREEDY,
    I_FAIL,
    I_K,
    I_RR,
    PAPER,
    ROUND_ROBIN,
    RULE_20,
    VIOLATION_FLAG,
    VIOLATION_TOL,
    FloatArray,
    IntArray,
)


# ----------------------------------------------------------------------------------------------- the MPC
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
    (
        views,
        half_view,
        step_length,
        settle,
        alpha,
        margin,
        urgent,
        perms,
        counts,
        cell,
        after,
        reach,
        learn,
        cell_steps,
    ) = sel_const
    (vec, num, ws, work, pred, operator, ops, powers, groups) = mpc
    (l_time, l_status, l_iter, l_obj, l_viol, l_pred, l_sel, l_u, l_search) = step_log
    landmark = views[2]
    places = np.empty((p.size, 2))
    la_vec, la_mat, la_work, la_orders = lookahead_workspace(p.size, perms)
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
                    search,
                    cell_steps,
                    la_vec,
                    la_mat,
                    la_work,
                    la_orders,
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
