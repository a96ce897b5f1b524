"""vsmpc: active perception by model predictive control (Cazy, Wieber, Robuffo Giordano, Chaumette).

A camera on a UAV, with a small field of view, keeps several ground robots on their planned
trajectories by looking at them now and then, and at a known landmark to correct its own drift.
An MPC with uncertainty-driven tolerance constraints decides where it flies.

The loop one step at a time is :class:`ClosedLoop` (the simulated :class:`World` and the
:class:`Agent`, which runs on board and meets the world only through a :class:`Measurement` and a
:class:`Command`); :func:`simulate` runs it to the end and :func:`replay` feeds a run's logged
measurements to a fresh agent. The plug-in registries are :data:`BACKENDS`, :data:`CONTROLLERS`,
:data:`SELECTIONS`, :data:`ESTIMATORS`, :data:`CAMERA_MODELS`, :data:`ROBOT_MODELS` and
:data:`SENSOR_MODELS` (:mod:`vsmpc.plugins`; docs/guide/extending.md).

Importing the package is light: each name is imported on first use, and numba only when a
compiled part runs.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

from vsmpc._version import __version__

_NAMES = {
    "BACKENDS": "vsmpc.plugins",
    "CONTROLLERS": "vsmpc.plugins",
    "SELECTIONS": "vsmpc.plugins",
    "ESTIMATORS": "vsmpc.plugins",
    "CAMERA_MODELS": "vsmpc.models",
    "ROBOT_MODELS": "vsmpc.models",
    "SENSOR_MODELS": "vsmpc.models",
    "Agent": "vsmpc.agent",
    "ClosedLoop": "vsmpc.closed_loop",
    "StepRecord": "vsmpc.closed_loop",
    "Command": "vsmpc.messages",
    "Measurement": "vsmpc.messages",
    "InputError": "vsmpc.errors",
    "Observation": "vsmpc.controllers.base",
    "RunLog": "vsmpc.runlog",
    "Scenario": "vsmpc.scenario",
    "paper_scenario": "vsmpc.scenario",
    "load": "vsmpc.scenario_file",
    "simulate": "vsmpc.simulation",
    "replay": "vsmpc.playback",
    "World": "vsmpc.world",
}
"""Each public name and the module that defines it."""

if TYPE_CHECKING:
    from vsmpc.agent import Agent
    from vsmpc.closed_loop import ClosedLoop, StepRecord
    from vsmpc.controllers.base import Observation
    from vsmpc.errors import InputError
    from vsmpc.messages import Command, Measurement
    from vsmpc.models import CAMERA_MODELS, ROBOT_MODELS, SENSOR_MODELS
    from vsmpc.playback import replay
    from vsmpc.plugins import BACKENDS, CONTROLLERS, ESTIMATORS, SELECTIONS
    from vsmpc.runlog import RunLog
    from vsmpc.scenario import Scenario, paper_scenario
    from vsmpc.scenario_file import load
    from vsmpc.simulation import simulate
    from vsmpc.world import World


def __getattr__(name: str) -> Any:
    module = _NAMES.get(name)
    if module is not None:
        value = getattr(importlib.import_module(module), name)
    elif not name.startswith("_") and importlib.util.find_spec(f"vsmpc.{name}") is not None:
        value = importlib.import_module(f"vsmpc.{name}")  # a submodule, as ``vsmpc.runlog``
    else:
        raise AttributeError(f"module 'vsmpc' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_NAMES])


__all__ = [
    "BACKENDS",
    "CAMERA_MODELS",
    "CONTROLLERS",
    "ESTIMATORS",
    "ROBOT_MODELS",
    "SELECTIONS",
    "SENSOR_MODELS",
    "Agent",
    "ClosedLoop",
    "Command",
    "InputError",
    "Measurement",
    "Observation",
    "RunLog",
    "Scenario",
    "StepRecord",
    "World",
    "__version__",
    "load",
    "paper_scenario",
    "replay",
    "simulate",
]
