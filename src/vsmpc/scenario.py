"""Scenario settings: typed, validated, immutable; the paper's as default.

All positions are world-frame [m], velocities [m/s], times [s]. The paper's scenario
(Sect. IV-A) is :func:`paper_scenario`; ``scenarios/paper.toml`` holds the same values and a
test checks that the two are equal.

A scenario file has the tables ``[simulation]``, ``[camera]``, ``[landmark]``, ``[sensor]``,
``[tolerance]``, optional ``[solver]``, and one ``[[robots]]`` entry per robot with a
``[robots.trajectory]`` table; see ``scenarios/paper.toml`` for every key with its unit. The
camera, the robots and the sensor each name a model (:mod:`vsmpc.models`): the scenario holds the
kind's record (:class:`Camera`, :class:`Robot`, :class:`Sensor`) with the model's own settings, and
the model checks them (:func:`check_models`). The
file format, both directions, is :mod:`vsmpc.scenario_file`. Every :class:`Scenario` is validated
when it is built, in code as from a file: wrong types, NaN/inf and out-of-range values are
rejected with an :class:`~vsmpc.errors.InputError` naming the field path (``robots[1].sigma``)
and the value.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

from vsmpc.errors import InputError
from vsmpc.limits import (  # re-exported: the ranges and checks of every scenario number
    _RANGES,
    MAX_HORIZON,
    MAX_LENGTH,
    MAX_ROBOTS,
    MAX_SPEED,
    MAX_STEPS,
    MAX_TAU,
    MIN_SIGMA,
    MIN_SPEED,
    MIN_TAU,
    check_integer,
    check_name,
    check_number,
)
from vsmpc.models import CAMERA_MODELS, ROBOT_MODELS, SENSOR_MODELS
from vsmpc.models.spec import Camera, Robot, Sensor, Vec2  # re-exported: the records of each kind
from vsmpc.trajectories import Circle, Trajectory


@dataclass(frozen=True)
class Tolerance:
    """Tolerances of eq. (22): δ⁻ for the selected target, δ⁺ for the others [m]."""

    delta_plus: float
    delta_minus: float


@dataclass(frozen=True)
class SolverSettings:
    """Settings of the MPC backends.

    Attributes:
        penalty_weight: W of the exact L1 penalty on the softened boxes (docs/interpretation.md §7), or ``"auto"``
            for the bound derived in :func:`vsmpc.problem.penalty_weight`.
        cobyla_max_time: NLopt ``maxtime`` per COBYLA call [s]; the paper's 40 ms. A wall-clock
            cap makes COBYLA runs depend on the machine's speed and load, so they are not
            repeatable bit for bit; 0 disables it, leaving ``cobyla_max_eval`` as the only cap
            (deterministic: the same seed gives the same run).
        cobyla_max_eval: NLopt ``maxeval`` per call (NLopt's COBYLA can overrun ``maxtime``).
        cobyla_xtol_rel: NLopt ``xtol_rel``.
        cobyla_xtol_abs: NLopt ``xtol_abs`` on every velocity [m/s].
        cobyla_watchdog: a COBYLA call with no answer after this long [s] is a hang (NLopt can
            loop for ever, issue #370): it runs in a child process that is then killed, and the
            step falls back. 0 runs COBYLA in this process, with no guard. Raise it with
            ``cobyla_max_time = 0``, whose calls may take seconds.
    """

    penalty_weight: float | Literal["auto"] = "auto"
    cobyla_max_time: float = 0.04
    cobyla_max_eval: int = 2000
    cobyla_xtol_rel: float = 1e-6
    cobyla_xtol_abs: float = 1e-6
    cobyla_watchdog: float = 1.0


@dataclass(frozen=True)
class EstimatorSettings:
    """The estimator of the models and their uncertainties (:mod:`vsmpc.estimators`).

    Attributes:
        kind: ``"paper"``, the paper's scalar uncertainties (17)–(19), or ``"kalman"``, a joint
            Kalman filter over the camera and the robots (docs/interpretation.md §11).
        start_variance: the Kalman filter's start covariance P(t_0) = v I per axis [m²]; None (the
            default) is σ_s², the paper's p_j(t_0) = σ_s² (§11). The models start at the real start
            positions, so a small v is the filter's exact prior in the simulator (§18: the NEES of
            a state the run never corrects is otherwise below 2). Read by ``kalman`` only, as the
            ``[solver] cobyla_*`` keys are by ``cobyla`` only; > 0 (a zero covariance makes the
            step-0 NEES 0/0).
    """

    kind: str = "paper"
    start_variance: float | None = None


@dataclass(frozen=True)
class ControllerSettings:
    """The MPC controller's choices beyond the paper (:mod:`vsmpc.controllers`).

    Attributes:
        selection: the selection policy: ``"paper"`` (rule (20)), ``"lookahead"``, ``"round-robin"``
            or ``"greedy"``.
        search: search around the selected target's model when the camera sits on it for
            ``search_after`` steps without seeing it (:mod:`vsmpc.controllers.search`).
        search_after: M, those steps.
        search_spacing: the distance between neighbouring cells of the search, in fields of view,
            in [0.05, 1]: at most 1 so that the rings leave no gap, at least 0.05 to bound the number of
            cells (the choice of 0.6: :mod:`vsmpc.controllers.search`).
    """

    selection: str = "paper"
    search: bool = False
    search_after: int = 2
    search_spacing: float = 0.6


@dataclass(frozen=True)
class Scenario:
    """A whole scenario: camera, landmark m [m], sensor, tolerances, robots, timing.

    Attributes:
        tau: sampling period τ [s].
        steps: number of steps K of a run (t_k = k τ, k = 0 … K−1).
        horizon: prediction horizon N (≥ 1), or ``"auto"`` for N from eq. (27).
    """

    name: str
    tau: float
    steps: int
    horizon: int | Literal["auto"]
    camera: Camera
    landmark: Vec2
    sensor: Sensor
    tolerance: Tolerance
    robots: tuple[Robot, ...]
    solver: SolverSettings = field(default_factory=SolverSettings)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    def with_(self, **changes: Any) -> Scenario:
        """A copy with some top-level fields changed (validated, as every scenario); a name that is not a
        field is an InputError naming it."""
        known = [f.name for f in fields(self)]
        for key, value in changes.items():
            if key not in known:
                raise InputError(key, value, f"not a field of Scenario (fields: {', '.join(known)})")
        return replace(self, **changes)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write this scenario as a TOML scenario file at ``path``, atomically; returns the path.

        The file reads back equal (``vsmpc.load(path) == self``) and ``vsmpc run path`` runs it bit for
        bit as ``vsmpc.simulate(self)`` does. Its first line, ``# written by vsmpc <version>``, marks it
        as vsmpc's: saving again replaces it, while a file vsmpc did not write is never replaced
        (InputError naming ``path``; :func:`vsmpc.scenario_toml.save`). The text is
        :func:`vsmpc.scenario_toml.dumps`."""
        from vsmpc.scenario_toml import save

        return save(self, path, {"camera": CAMERA_MODELS, "robot": ROBOT_MODELS, "sensor": SENSOR_MODELS})


def _check_pair(field: str, value: Any, limit: float = MAX_LENGTH) -> None:
    if not isinstance(value, tuple) or len(value) != 2:
        raise InputError(field, value, "expected a pair (x, y)")
    for axis in (0, 1):
        check_number(f"{field}[{axis}]", value[axis], limit=limit)


_TRAJECTORY_KEYS = {
    "centre": "length",
    "radius": "length",
    "start": "length",
    "position": "length",
    "points": "length",
    "amplitude": "length",
    "velocity": "speed",
    "speed": "speed",
    "angular_speed": "angular",
    "frequency": "angular",
    "phase": "phase",
    "times": "time",
}
_POSITIVE_TRAJECTORY_KEYS = ("radius", "angular_speed", "speed")


def _check_trajectory(field: str, traj: Any) -> None:
    """Every number of a trajectory's table finite and in its range, and its sizes and speeds > 0."""
    if not isinstance(traj, Trajectory):
        raise InputError(field, traj, "expected a trajectory (circle, line, waypoints, lissajous, static)")

    def walk(path: str, value: Any, key: str) -> None:
        if isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                walk(f"{path}[{i}]", v, key)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            kind = _TRAJECTORY_KEYS.get(key, "length")
            lo, hi = _RANGES[kind]
            positive = key in _POSITIVE_TRAJECTORY_KEYS
            v = check_number(path, value, positive=positive, limit=hi, minimum=None if positive else lo)
            if kind == "angular" and v != 0 and abs(v) < 1e-6:
                raise InputError(path, v, "must be 0 or at least 1e-6 rad/s in magnitude")

    for key, value in traj.to_dict().items():
        walk(f"{field}.{key}", value, key)


def _check_fields(s: Scenario) -> None:
    """Types and ranges of every field, with the path a scenario file would give it."""
    check_name("name", s.name)  # any printable text; the default folder is limits.folder_name(name)
    check_number("simulation.tau", s.tau, positive=True, minimum=MIN_TAU, limit=MAX_TAU)
    check_integer("simulation.steps", s.steps, minimum=1, maximum=MAX_STEPS)
    if not (isinstance(s.horizon, str) and s.horizon == "auto"):
        check_integer("simulation.horizon", s.horizon, minimum=1, maximum=MAX_HORIZON)
    if not isinstance(s.camera, Camera):
        raise InputError("camera", s.camera, "expected a Camera")
    if not isinstance(s.sensor, Sensor):
        raise InputError("sensor", s.sensor, "expected a Sensor")
    _check_pair("camera.position", s.camera.position)
    _check_pair("camera.velocity_min", s.camera.velocity_min, MAX_SPEED)
    _check_pair("camera.velocity_max", s.camera.velocity_max, MAX_SPEED)
    check_number("camera.sigma", s.camera.sigma, positive=True, minimum=MIN_SIGMA, limit=MAX_SPEED)
    _check_pair("landmark.position", s.landmark)
    _check_pair("sensor.fov_min", s.sensor.fov_min)
    _check_pair("sensor.fov_max", s.sensor.fov_max)
    check_number("sensor.sigma", s.sensor.sigma, positive=True, minimum=MIN_SIGMA, limit=MAX_LENGTH)
    if not isinstance(s.tolerance, Tolerance):
        raise InputError("tolerance", s.tolerance, "expected a Tolerance")
    check_number("tolerance.delta_plus", s.tolerance.delta_plus, limit=MAX_LENGTH)
    check_number("tolerance.delta_minus", s.tolerance.delta_minus, limit=MAX_LENGTH)
    sv = s.solver
    if not isinstance(sv, SolverSettings):
        raise InputError("solver", sv, "expected a SolverSettings")
    if not (isinstance(sv.penalty_weight, str) and sv.penalty_weight == "auto"):
        check_number("solver.penalty_weight", sv.penalty_weight, positive=True, limit=1e12)
    check_number("solver.cobyla_max_time", sv.cobyla_max_time, minimum=0.0, limit=3600.0)
    check_integer("solver.cobyla_max_eval", sv.cobyla_max_eval, minimum=1, maximum=10**7)
    check_number("solver.cobyla_xtol_rel", sv.cobyla_xtol_rel, positive=True, limit=1.0)
    check_number("solver.cobyla_xtol_abs", sv.cobyla_xtol_abs, positive=True, limit=MAX_SPEED)
    check_number("solver.cobyla_watchdog", sv.cobyla_watchdog, minimum=0.0, limit=3600.0)
    c = s.controller
    if not isinstance(c, ControllerSettings):
        raise InputError("controller", c, "expected a ControllerSettings")
    if not isinstance(c.selection, str) or not c.selection:
        raise InputError("controller.selection", c.selection, "expected the name of a selection policy")
    if not isinstance(c.search, bool):
        raise InputError("controller.search", c.search, "expected true or false")
    check_integer("controller.search_after", c.search_after, minimum=1, maximum=10**6)
    check_number("controller.search_spacing", c.search_spacing, limit=1.0, minimum=0.05)
    if not isinstance(s.estimator, EstimatorSettings):
        raise InputError("estimator", s.estimator, "expected an EstimatorSettings")
    if not isinstance(s.estimator.kind, str) or not s.estimator.kind:
        raise InputError("estimator.kind", s.estimator.kind, "expected the name of an estimator (paper, kalman)")
    if s.estimator.start_variance is not None:
        check_number("estimator.start_variance", s.estimator.start_variance, positive=True, limit=1e6)
    if not isinstance(s.robots, tuple):
        raise InputError("robots", s.robots, "expected a tuple of Robot")
    for i, r in enumerate(s.robots):
        if not isinstance(r, Robot):
            raise InputError(f"robots[{i}]", r, "expected a Robot")
        _check_trajectory(f"robots[{i}].trajectory", r.trajectory)
        _check_pair(f"robots[{i}].position", r.position)
        check_number(f"robots[{i}].sigma", r.sigma, positive=True, minimum=MIN_SIGMA, limit=MAX_SPEED)
        gain = check_number(f"robots[{i}].gain", r.gain, positive=True)
        if gain * s.tau >= 2.0:  # the discrete law (8), r ← r + τ k (r* − r), diverges for τ k ≥ 2
            raise InputError(f"robots[{i}].gain", gain, f"must be < 2 / tau = {2.0 / s.tau:g} (law (8) diverges)")
        if not gain * s.tau > 0.0:  # a gain so small that τ k rounds to 0: law (8) would not pull at all
            why = f"is too small: tau * gain = {gain * s.tau:g} (law (8) needs > 0)"
            raise InputError(f"robots[{i}].gain", gain, why)


def check_models(s: Scenario) -> None:
    """The models of the camera, the robots and the sensor: each known (its registry) and its settings
    valid (the model's own checks, naming the field as a scenario file would); the robots share one model."""
    for name, record, kind in (("camera", s.camera, Camera), ("sensor", s.sensor, Sensor)):
        if not isinstance(record, kind):
            raise InputError(name, record, f"expected a {kind.__name__}")
    CAMERA_MODELS.check(s.camera.model, "camera.model")
    CAMERA_MODELS.get(s.camera.model).check(s.camera, "camera", s)
    first = s.robots[0].model if s.robots else None
    for i, r in enumerate(s.robots):
        ROBOT_MODELS.check(r.model, f"robots[{i}].model")
        if r.model != first:
            kinds = sorted({x.model for x in s.robots})
            raise InputError(
                f"robots[{i}].model",
                r.model,
                f"all robots must have the same model (here: {', '.join(kinds)}; robots[0] is {first!r})",
            )
        ROBOT_MODELS.get(r.model).check(r, f"robots[{i}]", s)
    SENSOR_MODELS.check(s.sensor.model, "sensor.model")
    SENSOR_MODELS.get(s.sensor.model).check(s.sensor, "sensor", s)


def validate(s: Scenario) -> Scenario:
    """Check every field and the relations between fields; return ``s`` unchanged or raise InputError.

    Runs on every :class:`Scenario` built (``__post_init__``), in code or from a file, so a
    scenario object is valid by construction. Errors name the field as a scenario file would
    (``robots[1].sigma``).
    """
    _check_fields(s)
    check_models(s)
    if len(s.robots) == 0:
        raise InputError("robots", [], "at least one robot is needed")
    if len(s.robots) > MAX_ROBOTS:
        raise InputError("robots", f"{len(s.robots)} robots", f"at most {MAX_ROBOTS} robots are supported")
    if s.steps > MAX_STEPS:
        raise InputError("simulation.steps", s.steps, f"must be <= {MAX_STEPS}")
    for axis, a in enumerate("xy"):
        lo, hi = s.camera.velocity_min[axis], s.camera.velocity_max[axis]
        if not lo <= -MIN_SPEED:  # the camera must be able to move both ways on each axis
            raise InputError(f"camera.velocity_min[{axis}]", lo, f"must be < 0 (at most -{MIN_SPEED:g})")
        if not hi >= MIN_SPEED:
            raise InputError(f"camera.velocity_max[{axis}]", hi, f"must be > 0 (at least {MIN_SPEED:g})")
        lo, hi = s.sensor.fov_min[axis], s.sensor.fov_max[axis]
        if lo >= hi:
            raise InputError(f"sensor.fov_min[{axis}]", lo, f"must be < fov_max[{axis}] = {hi} ({a} axis)")
        # the box (21) of the selected target, s_min − δ⁻ ≤ s ≤ s_max + δ⁻, must not be empty
        half = (hi - lo) / 2
        if s.tolerance.delta_minus < -half - 1e-12:
            raise InputError(
                "tolerance.delta_minus",
                s.tolerance.delta_minus,
                f"must be >= -{half:g}: a larger negative tolerance empties the box (21) on the {a} axis",
            )
    if s.tolerance.delta_plus <= s.tolerance.delta_minus:
        raise InputError(
            "tolerance.delta_plus", s.tolerance.delta_plus, f"must be > delta_minus = {s.tolerance.delta_minus}"
        )
    if s.tolerance.delta_minus == 0 and s.tolerance.delta_plus == 0:
        raise InputError("tolerance.delta_minus", 0.0, "delta_minus and delta_plus cannot both be 0")
    if isinstance(s.horizon, int) and not (1 <= s.horizon <= MAX_HORIZON):
        raise InputError("simulation.horizon", s.horizon, f"must be between 1 and {MAX_HORIZON}")
    return s


def paper_scenario() -> Scenario:
    """The paper's scenario, Sect. IV-A (embedded default; equals ``scenarios/paper.toml``)."""
    return Scenario(
        name="paper",
        tau=0.04,
        steps=375,
        horizon=22,
        camera=Camera(position=(0.7, 0.6), velocity_min=(-2.0, -2.0), velocity_max=(2.0, 2.0), sigma=0.07),
        landmark=(0.5, 0.5),
        sensor=Sensor(fov_min=(-0.08, -0.08), fov_max=(0.08, 0.08), sigma=0.005),
        tolerance=Tolerance(delta_plus=2.0, delta_minus=-0.08),
        robots=(
            Robot(
                position=(0.5, 0.7),
                sigma=0.09,
                gain=1.0,
                trajectory=Circle(centre=(0.5, 0.9), radius=0.2, angular_speed=1.0, phase=-math.pi / 2),
            ),
            Robot(
                position=(1.0, 0.7),
                sigma=0.08,
                gain=1.0,
                trajectory=Circle(centre=(1.0, 0.5), radius=0.2, angular_speed=1.0, phase=math.pi / 2),
            ),
        ),
    )
