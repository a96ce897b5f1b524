"""The simulated world: the real camera and robots, their actuation noise, and the camera's sensor.

This is the *simulator* of the closed loop (in do-mpc's sense) and one source of measurements for
the agent (:mod:`vsmpc.messages`): it holds the real states c, r_i and the models' extra states
(a double integrator's velocity, unicycles' headings, an altitude), which nobody else sees, moves
them with noise through the same vehicle models the estimator uses for its noise-free models
(x ← x + τ (u + n), (1), and (3)), and produces the step's measurements (9)–(12) with what is
known on board. The noise is a :class:`~vsmpc.noise.Noise` of standard normals drawn up front
(docs/interpretation.md §10), scaled here by the models (σ_c, σ_i; the sensor its σ_s).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.messages import Command, Measurement
from vsmpc.models import camera_model, robot_model, sensor_model
from vsmpc.models.vehicle import CameraModel, RobotModel, SensorModel
from vsmpc.noise import Noise
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]


class World:
    """Real states, scaled noise and measurements of one run.

    Args:
        models: the runtime camera, robot and sensor models (default: built from the scenario).

    Attributes:
        camera: the real camera position c(t_k) [m], (2,).
        robots: the real robot positions r_i(t_k) [m], (N_r, 2).
        state: the models' real extra states at t_k by log-array name (empty for the paper's).
    """

    def __init__(self, scenario: Scenario, models: tuple[CameraModel, RobotModel, SensorModel] | None = None) -> None:
        if models is None:
            models = (camera_model(scenario), robot_model(scenario), sensor_model(scenario))
        self.camera_vehicle, self.robot_vehicles, self.sensor = models
        self.camera: FloatArray
        self.robots: FloatArray
        self.state: dict[str, Any] = {}

    def reset(self, noise: Noise) -> None:
        """To the initial states, with the noise of the new run (standard normals); before any step."""
        cam, rob, sen = self.camera_vehicle, self.robot_vehicles, self.sensor
        self.camera = cam.start.copy()
        self.robots = rob.start.copy()
        self.state = {**cam.start_state(), **rob.start_state(), **sen.start_state()}
        self._n_camera = cam.scale_noise(noise.camera)
        self._n_robots = rob.scale_noise(noise.robots)
        self._n_measure = noise.measurements  # standard normals, scaled by the sensor

    def measure(self, k: int) -> Measurement:
        """The camera's measurements at t_k, (9)–(12), with the on-board states and the truth."""
        m = self.sensor.measure(self.camera, self.robots, self._n_measure[k], self.state)
        known = {name: np.copy(v) if isinstance(v, np.ndarray) else v for name, v in self.state.items()}
        return Measurement(m.values, m.seen, m.sigma, known, {"camera": self.camera, "robots": self.robots})

    def apply(self, command: Command) -> None:
        """Apply the command of step k with its noise: c, r_i and the extra states at t_{k+1}, eq. (1)."""
        k, state = command.k, self.state
        cam, rob, sen = self.camera_vehicle, self.robot_vehicles, self.sensor
        velocity, camera_state, _ = cam.actuate(state, command.camera)
        self.camera = cam.step(self.camera, velocity, self._n_camera[k])
        n = self._n_robots[k]
        self.robots = rob.step(self.robots, command.robots, n, state)
        sensor_state, _ = sen.advance(state, command.inputs)
        self.state = {**state, **camera_state, **rob.advance(state, command.robots, n), **sensor_state}
