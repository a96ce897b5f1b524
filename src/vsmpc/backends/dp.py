"""The default exact backend: the per-axis chain solver (:mod:`vsmpc.backends.chain`) and a lean step.

:meth:`DPBackend.solve` takes the step's :class:`~vsmpc.problem.StepData` as every backend does.
:meth:`DPBackend.solve_step` is the lean step the MPC controller calls instead: from the robots'
predicted models it computes the boxes (21) with tolerances (22), the cost's linear term, the
check of the non-selected boxes, solves both axes and evaluates the plan (J of (14), L1
violation of (21), as :meth:`~vsmpc.problem.MPCProblem.fast_evaluate`) in one compiled call,
with every intermediate in workspaces built once per problem. Its only new array per step is the
plan it returns; it uses no BLAS, so its result does not depend on the machine's thread settings.
Its ``solve_time`` covers that whole call (vector update included), where the other backends'
covers the solve alone.

The chain form needs the paper's problem (:attr:`~vsmpc.problem.MPCProblem.chain`: positions
c_n = c_0 + τ Σ u, fixed boxes); a problem a model adds to is refused with a message that says so.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends.chain import dp_axis, workspace_size
from vsmpc.compiled import NUMBA_ERROR, bare_jit
from vsmpc.errors import InputError
from vsmpc.problem import VIOLATION_TOL, MPCProblem, StepData
from vsmpc.solution import Solution, Status, finish

FloatArray = NDArray[np.float64]


@bare_jit
def _box(
    j: int,
    t: int,
    ax: int,
    pred: FloatArray,
    lm_lo: FloatArray,
    lm_hi: FloatArray,
    fov_min: FloatArray,
    fov_max: FloatArray,
    delta: float,
) -> tuple[float, float]:
    """Bounds of target j's box (21) on c_n (step t, axis ax) with tolerance δ, as MPCProblem.update."""
    if j == 0:
        return lm_lo[ax] - delta, lm_hi[ax] + delta
    r = pred[t, j - 1, ax]
    return (r - fov_max[ax]) - delta, (r - fov_min[ax]) + delta


# rows of the constant vectors and entries of the scalars handed to _lean_step (few arguments:
# numba's dispatcher checks each one on every call)
_LANDMARK, _LM_LO, _LM_HI, _FOV_MIN, _FOV_MAX, _U_MIN, _U_MAX = range(7)
_DELTA_MINUS, _DELTA_PLUS, _H, _W, _TAU, _LM_SQ = range(6)


@bare_jit
def sum_squares(pred: FloatArray) -> float:
    """Σ |r_im(t_n)|² over the horizon and the robots, summed step by step, robot by robot, axis by axis."""
    total = 0.0
    for t in range(pred.shape[0]):
        for i in range(pred.shape[1]):
            for ax in range(2):
                total += pred[t, i, ax] * pred[t, i, ax]
    return total


@bare_jit
def _lean_step(
    pred: FloatArray,
    selected: int,
    c0: FloatArray,
    vec: FloatArray,
    num: FloatArray,
    ws: FloatArray,
    work: FloatArray,
    u: FloatArray,
) -> tuple[float, float, float]:
    """One MPC step from the predicted models ``pred`` (N, N_r, 2) into the plan ``u`` (N, 2).

    ``vec`` (7, 2): m, m + s_min, m + s_max, s_min, s_max, u⁻, u⁺; ``num`` (6,): δ⁻, δ⁺, h, W, τ,
    N |m|². Workspaces: ``ws`` (6, 2, N) holds per axis f, lo, hi, lo', hi' and c; ``work`` is the
    chain solver's. Returns (J, L1 violation of (21), largest violation of (16) before clipping).
    """
    landmark, lm_lo, lm_hi, fov_min, fov_max = vec[_LANDMARK], vec[_LM_LO], vec[_LM_HI], vec[_FOV_MIN], vec[_FOV_MAX]
    u_min, u_max = vec[_U_MIN], vec[_U_MAX]
    delta_minus, delta_plus, tau = num[_DELTA_MINUS], num[_DELTA_PLUS], num[_TAU]
    f, lo, hi, olo, ohi = ws[0], ws[1], ws[2], ws[3], ws[4]
    n, nr = pred.shape[0], pred.shape[1]
    nt = nr + 1
    active_x, active_y = False, False
    pred_sq = sum_squares(pred)
    for ax in range(2):
        for t in range(n):
            total = 0.0
            for i in range(nr):
                total += pred[t, i, ax]
            f[ax, t] = -2.0 * (total + landmark[ax])
            lo[ax, t], hi[ax, t] = _box(selected, t, ax, pred, lm_lo, lm_hi, fov_min, fov_max, delta_minus)
            o_lo, o_hi = -np.inf, np.inf
            for j in range(nt):
                if j != selected:
                    b_lo, b_hi = _box(j, t, ax, pred, lm_lo, lm_hi, fov_min, fov_max, delta_plus)
                    o_lo = max(o_lo, b_lo)
                    o_hi = min(o_hi, b_hi)
            olo[ax, t], ohi[ax, t] = o_lo, o_hi
            if cuts(o_lo, o_hi, c0[ax], tau, t, u_min[ax], u_max[ax]):
                active_x, active_y = active_x or ax == 0, active_y or ax == 1
    return _lean_solve(pred, selected, c0, vec, num, ws, work, u, active_x, active_y, pred_sq)


@bare_jit
def cuts(o_lo: float, o_hi: float, c0: float, tau: float, t: int, u_min: float, u_max: float) -> bool:
    """Whether the non-selected boxes' intersection [o_lo, o_hi] at step t cuts the camera's reachable set from
    c0 on this axis (else it does not matter there)."""
    return o_lo > c0 + tau * (t + 1.0) * u_min or o_hi < c0 + tau * (t + 1.0) * u_max


@bare_jit
def _lean_solve(
    pred: FloatArray,
    selected: int,
    c0: FloatArray,
    vec: FloatArray,
    num: FloatArray,
    ws: FloatArray,
    work: FloatArray,
    u: FloatArray,
    active_x: bool,
    active_y: bool,
    pred_sq: float,
) -> tuple[float, float, float]:
    """The second half of :func:`_lean_step`: from the linear terms and boxes in ``ws`` (and whether the δ⁺ boxes
    of the x and the y axis are active), the chain DP per axis, the plan ``u`` and its (J, violation, bound);
    ``pred_sq`` is Σ |r_im(t_n)|² over the horizon (the objective's constant)."""
    lm_lo, lm_hi, fov_min, fov_max = vec[_LM_LO], vec[_LM_HI], vec[_FOV_MIN], vec[_FOV_MAX]
    u_min, u_max = vec[_U_MIN], vec[_U_MAX]
    delta_plus, h, w = num[_DELTA_PLUS], num[_H], num[_W]
    tau, lm_sq = num[_TAU], num[_LM_SQ]
    f, lo, hi, olo, ohi, c = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    n, nt = pred.shape[0], pred.shape[1] + 1
    for ax in range(2):
        dp_axis(
            h,
            f[ax],
            w,
            lo[ax],
            hi[ax],
            olo[ax],
            ohi[ax],
            active_x if ax == 0 else active_y,
            c0[ax],
            tau * u_min[ax],
            tau * u_max[ax],
            work,
            c[ax],
        )
    bound = 0.0
    for ax in range(2):
        prev = c0[ax]
        for t in range(n):
            v = (c[ax, t] - prev) / tau
            prev = c[ax, t]
            bound = max(bound, u_min[ax] - v, v - u_max[ax])
            u[t, ax] = min(max(v, u_min[ax]), u_max[ax])
    # evaluate the applied plan on the positions it gives, c_n = c_0 + τ Σ_{l≤n} u_l (4)
    objective = lm_sq + pred_sq
    violation = 0.0
    for ax in range(2):
        active = active_x if ax == 0 else active_y
        cum = 0.0
        for t in range(n):
            cum += u[t, ax]
            x = c0[ax] + tau * cum
            objective += 0.5 * h * x * x + f[ax, t] * x
            violation += max(lo[ax, t] - x, 0.0) + max(x - hi[ax, t], 0.0)
            # x inside the δ⁺ intersection [lo', hi'] (the maximum and minimum of the same bounds) is inside every
            # non-selected box: each of their terms is a zero (±0.0), which leaves a sum ≥ +0.0 as it is, so the
            # loop is skipped (the same sum bit for bit)
            if active and not (olo[ax, t] <= x <= ohi[ax, t]):
                for j in range(nt):
                    if j != selected:
                        b_lo, b_hi = _box(j, t, ax, pred, lm_lo, lm_hi, fov_min, fov_max, delta_plus)
                        violation += max(b_lo - x, 0.0) + max(x - b_hi, 0.0)
    return objective, violation, bound


class DPBackend:
    """Exact backend: the chain dynamic programme per axis. ``warm`` is unused (no iterations)."""

    name = "dp"
    exact = True

    def __init__(self, problem: MPCProblem) -> None:
        if NUMBA_ERROR is not None:
            raise ImportError(
                f"the dp backend needs numba, which could not be imported (pip install numba): {NUMBA_ERROR}"
            ) from NUMBA_ERROR
        if not problem.chain:
            from vsmpc.models import chain_refusal

            what = chain_refusal(problem.scenario) or f"the {problem.camera.name} camera"
            raise InputError("solver", "dp", f"solves the paper's per-axis chain only, not {what}: use solver 'qp'")
        self.problem = p = problem
        n = p.horizon
        self._work = np.empty(workspace_size(n))
        self._axes = np.empty((6, 2, n))  # per axis: f, lo, hi, olo, ohi, c
        self._vec = np.array(
            [p.landmark, p.landmark + p.fov_min, p.landmark + p.fov_max, p.fov_min, p.fov_max, p.u_min, p.u_max],
            dtype=np.float64,
        )
        self._num = np.array(
            [p.delta_minus, p.delta_plus, p.hessian, p.weight, p.tau, n * float(np.dot(p.landmark, p.landmark))],
            dtype=np.float64,
        )

    def reset(self) -> None:
        """Nothing is kept between calls."""

    def prepare(self) -> None:
        """Load (or compile) the compiled lean step now, so that no step's ``solve_time`` includes it."""
        n = self.problem.horizon
        self.solve_step(np.zeros(2), np.zeros((n, self.problem.n_targets - 1, 2)), 0)

    def solve(self, data: StepData, warm: FloatArray | None = None) -> Solution:
        p = self.problem
        start = time.perf_counter()
        sel_lo, sel_hi = data.lower[data.selected], data.upper[data.selected]
        c = self._axes[5]
        for axis in (0, 1):
            col = self._axes[:5, axis]
            col[0], col[1], col[2] = data.linear[:, axis], sel_lo[:, axis], sel_hi[:, axis]
            col[3], col[4] = data.others_lower[:, axis], data.others_upper[:, axis]
            dp_axis(
                p.hessian,
                col[0],
                p.weight,
                col[1],
                col[2],
                col[3],
                col[4],
                bool(data.others_active[axis]),
                float(data.camera_model[axis]),
                p.tau * float(p.u_min[axis]),
                p.tau * float(p.u_max[axis]),
                self._work,
                c[axis],
            )
        elapsed = time.perf_counter() - start
        u = np.diff(c.T, axis=0, prepend=data.camera_model[None]) / p.tau
        return finish(p, data, u, solve_time=elapsed, status=int(Status.OK), iterations=0, backend=self.name)

    def solve_step(self, camera_model: FloatArray, robots_pred: FloatArray, selected: int) -> Solution:
        """The lean step: the plan for ``selected`` from c_m(t_k) (2,) and the predicted robot models
        r_im(t_{k+1..k+N}) (N, N_r, 2), equal to ``solve(problem.update(...))`` up to rounding."""
        start = time.perf_counter()
        u = np.empty((self.problem.horizon, 2))
        objective, violation, bound = _lean_step(
            robots_pred, selected, camera_model, self._vec, self._num, self._axes, self._work, u
        )
        elapsed = time.perf_counter() - start
        status = Status.VIOLATION if violation > VIOLATION_TOL else Status.OK
        return Solution(u, objective, violation, bound, elapsed, int(status), 0, self.name)
