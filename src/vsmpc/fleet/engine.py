"""The compiled fleet loop: :meth:`vsmpc.fleet.loop.FleetLoop.run` as one compiled function where it can.

The Python fleet loop (:mod:`vsmpc.fleet.loop`) calls a few dozen objects per camera and step; this engine
runs the same steps over arrays that hold the same state (its kernels: :mod:`vsmpc.fleet.kernels`), so that the
log is the Python loop's bit for bit (``solve_time`` apart, a clock): ``tests/test_fleet_engine.py`` compares
every array. :class:`CompiledFleet` builds the kernels' constants once a loop, and the table of the robots'
forced predictions once a cell (:func:`_forced_table`).

It runs what the packaged fleets are built with (:func:`vsmpc.fleet.scenario.compiled_refusal`: single-integrator
cameras, square sensors, point robots, the paper's estimator, ``dp``, every assignment), in the simulated world,
a whole run from its start (``run()`` after ``reset()``). Anything else (``kalman``, ``qp``, a logged world,
``step(targets=)``) runs the Python loop, and ``FleetLoop(engine="python")`` forces it. A step whose plan is
not finite is left to the Python loop, which then runs the whole run again from its start.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.backends.dp import _DELTA_PLUS, _FOV_MAX, _FOV_MIN
from vsmpc.engine.state import I_LA, I_S_NCELLS, I_S_TARGET, N_ISTATE
from vsmpc.fleet.kernels import GREEDY_A, LOOKAHEAD_A, PAPER_A, ROUND_ROBIN_A, forced_windows, run_steps
from vsmpc.limits import FORCED_TABLE_BYTES

FloatArray = NDArray[np.float64]

_CODES = {"paper": PAPER_A, "greedy": GREEDY_A, "round-robin": ROUND_ROBIN_A, "lookahead": LOOKAHEAD_A}
"""The assignments' codes in the kernels."""


class CompiledFleet:
    """The compiled engine of one :class:`~vsmpc.fleet.loop.FleetLoop` (its constants built once)."""

    def __init__(self, loop: Any) -> None:
        f, a = loop.fleet, loop.assignment
        nc, nr, nl, n = f.n_cameras, f.n_robots, f.n_landmarks, loop.horizon
        self.loop = loop
        self.code = _CODES[loop.assignment_name]
        est = loop.estimator
        ctrl0 = loop.controllers[0][0]
        pred = ctrl0.problem._predict
        if pred.operator:
            ops = np.stack([op for _, _, op in pred._groups])
            powers = np.stack([pw[:, 0, 0] for _, pw, _ in pred._groups])
            groups = np.zeros(nr, dtype=np.int64)
            for g, (idx, _, _) in enumerate(pred._groups):
                groups[idx] = g
        else:
            ops, powers, groups = np.zeros((1, n, n)), np.zeros((1, n)), np.zeros(nr, dtype=np.int64)
        b0 = ctrl0.backend
        vec = np.stack([np.stack([row[lm].backend._vec for lm in range(nl)]) for row in loop.controllers])
        num = np.stack([np.stack([row[lm].backend._num for lm in range(nl)]) for row in loop.controllers])
        same_boxes = (  # a camera whose field of view and δ⁺ are camera 0's shares the robots' δ⁺ boxes
            (vec[:, :, _FOV_MIN] == vec[0, 0, _FOV_MIN]).all(axis=-1)
            & (vec[:, :, _FOV_MAX] == vec[0, 0, _FOV_MAX]).all(axis=-1)
            & (num[:, :, _DELTA_PLUS] == num[0, 0, _DELTA_PLUS])
        )
        self.mpc = (vec, num, b0._axes, b0._work, bool(pred.operator), ops, powers, groups, same_boxes)
        self._forced: FloatArray | None = None
        """The robots' prediction's forced part at every step (:func:`forced_windows`; None until the first run,
        an empty array when it is not kept)."""
        cams = loop.models.cameras
        sensors = [row[0] for row in loop.models.sensors]
        self.consts = (
            float(f.tau),
            int(n),
            loop.desired,
            np.asarray(loop.models.robots.gains, dtype=float),
            np.array([c.velocity_min for c in cams], dtype=float),
            np.array([c.velocity_max for c in cams], dtype=float),
            np.array([s.sigma for s in sensors], dtype=float),
            np.array([s.fov_min for s in sensors], dtype=float),
            np.array([s.fov_max for s in sensors], dtype=float),
            loop.landmark_positions,
            np.stack(loop._viewpoints),
            est._threshold_views.copy(),
            est._growth_views.copy(),
            est.growth_cameras.copy(),
            est.growth_robots.copy(),
        )
        # the searches: per camera, over its share (look-ahead) or its whole view (the others)
        searches = a.share_searches if self.code == LOOKAHEAD_A else a.searches
        self.search_on = searches[0] is not None
        own = a.own if self.code == LOOKAHEAD_A else a.viewpoints
        views = np.zeros((nc, nl, 2, 2))
        for c in range(nc):
            for lm in range(nl):
                views[c, lm, 0], views[c, lm, 1] = own[c][lm].landmark, own[c][lm].centre
        half = np.array([own[c][0].half_view for c in range(nc)], dtype=float)
        if self.search_on:
            s_half = np.array([s.half_view for s in searches], dtype=float)
            cell = np.array([s.cell for s in searches], dtype=float)
            s0 = searches[0]
            after, reach, learn = int(s0.after), float(s0.reach), bool(s0.learn)
        else:
            s_half, cell, after, reach, learn = np.zeros((nc, 2)), np.zeros((nc, 2)), 0, 0.0, False
        if self.code in (LOOKAHEAD_A, ROUND_ROBIN_A):
            size = max(t.size for t in a.targets)
            share = np.full((nc, size), -1, dtype=np.int64)
            for c, t in enumerate(a.targets):
                share[c, : t.size] = t
            share_n = np.array([t.size for t in a.targets], dtype=np.int64)
        else:
            share, share_n = np.zeros((nc, 1), dtype=np.int64), np.ones(nc, dtype=np.int64)
        if self.code == LOOKAHEAD_A:
            pols = a.policies
            step_length = np.array([p.step_length for p in pols], dtype=float)
            la = (
                np.array([p.margin for p in pols], dtype=float),
                np.array([p.cell_steps for p in pols], dtype=float),
                float(pols[0].settle),
                float(pols[0].alpha),
                int(pols[0].urgent),
                pols[0]._table[0],
                pols[0]._table[1],
            )
        else:
            from vsmpc.controllers.routes import permutation_table

            perms, counts = permutation_table(0)
            step_length = np.zeros((nc, 2))
            la = (np.zeros(nc), np.zeros(nc), 0.0, 0.0, 0, perms, counts)
        self.select = (views, half, step_length, s_half, cell, after, reach, learn, share, share_n, *la)
        import numba

        self._cells = numba.typed.List([np.zeros((1, 2)) for _ in range(nc)])
        """Each camera's search cells (a kernel's table, written when a search phase starts and read only during
        one: a run starts none, so no run reads another's)."""

    def run(self, progress: Any = None, chunk: int | None = None) -> bool:
        """Run the loop's whole run from its observed start (step 0) into its log, ``chunk`` steps a call of the
        kernel (default: the run, or 100 with ``progress``, called after each step of a chunk); False (nothing
        changed that a reset does not restore) when a step's plan is not finite: the Python loop then runs it."""

        loop = self.loop
        f, est, w = loop.fleet, loop.estimator, loop.world
        nc = f.n_cameras
        k_steps = loop.steps
        istate = np.zeros((nc, N_ISTATE), dtype=np.int64)
        istate[:, I_LA] = -1
        istate[:, I_S_NCELLS] = -1
        istate[:, I_S_TARGET] = -1  # no search target yet (Search.target None)
        fstate = np.zeros((nc, 4))
        state = (
            w.cameras.copy(),
            w.robots.copy(),
            est.cameras_model.copy(),
            est.robots_model.copy(),
            np.asarray(est.p_cameras, dtype=float).copy(),
            np.asarray(est.p_robots, dtype=float).copy(),
            np.asarray(est.seen_cameras, dtype=bool).copy(),
            np.asarray(est.seen_robots, dtype=bool).copy(),
            np.array(loop.landmark, dtype=np.int64),
            np.full(nc, -1, dtype=np.int64),  # the targets of the last step
            np.zeros(nc, dtype=np.int64),  # round-robin positions
        )
        noise = (w._n_cameras, w._n_robots, loop.noise.landmark_measurements, loop.noise.robot_measurements)
        lg = loop._log
        log = (
            lg["cameras"], lg["cameras_model"], lg["u_cameras"], lg["robots"], lg["robots_model"],
            lg["uncertainty"], lg["uncertainty_views"], lg["uncertainty_predicted"], lg["covariance"],
            lg["assigned"], lg["landmark_used"], lg["seen_landmarks"], lg["seen_robots"],
            lg["measurement_landmarks"], lg["measurement_robots"], lg["measurement_sigma"],
            lg["solve_time"], lg["solver_status"], lg["violation"], lg["search"],
        )  # fmt: skip
        if self._forced is None:
            self._forced = _forced_table(loop.desired, k_steps, self.consts[1], self.mpc)
        if chunk is None:
            chunk = 100 if progress is not None else k_steps
        k = 0
        while k < k_steps:
            end = min(k_steps, k + chunk)
            failed = run_steps(k, end, k_steps, self.code, self.search_on, istate, fstate, self._cells, state,
                               noise, self.consts, self.select, self.mpc, self._forced, log)  # fmt: skip
            if failed >= 0:
                return False
            if progress is not None:
                for j in range(k, end):
                    progress(j)
            k = end
        cams, robots, cm, rm, p_cam, p_rob, seen_c, seen_r, landmark, targets, _ = state
        w.cameras, w.robots = cams, robots
        est.cameras_model, est.robots_model, est.p_cameras, est.p_robots = cm, rm, p_cam, p_rob
        est.seen_cameras, est.seen_robots = seen_c, seen_r
        loop.landmark, loop.targets, loop.k = [int(v) for v in landmark], [int(v) for v in targets], k_steps
        return True


def _forced_table(desired: FloatArray, steps: int, horizon: int, mpc: tuple) -> FloatArray:
    """The forced part of the robots' operator prediction at every step k of a run, (K, N, N_r, 2)
    (:func:`~vsmpc.fleet.kernels.forced_windows`): it depends on the desired
    paths alone, so every run of the loop shares it, and a step adds only the robots' models
    (:func:`~vsmpc.engine.prediction.start_prediction`, the same sum as the whole prediction). Empty (each step
    computes it) with the recursion, or past :data:`vsmpc.limits.FORCED_TABLE_BYTES`."""
    operator, ops, groups = mpc[4], mpc[5], mpc[7]
    nr = desired.shape[1]
    if not operator or steps * horizon * nr * 2 * 8 > FORCED_TABLE_BYTES:
        return np.empty((0, horizon, nr, 2))
    table = np.empty((steps, horizon, nr, 2))
    forced_windows(desired, ops, groups, table)
    return table
