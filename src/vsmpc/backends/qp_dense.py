"""The exact backend for the models beyond the paper: the MPC as a convex QP in the states (DAQP).

Used by ``qp`` when the camera is a double integrator or the MPC chooses the altitude
(:attr:`~vsmpc.problem.MPCProblem.general`); the paper's problem keeps :mod:`vsmpc.backends.qp`,
bit for bit. As there, the variables are the predicted states, not the commands, which keeps the
Hessian well conditioned (the accelerations' Hessian LᵀL spans five orders of magnitude at τ = 0.04 s
and DAQP then needed hundreds of iterations and failed on a few steps), docs/interpretation.md §13:

- per axis the positions c_1 … c_N; the single integrator's rates τ u⁻ ≤ c_n − c_{n−1} ≤ τ u⁺ (16);
- a double integrator adds its velocities v_1 … v_N, within (16) as bounds, the equalities of the
  exact zero-order hold c_n − c_{n−1} = τ/2 (v_{n−1} + v_n) and the rows τ a⁻ ≤ v_n − v_{n−1} ≤ τ a⁺;
- a chosen altitude adds h_1 … h_N within [h_min, h_max] and ``|h_n − h_{n−1}|`` ≤ τ w_max.

The selected target's box (21) and the intersection of the others' boxes are softened by slacks
s_n and t_n with the exact L1 penalty W of :mod:`vsmpc.backends.qp`. With the altitude a box is
linear in (c, h), c_n + k h_n + s_n ≥ lower_n + k H0 and c_n − k h_n − s_n ≤ upper_n − k H0 (the boxes
are given at H0), which couples the axes: one QP for both. Without it each axis is its own QP, as
in :mod:`vsmpc.backends.qp`. The cost is (14) in c, plus w_h Σ (h_n − h_min)². The matrices are
built once per problem; each step updates the linear term and the bounds, and DAQP keeps its
factorisation and active set between steps. The commands are the states' differences:
u = Δc/τ, a = Δv/τ, w = Δh/τ.
"""

from __future__ import annotations

import time

import daqp
import numpy as np
from numpy.typing import NDArray

from vsmpc.backends.qp import solve_workspace
from vsmpc.problem import MPCProblem, StepData
from vsmpc.solution import Solution, Status, finish
from vsmpc.vehicles import DoubleIntegratorCamera

FloatArray = NDArray[np.float64]
INF = np.inf


class _Model:
    """One DAQP workspace over the axes ``axes`` (and the altitude when ``altitude``)."""

    def __init__(self, problem: MPCProblem, axes: tuple[int, ...], altitude: bool, double: bool) -> None:
        p = self.problem = problem
        n = self.n = problem.horizon
        self.axes, self.double, self.with_altitude = axes, double, altitude
        cols: dict[tuple[str, int], int] = {}
        nv = 0
        for a in axes:
            for kind in (("c", "v") if double else ("c",)):
                cols[(kind, a)] = nv
                nv += n
        if altitude:
            cols[("h", 0)] = nv
            nv += n
        for a in axes:
            for kind in ("s", "t"):
                cols[(kind, a)] = nv
                nv += n
        self.cols, self.nv = cols, nv
        eye, diff = np.eye(n), np.eye(n) - np.eye(n, k=-1)
        half_sum = 0.5 * p.tau * (np.eye(n) + np.eye(n, k=-1))
        rows: list[FloatArray] = []
        self.rows: dict[tuple[str, int], int] = {}

        def add(name: tuple[str, int], blocks: dict[tuple[str, int], FloatArray]) -> None:
            r = np.zeros((n, nv))
            for col, m in blocks.items():
                r[:, cols[col]:cols[col] + n] = m
            self.rows[name] = nv + sum(x.shape[0] for x in rows)
            rows.append(r)

        k = None if p.altitude is None else p.altitude.k
        for a in axes:
            if double:
                add(("dyn", a), {("c", a): diff, ("v", a): -half_sum})  # = τ/2 v0 (+ c0 on the first)
                add(("acc", a), {("v", a): diff})
            else:
                add(("rate", a), {("c", a): diff})
            for box, slack in (("sel", "s"), ("oth", "t")):
                lo: dict[tuple[str, int], FloatArray] = {("c", a): eye, (slack, a): eye}
                hi: dict[tuple[str, int], FloatArray] = {("c", a): eye, (slack, a): -eye}
                if altitude and k is not None:
                    lo[("h", 0)], hi[("h", 0)] = float(k[a]) * eye, -float(k[a]) * eye
                add((f"{box}_lo", a), lo)
                add((f"{box}_hi", a), hi)
        if altitude:
            add(("climb", 0), {("h", 0): diff})
        self.A = np.vstack(rows)
        m = nv + self.A.shape[0]
        self.H = np.zeros((nv, nv))
        self.f = np.zeros(nv)
        self.bl, self.bu = np.full(m, -INF), np.full(m, INF)
        for a in axes:
            c = cols[("c", a)]
            self.H[c:c + n, c:c + n] = p.hessian * eye
            for kind in ("s", "t"):
                j = cols[(kind, a)]
                self.f[j:j + n] = p.weight
                self.bl[j:j + n] = 0.0
            if double:
                j = cols[("v", a)]
                self.bl[j:j + n], self.bu[j:j + n] = p.camera.velocity_min[a], p.camera.velocity_max[a]
                r = self.rows[("acc", a)]
                self.bl[r:r + n], self.bu[r:r + n] = p.tau * p.u_min[a], p.tau * p.u_max[a]
            else:
                r = self.rows[("rate", a)]
                self.bl[r:r + n], self.bu[r:r + n] = p.tau * p.u_min[a], p.tau * p.u_max[a]
        if altitude:
            alt = p.altitude
            assert alt is not None
            j = cols[("h", 0)]
            self.H[j:j + n, j:j + n] = 2.0 * alt.weight * eye
            self.f[j:j + n] = -2.0 * alt.weight * alt.minimum
            self.bl[j:j + n], self.bu[j:j + n] = alt.minimum, alt.maximum
            r = self.rows[("climb", 0)]
            self.bl[r:r + n], self.bu[r:r + n] = -p.tau * alt.climb_rate, p.tau * alt.climb_rate
        self.model = daqp.Model()
        self.model.settings = {"eps_prox": -1.0, "primal_tol": 1e-9, "iter_limit": 5000}
        self.ready = False

    def solve(self, data: StepData, others: tuple[FloatArray, FloatArray]) -> tuple[FloatArray, int, int]:
        p, n = self.problem, self.n
        sel = data.selected
        alt = p.altitude
        shift = None
        if self.with_altitude and alt is not None:
            h0 = alt.nominal if data.altitude is None else data.altitude
            r = self.rows[("climb", 0)]
            self.bl[r], self.bu[r] = h0 - p.tau * alt.climb_rate, h0 + p.tau * alt.climb_rate
            shift = alt.k * alt.nominal  # the boxes are given at H0
        for a in self.axes:
            c0 = float(data.camera_model[a])
            c = self.cols[("c", a)]
            self.f[c:c + n] = data.linear[:, a]
            if self.double:
                v0 = 0.0 if data.camera_velocity is None else float(data.camera_velocity[a])
                r = self.rows[("dyn", a)]
                self.bl[r:r + n] = self.bu[r:r + n] = 0.0
                self.bl[r] = self.bu[r] = c0 + 0.5 * p.tau * v0
                r = self.rows[("acc", a)]
                self.bl[r], self.bu[r] = v0 + p.tau * p.u_min[a], v0 + p.tau * p.u_max[a]
            else:
                r = self.rows[("rate", a)]
                self.bl[r], self.bu[r] = c0 + p.tau * p.u_min[a], c0 + p.tau * p.u_max[a]
            k_h = 0.0 if shift is None else float(shift[a])
            for box, (lo, hi) in (("sel", (data.lower[sel][:, a], data.upper[sel][:, a])),
                                  ("oth", (others[0][:, a], others[1][:, a]))):
                r = self.rows[(f"{box}_lo", a)]
                self.bl[r:r + n] = lo + k_h
                r = self.rows[(f"{box}_hi", a)]
                self.bu[r:r + n] = hi - k_h
        return solve_workspace(self)


class DenseQPBackend:
    """Exact convex QP (DAQP) in the states, for double-integrator cameras and a chosen altitude."""

    name = "qp"
    exact = True

    def __init__(self, problem: MPCProblem) -> None:
        self.problem = problem
        self.double = isinstance(problem.camera, DoubleIntegratorCamera)
        if problem.altitude is not None:
            self.models = [_Model(problem, (0, 1), True, self.double)]
        else:
            self.models = [_Model(problem, (a,), False, self.double) for a in (0, 1)]

    def reset(self) -> None:
        for m in self.models:
            m.ready = False

    def solve(self, data: StepData, warm: FloatArray | None = None) -> Solution:
        p, n = self.problem, self.problem.horizon
        start = time.perf_counter()
        if p.n_targets > 1:
            others = (data.others_lower, data.others_upper)
        else:
            others = (np.full((n, 2), -INF), np.full((n, 2), INF))
        status, iterations = int(Status.OK), 0
        u = np.empty((n, 2))
        climb = None
        for model in self.models:
            x, flag, its = model.solve(data, others)
            iterations += its
            if flag < 0:
                status |= Status.FAILED | (Status.EVAL_CAP if flag == -4 else Status.OK)
            for a in model.axes:
                if self.double:
                    j = model.cols[("v", a)]
                    v0 = 0.0 if data.camera_velocity is None else float(data.camera_velocity[a])
                    u[:, a] = np.diff(x[j:j + n], prepend=v0) / p.tau
                else:
                    j = model.cols[("c", a)]
                    u[:, a] = np.diff(x[j:j + n], prepend=data.camera_model[a]) / p.tau
            if model.with_altitude:
                j = model.cols[("h", 0)]
                h0 = p.altitude.nominal if data.altitude is None else data.altitude  # type: ignore[union-attr]
                climb = np.diff(x[j:j + n], prepend=h0) / p.tau
        elapsed = time.perf_counter() - start
        return finish(p, data, u, solve_time=elapsed, status=status, iterations=iterations, backend=self.name,
                      climb=climb)
