"""The vehicle and sensor models: one module each, one registry per kind, found by file name.

- :data:`CAMERA_MODELS`: the modules of :mod:`vsmpc.models.camera` (``single-integrator``, the
  paper's, and ``double-integrator``);
- :data:`ROBOT_MODELS`: :mod:`vsmpc.models.robot` (``point``, the paper's, ``per-axis``, ``unicycle``);
- :data:`SENSOR_MODELS`: :mod:`vsmpc.models.sensor` (``square``, the paper's, and ``pinhole``).

A new model is one new module in the folder of its kind, exporting ``MODEL`` (a
:class:`~vsmpc.models.spec.ModelSpec`): it is then a valid ``model`` of a scenario file, is
checked by the conformance tests and runs in every command, with no edit anywhere else. A model of
another distribution registers through the entry-point group ``vsmpc.plugins`` (``robot.NAME =
"package.module:MODEL"``). Listing or checking a model's name imports no model module.
"""

from __future__ import annotations

from typing import Any

from vsmpc.models.spec import (
    DEFAULT_CAMERA,
    DEFAULT_ROBOT,
    DEFAULT_SENSOR,
    Camera,
    CameraSpec,
    LogArray,
    ModelSpec,
    Robot,
    ScenarioView,
    Sensor,
)
from vsmpc.models.vehicle import CameraModel, RobotModel, SensorModel
from vsmpc.registry import Registry

CAMERA_MODELS: Registry[CameraSpec] = Registry(
    "model", "camera.model", plugin="camera", package="vsmpc.models.camera", first=DEFAULT_CAMERA
)
"""Camera models by name (:mod:`vsmpc.models.camera`)."""
ROBOT_MODELS: Registry[ModelSpec] = Registry(
    "model", "robots.model", plugin="robot", package="vsmpc.models.robot", first=DEFAULT_ROBOT
)
"""Robot models by name (:mod:`vsmpc.models.robot`)."""
SENSOR_MODELS: Registry[ModelSpec] = Registry(
    "model", "sensor.model", plugin="sensor", package="vsmpc.models.sensor", first=DEFAULT_SENSOR
)
"""Sensor models by name (:mod:`vsmpc.models.sensor`)."""
REGISTRIES: dict[str, Registry[Any]] = {
    "camera": CAMERA_MODELS,
    "robot": ROBOT_MODELS,
    "sensor": SENSOR_MODELS,
}
"""The three model registries by kind."""


def spec_of(kind: str, name: str) -> ModelSpec:
    """The model ``name`` of ``kind`` (``camera``, ``robot``, ``sensor``)."""
    return REGISTRIES[kind].get(name)


def specs(s: ScenarioView) -> tuple[CameraSpec, ModelSpec, ModelSpec]:
    """The scenario's camera, robot and sensor models (the robots all share one model)."""
    return (CAMERA_MODELS.get(s.camera.model), ROBOT_MODELS.get(s.robots[0].model), SENSOR_MODELS.get(s.sensor.model))


def camera_model(s: ScenarioView) -> CameraModel:
    """The scenario's camera model, built."""
    return CAMERA_MODELS.get(s.camera.model).build(s)  # type: ignore[return-value]


def robot_model(s: ScenarioView) -> RobotModel:
    """The scenario's robot model (all its robots), built."""
    return ROBOT_MODELS.get(s.robots[0].model).build(s)  # type: ignore[return-value]


def sensor_model(s: ScenarioView) -> SensorModel:
    """The scenario's sensor model, built."""
    return SENSOR_MODELS.get(s.sensor.model).build(s)  # type: ignore[return-value]


def log_arrays(s: ScenarioView) -> tuple[LogArray, ...]:
    """The log arrays the scenario's models add (camera's, sensor's, robots', in that order)."""
    cam, rob, sen = specs(s)
    return (*cam.arrays(s.camera), *sen.arrays(s.sensor), *rob.arrays(s.robots[0]))


def key_owner(kind: str, key: str, model: str) -> str | None:
    """For a key the model ``model`` does not read: which other models of ``kind`` read it
    (``only for model = "unicycle"``), or None (imports the kind's models: for error messages only)."""
    reg = REGISTRIES[kind]
    owners = []
    for name in reg.names():
        if name == model:
            continue
        try:
            if key in reg.get(name).keys:
                owners.append(name)
        except Exception:  # a plug-in that cannot be loaded does not own the key
            continue
    if not owners:
        return None
    return "only for model = " + " or ".join(f'"{o}"' for o in owners) + f' (this one is "{model}")'


def other_keys(kind: str, model: str) -> list[str]:
    """The keys of the other models of ``kind``, each model's in its order (imports them: for messages)."""
    out: list[str] = []
    for name in REGISTRIES[kind].names():
        if name == model:
            continue
        try:
            keys = REGISTRIES[kind].get(name).keys
        except Exception:  # a plug-in that cannot be loaded
            continue
        out.extend(k for k in keys if k not in out)
    return out


def chain_refusal(s: ScenarioView) -> str | None:
    """What of the scenario the per-axis chain solvers (``dp``, ``cobyla``) cannot fly, or None."""
    cam, _, sen = specs(s)
    return cam.chain_refusal(s.camera) or sen.chain_refusal(s.sensor)


def default_solver(s: ScenarioView) -> str:
    """The solver a command or a loop uses when none is named: ``dp``, or ``qp`` for a scenario whose
    models ``dp`` cannot fly (a double integrator, or an altitude the MPC chooses)."""
    return "qp" if chain_refusal(s) is not None else "dp"


def velocity_cameras() -> list[str]:
    """The camera models whose command is the velocity (imports them: for messages)."""
    out = []
    for name in CAMERA_MODELS.names():
        try:
            if CAMERA_MODELS.get(name).velocity_input:
                out.append(name)
        except Exception:  # a plug-in that cannot be loaded
            continue
    return out


__all__ = [
    "CAMERA_MODELS",
    "REGISTRIES",
    "ROBOT_MODELS",
    "SENSOR_MODELS",
    "Camera",
    "CameraModel",
    "CameraSpec",
    "LogArray",
    "ModelSpec",
    "Robot",
    "RobotModel",
    "Sensor",
    "SensorModel",
    "camera_model",
    "chain_refusal",
    "key_owner",
    "log_arrays",
    "other_keys",
    "robot_model",
    "sensor_model",
    "spec_of",
    "specs",
    "velocity_cameras",
]
