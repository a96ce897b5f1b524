"""The scenario file format, both directions: TOML tables to a validated
:class:`~vsmpc.scenario.Scenario` (:func:`from_dict`, :func:`load`) and back (:func:`to_dict`).

Every rejection is an :class:`~vsmpc.errors.InputError` naming the field with its path
(``robots[1].trajectory.radius``) and the offending value: unknown keys, missing keys, wrong
types, NaN/inf, out-of-range values, malformed trajectory entries.
"""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path
from typing import Any, Literal

import numpy as np

from vsmpc.errors import InputError
from vsmpc.scenario import (
    Camera,
    ControllerSettings,
    EstimatorSettings,
    Robot,
    Scenario,
    Sensor,
    SolverSettings,
    Tolerance,
    check_number,
)
from vsmpc.scenario_models import (
    CAMERA_KINDS,
    ROBOT_KINDS,
    SENSOR_KINDS,
    DoubleIntegrator,
    Pinhole,
    Unicycle,
)
from vsmpc.tables import Table
from vsmpc.trajectory_file import KINDS, trajectory_from_table

__all__ = ["KINDS", "PACKAGED", "from_dict", "load", "packaged_names", "to_dict"]

_number = check_number
_UNICYCLE_KEYS = ("offset", "speed_max", "turn_rate_max", "sigma_turn", "heading")


def from_dict(data: dict[str, Any], name: str = "scenario") -> Scenario:
    """Build and validate a :class:`Scenario` from the tables of a TOML document."""
    root = Table(data, "")
    sim = root.table("simulation")
    horizon_raw = sim.raw("horizon", "auto")
    horizon: int | Literal["auto"]
    if horizon_raw == "auto":
        horizon = "auto"
    else:
        horizon = sim.integer("horizon", minimum=1)
    tau = sim.number("tau", positive=True)
    steps = sim.integer("steps", minimum=1)
    sim.finish()

    cam = root.table("camera")
    camera_kind = cam.choice("model", "single-integrator", CAMERA_KINDS)
    double = None
    if camera_kind == "double-integrator" or cam.has("acceleration_min") or cam.has("acceleration_max"):
        double = DoubleIntegrator(acceleration_min=cam.vec2("acceleration_min"),
                                  acceleration_max=cam.vec2("acceleration_max"),
                                  velocity=cam.vec2("velocity", [0.0, 0.0]))
    camera = Camera(
        position=cam.vec2("position"),
        velocity_min=cam.vec2("velocity_min"),
        velocity_max=cam.vec2("velocity_max"),
        sigma=cam.number("sigma", positive=True),
        model=camera_kind,
        double_integrator=double,
    )
    cam.finish()

    lm = root.table("landmark")
    landmark = lm.vec2("position")
    lm.finish()

    sen = root.table("sensor")
    if sen.choice("model", "square", SENSOR_KINDS) == "pinhole":
        for derived in ("fov_min", "fov_max", "sigma"):
            if sen.has(derived):
                raise InputError(f"sensor.{derived}", sen.data[derived], "is derived from the pinhole camera "
                                 "(altitude, focal_length, image_size, pixel_sigma): leave it out")
        control = sen.boolean("altitude_control", False)
        need: Any = ... if control else 0.0
        sensor = Sensor.from_pinhole(Pinhole(
            altitude=sen.number("altitude", positive=True),
            focal_length=sen.number("focal_length", positive=True),
            image_size=sen.vec2("image_size"),
            pixel_sigma=sen.number("pixel_sigma", positive=True),
            altitude_control=control,
            altitude_min=sen.number("altitude_min", need),
            altitude_max=sen.number("altitude_max", need),
            climb_rate=sen.number("climb_rate", need),
            altitude_weight=sen.number("altitude_weight", 1.0),
        ))
    else:
        sensor = Sensor(
            fov_min=sen.vec2("fov_min"),
            fov_max=sen.vec2("fov_max"),
            sigma=sen.number("sigma", positive=True),
        )
    sen.finish()

    tol = root.table("tolerance")
    tolerance = Tolerance(delta_plus=tol.number("delta_plus"), delta_minus=tol.number("delta_minus"))
    tol.finish()

    solver = SolverSettings()
    if root.has("solver"):
        sol = root.table("solver")
        w = sol.raw("penalty_weight", "auto")
        weight: float | Literal["auto"] = (
            "auto" if w == "auto" else _number("solver.penalty_weight", w, positive=True)
        )
        solver = SolverSettings(
            penalty_weight=weight,
            cobyla_max_time=sol.number("cobyla_max_time", solver.cobyla_max_time),
            cobyla_max_eval=sol.integer("cobyla_max_eval", solver.cobyla_max_eval, minimum=1),
            cobyla_xtol_rel=sol.number("cobyla_xtol_rel", solver.cobyla_xtol_rel, positive=True),
            cobyla_xtol_abs=sol.number("cobyla_xtol_abs", solver.cobyla_xtol_abs, positive=True),
            cobyla_watchdog=sol.number("cobyla_watchdog", solver.cobyla_watchdog),
        )
        sol.finish()

    from vsmpc.controllers import SELECTIONS  # the registries name the known kinds
    from vsmpc.estimators import ESTIMATORS

    estimator = EstimatorSettings()
    if root.has("estimator"):
        est = root.table("estimator")
        estimator = EstimatorSettings(kind=est.registered("kind", estimator.kind, ESTIMATORS))
        est.finish()

    controller = ControllerSettings()
    if root.has("controller"):
        ct = root.table("controller")
        controller = ControllerSettings(
            selection=ct.registered("selection", controller.selection, SELECTIONS),
            search=ct.boolean("search", controller.search),
            search_after=ct.integer("search_after", controller.search_after, minimum=1),
            search_spacing=ct.number("search_spacing", controller.search_spacing, positive=True),
        )
        ct.finish()

    entries = root.raw("robots")
    if not isinstance(entries, list):
        raise InputError("robots", entries, "expected an array of tables [[robots]]")
    robots = []
    for i, entry in enumerate(entries):
        rt = Table(entry, f"robots[{i}]")
        given = rt.vec2("position") if rt.has("position") else None
        trajectory = trajectory_from_table(rt.table("trajectory"), given)
        start = trajectory.position(np.zeros(1))[0]
        robot_kind = rt.choice("model", "point", ROBOT_KINDS)
        unicycle = None
        if robot_kind == "unicycle" or any(rt.has(k) for k in _UNICYCLE_KEYS):
            unicycle = Unicycle(offset=rt.number("offset", positive=True),
                                speed_max=rt.number("speed_max", positive=True),
                                turn_rate_max=rt.number("turn_rate_max", positive=True),
                                sigma_turn=rt.number("sigma_turn", positive=True),
                                heading=rt.number("heading") if rt.has("heading") else None)
        robots.append(
            Robot(
                position=given if given is not None else (float(start[0]), float(start[1])),
                sigma=rt.number("sigma", positive=True),
                gain=rt.number("gain", positive=True),
                trajectory=trajectory,
                model=robot_kind,
                unicycle=unicycle,
            )
        )
        rt.finish()
    scenario_name = root.raw("name", name)
    if not isinstance(scenario_name, str):
        raise InputError("name", scenario_name, "expected a string")
    root.finish()
    return Scenario(  # validated on construction
            name=scenario_name,
            tau=tau,
            steps=steps,
            horizon=horizon,
            camera=camera,
            landmark=landmark,
            sensor=sensor,
            tolerance=tolerance,
            robots=tuple(robots),
            solver=solver,
            estimator=estimator,
            controller=controller,
    )


PACKAGED = Path(__file__).parent / "scenarios"
"""The scenario files that come with vsmpc (``vsmpc scenarios`` lists them)."""


def packaged_names() -> list[str]:
    """The names of the packaged scenarios (``paper``, ``three-robots``, …), sorted."""
    return sorted(f.stem for f in PACKAGED.glob("*.toml"))


def load(path: str | Path) -> Scenario:
    """Load a scenario from a TOML file (or the name of a packaged one, e.g. ``paper``)."""
    p = Path(path)
    if not p.exists() and not p.suffix:
        packaged = PACKAGED / f"{p.name}.toml"
        if packaged.exists():
            p = packaged
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        hint = ""
        if not p.exists() and not p.suffix:
            close = difflib.get_close_matches(p.name.replace("_", "-"), packaged_names(), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; packaged scenarios: {', '.join(packaged_names())}"
        raise InputError("scenario", str(path), f"cannot read file: {exc.__class__.__name__}{hint}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), "", f"malformed TOML: {exc}") from None
    return from_dict(data, name=p.stem)




def to_dict(s: Scenario) -> dict[str, Any]:
    """The scenario as the tables of a TOML file (``from_dict(to_dict(s)) == s``).

    The keys of the models beyond the paper's appear only when a model is chosen, so the paper's
    scenario gives the same tables as before they existed (a sweep folder's settings still match)."""
    out: dict[str, Any] = {
        "name": s.name,
        "simulation": {"tau": s.tau, "steps": s.steps, "horizon": s.horizon},
        "camera": {
            "position": list(s.camera.position),
            "velocity_min": list(s.camera.velocity_min),
            "velocity_max": list(s.camera.velocity_max),
            "sigma": s.camera.sigma,
        },
        "landmark": {"position": list(s.landmark)},
        "sensor": {"fov_min": list(s.sensor.fov_min), "fov_max": list(s.sensor.fov_max), "sigma": s.sensor.sigma},
        "tolerance": {"delta_plus": s.tolerance.delta_plus, "delta_minus": s.tolerance.delta_minus},
        "solver": {
            "penalty_weight": s.solver.penalty_weight,
            "cobyla_max_time": s.solver.cobyla_max_time,
            "cobyla_max_eval": s.solver.cobyla_max_eval,
            "cobyla_xtol_rel": s.solver.cobyla_xtol_rel,
            "cobyla_xtol_abs": s.solver.cobyla_xtol_abs,
            "cobyla_watchdog": s.solver.cobyla_watchdog,
        },
        "estimator": {"kind": s.estimator.kind},
        "controller": {"selection": s.controller.selection, "search": s.controller.search,
                       "search_after": s.controller.search_after, "search_spacing": s.controller.search_spacing},
        "robots": [
            {"position": list(r.position), "sigma": r.sigma, "gain": r.gain, "trajectory": r.trajectory.to_dict(),
             **_unicycle_dict(r.unicycle)}
            for r in s.robots
        ],
    }
    di = s.camera.double_integrator
    if s.camera.model != "single-integrator" or di is not None:
        out["camera"]["model"] = s.camera.model
        if di is not None:
            out["camera"].update(acceleration_min=list(di.acceleration_min), acceleration_max=list(di.acceleration_max),
                                 velocity=list(di.velocity))
    pin = s.sensor.pinhole
    if pin is not None:
        out["sensor"] = {"model": "pinhole", "altitude": pin.altitude, "focal_length": pin.focal_length,
                         "image_size": list(pin.image_size), "pixel_sigma": pin.pixel_sigma,
                         "altitude_control": pin.altitude_control, "altitude_weight": pin.altitude_weight}
        if pin.altitude_control:
            out["sensor"].update(altitude_min=pin.altitude_min, altitude_max=pin.altitude_max,
                                 climb_rate=pin.climb_rate)
    return out


def _unicycle_dict(u: Unicycle | None) -> dict[str, Any]:
    if u is None:
        return {}
    out: dict[str, Any] = {"model": "unicycle", "offset": u.offset, "speed_max": u.speed_max,
                           "turn_rate_max": u.turn_rate_max, "sigma_turn": u.sigma_turn}
    if u.heading is not None:
        out["heading"] = u.heading
    return out
