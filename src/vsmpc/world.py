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
from vsmpc.sensing import AltitudeCamera, Measurement, SensorModel
from vsmpc.vehicles import CameraModel, RobotModel

FloatArray = NDArray[np.float64]


class World:
    """Real states, scaled noise and measurements of one run.

    Attributes:
        camera: the real camera position c(t_k) [m], (2,).
        robots: the real robot positions r_i(t_k) [m], (N_r, 2).
        headings: the robots' headings θ_i(t_k) [rad], (N_r,), for unicycles, else None.
        altitude: the camera's altitude h(t_k) [m] when the MPC chooses it, else None.
    """

    def __init__(self, scenario: Scenario, camera: CameraModel, robots: RobotModel, sensor: SensorModel) -> None:
        self.camera_vehicle = camera
        self.robot_vehicles = robots
        self.sensor = sensor
        self.sigma_camera = scenario.camera.sigma
        self.camera: FloatArray
        self.robots: FloatArray
        self.headings: FloatArray | None = None
        self.altitude: float | None = None

    def reset(self, noise: Noise) -> None:
        """To the initial positions, with the noise of the new run (standard normals); before any step."""
        self.camera = self.camera_vehicle.start.copy()
        self.robots = self.robot_vehicles.start.copy()
        self._n_camera = self.sigma_camera * noise.camera
        rv = self.robot_vehicles
        self._n_robots = rv.scale_noise(noise.robots)
        self.headings = None if rv.start_heading is None else rv.start_heading.copy()
        if isinstance(self.sensor, AltitudeCamera):
            self.altitude = self.sensor.start_altitude
            self._n_measure = noise.measurements  # scaled by σ_s(h) at each step
        else:
            self._n_measure = self.sensor.sigma * noise.measurements

    def measure(self, k: int) -> Measurement:
        """The camera's measurements at t_k, (9)–(12), with the robots' headings when they have one."""
        if isinstance(self.sensor, AltitudeCamera):
            assert self.altitude is not None
            m = self.sensor.measure(self.camera, self.robots, self._n_measure[k].copy(), self.altitude)
        else:
            m = self.sensor.measure(self.camera, self.robots, self._n_measure[k])
        if self.headings is not None:
            m = Measurement(m.values, m.seen, m.sigma, self.headings.copy())
        return m

    def advance(self, k: int, u_camera: FloatArray, u_robots: FloatArray, altitude: float | None = None) -> None:
        """Apply the inputs of step k with their noise: c, r_i (θ_i) at t_{k+1}, eq. (1); ``altitude``
        h(t_{k+1}) when the MPC chooses it."""
        self.camera = self.camera_vehicle.step(self.camera, u_camera, self._n_camera[k])
        rv, n = self.robot_vehicles, self._n_robots[k]
        self.robots = rv.step(self.robots, u_robots, n, self.headings)
        self.headings = rv.turn(self.headings, u_robots, n)
        if altitude is not None:
            self.altitude = altitude
