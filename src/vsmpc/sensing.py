"""Camera measurements, eqs (9)–(11), and the field of view that decides which targets are seen (12).

s_c = c − m (9) is the camera seen from the landmark, s_i = r_i − c (10) a robot in the camera
frame; measurements carry additive noise n_s (11). A target is *in view* when its *noisy*
measurement lies inside the field of view, s_min ≤ s̄ ≤ s_max on both axes, as (12) writes it
(docs/interpretation.md §2). What a measurement corrects is the estimator's business
(:mod:`vsmpc.estimators`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def in_view(s: FloatArray, fov_min: FloatArray, fov_max: FloatArray) -> BoolArray:
    """s_min ≤ s ≤ s_max on both axes; ``s`` (..., 2), result (...)."""
    inside = s >= fov_min
    inside &= s <= fov_max
    return cast(BoolArray, inside.all(axis=-1))


@dataclass(frozen=True, slots=True)
class Measurement:
    """The camera's measurements at one step, index 0 the landmark, i robot i.

    Attributes:
        values: s̄_c = c − m + n_s (row 0) and s̄_i = r_i − c + n_s (rows 1 … N_r) [m], (N_r+1, 2),
            eq. (11); a value exists for every target, seen or not (only seen ones may be used).
        seen: whether each noisy value is inside the field of view, (N_r+1,), eq. (12).
        sigma: σ_s of these measurements [m] when it varies (a pinhole camera whose altitude the
            MPC chooses), else None: the scenario's σ_s.
        headings: the robots' headings θ_i [rad], (N_r,), known on board (unicycles), else None.
    """

    values: FloatArray
    seen: BoolArray
    sigma: float | None = None
    headings: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class SquareCamera:
    """The paper's sensor: a field of view [s_min, s_max] in metres, noise σ_s per axis.

    Attributes:
        fov_min, fov_max: s_min, s_max in the camera frame [m], (2,).
        sigma: σ_s [m].
        landmark: m, world frame [m], (2,).
    """

    fov_min: FloatArray
    fov_max: FloatArray
    sigma: float
    landmark: FloatArray

    @classmethod
    def from_scenario(cls, s: Scenario) -> SquareCamera:
        return cls(np.array(s.sensor.fov_min), np.array(s.sensor.fov_max), s.sensor.sigma,
                   np.array(s.landmark, dtype=float))

    def measure(self, camera: FloatArray, robots: FloatArray, noise: FloatArray) -> Measurement:
        """Eqs (9)–(12) from the real positions; ``noise`` (N_r+1, 2) is n_s already scaled by σ_s."""
        values = np.empty_like(noise)
        values[0] = camera - self.landmark + noise[0]
        values[1:] = robots - camera + noise[1:]
        return Measurement(values, in_view(values, self.fov_min, self.fov_max))


@dataclass(frozen=True, eq=False)
class AltitudeCamera:
    """A pinhole camera at a variable altitude h (``[sensor] altitude_control``): field of view
    ±k h with k = (size/2)/f per axis, σ_s(h) = h σ_px / f (:class:`~vsmpc.scenario_models.Pinhole`).

    The altitude is known (a range finder) and moves without noise, h ← h + τ w, with the climb
    rate w clipped by :meth:`climb` to ``|w|`` ≤ w_max and to what keeps h in [h_min, h_max].

    Attributes:
        k: (size/2)/f per axis, (2,); sigma_per_metre: σ_px / f; landmark: m [m], (2,).
        start_altitude, altitude_min, altitude_max [m], climb_rate [m/s].
    """

    k: FloatArray
    sigma_per_metre: float
    landmark: FloatArray
    start_altitude: float
    altitude_min: float
    altitude_max: float
    climb_rate: float
    tau: float

    @classmethod
    def from_scenario(cls, s: Scenario) -> AltitudeCamera:
        pin = s.sensor.chosen_altitude
        assert pin is not None
        return cls(np.array(pin.half_view_per_metre), pin.pixel_sigma / pin.focal_length,
                   np.array(s.landmark, dtype=float), pin.altitude, pin.altitude_min, pin.altitude_max,
                   pin.climb_rate, s.tau)

    def climb(self, h: float, w: float) -> tuple[float, float]:
        """(h(t_{k+1}), the climb rate applied): ``w`` clipped to the climb-rate bound and the altitude range."""
        lo = max(-self.climb_rate, (self.altitude_min - h) / self.tau)
        hi = min(self.climb_rate, (self.altitude_max - h) / self.tau)
        w = min(max(w, lo), hi)
        return min(max(h + self.tau * w, self.altitude_min), self.altitude_max), w

    def measure(self, camera: FloatArray, robots: FloatArray, standard: FloatArray, altitude: float) -> Measurement:
        """Eqs (9)–(12) at altitude h, ``standard`` (N_r+1, 2) standard normals scaled here by σ_s(h)."""
        sigma = altitude * self.sigma_per_metre
        values = sigma * standard
        values[0] += camera - self.landmark
        values[1:] += robots - camera
        half = altitude * self.k
        return Measurement(values, in_view(values, -half, half), sigma=sigma)


SensorModel = SquareCamera | AltitudeCamera


def sensor_model(s: Scenario) -> SensorModel:
    """The scenario's sensor: the square field of view (also a pinhole at a fixed altitude, which
    derives it exactly), or :class:`AltitudeCamera` when the MPC chooses the altitude."""
    if s.sensor.chosen_altitude is not None:
        return AltitudeCamera.from_scenario(s)
    return SquareCamera.from_scenario(s)
