"""Point robots whose velocity noise differs between the axes: n_i = (σ_x z_0, σ_y z_1).

``[[robots]] model = "per-axis"`` with ``sigma`` = σ_x and ``sigma_y`` = σ_y [m/s]: the paper's point
robot (1), (8) otherwise, for a drive that slips more along one axis than the other (a gantry, a
robot on rails, wind along a corridor). A position then drifts by the covariance
τ² diag(σ_x², σ_y²) per step, which is not isotropic: the Kalman filter holds both axes in one
state with that covariance, and the paper's estimator takes the bound max(σ_x, σ_y) in (18), (23)
and (25), as it does for a unicycle's linearised noise. No extra state, nothing added to the MPC.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.limits import MAX_SPEED, MIN_SIGMA, check_number
from vsmpc.models.robot.point import PointRobots
from vsmpc.models.spec import BaseSpec, Robot, ScenarioView, State, Vec2, read_robot, write_robot
from vsmpc.tables import Table
from vsmpc.trajectories import Trajectory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PerAxis:
    """The model's settings: ``sigma_y``, σ_y [m/s] (the robot's ``sigma`` is σ_x)."""

    sigma_y: float


@dataclass(frozen=True, eq=False)
class PerAxisRobots(PointRobots):
    """The runtime model: the paper's points with the noise (σ_x z_0, σ_y z_1) per robot.

    Attributes:
        axis_sigmas: (σ_x, σ_y) per robot [m/s], (N_r, 2).
    """

    axis_sigmas: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    name: str = "per-axis"
    isotropic = False

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """n_i = (σ_x z_0, σ_y z_1), (K, N_r, 2)."""
        return self.axis_sigmas[None] * standard

    def process_covariance(self, state: State) -> FloatArray:
        """τ² diag(σ_x², σ_y²) per robot, (N_r, 2, 2) [m²]."""
        out = np.zeros((self.gains.size, 2, 2))
        out[:, 0, 0], out[:, 1, 1] = (self.tau * self.axis_sigmas[:, 0]) ** 2, (self.tau * self.axis_sigmas[:, 1]) ** 2
        return out


class _Spec(BaseSpec):
    def read(self, table: Table, *, trajectory: Trajectory, position: Vec2, **common: Any) -> Robot:
        return read_robot(table, self.name, trajectory, position, PerAxis(table.number("sigma_y", positive=True)))

    def write(self, record: Robot) -> dict[str, Any]:
        return {**write_robot(record), "sigma_y": record.settings.sigma_y}

    def check(self, record: Robot, field: str, scenario: ScenarioView) -> None:
        if not isinstance(record.settings, PerAxis):
            raise InputError(f"{field}.sigma_y", None, "a per-axis robot needs sigma_y [m/s]")
        check_number(f"{field}.sigma_y", record.settings.sigma_y, positive=True, minimum=MIN_SIGMA, limit=MAX_SPEED)

    def noise_bound(self, record: Robot) -> float:
        return float(max(record.sigma, record.settings.sigma_y))

    def build(self, scenario: ScenarioView) -> PerAxisRobots:
        rs = scenario.robots
        axes = np.array([[r.sigma, r.settings.sigma_y] for r in rs])
        return PerAxisRobots(
            scenario.tau,
            np.array([r.gain for r in rs]),
            np.array([r.position for r in rs], dtype=float),
            axes.max(axis=1),
            axis_sigmas=axes,
        )


MODEL = _Spec(
    kind="robot",
    name="per-axis",
    summary="point robots whose velocity noise differs per axis (σ_x, σ_y)",
    keys=("sigma_y",),
)
