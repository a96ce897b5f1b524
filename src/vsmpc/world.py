"""The simulated world: the real camera and robots, their actuation noise, and the camera's sensor.

This is the *simulator* of the closed loop (in do-mpc's sense): it holds the real states c and
r_i that nobody else sees, moves them with noise, x ← x + τ (u + n) (1), through the same vehicle
models that the estimator uses for its noise-free models (3), and produces the step's
measurements (9)–(12). The noise is a :class:`~vsmpc.noise.Noise` of standard normals drawn up
front (docs/interpretation.md §10), scaled here by σ_c, σ_i and σ_s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.noise import Noise
from vsmpc.scenario import Scenario
from vsmpc.sensing import Measurement, SquareCamera
from vsmpc.vehicles import CameraModel, RobotModel

FloatArray = NDArray[np.float64]


class World:
    """Real states, scaled noise and measurements of one run.

    Attributes:
        camera: the real camera position c(t_k) [m], (2,).
        robots: the real robot positions r_i(t_k) [m], (N_r, 2).
    """

    def __init__(self, scenario: Scenario, camera: CameraModel, robots: RobotModel, sensor: SquareCamera) -> None:
        self.camera_vehicle = camera
        self.robot_vehicles = robots
        self.sensor = sensor
        self.sigma_camera = scenario.camera.sigma
        self.sigma_robots = np.array([r.sigma for r in scenario.robots])
        self.camera: FloatArray
        self.robots: FloatArray

    def reset(self, noise: Noise) -> None:
        """To the initial positions, with the noise of the new run (standard normals); before any step."""
        self.camera = self.camera_vehicle.start.copy()
        self.robots = self.robot_vehicles.start.copy()
        self._n_camera = self.sigma_camera * noise.camera
        self._n_robots = self.sigma_robots[None, :, None] * noise.robots
        self._n_measure = self.sensor.sigma * noise.measurements

    def measure(self, k: int) -> Measurement:
        """The camera's measurements at t_k, (9)–(12)."""
        return self.sensor.measure(self.camera, self.robots, self._n_measure[k])

    def advance(self, k: int, u_camera: FloatArray, u_robots: FloatArray) -> None:
        """Apply the inputs of step k with their noise: c, r_i at t_{k+1}, eq. (1)."""
        self.camera = self.camera_vehicle.step(self.camera, u_camera, self._n_camera[k])
        self.robots = self.robot_vehicles.step(self.robots, u_robots, self._n_robots[k])
