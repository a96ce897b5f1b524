"""The compiled closed loop: an engine beside the Python :class:`~vsmpc.closed_loop.ClosedLoop`.

The Python loop calls a dozen objects each step (world, estimator, policy, controller, backend,
models), 60–80 small NumPy calls in all; this engine runs the same step as one compiled function
(:mod:`vsmpc.engine.kernels`) over arrays that hold the same state. It is chosen automatically, with
no flag, where it supports what the loop was built with:

- the paper's models (single-integrator camera, point robots, square sensor or a pinhole at a fixed
  altitude, which is that sensor);
- the estimators ``paper`` and ``kalman``;
- the MPC with the ``dp`` backend (and its search on a miss) or the full-speed baselines;
- the selection policies ``paper`` (rule (20)), ``round-robin``, ``greedy`` and ``lookahead``.

Anything else (``qp``, ``cobyla``, the other models, an object given in code) runs the Python loop,
and ``engine="python"`` (``--engine python``) forces it. The engine's log is the Python loop's, array
for array and bit for bit (``solve_time`` apart, a clock): its kernels are the Python components'
arithmetic written again as loops, and where those call BLAS or LAPACK the kernels call the same
routines on the same shapes (``tests/test_engine.py`` compares every array of the packaged scenarios).
A step whose plan is not finite (a diverged run) is left to the Python loop, which then runs the
whole run again from its start, with its retry on the second exact backend.
"""

from __future__ import annotations

import time
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from vsmpc.builtin_parts import SUPPORTED, kind
from vsmpc.engine import state as st

FloatArray = NDArray[np.float64]
ClosedLoop = Any
"""A :class:`vsmpc.closed_loop.ClosedLoop` (not imported: the loop imports this engine)."""

ENGINES = ("auto", "compiled", "python")
"""The engines a loop can be asked for: ``auto`` (the compiled one where it supports the loop)."""


def refusal(loop: ClosedLoop) -> str | None:
    """Why the compiled engine cannot run ``loop`` (None when it can)."""
    from vsmpc.compiled import NUMBA_ERROR

    if NUMBA_ERROR is not None:
        return f"numba cannot be imported: {NUMBA_ERROR}"
    ctrl = loop.controller
    parts: list[tuple[str, Any]] = [
        ("camera model", loop.camera_vehicle),
        ("robot model", loop.robot_vehicles),
        ("sensor model", loop.sensor),
        ("estimator", loop.estimator),
        ("controller", ctrl),
    ]
    if kind(ctrl) == SUPPORTED["controller"][0]:
        parts.append(("solver", ctrl.backend))
        if ctrl.search is not None:
            parts.append(("search", ctrl.search))
    if hasattr(ctrl, "selection"):
        parts.append(("selection policy", ctrl.selection))
    for what, obj in parts:
        if kind(obj) not in SUPPORTED[what]:
            return f"the {what} {getattr(obj, 'name', type(obj).__name__)!r}"
    return None


class CompiledLoop:
    """The compiled engine of one :class:`~vsmpc.closed_loop.ClosedLoop` (its constants built once)."""

    def __init__(self, loop: ClosedLoop) -> None:
        from vsmpc.engine import kernels as kn

        self.loop = loop
        self.kn = kn
        s, n = loop.scenario, loop.horizon
        est: Any = loop.estimator  # one of the kinds refusal() accepts
        ctrl: Any = loop.controller
        nr, nt = s.n_robots, s.n_robots + 1
        self.kind = st.PAPER if kind(est) == SUPPORTED["estimator"][0] else st.KALMAN
        sensor = loop.sensor
        sigma_s = float(sensor.sigma)
        self.eye = np.eye(nt)
        if self.kind == st.PAPER:
            add_n = n * s.tau**2 * est.sigmas**2  # as (19) computes it
            growth = est.growth
            process = np.zeros((nt, nt))
        else:
            add_n = n * est.growth
            growth = est.growth
            process = est.process
        self.growth = np.asarray(growth, dtype=np.float64)
        self.obs_const: tuple[Any, ...] = (
            None,
            sigma_s,
            sigma_s**2,
            np.array(sensor.landmark, dtype=float),
            np.array(sensor.fov_min, dtype=float),
            np.array(sensor.fov_max, dtype=float),
            self.eye,
            np.asarray(add_n, dtype=np.float64),
            np.asarray(est.thresholds, dtype=np.float64),
        )
        cam, rob = loop.camera_vehicle, loop.robot_vehicles
        sel = ctrl.selection
        selection = (st.RULE_20, st.ROUND_ROBIN, st.GREEDY, st.LOOKAHEAD)[
            SUPPORTED["selection policy"].index(kind(sel))
        ]
        mpc = kind(ctrl) == SUPPORTED["controller"][0]
        search = ctrl.search if mpc else None
        self.step_const_head = (float(s.tau), int(loop.steps), int(n), loop.desired, np.asarray(rob.gains, dtype=float))
        self.step_const_tail = (
            np.asarray(cam.velocity_min, dtype=float),
            np.asarray(cam.velocity_max, dtype=float),
            self.growth,
            np.asarray(process, dtype=np.float64),
            st.MPC_DP if mpc else st.FULL_SPEED,
            selection,
            search is not None,
            np.asarray(est.thresholds, dtype=np.float64),
        )
        views = np.zeros((3, 2))
        half_view, step_length = np.zeros(2), np.zeros(2)
        settle = alpha = margin = cell_steps = 0.0
        urgent = 0
        if selection == st.LOOKAHEAD:
            if search is not None:  # the search's steps in the look-ahead's budget
                sel.attach_search(search)
                cell_steps = float(sel.cell_steps)
            views[0], views[1] = sel.views.landmark, sel.views.centre
            half_view, step_length = sel.views.half_view, sel.step_length
            settle, alpha, margin, urgent = float(sel.settle), float(sel.alpha), float(sel.margin), int(sel.urgent)
        elif search is not None:
            views[0], views[1], half_view = search.views.landmark, search.views.centre, search.half_view
        views[2] = np.array(s.landmark, dtype=float)
        from vsmpc.controllers.routes import permutation_table  # (numba: loaded with the engine's kernels)

        perms, counts = permutation_table(urgent)
        cell = np.zeros(2) if search is None else np.asarray(search.cell, dtype=float)
        self.sel_const = (
            views,
            np.asarray(half_view, dtype=float),
            np.asarray(step_length, dtype=float),
            settle,
            alpha,
            margin,
            urgent,
            perms,
            counts,
            cell,
            0 if search is None else int(search.after),
            0.0 if search is None else float(search.reach),
            bool(search is not None and search.learn),
            cell_steps,
        )
        self.mpc = _mpc_const(ctrl, n, nr) if mpc else _mpc_const(None, n, nr)
        self.plan = np.zeros((n, 2))

    # ------------------------------------------------------------------ a run
    def reset(self) -> None:
        """Take the state of the loop's world and agent just reset (t_0), and observe step 0."""
        loop = self.loop
        world, est = loop.world, cast(Any, loop.estimator)
        nr, nt = loop.scenario.n_robots, loop.scenario.n_robots + 1
        self.camera, self.robots = world.camera.copy(), world.robots.copy()
        self.world = (self.camera, self.robots)
        if self.kind == st.PAPER:
            cm, rm, p = est.camera_model.copy(), est.robots_model.copy(), est.uncertainty.copy()
            mean, P = np.zeros((nt, 2)), np.zeros((nt, nt))
        else:
            mean, P = est.mean.copy(), est.P.copy()
            cm, rm, p = est.camera_model.copy(), est.robots_model.copy(), est.uncertainty.copy()
        self.est = (
            self.kind,
            cm,
            rm,
            p,
            np.zeros(nt, dtype=bool),
            mean,
            P,
            np.zeros((nt, 2, 2)),
            np.zeros(nt),
            np.zeros((nt, 2)),
        )
        self.s_int = np.zeros(st.N_ISTATE, dtype=np.int64)
        self.s_int[[st.I_LA, st.I_S_TARGET, st.I_S_NCELLS, st.I_FAIL]] = -1
        self.s_float = np.zeros(4 + 2 * nr)
        self.cells = np.zeros((0, 2))
        log = loop._log
        self.obs_log = tuple(
            log[name]
            for name in (
                "camera",
                "camera_model",
                "robots",
                "robots_model",
                "uncertainty",
                "seen",
                "covariance",
                "measurement",
                "measurement_sigma",
            )
        )
        self.step_log = tuple(
            log[name]
            for name in (
                "solve_time",
                "solver_status",
                "iterations",
                "objective",
                "violation",
                "uncertainty_predicted",
                "selected",
                "u_camera",
                "search",
            )
        )
        self.obs_const = (world._n_measure, *self.obs_const[1:])
        self.step_const = (*self.step_const_head, world._n_camera, world._n_robots, *self.step_const_tail)
        self.kn.observe(0, self.s_int, self.world, self.est, self.obs_const, self.obs_log)

    @property
    def k(self) -> int:
        return int(self.s_int[st.I_K])

    def run(self, k_end: int, override: int = -3, velocity: FloatArray | None = None) -> int:
        """Steps up to ``k_end``; returns the step at which the Python loop must take over (−1: none)."""
        v = np.zeros(2) if velocity is None else np.asarray(velocity, dtype=np.float64)
        failed, self.cells = self.kn.run(
            int(k_end),
            int(override),
            v,
            self.s_int,
            self.s_float,
            self.cells,
            self.world,
            self.est,
            self.obs_const,
            self.step_const,
            self.sel_const,
            self.mpc,
            self.obs_log,
            self.step_log,
            self.plan,
        )
        return int(failed)

    # ------------------------------------------------------------------ the loop's public state
    def sync(self) -> None:
        """Write the state back into the loop's world and estimator (what their attributes show)."""
        loop = self.loop
        _, cm, rm, p, seen, mean, P, _, _, _ = self.est
        loop.world.camera, loop.world.robots = self.camera.copy(), self.robots.copy()
        est: Any = loop.estimator
        est.camera_model, est.robots_model, est.uncertainty, est.seen = cm.copy(), rm.copy(), p.copy(), seen.copy()
        if self.kind == st.KALMAN:
            est.mean, est.P = mean.copy(), P.copy()
            est.covariance = est.P.diagonal().copy()[:, None, None] * np.eye(2)

    def observation(self) -> Any:
        """The observation of the current step (copies of the state)."""
        from vsmpc.controllers.base import Observation

        loop = self.loop
        k, n = self.k, loop.horizon
        _, cm, rm, p, seen, _, _, _, predicted, _ = self.est
        return Observation(
            k,
            cm.copy(),
            rm.copy(),
            p.copy(),
            predicted.copy(),
            self.obs_const[-1].copy(),
            seen.copy(),
            loop.desired[k : k + n],
            self.growth,
            {},
        )

    def last_robot_inputs(self) -> FloatArray:
        return self.s_float[4:].reshape(-1, 2).copy()


def _mpc_const(ctrl: Any, n: int, nr: int) -> tuple[Any, ...]:
    """The dp backend's workspaces and the robots' prediction operator (the Python predictor's own arrays)."""
    if ctrl is None:
        from vsmpc.backends.chain import workspace_size

        return (
            np.zeros((7, 2)),
            np.zeros(6),
            np.zeros((6, 2, n)),
            np.zeros(workspace_size(n)),
            np.zeros((n, nr, 2)),
            False,
            np.zeros((1, n, n)),
            np.zeros((1, n)),
            np.zeros(nr, dtype=np.int64),
        )
    b, predictor = ctrl.backend, ctrl.problem._predict
    groups = np.zeros(nr, dtype=np.int64)
    if predictor.operator:
        ops = np.stack([op for _, _, op in predictor._groups])
        powers = np.stack([pw[:, 0, 0] for _, pw, _ in predictor._groups])
        for g, (idx, _, _) in enumerate(predictor._groups):
            groups[idx] = g
    else:
        ops, powers = np.zeros((1, n, n)), np.zeros((1, n))
    return (b._vec, b._num, b._axes, b._work, np.zeros((n, nr, 2)), bool(predictor.operator), ops, powers, groups)


def clock() -> float:
    """The wall clock the loop's ``wall_time`` is measured with."""
    return time.perf_counter()
