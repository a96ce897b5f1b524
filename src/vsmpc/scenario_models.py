"""Scenario settings of the vehicle and sensor models beyond the paper (docs/interpretation.md §13).

The paper models the camera as a point with velocity input, the robots as points with velocity
input and the sensor as a square field of view in metres. These settings describe the other
models a scenario may choose (``[camera] model``, ``[[robots]] model``, ``[sensor] model``):

- :class:`DoubleIntegrator`: the camera's acceleration bounds (its velocity bounds stay (16));
- :class:`Unicycle`: a robot's offset ℓ, input bounds and turn-rate noise;
- :class:`Pinhole`: a pinhole camera at an altitude, which gives the field of view and σ_s, and
  optionally lets the MPC choose the altitude.

They are typed and immutable as the rest of :class:`~vsmpc.scenario.Scenario`; their checks
(:func:`check_models`) run in :func:`~vsmpc.scenario.validate` and name the field as a scenario
file would.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vsmpc.errors import InputError
from vsmpc.limits import MAX_ANGULAR, MAX_LENGTH, MAX_SPEED, MIN_SIGMA, check_number

Vec2 = tuple[float, float]

CAMERA_KINDS = ("single-integrator", "double-integrator")
ROBOT_KINDS = ("point", "unicycle")
SENSOR_KINDS = ("square", "pinhole")
MAX_ACCELERATION = 1e4
"""Largest magnitude of an acceleration bound [m/s²]."""


@dataclass(frozen=True)
class DoubleIntegrator:
    """A camera that cannot change its velocity at once: state (c, v), input the acceleration a.

    The velocity v is a state with the bounds (16), u_c⁻ ≤ v ≤ u_c⁺; the MPC plans accelerations
    a⁻ ≤ a ≤ a⁺ (exact zero-order-hold discretisation: c ← c + τ v + τ²/2 a, v ← v + τ a). The
    actuation noise is a velocity disturbance, as the paper's n_c: c ← c + τ (v + τ/2 a + n_c),
    σ_c in m/s, so the camera's position uncertainty grows as (18) and (23)–(26) keep their
    meaning; the velocity state itself is known (the UAV's own odometry), docs/interpretation.md §13.

    Attributes:
        acceleration_min, acceleration_max: a⁻, a⁺ per axis [m/s²].
        velocity: v(t0) [m/s], within (16).
    """

    acceleration_min: Vec2
    acceleration_max: Vec2
    velocity: Vec2 = (0.0, 0.0)


@dataclass(frozen=True)
class Unicycle:
    """A differential-drive robot: state (x, y, θ), inputs (v, ω) with bounds.

    (x, y) is the robot's reference point P, at distance ℓ ahead of its wheel axle: the point
    the camera sees (its marker) and the tracking law controls. Its kinematics are
    Ṗ = R(θ) (v, ℓ ω), θ̇ = ω. The law is the paper's (8) on P, u_P = k (r* − P_m), mapped to the
    inputs by feedback linearisation, (v, ω) = (cos θ u_x + sin θ u_y, (−sin θ u_x + cos θ u_y)/ℓ),
    each clipped to its bound. The noise is on the inputs: v + n_v, ω + n_ω, with σ_v the robot's
    ``sigma`` [m/s] and σ_ω ``sigma_turn`` [rad/s]. The heading is known on board (odometry,
    compass), so only P drifts (docs/interpretation.md §13).

    Attributes:
        offset: ℓ [m], > 0.
        speed_max: ``|v|`` ≤ this [m/s].
        turn_rate_max: ``|ω|`` ≤ this [rad/s].
        sigma_turn: σ_ω [rad/s].
        heading: θ(t0) [rad]; None for the direction of the desired velocity at t0.
    """

    offset: float
    speed_max: float
    turn_rate_max: float
    sigma_turn: float
    heading: float | None = None

    def isotropic_sigma(self, sigma_v: float) -> float:
        """The per-axis σ that bounds the linearised noise of P: max(σ_v, ℓ σ_ω) [m/s].

        P moves by τ R(θ)(n_v, ℓ n_ω), whose covariance τ² R diag(σ_v², ℓ²σ_ω²) Rᵀ has both
        eigenvalues at most τ² max(σ_v², ℓ²σ_ω²), whatever θ: the paper's estimator uses this bound
        in (18), (23), (25)."""
        return max(sigma_v, self.offset * self.sigma_turn)


@dataclass(frozen=True)
class Pinhole:
    """A pinhole camera looking down from altitude h: field of view ±h (size/2)/f, σ_s = h σ_px / f.

    With the altitude fixed it is an exact re-parameterisation of the paper's square sensor
    (``fov_min``, ``fov_max``, ``sigma`` are derived from it). With ``altitude_control`` the
    altitude is a third decision variable of the MPC: h ← h + τ w, ``|w|`` ≤ ``climb_rate``,
    h_min ≤ h ≤ h_max, and the cost (14) gains ``altitude_weight`` Σ_n (h_n − h_min)²; the view
    widens with h at the price of noisier measurements (docs/interpretation.md §13).

    Attributes:
        altitude: h [m] (the start altitude when it is controlled).
        focal_length: f [px].
        image_size: width, height [px].
        pixel_sigma: σ_px [px].
        altitude_control: whether the MPC chooses the altitude.
        altitude_min, altitude_max: h_min, h_max [m] (used with ``altitude_control``).
        climb_rate: the bound on ``|ḣ|`` [m/s].
        altitude_weight: the weight of Σ (h_n − h_min)² in the cost [dimensionless: J is in m²].
    """

    altitude: float
    focal_length: float
    image_size: Vec2
    pixel_sigma: float
    altitude_control: bool = False
    altitude_min: float = 0.0
    altitude_max: float = 0.0
    climb_rate: float = 0.0
    altitude_weight: float = 1.0

    @property
    def half_view_per_metre(self) -> tuple[float, float]:
        """k_a = (size_a/2)/f per axis: the half field of view at altitude h is k_a h [m]."""
        return (self.image_size[0] / 2 / self.focal_length, self.image_size[1] / 2 / self.focal_length)

    def fov(self, h: float) -> tuple[Vec2, Vec2]:
        """(s_min, s_max) at altitude ``h`` [m]: ±h (size/2)/f."""
        hx, hy = h * (self.image_size[0] / 2) / self.focal_length, h * (self.image_size[1] / 2) / self.focal_length
        return (-hx, -hy), (hx, hy)

    def sigma(self, h: float) -> float:
        """σ_s = h σ_px / f at altitude ``h`` [m]."""
        return h * self.pixel_sigma / self.focal_length


def per_axis_refusal(s: Any) -> str | None:
    """What in the :class:`~vsmpc.scenario.Scenario` ``s`` the per-axis solvers of the paper's camera
    (``dp``, ``cobyla``) cannot fly: ``"the double-integrator camera"``, ``"an altitude chosen by
    the MPC"``, or None. Such a scenario needs ``qp``'s dense QP."""
    if s.camera.model != "single-integrator":
        return f"the {s.camera.model} camera"
    if s.sensor.chosen_altitude is not None:
        return "an altitude chosen by the MPC"
    return None


def _positive(field: str, value: Any, limit: float) -> float:
    return check_number(field, value, positive=True, limit=limit)


def check_models(s: Any) -> None:
    """The model settings of the :class:`~vsmpc.scenario.Scenario` ``s`` (typed Any: this module
    sits below :mod:`vsmpc.scenario`, which imports it): names known, their tables complete and
    in range (InputError naming the field)."""

    cam = s.camera
    if cam.model not in CAMERA_KINDS:
        raise InputError("camera.model", cam.model, f"unknown camera model (known: {', '.join(CAMERA_KINDS)})")
    di = cam.double_integrator
    if cam.model == "double-integrator":
        if not isinstance(di, DoubleIntegrator):
            raise InputError("camera.acceleration_min", None, "a double-integrator camera needs acceleration_min "
                             "and acceleration_max [m/s²]")
        for axis in (0, 1):
            lo = check_number(f"camera.acceleration_min[{axis}]", di.acceleration_min[axis], limit=MAX_ACCELERATION)
            hi = check_number(f"camera.acceleration_max[{axis}]", di.acceleration_max[axis], limit=MAX_ACCELERATION)
            if not lo <= -1e-6:
                raise InputError(f"camera.acceleration_min[{axis}]", lo, "must be < 0 (at most -1e-06)")
            if not hi >= 1e-6:
                raise InputError(f"camera.acceleration_max[{axis}]", hi, "must be > 0 (at least 1e-06)")
            v = check_number(f"camera.velocity[{axis}]", di.velocity[axis], limit=MAX_SPEED)
            if not cam.velocity_min[axis] <= v <= cam.velocity_max[axis]:
                raise InputError(f"camera.velocity[{axis}]", v, f"must be within the velocity bounds (16) "
                                 f"[{cam.velocity_min[axis]}, {cam.velocity_max[axis]}]")
    elif di is not None:
        raise InputError("camera.acceleration_min", list(di.acceleration_min), "only for model = \"double-integrator\"")
    kinds = {r.model for r in s.robots}
    for i, r in enumerate(s.robots):
        if r.model not in ROBOT_KINDS:
            raise InputError(f"robots[{i}].model", r.model, f"unknown robot model (known: {', '.join(ROBOT_KINDS)})")
        if r.model != s.robots[0].model:
            raise InputError(f"robots[{i}].model", r.model, f"all robots must have the same model (here: "
                             f"{', '.join(sorted(kinds))}; robots[0] is {s.robots[0].model!r})")
        uni = r.unicycle
        if r.model == "unicycle":
            if not isinstance(uni, Unicycle):
                raise InputError(f"robots[{i}].offset", None, "a unicycle robot needs offset, speed_max, "
                                 "turn_rate_max and sigma_turn")
            _positive(f"robots[{i}].offset", uni.offset, MAX_LENGTH)
            _positive(f"robots[{i}].speed_max", uni.speed_max, MAX_SPEED)
            _positive(f"robots[{i}].turn_rate_max", uni.turn_rate_max, MAX_ANGULAR)
            check_number(f"robots[{i}].sigma_turn", uni.sigma_turn, positive=True, minimum=MIN_SIGMA,
                         limit=MAX_ANGULAR)
            if uni.heading is not None:
                check_number(f"robots[{i}].heading", uni.heading, limit=1e6)
        elif uni is not None:
            raise InputError(f"robots[{i}].offset", uni.offset, "only for model = \"unicycle\"")
    pin = s.sensor.pinhole
    if pin is None:
        return
    alt = _positive("sensor.altitude", pin.altitude, MAX_LENGTH)
    _positive("sensor.focal_length", pin.focal_length, 1e9)
    for axis in (0, 1):
        _positive(f"sensor.image_size[{axis}]", pin.image_size[axis], 1e9)
    check_number("sensor.pixel_sigma", pin.pixel_sigma, positive=True, limit=1e9)
    if pin.sigma(alt) < MIN_SIGMA:
        raise InputError("sensor.pixel_sigma", pin.pixel_sigma,
                         f"gives sigma_s = {pin.sigma(alt):g} m, below {MIN_SIGMA:g}")
    if not isinstance(pin.altitude_control, bool):
        raise InputError("sensor.altitude_control", pin.altitude_control, "expected true or false")
    check_number("sensor.altitude_weight", pin.altitude_weight, minimum=0.0, limit=1e6)
    lo_fov, hi_fov = pin.fov(alt)
    if (*lo_fov, *hi_fov) != (*s.sensor.fov_min, *s.sensor.fov_max) or pin.sigma(alt) != s.sensor.sigma:
        raise InputError("sensor.fov_min", list(s.sensor.fov_min), "must be the pinhole's field of view "
                         "(derived from altitude, focal_length and image_size)")
    if pin.altitude_control:
        h_min = _positive("sensor.altitude_min", pin.altitude_min, MAX_LENGTH)
        h_max = _positive("sensor.altitude_max", pin.altitude_max, MAX_LENGTH)
        if h_min >= h_max:
            raise InputError("sensor.altitude_min", h_min, f"must be < altitude_max = {h_max}")
        if not h_min <= alt <= h_max:
            raise InputError("sensor.altitude", alt,
                             f"must be within [altitude_min, altitude_max] = [{h_min}, {h_max}]")
        _positive("sensor.climb_rate", pin.climb_rate, MAX_SPEED)
        if s.camera.model != "single-integrator":
            raise InputError("sensor.altitude_control", True, "needs the single-integrator camera (the altitude "
                             "is a velocity-controlled axis)")
