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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.errors import InputError
from vsmpc.limits import MAX_ROBOTS, MAX_STEPS, check_integer
from vsmpc.npz import load_checked

FloatArray = NDArray[np.float64]

MAX_DRAW = 1e3
"""Largest magnitude of a standard normal draw: a larger one (``|z|`` > 38 has probability below 1e-300) is
refused, as NaN and infinities are, so that no draw can make a run's states overflow."""


@dataclass(frozen=True)
class Noise:
    """Standard normal draws of a run: camera (K, 2), robots (K, N_r, 2), measurements (K, N_r+1, 2).

    Checked when built (an InputError naming ``noise[camera]`` … and the value): arrays of real numbers
    (converted to contiguous float64, without a copy when they are), with those shapes for one K and one
    N_r, every draw finite and at most :data:`MAX_DRAW` in magnitude. A run checks K and N_r against its
    own (:class:`~vsmpc.closed_loop.ClosedLoop`).
    """

    camera: FloatArray
    robots: FloatArray
    measurements: FloatArray

    def __post_init__(self) -> None:
        for name, ndim in (("camera", 2), ("robots", 3), ("measurements", 3)):
            object.__setattr__(self, name, _draws(name, getattr(self, name), ndim))
        k, nr = self.camera.shape[0], self.robots.shape[1]
        for name, shape in (("camera", (k, 2)), ("robots", (k, nr, 2)), ("measurements", (k, nr + 1, 2))):
            got = getattr(self, name).shape
            if got != shape:
                raise InputError(f"noise[{name}]", got, f"expected shape {shape}: K = {k} steps and N_r = {nr} robots")

    @property
    def steps(self) -> int:
        """K, the number of steps the draws cover."""
        return int(self.camera.shape[0])


def _draws(name: str, value: Any, ndim: int) -> FloatArray:
    """``value`` as a contiguous float64 array of ``ndim`` dimensions of finite draws, ``|z|`` ≤ MAX_DRAW."""
    field = f"noise[{name}]"
    try:
        a = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        a = None
    if a is None or a.dtype.kind not in "fiu":
        raise InputError(field, value, "expected an array of real numbers (standard normal draws)")
    if a.ndim != ndim:
        raise InputError(field, f"shape {a.shape}", f"expected an array of {ndim} dimensions")
    a = np.ascontiguousarray(a, dtype=np.float64)  # the same array when it is one already
    if not bool(np.all(np.abs(a) <= MAX_DRAW)):  # NaN fails the comparison
        bad = a.flat[int(np.argmax(~(np.abs(a) <= MAX_DRAW)))]
        raise InputError(field, float(bad), f"draws must be finite standard normals, |z| <= {MAX_DRAW:g}")
    return a


def check_seed(seed: Any) -> int:
    """``seed`` as an ``int`` if it is an integer 0 … 2**63 − 1 (not a bool), else InputError naming ``seed``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise InputError("seed", seed, "must be an integer from 0 to 2**63 - 1")
    return int(seed)


def draw_noise(seed: int, steps: int, n_robots: int) -> Noise:
    """The common random numbers, from ``numpy.random.default_rng(seed)``; ``seed`` an integer 0 … 2**63 − 1."""
    check_seed(seed)
    check_integer("steps", steps, minimum=0, maximum=MAX_STEPS)
    check_integer("n_robots", n_robots, minimum=1, maximum=MAX_ROBOTS)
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
