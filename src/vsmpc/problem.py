"""The MPC problem (13)–(16), (21), built once per scenario and horizon; each step updates vectors.

Decision variables are the camera velocities u_c(t_k … t_{k+N−1}) (6); the camera model moves as
c_n = c_m(t_k) + τ Σ_{l<n} u_l (4), (7). With s* = 0 the cost (14) is, per axis::

    J = Σ_{n=1..N} [(c_n − m)² + Σ_i (r_im(t_{k+n}) − c_n)²]
      = Σ_n [(N_r+1) c_n² − 2 c_n (m + Σ_i r_im,n) + m² + Σ_i r_im,n²],

so its Hessian in c is the constant 2(N_r+1) I and only the linear term moves with the robots'
predicted models. The boxes (21) on s_0m = c_m − m and s_im = r_im − c_m (15) are bounds on c_n:
target 0: m + s_min − δ_0 ≤ c_n ≤ m + s_max + δ_0; robot i: r_im,n − s_max − δ_i ≤ c_n ≤ r_im,n − s_min + δ_i.
Cost, boxes and (16) are all per axis: the problem splits exactly into an x and a y problem.

:meth:`MPCProblem.update` returns the vectors of one step as :class:`StepData`; every backend
takes the same problem and data and returns a :class:`~vsmpc.solution.Solution`, whose residuals
:meth:`MPCProblem.evaluate` recomputes on the paper's formulation.

This is the paper's problem. A model beyond the paper's adds a :class:`~vsmpc.models.vehicle.ProblemPart`
(its decision variables, rows, costs and bounds: a double integrator's velocity states, an altitude
the MPC chooses), which the problem sums into its cost, its boxes and its bound violations; the
paper's models add none, and then :attr:`MPCProblem.chain` says the problem is the per-axis chain
that ``dp``, ``cobyla`` and the paper's ``qp`` solve.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc import dynamics
from vsmpc.models import camera_model, robot_model, sensor_model
from vsmpc.models.vehicle import CameraModel, Plan, ProblemPart, RobotModel, SensorModel
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]

VIOLATION_TOL = 1e-9
"""Box violation [m] below which a plan counts as satisfying (21)."""


@dataclass(frozen=True)
class StepData:
    """The vectors of one MPC step.

    Attributes:
        k: step index.
        selected: the target j selected by (20).
        camera_model: c_m(t_k) [m], (2,).
        robots_pred: predicted robot models r_im(t_{k+1..k+N}) [m], (N, N_r, 2).
        lower, upper: bounds of the boxes (21) on c_n for every target [m], (N_r+1, N, 2).
        linear: linear term of the per-axis cost, −2 (m + Σ_i r_im,n), (N, 2).
        constant: the constant of J (both axes).
        others_lower, others_upper: intersection of the non-selected targets' boxes [m], (N, 2)
            each (±inf with a single target).
        others_active: per axis, whether some non-selected (δ⁺) box can cut the camera's
            reachable set; when not, the backends drop those boxes exactly.
        state: the on-board states at t_k by log-array name (a double integrator's velocity, a chosen
            altitude: the boxes are then those at the nominal view and a part widens them), which the
            models' parts read; empty for the paper's models.
    """

    k: int
    selected: int
    camera_model: FloatArray
    robots_pred: FloatArray
    lower: FloatArray
    upper: FloatArray
    linear: FloatArray
    constant: float
    others_lower: FloatArray
    others_upper: FloatArray
    others_active: NDArray[np.bool_]
    state: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Evaluation:
    """Residuals of a plan on the paper's formulation.

    Attributes:
        objective: J of (14) [m²].
        violation: L1 violation of all boxes (21), summed over targets, steps and axes [m].
        bound_violation: largest violation of the velocity bounds (16) [m/s].
    """

    objective: float
    violation: float
    bound_violation: float


def tolerances(selected: int, n_targets: int, delta_minus: float, delta_plus: float) -> FloatArray:
    """Eq. (22): δ_j = δ⁻ for the selected target, δ⁺ for all others."""
    delta = np.full(n_targets, delta_plus)
    delta[selected] = delta_minus
    return delta


def penalty_weight(s: Scenario, horizon: int) -> float:
    """W of the exact L1 penalty (docs/interpretation.md §7), when the scenario says ``"auto"``.

    A box multiplier of the hard problem holds back at most the whole cost gradient along the
    horizon chain, ``Σ_n |∂J/∂c_n|`` ≤ 2 (N_r+1) N D, with D a bound on the distance between the
    camera and the mean of the targets. We take D as the extent of the scenario (camera, landmark,
    desired paths over the run) plus the widest box, and W = max(1e3, 2 · 2 (N_r+1) N D): twice
    that bound, and never below 1e3, enough for the paper's scenario. A test checks the soft and hard QPs agree.
    """
    if s.solver.penalty_weight != "auto":
        return float(s.solver.penalty_weight)
    table = dynamics.desired_table(tuple(r.trajectory for r in s.robots), s.tau, s.steps + horizon)
    pts = np.concatenate([table.reshape(-1, 2), [s.camera.position, s.landmark]])
    extent = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
    widest = max(abs(s.tolerance.delta_plus), abs(s.tolerance.delta_minus)) + float(
        np.max(np.subtract(s.sensor.fov_max, s.sensor.fov_min))
    )
    return max(1e3, 4.0 * (s.n_robots + 1) * horizon * (extent + widest))


SERIAL_DOT_SIZE = 4096
"""Largest arrays (elements) whose dot product is BLAS's: OpenBLAS runs one on the calling thread up
to 10 000 elements and splits it over threads above, which would make the rounding depend on the
machine's thread settings. Larger arrays are summed in order by a compiled loop (no BLAS)."""


def _dot(x: FloatArray, y: FloatArray) -> float:
    """Σ x·y, independent of BLAS threads (see :data:`SERIAL_DOT_SIZE`)."""
    if x.size <= SERIAL_DOT_SIZE:
        return float(np.vdot(x, y))
    from vsmpc.compiled import dot  # numba loads only for large problems

    return float(dot(np.ascontiguousarray(x), np.ascontiguousarray(y)))


class MPCProblem:
    """The MPC of one scenario at one horizon N: constant matrices, per-step vectors.

    Args:
        camera, robots, sensor: the runtime models (default: built from the scenario).
    """

    def __init__(
        self,
        scenario: Scenario,
        horizon: int,
        camera: CameraModel | None = None,
        robots: RobotModel | None = None,
        sensor: SensorModel | None = None,
    ) -> None:
        s = scenario
        self.scenario = s
        self.camera: CameraModel = camera if camera is not None else camera_model(s)
        """The camera's vehicle model: its bounds (16) and its positions over the horizon (4)."""
        self.horizon = n = int(horizon)
        self.tau = s.tau
        self.n_robots = s.n_robots
        self.n_targets = s.n_robots + 1
        self.landmark = np.array(s.landmark, dtype=float)
        self.u_min = self.camera.command_min
        """Bounds of the decision variables (the camera's commands: [m/s] for the paper's), (2,)."""
        self.u_max = self.camera.command_max
        self.fov_min = np.array(s.sensor.fov_min, dtype=float)
        self.fov_max = np.array(s.sensor.fov_max, dtype=float)
        self.delta_minus = s.tolerance.delta_minus
        self.delta_plus = s.tolerance.delta_plus
        self.hessian = 2.0 * self.n_targets
        """Per-axis Hessian of J in c, a multiple of the identity: 2 (N_r+1)."""
        self.weight = penalty_weight(s, n)
        self.steps_ahead = np.arange(1, n + 1, dtype=float)
        self._lm_lo = self.landmark + self.fov_min
        self._lm_hi = self.landmark + self.fov_max
        self._lm_sq = n * float(np.dot(self.landmark, self.landmark))
        self.robots: RobotModel = robots if robots is not None else robot_model(s)
        """The robots' vehicle model: their predicted models over the horizon under their law."""
        self.sensor: SensorModel = sensor if sensor is not None else sensor_model(s)
        """The sensor model: its view, and what it adds to the problem."""
        self._predict = self.robots.predictor(n)
        self.parts: tuple[ProblemPart, ...] = tuple(
            part for part in (self.camera.problem_part(n), self.sensor.problem_part(n)) if part is not None
        )
        """What the models add to the problem (none for the paper's)."""
        self.chain = self.camera.chain and not self.parts
        """True for the paper's problem, a per-axis chain of positions with bounded increments and fixed
        boxes, which ``dp``, ``cobyla`` and the paper's ``qp`` solve; False when a model adds to it (only the
        dense QP, :mod:`vsmpc.backends.qp_dense`, solves it)."""
        reach = self.camera.reach(n)
        self._reach = None if reach is None or any(part.widens for part in self.parts) else reach
        """The camera's reachable set n steps ahead, as offsets from c_m(t_k) (None: not known, every
        non-selected box is kept)."""

    # ------------------------------------------------------------------ prediction
    def predict_robots(
        self,
        robots_model: FloatArray,
        desired_window: FloatArray,
        out: FloatArray | None = None,
        state: Mapping[str, Any] | None = None,
    ) -> FloatArray:
        """r_im(t_{k+1..k+N}), (N, N_r, 2), from r_im(t_k) (N_r, 2) and r*(t_{k..k+N−1}) (the robot
        model's; unicycles also need their headings in ``state``), written into ``out`` when given."""
        return self._predict(robots_model, desired_window, out, state)

    def camera_positions(
        self, camera_model: FloatArray, u: FloatArray, state: Mapping[str, Any] | None = None
    ) -> FloatArray:
        """c_m(t_{k+1..k+N}) = A c_m(t_k) + B u, eqs (4), (7) (the camera model's); ``u`` (N, 2) → (N, 2)."""
        return self.camera.positions(camera_model, u, state or {})

    # ------------------------------------------------------------------ step vectors
    def update(
        self,
        k: int,
        camera_model: FloatArray,
        robots_model: FloatArray,
        selected: int,
        desired_window: FloatArray,
        state: Mapping[str, Any] | None = None,
    ) -> StepData:
        """The vectors of step k for the selected target (20), with tolerances (22); ``state`` the
        on-board states at t_k (the models beyond the paper's read theirs)."""
        state = {} if state is None else state
        pred = self.predict_robots(robots_model, desired_window, state=state)
        n = self.horizon
        delta = tolerances(selected, self.n_targets, self.delta_minus, self.delta_plus)  # (22)
        # boxes (21) as bounds on c_n: landmark m + s_min − δ_0 ≤ c_n ≤ m + s_max + δ_0,
        # robot i r_im,n − s_max − δ_i ≤ c_n ≤ r_im,n − s_min + δ_i
        lower = np.empty((self.n_targets, n, 2))
        upper = np.empty((self.n_targets, n, 2))
        lower[0] = self._lm_lo - delta[0]
        upper[0] = self._lm_hi + delta[0]
        robots_t = pred.transpose(1, 0, 2)  # (N_r, N, 2)
        np.subtract(robots_t, self.fov_max, out=lower[1:])
        lower[1:] -= delta[1:, None, None]
        np.subtract(robots_t, self.fov_min, out=upper[1:])
        upper[1:] += delta[1:, None, None]
        total = pred.sum(axis=1)
        total += self.landmark
        constant = self._lm_sq + _dot(pred, pred)
        # Non-selected boxes can be active only if they cut the camera's reachable set.
        if self.n_targets > 1:
            lo_o = np.delete(lower, selected, axis=0).max(axis=0)
            hi_o = np.delete(upper, selected, axis=0).min(axis=0)
            if self._reach is None:  # the reachable set is not known from c_m(t_k) alone
                active = np.ones(2, dtype=bool)
            else:
                reach_lo, reach_hi = self._reach
                active = ((lo_o > camera_model + reach_lo) | (hi_o < camera_model + reach_hi)).any(axis=0)
        else:
            lo_o, hi_o = np.full((n, 2), -np.inf), np.full((n, 2), np.inf)
            active = np.zeros(2, dtype=bool)
        return StepData(
            k=k,
            selected=selected,
            camera_model=np.asarray(camera_model, dtype=float),
            robots_pred=pred,
            lower=lower,
            upper=upper,
            linear=-2.0 * total,
            constant=constant,
            others_lower=lo_o,
            others_upper=hi_o,
            others_active=active,
            state=state,
        )

    # ------------------------------------------------------------------ the parts' terms
    def default_plan(self) -> dict[str, FloatArray]:
        """The parts' planned inputs when a backend gives none (zeros)."""
        out: dict[str, FloatArray] = {}
        for part in self.parts:
            out.update(part.default_plan())
        return out

    def widening(self, data: StepData, plan: Plan) -> FloatArray | None:
        """How much every box widens on each side at the plan, (N, 2), or None (the paper's boxes)."""
        out = None
        for part in self.parts:
            w = part.widening(data, plan)
            if w is not None:
                out = w if out is None else out + w
        return out

    def parts_cost(self, data: StepData, plan: Plan) -> float:
        """What the parts add to J (0 for the paper's problem)."""
        total = 0.0
        for part in self.parts:
            total += part.cost(data, plan)
        return total

    def fast_evaluate(self, data: StepData, c: FloatArray, plan: Plan | None = None) -> tuple[float, float]:
        """(J, L1 violation of (21)) of the camera positions ``c`` (N, 2) from the step's vectors.

        J = Σ_axes ½ 2(N_r+1) ``|c|²`` + linear·c + constant, and the violation of the non-selected
        boxes counted only on axes where they can be active (elsewhere they contain the reachable
        set, so it is exactly 0 for a plan within the bounds (16)). Equal to :meth:`evaluate`
        up to rounding (a test checks it).
        """
        obj = 0.5 * self.hessian * _dot(c, c) + _dot(data.linear, c) + data.constant
        sel = data.selected
        wide = self.widening(data, plan or {})
        if wide is not None:
            obj += self.parts_cost(data, plan or {})
            lo_all, hi_all = data.lower - wide[None], data.upper + wide[None]
        else:
            lo_all, hi_all = data.lower, data.upper
        viol = float(np.maximum(lo_all[sel] - c, 0.0).sum() + np.maximum(c - hi_all[sel], 0.0).sum())
        if data.others_active.any():
            lo, hi = np.delete(lo_all, sel, axis=0), np.delete(hi_all, sel, axis=0)
            ex = np.maximum(lo - c, 0.0) + np.maximum(c - hi, 0.0)
            viol += float(ex[..., data.others_active].sum())
        return obj, viol

    # ------------------------------------------------------------------ residuals
    def evaluate(self, data: StepData, u: FloatArray, plan: Plan | None = None) -> Evaluation:
        """J (14), L1 box violation (21) and bound violation (16) of the plan ``u`` (N, 2) (and of the
        parts' planned inputs ``plan``)."""
        plan = plan or {}
        c = self.camera_positions(data.camera_model, u, data.state)
        objective = float(
            np.sum((c - self.landmark) ** 2) + np.sum((data.robots_pred - c[:, None, :]) ** 2)
        ) + self.parts_cost(data, plan)
        wide = self.widening(data, plan)
        lo, hi = (data.lower, data.upper) if wide is None else (data.lower - wide[None], data.upper + wide[None])
        excess = np.maximum(lo - c[None], 0.0) + np.maximum(c[None] - hi, 0.0)
        bound = float(max(np.max(self.u_min - u, initial=0.0), np.max(u - self.u_max, initial=0.0)))
        for part in self.parts:
            bound = max(bound, part.bound_violation(data, u, plan))
        return Evaluation(
            objective=objective,
            violation=float(excess.sum()),
            bound_violation=bound,
        )
