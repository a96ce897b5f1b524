"""Estimators: the interface (:mod:`vsmpc.estimators.base`) and the registry of implementations.

:data:`ESTIMATORS` (in :mod:`vsmpc.plugins`): ``paper`` (the paper's scalar uncertainties),
``kalman`` (a joint Kalman filter) and ``oracle`` (the real positions, for upper-bound studies). A
new estimator is one new module with a class following :class:`Estimator` and one
``ESTIMATORS.register`` line in :mod:`vsmpc.plugins` (or an entry point ``estimator.NAME``); the
conformance check :func:`vsmpc.testing.check_estimator` runs over every registered name.
"""

from __future__ import annotations

from typing import Any

from vsmpc.estimators.base import Estimator
from vsmpc.models.vehicle import CameraModel, RobotModel
from vsmpc.plugins import ESTIMATORS
from vsmpc.scenario import Scenario

_LAZY = {
    "KalmanEstimator": "vsmpc.estimators.kalman",
    "PaperEstimator": "vsmpc.estimators.paper",
    "JointKalmanEstimator": "vsmpc.estimators.kalman_joint",
    "OracleEstimator": "vsmpc.estimators.oracle",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'vsmpc.estimators' has no attribute {name!r}")


def make_estimator(name: str, scenario: Scenario, camera: CameraModel, robots: RobotModel) -> Estimator:
    """The estimator ``name`` (``paper``, ``kalman``, ``oracle``) for the scenario and vehicle models."""
    est: Estimator = ESTIMATORS.get(name)(scenario, camera, robots)
    return est


__all__ = ["ESTIMATORS", "Estimator", "KalmanEstimator", "PaperEstimator", "make_estimator"]
