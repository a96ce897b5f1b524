"""Compiled kernels: numba's ``njit`` with vsmpc's cache as one decorator, and the few loops the step needs.

numba compiles a kernel on its first call in a process that finds no cached machine code; the
code is kept in vsmpc's kernel cache (:mod:`vsmpc.kernel_cache`: stamped by source content, for a
generic CPU, shipped inside the wheel), so that a fresh installation and later processes, sweep
workers included, load it instead of compiling. Kernels use plain loops, not threaded BLAS: their
results do not depend on the machine's thread settings.

Where numba cannot be imported, :func:`jit` returns the plain Python function and
:data:`NUMBA_ERROR` holds the reason; the ``dp`` backend then refuses to be built with that reason.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from vsmpc.kernel_cache import kernel_cache, use_generic_cpu

FloatArray = NDArray[np.float64]

NUMBA_ERROR: ImportError | None = None
"""Why numba could not be imported (None when it was)."""
try:
    _numba: Any = importlib.import_module("numba")
except ImportError as exc:  # pragma: no cover - depends on the environment
    _numba, NUMBA_ERROR = None, exc
else:
    use_generic_cpu(_numba)

_F = TypeVar("_F", bound=Callable[..., Any])


def jit(fn: _F) -> _F:
    """numba's ``njit``, its compiled code kept in :mod:`vsmpc.kernel_cache`; without numba the plain function."""
    return _compile(fn, bare=False)


def bare_jit(fn: _F) -> _F:
    """:func:`jit` without numba's reference counting (its NRT), for a kernel that allocates nothing: it reads and
    writes arrays its caller owns (and views of them), so no count need change while it runs.

    Compiled with the counts, every array a kernel passes to a helper or slices is counted up and down with an
    atomic instruction: on the chain solver, whose helpers take the workspace's four stacks and heaps, that was
    most of its time (``benchmarks/bench_chain.py``). The arithmetic is the same instruction for instruction
    (no fast-math either way), so the results are the same bit for bit. A bare kernel may call only bare kernels
    and cannot create an array (numba refuses to compile it)."""
    return _compile(fn, bare=True)


def _compile(fn: _F, bare: bool) -> _F:
    if _numba is None:
        return fn
    dispatcher = _numba.njit(cache=False, _nrt=not bare)(fn)
    dispatcher._cache = kernel_cache(fn, bare=bare)
    return dispatcher


def _clock_intrinsic() -> Any:
    """``monotonic_ns()`` for compiled code: libc's ``clock_gettime(CLOCK_MONOTONIC)`` called by its name,
    so that a kernel that reads the clock can still be cached (a ctypes pointer could not). About 0.1 µs."""
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic

    @intrinsic
    def monotonic_ns(typingctx: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            i32, i64 = ir.IntType(32), ir.IntType(64)
            timespec = ir.LiteralStructType([i64, i64])
            fn = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(i32, [i32, timespec.as_pointer()]), "clock_gettime"
            )
            ts = cgutils.alloca_once(builder, timespec)
            builder.call(fn, [ir.Constant(i32, 1), ts])  # CLOCK_MONOTONIC
            zero = ir.Constant(i32, 0)
            sec = builder.load(builder.gep(ts, [zero, zero]))
            nsec = builder.load(builder.gep(ts, [zero, ir.Constant(i32, 1)]))
            return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

        return types.int64(), codegen

    return monotonic_ns


monotonic_ns: Any = None if _numba is None else _clock_intrinsic()
"""The monotonic clock in nanoseconds, callable from compiled kernels (None without numba)."""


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
def unicycle_prediction(
    robots_model: FloatArray,
    headings: FloatArray,
    desired_window: FloatArray,
    gains: FloatArray,
    offset: FloatArray,
    speed_max: FloatArray,
    turn_max: FloatArray,
    tau: float,
    out: FloatArray,
) -> None:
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


@jit
def least_relative(cam: FloatArray, rob: FloatArray, out: FloatArray) -> None:
    """The robots' real errors of :func:`vsmpc.fleet.log.held_ratios`: ``out[i]`` = max over k of min over c of
    max over the axes of |rob[k, i] − cam[k, c]| (``cam`` (K, N_c, 2), ``rob`` (K, N_r, 2)); NaN where an error
    is NaN, as NumPy's reductions give it."""
    for i in range(rob.shape[1]):
        worst, bad = -np.inf, False
        for k in range(rob.shape[0]):
            least = np.inf
            for c in range(cam.shape[1]):
                e0, e1 = abs(rob[k, i, 0] - cam[k, c, 0]), abs(rob[k, i, 1] - cam[k, c, 1])
                if e0 != e0 or e1 != e1:
                    bad = True
                least = min(least, max(e0, e1))
            worst = max(worst, least)
        out[i] = np.nan if bad else worst
