"""The noise of a run: common random numbers (docs/interpretation.md §10).

All noise of a run is drawn up front as standard normals from ``numpy.random.default_rng(seed)``,
in this order: camera (K, 2), robots (K, N_r, 2), measurements (K, N_r+1, 2) (index 0 the
landmark, i robot i; a fresh draw for every target at every step, seen or not). Each is scaled by
its σ where it is used. The same seed gives every solver, horizon and controller the same noise,
so comparisons between them are paired. A noise file (``.npz`` with the same three arrays)
replaces the draws, so runs can be paired with other tools.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.npz import load_checked

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Noise:
    """Standard normal draws of a run: camera (K, 2), robots (K, N_r, 2), measurements (K, N_r+1, 2)."""

    camera: FloatArray
    robots: FloatArray
    measurements: FloatArray

    @property
    def steps(self) -> int:
        """K, the number of steps the draws cover."""
        return int(self.camera.shape[0])


def draw_noise(seed: int, steps: int, n_robots: int) -> Noise:
    """The common random numbers, from ``numpy.random.default_rng(seed)``; ``seed`` an integer 0 … 2**63 − 1."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise InputError("seed", seed, "must be an integer from 0 to 2**63 - 1")
    rng = np.random.default_rng(seed)
    camera = rng.standard_normal((steps, 2))
    robots = rng.standard_normal((steps, n_robots, 2))
    measurements = rng.standard_normal((steps, n_robots + 1, 2))
    return Noise(camera, robots, measurements)


def load_noise(path: str | Path, steps: int, n_robots: int) -> Noise:
    """Read a noise file (``.npz`` with ``camera``, ``robots``, ``measurements``) and check it.

    Errors name the field ``noise`` (the command line reports it as ``--noise``).
    """
    expected = {"camera": (steps, 2), "robots": (steps, n_robots, 2), "measurements": (steps, n_robots + 1, 2)}

    def shape_ok(name: str, shape: tuple[int, ...]) -> str | None:
        return None if shape == expected[name] else f"expected shape {expected[name]}"

    arrays = load_checked(path, "noise", list(expected), shape_ok, required=tuple(expected), what="noise file")
    out = {}
    for name, shape in expected.items():
        if name not in arrays:
            raise InputError(f"noise[{name}]", str(path), "missing array")
        a = arrays[name]
        if not np.issubdtype(a.dtype, np.floating):
            raise InputError(f"noise[{name}]", str(a.dtype), "expected a float array")
        if a.shape != shape:
            raise InputError(f"noise[{name}]", a.shape, f"expected shape {shape}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"noise[{name}]", "nan/inf", "values must be finite")
        out[name] = a.astype(float)
    return Noise(**out)
