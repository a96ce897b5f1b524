"""The joint Kalman filter with both axes in one state, for robots whose noise is not isotropic (§11, §13).

The robot model gives each robot's one-step drift covariance Q_i (2 × 2) at the step's on-board
states (:meth:`~vsmpc.models.vehicle.RobotModel.process_covariance`): for a unicycle, whose reference
point P moves by τ R(θ) (v + n_v, ℓ (ω + n_ω)), the linearised τ² R(θ_i) diag(σ_v², ℓ²σ_ω²) R(θ_i)ᵀ,
which couples the axes unless σ_v = ℓ σ_ω. The state is then z = [x-axis of c, r_1 … r_Nr,
y-axis of the same] (2n entries, n = N_r + 1), with Q built each step at the known states, and
the filter of :mod:`vsmpc.estimators.kalman` otherwise unchanged: the same measurements (the
block-diagonal H), simultaneous fusion and the Joseph form.

The uncertainty that enters (19)–(20) is the largest eigenvalue of the 2×2 covariance of the
error that decides whether the target is seen (c for the landmark, r_i − c for robot i),
predicted N steps ahead as P + N Q at the current states; the thresholds are those of
:mod:`vsmpc.estimators.kalman` with σ_i the model's noise bound (a unicycle's isotropic
max(σ_v, ℓ σ_ω)), which keeps p_max_i = σ_s² + δ⁻²/9.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.estimators.base import Estimator
from vsmpc.estimators.kalman import KalmanEstimator, measurement_matrix
from vsmpc.messages import Measurement
from vsmpc.models.vehicle import CameraModel, RobotModel
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def largest_eigenvalue(c: FloatArray) -> FloatArray:
    """λ_max of symmetric 2×2 matrices (..., 2, 2)."""
    a, d, b = c[..., 0, 0], c[..., 1, 1], c[..., 0, 1]
    return np.asarray(0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b))


class JointKalmanEstimator(KalmanEstimator):
    """:class:`KalmanEstimator` over both axes at once, with the robot model's (linearised) noise."""

    name = "kalman"

    def reset(self) -> None:
        n = self.n_targets
        self.mean = np.concatenate([self.camera.start[None], self.robots.start]).astype(float)
        self.P = (self.sigma_s**2 if self.start_variance is None else self.start_variance) * np.eye(2 * n)
        """The joint covariance, (2n, 2n) [m²], x-axis entries first."""
        self.known = {**self.camera.start_state(), **self.robots.start_state()}
        self.seen = np.zeros(n, dtype=bool)
        self._publish()

    def _q(self) -> FloatArray:
        """Q (2n, 2n) at the current on-board states [m²]."""
        n = self.n_targets
        q = np.zeros((2 * n, 2 * n))
        q[0, 0] = q[n, n] = self.process[0, 0]
        cov = self.robots.process_covariance(self.known)
        i = np.arange(1, n)
        q[i, i] = cov[:, 0, 0]
        q[n + i, n + i] = cov[:, 1, 1]
        q[i, n + i] = cov[:, 0, 1]
        q[n + i, i] = cov[:, 1, 0]
        return q

    def _blocks(self, p: FloatArray) -> FloatArray:
        """The 2×2 blocks [[P_xx, P_xy], [P_yx, P_yy]] of every pair of targets, (n, n, 2, 2)."""
        n = self.n_targets
        return np.stack([np.stack([p[:n, :n], p[:n, n:]], -1), np.stack([p[n:, :n], p[n:, n:]], -1)], -2)

    def _visibility(self, p: FloatArray) -> FloatArray:
        """λ_max of the covariance of c (landmark) and of r_i − c (robot i), (n,)."""
        b = self._blocks(p)
        idx = np.arange(self.n_targets)
        diag = b[idx, idx]
        rel = diag + diag[0][None] - b[0, idx] - b[idx, 0]
        rel[0] = diag[0]
        return largest_eigenvalue(rel)

    def _publish(self) -> None:
        self.camera_model = self.mean[0].copy()
        self.robots_model = self.mean[1:].copy()
        self.uncertainty = self._visibility(self.P)
        idx = np.arange(self.n_targets)
        self.covariance = self._blocks(self.P)[idx, idx]

    def correct(self, measurement: Measurement) -> BoolArray:
        seen = np.asarray(measurement.seen, dtype=bool)
        self.seen = seen
        if measurement.known:
            self.known = measurement.known
        if seen.any():
            n = self.n_targets
            r = self.sigma_s**2 if measurement.sigma is None else measurement.sigma**2
            h1 = measurement_matrix(n, seen)
            m = h1.shape[0]
            h = np.zeros((2 * m, 2 * n))
            h[:m, :n], h[m:, n:] = h1, h1
            y = measurement.values[seen].copy()
            if seen[0]:
                y[0] += self.landmark
            z = self.mean.T.reshape(-1)
            ph = self.P @ h.T
            s = h @ ph + r * np.eye(2 * m)
            gain = np.linalg.solve(s, ph.T).T
            z = z + gain @ (y.T.reshape(-1) - h @ z)
            self.mean = z.reshape(2, n).T.copy()
            a = np.eye(2 * n) - gain @ h
            p = a @ self.P @ a.T + r * (gain @ gain.T)
            self.P = 0.5 * (p + p.T)
        self._publish()
        return seen

    def predict(self, horizon: int) -> FloatArray:
        return self._visibility(self.P + horizon * self._q())

    def propagate(self, u_camera: FloatArray, u_robots: FloatArray) -> None:
        q = self._q()  # the noise enters at the states of this step
        mean = np.empty_like(self.mean)
        mean[0] = self.camera.step(self.mean[0], u_camera)
        mean[1:] = self.robots.step(self.mean[1:], u_robots, state=self.known)
        self.known = {**self.known, **self.robots.advance(self.known, u_robots)}
        self.mean = mean
        self.P = self.P + q
        self._publish()


def make_kalman(scenario: Scenario, camera: CameraModel, robots: RobotModel) -> Estimator:
    """The factory of ``kalman``: per axis when the robots' noise is isotropic in every state (the paper's
    points, :class:`KalmanEstimator`), over both axes at once otherwise (:class:`JointKalmanEstimator`)."""
    if robots.isotropic:
        return KalmanEstimator(scenario, camera, robots)
    return JointKalmanEstimator(scenario, camera, robots)
