"""The paper's backend: NLopt ``LN_COBYLA`` on the formulation (13)–(16), (21) with hard boxes.

Variables are the 2N velocities u_c(t_k … t_{k+N−1}) with the bounds (16) as NLopt bounds; every
target's boxes (21) are inequality constraints (selected target with δ⁻, the others with δ⁺),
as the paper writes them. Each call is capped by ``maxtime`` (the paper's 40 ms), ``maxeval``
(NLopt's COBYLA can overrun ``maxtime``, NLopt issues #370/#182/#476) and ``xtol_rel`` /
``xtol_abs`` (without them it runs to the cap on every call). It starts from the plan the
controller passes, the previous solution shifted by one step.

COBYLA reports success on infeasible points, and with the zero-width box of δ⁻ = −s_max the hard
problem is infeasible during most transits: we evaluate what it returns and flag VIOLATION, hitting
a cap (TIME_CAP, EVAL_CAP) and overrunning the time cap by more than 10 % (OVERRUN).

The wall-clock cap makes a run depend on the machine's speed and load (not repeatable bit for bit);
``solver.cobyla_max_time = 0`` leaves only ``maxeval``, which is deterministic.
"""

from __future__ import annotations

import time

import nlopt
import numpy as np
from numpy.typing import NDArray

from vsmpc.problem import MPCProblem, StepData
from vsmpc.solution import Solution, Status, finish

FloatArray = NDArray[np.float64]

_FAILURES = {nlopt.FAILURE, nlopt.INVALID_ARGS, nlopt.OUT_OF_MEMORY, nlopt.ROUNDOFF_LIMITED, nlopt.FORCED_STOP}


class CobylaBackend:
    """NLopt COBYLA with hard boxes; settings from ``scenario.solver``."""

    name = "cobyla"

    def __init__(self, problem: MPCProblem) -> None:
        self.problem = p = problem
        settings = p.scenario.solver
        n = p.horizon
        self.max_time = settings.cobyla_max_time
        self.opt = opt = nlopt.opt(nlopt.LN_COBYLA, 2 * n)
        opt.set_exceptions_enabled(False)
        opt.set_lower_bounds(np.tile(p.u_min, n))
        opt.set_upper_bounds(np.tile(p.u_max, n))
        opt.set_min_objective(self._objective)
        n_con = 2 * p.n_targets * n * 2
        opt.add_inequality_mconstraint(self._constraints, np.full(n_con, 1e-10))
        if settings.cobyla_max_time > 0:  # 0: evaluation cap only, deterministic
            opt.set_maxtime(settings.cobyla_max_time)
        opt.set_maxeval(settings.cobyla_max_eval)
        opt.set_xtol_rel(settings.cobyla_xtol_rel)
        opt.set_xtol_abs(settings.cobyla_xtol_abs)
        self._data: StepData | None = None

    def _positions(self, x: FloatArray) -> FloatArray:
        assert self._data is not None
        return self._data.camera_model + self.problem.tau * np.cumsum(x.reshape(-1, 2), axis=0)

    def _objective(self, x: FloatArray, grad: FloatArray) -> float:
        assert self._data is not None
        c = self._positions(x)
        lm = self.problem.landmark
        return float(np.sum((c - lm) ** 2) + np.sum((self._data.robots_pred - c[:, None, :]) ** 2))

    def _constraints(self, result: FloatArray, x: FloatArray, grad: FloatArray) -> None:
        assert self._data is not None
        c = self._positions(x)[None]
        half = result.size // 2
        result[:half] = (self._data.lower - c).ravel()
        result[half:] = (c - self._data.upper).ravel()

    def solve(self, data: StepData, warm: FloatArray | None = None) -> Solution:
        p = self.problem
        self._data = data
        x0 = np.zeros((p.horizon, 2)) if warm is None else np.asarray(warm, dtype=float)
        x0 = np.clip(x0, p.u_min, p.u_max).ravel()
        start = time.perf_counter()
        x = self.opt.optimize(x0)
        elapsed = time.perf_counter() - start
        code = self.opt.last_optimize_result()
        status = int(Status.OK)
        if code == nlopt.MAXTIME_REACHED:
            status |= Status.TIME_CAP
        elif code == nlopt.MAXEVAL_REACHED:
            status |= Status.EVAL_CAP
        elif code in _FAILURES:
            status |= Status.FAILED
        if self.max_time > 0 and elapsed > 1.1 * self.max_time:
            status |= Status.OVERRUN
        u = np.asarray(x, dtype=float).reshape(p.horizon, 2)
        evals = self.opt.get_numevals()
        return finish(p, data, u, solve_time=elapsed, status=status, iterations=evals, backend=self.name)
