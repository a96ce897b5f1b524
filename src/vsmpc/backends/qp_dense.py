"""The exact backend for the problems the models beyond the paper's add to: a convex QP in the states (DAQP).

Used by ``qp`` when a model adds a part to the problem (:attr:`~vsmpc.problem.MPCProblem.chain` is
False: a double-integrator camera, an altitude the MPC chooses); the paper's problem keeps
:mod:`vsmpc.backends.qp`, bit for bit. The QP is assembled from the models' blocks
(docs/interpretation.md §13), in this order:

- **variables**: for each axis, the camera model's states (:attr:`~vsmpc.models.vehicle.CameraModel.qp_states`:
  the positions c_1 … c_N, and a double integrator's velocities); then the parts' own variables (a
  chosen altitude's h_1 … h_N); then for each axis the slacks s_n, t_n of the selected box (21) and
  of the intersection of the others' boxes, with the exact L1 penalty W of :mod:`vsmpc.backends.qp`;
- **rows**: for each axis, the camera model's rows (the rates (16) of the single integrator; the
  hold and the accelerations of the double integrator), then the box rows c_n + s_n ≥ lower_n and
  c_n − s_n ≤ upper_n (a part may add its variables to them: k h_n for an altitude, which ties the
  axes together); then the parts' rows (the climb rates);
- **cost**: (14) in c, plus the parts' terms.

As in the states the Hessian stays well conditioned (the accelerations' Hessian LᵀL spans five
orders of magnitude at τ = 0.04 s, and DAQP then needed hundreds of iterations and failed on a few
steps). Each axis is its own QP unless a part couples them. The matrices are built once per
problem; each step updates the linear term and the bounds, and DAQP keeps its factorisation and
active set between steps. The commands are the states' differences, read back by the models.
"""

from __future__ import annotations

import time

import daqp
import numpy as np
from numpy.typing import NDArray

from vsmpc.backends.qp import solve_workspace
from vsmpc.models.vehicle import Key
from vsmpc.problem import MPCProblem, StepData
from vsmpc.solution import Solution, Status, finish

FloatArray = NDArray[np.float64]
INF = np.inf


class DenseModel:
    """One DAQP workspace over the axes ``axes`` (:class:`~vsmpc.models.vehicle.DenseQP`)."""

    def __init__(self, problem: MPCProblem, axes: tuple[int, ...]) -> None:
        p = self.problem = problem
        n = self.n = problem.horizon
        self.tau = p.tau
        self.axes = axes
        camera, parts = p.camera, p.parts
        self.eye, self.diff = np.eye(n), np.eye(n) - np.eye(n, k=-1)
        cols: dict[Key, int] = {}
        nv = 0
        for a in axes:
            for kind in camera.qp_states:
                cols[(kind, a)] = nv
                nv += n
        for part in parts:
            for kind in part.qp_variables:
                cols[(kind, 0)] = nv
                nv += n
        for a in axes:
            for kind in ("s", "t"):
                cols[(kind, a)] = nv
                nv += n
        self.cols, self.nv = cols, nv
        self._rows: list[FloatArray] = []
        self.rows: dict[Key, int] = {}
        for a in axes:
            camera.qp_rows(self, a)
            for box, slack in (("sel", "s"), ("oth", "t")):
                lo: dict[Key, FloatArray] = {("c", a): self.eye, (slack, a): self.eye}
                hi: dict[Key, FloatArray] = {("c", a): self.eye, (slack, a): -self.eye}
                for part in parts:
                    for key, coeff in part.qp_box_terms(a).items():
                        lo[key], hi[key] = coeff * self.eye, -coeff * self.eye
                self.add_rows((f"{box}_lo", a), lo)
                self.add_rows((f"{box}_hi", a), hi)
        for part in parts:
            part.qp_rows(self)
        self.A = np.vstack(self._rows)
        m = nv + self.A.shape[0]
        self.H = np.zeros((nv, nv))
        self.f = np.zeros(nv)
        self.bl, self.bu = np.full(m, -INF), np.full(m, INF)
        for a in axes:
            c = cols[("c", a)]
            self.H[c : c + n, c : c + n] = p.hessian * self.eye
            for kind in ("s", "t"):
                j = cols[(kind, a)]
                self.f[j : j + n] = p.weight
                self.bl[j : j + n] = 0.0
            camera.qp_bounds(self, a)
        for part in parts:
            part.qp_bounds(self)
        self.model = daqp.Model()
        self.model.settings = {"eps_prox": -1.0, "primal_tol": 1e-9, "iter_limit": 5000}
        self.ready = False

    # the models' view (DenseQP)
    def col(self, key: Key) -> int:
        return self.cols[key]

    def row(self, key: Key) -> int:
        return self.rows[key]

    def add_rows(self, key: Key, blocks: dict[Key, FloatArray]) -> None:
        r = np.zeros((self.n, self.nv))
        for col, m in blocks.items():
            r[:, self.cols[col] : self.cols[col] + self.n] = m
        self.rows[key] = self.nv + sum(x.shape[0] for x in self._rows)
        self._rows.append(r)

    def solve(self, data: StepData, others: tuple[FloatArray, FloatArray]) -> tuple[FloatArray, int, int]:
        p, n = self.problem, self.n
        sel = data.selected
        shift: FloatArray | None = None
        for part in p.parts:
            s = part.qp_update(self, data)
            if s is not None:
                shift = s if shift is None else shift + s
        for a in self.axes:
            c = self.cols[("c", a)]
            self.f[c : c + n] = data.linear[:, a]
            p.camera.qp_update(self, a, data)
            k_h = 0.0 if shift is None else float(shift[a])
            for box, (lo, hi) in (
                ("sel", (data.lower[sel][:, a], data.upper[sel][:, a])),
                ("oth", (others[0][:, a], others[1][:, a])),
            ):
                r = self.rows[(f"{box}_lo", a)]
                self.bl[r : r + n] = lo + k_h
                r = self.rows[(f"{box}_hi", a)]
                self.bu[r : r + n] = hi - k_h
        return solve_workspace(self)


class DenseQPBackend:
    """Exact convex QP (DAQP) in the states, for problems a model adds to."""

    name = "qp"
    exact = True

    def __init__(self, problem: MPCProblem) -> None:
        self.problem = problem
        if any(part.couples_axes for part in problem.parts):
            self.models = [DenseModel(problem, (0, 1))]
        else:
            self.models = [DenseModel(problem, (a,)) for a in (0, 1)]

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
        inputs: dict[str, FloatArray] = {}
        for model in self.models:
            x, flag, its = model.solve(data, others)
            iterations += its
            if flag < 0:
                status |= Status.FAILED | (Status.EVAL_CAP if flag == -4 else Status.OK)
            for a in model.axes:
                u[:, a] = p.camera.qp_command(model, a, x, data)
            for part in p.parts:
                inputs.update(part.qp_plan(model, x, data))
        elapsed = time.perf_counter() - start
        return finish(
            p, data, u, solve_time=elapsed, status=status, iterations=iterations, backend=self.name, inputs=inputs
        )
