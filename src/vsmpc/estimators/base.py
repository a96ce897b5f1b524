"""The estimator interface: it owns the models c_m, r_im and their uncertainties.

An estimator is stepped three times per step by the closed loop (docs/interpretation.md §1):

1. :meth:`Estimator.correct` with the step's :class:`~vsmpc.messages.Measurement`: corrects the
   models of the targets in view, eqs (9)–(12), and their uncertainties, eq. (17);
2. :meth:`Estimator.predict`: the uncertainties N steps ahead that selection (20) compares with
   the thresholds, eq. (19);
3. :meth:`Estimator.propagate` with the applied inputs: the models move as (3), the uncertainties
   grow as (18).

Its state after the correction is read through the attributes below. Index j = 0 is the
camera (corrected through the landmark), j = i robot i.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from vsmpc.messages import Measurement
from vsmpc.models.vehicle import CameraModel, RobotModel
from vsmpc.scenario import Scenario
from vsmpc.uncertainty import sigmas, thresholds

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class Estimator(Protocol):
    """Models, uncertainties and their thresholds.

    Attributes:
        name: the estimator's registry name.
        camera_model: c_m [m], world frame, (2,).
        robots_model: r_im [m], world frame, (N_r, 2).
        uncertainty: p_j [m²], (N_r+1,): the variance selection (20) compares with p_max_j.
        thresholds: p_max_j [m²], eq. (23), (N_r+1,).
        n_min: Nmin_j, eqs (25)–(26), (N_r+1,).
        covariance: the marginal covariance of the camera model (index 0) and of each robot
            model's position error [m²], (N_r+1, 2, 2); for the paper's estimator p_j · I.
    """

    name: str
    camera_model: FloatArray
    robots_model: FloatArray
    uncertainty: FloatArray
    thresholds: FloatArray
    n_min: FloatArray
    growth: FloatArray
    """Per-step growth of each p_j while unseen [m²], (N_r+1,): the slope of :meth:`predict`."""

    @property
    def covariance(self) -> FloatArray: ...

    def reset(self) -> None:
        """Back to the initial models c_m(t0) = c(t0), r_im(t0) = r_i(t0), p_j = σ_s²."""
        ...

    def correct(self, measurement: Measurement) -> BoolArray:
        """Fuse the targets in view (and take the measurement's on-board states, which the models need
        to move); returns which targets corrected their model, (N_r+1,)."""
        ...

    def predict(self, horizon: int) -> FloatArray:
        """p_j(t_{k+N}) for N = ``horizon`` from the state after :meth:`correct`, (N_r+1,)."""
        ...

    def propagate(self, u_camera: FloatArray, u_robots: FloatArray) -> None:
        """One step of the models (3) under the applied inputs, and of the uncertainties (18)."""
        ...


def zero_seen(n_targets: int) -> BoolArray:
    """No target seen (the state before the first correction)."""
    return np.zeros(n_targets, dtype=bool)


@dataclass(frozen=True, eq=False)
class EstimatorSetup:
    """What every estimator takes from the scenario: vehicle models, τ, σ_s, m, σ_j and Nmin_j (25)–(26)."""

    camera: CameraModel
    robots: RobotModel
    tau: float
    sigma_s: float
    landmark: FloatArray
    sigmas: FloatArray
    n_min: FloatArray
    paper_thresholds: FloatArray
    """p_max_j of (23) for the paper's p_j."""

    @classmethod
    def of(cls, scenario: Scenario, camera: CameraModel, robots: RobotModel) -> EstimatorSetup:
        th = thresholds(scenario)
        return cls(
            camera,
            robots,
            scenario.tau,
            scenario.sensor.sigma,
            np.array(scenario.landmark, dtype=float),
            sigmas(scenario),
            th.n_min,
            th.p_max,
        )
