"""Camera measurements and model corrections, eqs (9)–(12).

s_c = c − m (9) is the camera seen from the landmark, s_i = r_i − c (10) a robot in the camera
frame; measurements carry additive noise n_s (11) and correct a model only when the *noisy*
measurement is inside the field of view s_min ≤ s̄ ≤ s_max on both axes (12), as NOTES reads it.
The landmark is measured first, and the robots' corrections use the camera model just corrected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def in_view(s: FloatArray, fov_min: FloatArray, fov_max: FloatArray) -> BoolArray:
    """s_min ≤ s ≤ s_max on both axes; ``s`` (..., 2), result (...)."""
    return np.all((s >= fov_min) & (s <= fov_max), axis=-1)


@dataclass
class Correction:
    """What one measurement step did: ``seen`` (N_r+1,) with index 0 the landmark."""

    camera_model: FloatArray
    robots_model: FloatArray
    seen: BoolArray


def measure_and_correct(
    camera: FloatArray,
    camera_model: FloatArray,
    robots: FloatArray,
    robots_model: FloatArray,
    landmark: FloatArray,
    noise: FloatArray,
    fov_min: FloatArray,
    fov_max: FloatArray,
) -> Correction:
    """Eqs (9)–(12), landmark first. ``noise`` (N_r+1, 2) is n_s already scaled by σ_s.

    Returns the corrected models (new arrays) and which targets were seen.
    """
    s_c = camera - landmark + noise[0]
    seen = np.empty(noise.shape[0], dtype=bool)
    seen[0] = bool(np.all((s_c >= fov_min) & (s_c <= fov_max)))
    cm = s_c + landmark if seen[0] else camera_model.copy()
    s_r = robots - camera + noise[1:]
    seen[1:] = in_view(s_r, fov_min, fov_max)
    rm = np.where(seen[1:, None], s_r + cm, robots_model)
    return Correction(camera_model=cm, robots_model=rm, seen=seen)
