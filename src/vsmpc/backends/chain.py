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
and piecewise affine with jumps. It is stored as a "slope trick" with quadratic pieces: each
breakpoint holds a *local delta*, (x, Δa, e) adding Δa (c − x) + e to the derivative for c > x;
the breakpoints left of a current *middle piece* form the left side, those right of it the right
side, and the middle piece's derivative α c + β is kept explicitly. Per stage:

- adding g_n: h c + f_n on every piece is α += h, β += f_n; each finite box bound is a breakpoint
  with a jump (W at lo and at hi, −W on the pieces left of lo; an inverted box lo > hi, whose
  penalty is W·abs(c − (lo + hi)/2) + const, a jump of 2W at the midpoint); infinite bounds are dropped;
- z_n, the zero crossing: the side tops are moved across one at a time while the middle piece is
  positive at the left top (or negative at the right top); then z_n = −β/α, clamped to the tops
  (a crossing at a jump);
- V_n': the left side shifted by −τu⁺, the right side by −τu⁻, a flat zero piece in between. A
  side's positions are stored as keys against a lazy offset (x = off_l − key on the left, key +
  off_r on the right), so a shift moves the offset only; the flat piece becomes the middle piece
  (α = β = 0) and its ends, z_n − τu⁺ and z_n − τu⁻, two new breakpoints with the deltas
  (−α, −Q_n'(z_n)) and (α, Q_n'(z_n)).

When the crossing is at a jump, the breakpoint of the split that lands on it is merged with the
breakpoint that made the jump (held back during the search), so every stored jump e is ≥ 0 up to
rounding and breakpoints at the same position may be moved in any order (ties: lo = hi, repeated
boxes, bounds on shifted breakpoints). Breakpoints outside the reachable set are not dropped (none
of the former pruning is kept): they stay in their side, never visited unless the crossing goes
there. Forward pass: c_n = clip(z_n, c_{n−1} + τu⁻, c_{n−1} + τu⁺). No tolerance, no iterations,
no cap: the answer is the exact optimum up to rounding (the tests hold it to DAQP's plan within
1e-9 m, and to the former sorted-array form, ``tests/chain_reference.py``, within 5e-13 m at h = 6).

Data structure and complexity. Each side is a sorted stack plus a binary min-heap of records
(key, Δa, e) in the workspace, its top the smaller key of the two tops. A breakpoint whose key is at
most the stack's top key, a new extreme, goes on the stack in O(1): the split's two breakpoints
and every moved one are such; box bounds inside a side go on the heap in O(log N). A stage adds
at most 6 breakpoints (≤ 6N stored, O(N) memory) and costs O(log N) plus one O(1)–O(log N) move per
breakpoint the crossing passes: O((N + P) log N) per axis for P passes in all. On the paper's
problems P ≈ 1.5 N at N = 200 … 1600, so O(N log N); P grows only when the unconstrained optimum
jumps far beyond the rate bounds between stages (f alternating by ±1e7 with h = 6 gives P ≈ N²/2,
still 4x faster than the sorted form, O(N²), whose stage scans every breakpoint of the reachable set).
Its times against the sorted form's, and how they grow in N: ``benchmarks/bench_chain.py`` and
docs/results/performance.md (section "The chain DP in heap form").

Compilation. The solver is compiled by numba through :func:`vsmpc.compiled.bare_jit` (it allocates nothing, so it
runs without numba's reference counts, which its helpers' array arguments made most of its time), its machine code
kept in vsmpc's kernel cache (:mod:`vsmpc.kernel_cache`: stamped by source content, shipped in the
wheel): a process that finds no entry compiles it (about 2 s for this module), later ones load it
(0.35 s to the first solve, imports included). numba is a dependency of vsmpc; where it cannot be
imported, building the backend raises ImportError.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vsmpc.compiled import NUMBA_ERROR, bare_jit

FloatArray = NDArray[np.float64]


def workspace_size(horizon: int) -> int:
    """Floats of the workspace :func:`dp_axis` needs at horizon N: per side a stack and a heap of
    up to 6N + 8 breakpoints (3 floats each), and z."""
    cap = 6 * horizon + 8
    return 12 * cap + horizon


@bare_jit
def _push(hp: FloatArray, size: int, key: float, da: float, e: float) -> int:
    """Push the breakpoint (key, Δa, e) on the min-heap ``hp`` (records of 3 floats): the new size."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if hp[3 * p] <= key:
            break
        hp[3 * i] = hp[3 * p]
        hp[3 * i + 1] = hp[3 * p + 1]
        hp[3 * i + 2] = hp[3 * p + 2]
        i = p
    hp[3 * i] = key
    hp[3 * i + 1] = da
    hp[3 * i + 2] = e
    return size + 1


@bare_jit
def _pop(hp: FloatArray, size: int) -> int:
    """Remove the top of the min-heap ``hp`` (read it first): the new size."""
    size -= 1
    key, da, e = hp[3 * size], hp[3 * size + 1], hp[3 * size + 2]
    i = 0
    while True:
        m = 2 * i + 1
        if m >= size:
            break
        if m + 1 < size and hp[3 * m + 3] < hp[3 * m]:
            m += 1
        if hp[3 * m] >= key:
            break
        hp[3 * i] = hp[3 * m]
        hp[3 * i + 1] = hp[3 * m + 1]
        hp[3 * i + 2] = hp[3 * m + 2]
        i = m
    hp[3 * i] = key
    hp[3 * i + 1] = da
    hp[3 * i + 2] = e
    return size


@bare_jit
def _add(st: FloatArray, ns: int, hp: FloatArray, nh: int, key: float, da: float, e: float) -> tuple[int, int]:
    """Add a breakpoint to one side (a stack sorted with its smallest key on top, and a min-heap):
    on the stack when its key is at most the stack's top key (O(1)), else on the heap. (ns, nh)."""
    if ns == 0 or key <= st[3 * ns - 3]:
        st[3 * ns] = key
        st[3 * ns + 1] = da
        st[3 * ns + 2] = e
        return ns + 1, nh
    return ns, _push(hp, nh, key, da, e)


@bare_jit
def _top(st: FloatArray, ns: int, hp: FloatArray, nh: int) -> tuple[int, float, float, float]:
    """The breakpoint of smallest key on one side: (where: 1 the stack, 0 the heap, −1 none; key, Δa, e)."""
    if ns > 0 and (nh == 0 or st[3 * ns - 3] <= hp[0]):
        return 1, st[3 * ns - 3], st[3 * ns - 2], st[3 * ns - 1]
    if nh > 0:
        return 0, hp[0], hp[1], hp[2]
    return -1, np.inf, 0.0, 0.0


@bare_jit
def _add_jump(
    sl: FloatArray,
    nsl: int,
    hl: FloatArray,
    nhl: int,
    sr: FloatArray,
    nsr: int,
    hr: FloatArray,
    nhr: int,
    off_l: float,
    off_r: float,
    x: float,
    e: float,
) -> tuple[int, int, int, int, float]:
    """Add a breakpoint at ``x`` with a jump ``e`` (no change of slope): (nsl, nhl, nsr, nhr, what
    the middle piece's constant term takes: ``e`` when it went on the left side, else 0).

    It goes on the right side when it is at or right of the right top, else on the left side."""
    where, key, _, _ = _top(sr, nsr, hr, nhr)
    if where >= 0 and x >= key + off_r:
        nsr, nhr = _add(sr, nsr, hr, nhr, x - off_r, 0.0, e)
        return nsl, nhl, nsr, nhr, 0.0
    nsl, nhl = _add(sl, nsl, hl, nhl, off_l - x, 0.0, e)
    return nsl, nhl, nsr, nhr, e


@bare_jit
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
    cap = 3 * (6 * n + 8)
    # left side: breakpoints left of the middle piece, key off_l − x (smallest key: rightmost);
    # right side: those right of it, key x − off_r (smallest key: leftmost)
    sl, hl = work[0:cap], work[cap : 2 * cap]
    sr, hr = work[2 * cap : 3 * cap], work[3 * cap : 4 * cap]
    z = work[4 * cap : 4 * cap + n]
    nsl, nhl, nsr, nhr = 0, 0, 0, 0
    off_l, off_r = 0.0, 0.0
    alpha, beta = 0.0, 0.0  # the middle piece of Q' (between the two sides' tops): α c + β
    for t in range(n - 1, -1, -1):
        # Q_t' = g_t' + V_{t+1}': h c + f_t on every piece, then the boxes' breakpoints
        alpha += h
        beta += f[t]
        for box in range(2):
            if box == 0:
                lo, hi = sel_lo[t], sel_hi[t]
            elif use_others:
                lo, hi = oth_lo[t], oth_hi[t]
            else:
                break
            # the box's change of β summed first (a multiple of W, exact), then added once
            if lo > hi:  # inverted box: W |c − mid| + const, −W left of mid, a jump of 2W at it
                if np.isfinite(lo) and np.isfinite(hi):
                    nsl, nhl, nsr, nhr, g = _add_jump(
                        sl, nsl, hl, nhl, sr, nsr, hr, nhr, off_l, off_r, 0.5 * (lo + hi), 2.0 * w
                    )
                    beta += g - w
            else:  # −W left of lo, a jump of W at lo and one at hi
                db = 0.0
                if np.isfinite(lo):
                    nsl, nhl, nsr, nhr, g = _add_jump(sl, nsl, hl, nhl, sr, nsr, hr, nhr, off_l, off_r, lo, w)
                    db += g - w
                if np.isfinite(hi):
                    nsl, nhl, nsr, nhr, g = _add_jump(sl, nsl, hl, nhl, sr, nsr, hr, nhr, off_l, off_r, hi, w)
                    db += g
                beta += db
        # zero crossing of the increasing Q_t': move breakpoints across, one at a time, until the
        # middle piece holds it (its value at the left top ≤ 0, at the right top ≥ 0). The last
        # one moved is held back ("pending", on side −1: right of the middle piece, +1: left):
        # when the crossing is at its jump, the new breakpoint of the split merges with it.
        side = 0
        px, pda, pe = 0.0, 0.0, 0.0
        while True:
            where, key, da, e = _top(sl, nsl, hl, nhl)
            if where < 0:
                break
            x = off_l - key
            if alpha * x + beta <= 0.0:
                break
            if side != 0:
                nsr, nhr = _add(sr, nsr, hr, nhr, px - off_r, pda, pe)
            if where == 1:
                nsl -= 1
            else:
                nhl = _pop(hl, nhl)
            px, pda, pe = x, da, e
            alpha -= pda
            beta -= pe - pda * px
            side = -1
        if side == 0:
            while True:
                where, key, da, e = _top(sr, nsr, hr, nhr)
                if where < 0:
                    break
                x = key + off_r
                if alpha * x + beta >= 0.0:
                    break
                if side != 0:
                    nsl, nhl = _add(sl, nsl, hl, nhl, off_l - px, pda, pe)
                if where == 1:
                    nsr -= 1
                else:
                    nhr = _pop(hr, nhr)
                px, pda, pe = x, da, e
                alpha += pda
                beta += pe - pda * px
                side = 1
        where, key, _, _ = _top(sl, nsl, hl, nhl)
        lt = off_l - key if where >= 0 else -np.inf
        where, key, _, _ = _top(sr, nsr, hr, nhr)
        rt = key + off_r if where >= 0 else np.inf
        if side < 0:
            rt = px
        elif side > 0:
            lt = px
        # α ≥ h > 0 on every piece of positive width; at a jump the root of the middle piece lies
        # beyond one of its ends, and the crossing is that end. Where breakpoints coincide the middle
        # piece may have no width (lt = rt) and any slope: the crossing is that point.
        if alpha > 0.0:
            zt = -beta / alpha
            if not zt >= lt:
                zt = lt
            if not zt <= rt:
                zt = rt
        else:
            zt = lt if lt > -np.inf else rt
        z[t] = zt
        if t == 0:
            break
        # V_t': left part shifted by −d_hi, right part by −d_lo, a flat 0 in between: the flat
        # piece becomes the middle piece, its ends z − d_hi and z − d_lo two new breakpoints with
        # the deltas (−α, −Q'(z)) and (α, Q'(z)) (keys set before the offsets move, so that a
        # breakpoint at z keeps its exact key). Both are their side's top: on its stack, O(1).
        qz = alpha * zt + beta
        if side > 0 and zt == px:  # crossing at the pending breakpoint's jump: merge with it
            nsl, nhl = _add(sl, nsl, hl, nhl, off_l - px, pda - alpha, pe - qz)
        else:
            if side > 0:
                nsl, nhl = _add(sl, nsl, hl, nhl, off_l - px, pda, pe)
            nsl, nhl = _add(sl, nsl, hl, nhl, off_l - zt, -alpha, -qz)
        if side < 0 and zt == px:
            nsr, nhr = _add(sr, nsr, hr, nhr, px - off_r, pda + alpha, pe + qz)
        else:
            if side < 0:
                nsr, nhr = _add(sr, nsr, hr, nhr, px - off_r, pda, pe)
            nsr, nhr = _add(sr, nsr, hr, nhr, zt - off_r, alpha, qz)
        off_l -= d_hi
        off_r -= d_lo
        alpha, beta = 0.0, 0.0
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
