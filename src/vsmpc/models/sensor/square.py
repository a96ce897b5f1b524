"""The paper's sensor: a field of view [s_min, s_max] in metres, noise σ_s per axis, eqs (9)–(12).

s_c = c − m (9) is the camera seen from the landmark, s_i = r_i − c (10) a robot in the camera frame;
measurements carry additive noise n_s = σ_s z (11). A target is *in view* when its *noisy*
measurement lies inside the field of view, s_min ≤ s̄ ≤ s_max on both axes, as (12) writes it
(docs/interpretation.md §2). What a measurement corrects is the estimator's business. No state, no
input, nothing added to the MPC problem.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.messages import Measurement
from vsmpc.models.sensor import in_view
from vsmpc.models.spec import BaseSpec, ScenarioView, Sensor, State
from vsmpc.models.vehicle import ProblemPart
from vsmpc.tables import Table

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class SquareCamera:
    """The runtime model (:class:`~vsmpc.models.vehicle.SensorModel`).

    Attributes:
        fov_min, fov_max: s_min, s_max in the camera frame [m], (2,).
        sigma: σ_s [m].
        landmark: m, world frame [m], (2,).
    """

    fov_min: FloatArray
    fov_max: FloatArray
    sigma: float
    landmark: FloatArray
    name: str = "square"

    @classmethod
    def of(cls, scenario: ScenarioView) -> SquareCamera:
        s = scenario.sensor
        return cls(np.array(s.fov_min), np.array(s.fov_max), s.sigma, np.array(scenario.landmark, dtype=float))

    def start_state(self) -> dict[str, Any]:
        return {}

    def measure(self, camera: FloatArray, robots: FloatArray, standard: FloatArray, state: State) -> Measurement:
        noise = self.sigma * standard
        values = np.empty_like(noise)
        values[0] = camera - self.landmark + noise[0]
        values[1:] = robots - camera + noise[1:]
        return Measurement(values, in_view(values, self.fov_min, self.fov_max), self.sigma)

    @staticmethod
    def measure_fleet(
        sensors: Sequence[SquareCamera],
        cameras: FloatArray,
        robots: FloatArray,
        landmarks: FloatArray,
        standard_landmarks: FloatArray,
        standard_robots: FloatArray,
    ) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray]:
        """Every camera's :meth:`measure` at once, for a fleet whose cameras all have this sensor
        (:mod:`vsmpc.fleet.world`): the landmarks' s̄ = c − m_l + n (N_c, N_l, 2), the robots' s̄ = r_i − c + n
        (N_c, N_r, 2), and which are in each camera's view; the same numbers as one call per camera and landmark."""
        sigma = np.array([s.sigma for s in sensors])[:, None, None]
        lo = np.array([s.fov_min for s in sensors])[:, None, :]
        hi = np.array([s.fov_max for s in sensors])[:, None, :]
        lms = cameras[:, None, :] - landmarks[None, :, :] + sigma * standard_landmarks
        rob = robots[None, :, :] - cameras[:, None, :] + sigma * standard_robots
        return lms, rob, in_view(lms, lo, hi), in_view(rob, lo, hi)

    def advance(self, state: State, inputs: Mapping[str, float]) -> tuple[dict[str, Any], dict[str, float]]:
        return {}, {}

    def fov(self, state: State) -> tuple[FloatArray, FloatArray]:
        return self.fov_min, self.fov_max

    def problem_part(self, horizon: int) -> ProblemPart | None:
        return None


class _Spec(BaseSpec):
    def read(self, table: Table, **common: Any) -> Sensor:
        return Sensor(
            fov_min=table.vec2("fov_min"), fov_max=table.vec2("fov_max"), sigma=table.number("sigma", positive=True)
        )

    def write(self, record: Sensor) -> dict[str, Any]:
        return {"fov_min": list(record.fov_min), "fov_max": list(record.fov_max), "sigma": record.sigma}

    def build(self, scenario: ScenarioView) -> SquareCamera:
        return SquareCamera.of(scenario)


MODEL = _Spec(
    kind="sensor",
    name="square",
    summary="the paper's sensor: a square field of view in metres",
    keys=("fov_min", "fov_max", "sigma"),
)
