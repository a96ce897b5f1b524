"""Estimators: the interface (:mod:`vsmpc.estimators.base`) and the registry of implementations.

A new estimator is one new module with a class following :class:`Estimator` and one
``ESTIMATORS.register`` line below; the conformance tests run over every registered name.
"""

from __future__ import annotations

from collections.abc import Callable

from vsmpc.estimators.base import Estimator
from vsmpc.estimators.kalman import KalmanEstimator
from vsmpc.estimators.paper import PaperEstimator
from vsmpc.registry import Registry
from vsmpc.scenario import Scenario
from vsmpc.vehicles import CameraModel, RobotModel

EstimatorFactory = Callable[[Scenario, CameraModel, RobotModel], Estimator]

ESTIMATORS: Registry[EstimatorFactory] = Registry("estimator", "estimator.kind")
"""Estimators by name: a factory ``(scenario, camera model, robot model) -> Estimator``."""
ESTIMATORS.register("paper", PaperEstimator)


def _kalman(scenario: Scenario, camera: CameraModel, robots: RobotModel) -> Estimator:
    """The joint Kalman filter: per axis for point robots, over both axes for unicycles (§13)."""
    if robots.has_heading:
        from vsmpc.estimators.kalman_joint import JointKalmanEstimator

        return JointKalmanEstimator(scenario, camera, robots)
    return KalmanEstimator(scenario, camera, robots)


ESTIMATORS.register("kalman", _kalman)


def make_estimator(name: str, scenario: Scenario, camera: CameraModel, robots: RobotModel) -> Estimator:
    """The estimator ``name`` (``paper``, ``kalman``) for the scenario and vehicle models."""
    return ESTIMATORS.get(name)(scenario, camera, robots)


__all__ = ["ESTIMATORS", "Estimator", "KalmanEstimator", "PaperEstimator", "make_estimator"]
