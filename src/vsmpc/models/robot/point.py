"""The paper's robots: points with velocity input, ṙ_i = u_i + n_i (1), and the law (8).

u_i = k_i (r_i* − r_im), with no feed-forward (docs/interpretation.md §9). The noise is n_i = σ_i z
per axis, so a position drifts by τ²σ_i² I per step: the per-axis Kalman filter applies, and σ_i
is the bound of (18) and (25). Over a horizon the models' prediction under (8) is the closed form
r_m(t_{k+n}) = a^n r_m(t_k) + Σ_{l<n} a^{n−1−l} b r*(t_{k+l}), a = 1 − τk, b = τk
(:func:`vsmpc.dynamics.robot_prediction_operator`), or its compiled recursion for large problems.
No state beyond the positions, nothing added to the MPC problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc import dynamics
from vsmpc.models.spec import BaseSpec, Robot, ScenarioView, State, Vec2, read_robot, write_robot
from vsmpc.tables import Table
from vsmpc.trajectories import Trajectory

FloatArray = NDArray[np.float64]

OPERATOR_MAX_SIZE = 2**16
"""Largest N²·2N_r for which robot predictions use the closed-form N×N operator (a BLAS product).

Up to this size the product runs on the calling thread (OpenBLAS threads a product only above
4·65 536 multiply-adds), and it is faster than a loop in Python; above it, predictions use the
compiled recursion :func:`vsmpc.compiled.point_prediction` (O(N·N_r), no BLAS). Either way the
result does not depend on the machine's thread settings."""


@dataclass(frozen=True, eq=False)
class PointRobots:
    """The runtime model (:class:`~vsmpc.models.vehicle.RobotModel`)."""

    tau: float
    gains: FloatArray
    start: FloatArray
    sigmas: FloatArray
    name: str = "point"
    isotropic = True
    input_array = None

    def start_state(self) -> dict[str, Any]:
        return {}

    def control(self, desired: FloatArray, models: FloatArray, state: State | None = None) -> FloatArray:
        return dynamics.robot_control(self.gains, desired, models)

    def step(
        self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None, state: State | None = None
    ) -> FloatArray:
        return dynamics.step(x, u, self.tau, noise)

    def advance(self, state: State, u: FloatArray, noise: FloatArray | None = None) -> dict[str, Any]:
        return {}

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """n_i = σ_i z per axis, (K, N_r, 2)."""
        return self.sigmas[None, :, None] * standard

    def process_covariance(self, state: State) -> FloatArray:
        """τ²σ_i² I per robot, (N_r, 2, 2)."""
        return (self.tau**2 * self.sigmas**2)[:, None, None] * np.eye(2)

    def nominal(self, desired: FloatArray) -> FloatArray:
        """:func:`dynamics.nominal_loop`, bit for bit, by the compiled recursion of the predictions."""
        from vsmpc.compiled import point_prediction

        out = np.empty_like(desired)
        if out.shape[0]:
            out[0] = self.start
            point_prediction(self.start, np.ascontiguousarray(desired[:-1]), self.gains, self.tau, out[1:])
        return out

    def predictor(self, horizon: int) -> PointPredictor:
        return PointPredictor(self.tau, self.gains, int(horizon))


class PointPredictor:
    """The robots' models under (8) over N steps: the closed-form operator
    (:func:`dynamics.robot_prediction_operator`, one per distinct gain) up to
    :data:`OPERATOR_MAX_SIZE`, the compiled step-by-step recursion above it.

    ``predictor(robots_model, desired_window, out=None)`` writes into ``out`` (N, N_r, 2) when
    given: the MPC's step then allocates nothing for its predictions."""

    def __init__(self, tau: float, gains: FloatArray, horizon: int) -> None:
        self.tau, self.gains, self.horizon, self.n_robots = tau, gains, horizon, gains.size
        self.operator = horizon * horizon * 2 * self.n_robots <= OPERATOR_MAX_SIZE
        """Whether the closed-form operator is used (else the recursion)."""
        self._groups = []
        if self.operator:
            for g in np.unique(gains):
                idx = np.flatnonzero(gains == g)
                powers, op = dynamics.robot_prediction_operator(horizon, tau, float(g))
                self._groups.append((idx, powers[:, None, None], op))
        self._one_gain = len(self._groups) == 1
        self._free = np.empty((horizon, self.n_robots, 2))

    def __call__(
        self,
        robots_model: FloatArray,
        desired_window: FloatArray,
        out: FloatArray | None = None,
        state: State | None = None,
    ) -> FloatArray:
        n = self.horizon
        if out is None:
            out = np.empty((n, self.n_robots, 2))
        if not self.operator:
            from vsmpc.compiled import point_prediction  # imported on first use: numba loads only when needed

            point_prediction(robots_model, desired_window, self.gains, self.tau, out)
        elif self._one_gain:
            _, powers, op = self._groups[0]
            np.matmul(op, desired_window.reshape(n, -1), out=out.reshape(n, -1))
            np.multiply(powers, robots_model, out=self._free)
            out += self._free
        else:
            for idx, powers, op in self._groups:
                window = desired_window[:, idx, :].reshape(n, -1)
                forced = (op @ window).reshape(n, idx.size, 2)
                out[:, idx, :] = powers * robots_model[idx][None] + forced
        return out


class _Spec(BaseSpec):
    def read(self, table: Table, *, trajectory: Trajectory, position: Vec2, **common: Any) -> Robot:
        return read_robot(table, self.name, trajectory, position)

    def write(self, record: Robot) -> dict[str, Any]:
        return write_robot(record)

    def build(self, scenario: ScenarioView) -> PointRobots:
        rs = scenario.robots
        return PointRobots(
            scenario.tau,
            np.array([r.gain for r in rs]),
            np.array([r.position for r in rs], dtype=float),
            np.array([r.sigma for r in rs]),
        )


MODEL = _Spec(kind="robot", name="point", summary="the paper's robots: points with velocity input and the law (8)")
