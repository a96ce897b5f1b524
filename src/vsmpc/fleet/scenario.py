"""A fleet scenario: N_c cameras and N_l landmarks sharing one set of robots (docs/interpretation.md §18).

A scenario file with ``[[cameras]]`` (each a ``[camera]`` table, with its own ``[cameras.sensor]``
or the file's ``[sensor]``) and ``[[landmarks]]`` (each a ``position``) is a fleet. Every other table
(``[simulation]``, ``[tolerance]``, ``[[robots]]``, ``[estimator]``, ``[controller]``, ``[solver]``)
means what it means for one camera. A fleet of one camera and one landmark *is* the paper's layout:
:func:`from_dict` returns a plain :class:`~vsmpc.scenario.Scenario` for it, so it runs on the
single-camera loop, bit for bit as the same file written with ``[camera]`` and ``[landmark]``.

Camera c seen with landmark l is a valid single-camera scenario, :meth:`FleetScenario.view` ``(c, l)``:
its own camera, sensor and that landmark, with every robot. Each camera's MPC and selection run on
such views; their validation is the single camera's, with the field named as the fleet file names it
(``cameras[1].sigma``, ``landmarks[2].position``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Any

from vsmpc.errors import InputError
from vsmpc.limits import FORCED_TABLE_BYTES, MEMORY_LIMIT, SOLVER_BYTES_PER_N2
from vsmpc.scenario import Camera, Scenario, Sensor, Vec2

MAX_CAMERAS = 64
"""Most cameras a fleet may have."""
MAX_LANDMARKS = 256
"""Most landmarks a fleet may have."""
ASSIGNMENTS = ("paper", "lookahead", "round-robin", "greedy")
"""The fleet assignments by name (:mod:`vsmpc.fleet.assignment`)."""


@dataclass(frozen=True)
class FleetScenario:
    """Cameras, landmarks and the shared robots; ``base`` is camera 0 with landmark 0 (a valid scenario that
    holds every setting the cameras share).

    Attributes:
        base: the scenario of camera 0 and landmark 0 (its robots, timing, tolerances, estimator, controller).
        cameras: each camera's record (position c(t0) [m], velocity bounds [m/s], σ_c [m/s], model), (N_c,).
        sensors: each camera's sensor record (field of view [m], σ_s [m], model), (N_c,).
        landmarks: the landmarks' positions m_l, world frame [m], (N_l,).
    """

    base: Scenario
    cameras: tuple[Camera, ...]
    sensors: tuple[Sensor, ...]
    landmarks: tuple[Vec2, ...]

    def __post_init__(self) -> None:
        validate(self)

    # the settings every camera shares, as on a Scenario
    @property
    def name(self) -> str:
        return self.base.name

    @property
    def tau(self) -> float:
        return self.base.tau

    @property
    def steps(self) -> int:
        return self.base.steps

    @property
    def horizon(self) -> Any:
        return self.base.horizon

    @property
    def robots(self) -> Any:
        return self.base.robots

    @property
    def tolerance(self) -> Any:
        return self.base.tolerance

    @property
    def estimator(self) -> Any:
        return self.base.estimator

    @property
    def controller(self) -> Any:
        return self.base.controller

    @property
    def n_robots(self) -> int:
        return self.base.n_robots

    @property
    def n_cameras(self) -> int:
        return len(self.cameras)

    @property
    def n_landmarks(self) -> int:
        return len(self.landmarks)

    def view(self, camera: int, landmark: int = 0) -> Scenario:
        """Camera ``camera`` with landmark ``landmark`` and every robot: a single-camera scenario (cached)."""
        return _view(self, camera, landmark)

    def with_(self, **changes: Any) -> FleetScenario:
        """A copy with shared settings changed (``steps``, ``horizon``, ``estimator``, ``controller``, …, as
        :meth:`Scenario.with_ <vsmpc.scenario.Scenario.with_>`) or ``cameras``/``sensors``/``landmarks``."""
        own = {k: changes.pop(k) for k in ("cameras", "sensors", "landmarks") if k in changes}
        base = self.base.with_(**changes) if changes else self.base
        return replace(self, base=base, **own)


@functools.lru_cache(maxsize=4096)
def _view(fleet: FleetScenario, c: int, lm: int) -> Scenario:
    return replace(fleet.base, camera=fleet.cameras[c], sensor=fleet.sensors[c], landmark=fleet.landmarks[lm])


def _renamed(exc: InputError, c: int | None, lm: int | None) -> InputError:
    """``exc`` with the single-camera field named as the fleet file names it."""
    f = exc.field
    if c is not None and (f == "camera" or f.startswith("camera.")):
        f = f"cameras[{c}]" + f[len("camera") :]
    elif c is not None and (f == "sensor" or f.startswith("sensor.")):
        f = f"cameras[{c}].sensor" + f[len("sensor") :]
    elif lm is not None and f.startswith("landmark"):
        f = f"landmarks[{lm}]" + f[len("landmark") :]
    return InputError(f, exc.value, exc.problem)


def validate(f: FleetScenario) -> FleetScenario:
    """Every camera and landmark valid with the shared settings, in one InputError naming the fleet field:
    at least one camera and one landmark, sensors one per camera, one camera model and one sensor model for
    the whole fleet, no two cameras starting at the same position, no two landmarks at the same position,
    every landmark within reach of some camera over the run (its viewpoint reachable at the camera's speed)."""
    if not isinstance(f.base, Scenario):
        raise InputError("scenario", f.base, "expected a Scenario")
    for name, value, limit in (("cameras", f.cameras, MAX_CAMERAS), ("landmarks", f.landmarks, MAX_LANDMARKS)):
        if not isinstance(value, tuple):
            raise InputError(name, value, "expected a tuple")
        if not value:
            raise InputError(name, [], f"at least one {name[:-1]} is needed")
        if len(value) > limit:
            raise InputError(name, f"{len(value)} {name}", f"at most {limit} {name} are supported")
    if not isinstance(f.sensors, tuple) or len(f.sensors) != len(f.cameras):
        raise InputError("sensors", f.sensors, f"expected one sensor per camera ({len(f.cameras)})")
    for c, (cam, sen) in enumerate(zip(f.cameras, f.sensors, strict=True)):
        if not isinstance(cam, Camera):
            raise InputError(f"cameras[{c}]", cam, "expected a Camera")
        if not isinstance(sen, Sensor):
            raise InputError(f"cameras[{c}].sensor", sen, "expected a Sensor")
        if cam.model != f.cameras[0].model:
            raise InputError(
                f"cameras[{c}].model",
                cam.model,
                f"every camera must have the same model (cameras[0] is {f.cameras[0].model!r})",
            )
        if sen.model != f.sensors[0].model:
            raise InputError(
                f"cameras[{c}].sensor.model",
                sen.model,
                f"every camera must have the same sensor model (cameras[0] has {f.sensors[0].model!r})",
            )
        try:
            _view(f, c, 0)
        except InputError as exc:
            raise _renamed(exc, c, None) from None
    for lm in range(len(f.landmarks)):
        try:
            _view(f, 0, lm)
        except InputError as exc:
            raise _renamed(exc, None, lm) from None
    _no_duplicates("cameras", [tuple(cam.position) for cam in f.cameras], "position")
    _no_duplicates("landmarks", [tuple(p) for p in f.landmarks], "position")
    _reachable(f)
    return f


def _no_duplicates(name: str, points: list[tuple[float, ...]], key: str) -> None:
    first: dict[tuple[float, ...], int] = {}
    for i, p in enumerate(points):
        if p in first:
            raise InputError(
                f"{name}[{i}].{key}",
                list(p),
                f"the same {key} as {name}[{first[p]}]: two {name} cannot start there both",
            )
        first[p] = i


def _reachable(f: FleetScenario) -> None:
    """Each landmark's viewpoint within reach of some camera during the run: its start-to-viewpoint distance per
    axis at most the camera's speed times the run's duration (K τ). A landmark beyond that can never correct a
    camera, which is a mistake in the file rather than a hard scenario."""
    duration = f.steps * f.tau
    for lm, m in enumerate(f.landmarks):
        ok = False
        for cam, sen in zip(f.cameras, f.sensors, strict=True):
            centre = [(sen.fov_min[a] + sen.fov_max[a]) / 2 for a in (0, 1)]
            reach = [min(-cam.velocity_min[a], cam.velocity_max[a]) * duration for a in (0, 1)]
            half = [(sen.fov_max[a] - sen.fov_min[a]) / 2 for a in (0, 1)]
            if all(abs(m[a] + centre[a] - cam.position[a]) - half[a] <= reach[a] for a in (0, 1)):
                ok = True
                break
        if not ok:
            raise InputError(
                f"landmarks[{lm}].position",
                list(m),
                f"no camera can reach this landmark in the run's {duration:g} s (at its slowest axis speed)",
            )


def closest_pair(points: Any) -> tuple[float, int, int]:
    """(the least distance [m], i, j) between two rows of ``points`` (n ≥ 2, 2)."""
    best, bi, bj = math.inf, 0, 0
    n = len(points)
    for i in range(n):
        for j in range(i + 1, n):
            d = math.dist(points[i], points[j])
            if d < best:
                best, bi, bj = d, i, j
    return best, bi, bj


def fleet_horizon(fleet: FleetScenario) -> int:
    """N of the fleet: the scenario's, or for ``"auto"`` the largest of the cameras' (27) (each view's)."""
    if fleet.horizon != "auto":
        return int(fleet.horizon)
    from vsmpc.horizon import resolve

    return max(int(resolve(fleet.view(c))) for c in range(fleet.n_cameras))


def fleet_run_memory(fleet: FleetScenario, steps: int, horizon: int, solver: str = "dp") -> int:
    """Estimated peak memory of one fleet run [bytes]: its log (the arrays of :mod:`vsmpc.fleet.loop`, each
    step's kept twice: the loop's and the returned log's), its noise (drawn with a copy of each block), the
    desired and nominal paths, the compiled loop's table of forced predictions (at most
    :data:`vsmpc.limits.FORCED_TABLE_BYTES`), and each camera's MPC per landmark
    (:func:`vsmpc.validation.run_memory`'s solver term). A camera's own check
    (:func:`~vsmpc.validation.check_runnable` of its view) counts one camera; this one counts them all."""
    nc, nr, nl = fleet.n_cameras, fleet.n_robots, fleet.n_landmarks
    log = 8 * (  # floats, ints and bools (counted as 8 bytes: an upper bound) per step
        3 * 2 * nc  # cameras, cameras_model, u_cameras
        + 2 * 2 * nr  # robots, robots_model
        + (nc + nr) * 5  # uncertainty, covariance
        + 2 * nc * (nr + 1)  # uncertainty_views, uncertainty_predicted
        + 7 * nc  # assigned, landmark_used, measurement_sigma, solve_time, solver_status, violation, search
        + nc * (nl + nr)  # seen_landmarks, seen_robots
        + 2 * nc * (nl + nr)  # measurement_landmarks, measurement_robots
    )
    noise = 8 * 2 * (nc + nr + nc * (nr + 1) + nc * nl)
    paths = 2 * 8 * 2 * nr
    solver_bytes = SOLVER_BYTES_PER_N2.get(solver, 800) * horizon**2 + 400 * horizon
    forced = min(8 * 2 * nr * horizon * steps, FORCED_TABLE_BYTES)
    return 2 * log * steps + 3 * noise * steps + paths * (steps + horizon) + nc * nl * solver_bytes + forced


def check_fleet_memory(fleet: FleetScenario, steps: int, horizon: int, solver: str = "dp") -> None:
    """InputError naming ``simulation.steps`` when :func:`fleet_run_memory` is past
    :data:`vsmpc.limits.MEMORY_LIMIT`."""
    need = fleet_run_memory(fleet, steps, horizon, solver)
    if need > MEMORY_LIMIT:
        raise InputError(
            "simulation.steps",
            steps,
            f"the fleet's run ({fleet.n_cameras} cameras, {fleet.n_robots} robots) would need about "
            f"{need / 2**30:.1f} GiB, more than the {MEMORY_LIMIT / 2**30:.0f} GiB limit",
        )


def compiled_refusal(fleet: FleetScenario, solver: str, estimator: str) -> str | None:
    """Why the compiled fleet loop (:mod:`vsmpc.fleet.engine`) cannot run these settings, or None: it runs
    single-integrator cameras, square sensors, point robots, the paper's estimator and ``dp``, with every
    assignment (models are named by their module, :mod:`vsmpc.models`)."""
    checks = (
        ("estimator", estimator == "paper"),
        ("solver", solver == "dp"),
        ("camera model", all(c.model == "single-integrator" for c in fleet.cameras)),
        ("sensor model", all(s.model == "square" for s in fleet.sensors)),
        ("robot model", all(r.model == "point" for r in fleet.robots)),
    )
    for what, ok in checks:
        if not ok:
            return f"the {what}"
    return None


def compiled_refused(why: str) -> InputError:
    """The error of ``engine="compiled"`` on what the compiled fleet loop does not run (``why``, as
    :func:`compiled_refusal` words it)."""
    return InputError("engine", "compiled", f"the compiled fleet engine does not run {why}: use engine 'python'")
