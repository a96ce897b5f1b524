"""The per-axis MPC as a chain, solved exactly by a dynamic programme (compiled by numba).

Formulation. The problem splits into an x and a y problem (see :mod:`vsmpc.problem`); per axis
the variables are the camera positions c_1 … c_N, with c_0 = c_m(t_k) given, and the problem
:class:`~vsmpc.backends.qp.QPBackend` solves is, with its slacks eliminated,

    min  Σ_n [ (h/2) c_n² + f_n c_n + W pen_n(c_n) + W pen'_n(c_n) ]
    s.t. τ u⁻ ≤ c_n − c_{n−1} ≤ τ u⁺                                  (16)

with h = 2(N_r+1) > 0, f the linear term, W the penalty weight, pen_n(c) = max(lo_n − c,
c − hi_n, 0) the L1 violation of the selected target's box (21) (often lo_n = hi_n) and pen'_n the
same for the intersection of the non-selected boxes (possibly inverted, lo' > hi', when those
conflict; then pen' = max(lo' − c, c − hi'), a V with its vertex at (lo' + hi')/2). pen' is
included whenever ``others_active`` says those boxes can cut the reachable set. QPBackend
drops it when its relaxed plan satisfies it; both give the same optimum, which is unique since
h > 0.

Algorithm. The dynamic programme, backwards from V_{N+1} = 0:

    Q_n = g_n + V_{n+1},   z_n = argmin Q_n,   V_n(p) = Q_n(clip(z_n, p + τu⁻, p + τu⁺)),

where g_n is stage n's term. Every Q_n is convex and piecewise quadratic, so Q_n' is increasing
and piecewise affine with jumps: it is stored exactly as sorted breakpoints x_0 < … < x_{K−1}
and, on each of the K+1 pieces, the derivative a_j c + b_j. Adding g_n adds h to every a_j, f_n
to every b_j, and a breakpoint at each finite box bound (−W on the pieces left of lo, +W right
of hi). z_n is the zero crossing of Q_n' (inside a piece, −b_j/a_j, or at a jump). V_n' is Q_n'
with the part left of z_n shifted by −τu⁺, the part right of it by −τu⁻, and a flat zero piece
in between (a shift by d turns a c + b into a c + (b + a d)). Forward pass: c_n = clip(z_n,
c_{n−1} + τu⁻, c_{n−1} + τu⁺). No tolerance, no iterations: the answer is the exact optimum up
to rounding (the tests hold it to DAQP's plan within 1e-9 m).

Complexity. Each stage adds at most 6 breakpoints (4 box bounds, 2 from the split at z_n), and
breakpoints outside stage n's reachable set [c_0 + n τu⁻, c_0 + n τu⁺] are dropped (Q_n is only
evaluated there), so K ≤ 6N and a stage costs O(K) with sorted arrays: O(N²) time, O(N)
memory per axis (a two-heap form would give O(N log N); the array form is fast enough here).
Measured whole MPC steps (``benchmarks/bench_step.py``, ``bench_scaling.py``; 2-core shared
machine, medians): 25 µs at N = 22 (DAQP's step: 156 µs), 0.6–0.7 ms at N = 200 and 2–3 ms at
N = 400, whatever the number of robots.

Compilation. The solver is compiled by numba with ``cache=True`` (:mod:`vsmpc.compiled`): the
first process after installation compiles it and the lean step (a new process running two steps
took 3.7 s with an empty cache against 0.8 s with it, imports included) and writes the machine
code to ``__pycache__``; later processes, sweep workers included, load it from there.
numba is a dependency of vsmpc; where it cannot be imported, building the backend raises ImportError.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.compiled import NUMBA_ERROR, jit

FloatArray = NDArray[np.float64]


def workspace_size(horizon: int) -> int:
    """Floats of the workspace :func:`dp_axis` needs at horizon N: six knot arrays and z."""
    cap = 6 * horizon + 8
    return 6 * cap + 4 + horizon


@jit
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


@jit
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


@jit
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


def solve_axis(
    h: float,
    f: FloatArray,
    w: float,
    box: tuple[FloatArray, FloatArray],
    others: tuple[FloatArray, FloatArray] | None,
    c0: float,
    d_lo: float,
    d_hi: float,
) -> FloatArray:
    """The optimum c_1 … c_N of one axis: stage terms (h/2) c² + f c + W pen(box) [+ W pen(others)],
    rate bounds d_lo ≤ c_n − c_{n−1} ≤ d_hi. Infinite bounds are dropped; ``others`` may be inverted."""
    if NUMBA_ERROR is not None:
        raise ImportError("the dp backend needs numba (pip install numba)") from NUMBA_ERROR
    if not h > 0 or not d_lo <= d_hi:
        raise ValueError("solve_axis needs h > 0 and d_lo <= d_hi")
    f = np.ascontiguousarray(f, dtype=np.float64)
    lo, hi = (np.ascontiguousarray(v, dtype=np.float64) for v in box)
    if others is None:
        olo, ohi, use = lo, hi, False
    else:
        olo, ohi = (np.ascontiguousarray(v, dtype=np.float64) for v in others)
        use = True
    c = np.empty(f.size)
    dp_axis(
        float(h),
        f,
        float(w),
        lo,
        hi,
        olo,
        ohi,
        use,
        float(c0),
        float(d_lo),
        float(d_hi),
        np.empty(workspace_size(f.size)),
        c,
    )
    return c
