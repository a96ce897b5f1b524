"""A pinhole camera looking down from altitude h, optionally at an altitude the MPC chooses.

``[sensor] model = "pinhole"`` with ``altitude`` h [m], ``focal_length`` f [px], ``image_size``
[px] and ``pixel_sigma`` σ_px [px] (docs/interpretation.md §13):

- **View and noise**: the field of view is ±h (size/2)/f and σ_s = h σ_px / f; ``fov_min``,
  ``fov_max`` and ``sigma`` are derived (giving them as well is an error). At a fixed altitude it is
  the paper's sensor, exactly (h = 1 m, f = 500 px, 80 px and σ_px = 2.5 px give the paper's runs bit
  for bit), and runs as :class:`~vsmpc.models.sensor.square.SquareCamera`.
- **A chosen altitude** (``altitude_control = true``, with ``altitude_min``, ``altitude_max`` [m],
  ``climb_rate`` [m/s], ``altitude_weight``): the altitude is an extra state, known on board (a
  range finder) and without noise, h ← h + τ w with ``|w|`` ≤ ``climb_rate`` and h within
  [h_min, h_max]. The MPC plans the climb rates w along with the camera's commands: the part
  :class:`AltitudePart` adds h_1 … h_N as variables, widens every box (21) by k (h_n − H0) on each
  side (k = (size/2)/f; the boxes are given at the start altitude H0), which is linear in (c, h) and
  ties the axes together, and adds w_h Σ_n (h_n − h_min)² to the cost (14). Measurements at h have
  σ_s(h); the estimators reset to σ_s(h)², the thresholds (23) keep σ_s at H0. The log adds
  ``altitude`` and ``climb_rate``. Without ``altitude_control`` these four keys mean nothing and are
  refused (``needs altitude_control = true``), in a file and in a :class:`Pinhole` built in code.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.limits import MAX_LENGTH, MAX_SPEED, MIN_SIGMA, check_number
from vsmpc.messages import Measurement
from vsmpc.models.sensor import in_view
from vsmpc.models.sensor.square import SquareCamera
from vsmpc.models.spec import (
    BaseSpec,
    LogArray,
    Panel,
    ScenarioView,
    Sensor,
    State,
    Vec2,
    refuse_unselected,
    refuse_unselected_settings,
)
from vsmpc.models.vehicle import DenseQP, PartBase, Plan, ProblemPart
from vsmpc.tables import Table

FloatArray = NDArray[np.float64]
ALTITUDE, CLIMB = "altitude", "climb_rate"
"""Its log arrays (with a chosen altitude): h(t_k) and the climb rate applied over step k."""


@dataclass(frozen=True)
class Pinhole:
    """The model's settings (the keys of its ``[sensor]`` table).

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

    def sensor(self) -> Sensor:
        """The scenario's record: the square sensor this pinhole gives at its (start) altitude."""
        lo, hi = self.fov(self.altitude)
        return Sensor(fov_min=lo, fov_max=hi, sigma=self.sigma(self.altitude), model="pinhole", settings=self)


@dataclass(frozen=True, eq=False)
class AltitudeCamera:
    """The runtime model with a chosen altitude (:class:`~vsmpc.models.vehicle.SensorModel`): field of
    view ±k h with k = (size/2)/f per axis, σ_s(h) = h σ_px / f.

    Attributes:
        k: (size/2)/f per axis, (2,); sigma_per_metre: σ_px / f; landmark: m [m], (2,).
        start_altitude (the nominal H0), altitude_min, altitude_max [m], climb_rate [m/s], weight w_h.
        fov_min, fov_max, sigma: the view and noise at H0.
    """

    k: FloatArray
    sigma_per_metre: float
    landmark: FloatArray
    start_altitude: float
    altitude_min: float
    altitude_max: float
    climb_rate: float
    weight: float
    tau: float
    fov_min: FloatArray
    fov_max: FloatArray
    sigma: float
    name: str = "pinhole"

    def start_state(self) -> dict[str, Any]:
        return {ALTITUDE: self.start_altitude}

    def climb(self, h: float, w: float) -> tuple[float, float]:
        """(h(t_{k+1}), the climb rate applied): ``w`` clipped to the climb-rate bound and the altitude range."""
        lo = max(-self.climb_rate, (self.altitude_min - h) / self.tau)
        hi = min(self.climb_rate, (self.altitude_max - h) / self.tau)
        w = min(max(w, lo), hi)
        return min(max(h + self.tau * w, self.altitude_min), self.altitude_max), w

    def advance(self, state: State, inputs: Mapping[str, float]) -> tuple[dict[str, Any], dict[str, float]]:
        h, w = self.climb(float(state[ALTITUDE]), float(inputs.get(CLIMB, 0.0)))
        return {ALTITUDE: h}, {CLIMB: w}

    def measure(self, camera: FloatArray, robots: FloatArray, standard: FloatArray, state: State) -> Measurement:
        """Eqs (9)–(12) at altitude h, ``standard`` (N_r+1, 2) scaled here by σ_s(h)."""
        altitude = float(state[ALTITUDE])
        sigma = altitude * self.sigma_per_metre
        values = sigma * standard
        values[0] += camera - self.landmark
        values[1:] += robots - camera
        half = altitude * self.k
        return Measurement(values, in_view(values, -half, half), sigma=sigma)

    def fov(self, state: State) -> tuple[FloatArray, FloatArray]:
        half = self.k * float(state[ALTITUDE])
        return -half, half

    def problem_part(self, horizon: int) -> ProblemPart:
        return AltitudePart(self, horizon)


class AltitudePart(PartBase):
    """The altitude as a decision variable of the MPC (see the module docstring)."""

    name = "pinhole"
    widens = True
    couples_axes = True
    qp_variables: tuple[str, ...] = ("h",)

    def __init__(self, sensor: AltitudeCamera, horizon: int) -> None:
        self.k, self.nominal, self.tau = sensor.k, sensor.start_altitude, sensor.tau
        self.minimum, self.maximum = sensor.altitude_min, sensor.altitude_max
        self.climb_rate, self.weight = sensor.climb_rate, sensor.weight
        self.horizon = horizon

    def _h0(self, data: Any) -> float:
        h = data.state.get(ALTITUDE)
        return self.nominal if h is None else float(h)

    def altitudes(self, h0: float, climb: FloatArray) -> FloatArray:
        """h(t_{k+1..k+N}) = h(t_k) + τ Σ w, (N,)."""
        return h0 + self.tau * np.cumsum(climb)

    def default_plan(self) -> dict[str, FloatArray]:
        return {CLIMB: np.zeros(self.horizon)}

    def clip(self, plan: Plan) -> tuple[dict[str, FloatArray], float]:
        climb = plan[CLIMB]
        bound = float(np.max(np.abs(climb))) - self.climb_rate
        return {**plan, CLIMB: np.clip(climb, -self.climb_rate, self.climb_rate)}, bound

    def widening(self, data: Any, plan: Plan) -> FloatArray | None:
        """k (h_n − H0), (N, 2): how much every box widens on each side at the planned altitudes."""
        climb = plan.get(CLIMB)
        if climb is None:
            return None
        h = self.altitudes(self._h0(data), climb)
        return (h - self.nominal)[:, None] * self.k[None]

    def cost(self, data: Any, plan: Plan) -> float:
        """w_h Σ_n (h_n − h_min)²."""
        climb = plan.get(CLIMB)
        if climb is None:
            return 0.0
        h = self.altitudes(self._h0(data), climb)
        return float(self.weight * np.sum((h - self.minimum) ** 2))

    def bound_violation(self, data: Any, u: FloatArray, plan: Plan) -> float:
        climb = plan.get(CLIMB)
        if climb is None:
            return 0.0
        h = self.altitudes(self._h0(data), climb)
        return max(
            float(np.max(np.abs(climb), initial=0.0)) - self.climb_rate,
            float(np.max(self.minimum - h, initial=0.0)),
            float(np.max(h - self.maximum, initial=0.0)),
        )

    # the dense QP: h_1 … h_N, in every box row with the coefficient k of its axis
    def qp_box_terms(self, axis: int) -> dict[tuple[str, int], float]:
        return {("h", 0): float(self.k[axis])}

    def qp_rows(self, qp: DenseQP) -> None:
        qp.add_rows(("climb", 0), {("h", 0): qp.diff})

    def qp_bounds(self, qp: DenseQP) -> None:
        n, j = qp.n, qp.col(("h", 0))
        qp.H[j : j + n, j : j + n] = 2.0 * self.weight * qp.eye
        qp.f[j : j + n] = -2.0 * self.weight * self.minimum
        qp.bl[j : j + n], qp.bu[j : j + n] = self.minimum, self.maximum
        r = qp.row(("climb", 0))
        qp.bl[r : r + n], qp.bu[r : r + n] = -self.tau * self.climb_rate, self.tau * self.climb_rate

    def qp_update(self, qp: DenseQP, data: Any) -> FloatArray:
        h0 = self._h0(data)
        r = qp.row(("climb", 0))
        qp.bl[r], qp.bu[r] = h0 - self.tau * self.climb_rate, h0 + self.tau * self.climb_rate
        return np.asarray(self.k * self.nominal)  # the boxes are given at H0

    def qp_plan(self, qp: DenseQP, x: FloatArray, data: Any) -> dict[str, FloatArray]:
        j = qp.col(("h", 0))
        return {CLIMB: np.diff(x[j : j + qp.n], prepend=self._h0(data)) / self.tau}


def _positive(field: str, value: Any, limit: float) -> float:
    return check_number(field, value, positive=True, limit=limit)


ALTITUDE_KEYS = ("altitude_min", "altitude_max", "climb_rate", "altitude_weight")
"""The keys of an altitude chosen by the MPC: they mean nothing at a fixed altitude, and are refused there."""
NEEDS_CONTROL = "altitude_control = true (the altitude is fixed without it)"


def _check_settings(pin: Pinhole, field: str) -> None:
    """The pinhole's own settings, and the view and noise they give at every altitude it may fly
    (InputError naming ``field.key``); what relates them to the rest of the scenario is in ``check``."""
    alt = _positive(f"{field}.altitude", pin.altitude, MAX_LENGTH)
    _positive(f"{field}.focal_length", pin.focal_length, 1e9)
    for axis in (0, 1):
        _positive(f"{field}.image_size[{axis}]", pin.image_size[axis], 1e9)
    check_number(f"{field}.pixel_sigma", pin.pixel_sigma, positive=True, limit=1e9)
    if not isinstance(pin.altitude_control, bool):
        raise InputError(f"{field}.altitude_control", pin.altitude_control, "expected true or false")
    lowest = highest = alt
    if pin.altitude_control:
        h_min = _positive(f"{field}.altitude_min", pin.altitude_min, MAX_LENGTH)
        h_max = _positive(f"{field}.altitude_max", pin.altitude_max, MAX_LENGTH)
        if h_min >= h_max:
            raise InputError(f"{field}.altitude_min", h_min, f"must be < altitude_max = {h_max}")
        if not h_min <= alt <= h_max:
            raise InputError(
                f"{field}.altitude", alt, f"must be within [altitude_min, altitude_max] = [{h_min}, {h_max}]"
            )
        _positive(f"{field}.climb_rate", pin.climb_rate, MAX_SPEED)
        check_number(f"{field}.altitude_weight", pin.altitude_weight, minimum=0.0, limit=1e6)
        lowest, highest = h_min, h_max
    else:
        refuse_unselected_settings(field, pin, ALTITUDE_KEYS, NEEDS_CONTROL)
    where = "altitude" if lowest == alt else "altitude_min"
    if pin.sigma(lowest) < MIN_SIGMA:
        raise InputError(
            f"{field}.pixel_sigma",
            pin.pixel_sigma,
            f"gives sigma_s = {pin.sigma(lowest):g} m at {where} = {lowest:g} m, below {MIN_SIGMA:g}",
        )
    where = "altitude" if highest == alt else "altitude_max"
    if pin.sigma(highest) > MAX_LENGTH:
        raise InputError(
            f"{field}.pixel_sigma",
            pin.pixel_sigma,
            f"gives sigma_s = {pin.sigma(highest):g} m at {where} = {highest:g} m, above {MAX_LENGTH:g}",
        )
    half = max(pin.half_view_per_metre) * highest
    if not half <= MAX_LENGTH:
        raise InputError(
            f"{field}.focal_length",
            pin.focal_length,
            f"gives a field of view of +-{half:g} m at {where} = {highest:g} m, beyond {MAX_LENGTH:g}",
        )


ARRAYS = (
    LogArray(
        ALTITUDE,
        (),
        "altitude chosen by the MPC only: the camera's altitude h(t_k) [m]",
        "state",
        lambda r: Panel(
            "altitude [m]",
            "h",
            "scalar",
            (r.settings.altitude_min, r.settings.altitude_max),
            secondary=("half view [m]", r.settings.half_view_per_metre[0]),
        ),
        positive=True,
    ),
    LogArray(CLIMB, (), "altitude chosen by the MPC only: the climb rate applied over step k [m/s]", "input"),
)


class _Spec(BaseSpec):
    def arrays(self, record: Sensor) -> tuple[LogArray, ...]:
        return ARRAYS if record.settings.altitude_control else ()

    def read(self, table: Table, **common: Any) -> Sensor:
        for derived in ("fov_min", "fov_max", "sigma"):
            if table.has(derived):
                raise InputError(
                    f"{table.path}.{derived}",
                    table.data[derived],
                    "is derived from the pinhole camera "
                    "(altitude, focal_length, image_size, pixel_sigma): leave it out",
                )
        control = table.boolean("altitude_control", False)
        pin = Pinhole(
            altitude=table.number("altitude", positive=True),
            focal_length=table.number("focal_length", positive=True),
            image_size=table.vec2("image_size"),
            pixel_sigma=table.number("pixel_sigma", positive=True),
        )
        if control:
            pin = dataclasses.replace(
                pin,
                altitude_control=True,
                altitude_min=table.number("altitude_min"),
                altitude_max=table.number("altitude_max"),
                climb_rate=table.number("climb_rate"),
                altitude_weight=table.number("altitude_weight", 1.0),
            )
        else:  # a fixed altitude: the keys of a chosen one mean nothing
            refuse_unselected(table, ALTITUDE_KEYS, NEEDS_CONTROL)
        _check_settings(pin, table.path)  # named by the pinhole's keys, before the derived view is checked
        return pin.sensor()

    def write(self, record: Sensor) -> dict[str, Any]:
        pin: Pinhole = record.settings
        out: dict[str, Any] = {
            "altitude": pin.altitude,
            "focal_length": pin.focal_length,
            "image_size": list(pin.image_size),
            "pixel_sigma": pin.pixel_sigma,
            "altitude_control": pin.altitude_control,
        }
        if pin.altitude_control:  # the keys of a chosen altitude only with it (``read`` refuses them without)
            out.update(
                altitude_min=pin.altitude_min,
                altitude_max=pin.altitude_max,
                climb_rate=pin.climb_rate,
                altitude_weight=pin.altitude_weight,
            )
        return out

    def check(self, record: Sensor, field: str, scenario: ScenarioView) -> None:
        pin = record.settings
        if not isinstance(pin, Pinhole):
            raise InputError(
                f"{field}.altitude",
                None,
                "a pinhole sensor needs its settings (altitude, focal_length, image_size, pixel_sigma)",
            )
        _check_settings(pin, field)
        alt = pin.altitude
        lo_fov, hi_fov = pin.fov(alt)
        if (*lo_fov, *hi_fov) != (*record.fov_min, *record.fov_max) or pin.sigma(alt) != record.sigma:
            raise InputError(
                f"{field}.fov_min",
                list(record.fov_min),
                "must be the pinhole's field of view (derived from altitude, focal_length and image_size)",
            )
        if pin.altitude_control:
            from vsmpc.models import CAMERA_MODELS, velocity_cameras

            if not CAMERA_MODELS.get(scenario.camera.model).velocity_input:
                raise InputError(
                    f"{field}.altitude_control",
                    True,
                    f"needs the {' or '.join(velocity_cameras())} camera (the altitude is a velocity-controlled axis)",
                )

    def chain_refusal(self, record: Sensor) -> str | None:
        return "an altitude chosen by the MPC" if record.settings.altitude_control else None

    def build(self, scenario: ScenarioView) -> SquareCamera | AltitudeCamera:
        pin: Pinhole = scenario.sensor.settings
        if not pin.altitude_control:
            return SquareCamera.of(scenario)  # the square sensor it derives, exactly
        s = scenario.sensor
        return AltitudeCamera(
            np.array(pin.half_view_per_metre),
            pin.pixel_sigma / pin.focal_length,
            np.array(scenario.landmark, dtype=float),
            pin.altitude,
            pin.altitude_min,
            pin.altitude_max,
            pin.climb_rate,
            pin.altitude_weight,
            scenario.tau,
            np.array(s.fov_min),
            np.array(s.fov_max),
            s.sigma,
        )


MODEL = _Spec(
    kind="sensor",
    name="pinhole",
    summary="a pinhole camera at an altitude, optionally chosen by the MPC",
    keys=(
        "altitude",
        "focal_length",
        "image_size",
        "pixel_sigma",
        "altitude_control",
        "altitude_min",
        "altitude_max",
        "climb_rate",
        "altitude_weight",
    ),
    all_arrays=ARRAYS,
)
