"""What a model is: the scenario record of its kind, and the description every model module exports.

A **model** is one module of :mod:`vsmpc.models.camera`, :mod:`vsmpc.models.robot` or
:mod:`vsmpc.models.sensor`, named after its file (``double_integrator.py`` is the model
``double-integrator``). It exports ``MODEL``, a :class:`ModelSpec` that carries everything of the
model: its TOML table (:meth:`~ModelSpec.read`, :meth:`~ModelSpec.write`), its checks
(:meth:`~ModelSpec.check`, errors naming the field as a scenario file would), its noise bound for
(18) and (25) (:meth:`~ModelSpec.noise_bound`), the log arrays it adds (:attr:`~ModelSpec.arrays`,
with how to draw them) and its runtime object (:meth:`~ModelSpec.build`, a
:class:`~vsmpc.models.vehicle.CameraModel`, :class:`~vsmpc.models.vehicle.RobotModel` or
:class:`~vsmpc.models.vehicle.SensorModel`), which holds its dynamics, its noise, its extra state
and the parts of the MPC problem it adds.

A scenario holds, per kind, a record: :class:`Camera`, :class:`Robot`, :class:`Sensor`, with the
fields every model of the kind has, the model's name and the model's own settings (a dataclass of
the model module, or None). The code that runs the loop iterates over these descriptions and never
asks which model it has.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.models.vehicle import CameraModel, RobotModel, SensorModel, State
from vsmpc.tables import Table, Vec2
from vsmpc.trajectories import Trajectory

FloatArray = NDArray[np.float64]
__all__ = ["State", "Vec2"]  # re-exported for the model modules

DEFAULT_CAMERA = "single-integrator"
DEFAULT_ROBOT = "point"
DEFAULT_SENSOR = "square"
"""The paper's models: the defaults of a scenario."""


@dataclass(frozen=True)
class Camera:
    """The UAV-borne camera, eq. (1).

    Attributes:
        position: initial position c(t0) = c_m(t0) [m].
        velocity_min: lower velocity bound u_c⁻ per axis [m/s], eq. (16).
        velocity_max: upper velocity bound u_c⁺ per axis [m/s], eq. (16).
        sigma: σ_c, std. dev. of the velocity noise n_c per axis [m/s], eq. (2).
        model: the camera model's name (``vsmpc.models.camera``; the paper's ``single-integrator``).
        settings: the model's own settings (None for a model without any).
    """

    position: Vec2
    velocity_min: Vec2
    velocity_max: Vec2
    sigma: float
    model: str = DEFAULT_CAMERA
    settings: Any = None


@dataclass(frozen=True)
class Robot:
    """A ground robot, eqs (1), (8).

    Attributes:
        position: initial position r_i(t0) = r_im(t0) [m]; the file may leave it out, and it is
            then the trajectory's r_i*(t0).
        sigma: σ_i, the robot's noise level [m/s] (its model says on what: per axis for the paper's
            point, the forward speed for a unicycle).
        gain: k of the tracking law u_i = k (r_i* − r_im), eq. (8) [1/s].
        trajectory: the desired trajectory r_i*(t).
        model: the robot model's name (``vsmpc.models.robot``; the paper's ``point``).
        settings: the model's own settings (None for a model without any).
    """

    position: Vec2
    sigma: float
    gain: float
    trajectory: Trajectory
    model: str = DEFAULT_ROBOT
    settings: Any = None


@dataclass(frozen=True)
class Sensor:
    """The camera's field of view and measurement noise, eqs (11)–(12).

    Attributes:
        fov_min: s_min, lower corner of the visibility range in the camera frame [m].
        fov_max: s_max, upper corner [m].
        sigma: σ_s, std. dev. of the measurement noise n_s per axis [m].
        model: the sensor model's name (``vsmpc.models.sensor``; the paper's ``square``). A model may
            derive the three fields above from its settings (a pinhole camera at an altitude).
        settings: the model's own settings (None for a model without any).
    """

    fov_min: Vec2
    fov_max: Vec2
    sigma: float
    model: str = DEFAULT_SENSOR
    settings: Any = None


class ScenarioView(Protocol):
    """What a model reads of a :class:`~vsmpc.scenario.Scenario` (which this module sits below)."""

    @property
    def tau(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def camera(self) -> Camera: ...
    @property
    def landmark(self) -> Vec2: ...
    @property
    def sensor(self) -> Sensor: ...
    @property
    def robots(self) -> tuple[Robot, ...]: ...


@dataclass(frozen=True)
class Panel:
    """How the vehicle figure draws a log array against time (:mod:`vsmpc.vehicle_plots`).

    Attributes:
        ylabel: the axis label, with its unit.
        symbol: the symbol in the legend (``v`` gives ``v_x``, ``v_y``; ``\\theta`` gives θ_1, θ_2 …).
        style: ``axes`` (a (K, 2) array: x solid, y dashed), ``robots`` (a (K, N_r) array: one line
            per robot) or ``scalar`` (a (K,) array).
        bounds: horizontal lines drawn dotted (the model's bounds).
        step: a command held over its step (drawn as steps).
        unwrap: an angle (drawn unwrapped).
        color: the line colour (None: the camera's orange; robots take their own colours).
        secondary: a right-hand axis (label, factor): the value times the factor.
    """

    ylabel: str
    symbol: str
    style: Literal["axes", "robots", "scalar"] = "axes"
    bounds: tuple[float, ...] = ()
    step: bool = False
    unwrap: bool = False
    color: str | None = None
    secondary: tuple[str, float] | None = None


@dataclass(frozen=True)
class LogArray:
    """An array a model adds to the run log (``run.npz``), per step.

    Attributes:
        name: its name in ``run.npz``.
        shape: the shape of one step's entry, ``"nr"`` for N_r: ``(2,)``, ``("nr",)``, ``()``.
        doc: what it holds, with its unit.
        role: ``state`` (an on-board state at t_k: in the Measurement, logged after the correction)
            or ``input`` (what the model was commanded over step k).
        panel: how to draw it (from the model's record), or None.
        arrows: an angle per robot, drawn as arrows along the robots' paths in the top view.
        positive: its values must be > 0 (an altitude): a run folder holding another value is refused
            (:func:`vsmpc.results.check_run_arrays`; every array must be finite).
    """

    name: str
    shape: tuple[int | str, ...]
    doc: str
    role: Literal["state", "input"]
    panel: Callable[[Any], Panel] | None = None
    arrows: bool = False
    positive: bool = False

    def full_shape(self, steps: int, n_robots: int) -> tuple[int, ...]:
        """(K, …) with ``"nr"`` replaced by N_r."""
        return (steps, *(n_robots if d == "nr" else int(d) for d in self.shape))

    def schema_shape(self) -> str:
        """The shape as the run log's schema writes it: ``(K, N_r, 2)``."""
        dims = ["K", *("N_r" if d == "nr" else str(d) for d in self.shape)]
        return f"({', '.join(dims)},)" if len(dims) == 1 else f"({', '.join(dims)})"


class ModelSpec(Protocol):
    """What a model module exports as ``MODEL`` (see the module docstring).

    Attributes:
        kind: ``camera``, ``robot`` or ``sensor``.
        name: the model's name (its module's, ``_`` written ``-``).
        summary: one line: what the model is.
        keys: the TOML keys of its own settings, beyond those of every model of the kind.
    """

    kind: str
    name: str
    summary: str
    keys: tuple[str, ...]
    all_arrays: tuple[LogArray, ...]
    """Every log array it may add (the run log's schema lists them)."""

    def arrays(self, record: Any) -> tuple[LogArray, ...]:
        """The log arrays it adds for its record (none for the paper's models)."""
        ...

    def read(self, table: Table, **common: Any) -> Any:
        """The kind's record (:class:`Camera`, :class:`Robot` or :class:`Sensor`) from its TOML table
        (``model`` already read; a robot's ``position`` and ``trajectory`` given in ``common``); errors
        name the field."""
        ...

    def write(self, record: Any) -> dict[str, Any]:
        """The record as its TOML table (``read`` of it gives the record back)."""
        ...

    def check(self, record: Any, field: str, scenario: ScenarioView) -> None:
        """Raise InputError (naming ``field.key``) when the record's settings are not valid, also in
        relation to the rest of the scenario."""
        ...

    def noise_bound(self, record: Any) -> float:
        """σ_j [m/s]: a bound of the per-axis velocity noise of the position, used by (18), (23), (25)."""
        ...

    def chain_refusal(self, record: Any) -> str | None:
        """What of this model the per-axis chain solvers (``dp``, ``cobyla``) cannot fly (``"the
        double-integrator camera"``), or None when the MPC stays the paper's chain."""
        ...

    def build(self, scenario: ScenarioView) -> CameraModel | RobotModel | SensorModel:
        """The runtime model of the scenario (for a robot model: all the scenario's robots)."""
        ...


class CameraSpec(ModelSpec, Protocol):
    """A camera model's description: a :class:`ModelSpec` and its horizon rule (27).

    Attributes:
        velocity_input: whether its command is the velocity (the camera a step may be given a velocity,
            and a view may climb).
    """

    velocity_input: bool

    def crossing(self, record: Camera, tau: float, distance: float) -> float:
        """The steps (27) counts to fly ``distance`` [m] across the scene (real-valued; N is its ceiling)."""
        ...

    def describe_crossing(self, record: Camera, tau: float, distance: float, steps: float, n: int) -> str:
        """One line for ``vsmpc horizon``: how (27) gave N."""
        ...


@dataclass(frozen=True, eq=False)
class BaseSpec:
    """Defaults of :class:`ModelSpec` for a model module to build on: no settings of its own, no extra
    log array, the record's σ as its noise bound, the paper's chain form."""

    kind: str
    name: str
    summary: str
    keys: tuple[str, ...] = ()
    all_arrays: tuple[LogArray, ...] = ()

    def arrays(self, record: Any) -> tuple[LogArray, ...]:
        return self.all_arrays

    def check(self, record: Any, field: str, scenario: ScenarioView) -> None:
        """A model without settings of its own refuses any (they would mean nothing)."""
        if record.settings is not None:
            raise InputError(
                f"{field}.model", self.name, f"takes no model settings (got {type(record.settings).__name__})"
            )

    def noise_bound(self, record: Any) -> float:
        return float(record.sigma)

    def chain_refusal(self, record: Any) -> str | None:
        return None


def refuse_unselected(table: Table, keys: Iterable[str], needs: str) -> None:
    """Keys of a mode that is not selected mean nothing: the first of ``keys`` the table holds is an
    InputError naming it (with the table's path) and what it ``needs`` (``altitude_control = true``).

    Keys of *another model* are refused by the scenario reader (``only for model = …``); this is for a
    model's own keys that a setting of the same table switches off."""
    for key in keys:
        if table.has(key):
            table.used.add(key)
            raise InputError(f"{table.path}.{key}" if table.path else key, table.data[key], f"needs {needs}")


def refuse_unselected_settings(field: str, settings: Any, names: Iterable[str], needs: str) -> None:
    """The same rule for a record built in code: a settings dataclass's fields ``names`` of a mode that is
    not selected must keep their defaults, else InputError naming ``field.name`` and what it ``needs``."""
    defaults = {f.name: f.default for f in dataclasses.fields(settings)}
    for name in names:
        value, default = getattr(settings, name), defaults[name]
        if isinstance(value, bool) != isinstance(default, bool) or value != default:
            raise InputError(f"{field}.{name}", value, f"needs {needs}")


def read_camera(table: Table, model: str, settings: Any = None) -> Camera:
    """The common keys of a ``[camera]`` table: position, velocity bounds, σ_c."""
    return Camera(
        position=table.vec2("position"),
        velocity_min=table.vec2("velocity_min"),
        velocity_max=table.vec2("velocity_max"),
        sigma=table.number("sigma", positive=True),
        model=model,
        settings=settings,
    )


def write_camera(c: Camera) -> dict[str, Any]:
    return {
        "position": list(c.position),
        "velocity_min": list(c.velocity_min),
        "velocity_max": list(c.velocity_max),
        "sigma": c.sigma,
    }


def read_robot(table: Table, model: str, trajectory: Trajectory, position: Vec2, settings: Any = None) -> Robot:
    """The common keys of a ``[[robots]]`` entry beyond its position and trajectory: σ_i and the gain k."""
    return Robot(
        position=position,
        sigma=table.number("sigma", positive=True),
        gain=table.number("gain", positive=True),
        trajectory=trajectory,
        model=model,
        settings=settings,
    )


def write_robot(r: Robot) -> dict[str, Any]:
    return {"position": list(r.position), "sigma": r.sigma, "gain": r.gain, "trajectory": r.trajectory.to_dict()}
