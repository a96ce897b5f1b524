"""Compiled kernels: numba's ``njit(cache=True)`` as one decorator, and the few loops the step needs.

numba compiles a kernel on its first call in a process that finds no cached machine code, and
writes the code to ``__pycache__`` next to the module (or numba's user cache folder when that is
not writable); later processes, sweep workers included, load it instead of compiling. Kernels use
plain loops, never BLAS: their results do not depend on the machine's thread settings.

Where numba cannot be imported, :func:`jit` returns the plain Python function and
:data:`NUMBA_ERROR` holds the reason; the ``dp`` backend then refuses to be built with that reason.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

NUMBA_ERROR: ImportError | None = None
"""Why numba could not be imported (None when it was)."""
try:
    _numba: Any = importlib.import_module("numba")
except ImportError as exc:  # pragma: no cover - depends on the environment
    _numba, NUMBA_ERROR = None, exc

_F = TypeVar("_F", bound=Callable[..., Any])


def jit(fn: _F) -> _F:
    """numba's ``njit(cache=True)``; without numba the plain function."""
    return fn if _numba is None else _numba.njit(cache=True)(fn)


@jit
def dot(x: FloatArray, y: FloatArray) -> float:
    """Σ x·y over two contiguous arrays of one size, summed in order on the calling thread (no BLAS)."""
    fx, fy = x.ravel(), y.ravel()
    total = 0.0
    for i in range(fx.size):
        total += fx[i] * fy[i]
    return total


@jit
def point_prediction(
    robots_model: FloatArray, desired_window: FloatArray, gains: FloatArray, tau: float, out: FloatArray
) -> None:
    """r_im(t_{k+n+1}) = r_im(t_{k+n}) + τ k_i (r_i*(t_{k+n}) − r_im(t_{k+n})) for n = 0 … N−1 into ``out``.

    The robots' law (8) applied to their models (3) step by step, with the arithmetic of
    :func:`vsmpc.dynamics.step` and :func:`vsmpc.dynamics.robot_control` (x + τ·(k·(r* − x))):
    ``robots_model`` (N_r, 2), ``desired_window`` (N, N_r, 2), ``out`` (N, N_r, 2).
    """
    n, nr = desired_window.shape[0], desired_window.shape[1]
    for i in range(nr):
        g = gains[i]
        for ax in range(2):
            x = robots_model[i, ax]
            for t in range(n):
                x = x + tau * (g * (desired_window[t, i, ax] - x))
                out[t, i, ax] = x


@jit
def unicycle_prediction(robots_model: FloatArray, headings: FloatArray, desired_window: FloatArray,
                        gains: FloatArray, offset: FloatArray, speed_max: FloatArray, turn_max: FloatArray,
                        tau: float, out: FloatArray) -> None:
    """The unicycles' models under the law over N steps into ``out`` (N, N_r, 2), with the arithmetic
    of :meth:`vsmpc.models.robot.unicycle.UnicycleRobots.control`, ``step`` and ``turn``: u = k (r* − P),
    v = clip(cos θ u_x + sin θ u_y), ω = clip((cos θ u_y − sin θ u_x)/ℓ), P ← P + τ R(θ)(v, ℓω), θ ← θ + τω."""
    n, nr = desired_window.shape[0], desired_window.shape[1]
    for i in range(nr):
        x, y, th = robots_model[i, 0], robots_model[i, 1], headings[i]
        g, ell, vm, wm = gains[i], offset[i], speed_max[i], turn_max[i]
        for t in range(n):
            ux = g * (desired_window[t, i, 0] - x)
            uy = g * (desired_window[t, i, 1] - y)
            c, s = np.cos(th), np.sin(th)
            v = min(max(c * ux + s * uy, -vm), vm)
            w = min(max((c * uy - s * ux) / ell, -wm), wm)
            lw = ell * w
            x = x + tau * (c * v - s * lw)
            y = y + tau * (s * v + c * lw)
            th = th + tau * w
            out[t, i, 0] = x
            out[t, i, 1] = y
