"""The simulated world of a fleet: N_c real cameras, the real robots, and each camera's measurements.

The same vehicle and sensor models as one camera's world (:mod:`vsmpc.world`), one per camera (built from
the camera's view, :meth:`~vsmpc.fleet.scenario.FleetScenario.view`), and one robot model for all. Camera c
measures every landmark and every robot at every step (a fresh noise draw for each, seen or not); what it
sees is decided by its own sensor (12).

Noise (common random numbers, docs/interpretation.md §10 and §18): from ``numpy.random.default_rng(seed)``
first exactly the draws of one camera's run (camera 0 (K, 2), robots (K, N_r, 2), camera 0's measurements
(K, N_r+1, 2) with row 0 landmark 0), then the other cameras' actuation (N_c−1, K, 2), their measurements
(N_c−1, K, N_r+1, 2), and every camera's measurements of the other landmarks (N_c, K, N_l−1, 2). So the
robots of a fleet run and of a one-camera run with the same seed move with the same noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.fleet.scenario import FleetScenario
from vsmpc.models import camera_model, robot_model, sensor_model
from vsmpc.models.vehicle import CameraModel, SensorModel
from vsmpc.noise import check_seed

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class FleetNoise:
    """Standard normal draws of a fleet run (the module docstring's order).

    Attributes:
        cameras: (K, N_c, 2). robots: (K, N_r, 2).
        robot_measurements: each camera's draws for the robots, (K, N_c, N_r, 2).
        landmark_measurements: each camera's draws for each landmark, (K, N_c, N_l, 2).
    """

    cameras: FloatArray
    robots: FloatArray
    robot_measurements: FloatArray
    landmark_measurements: FloatArray


def draw_fleet_noise(seed: int, steps: int, n_cameras: int, n_robots: int, n_landmarks: int) -> FleetNoise:
    """The fleet's common random numbers from ``numpy.random.default_rng(seed)``."""
    check_seed(seed)
    rng = np.random.default_rng(seed)
    k, nc, nr, nl = steps, n_cameras, n_robots, n_landmarks
    cams = np.empty((nc, k, 2))  # each camera's draws, then (K, N_c, 2); each block drawn in its place
    meas = np.empty((nc, k, nr + 1, 2))  # each camera's measurement draws, landmark 0 first
    rng.standard_normal((k, 2), out=cams[0])
    robots = rng.standard_normal((k, nr, 2))
    rng.standard_normal((k, nr + 1, 2), out=meas[0])
    if nc > 1:
        rng.standard_normal((nc - 1, k, 2), out=cams[1:])
        rng.standard_normal((nc - 1, k, nr + 1, 2), out=meas[1:])
    landmarks = np.empty((k, nc, nl, 2))
    landmarks[:, :, 0] = meas[:, :, 0].transpose(1, 0, 2)
    if nl > 1:
        landmarks[:, :, 1:] = rng.standard_normal((nc, k, nl - 1, 2)).transpose(1, 0, 2, 3)
    return FleetNoise(
        np.ascontiguousarray(cams.transpose(1, 0, 2)),
        robots,
        np.ascontiguousarray(meas[:, :, 1:].transpose(1, 0, 2, 3)),
        landmarks,
    )


@dataclass(frozen=True)
class FleetMeasurement:
    """What the fleet's cameras measured at t_k.

    Attributes:
        landmarks: camera c's s̄ of landmark l, c − m_l + n [m], (N_c, N_l, 2).
        robots: camera c's s̄ of robot i, r_i − c + n [m], (N_c, N_r, 2).
        seen_landmarks: (N_c, N_l) bool. seen_robots: (N_c, N_r) bool.
        sigma: each camera's σ_s of the step [m], (N_c,).
        known: each camera's on-board states (its own, the sensor's and the robots'), by log-array name.
        truth: the real states (simulation only): ``cameras`` (N_c, 2), ``robots`` (N_r, 2).
    """

    landmarks: FloatArray
    robots: FloatArray
    seen_landmarks: BoolArray
    seen_robots: BoolArray
    sigma: FloatArray
    known: tuple[dict[str, Any], ...]
    truth: dict[str, FloatArray] | None = None


class FleetModels:
    """The runtime models of a fleet: per camera its vehicle model and one sensor model per landmark (the
    landmark is the sensor's), and one robot model for all."""

    def __init__(self, fleet: FleetScenario) -> None:
        self.fleet = fleet
        self.cameras: list[CameraModel] = [camera_model(fleet.view(c)) for c in range(fleet.n_cameras)]
        self.sensors: list[list[SensorModel]] = [
            [sensor_model(fleet.view(c, lm)) for lm in range(fleet.n_landmarks)] for c in range(fleet.n_cameras)
        ]
        self.robots = robot_model(fleet.view(0))


class FleetWorld:
    """Real states of a fleet run, their noise and the cameras' measurements."""

    def __init__(self, fleet: FleetScenario, models: FleetModels | None = None) -> None:
        self.fleet = fleet
        self.models = models if models is not None else FleetModels(fleet)
        self.cameras: FloatArray
        self.robots: FloatArray
        self.landmarks = np.array(fleet.landmarks, dtype=float)

    def reset(self, noise: FleetNoise) -> None:
        m = self.models
        self.cameras = np.array([cam.start for cam in m.cameras], dtype=float)
        self.robots = m.robots.start.copy()
        self.robot_state: dict[str, Any] = dict(m.robots.start_state())
        self.camera_state: list[dict[str, Any]] = [
            {**cam.start_state(), **m.sensors[c][0].start_state()} for c, cam in enumerate(m.cameras)
        ]
        self._n_cameras = np.stack([cam.scale_noise(noise.cameras[:, c]) for c, cam in enumerate(m.cameras)], axis=1)
        self._n_robots = m.robots.scale_noise(noise.robots)
        self._noise = noise

    def known(self, c: int) -> dict[str, Any]:
        return {**self.camera_state[c], **self.robot_state}

    def measure(self, k: int) -> FleetMeasurement:
        m, nz = self.models, self._noise
        nc, nl, nr = len(m.cameras), len(m.sensors[0]), self.robots.shape[0]
        lms = np.empty((nc, nl, 2))
        rob = np.empty((nc, nr, 2))
        seen_l = np.empty((nc, nl), dtype=bool)
        seen_r = np.empty((nc, nr), dtype=bool)
        sig = np.empty(nc)
        known = tuple(self.known(c) for c in range(nc))
        truth = {"cameras": self.cameras, "robots": self.robots}
        at_once = getattr(m.sensors[0][0], "measure_fleet", None)
        if at_once is not None:  # the sensor measures every camera at once (the same numbers as one by one)
            sensors = [row[0] for row in m.sensors]
            lms, rob, seen_l, seen_r = at_once(
                sensors,
                self.cameras,
                self.robots,
                self.landmarks,
                nz.landmark_measurements[k],
                nz.robot_measurements[k],
            )
            sig = np.array([s.sigma for s in sensors], dtype=float)
            return FleetMeasurement(lms, rob, seen_l, seen_r, sig, known, truth)
        for c in range(nc):
            standard = np.concatenate([nz.landmark_measurements[k, c, :1], nz.robot_measurements[k, c]])
            first = m.sensors[c][0].measure(self.cameras[c], self.robots, standard, known[c])
            lms[c, 0], rob[c] = first.values[0], first.values[1:]
            seen_l[c, 0], seen_r[c] = first.seen[0], first.seen[1:]
            sig[c] = m.sensors[c][0].sigma if first.sigma is None else first.sigma
            for lm in range(1, nl):  # the other landmarks, each by the sensor model that has it
                one = m.sensors[c][lm].measure(
                    self.cameras[c], self.robots[:0], nz.landmark_measurements[k, c, lm : lm + 1], known[c]
                )
                lms[c, lm], seen_l[c, lm] = one.values[0], one.seen[0]
        return FleetMeasurement(lms, rob, seen_l, seen_r, sig, known, truth)

    def apply(self, k: int, u_cameras: FloatArray, u_robots: FloatArray, inputs: list[dict[str, float]]) -> None:
        """Apply step k's commands with their noise: cameras, robots and their states at t_{k+1}, eq. (1)."""
        m = self.models
        cams = np.empty_like(self.cameras)
        for c, cam in enumerate(m.cameras):
            state = self.known(c)
            velocity, camera_state, _ = cam.actuate(state, u_cameras[c])
            cams[c] = cam.step(self.cameras[c], velocity, self._n_cameras[k, c])
            sensor_state, _ = m.sensors[c][0].advance(state, inputs[c] if inputs else {})
            self.camera_state[c] = {**self.camera_state[c], **camera_state, **sensor_state}
        self.cameras = cams
        n = self._n_robots[k]
        state = self.robot_state
        self.robots = m.robots.step(self.robots, u_robots, n, state)
        self.robot_state = {**state, **m.robots.advance(state, u_robots, n)}


class LoggedFleet:
    """A fleet run's log as the loop's measurement source: ``measure(k)`` is step k's logged measurement."""

    def __init__(self, arrays: dict[str, NDArray[Any]]) -> None:
        self.a = arrays
        self.cameras = arrays["cameras"][0]
        self.robots = arrays["robots"][0]

    def reset(self, noise: Any) -> None:
        self.cameras, self.robots = self.a["cameras"][0], self.a["robots"][0]

    def measure(self, k: int) -> FleetMeasurement:
        a = self.a
        self.cameras, self.robots = a["cameras"][k], a["robots"][k]
        nc = a["cameras"].shape[1]
        return FleetMeasurement(
            a["measurement_landmarks"][k],
            a["measurement_robots"][k],
            a["seen_landmarks"][k],
            a["seen_robots"][k],
            a["measurement_sigma"][k],
            tuple({} for _ in range(nc)),
        )

    def apply(self, k: int, u_cameras: Any, u_robots: Any, inputs: Any) -> None:
        """The world moved already (the log holds where it went)."""
