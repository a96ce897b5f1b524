"""The paper's estimator: a model overwritten by each measurement, one scalar uncertainty per target.

- Correction (12), landmark first: c_m ← s̄_c + m if the landmark is in view; then r_im ← s̄_i + c_m
  for each robot in view, with the camera model just corrected; p_j ← σ_s² for every target
  seen (17) (docs/interpretation.md §2).
- Prediction (19), literally: p_j(t_{k+N}) = σ_s² if j was seen at t_k, else p_j(t_k) + N τ² σ_j²
  (§3).
- Propagation: c_m ← c_m + τ u_c, r_im ← r_im + τ u_i (3), through the vehicle models the
  simulation uses too; p_j ← p_j + τ² σ_j² (18).
- Thresholds p_max_j (23) from Nmin_j (25)–(26), kept real-valued (§5).
- Beyond the paper (§13): unicycle robots move their models with the known headings, and σ_j is
  the isotropic bound of their linearised noise; with a camera at a variable altitude a sighting
  resets p_j to σ_s(h)² of that step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.estimators.base import EstimatorSetup, zero_seen
from vsmpc.scenario import Scenario
from vsmpc.sensing import Measurement
from vsmpc.uncertainty import predict, propagate
from vsmpc.vehicles import CameraModel, RobotModel

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
_EYE2 = np.eye(2)


class PaperEstimator:
    """Scalar random-walk uncertainties p_j and models overwritten by measurements, eqs (12), (17)–(19)."""

    name = "paper"

    def __init__(self, scenario: Scenario, camera: CameraModel, robots: RobotModel) -> None:
        setup = EstimatorSetup.of(scenario, camera, robots)
        self.camera, self.robots, self.tau, self.sigma_s = camera, robots, setup.tau, setup.sigma_s
        self.landmark, self.sigmas, self.n_min = setup.landmark, setup.sigmas, setup.n_min
        self.thresholds = setup.paper_thresholds
        self.growth = self.tau**2 * self.sigmas**2
        """τ² σ_j², the growth of (18)."""
        self.reset()

    def reset(self) -> None:
        self.camera_model = self.camera.start.copy()
        self.robots_model = self.robots.start.copy()
        self.uncertainty = np.full(self.sigmas.size, self.sigma_s**2)
        self.seen = zero_seen(self.sigmas.size)
        start = self.robots.start_heading
        self.robots_heading = None if start is None else start.copy()
        self._sigma_s = self.sigma_s

    def correct(self, measurement: Measurement) -> BoolArray:
        values, seen = measurement.values, measurement.seen
        cm = values[0] + self.landmark if seen[0] else self.camera_model.copy()
        self.camera_model = cm
        self.robots_model = np.where(seen[1:, None], values[1:] + cm, self.robots_model)
        if measurement.sigma is not None:  # a camera at a variable altitude: σ_s(h) of this step
            self._sigma_s = measurement.sigma
        self.uncertainty = np.where(seen, self._sigma_s**2, self.uncertainty)
        if measurement.headings is not None:  # known on board
            self.robots_heading = measurement.headings
        self.seen = seen
        return seen

    @property
    def covariance(self) -> FloatArray:
        """p_j · I, (N_r+1, 2, 2): the paper's p_j read as an isotropic covariance."""
        return self.uncertainty[:, None, None] * _EYE2

    def predict(self, horizon: int) -> FloatArray:
        return predict(self.uncertainty, self.seen, horizon, self.tau, self.sigmas, self._sigma_s)

    def propagate(self, u_camera: FloatArray, u_robots: FloatArray) -> None:
        self.camera_model = self.camera.step(self.camera_model, u_camera)
        self.robots_model = self.robots.step(self.robots_model, u_robots, headings=self.robots_heading)
        self.robots_heading = self.robots.turn(self.robots_heading, u_robots)
        self.uncertainty = propagate(self.uncertainty, self.tau, self.sigmas)
