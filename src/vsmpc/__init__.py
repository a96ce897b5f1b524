"""vsmpc: active perception by model predictive control (Cazy, Wieber, Robuffo Giordano, Chaumette).

A camera on a UAV, with a small field of view, keeps several ground robots on their planned
trajectories by looking at them now and then, and at a known landmark to correct its own drift.
An MPC with uncertainty-driven tolerance constraints decides where it flies.

The loop one step at a time is :class:`ClosedLoop`; :func:`simulate` runs it to the end. The
plug-in registries are :data:`BACKENDS`, :data:`CONTROLLERS`, :data:`SELECTIONS`,
:data:`ESTIMATORS`, :data:`CAMERA_MODELS` and :data:`ROBOT_MODELS` (README, "Python API").
"""

from vsmpc.backends import BACKENDS
from vsmpc.closed_loop import ClosedLoop, StepRecord
from vsmpc.controllers import CONTROLLERS, SELECTIONS, Observation
from vsmpc.errors import InputError
from vsmpc.estimators import ESTIMATORS
from vsmpc.runlog import RunLog
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.scenario_file import load
from vsmpc.simulation import simulate
from vsmpc.vehicles import CAMERA_MODELS, ROBOT_MODELS

__version__ = "0.2.0"
"""The version: the one place it is written (pyproject.toml reads it from here)."""
__all__ = [
    "BACKENDS",
    "CAMERA_MODELS",
    "CONTROLLERS",
    "ESTIMATORS",
    "ROBOT_MODELS",
    "SELECTIONS",
    "ClosedLoop",
    "InputError",
    "Observation",
    "RunLog",
    "Scenario",
    "StepRecord",
    "__version__",
    "load",
    "paper_scenario",
    "simulate",
]
