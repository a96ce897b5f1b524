"""Shared test helpers: states recorded from a real closed loop, a reference QP solver."""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from vsmpc import dynamics
from vsmpc.problem import MPCProblem, StepData
from vsmpc.scenario import Robot, Scenario, paper_scenario
from vsmpc.simulation import simulate
from vsmpc.trajectories import Circle


def recorded_states(horizon: int, steps: int = 120, seed: int = 0, scenario: Scenario | None = None):
    """(problem, [StepData ...]) for every step of a real closed loop (default solver)."""
    s = scenario or paper_scenario()
    log = simulate(s, horizon=horizon, seed=seed, steps=steps)
    problem = MPCProblem(s, horizon)
    desired = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, steps + horizon)
    data = [
        problem.update(
            k, log["camera_model"][k], log["robots_model"][k], int(log["selected"][k]), desired[k : k + horizon]
        )
        for k in range(steps)
    ]
    return problem, data


def paper_copies(n_robots: int, spacing: float = 0.6) -> Scenario:
    """The paper's scenario with ``n_robots`` copies of its two circles, pairs shifted along x and y."""
    s = paper_scenario()
    robots = []
    for i in range(n_robots):
        base, p = s.robots[i % 2], i // 2
        dx, dy = spacing * (p % 2), spacing * (p // 2)
        c = base.trajectory
        assert isinstance(c, Circle)
        traj = Circle((c.centre[0] + dx, c.centre[1] + dy), c.radius, c.angular_speed, c.direction, c.phase)
        robots.append(Robot((base.position[0] + dx, base.position[1] + dy), base.sigma, base.gain, traj))
    return s.with_(robots=tuple(robots))


def hard_qp(problem: MPCProblem, data: StepData) -> np.ndarray | None:
    """The hard problem (all boxes (21) hard), per axis with Clarabel; None if infeasible."""
    n = problem.horizon
    c = np.empty((n, 2))
    diff = np.eye(n) - np.eye(n, k=-1)
    for axis in range(2):
        rows = [diff, -diff]
        rate_hi = np.full(n, problem.tau * problem.u_max[axis])
        rate_lo = np.full(n, problem.tau * problem.u_min[axis])
        rate_hi[0] += data.camera_model[axis]
        rate_lo[0] += data.camera_model[axis]
        b = [rate_hi, -rate_lo]
        lo = data.lower[:, :, axis].max(axis=0)
        hi = data.upper[:, :, axis].min(axis=0)
        rows += [np.eye(n), -np.eye(n)]
        b += [hi, -lo]
        a_mat = sp.csc_matrix(np.vstack(rows))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
        solver = clarabel.DefaultSolver(
            sp.csc_matrix(problem.hessian * np.eye(n)),
            data.linear[:, axis],
            a_mat,
            np.concatenate(b),
            [clarabel.NonnegativeConeT(a_mat.shape[0])],
            settings,
        )
        result = solver.solve()
        if str(result.status) != "Solved":
            return None
        c[:, axis] = result.x
    return np.diff(np.vstack([data.camera_model, c]), axis=0) / problem.tau


def serve_hanging(conn, scenario, horizon, settings):
    """A COBYLA child that hangs (as NLopt's trstlp can) on every step k with k % 3 == 2."""
    import time as _time

    from vsmpc.backends.cobyla import _Cobyla
    from vsmpc.problem import MPCProblem as _Problem

    cobyla = _Cobyla(_Problem(scenario, horizon), settings)
    conn.send("ready")
    while True:
        request = conn.recv()
        if request is None:
            return
        if request[0].k % 3 == 2:
            _time.sleep(3600)
        conn.send(cobyla.run(*request))


class FaultyBackend:
    """Wraps a backend and injects the fault ``schedule(call)`` names on that call (1-based):
    ``"raise"``, ``"nan"`` (NaN velocities), ``"failed"`` (FAILED status), ``"overrun"``
    (OVERRUN | TIME_CAP status), or None for the inner backend's answer."""

    name = "faulty"

    exact = True

    def __init__(self, inner, schedule):
        self.inner, self.schedule, self.calls = inner, schedule, 0

    def reset(self):
        self.inner.reset()

    def solve(self, data, warm=None):
        from dataclasses import replace

        from vsmpc.solution import Status

        self.calls += 1
        fault = self.schedule(self.calls)
        if fault == "raise":
            raise FloatingPointError("injected")
        sol = self.inner.solve(data, warm)
        if fault == "nan":
            return replace(sol, u=np.full_like(sol.u, np.nan))
        if fault == "failed":
            return replace(sol, status=int(Status.FAILED))
        if fault == "overrun":
            return replace(sol, status=int(Status.OVERRUN | Status.TIME_CAP))
        return sol
