"""Unicycle ground robots: state (x, y, θ), inputs (v, ω), the paper's law (8) on a point ahead.

(x, y) is each robot's reference point P at distance ℓ ahead of its wheel axle, the point the
camera sees and the law controls (:class:`~vsmpc.scenario_models.Unicycle`). One step of τ
(Euler, the same code for the real robots and for their models):

    P ← P + τ R(θ) (v + n_v, ℓ (ω + n_ω)),    θ ← θ + τ (ω + n_ω),

with R(θ) the rotation by θ, and n = None for a model. The law is (8) on P, u_P = k (r* − P_m)
(no feed-forward, docs/interpretation.md §9), turned into inputs by feedback linearisation,
(v, ω) = (cos θ u_x + sin θ u_y, (−sin θ u_x + cos θ u_y)/ℓ), each clipped to its bound. Without
saturation P then moves exactly as the paper's point robot, P ← P + τ u_P; with it, the robot
turns before it drives. The heading is known on board, so the models use the real θ
(docs/interpretation.md §13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]


def initial_headings(s: Scenario) -> FloatArray:
    """θ_i(t0): the scenario's, else the direction of r_i*'s velocity at t0 (0 if it is at rest) [rad]."""
    out = np.empty(s.n_robots)
    for i, r in enumerate(s.robots):
        assert r.unicycle is not None
        if r.unicycle.heading is not None:
            out[i] = r.unicycle.heading
        else:
            v = r.trajectory.velocity(np.zeros(1))[0]
            out[i] = math.atan2(float(v[1]), float(v[0])) if np.hypot(v[0], v[1]) > 0 else 0.0
    return out


@dataclass(frozen=True, eq=False)
class UnicycleRobots:
    """N_r unicycles with the law (8) on their reference points (module docstring).

    Attributes:
        tau: τ [s].
        gains: k_i [1/s], (N_r,).
        start: P_i(t0) [m], (N_r, 2).
        start_heading: θ_i(t0) [rad], (N_r,).
        offset: ℓ_i [m]; speed_max: v_i bound [m/s]; turn_rate_max: ω_i bound [rad/s], (N_r,) each.
        input_sigma: (σ_v, σ_ω) per robot, (N_r, 2): the noise n_v [m/s], n_ω [rad/s].
    """

    tau: float
    gains: FloatArray
    start: FloatArray
    start_heading: FloatArray
    offset: FloatArray
    speed_max: FloatArray
    turn_rate_max: FloatArray
    input_sigma: FloatArray
    name: str = "unicycle"
    has_heading = True

    @classmethod
    def from_scenario(cls, s: Scenario) -> UnicycleRobots:
        unis = [r.unicycle for r in s.robots]
        assert all(u is not None for u in unis), "every robot of a unicycle model has unicycle settings"
        return cls(s.tau, np.array([r.gain for r in s.robots]), np.array([r.position for r in s.robots], dtype=float),
                   initial_headings(s), np.array([u.offset for u in unis if u]),
                   np.array([u.speed_max for u in unis if u]), np.array([u.turn_rate_max for u in unis if u]),
                   np.array([[r.sigma, r.unicycle.sigma_turn] for r in s.robots if r.unicycle]))

    def control(self, desired: FloatArray, models: FloatArray, headings: FloatArray | None = None) -> FloatArray:
        """(v, ω) per robot, (N_r, 2): (8) on P, feedback-linearised at the headings θ, clipped."""
        assert headings is not None
        ux, uy = (self.gains[:, None] * (desired - models)).T
        cos, sin = np.cos(headings), np.sin(headings)
        out = np.empty((self.gains.size, 2))
        out[:, 0] = np.clip(cos * ux + sin * uy, -self.speed_max, self.speed_max)
        out[:, 1] = np.clip((cos * uy - sin * ux) / self.offset, -self.turn_rate_max, self.turn_rate_max)
        return out

    def step(self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None,
             headings: FloatArray | None = None) -> FloatArray:
        """P at t_{k+1} from P (N_r, 2), inputs (v, ω) (N_r, 2), headings θ (N_r,); ``noise``
        (n_v, n_ω) already scaled (None for a model)."""
        assert headings is not None
        v, w = (u if noise is None else u + noise).T
        cos, sin = np.cos(headings), np.sin(headings)
        lw = self.offset * w
        out = np.empty_like(x)
        out[:, 0] = x[:, 0] + self.tau * (cos * v - sin * lw)
        out[:, 1] = x[:, 1] + self.tau * (sin * v + cos * lw)
        return out

    def turn(self, headings: FloatArray | None, u: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        """θ at t_{k+1}: θ + τ (ω + n_ω)."""
        assert headings is not None
        w = u[:, 1] if noise is None else u[:, 1] + noise[:, 1]
        return headings + self.tau * w

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """(n_v, n_ω) from standard normals (K, N_r, 2): σ_v z_0, σ_ω z_1."""
        return self.input_sigma[None] * standard

    def nominal(self, desired: FloatArray) -> FloatArray:
        """The nominal closed loop from :attr:`start`: the law with a perfect model, no noise (K, N_r, 2)."""
        out = np.empty_like(desired)
        p, th = self.start.copy(), self.start_heading.copy()
        for k in range(desired.shape[0]):
            out[k] = p
            u = self.control(desired[k], p, th)
            p, th = self.step(p, u, headings=th), self.turn(th, u)
        return out

    def predictor(self, horizon: int) -> UnicyclePredictor:
        return UnicyclePredictor(self, int(horizon))


class UnicyclePredictor:
    """The models P_m over N steps under the law, from P_m(t_k) and θ(t_k): the model step iterated,
    compiled (:func:`vsmpc.compiled.unicycle_prediction`, the same arithmetic as the step; the
    conformance test holds the two together)."""

    def __init__(self, robots: UnicycleRobots, horizon: int) -> None:
        self.robots, self.horizon = robots, horizon

    def __call__(self, robots_model: FloatArray, desired_window: FloatArray, out: FloatArray | None = None,
                 headings: FloatArray | None = None) -> FloatArray:
        if headings is None:
            raise ValueError("unicycle predictions need the robots' headings")
        r = self.robots
        if out is None:
            out = np.empty((self.horizon, r.gains.size, 2))
        from vsmpc.compiled import unicycle_prediction  # numba loads only when needed

        unicycle_prediction(np.ascontiguousarray(robots_model, dtype=np.float64),
                            np.ascontiguousarray(headings, dtype=np.float64), np.ascontiguousarray(desired_window),
                            r.gains, r.offset, r.speed_max, r.turn_rate_max, r.tau, out)
        return out
