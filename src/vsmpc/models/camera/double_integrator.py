"""A camera that cannot change its velocity at once: state (c, v), input the acceleration a.

``[camera] model = "double-integrator"`` with ``acceleration_min``, ``acceleration_max`` [m/s²]
and ``velocity`` = v(t0) [m/s] (docs/interpretation.md §13):

- **Dynamics**: exact zero-order hold over a step, v ← v + τ a, c ← c + τ (v + τ/2 a) + τ n_c. The
  velocity bounds (16) bound the *velocity state*; the MPC plans accelerations a⁻ ≤ a ≤ a⁺, and
  :meth:`DoubleIntegratorCamera.actuate` clips the applied one to what keeps v(t_{k+1}) within (16).
- **Noise**: a velocity disturbance (wind), as the paper's n_c, σ_c in m/s: the camera's position
  uncertainty then still grows as (18), so (23)–(26) keep their meaning.
- **Extra state**: v, known on board (the UAV's odometry): ``camera_velocity`` in the Measurement
  and the log; the applied accelerations are ``camera_acceleration``.
- **MPC**: a part that bounds the planned velocities by (16), and in the dense QP
  (:mod:`vsmpc.backends.qp_dense`) the positions and velocities of each axis as variables, with
  the hold as equality rows and the accelerations as differences of velocities (well conditioned,
  where the accelerations themselves span five orders of magnitude in the Hessian). ``dp`` and
  ``cobyla`` solve the paper's chain only and refuse it.
- **Horizon (27)**: the least number of steps that carries the camera across d_max from rest with
  its slowest acceleration and velocity bounds (:func:`steps_to_cross`); it need not stop at the end.
- **Baselines**: they command the acceleration towards their full-speed velocity.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc import dynamics
from vsmpc.errors import InputError
from vsmpc.limits import MAX_HORIZON, MAX_SPEED, check_number
from vsmpc.models.camera import slowest_speed
from vsmpc.models.spec import (
    BaseSpec,
    Camera,
    LogArray,
    Panel,
    ScenarioView,
    State,
    Vec2,
    read_camera,
    write_camera,
)
from vsmpc.models.vehicle import DenseQP, PartBase, Plan, ProblemPart
from vsmpc.tables import Table

FloatArray = NDArray[np.float64]
MAX_ACCELERATION = 1e4
"""Largest magnitude of an acceleration bound [m/s²]."""
SETTLE_STEPS = 5.0
"""The look-ahead's ``settle`` for this camera [steps] (tuned: see :attr:`DoubleIntegratorCamera.settle_steps`)."""
VELOCITY, ACCELERATION = "camera_velocity", "camera_acceleration"
"""Its log arrays: the velocity state v(t_k) and the applied acceleration."""


@dataclass(frozen=True)
class DoubleIntegrator:
    """The model's settings (the keys of its ``[camera]`` table).

    Attributes:
        acceleration_min, acceleration_max: a⁻, a⁺ per axis [m/s²].
        velocity: v(t0) [m/s], within (16).
    """

    acceleration_min: Vec2
    acceleration_max: Vec2
    velocity: Vec2 = (0.0, 0.0)


def steps_to_cross(distance: float, tau: float, speed: float, acceleration: float, limit: int = MAX_HORIZON + 1) -> int:
    """The least n such that a double integrator from rest, at most ``acceleration`` [m/s²] and
    ``speed`` [m/s], covers ``distance`` [m] in n steps of τ (at most ``limit``).

    Accelerating as hard as the bounds allow covers the most ground in every step, so flying that
    profile and counting its steps gives the least n."""
    x = v = 0.0
    for n in range(1, limit + 1):
        a = min(acceleration, (speed - v) / tau)
        x += tau * v + 0.5 * tau * tau * a
        v += tau * a
        if x >= distance - 1e-12:
            return n
    return limit


@dataclass(frozen=True, eq=False)
class DoubleIntegratorCamera:
    """The runtime model (:class:`~vsmpc.models.vehicle.CameraModel`).

    The velocity over a step, v + τ/2 a, is what :meth:`step` (the single integrator's (1)) takes, so
    the world and the estimator move c as for the paper's camera.
    """

    tau: float
    velocity_min: FloatArray
    velocity_max: FloatArray
    start: FloatArray
    command_min: FloatArray
    command_max: FloatArray
    start_velocity: FloatArray
    sigma: float
    name: str = "double-integrator"
    settle_steps = SETTLE_STEPS
    """Steps the MPC takes beyond a leg's time-optimal flight to centre the target (the look-ahead's
    ``settle``; tuned on seeds 0–119 of ``agile-uav``: docs/interpretation.md §12)."""
    chain = False
    velocity_input = False
    input_array = ACCELERATION
    qp_states = ("c", "v")

    def start_state(self) -> dict[str, Any]:
        return {VELOCITY: self.start_velocity.copy()}

    def _velocity(self, state: State) -> FloatArray:
        v = state.get(VELOCITY)
        return self.start_velocity if v is None else np.asarray(v)

    def actuate(self, state: State, command: FloatArray) -> tuple[FloatArray, dict[str, Any], FloatArray]:
        velocity = self._velocity(state)
        lo = np.maximum(self.command_min, (self.velocity_min - velocity) / self.tau)
        hi = np.minimum(self.command_max, (self.velocity_max - velocity) / self.tau)
        a = np.minimum(np.maximum(command, lo), hi)
        nxt = np.clip(velocity + self.tau * a, self.velocity_min, self.velocity_max)
        return velocity + 0.5 * self.tau * a, {VELOCITY: nxt}, a

    def step(self, x: FloatArray, velocity: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        return dynamics.step(x, velocity, self.tau, noise)

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        return self.sigma * standard

    def velocities(self, v0: FloatArray, a: FloatArray) -> FloatArray:
        """v(t_{k+1..k+N}) = v(t_k) + τ Σ_{l≤n} a_l, (N, 2)."""
        return v0 + self.tau * np.cumsum(a, axis=0)

    def positions(self, x0: FloatArray, u: FloatArray, state: State) -> FloatArray:
        v0 = self._velocity(state)
        v_next = self.velocities(v0, u)
        mean = 0.5 * (np.concatenate([v0[None], v_next[:-1]]) + v_next)  # v + τ/2 a
        return x0 + self.tau * np.cumsum(mean, axis=0)

    def reach(self, horizon: int) -> None:
        """The reachable set depends on the velocity: none given (the non-selected boxes are all kept)."""
        return None

    def command_towards(self, velocity: FloatArray, state: State) -> FloatArray:
        """The acceleration towards ``velocity``, a = clip((u − v)/τ, a⁻, a⁺)."""
        return np.clip((velocity - self._velocity(state)) / self.tau, self.command_min, self.command_max)

    def leg_steps(
        self, here: FloatArray, places: FloatArray, half_view: FloatArray, settle: float, state: State
    ) -> tuple[FloatArray, FloatArray]:
        """The time-optimal flight under the acceleration and velocity bounds, per axis, to stop with the
        place in view: from the current velocity v for the first leg, from rest between places
        (:func:`vsmpc.controllers.routes.accel_legs`; docs/interpretation.md §12)."""
        from vsmpc.controllers.routes import accel_legs

        speed, accel = self._leg_bounds
        v = np.asarray(self._velocity(state), dtype=float)
        return accel_legs(here, v, places, half_view, speed, accel, self.tau, settle)

    @functools.cached_property
    def _leg_bounds(self) -> tuple[FloatArray, FloatArray]:
        """The smaller magnitude of each pair of velocity and acceleration bounds per axis (made once)."""
        return np.minimum(-self.velocity_min, self.velocity_max), np.minimum(-self.command_min, self.command_max)

    def problem_part(self, horizon: int) -> ProblemPart:
        return _VelocityBounds(self)

    # the dense QP: per axis positions c and velocities v, the hold as equalities
    def qp_rows(self, qp: DenseQP, axis: int) -> None:
        n = qp.n
        half_sum = 0.5 * self.tau * (np.eye(n) + np.eye(n, k=-1))
        qp.add_rows(("dyn", axis), {("c", axis): qp.diff, ("v", axis): -half_sum})  # = τ/2 v0 (+ c0 on the first)
        qp.add_rows(("acc", axis), {("v", axis): qp.diff})

    def qp_bounds(self, qp: DenseQP, axis: int) -> None:
        n, j = qp.n, qp.col(("v", axis))
        qp.bl[j : j + n], qp.bu[j : j + n] = self.velocity_min[axis], self.velocity_max[axis]
        r = qp.row(("acc", axis))
        qp.bl[r : r + n], qp.bu[r : r + n] = self.tau * self.command_min[axis], self.tau * self.command_max[axis]

    def qp_update(self, qp: DenseQP, axis: int, data: Any) -> None:
        n, c0 = qp.n, float(data.camera_model[axis])
        v0 = float(self._velocity(data.state)[axis])
        r = qp.row(("dyn", axis))
        qp.bl[r : r + n] = qp.bu[r : r + n] = 0.0
        qp.bl[r] = qp.bu[r] = c0 + 0.5 * self.tau * v0
        r = qp.row(("acc", axis))
        qp.bl[r], qp.bu[r] = v0 + self.tau * self.command_min[axis], v0 + self.tau * self.command_max[axis]

    def qp_command(self, qp: DenseQP, axis: int, x: FloatArray, data: Any) -> FloatArray:
        j, v0 = qp.col(("v", axis)), float(self._velocity(data.state)[axis])
        return np.asarray(np.diff(x[j : j + qp.n], prepend=v0) / self.tau)


class _VelocityBounds(PartBase):
    """The MPC part of the double integrator: the planned velocity states within (16)."""

    name = "double-integrator"

    def __init__(self, camera: DoubleIntegratorCamera) -> None:
        self.camera = camera

    def bound_violation(self, data: Any, u: FloatArray, plan: Plan) -> float:
        cam = self.camera
        v = cam.velocities(cam._velocity(data.state), u)
        return max(float(np.max(cam.velocity_min - v, initial=0.0)), float(np.max(v - cam.velocity_max, initial=0.0)))


def _accel_panel(record: Camera) -> Panel:
    di = record.settings
    return Panel(
        "acceleration [m/s²]", "a", "axes", (*di.acceleration_min, *di.acceleration_max), step=True, color="tab:purple"
    )


ARRAYS = (
    LogArray(
        VELOCITY,
        (2,),
        "double-integrator camera only: its velocity state v(t_k) [m/s]",
        "state",
        lambda c: Panel("velocity [m/s]", "v", "axes", (*c.velocity_min, *c.velocity_max)),
    ),
    LogArray(
        ACCELERATION,
        (2,),
        "double-integrator camera only: the acceleration applied over step k [m/s²]",
        "input",
        _accel_panel,
    ),
)


class _Spec(BaseSpec):
    velocity_input = False

    def read(self, table: Table, **common: Any) -> Camera:
        settings = DoubleIntegrator(
            acceleration_min=table.vec2("acceleration_min"),
            acceleration_max=table.vec2("acceleration_max"),
            velocity=table.vec2("velocity", [0.0, 0.0]),
        )
        return read_camera(table, self.name, settings)

    def write(self, record: Camera) -> dict[str, Any]:
        di: DoubleIntegrator = record.settings
        return {
            **write_camera(record),
            "acceleration_min": list(di.acceleration_min),
            "acceleration_max": list(di.acceleration_max),
            "velocity": list(di.velocity),
        }

    def check(self, record: Camera, field: str, scenario: ScenarioView) -> None:
        di = record.settings
        if not isinstance(di, DoubleIntegrator):
            raise InputError(
                f"{field}.acceleration_min",
                None,
                "a double-integrator camera needs acceleration_min and acceleration_max [m/s²]",
            )
        for axis in (0, 1):
            lo = check_number(f"{field}.acceleration_min[{axis}]", di.acceleration_min[axis], limit=MAX_ACCELERATION)
            hi = check_number(f"{field}.acceleration_max[{axis}]", di.acceleration_max[axis], limit=MAX_ACCELERATION)
            if not lo <= -1e-6:
                raise InputError(f"{field}.acceleration_min[{axis}]", lo, "must be < 0 (at most -1e-06)")
            if not hi >= 1e-6:
                raise InputError(f"{field}.acceleration_max[{axis}]", hi, "must be > 0 (at least 1e-06)")
            v = check_number(f"{field}.velocity[{axis}]", di.velocity[axis], limit=MAX_SPEED)
            if not record.velocity_min[axis] <= v <= record.velocity_max[axis]:
                raise InputError(
                    f"{field}.velocity[{axis}]",
                    v,
                    f"must be within the velocity bounds (16) "
                    f"[{record.velocity_min[axis]}, {record.velocity_max[axis]}]",
                )

    def chain_refusal(self, record: Camera) -> str:
        return "the double-integrator camera"

    def build(self, scenario: ScenarioView) -> DoubleIntegratorCamera:
        c = scenario.camera
        di: DoubleIntegrator = c.settings
        return DoubleIntegratorCamera(
            scenario.tau,
            np.array(c.velocity_min, dtype=float),
            np.array(c.velocity_max, dtype=float),
            np.array(c.position, dtype=float),
            np.array(di.acceleration_min, dtype=float),
            np.array(di.acceleration_max, dtype=float),
            np.array(di.velocity, dtype=float),
            c.sigma,
        )

    @staticmethod
    def slowest_acceleration(record: Camera) -> float:
        di: DoubleIntegrator = record.settings
        return min(abs(v) for v in (*di.acceleration_min, *di.acceleration_max))

    def crossing(self, record: Camera, tau: float, distance: float) -> float:
        """The least steps that carry the camera across ``distance`` from rest (:func:`steps_to_cross`)."""
        if not np.isfinite(distance):
            return float(distance)
        return float(steps_to_cross(distance, tau, slowest_speed(record), self.slowest_acceleration(record)))

    def describe_crossing(self, record: Camera, tau: float, distance: float, steps: float, n: int) -> str:
        return (
            f"N from (27), double integrator: the least steps of tau = {tau} s that cross d_max = "
            f"{distance:.4f} m from rest at a_cmin = {self.slowest_acceleration(record)} m/s^2, u_cmin = "
            f"{slowest_speed(record)} m/s -> N = {n}"
        )


MODEL = _Spec(
    kind="camera",
    name="double-integrator",
    summary="a camera with acceleration input: state (c, v), exact zero-order hold",
    keys=("acceleration_min", "acceleration_max", "velocity"),
    all_arrays=ARRAYS,
)
