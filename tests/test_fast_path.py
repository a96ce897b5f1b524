"""The fast path (MPCProblem + QPBackend) against a straightforward reference formulation.

The reference shares nothing with the fast path but the scenario: it builds the dense QP in the
velocities u (2N, coordinates interleaved) with the paper's matrices A, B of eq. (7)
(:func:`vsmpc.dynamics.prediction_matrices`), predicts the robots' models step by step with
:func:`vsmpc.dynamics.step` and the law (8), writes every target's box (21) from (15) and (22)
(the δ⁺ ones hard, the selected one softened by one L1 slack per step and axis with the same
weight ``problem.weight``), and solves it with Clarabel. The states come from real closed loops,
replayed in order through one backend so that DAQP's warm start is exercised as in the loop.
No timing is asserted here (benchmarks/ measures time).
"""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

from helpers import paper_copies
from vsmpc import dynamics
from vsmpc.backends.qp import QPBackend
from vsmpc.problem import MPCProblem
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.simulation import simulate


def _reference(s: Scenario, n: int, weight: float, cm, rm, selected: int, window) -> tuple[np.ndarray, float, float]:
    """(u (N, 2), J, L1 violation of the boxes) of the reference QP, solved by Clarabel."""
    tau, nr = s.tau, s.n_robots
    m = np.array(s.landmark)
    smin, smax = np.array(s.sensor.fov_min), np.array(s.sensor.fov_max)
    gain = np.array([r.gain for r in s.robots])
    # robots' models r_im(t_{k+1..k+N}) by the law (8), step by step
    pred, r = [], np.array(rm, dtype=float)
    for l in range(n):  # noqa: E741
        r = dynamics.step(r, dynamics.robot_control(gain, window[l], r), tau)
        pred.append(r)
    robots = np.array(pred)  # (N, N_r, 2)
    a_mat, b_mat = dynamics.prediction_matrices(n, tau)
    a0 = a_mat @ np.asarray(cm, dtype=float)  # c = a0 + B u, interleaved (2N,)
    # J = Σ_n |c_n − m|² + Σ_i |r_in − c_n|² = (N_r+1)|c|² − 2 c·g + const
    g = (m + robots.sum(axis=1)).ravel()
    const = n * m @ m + np.sum(robots**2)
    hess = 2.0 * (nr + 1) * b_mat.T @ b_mat
    lin = 2.0 * (nr + 1) * b_mat.T @ a0 - 2.0 * b_mat.T @ g
    # boxes (21) on s_0m = c − m and s_im = r_im − c, δ from (22): rows lo ≤ c ≤ hi of each target
    boxes = []
    for j in range(nr + 1):
        d = s.tolerance.delta_minus if j == selected else s.tolerance.delta_plus
        if j == 0:
            lo, hi = np.tile(m + smin - d, n), np.tile(m + smax + d, n)
        else:
            lo, hi = (robots[:, j - 1] - smax - d).ravel(), (robots[:, j - 1] - smin + d).ravel()
        boxes.append((lo, hi))
    nu = 2 * n
    eye_u, zero = np.eye(nu), np.zeros((nu, nu))
    # variables x = (u, t): t ≥ 0 the selected box's slacks; G x ≤ h
    g_rows = [np.hstack([eye_u, zero]), np.hstack([-eye_u, zero]), np.hstack([zero, -eye_u])]
    h_rows = [np.tile(s.camera.velocity_max, n), -np.tile(s.camera.velocity_min, n), np.zeros(nu)]
    for j, (lo, hi) in enumerate(boxes):
        soft = eye_u if j == selected else zero
        g_rows += [np.hstack([b_mat, -soft]), np.hstack([-b_mat, -soft])]
        h_rows += [hi - a0, a0 - lo]
    gm, h = np.vstack(g_rows), np.concatenate(h_rows)
    p_full = np.zeros((2 * nu, 2 * nu))
    p_full[:nu, :nu] = hess
    q = np.concatenate([lin, np.full(nu, weight)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-11
    settings.tol_ktratio = 1e-9
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(np.triu(p_full)), q, sp.csc_matrix(gm), h, [clarabel.NonnegativeConeT(h.size)], settings
    )
    sol = solver.solve()
    assert str(sol.status) in ("Solved", "AlmostSolved"), sol.status
    u = np.asarray(sol.x[:nu])
    c = a0 + b_mat @ u
    objective = float((nr + 1) * c @ c - 2 * c @ g + const)
    violation = float(sum(np.maximum(lo - c, 0).sum() + np.maximum(c - hi, 0).sum() for lo, hi in boxes))
    return u.reshape(n, 2), objective, violation


def _compare(s: Scenario, n: int, steps: int, seed: int = 0) -> int:
    log = simulate(s, horizon=n, solver="qp", seed=seed, steps=steps)
    problem = MPCProblem(s, n)
    backend = QPBackend(problem)
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, steps + n)
    infeasible = 0
    for k in range(steps):
        cm, rm, j = log["camera_model"][k], log["robots_model"][k], int(log["selected"][k])
        window = desired[k : k + n]
        fast = backend.solve(problem.update(k, cm, rm, j, window))
        u_ref, j_ref, v_ref = _reference(s, n, problem.weight, cm, rm, j, window)
        scale = max(abs(j_ref), 1e-12)
        assert abs(fast.objective - j_ref) <= 1e-7 * scale + 1e-12, (k, fast.objective, j_ref)
        np.testing.assert_allclose(fast.u[0], u_ref[0], rtol=0, atol=1e-6, err_msg=f"step {k}")
        assert abs(fast.violation - v_ref) <= 1e-7 * max(v_ref, 1.0), (k, fast.violation, v_ref)
        np.testing.assert_allclose(fast.u[0], log["u_camera"][k], rtol=0, atol=1e-9)  # the loop applied it
        infeasible += v_ref > 1e-7
    return infeasible


@pytest.mark.parametrize(("horizon", "steps"), [(1, 150), (5, 150), (22, 200)])
def test_fast_path_matches_reference_paper(horizon, steps):
    infeasible = _compare(paper_scenario(), horizon, steps)
    if horizon > 1:
        assert infeasible > 0  # the zero-width box makes the hard problem infeasible in transits


def test_fast_path_matches_reference_several_robots():
    _compare(paper_copies(5), 22, 120, seed=3)
