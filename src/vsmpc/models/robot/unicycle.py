"""Unicycle ground robots: state (x, y, θ), inputs (v, ω), the paper's law (8) on a point ahead.

``[[robots]] model = "unicycle"`` with ``offset`` ℓ [m], ``speed_max`` [m/s], ``turn_rate_max``
[rad/s], ``sigma_turn`` σ_ω [rad/s] (``sigma`` is then σ_v [m/s]) and an optional ``heading``
θ(t0) [rad] (docs/interpretation.md §13):

- **Kinematics**: (x, y) is each robot's reference point P at distance ℓ ahead of its wheel axle,
  the point the camera sees (its marker) and the law controls. One step of τ (Euler, the same code
  for the real robots and for their models): P ← P + τ R(θ) (v + n_v, ℓ (ω + n_ω)),
  θ ← θ + τ (ω + n_ω), with n = None for a model.
- **Law**: (8) on P, u_P = k (r* − P_m) (no feed-forward, §9), turned into inputs by feedback
  linearisation, (v, ω) = (cos θ u_x + sin θ u_y, (−sin θ u_x + cos θ u_y)/ℓ), each clipped to its
  bound. Without saturation P then moves exactly as the paper's point robot.
- **Noise**: on the inputs, (σ_v z_0, σ_ω z_1). A position drifts by the linearised τ R(θ)(n_v, ℓ n_ω),
  of covariance τ² R(θ) diag(σ_v², ℓ²σ_ω²) R(θ)ᵀ (:meth:`UnicycleRobots.process_covariance`): not
  isotropic, so the Kalman filter holds both axes in one state; its isotropic bound
  max(σ_v, ℓ σ_ω) enters (18), (23) and (25).
- **Extra state**: the headings, known on board (odometry, compass): ``robots_heading`` in the
  Measurement and the log; the models use the real θ and only P drifts. The inputs are
  ``robots_input``. Headings start along the desired velocity at t0 unless ``heading`` is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.limits import MAX_ANGULAR, MAX_LENGTH, MAX_SPEED, MIN_SIGMA, check_number
from vsmpc.models.spec import BaseSpec, LogArray, Panel, Robot, ScenarioView, State, Vec2, read_robot, write_robot
from vsmpc.tables import Table
from vsmpc.trajectories import Trajectory

FloatArray = NDArray[np.float64]
HEADING, INPUT = "robots_heading", "robots_input"
"""Its log arrays: the headings θ_i(t_k) and the inputs (v, ω) of each step."""


@dataclass(frozen=True)
class Unicycle:
    """The model's settings (the keys of a ``[[robots]]`` entry).

    Attributes:
        offset: ℓ [m], > 0.
        speed_max: ``|v|`` ≤ this [m/s].
        turn_rate_max: ``|ω|`` ≤ this [rad/s].
        sigma_turn: σ_ω [rad/s].
        heading: θ(t0) [rad]; None for the direction of the desired velocity at t0.
    """

    offset: float
    speed_max: float
    turn_rate_max: float
    sigma_turn: float
    heading: float | None = None

    def isotropic_sigma(self, sigma_v: float) -> float:
        """The per-axis σ that bounds the linearised noise of P: max(σ_v, ℓ σ_ω) [m/s].

        P moves by τ R(θ)(n_v, ℓ n_ω), whose covariance τ² R diag(σ_v², ℓ²σ_ω²) Rᵀ has both
        eigenvalues at most τ² max(σ_v², ℓ²σ_ω²), whatever θ: the paper's estimator uses this bound
        in (18), (23), (25)."""
        return max(sigma_v, self.offset * self.sigma_turn)


def initial_headings(robots: tuple[Robot, ...]) -> FloatArray:
    """θ_i(t0): the robot's ``heading``, else the direction of r_i*'s velocity at t0 (0 if at rest) [rad]."""
    out = np.empty(len(robots))
    for i, r in enumerate(robots):
        if r.settings.heading is not None:
            out[i] = r.settings.heading
        else:
            v = r.trajectory.velocity(np.zeros(1))[0]
            out[i] = math.atan2(float(v[1]), float(v[0])) if np.hypot(v[0], v[1]) > 0 else 0.0
    return out


@dataclass(frozen=True, eq=False)
class UnicycleRobots:
    """N_r unicycles with the law (8) on their reference points (:class:`~vsmpc.models.vehicle.RobotModel`).

    Attributes:
        tau: τ [s]; gains: k_i [1/s], (N_r,); start: P_i(t0) [m], (N_r, 2).
        start_heading: θ_i(t0) [rad], (N_r,).
        offset: ℓ_i [m]; speed_max: v_i bound [m/s]; turn_rate_max: ω_i bound [rad/s], (N_r,) each.
        input_sigma: (σ_v, σ_ω) per robot, (N_r, 2): the noise n_v [m/s], n_ω [rad/s].
        sigmas: the isotropic bound max(σ_v, ℓ σ_ω) per robot [m/s].
    """

    tau: float
    gains: FloatArray
    start: FloatArray
    start_heading: FloatArray
    offset: FloatArray
    speed_max: FloatArray
    turn_rate_max: FloatArray
    input_sigma: FloatArray
    sigmas: FloatArray
    name: str = "unicycle"
    isotropic = False
    input_array = INPUT

    def start_state(self) -> dict[str, Any]:
        return {HEADING: self.start_heading.copy()}

    def control(self, desired: FloatArray, models: FloatArray, state: State) -> FloatArray:
        """(v, ω) per robot, (N_r, 2): (8) on P, feedback-linearised at the headings θ, clipped."""
        return self._control(desired, models, state[HEADING])

    def _control(self, desired: FloatArray, models: FloatArray, headings: FloatArray) -> FloatArray:
        ux, uy = (self.gains[:, None] * (desired - models)).T
        cos, sin = np.cos(headings), np.sin(headings)
        out = np.empty((self.gains.size, 2))
        out[:, 0] = np.clip(cos * ux + sin * uy, -self.speed_max, self.speed_max)
        out[:, 1] = np.clip((cos * uy - sin * ux) / self.offset, -self.turn_rate_max, self.turn_rate_max)
        return out

    def step(
        self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None, state: State | None = None
    ) -> FloatArray:
        """P at t_{k+1} from P (N_r, 2) and the inputs (v, ω) (N_r, 2) at the state's headings; ``noise``
        (n_v, n_ω) already scaled (None for a model)."""
        if state is None or HEADING not in state:
            raise ValueError("unicycles step at their headings: give the state")
        return self._step(x, u, noise, state[HEADING])

    def _step(self, x: FloatArray, u: FloatArray, noise: FloatArray | None, headings: FloatArray) -> FloatArray:
        v, w = (u if noise is None else u + noise).T
        cos, sin = np.cos(headings), np.sin(headings)
        lw = self.offset * w
        out = np.empty_like(x)
        out[:, 0] = x[:, 0] + self.tau * (cos * v - sin * lw)
        out[:, 1] = x[:, 1] + self.tau * (sin * v + cos * lw)
        return out

    def advance(self, state: State, u: FloatArray, noise: FloatArray | None = None) -> dict[str, Any]:
        """θ at t_{k+1}: θ + τ (ω + n_ω)."""
        return {HEADING: self._turn(state[HEADING], u, noise)}

    def _turn(self, headings: FloatArray, u: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        w = u[:, 1] if noise is None else u[:, 1] + noise[:, 1]
        return headings + self.tau * w

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """(n_v, n_ω) from standard normals (K, N_r, 2): σ_v z_0, σ_ω z_1."""
        return self.input_sigma[None] * standard

    def process_covariance(self, state: State) -> FloatArray:
        """τ² R(θ) diag(σ_v², ℓ²σ_ω²) R(θ)ᵀ per robot at the state's headings, (N_r, 2, 2) [m²]."""
        tau, th = self.tau, state[HEADING]
        cos, sin = np.cos(th), np.sin(th)
        var_v, var_l = self.input_sigma[:, 0] ** 2, self.offset**2 * self.input_sigma[:, 1] ** 2
        out = np.empty((self.gains.size, 2, 2))
        out[:, 0, 0] = tau**2 * (cos**2 * var_v + sin**2 * var_l)
        out[:, 1, 1] = tau**2 * (sin**2 * var_v + cos**2 * var_l)
        out[:, 0, 1] = out[:, 1, 0] = tau**2 * cos * sin * (var_v - var_l)
        return out

    def nominal(self, desired: FloatArray) -> FloatArray:
        """The nominal closed loop from :attr:`start`: the law with a perfect model, no noise (K, N_r, 2)."""
        out = np.empty_like(desired)
        p, th = self.start.copy(), self.start_heading.copy()
        for k in range(desired.shape[0]):
            out[k] = p
            u = self._control(desired[k], p, th)
            p, th = self._step(p, u, None, th), self._turn(th, u)
        return out

    def predictor(self, horizon: int) -> UnicyclePredictor:
        return UnicyclePredictor(self, int(horizon))


class UnicyclePredictor:
    """The models P_m over N steps under the law, from P_m(t_k) and θ(t_k): the model step iterated,
    compiled (:func:`vsmpc.compiled.unicycle_prediction`, the same arithmetic as the step; the
    conformance test holds the two together)."""

    def __init__(self, robots: UnicycleRobots, horizon: int) -> None:
        self.robots, self.horizon = robots, horizon

    def __call__(
        self,
        robots_model: FloatArray,
        desired_window: FloatArray,
        out: FloatArray | None = None,
        state: State | None = None,
    ) -> FloatArray:
        if state is None or HEADING not in state:
            raise ValueError("unicycle predictions need the robots' headings")
        r = self.robots
        if out is None:
            out = np.empty((self.horizon, r.gains.size, 2))
        from vsmpc.compiled import unicycle_prediction  # numba loads only when needed

        unicycle_prediction(
            np.ascontiguousarray(robots_model, dtype=np.float64),
            np.ascontiguousarray(state[HEADING], dtype=np.float64),
            np.ascontiguousarray(desired_window),
            r.gains,
            r.offset,
            r.speed_max,
            r.turn_rate_max,
            r.tau,
            out,
        )
        return out


def _positive(field: str, value: Any, limit: float) -> float:
    return check_number(field, value, positive=True, limit=limit)


ARRAYS = (
    LogArray(
        HEADING,
        ("nr",),
        "unicycle robots only: real headings θ_i(t_k) [rad] (known on board)",
        "state",
        lambda r: Panel("heading [rad]", "\\theta", "robots", unwrap=True),
        arrows=True,
    ),
    LogArray(INPUT, ("nr", 2), "unicycle robots only: the inputs (v [m/s], ω [rad/s]) of step k", "input"),
)


class _Spec(BaseSpec):
    def read(self, table: Table, *, trajectory: Trajectory, position: Vec2, **common: Any) -> Robot:
        settings = Unicycle(
            offset=table.number("offset", positive=True),
            speed_max=table.number("speed_max", positive=True),
            turn_rate_max=table.number("turn_rate_max", positive=True),
            sigma_turn=table.number("sigma_turn", positive=True),
            heading=table.number("heading") if table.has("heading") else None,
        )
        return read_robot(table, self.name, trajectory, position, settings)

    def write(self, record: Robot) -> dict[str, Any]:
        u: Unicycle = record.settings
        out = {
            **write_robot(record),
            "offset": u.offset,
            "speed_max": u.speed_max,
            "turn_rate_max": u.turn_rate_max,
            "sigma_turn": u.sigma_turn,
        }
        if u.heading is not None:
            out["heading"] = u.heading
        return out

    def check(self, record: Robot, field: str, scenario: ScenarioView) -> None:
        uni = record.settings
        if not isinstance(uni, Unicycle):
            raise InputError(
                f"{field}.offset", None, "a unicycle robot needs offset, speed_max, turn_rate_max and sigma_turn"
            )
        _positive(f"{field}.offset", uni.offset, MAX_LENGTH)
        _positive(f"{field}.speed_max", uni.speed_max, MAX_SPEED)
        _positive(f"{field}.turn_rate_max", uni.turn_rate_max, MAX_ANGULAR)
        check_number(f"{field}.sigma_turn", uni.sigma_turn, positive=True, minimum=MIN_SIGMA, limit=MAX_ANGULAR)
        lateral = uni.offset * uni.sigma_turn  # the noise of P across the heading, ℓ σ_ω [m/s]
        if lateral > MAX_SPEED:
            raise InputError(
                f"{field}.sigma_turn",
                uni.sigma_turn,
                f"gives a noise offset * sigma_turn = {lateral:g} m/s at the reference point, "
                f"above {MAX_SPEED:g} m/s (the range of every noise level)",
            )
        if uni.heading is not None:
            check_number(f"{field}.heading", uni.heading, limit=1e6)

    def noise_bound(self, record: Robot) -> float:
        return float(record.settings.isotropic_sigma(record.sigma))

    def build(self, scenario: ScenarioView) -> UnicycleRobots:
        rs = scenario.robots
        unis: list[Unicycle] = [r.settings for r in rs]
        return UnicycleRobots(
            scenario.tau,
            np.array([r.gain for r in rs]),
            np.array([r.position for r in rs], dtype=float),
            initial_headings(rs),
            np.array([u.offset for u in unis]),
            np.array([u.speed_max for u in unis]),
            np.array([u.turn_rate_max for u in unis]),
            np.array([[r.sigma, u.sigma_turn] for r, u in zip(rs, unis, strict=True)]),
            np.array([self.noise_bound(r) for r in rs]),
        )


MODEL = _Spec(
    kind="robot",
    name="unicycle",
    summary="differential-drive robots: state (x, y, θ), inputs (v, ω), the law (8) on a point ahead",
    keys=("offset", "speed_max", "turn_rate_max", "sigma_turn", "heading"),
    all_arrays=ARRAYS,
)
