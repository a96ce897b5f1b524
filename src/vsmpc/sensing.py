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
    """

    values: FloatArray
    seen: BoolArray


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
