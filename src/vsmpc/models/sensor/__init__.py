"""Sensor models, one module each (the module's name with ``-`` for ``_`` is the model's name).

Shared by them: :func:`in_view`, the test (12) of whether a noisy measurement is in the field of view.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def in_view(s: FloatArray, fov_min: FloatArray, fov_max: FloatArray) -> BoolArray:
    """s_min ≤ s ≤ s_max on both axes; ``s`` (..., 2), result (...)."""
    inside = s >= fov_min
    inside &= s <= fov_max
    return cast(BoolArray, inside.all(axis=-1))
