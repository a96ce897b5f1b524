"""A joint linear Kalman filter over the camera and all robots (docs/interpretation.md §11).

Per axis the state is x = [c, r_1 … r_Nr] (n = N_r + 1 entries); both axes have the same noise
levels and the same measurements, so they share one covariance P (n × n) while the mean X (n × 2)
holds both axes (column 0 x, column 1 y).

- Process (1): x⁺ = x + τ u + τ n, so F = I, the inputs are known and Q = τ² diag(σ_c², σ_1², …).
  The mean moves through the vehicle models the simulation uses ((3)); P ← P + Q.
- Measurements (9)–(11), noise σ_s² each: the landmark gives y_0 = s̄_c + m = c + n_s (row e_0 of H),
  robot i gives y_i = s̄_i = r_i − c + n_s (row e_i − e_0). Only targets in view are fused, in view
  decided by the noisy measurement as for the paper's estimator (12). All of a step's
  measurements are fused at once: K = P Hᵀ (H P Hᵀ + σ_s² I)⁻¹, X ← X + K (Y − H X) and the Joseph
  form P ← (I − K H) P (I − K H)ᵀ + σ_s² K Kᵀ.
- The uncertainty that enters (19)–(20) for target j is the variance of the error that decides
  whether j will be seen: for the landmark that of c, P_00; for robot i that of r_i − c,
  P_ii + P_00 − 2 P_0i. Predicted N steps ahead by the filter's own propagation (no measurement):
  P + N Q, i.e. + N τ² σ_c² for the landmark and + N τ² (σ_c² + σ_i²) for robot i.
- Thresholds keep the meaning of (23)–(26): Nmin_j of (25)–(26) unchanged, and p_max_j = σ_s² +
  Nmin_j × (the per-step growth of target j's variance): σ_s² + Nmin_0 τ² σ_c² for the landmark
  (as the paper), σ_s² + Nmin_i τ² (σ_c² + σ_i²) = σ_s² + δ⁻²/9 for robot i (``|δ⁻|`` at 3σ of the
  relative error, the premise of (25)).
- Initial state: the models start at the real start positions, P(t_0) = σ_s² I (the paper's
  p_j(t_0) = σ_s²), or v I with the scenario's ``[estimator] start_variance = v``.

:attr:`covariance` is the marginal covariance of the camera (index 0) and of each robot position,
P_jj · I (the axes are independent).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.estimators.base import EstimatorSetup, zero_seen
from vsmpc.messages import Measurement
from vsmpc.models.vehicle import CameraModel, RobotModel
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def measurement_matrix(n_targets: int, seen: BoolArray) -> FloatArray:
    """H (m × n) of the targets in view: row e_0 for the landmark, e_i − e_0 for robot i."""
    rows = np.flatnonzero(seen)
    h = np.zeros((rows.size, n_targets))
    h[np.arange(rows.size), rows] = 1.0
    h[rows > 0, 0] = -1.0
    return h


def fuse(
    mean: FloatArray,
    P: FloatArray,
    values: FloatArray,
    seen: BoolArray,
    landmark: FloatArray,
    r: float,
    eye: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """One fusion of the targets in view (at least one): (the new mean, the new P), Joseph form.

    The one place of this arithmetic: the estimator and the compiled loop (:mod:`vsmpc.engine`) both
    call it, so that their filters agree bit for bit."""
    h = measurement_matrix(P.shape[0], seen)
    y = values[seen].copy()
    if seen[0]:
        y[0] += landmark  # s̄_c + m = c + n_s
    ph = P @ h.T
    s = h @ ph + r * np.eye(h.shape[0])
    gain = np.linalg.solve(s, ph.T).T  # K = P Hᵀ S⁻¹ (S symmetric)
    mean = mean + gain @ (y - h @ mean)
    a = eye - gain @ h
    p = a @ P @ a.T + r * (gain @ gain.T)
    return mean, 0.5 * (p + p.T)


class KalmanEstimator:
    """The joint Kalman filter of the module docstring."""

    name = "kalman"

    def __init__(self, scenario: Scenario, camera: CameraModel, robots: RobotModel) -> None:
        setup = EstimatorSetup.of(scenario, camera, robots)
        self.camera, self.robots, self.tau, self.sigma_s = camera, robots, setup.tau, setup.sigma_s
        self.landmark, sig = setup.landmark, setup.sigmas
        self.n_targets = n = sig.size
        self.process = np.diag(self.tau**2 * sig**2)
        """Q = τ² diag(σ_c², σ_1², …, σ_Nr²) [m²], per axis."""
        self.growth = self.tau**2 * (sig**2 + np.concatenate([[0.0], np.full(n - 1, sig[0] ** 2)]))
        """Per-step growth of each target's visibility variance: τ²σ_c², τ²(σ_c² + σ_i²)."""
        self.n_min = setup.n_min
        self.thresholds = self.sigma_s**2 + setup.n_min * self.growth
        self.start_variance = scenario.estimator.start_variance
        """P(t_0) = v I [m²] when the scenario sets v (``estimator.start_variance``), else σ_s² I."""
        self._eye = np.eye(n)
        self.reset()

    def reset(self) -> None:
        self.mean = np.concatenate([self.camera.start[None], self.robots.start]).astype(float)
        """X (N_r+1, 2): row 0 the camera model, rows 1 … N_r the robot models [m]."""
        self.P = (self.sigma_s**2 if self.start_variance is None else self.start_variance) * self._eye
        """The joint covariance per axis, (N_r+1, N_r+1) [m²]."""
        self.seen = zero_seen(self.n_targets)
        self.known: Mapping[str, Any] = {**self.camera.start_state(), **self.robots.start_state()}
        """The on-board states of the last measurement, advanced by :meth:`propagate`."""
        self._publish()

    def _publish(self) -> None:
        """The views the closed loop reads: models, visibility variances, marginal covariances."""
        self.camera_model = self.mean[0].copy()
        self.robots_model = self.mean[1:].copy()
        d = np.diag(self.P)
        rel = d + d[0] - 2.0 * self.P[0]
        rel[0] = d[0]
        self.uncertainty = rel
        self.covariance = d[:, None, None] * np.eye(2)

    def correct(self, measurement: Measurement) -> BoolArray:
        seen = np.asarray(measurement.seen, dtype=bool)
        self.seen = seen
        if measurement.known:
            self.known = measurement.known
        if seen.any():
            r = self.sigma_s**2 if measurement.sigma is None else measurement.sigma**2  # σ_s(h)² at an altitude
            self.mean, self.P = fuse(self.mean, self.P, measurement.values, seen, self.landmark, r, self._eye)
        self._publish()
        return seen

    def predict(self, horizon: int) -> FloatArray:
        return self.uncertainty + horizon * self.growth

    def propagate(self, u_camera: FloatArray, u_robots: FloatArray) -> None:
        mean = np.empty_like(self.mean)
        mean[0] = self.camera.step(self.mean[0], u_camera)
        mean[1:] = self.robots.step(self.mean[1:], u_robots, state=self.known)
        self.known = {**self.known, **self.robots.advance(self.known, u_robots)}
        self.mean = mean
        self.P = self.P + self.process
        self._publish()
