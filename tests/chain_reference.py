"""Test oracle: the sorted-array chain DP that ``vsmpc.backends.chain`` used before its heap form.

A plain copy of the former ``workspace_size``, ``_insert``, ``_add_box`` and ``dp_axis`` (breakpoints
of Q_n' in sorted arrays, O(K) per stage, O(N²) per axis), compiled by ``numba.njit`` here, so that
``tests/test_chain_heap.py`` and ``benchmarks/bench_chain.py`` can hold the heap form to it.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def workspace_size(horizon: int) -> int:
    """Floats of the workspace :func:`dp_axis` needs at horizon N: six knot arrays and z."""
    cap = 6 * horizon + 8
    return 6 * cap + 4 + horizon


@njit(cache=True)
def _insert(xs: FloatArray, a: FloatArray, b: FloatArray, k: int, x: float) -> tuple[int, int]:
    """Make ``x`` a breakpoint (splitting the piece that holds it): (new K, its index)."""
    lo, hi = 0, k
    while lo < hi:  # first breakpoint ≥ x
        mid = (lo + hi) // 2
        if xs[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    pos = lo
    if pos < k and xs[pos] == x:
        return k, pos
    for i in range(k, pos, -1):
        xs[i] = xs[i - 1]
    for i in range(k + 1, pos, -1):
        a[i] = a[i - 1]
        b[i] = b[i - 1]
    xs[pos] = x
    return k + 1, pos


@njit(cache=True)
def _add_box(xs: FloatArray, a: FloatArray, b: FloatArray, k: int, lo: float, hi: float, w: float) -> int:
    """Add the derivative of W max(lo − c, c − hi, 0) to the stored Q'; the new K."""
    if lo > hi:  # inverted box: W |c − mid| + const, one jump of 2W at the midpoint
        if not (np.isfinite(lo) and np.isfinite(hi)):
            return k
        k, m = _insert(xs, a, b, k, 0.5 * (lo + hi))
        for j in range(m + 1):
            b[j] -= w
        for j in range(m + 1, k + 1):
            b[j] += w
        return k
    if np.isfinite(lo):
        k, m = _insert(xs, a, b, k, lo)
        for j in range(m + 1):
            b[j] -= w
    if np.isfinite(hi):
        k, m = _insert(xs, a, b, k, hi)
        for j in range(m + 1, k + 1):
            b[j] += w
    return k


@njit(cache=True)
def dp_axis(
    h: float,
    f: FloatArray,
    w: float,
    sel_lo: FloatArray,
    sel_hi: FloatArray,
    oth_lo: FloatArray,
    oth_hi: FloatArray,
    use_others: bool,
    c0: float,
    d_lo: float,
    d_hi: float,
    work: FloatArray,
    c: FloatArray,
) -> None:
    """The exact optimum c_1 … c_N of one axis into ``c`` (see the module docstring); d = τ u^∓.

    ``work`` is a workspace of :func:`workspace_size` (N) floats, reused between calls: the
    solver allocates nothing.
    """
    n = f.shape[0]
    cap = 6 * n + 8
    xs = work[0:cap]
    a = work[cap : 2 * cap + 1]
    b = work[2 * cap + 1 : 3 * cap + 2]
    xs2 = work[3 * cap + 2 : 4 * cap + 2]
    a2 = work[4 * cap + 2 : 5 * cap + 3]
    b2 = work[5 * cap + 3 : 6 * cap + 4]
    z = work[6 * cap + 4 : 6 * cap + 4 + n]
    k = 0  # V_{N+1}' = 0: one piece, no breakpoint
    a[0] = 0.0
    b[0] = 0.0
    for t in range(n - 1, -1, -1):
        # Q_t' = g_t' + V_{t+1}'
        ft = f[t]
        for j in range(k + 1):
            a[j] += h
            b[j] += ft
        k = _add_box(xs, a, b, k, sel_lo[t], sel_hi[t], w)
        if use_others:
            k = _add_box(xs, a, b, k, oth_lo[t], oth_hi[t], w)
        # Q_t is only ever evaluated on the reachable set R = [c0 + (t+1) d_lo, c0 + (t+1) d_hi]:
        # drop the breakpoints outside it (the end pieces extend affinely, Q_t stays convex and
        # unchanged on R, and the clip of the forward pass gives the same c_t).
        r_lo, r_hi = c0 + (t + 1) * d_lo, c0 + (t + 1) * d_hi
        i0 = 0
        while i0 < k and xs[i0] < r_lo:
            i0 += 1
        i1 = k
        while i1 > i0 and xs[i1 - 1] > r_hi:
            i1 -= 1
        if i0 > 0 or i1 < k:
            for i in range(i0, i1):
                xs[i - i0] = xs[i]
            for i in range(i0, i1 + 1):
                a[i - i0] = a[i]
                b[i - i0] = b[i]
            k = i1 - i0
        # zero crossing of the increasing Q_t': first piece whose right end is ≥ 0
        j = 0
        while j < k and a[j] * xs[j] + b[j] < 0.0:
            j += 1
        left_ok = j > 0 and a[j] * xs[j - 1] + b[j] >= 0.0
        if left_ok:  # crossing at the jump on breakpoint j − 1
            zt = xs[j - 1]
            n_left, first_right = j - 1, j  # left pieces 0..n_left, right pieces first_right..k
        else:
            zt = -b[j] / a[j]
            if j > 0 and zt <= xs[j - 1]:
                zt = xs[j - 1]
                n_left, first_right = j - 1, j
            elif j < k and zt >= xs[j]:
                zt = xs[j]
                n_left, first_right = j, j + 1
            else:
                n_left, first_right = j, j
        z[t] = zt
        if t == 0:
            break
        # V_t' from Q_t': left part shifted by −d_hi, right part by −d_lo, a flat 0 in between
        for i in range(n_left + 1):
            a2[i] = a[i]
            b2[i] = b[i] + a[i] * d_hi
        for i in range(n_left):
            xs2[i] = xs[i] - d_hi
        xs2[n_left] = zt - d_hi
        a2[n_left + 1] = 0.0
        b2[n_left + 1] = 0.0
        xs2[n_left + 1] = zt - d_lo
        off = n_left + 2 - first_right
        for i in range(first_right, k + 1):
            a2[i + off] = a[i]
            b2[i + off] = b[i] + a[i] * d_lo
        for i in range(first_right, k):
            xs2[i + off] = xs[i] - d_lo
        k = k + off
        xs, xs2 = xs2, xs
        a, a2 = a2, a
        b, b2 = b2, b
    prev = c0
    for t in range(n):
        ct = z[t]
        if ct < prev + d_lo:
            ct = prev + d_lo
        elif ct > prev + d_hi:
            ct = prev + d_hi
        c[t] = ct
        prev = ct
