"""The exact backend: the MPC as a convex QP per axis, solved by DAQP with a reused workspace.

Formulation (docs/interpretation.md §7). Per axis the variables are the camera's
predicted positions c_1 … c_N and one slack s_n ≥ 0 per horizon step for the selected target's
box (21), which is softened by an exact L1 penalty W Σ s_n::

    min  ½ (2(N_r+1)) Σ c_n² + Σ f_n c_n + W Σ s_n
    s.t. τ u⁻ ≤ c_n − c_{n−1} ≤ τ u⁺  (c_0 = c_m(t_k))           (16)
         c_n + s_n ≥ lower_n,  c_n − s_n ≤ upper_n,  s_n ≥ 0       (21), selected target

With W above every box multiplier, the soft problem has the hard problem's solution whenever the
hard one is feasible, and otherwise minimises the total violation first (W from
:func:`vsmpc.problem.penalty_weight`). The boxes of the non-selected targets (δ⁺, 2.08 m wide in
the paper) are dropped exactly: the QP is first solved without them; if the plan satisfies them
(always so when they cannot cut the camera's reachable set, and on every step of the paper's
scenario in our runs) it is the optimum of the full problem too, since adding satisfied
constraints to a relaxation keeps its optimum. Otherwise the axis is solved again with their
intersection as a second softened box (slack t_n, same W): an exact penalty too, whose violation
measure is the worst of those boxes per step.

Why DAQP. We measured, on this problem at N = 22 (2 robots, zero-width selected box, 2-core
machine): DAQP's ``daqp.solve`` 155 µs per axis with setup, DAQP's reusable ``daqp.Model``
15 µs per axis warm-started from the previous active set, Clarabel 400 µs, all three at the same
optimum (``|Δx|`` ≤ 3e-12). Active-set is exact (no tolerance-limited iterate), and DAQP keeps the
factorisation and active set between calls, which an MPC whose data move a little each step
rewards. The slacks make H singular; DAQP's proximal mode (``eps_prox = -1``, automatic) solves
such QPs exactly. Tests cross-check the solutions against Clarabel.
"""

from __future__ import annotations

import time
from typing import Protocol

import daqp
import numpy as np
from numpy.typing import NDArray

from vsmpc.problem import MPCProblem, StepData
from vsmpc.solution import Solution, Status, finish

FloatArray = NDArray[np.float64]
INF = np.inf
BOX_TOL = 1e-9
"""[m]: a relaxed plan within this of the non-selected boxes satisfies them."""


class Workspace(Protocol):
    """A DAQP workspace with its matrices and the vectors of the step (lower/upper bounds on
    variables then rows, as DAQP takes them); ``ready`` once DAQP holds its factorisation."""

    model: daqp.Model
    ready: bool
    H: FloatArray
    f: FloatArray
    A: FloatArray
    bu: FloatArray
    bl: FloatArray


def solve_workspace(ws: Workspace) -> tuple[FloatArray, int, int]:
    """Solve with the step's vectors: set DAQP up on the first call (or after a failure), else update
    its vectors and keep its factorisation and active set. Returns (x, exit flag, iterations)."""
    if not ws.ready:
        flag, _ = ws.model.setup(ws.H, ws.f, ws.A, ws.bu, ws.bl, np.zeros(ws.bu.size, dtype=np.int32))
        ws.ready = flag >= 0
    else:
        ws.model.update(f=ws.f, bupper=ws.bu, blower=ws.bl)
    x, _, exitflag, info = ws.model.solve()
    if exitflag < 0:
        ws.ready = False  # start the next call from scratch
    return np.asarray(x), int(exitflag), int(info["iterations"])


class _AxisModel:
    """One DAQP workspace for one axis and one variant (with or without the others' box)."""

    def __init__(self, problem: MPCProblem, with_others: bool) -> None:
        n = problem.horizon
        self.n = n
        self.n_slack = 2 if with_others else 1
        nv = n * (1 + self.n_slack)
        eye, zero = np.eye(n), np.zeros((n, n))
        diff = eye - np.eye(n, k=-1)
        rows = [np.hstack([diff] + [zero] * self.n_slack)]
        for j in range(self.n_slack):
            blocks = [eye] + [eye if i == j else zero for i in range(self.n_slack)]
            rows.append(np.hstack(blocks))
            blocks = [eye] + [-eye if i == j else zero for i in range(self.n_slack)]
            rows.append(np.hstack(blocks))
        self.A = np.vstack(rows)
        self.H = np.zeros((nv, nv))
        self.H[:n, :n] = problem.hessian * eye
        self.f = np.concatenate([np.zeros(n), np.full(n * self.n_slack, problem.weight)])
        m = nv + self.A.shape[0]
        self.bu = np.full(m, INF)
        self.bl = np.full(m, -INF)
        self.bl[n:nv] = 0.0  # slacks ≥ 0
        self.model = daqp.Model()
        self.model.settings = {"eps_prox": -1.0, "primal_tol": 1e-9, "iter_limit": 5000}
        self.ready = False
        self.nv = nv

    def solve(
        self,
        linear: FloatArray,
        c0: float,
        rate_lo: float,
        rate_hi: float,
        boxes: list[tuple[FloatArray, FloatArray]],
    ) -> tuple[FloatArray, int, int]:
        n, nv = self.n, self.nv
        self.f[:n] = linear
        self.bl[nv : nv + n] = rate_lo
        self.bu[nv : nv + n] = rate_hi
        self.bl[nv] += c0
        self.bu[nv] += c0
        row = nv + n
        for lo, hi in boxes:
            self.bl[row : row + n] = lo  # c + s ≥ lo
            self.bu[row + n : row + 2 * n] = hi  # c − s ≤ hi
            row += 2 * n
        x, exitflag, iterations = solve_workspace(self)
        return x[:n], exitflag, iterations


class QPBackend:
    """Exact convex-QP backend (DAQP). ``solve`` ignores ``warm``: DAQP warm-starts itself."""

    name = "qp"
    exact = True

    def __init__(self, problem: MPCProblem) -> None:
        self.problem = problem
        self._models = {(axis, others): _AxisModel(problem, others) for axis in (0, 1) for others in (False, True)}

    def reset(self) -> None:
        """Set the workspaces up again on the next call (DAQP keeps its active set between calls)."""
        for model in self._models.values():
            model.ready = False

    def solve(self, data: StepData, warm: FloatArray | None = None) -> Solution:
        p = self.problem
        start = time.perf_counter()
        sel_lo, sel_hi = data.lower[data.selected], data.upper[data.selected]
        c = np.empty((p.horizon, 2))
        status, iterations = int(Status.OK), 0
        for axis in (0, 1):
            rate = (p.tau * float(p.u_min[axis]), p.tau * float(p.u_max[axis]))
            c0 = float(data.camera_model[axis])
            box = (sel_lo[:, axis], sel_hi[:, axis])
            x, flag, its = self._models[(axis, False)].solve(data.linear[:, axis], c0, *rate, [box])
            iterations += its
            if data.others_active[axis] and flag >= 0:
                lo, hi = data.others_lower[:, axis], data.others_upper[:, axis]
                if np.any(x < lo - BOX_TOL) or np.any(x > hi + BOX_TOL):
                    # the relaxed optimum cuts a non-selected box: solve with it (else it is optimal)
                    x, flag, its = self._models[(axis, True)].solve(data.linear[:, axis], c0, *rate, [box, (lo, hi)])
                    iterations += its
            if flag < 0:
                status |= Status.FAILED | (Status.EVAL_CAP if flag == -4 else Status.OK)
            c[:, axis] = x
        elapsed = time.perf_counter() - start
        u = np.diff(c, axis=0, prepend=data.camera_model[None]) / p.tau
        return finish(p, data, u, solve_time=elapsed, status=status, iterations=iterations, backend=self.name)
