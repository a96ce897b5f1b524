"""The paper's estimator: a model overwritten by each measurement, one scalar uncertainty per target.

- Correction (12), landmark first: c_m ← s̄_c + m if the landmark is in view; then r_im ← s̄_i + c_m
  for each robot in view, with the camera model just corrected; p_j ← σ_s² for every target
  seen (17) (docs/interpretation.md §2).
- Prediction (19), literally: p_j(t_{k+N}) = σ_s² if j was seen at t_k, else p_j(t_k) + N τ² σ_j²
  (§3).
- Propagation: c_m ← c_m + τ u_c, r_im ← r_im + τ u_i (3), through the vehicle models the
  simulation uses too; p_j ← p_j + τ² σ_j² (18).
- Thresholds p_max_j (23) from Nmin_j (25)–(26), kept real-valued (§5).
- Beyond the paper (§13): the models move through the robot model with the measurement's on-board
  states (a unicycle's known headings), and σ_j is the model's noise bound (the isotropic bound of a
  unicycle's linearised noise); a sighting resets p_j to the measurement's σ_s² (σ_s(h)² of a camera
  at a variable altitude).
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
from vsmpc.uncertainty import predict, propagate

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
        self.known: Mapping[str, Any] = {**self.camera.start_state(), **self.robots.start_state()}
        """The on-board states of the last measurement (the robots' headings), advanced by :meth:`propagate`."""
        self._sigma_s = self.sigma_s

    def correct(self, measurement: Measurement) -> BoolArray:
        values, seen = measurement.values, measurement.seen
        cm = values[0] + self.landmark if seen[0] else self.camera_model.copy()
        self.camera_model = cm
        self.robots_model = np.where(seen[1:, None], values[1:] + cm, self.robots_model)
        if measurement.sigma is not None:  # a camera at a variable altitude: σ_s(h) of this step
            self._sigma_s = measurement.sigma
        self.uncertainty = np.where(seen, self._sigma_s**2, self.uncertainty)
        if measurement.known:  # known on board
            self.known = measurement.known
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
        self.robots_model = self.robots.step(self.robots_model, u_robots, state=self.known)
        self.known = {**self.known, **self.robots.advance(self.known, u_robots)}
        self.uncertainty = propagate(self.uncertainty, self.tau, self.sigmas)
