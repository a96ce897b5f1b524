"""The paper's camera: a point with velocity input, ċ = u_c + n_c, eqs (1)–(3), bounds (16).

Its MPC is the paper's: per axis a chain of positions c_n with bounded increments
τu⁻ ≤ c_n − c_{n−1} ≤ τu⁺, which ``dp``, ``cobyla`` and the paper's ``qp`` solve
(docs/interpretation.md §7). It has no state beyond its position and adds nothing to the problem.
Its horizon rule is (27) as printed: N ≥ d_max / (τ u_cmin).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc import dynamics
from vsmpc.models.camera import slowest_speed
from vsmpc.models.spec import BaseSpec, Camera, ScenarioView, State, read_camera, write_camera
from vsmpc.models.vehicle import DenseQP, ProblemPart
from vsmpc.tables import Table

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SingleIntegrator:
    """The runtime model (:class:`~vsmpc.models.vehicle.CameraModel`)."""

    tau: float
    velocity_min: FloatArray
    velocity_max: FloatArray
    start: FloatArray
    sigma: float
    name: str = "single-integrator"
    settle_steps = 1.0
    """Steps the MPC takes beyond a leg's flight to centre the target (the look-ahead's ``settle``; tuned on
    seeds 0–99 of the four packaged scenarios of this camera, :mod:`vsmpc.controllers.lookahead`)."""
    chain = True
    velocity_input = True
    input_array = None
    qp_states = ("c",)

    @property
    def command_min(self) -> FloatArray:
        return self.velocity_min

    @property
    def command_max(self) -> FloatArray:
        return self.velocity_max

    def start_state(self) -> dict[str, Any]:
        return {}

    def actuate(self, state: State, command: FloatArray) -> tuple[FloatArray, dict[str, Any], FloatArray]:
        """The velocity command within (16) (a plan already is: then unchanged, bit for bit)."""
        u = np.minimum(np.maximum(command, self.velocity_min), self.velocity_max)
        return u, {}, u

    def step(self, x: FloatArray, velocity: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        return dynamics.step(x, velocity, self.tau, noise)

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        return self.sigma * standard

    def positions(self, x0: FloatArray, u: FloatArray, state: State) -> FloatArray:
        return x0 + self.tau * np.cumsum(u, axis=0)

    def reach(self, horizon: int) -> tuple[FloatArray, FloatArray]:
        steps = np.arange(1, horizon + 1, dtype=float)
        return self.tau * steps[:, None] * self.velocity_min, self.tau * steps[:, None] * self.velocity_max

    def command_towards(self, velocity: FloatArray, state: State) -> FloatArray:
        return velocity

    def leg_steps(
        self, here: FloatArray, places: FloatArray, half_view: FloatArray, settle: float, state: State
    ) -> tuple[FloatArray, FloatArray]:
        """Per axis the distance beyond half the view over τ times the slower speed bound, the slower axis
        (:func:`vsmpc.controllers.routes.legs`)."""
        from vsmpc.controllers.routes import legs

        return legs(here, places, half_view, self.step_length, settle)

    @functools.cached_property
    def step_length(self) -> FloatArray:
        """τ·min(``|u⁻|``, u⁺) per axis [m]: the distance it surely covers in a step (made once, not each step)."""
        return self.tau * np.minimum(-self.velocity_min, self.velocity_max)

    def problem_part(self, horizon: int) -> ProblemPart | None:
        return None

    # the dense QP (with a sensor part: a chosen altitude): positions c with the rates (16) as rows
    def qp_rows(self, qp: DenseQP, axis: int) -> None:
        qp.add_rows(("rate", axis), {("c", axis): qp.diff})

    def qp_bounds(self, qp: DenseQP, axis: int) -> None:
        r, n = qp.row(("rate", axis)), qp.n
        qp.bl[r : r + n], qp.bu[r : r + n] = self.tau * self.velocity_min[axis], self.tau * self.velocity_max[axis]

    def qp_update(self, qp: DenseQP, axis: int, data: Any) -> None:
        c0, r = float(data.camera_model[axis]), qp.row(("rate", axis))
        qp.bl[r], qp.bu[r] = c0 + self.tau * self.velocity_min[axis], c0 + self.tau * self.velocity_max[axis]

    def qp_command(self, qp: DenseQP, axis: int, x: FloatArray, data: Any) -> FloatArray:
        j = qp.col(("c", axis))
        return np.asarray(np.diff(x[j : j + qp.n], prepend=data.camera_model[axis]) / self.tau)


class _Spec(BaseSpec):
    velocity_input = True

    def read(self, table: Table, **common: Any) -> Camera:
        return read_camera(table, self.name)

    def write(self, record: Camera) -> dict[str, Any]:
        return write_camera(record)

    def build(self, scenario: ScenarioView) -> SingleIntegrator:
        c = scenario.camera
        return SingleIntegrator(
            scenario.tau,
            np.array(c.velocity_min, dtype=float),
            np.array(c.velocity_max, dtype=float),
            np.array(c.position, dtype=float),
            c.sigma,
        )

    def crossing(self, record: Camera, tau: float, distance: float) -> float:
        """(27): the steps to fly ``distance`` at u_cmin, d / (τ u_cmin), real-valued."""
        return distance / (tau * slowest_speed(record))

    def describe_crossing(self, record: Camera, tau: float, distance: float, steps: float, n: int) -> str:
        return (
            f"N from (27): d_max / (tau u_cmin) = {distance:.4f} / ({tau} * {slowest_speed(record)}) = "
            f"{steps:.3f} -> N = {n}"
        )


MODEL = _Spec(
    kind="camera",
    name="single-integrator",
    summary="the paper's camera: a point with velocity input, eqs (1)-(3), (16)",
)
