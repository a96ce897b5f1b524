"""The heap form of the chain DP (``vsmpc.backends.chain.dp_axis``) against its former sorted-array
form (``tests/chain_reference.py``) and against an exact QP solved independently (Clarabel).

Random problems (hypothesis and fixed seeds) at N = 1, 2, 3, 5, 22, 60, 200 and 1600: selected boxes
of zero width, normal and with infinite bounds; the others' box also inverted (lo' > hi') and
identical to the selected one; boxes out of reach (their penalty active all along); d_lo = d_hi;
values on a coarse dyadic grid, so that box bounds, midpoints and the shifted breakpoints of the
programme coincide exactly (ties). Both forms give the same plan to 1e-9 m and the same objective
to 1e-12 of its scale Σ|terms| (measured over 10⁴ such problems: |Δc| ≤ 5e-13 m at h = 6 and
W ≤ 3e4; ≤ 5e-12 m at h = 0.1, W = 9e3, where both forms are that far from the same programme
computed in exact rational arithmetic; objectives within 1e-14 of their scale). Against Clarabel
the heap form's objective is never above the QP's, and the plans are as close as strong convexity
demands.
"""

from __future__ import annotations

from typing import Any

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import chain_reference
from vsmpc.backends import chain

PLAN_TOL = 1e-9
OBJ_REL = 1e-12


# ---------------------------------------------------------------------------- problems
def make_problem(
    rng: np.random.Generator,
    n: int,
    *,
    h: float = 6.0,
    w: float = 6e3,
    spread: float = 3.0,
    d_lo: float = -0.12,
    d_hi: float = 0.12,
    use_others: bool = True,
    grid: float | None = None,
    far: bool = False,
    same_boxes: bool = False,
) -> tuple[Any, ...]:
    """The arguments of ``dp_axis`` (without workspace and output): moving targets with boxes of
    every kind (zero width, normal, infinite bounds; the others' also inverted); ``grid``: every
    value rounded to that step (ties); ``far``: boxes out of reach; ``same_boxes``: the others'
    box is the selected one."""

    def snap(x: np.ndarray) -> np.ndarray:
        return x if grid is None else np.round(x / grid) * grid

    c0 = float(snap(np.array(rng.uniform(-spread, spread))))
    centre = c0 + np.cumsum(rng.normal(0.0, max(abs(d_lo), abs(d_hi), 0.05), n)) + rng.uniform(-spread, spread, n)
    if far:
        centre = centre + np.sign(rng.uniform(-1.0, 1.0)) * (n * max(abs(d_lo), abs(d_hi)) + 5.0 + spread)

    def boxes(inverted: bool) -> tuple[np.ndarray, np.ndarray]:
        kind = rng.integers(0, 6 if inverted else 5, n)
        width = np.where(kind == 0, 0.0, rng.uniform(0.0, 1.0, n))
        width = np.where(kind == 5, -rng.uniform(0.0, 1.0, n), width)
        mid = snap(centre + rng.normal(0.0, 0.3, n))
        lo, hi = snap(mid - width / 2), snap(mid + width / 2)
        lo = np.where(kind == 2, -np.inf, lo)  # lower bound dropped
        hi = np.where(kind == 3, np.inf, hi)  # upper bound dropped
        lo = np.where(kind == 4, -np.inf, lo)  # no box at all
        hi = np.where(kind == 4, np.inf, hi)
        return lo, hi

    lo, hi = boxes(False)
    olo, ohi = (lo.copy(), hi.copy()) if same_boxes else boxes(True)
    f = snap(-h * centre + rng.normal(0.0, 1.0, n))
    return (h, f, w, lo, hi, olo, ohi, use_others, c0, d_lo, d_hi)


def solve(module: Any, args: tuple[Any, ...], dirty: bool = True) -> np.ndarray:
    """``module.dp_axis`` on ``args``, its workspace filled with NaN first (nothing is read before written)."""
    n = args[1].size
    work = np.full(module.workspace_size(n), np.nan if dirty else 0.0)
    c = np.full(n, np.nan)
    module.dp_axis(*args, work, c)
    return c


def objective(c: np.ndarray, args: tuple[Any, ...]) -> tuple[float, float]:
    """(objective, its scale Σ|terms|) of plan ``c``: Σ (h/2) c² + f c + W pen(box) [+ W pen(others)]."""
    h, f, w, lo, hi, olo, ohi, use = args[:8]

    def pen(lo_: np.ndarray, hi_: np.ndarray) -> np.ndarray:
        inverted = lo_ > hi_
        with np.errstate(invalid="ignore"):
            p = np.where(inverted, np.maximum(lo_ - c, c - hi_), np.maximum(np.maximum(lo_ - c, c - hi_), 0.0))
        return np.where(inverted & ~(np.isfinite(lo_) & np.isfinite(hi_)), 0.0, p)

    terms = [0.5 * h * c * c, f * c, w * pen(lo, hi)]
    if use:
        terms.append(w * pen(olo, ohi))
    total = float(sum(t.sum() for t in terms))
    scale = float(sum(np.abs(t).sum() for t in terms))
    return total, scale


def check_against_reference(args: tuple[Any, ...]) -> float:
    """Heap and sorted forms agree (plan, rate bounds, objective); the largest |Δc|."""
    ours, ref = solve(chain, args), solve(chain_reference, args)
    assert np.all(np.isfinite(ours))
    steps = np.diff(ours, prepend=args[8])
    assert np.all(steps >= args[9] - 1e-12) and np.all(steps <= args[10] + 1e-12)
    diff = float(np.max(np.abs(ours - ref)))
    assert diff <= PLAN_TOL
    (j_ours, scale), (j_ref, _) = objective(ours, args), objective(ref, args)
    assert abs(j_ours - j_ref) <= OBJ_REL * max(scale, 1.0)
    return diff


# ---------------------------------------------------------------------------- heap vs reference
@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.sampled_from([1, 2, 3, 5, 22, 22, 60, 200]),
    seed=st.integers(0, 2**32 - 1),
    h=st.sampled_from([6.0, 0.1, 1.0, 22.0]) | st.floats(0.1, 50.0),
    log_w=st.floats(-1.0, 4.5),
    spread=st.floats(0.0, 10.0),
    d_lo=st.floats(-1.0, 0.5),
    d_width=st.sampled_from([0.0, 0.25]) | st.floats(0.0, 1.0),
    use_others=st.booleans(),
    grid=st.sampled_from([None, None, 0.25, 0.5]),
    far=st.booleans(),
    same_boxes=st.booleans(),
)
@example(
    n=1,
    seed=0,
    h=6.0,
    log_w=3.8,
    spread=3.0,
    d_lo=-0.12,
    d_width=0.24,
    use_others=True,
    grid=None,
    far=False,
    same_boxes=False,
)
@example(
    n=2,
    seed=1,
    h=6.0,
    log_w=3.8,
    spread=3.0,
    d_lo=-0.25,
    d_width=0.0,
    use_others=True,
    grid=0.25,
    far=False,
    same_boxes=True,
)
@example(
    n=200,
    seed=2,
    h=6.0,
    log_w=4.5,
    spread=1.0,
    d_lo=-0.25,
    d_width=0.5,
    use_others=True,
    grid=0.25,
    far=False,
    same_boxes=False,
)
@example(
    n=60,
    seed=3,
    h=6.0,
    log_w=3.8,
    spread=3.0,
    d_lo=-0.12,
    d_width=0.24,
    use_others=False,
    grid=None,
    far=True,
    same_boxes=False,
)
def test_heap_matches_sorted_form(n, seed, h, log_w, spread, d_lo, d_width, use_others, grid, far, same_boxes):
    if grid is not None:  # rates on the grid too: shifted breakpoints land on box bounds
        d_lo, d_width = round(d_lo / grid) * grid, round(d_width / grid) * grid
    args = make_problem(
        np.random.default_rng(seed),
        n,
        h=h,
        w=10.0**log_w,
        spread=spread,
        d_lo=d_lo,
        d_hi=d_lo + d_width,
        use_others=use_others,
        grid=grid,
        far=far,
        same_boxes=same_boxes,
    )
    check_against_reference(args)


@pytest.mark.parametrize("n", [1, 2, 22, 200, 1600])
@pytest.mark.parametrize(
    "case",
    ["realistic", "inverted others", "ties", "equal rates", "out of reach", "no others", "identical boxes"],
)
def test_heap_matches_sorted_form_at_every_horizon(n, case):
    """Fixed seeds at the horizons that matter, N = 1600 included (3 problems each)."""
    kw: dict[str, Any] = {
        "realistic": {},
        "inverted others": {"spread": 1.0},
        "ties": {"grid": 0.125, "d_lo": -0.125, "d_hi": 0.25},
        "equal rates": {"d_lo": 0.04, "d_hi": 0.04},
        "out of reach": {"far": True},
        "no others": {"use_others": False},
        "identical boxes": {"same_boxes": True, "grid": 0.25, "d_lo": -0.25, "d_hi": 0.25},
    }[case]
    rng = np.random.default_rng(n)
    for _ in range(3):
        check_against_reference(make_problem(rng, n, **kw))


def test_tied_breakpoints_at_the_crossing():
    """Hand-made ties: a box bound where the split of the next stage lands (the crossing at a
    jump, N = 2), lo == hi repeated on both boxes, an inverted box whose midpoint is a bound."""
    cases = [
        (
            6.0,
            np.array([14.4, -31.8]),
            447.0,
            np.array([3.2, -3.35]),
            np.array([np.inf, -2.9]),
            np.zeros(2),
            np.zeros(2),
            False,
            1.48,
            -0.9,
            -0.25,
        ),
        (
            6.0,
            np.array([0.0, 0.0, 0.0]),
            100.0,
            np.array([1.0, 1.0, 1.0]),
            np.array([1.0, 1.0, 1.0]),
            np.array([1.0, 1.0, 1.0]),
            np.array([1.0, 1.0, 1.0]),
            True,
            0.0,
            -0.5,
            0.5,
        ),
        (
            6.0,
            np.array([-6.0, 6.0, -6.0, 6.0]),
            50.0,
            np.array([0.5, 0.0, 0.5, 0.0]),
            np.array([0.5, 1.0, 0.5, 1.0]),
            np.array([1.0, 0.75, 1.0, 0.75]),
            np.array([0.0, 0.25, 0.0, 0.25]),
            True,
            0.0,
            -0.25,
            0.25,
        ),
    ]
    for args in cases:
        check_against_reference(args)


# ---------------------------------------------------------------------------- properties of the solver
def test_workspace_is_reusable_and_may_be_larger():
    """No state between calls: a dirty or oversized workspace gives the same plan, bit for bit."""
    rng = np.random.default_rng(5)
    args = make_problem(rng, 200)
    first = solve(chain, args, dirty=False)
    work = np.full(chain.workspace_size(1600), np.nan)
    for _ in range(2):
        c = np.empty(200)
        chain.dp_axis(*args, work, c)
        assert np.array_equal(c, first)
    for other in (make_problem(rng, 1600), make_problem(rng, 7)):  # other problems in between
        chain.dp_axis(*other, work, np.empty(other[1].size))
        c = np.empty(200)
        chain.dp_axis(*args, work, c)
        assert np.array_equal(c, first)


# ---------------------------------------------------------------------------- exact QP
def clarabel_plan(args: tuple[Any, ...]) -> np.ndarray:
    """The axis problem as a QP with one slack per stage and box (s ≥ lo − c, s ≥ c − hi, s ≥ 0,
    cost W s), solved by Clarabel to 1e-11; rate bounds as linear inequalities."""
    h, f, w, lo, hi, olo, ohi, use, c0, d_lo, d_hi = args
    n = f.size
    box_list = [(lo, hi)] + ([(olo, ohi)] if use else [])
    m = len(box_list)
    eye = sp.identity(n, format="csr")
    diff = sp.eye(n, format="csr") - sp.eye(n, k=-1, format="csr")
    none = sp.csr_matrix((n, n * m))
    rows, rhs = [sp.hstack([diff, none]), sp.hstack([-diff, none])], [np.full(n, d_hi), np.full(n, -d_lo)]
    rhs[0][0] += c0
    rhs[1][0] -= c0
    for j, (b_lo, b_hi) in enumerate(box_list):
        pick = [sp.csr_matrix((n, n))] * m
        pick[j] = -eye
        minus_s = sp.hstack(pick)
        keep_lo, keep_hi = np.isfinite(b_lo), np.isfinite(b_hi)  # inverted boxes here are finite
        rows += [
            sp.hstack([-eye, minus_s])[np.flatnonzero(keep_lo)],
            sp.hstack([eye, minus_s])[np.flatnonzero(keep_hi)],
        ]
        rhs += [-b_lo[keep_lo], b_hi[keep_hi]]
        rows.append(sp.hstack([sp.csr_matrix((n, n)), minus_s]))
        rhs.append(np.zeros(n))
    a_mat = sp.csc_matrix(sp.vstack(rows))
    p_mat = sp.csc_matrix(sp.block_diag([h * eye, sp.csr_matrix((n * m, n * m))]))
    q = np.concatenate([f, np.full(n * m, w)])
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    opts.tol_gap_abs = opts.tol_gap_rel = opts.tol_feas = 1e-11
    opts.max_iter = 400
    res = clarabel.DefaultSolver(
        p_mat, q, a_mat, np.concatenate(rhs), [clarabel.NonnegativeConeT(a_mat.shape[0])], opts
    ).solve()
    assert str(res.status) in ("Solved", "AlmostSolved")
    out, prev = np.empty(n), c0  # made to satisfy the rate bounds exactly (interior-point slack ~1e-12)
    for i, x in enumerate(np.asarray(res.x[:n])):
        prev = out[i] = min(max(x, prev + d_lo), prev + d_hi)
    return out


@pytest.mark.parametrize(
    ("n", "kw"),
    [
        (1, {}),
        (2, {"spread": 1.0}),
        (22, {}),
        (22, {"spread": 1.0, "w": 50.0}),
        (22, {"far": True}),
        (60, {"grid": 0.25, "d_lo": -0.25, "d_hi": 0.25, "same_boxes": True}),
        (60, {"d_lo": 0.04, "d_hi": 0.04}),
        (200, {"w": 100.0}),
    ],
)
def test_heap_is_the_exact_qp_optimum(n, kw):
    """Against Clarabel: the objective is never above the QP's (measured: below it by up to 5e-12 of
    its scale), and the plans are as close as strong convexity demands: J(y) − J(c*) ≥ (h/2)|y − c*|²
    for the optimum c* and any feasible y, so |c_qp − c|² ≤ 2 (J(c_qp) − J(c)) / h (measured
    |Δc| ≤ 1e-6 m where the optimum is flat, on a grid of ties; ~1e-9 m elsewhere)."""
    rng = np.random.default_rng(100 + n)
    h = kw.get("h", 6.0)
    for _ in range(3):
        args = make_problem(rng, n, **kw)
        ours, qp = solve(chain, args), clarabel_plan(args)
        (j_ours, scale), (j_qp, _) = objective(ours, args), objective(qp, args)
        rounding = 1e-12 * max(scale, 1.0)
        assert j_ours <= j_qp + rounding
        assert float(np.sum((ours - qp) ** 2)) <= 2.0 * (j_qp - j_ours + rounding) / h
        assert np.max(np.abs(ours - qp)) <= 1e-5
