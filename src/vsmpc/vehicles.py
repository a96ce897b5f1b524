"""Vehicle models: the camera's (the UAV that carries it) and the ground robots', behind interfaces.

The closed loop, the estimator and the MPC ask a vehicle model only what is written here, so a
new model (a double integrator, a unicycle) is one new class plus one registry line:

- :class:`CameraModel`: the camera's kinematics (1)–(3), its input bounds (16), and its positions
  over a horizon from a plan of inputs, (4), (7), which is what the MPC needs.
- :class:`RobotModel`: the robots' kinematics (1)–(3), their tracking law (8), and their models'
  prediction over a horizon under that law, which is what the MPC needs.

The paper's models are the first implementations: :class:`SingleIntegrator` (a point with
velocity input, eq. (1)) and :class:`PointRobots` (points with velocity input and the law (8)).
Both step through :func:`vsmpc.dynamics.step`, which the simulation of the real states and the
propagation of the models share: x ← x + τ (u + n) for a real state, x ← x + τ u for a model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from vsmpc import dynamics
from vsmpc.registry import Registry
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]


class Predictor(Protocol):
    """A robot model's predictions over a fixed horizon N (:meth:`RobotModel.predictor`)."""

    def __call__(self, robots_model: FloatArray, desired_window: FloatArray,
                 out: FloatArray | None = None, headings: FloatArray | None = None) -> FloatArray: ...


class CameraModel(Protocol):
    """What the loop, the estimator and the MPC need of the camera's vehicle.

    Attributes:
        name: the model's registry name.
        tau: sampling period τ [s].
        velocity_min, velocity_max: input bounds u_c⁻, u_c⁺ per axis [m/s], eq. (16), (2,).
        start: the initial position c(t0) [m], world frame, (2,).
        command_min, command_max: bounds of the MPC's decision variables per axis: the velocity
            bounds (16) [m/s] for the single integrator, the acceleration bounds [m/s²] for the
            double integrator.
        start_velocity: v(t0) [m/s] of a camera whose velocity is a state, else None.
    """

    @property
    def name(self) -> str: ...
    @property
    def tau(self) -> float: ...
    @property
    def velocity_min(self) -> FloatArray: ...
    @property
    def velocity_max(self) -> FloatArray: ...
    @property
    def start(self) -> FloatArray: ...
    @property
    def command_min(self) -> FloatArray: ...
    @property
    def command_max(self) -> FloatArray: ...
    @property
    def start_velocity(self) -> FloatArray | None: ...

    def step(self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        """One step of (1) (``noise`` n_c already scaled by σ_c) or of the model (3) (``noise`` None),
        ``u`` the velocity applied over the step [m/s]."""
        ...

    def actuate(self, velocity: FloatArray | None, command: FloatArray) -> tuple[FloatArray, FloatArray | None,
                                                                               FloatArray]:
        """The step's command (the plan's first entry) applied: (the velocity over the step that
        :meth:`step` takes, the velocity state at t_{k+1} or None, the command applied)."""
        ...

    def positions(self, x0: FloatArray, u: FloatArray, velocity: FloatArray | None = None) -> FloatArray:
        """c(t_{k+1..k+N}) from c(t_k) = ``x0`` (and v(t_k) = ``velocity``) under the plan ``u``
        (N, 2), eqs (4), (7); (N, 2)."""
        ...


class RobotModel(Protocol):
    """What the loop, the estimator and the MPC need of the ground robots (all N_r of them).

    Attributes:
        name: the model's registry name.
        tau: sampling period τ [s].
        gains: k_i of the law (8) [1/s], (N_r,).
        start: initial positions r_i(t0) [m], (N_r, 2).
        has_heading: whether the robots have a heading θ (unicycles), which :meth:`control`,
            :meth:`step` and the predictor then take, and :meth:`turn` moves.
        start_heading: θ_i(t0) [rad], (N_r,), or None without headings.
    """

    has_heading: bool

    @property
    def start_heading(self) -> FloatArray | None: ...

    @property
    def name(self) -> str: ...
    @property
    def tau(self) -> float: ...
    @property
    def gains(self) -> FloatArray: ...
    @property
    def start(self) -> FloatArray: ...

    def control(self, desired: FloatArray, models: FloatArray, headings: FloatArray | None = None) -> FloatArray:
        """The robots' inputs from r_i*(t_k) and the models r_im(t_k), (N_r, 2) each; eq. (8)."""
        ...

    def step(self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None,
             headings: FloatArray | None = None) -> FloatArray:
        """One step of (1) (``noise`` n_i already scaled by σ_i) or of the models (3) (``noise`` None)."""
        ...

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """The actuation noise from standard normals (K, N_r, 2)."""
        ...

    def turn(self, headings: FloatArray | None, u: FloatArray, noise: FloatArray | None = None) -> FloatArray | None:
        """The headings at t_{k+1} under the inputs ``u`` (None for robots without headings)."""
        ...

    def nominal(self, desired: FloatArray) -> FloatArray:
        """The nominal closed loop from :attr:`start` along ``desired`` (K, N_r, 2): perfect model, no noise."""
        ...

    def predictor(self, horizon: int) -> Predictor:
        """What the MPC needs, built once per horizon N: ``(r_im(t_k) (N_r, 2), r*(t_k … t_{k+N−1})
        (N, N_r, 2), out=None) -> r_im(t_{k+1} … t_{k+N})`` (N, N_r, 2), the models under the robots'
        own law, written into ``out`` when given."""
        ...


@dataclass(frozen=True, eq=False)
class SingleIntegrator:
    """The paper's camera: a point with velocity input, ċ = u_c + n_c, eqs (1)–(3), bounds (16)."""

    tau: float
    velocity_min: FloatArray
    velocity_max: FloatArray
    start: FloatArray
    name: str = "single-integrator"
    start_velocity = None

    @property
    def command_min(self) -> FloatArray:
        return self.velocity_min

    @property
    def command_max(self) -> FloatArray:
        return self.velocity_max

    def actuate(self, velocity: FloatArray | None, command: FloatArray) -> tuple[FloatArray, FloatArray | None,
                                                                               FloatArray]:
        """The velocity command within (16) (a plan already is: then unchanged, bit for bit)."""
        u = np.minimum(np.maximum(command, self.velocity_min), self.velocity_max)
        return u, None, u

    @classmethod
    def from_scenario(cls, s: Scenario) -> SingleIntegrator:
        return cls(s.tau, np.array(s.camera.velocity_min, dtype=float), np.array(s.camera.velocity_max, dtype=float),
                   np.array(s.camera.position, dtype=float))

    def step(self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        return dynamics.step(x, u, self.tau, noise)

    def positions(self, x0: FloatArray, u: FloatArray, velocity: FloatArray | None = None) -> FloatArray:
        return x0 + self.tau * np.cumsum(u, axis=0)


@dataclass(frozen=True, eq=False)
class DoubleIntegratorCamera:
    """A camera with acceleration input (:class:`~vsmpc.scenario_models.DoubleIntegrator`).

    Exact zero-order hold over a step: v ← v + τ a, c ← c + τ (v + τ/2 a) + τ n_c. The velocity
    over the step, v + τ/2 a, is what :meth:`step` (the single integrator's (1)) takes, so the
    world and the estimator move c as for the paper's camera. :meth:`actuate` clips the
    acceleration to its bounds and to those that keep v(t_{k+1}) within (16), so the velocity bounds
    hold at every step whatever the plan.
    """

    tau: float
    velocity_min: FloatArray
    velocity_max: FloatArray
    start: FloatArray
    command_min: FloatArray
    command_max: FloatArray
    start_velocity: FloatArray
    name: str = "double-integrator"

    @classmethod
    def from_scenario(cls, s: Scenario) -> DoubleIntegratorCamera:
        di = s.camera.double_integrator
        assert di is not None
        return cls(s.tau, np.array(s.camera.velocity_min, dtype=float), np.array(s.camera.velocity_max, dtype=float),
                   np.array(s.camera.position, dtype=float), np.array(di.acceleration_min, dtype=float),
                   np.array(di.acceleration_max, dtype=float), np.array(di.velocity, dtype=float))

    def step(self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        return dynamics.step(x, u, self.tau, noise)

    def actuate(self, velocity: FloatArray | None, command: FloatArray) -> tuple[FloatArray, FloatArray | None,
                                                                               FloatArray]:
        assert velocity is not None
        lo = np.maximum(self.command_min, (self.velocity_min - velocity) / self.tau)
        hi = np.minimum(self.command_max, (self.velocity_max - velocity) / self.tau)
        a = np.minimum(np.maximum(command, lo), hi)
        return velocity + 0.5 * self.tau * a, np.clip(velocity + self.tau * a, self.velocity_min, self.velocity_max), a

    def velocities(self, v0: FloatArray, a: FloatArray) -> FloatArray:
        """v(t_{k+1..k+N}) = v(t_k) + τ Σ_{l≤n} a_l, (N, 2)."""
        return v0 + self.tau * np.cumsum(a, axis=0)

    def positions(self, x0: FloatArray, u: FloatArray, velocity: FloatArray | None = None) -> FloatArray:
        v0 = self.start_velocity if velocity is None else velocity
        v_next = self.velocities(v0, u)
        mean = 0.5 * (np.concatenate([v0[None], v_next[:-1]]) + v_next)  # v + τ/2 a
        return x0 + self.tau * np.cumsum(mean, axis=0)


@dataclass(frozen=True, eq=False)
class PointRobots:
    """The paper's robots: points with velocity input, ṙ_i = u_i + n_i (1), and the law (8),
    u_i = k_i (r_i* − r_im), which has no feed-forward (docs/interpretation.md §9)."""

    tau: float
    gains: FloatArray
    start: FloatArray
    sigmas: FloatArray | None = None
    name: str = "point"
    has_heading = False
    start_heading = None

    @classmethod
    def from_scenario(cls, s: Scenario) -> PointRobots:
        return cls(s.tau, np.array([r.gain for r in s.robots]), np.array([r.position for r in s.robots], dtype=float),
                   np.array([r.sigma for r in s.robots]))

    def control(self, desired: FloatArray, models: FloatArray, headings: FloatArray | None = None) -> FloatArray:
        return dynamics.robot_control(self.gains, desired, models)

    def step(self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None,
             headings: FloatArray | None = None) -> FloatArray:
        return dynamics.step(x, u, self.tau, noise)

    def turn(self, headings: FloatArray | None, u: FloatArray, noise: FloatArray | None = None) -> None:
        """Points have no heading."""
        return None

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """n_i = σ_i z per axis, (K, N_r, 2)."""
        assert self.sigmas is not None
        return self.sigmas[None, :, None] * standard

    def nominal(self, desired: FloatArray) -> FloatArray:
        """:func:`dynamics.nominal_loop`, bit for bit, by the compiled recursion of the predictions."""
        from vsmpc.compiled import point_prediction

        out = np.empty_like(desired)
        if out.shape[0]:
            out[0] = self.start
            point_prediction(self.start, np.ascontiguousarray(desired[:-1]), self.gains, self.tau, out[1:])
        return out

    def predictor(self, horizon: int) -> Predictor:
        return _PointPredictor(self.tau, self.gains, int(horizon))


OPERATOR_MAX_SIZE = 2**16
"""Largest N²·2N_r for which robot predictions use the closed-form N×N operator (a BLAS product).

Up to this size the product runs on the calling thread (OpenBLAS threads a product only above
4·65 536 multiply-adds), and it is faster than a loop in Python; above it, predictions use the
compiled recursion :func:`vsmpc.compiled.point_prediction` (O(N·N_r), no BLAS). Either way the
result does not depend on the machine's thread settings."""


class _PointPredictor:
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

    def __call__(self, robots_model: FloatArray, desired_window: FloatArray,
                 out: FloatArray | None = None, headings: FloatArray | None = None) -> FloatArray:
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


CAMERA_MODELS: Registry[Callable[[Scenario], CameraModel]] = Registry("camera model", "camera.model")
"""Camera models by name: a factory from the scenario."""
CAMERA_MODELS.register("single-integrator", SingleIntegrator.from_scenario)
CAMERA_MODELS.register("double-integrator", DoubleIntegratorCamera.from_scenario)
ROBOT_MODELS: Registry[Callable[[Scenario], RobotModel]] = Registry("robot model", "robots.model")
"""Robot models by name: a factory from the scenario."""
ROBOT_MODELS.register("point", PointRobots.from_scenario)


def _unicycles(s: Scenario) -> RobotModel:
    from vsmpc.unicycle import UnicycleRobots

    return UnicycleRobots.from_scenario(s)


ROBOT_MODELS.register("unicycle", _unicycles)


def camera_model(s: Scenario, name: str | None = None) -> CameraModel:
    """The camera model ``name`` (default: the scenario's ``[camera] model``) built from the scenario."""
    return CAMERA_MODELS.get(s.camera.model if name is None else name)(s)


def robot_model(s: Scenario, name: str | None = None) -> RobotModel:
    """The robot model ``name`` (default: the scenario's ``[[robots]] model``) built from the scenario."""
    return ROBOT_MODELS.get(s.robots[0].model if name is None else name)(s)
