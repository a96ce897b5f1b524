"""Estimation for a fleet: each camera's own model, the robots' models shared (docs/interpretation.md §18).

Targets of camera c (its *view*, the single camera's layout): 0 its own need of a landmark (its model c_m,c,
corrected by any landmark it sees), i robot i. States: the N_c cameras, then the N_r robots.

- ``paper`` (:class:`FleetPaperEstimator`): the paper's estimator camera by camera. A camera that sees landmarks
  takes c_m,c ← s̄ + m_l from the first one (12) and p_c ← σ_s,c²; a robot seen by cameras takes
  r_im ← s̄_ci + c_m,c from the one (after its correction) of least p_c, the lowest index on a tie, so the robot
  inherits that camera's error, and p_i ← σ_s,c² (17). Prediction (19) and growth (18) per target as the paper's.
- ``kalman`` (:class:`FleetKalmanEstimator`): one joint filter per axis over every camera and robot, the filter
  of one camera (:mod:`vsmpc.estimators.kalman`) with H rows e_c (camera c sees landmark l: s̄ + m_l = c_c + n)
  and e_i − e_c (camera c sees robot i), each row's noise that camera's σ_s², fused at once in the Joseph form.
  Camera c's view of robot i is the variance of r_i − c_c (what decides whether c sees i where it flies).

Thresholds: camera c's p_max = σ_s,c² + Nmin_0,c τ² σ_c² with Nmin_0,c = min_i Nmin_i,c (26); robot i's with
Nmin_i = |δ⁻|² / (9 τ² (max_c σ_c² + σ_i²)) (25) over the noisiest camera (any camera may be the one that serves
it) and σ_s the largest of the cameras' (23); for the filter p_max_i = σ_s² + δ⁻²/9 as for one camera. With one
camera every number is the single camera's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.fleet.world import FleetMeasurement, FleetModels
from vsmpc.uncertainty import sigmas

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def fleet_sigmas(fleet: FleetScenario) -> tuple[FloatArray, FloatArray]:
    """(σ_c of each camera, σ_i of each robot) [m/s], the models' noise bounds."""
    cams = np.array([sigmas(fleet.view(c))[0] for c in range(fleet.n_cameras)])
    return cams, sigmas(fleet.view(0))[1:]


def fleet_thresholds(fleet: FleetScenario, kind: str = "paper") -> tuple[FloatArray, FloatArray, FloatArray]:
    """(p_max of each camera (N_c,), p_max of each robot (N_r,), Nmin of every view (N_c, N_r+1)) [m²]."""
    sc, sr = fleet_sigmas(fleet)
    tau, d2 = fleet.tau, fleet.tolerance.delta_minus**2
    sigma_s = np.array([s.sigma for s in fleet.sensors])
    n_view = d2 / (9 * tau**2 * (sc[:, None] ** 2 + sr[None, :] ** 2))  # Nmin_i for camera c, (N_c, N_r)
    n_cam = n_view.min(axis=1)
    p_cam = sigma_s**2 + n_cam * tau**2 * sc**2
    n_rob = d2 / (9 * tau**2 * (sc.max() ** 2 + sr**2))
    if kind == "kalman":
        p_rob = np.full(n_rob.size, sigma_s.max() ** 2 + d2 / 9)
    else:
        p_rob = sigma_s.max() ** 2 + n_rob * tau**2 * sr**2
    n_min = np.concatenate([n_cam[:, None], np.broadcast_to(n_rob, (fleet.n_cameras, n_rob.size))], axis=1)
    return p_cam, p_rob, n_min


class FleetPaperEstimator:
    """The paper's estimator for a fleet (the module docstring)."""

    name = "paper"

    def __init__(self, fleet: FleetScenario, models: FleetModels) -> None:
        self.fleet, self.models = fleet, models
        self.tau = fleet.tau
        self.sigma_cam, self.sigma_rob = fleet_sigmas(fleet)
        self.sigma_s = np.array([s.sigma for s in fleet.sensors])
        self.landmarks = np.array(fleet.landmarks, dtype=float)
        p_cam, p_rob, self.n_min = fleet_thresholds(fleet, "paper")
        self.threshold_cameras, self.threshold_robots = p_cam, p_rob
        self.growth_cameras = self.tau**2 * self.sigma_cam**2
        self.growth_robots = self.tau**2 * self.sigma_rob**2
        self._constants()
        self.reset()

    def _constants(self) -> None:
        """The views' thresholds and growth, (N_c, N_r+1): the same at every step."""
        nc, nr = self.sigma_cam.size, self.sigma_rob.size
        self._threshold_views = np.concatenate(
            [self.threshold_cameras[:, None], np.broadcast_to(self.threshold_robots, (nc, nr))], axis=1
        )
        self._growth_views = self._growth()

    def _growth(self) -> FloatArray:
        nc = self.sigma_cam.size
        return np.concatenate(
            [self.growth_cameras[:, None], np.broadcast_to(self.growth_robots, (nc, self.growth_robots.size))], axis=1
        )

    def reset(self) -> None:
        m = self.models
        self.cameras_model = np.array([cam.start for cam in m.cameras], dtype=float)
        self.robots_model = m.robots.start.copy()
        self.p_cameras = self.sigma_s**2
        self.p_robots = np.full(self.sigma_rob.size, self.sigma_s.max() ** 2)
        self.seen_cameras: BoolArray = np.zeros(self.sigma_cam.size, dtype=bool)
        self.seen_robots: BoolArray = np.zeros(self.sigma_rob.size, dtype=bool)
        self.robot_known: dict[str, Any] = dict(m.robots.start_state())
        self._sigma_s = self.sigma_s.copy()

    def correct(self, ms: FleetMeasurement) -> None:
        nc = self.cameras_model.shape[0]
        self._sigma_s = np.asarray(ms.sigma, dtype=float)
        s2 = self._sigma_s**2
        self.seen_cameras = np.asarray(ms.seen_landmarks.any(axis=1), dtype=bool)
        for c in range(nc):
            if self.seen_cameras[c]:
                lm = int(np.argmax(ms.seen_landmarks[c]))
                self.cameras_model[c] = ms.landmarks[c, lm] + self.landmarks[lm]
        self.p_cameras = np.where(self.seen_cameras, s2, self.p_cameras)
        self.seen_robots = np.asarray(ms.seen_robots.any(axis=0), dtype=bool)
        if self.seen_robots.any():
            # the camera of least uncertainty among those that see each robot (lowest index on a tie)
            cost = np.where(ms.seen_robots, self.p_cameras[:, None], np.inf)
            who = np.argmin(cost, axis=0)
            i = np.flatnonzero(self.seen_robots)
            c = who[i]
            self.robots_model[i] = ms.robots[c, i] + self.cameras_model[c]
            self.p_robots = self.p_robots.copy()
            self.p_robots[i] = s2[c]
        self.robot_known = {k: v for k, v in ms.known[0].items() if k in self.robot_known} or self.robot_known

    # the views of each camera: 0 its landmark need, i robot i
    def views(self) -> tuple[FloatArray, FloatArray]:
        """(uncertainty (N_c, N_r+1), thresholds (N_c, N_r+1)) [m²]: camera c's view."""
        unc = np.empty(self._threshold_views.shape)
        unc[:, 0] = self.p_cameras
        unc[:, 1:] = self.p_robots
        return unc, self._threshold_views

    def growth(self) -> FloatArray:
        """Per-step growth of every view's p (N_c, N_r+1) [m²]."""
        return self._growth_views

    def seen_views(self) -> BoolArray:
        nc = self.p_cameras.size
        return np.concatenate(
            [self.seen_cameras[:, None], np.broadcast_to(self.seen_robots, (nc, self.seen_robots.size))], axis=1
        )

    def predict(self, horizon: int) -> FloatArray:
        """(19) per view: σ_s² (of the camera that saw it: p after the correction) if seen at t_k, else
        p + N τ² σ², (N_c, N_r+1)."""
        unc, _ = self.views()
        return np.where(self.seen_views(), unc, unc + horizon * self.growth())

    @property
    def uncertainty(self) -> FloatArray:
        """The fleet's p: each camera's, then each robot's, (N_c + N_r,) [m²]."""
        return np.concatenate([self.p_cameras, self.p_robots])

    @property
    def thresholds(self) -> FloatArray:
        return np.concatenate([self.threshold_cameras, self.threshold_robots])

    @property
    def covariance(self) -> FloatArray:
        """p · I of every state (the cameras, then the robots), (N_c + N_r, 2, 2)."""
        return self.uncertainty[:, None, None] * np.eye(2)

    def propagate(self, u_cameras: FloatArray, u_robots: FloatArray) -> None:
        m = self.models
        for c, cam in enumerate(m.cameras):
            self.cameras_model[c] = cam.step(self.cameras_model[c], u_cameras[c])
        self.robots_model = m.robots.step(self.robots_model, u_robots, state=self.robot_known)
        self.robot_known = {**self.robot_known, **m.robots.advance(self.robot_known, u_robots)}
        self.p_cameras = self.p_cameras + self.growth_cameras
        self.p_robots = self.p_robots + self.growth_robots


class FleetKalmanEstimator(FleetPaperEstimator):
    """One joint Kalman filter per axis over every camera and robot (the module docstring)."""

    name = "kalman"

    def __init__(self, fleet: FleetScenario, models: FleetModels) -> None:
        if not models.robots.isotropic:
            raise InputError(
                "estimator.kind",
                "kalman",
                "a fleet's Kalman filter needs robots with isotropic noise (the point robots)",
            )
        super().__init__(fleet, models)
        p_cam, p_rob, self.n_min = fleet_thresholds(fleet, "kalman")
        self.threshold_cameras, self.threshold_robots = p_cam, p_rob
        self.q = self.tau**2 * np.concatenate([self.sigma_cam, self.sigma_rob]) ** 2
        self._constants()

    def reset(self) -> None:
        super().reset()
        nc, nr = self.sigma_cam.size, self.sigma_rob.size
        self.mean = np.concatenate([self.cameras_model, self.robots_model])
        v = self.fleet.estimator.start_variance
        if v is None:  # the paper's p_j(t_0) = σ_s²: each camera's own, the noisiest camera's for the robots
            self.P = np.diag(np.concatenate([self.sigma_s**2, np.full(nr, self.sigma_s.max() ** 2)]))
        else:
            self.P = v * np.eye(nc + nr)
        self._n = (nc, nr)
        self._publish()

    def _publish(self) -> None:
        nc = self._n[0]
        self.cameras_model = self.mean[:nc].copy()
        self.robots_model = self.mean[nc:].copy()
        self.p_cameras = np.diag(self.P)[:nc].copy()
        rel = self._relative(self.P)
        self.p_robots = rel.min(axis=0)
        self._rel = rel

    def _relative(self, p: FloatArray) -> FloatArray:
        """Var(r_i − c_c), (N_c, N_r)."""
        nc, _ = self._n
        d = np.diag(p)
        return d[None, nc:] + d[:nc, None] - 2 * p[:nc, nc:]

    def correct(self, ms: FleetMeasurement) -> None:
        nc, nr = self._n
        self._sigma_s = np.asarray(ms.sigma, dtype=float)
        self.seen_cameras = np.asarray(ms.seen_landmarks.any(axis=1), dtype=bool)
        self.seen_robots = np.asarray(ms.seen_robots.any(axis=0), dtype=bool)
        rows, ys, rs = [], [], []
        n = nc + nr
        for c in range(nc):
            for lm in np.flatnonzero(ms.seen_landmarks[c]):
                h = np.zeros(n)
                h[c] = 1.0
                rows.append(h)
                ys.append(ms.landmarks[c, lm] + self.landmarks[lm])
                rs.append(self._sigma_s[c] ** 2)
            for i in np.flatnonzero(ms.seen_robots[c]):
                h = np.zeros(n)
                h[nc + i], h[c] = 1.0, -1.0
                rows.append(h)
                ys.append(ms.robots[c, i])
                rs.append(self._sigma_s[c] ** 2)
        if rows:
            h = np.array(rows)
            y = np.array(ys)
            r = np.diag(rs)
            ph = self.P @ h.T
            s = h @ ph + r
            gain = np.linalg.solve(s, ph.T).T
            self.mean = self.mean + gain @ (y - h @ self.mean)
            a = np.eye(n) - gain @ h
            p = a @ self.P @ a.T + gain @ r @ gain.T
            self.P = 0.5 * (p + p.T)
        self.robot_known = {k: v for k, v in ms.known[0].items() if k in self.robot_known} or self.robot_known
        self._publish()

    def views(self) -> tuple[FloatArray, FloatArray]:
        unc = np.concatenate([self.p_cameras[:, None], self._rel], axis=1)
        return unc, self._threshold_views

    def _growth(self) -> FloatArray:
        """Var(r_i − c_c) grows by τ²(σ_c² + σ_i²) a step."""
        return np.concatenate(
            [self.growth_cameras[:, None], self.growth_cameras[:, None] + self.growth_robots[None, :]], axis=1
        )

    def predict(self, horizon: int) -> FloatArray:
        p = self.P + horizon * np.diag(self.q)
        nc = self._n[0]
        return np.concatenate([np.diag(p)[:nc, None], self._relative(p)], axis=1)

    @property
    def covariance(self) -> FloatArray:
        return np.diag(self.P)[:, None, None] * np.eye(2)

    def propagate(self, u_cameras: FloatArray, u_robots: FloatArray) -> None:
        nc, _ = self._n
        m = self.models
        mean = np.empty_like(self.mean)
        for c, cam in enumerate(m.cameras):
            mean[c] = cam.step(self.mean[c], u_cameras[c])
        mean[nc:] = m.robots.step(self.mean[nc:], u_robots, state=self.robot_known)
        self.robot_known = {**self.robot_known, **m.robots.advance(self.robot_known, u_robots)}
        self.mean = mean
        self.P = self.P + np.diag(self.q)
        self._publish()


def make_fleet_estimator(name: str, fleet: FleetScenario, models: FleetModels) -> FleetPaperEstimator:
    """The fleet's estimator by name: ``paper`` or ``kalman``."""
    if name == "paper":
        return FleetPaperEstimator(fleet, models)
    if name == "kalman":
        return FleetKalmanEstimator(fleet, models)
    raise InputError("estimator.kind", name, "a fleet runs the paper or kalman estimator")
