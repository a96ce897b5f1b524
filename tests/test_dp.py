"""The dynamic-programme backend (``dp``): same plans as the exact QP, never worse than a reference.

On recorded states of real closed loops the dp plan is DAQP's (|Δc| ≤ 1e-9 m, same objective
and violation), and where the non-selected boxes cut the plan (δ⁺ = 0.1 m) its objective is
never above DAQP's; on random per-axis problems (hypothesis, and a brute-force grid for N ≤ 2)
its objective never exceeds Clarabel's on a slack formulation and its plan keeps the rate
bounds; in closed loop it drives the camera exactly as the qp backend does.
"""

from __future__ import annotations

import dataclasses

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import example, given, settings
from hypothesis import strategies as st

import vsmpc
from helpers import FaultyBackend, paper_copies, recorded_states
from vsmpc.backends.chain import solve_axis
from vsmpc.backends.dp import DPBackend
from vsmpc.backends.qp import QPBackend
from vsmpc.controllers import MPCController
from vsmpc.errors import InputError
from vsmpc.problem import MPCProblem
from vsmpc.results import metrics, solver_warning
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.scenario_file import load
from vsmpc.solution import Status


# ---------------------------------------------------------------------------- recorded states
def _narrow() -> Scenario:
    """The paper's scenario with δ⁺ = 0.1 m: the non-selected boxes cut the plans (and conflict)."""
    s = paper_scenario()
    return s.with_(tolerance=dataclasses.replace(s.tolerance, delta_plus=0.1))


@pytest.mark.parametrize(("horizon", "robots"), [(1, 2), (5, 2), (22, 2), (50, 2), (22, 10)])
def test_dp_matches_qp_on_recorded_states(horizon, robots):
    s = paper_copies(robots) if robots != 2 else None
    problem, data = recorded_states(horizon, steps=120, scenario=s)
    dp, qp = DPBackend(problem), QPBackend(problem)
    assert dp.name == "dp" and dp.exact
    for d in data:
        a, b = dp.solve(d), qp.solve(d)
        assert a.backend == "dp" and a.status == b.status and a.iterations == 0
        assert np.all(a.u >= problem.u_min) and np.all(a.u <= problem.u_max)
        ca = problem.camera_positions(d.camera_model, a.u)
        cb = problem.camera_positions(d.camera_model, b.u)
        assert np.max(np.abs(ca - cb)) <= 1e-9
        assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-12)
        assert a.violation == pytest.approx(b.violation, rel=1e-9, abs=1e-9)
        res = a.residuals(problem, d)
        assert res.objective == pytest.approx(a.objective, rel=1e-9)


@pytest.mark.parametrize("horizon", [22, 50])
def test_dp_never_worse_than_qp_when_other_boxes_cut(horizon):
    """δ⁺ = 0.1 m: the non-selected boxes cut the relaxed plans and conflict (lo' > hi'), so the
    qp backend solves its second QP. There the optimum is so flat (W-sized kinks against h = 6)
    that plans within 1e-6 m have the same objective to rounding; DAQP stops up to 3e-7 m away
    (and at most 5e-9 above the dp objective). The dp objective is never above DAQP's."""
    problem, data = recorded_states(horizon, steps=120, scenario=_narrow())
    dp, qp = DPBackend(problem), QPBackend(problem)
    cut = 0
    for d in data:
        ca = problem.camera_positions(d.camera_model, dp.solve(d).u)
        cb = problem.camera_positions(d.camera_model, qp.solve(d).u)
        assert np.max(np.abs(ca - cb)) <= 1e-6
        for axis in (0, 1):
            sel = (d.lower[d.selected][:, axis], d.upper[d.selected][:, axis])
            oth = (d.others_lower[:, axis], d.others_upper[:, axis]) if d.others_active[axis] else ()
            cut += bool(oth) and bool(np.any(cb[:, axis] < oth[0] - 1e-9) or np.any(cb[:, axis] > oth[1] + 1e-9))
            args = (problem.hessian, d.linear[:, axis], problem.weight, *sel, *oth)
            ours, theirs = float(axis_objective(ca[:, axis], *args)), float(axis_objective(cb[:, axis], *args))
            assert ours <= theirs + 1e-12 * abs(theirs) + 1e-9
    assert cut > 0


def test_dp_backend_is_stateless_and_repeatable():
    problem, data = recorded_states(22, steps=30)
    dp = DPBackend(problem)
    first = [dp.solve(d).u for d in data]
    dp.reset()
    again = [dp.solve(d).u for d in data[::-1]][::-1]
    assert all(np.array_equal(x, y) for x, y in zip(first, again, strict=True))


# ---------------------------------------------------------------------------- random problems
def axis_objective(c, h, f, w, lo, hi, olo=None, ohi=None):
    """Σ (h/2) c² + f c + W max(lo − c, c − hi, 0) [+ the same for the others' box]."""
    c = np.asarray(c)

    def pen(lo_, hi_):
        return np.maximum(np.maximum(lo_ - c, c - hi_), 0.0).sum(axis=-1)

    total = 0.5 * h * (c * c).sum(axis=-1) + c @ f + w * pen(lo, hi)
    if olo is not None:
        total = total + w * pen(olo, ohi)
    return total


def clarabel_axis(h, f, w, boxes, c0, d_lo, d_hi):
    """Reference: the axis problem with one slack vector per box, solved by Clarabel."""
    n, m = f.size, len(boxes)
    eye = sp.identity(n, format="csr")
    diff = sp.eye(n, format="csr") - sp.eye(n, k=-1, format="csr")
    zero = sp.csr_matrix((n, n * m))
    rows = [sp.hstack([diff, zero]), sp.hstack([-diff, zero])]
    rhs = [np.full(n, d_hi), np.full(n, -d_lo)]
    rhs[0][0] += c0
    rhs[1][0] -= c0
    for j, (lo, hi) in enumerate(boxes):
        sel = [sp.csr_matrix((n, n))] * m
        sel[j] = eye
        minus_s = sp.hstack([-x for x in sel])
        fin = np.isfinite(lo)
        rows.append(sp.hstack([-eye, minus_s])[np.flatnonzero(fin)])  # lo − c ≤ s
        rhs.append(-lo[fin])
        fin = np.isfinite(hi)
        rows.append(sp.hstack([eye, minus_s])[np.flatnonzero(fin)])  # c − hi ≤ s
        rhs.append(hi[fin])
        rows.append(sp.hstack([sp.csr_matrix((n, n)), minus_s]))  # s ≥ 0
        rhs.append(np.zeros(n))
    a_mat = sp.csc_matrix(sp.vstack(rows))
    p_mat = sp.csc_matrix(sp.block_diag([h * eye, sp.csr_matrix((n * m, n * m))]))
    q = np.concatenate([f, np.full(n * m, w)])
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    opts.tol_gap_abs = opts.tol_gap_rel = opts.tol_feas = 1e-11
    opts.max_iter = 400
    result = clarabel.DefaultSolver(
        p_mat, q, a_mat, np.concatenate(rhs), [clarabel.NonnegativeConeT(a_mat.shape[0])], opts
    ).solve()
    assert str(result.status) in ("Solved", "AlmostSolved")
    return np.asarray(result.x[:n])


def _boxes(rng, n, spread, others):
    """Random box bounds: zero-width, normal, inverted (others only), with some infinite bounds."""
    centre = rng.uniform(-spread, spread, n)
    kind = rng.integers(0, 4 if others else 3, n)
    width = np.where(kind == 0, 0.0, rng.uniform(0.0, 3.0, n))
    width = np.where(kind == 3, -rng.uniform(0.0, 3.0, n), width)  # inverted: lo > hi
    lo, hi = centre - width / 2, centre + width / 2
    infinite = (kind == 2) & (rng.random(n) < 0.5)
    lo = np.where(infinite & (rng.random(n) < 0.5), -np.inf, lo)
    hi = np.where(infinite & np.isfinite(lo), np.inf, hi)
    return lo, hi


@settings(max_examples=500, deadline=None)
@given(
    n=st.one_of(st.integers(1, 40), st.integers(1, 40), st.integers(1, 300)),
    seed=st.integers(0, 2**32 - 1),
    h=st.floats(0.1, 50.0),
    log_w=st.floats(-1.0, 5.0),
    spread=st.floats(0.0, 20.0),
    d_lo=st.floats(-2.0, 1.0),
    d_width=st.floats(1e-4, 3.0),
    others=st.booleans(),
)
@example(n=300, seed=1, h=6.0, log_w=4.5, spread=10.0, d_lo=-0.08, d_width=0.16, others=True)
@example(n=300, seed=2, h=0.1, log_w=-1.0, spread=20.0, d_lo=-2.0, d_width=1e-4, others=False)
@example(n=46, seed=0, h=1.0, log_w=1.0, spread=0.0, d_lo=5.960464477539063e-08, d_width=1.0, others=False)
def test_dp_never_worse_than_reference(n, seed, h, log_w, spread, d_lo, d_width, others):
    rng = np.random.default_rng(seed)
    w = 10.0**log_w
    d_hi = d_lo + d_width
    f = -h * rng.uniform(-spread, spread, n) + rng.normal(0.0, 1.0, n)
    c0 = float(rng.uniform(-spread, spread))
    box = _boxes(rng, n, spread, others=False)
    oth = _boxes(rng, n, spread, others=True) if others else None
    c = solve_axis(h, f, w, box, oth, c0, d_lo, d_hi)
    assert c.shape == (n,) and np.all(np.isfinite(c))
    steps = np.diff(c, prepend=c0)
    assert np.all(steps >= d_lo - 1e-12) and np.all(steps <= d_hi + 1e-12)  # (16), exactly
    extra = () if oth is None else oth
    ours = float(axis_objective(c, h, f, w, *box, *extra))
    ref_c = _feasible(clarabel_axis(h, f, w, [box] if oth is None else [box, oth], c0, d_lo, d_hi), c0, d_lo, d_hi)
    ref = float(axis_objective(ref_c, h, f, w, *box, *extra))
    # measured over 500 examples: at most 4e-11 relative above Clarabel (which is sometimes worse)
    assert ours <= ref + 1e-9 * max(1.0, abs(ref)) + 1e-9


def _feasible(c, c0, d_lo, d_hi):
    """An interior-point plan made to satisfy the rate bounds exactly (it may break them by its
    tolerance, ~1e-12 a step, and so beat the exact optimum by ~1e-9 through the boxes): each
    position clipped to the rates from the previous one. The exact optimum is below any feasible plan."""
    out, prev = np.empty_like(c), c0
    for i, x in enumerate(c):
        prev = out[i] = min(max(x, prev + d_lo), prev + d_hi)
    return out


def test_dp_small_problems_match_brute_force():
    """N ≤ 2 on a grid: the dp optimum is below every grid point's objective (up to rounding)."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(1, 3))
        h, w = float(rng.uniform(0.5, 5.0)), float(rng.uniform(0.5, 20.0))
        f = rng.normal(0.0, 5.0, n)
        box, oth = _boxes(rng, n, 3.0, False), _boxes(rng, n, 3.0, True)
        d_lo, d_hi, c0 = -0.5, 0.7, 0.0
        c = solve_axis(h, f, w, box, oth, c0, d_lo, d_hi)
        ours = axis_objective(c, h, f, w, *box, *oth)
        grid = np.linspace(d_lo, d_hi, 241)
        plans = grid[:, None] if n == 1 else np.stack(np.meshgrid(grid, grid, indexing="ij"), -1).reshape(-1, 2)
        best = float(axis_objective(np.cumsum(plans, axis=1) + c0, h, f, w, *box, *oth).min())
        assert float(ours) <= best + 1e-9


# ---------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("horizon", [1, 22])
@pytest.mark.parametrize("seed", range(10))
def test_dp_closed_loop_matches_qp(horizon, seed):
    """The default (dp, lean step) and the qp backend fly the same closed loop: same selections,
    |Δu| ≤ 1e-9 m/s on every step (measured: ≤ 3e-12)."""
    s = vsmpc.paper_scenario()
    log = vsmpc.simulate(s, horizon=horizon, seed=seed)
    ref = vsmpc.simulate(s, horizon=horizon, seed=seed, solver="qp")
    assert log.solver == "dp" and ref.solver == "qp"
    assert np.array_equal(log["selected"], ref["selected"])
    assert np.max(np.abs(log["u_camera"] - ref["u_camera"])) <= 1e-9
    assert not np.any(log["solver_status"] & (Status.FAILED | Status.RETRIED))


@pytest.mark.parametrize("scenario", ["narrow", "ten-robots", "crowd"])
def test_lean_step_is_solve_of_update(scenario):
    """The fused compiled step equals update + solve on recorded states where the non-selected
    boxes cut the plans (narrow δ⁺), with ten robots, and on the crowd scenario."""
    s = {"narrow": _narrow, "ten-robots": lambda: paper_copies(10), "crowd": lambda: load("crowd")}[scenario]()
    problem, data = recorded_states(22, steps=120, scenario=s)
    dp = DPBackend(problem)
    assert any(d.others_active.any() for d in data) or scenario != "narrow"
    for d in data:
        ref = dp.solve(d)
        lean = dp.solve_step(d.camera_model, d.robots_pred, d.selected)
        assert np.max(np.abs(lean.u - ref.u)) <= 1e-12 and lean.status == ref.status
        assert lean.objective == pytest.approx(ref.objective, rel=1e-12)
        assert lean.violation == pytest.approx(ref.violation, abs=1e-12)


def test_a_failed_step_is_retried_on_the_second_exact_backend():
    """Faults injected into the primary backend: every step is solved again by qp on the same data
    (RETRIED, never FALLBACK), and the run is the fault-free run's."""
    s = vsmpc.paper_scenario()
    ctrl = MPCController(s, 22, retry="qp")
    ctrl.backend = FaultyBackend(DPBackend(ctrl.problem), lambda c: ("raise", "nan", "failed", None)[c % 4])
    log = vsmpc.simulate(s, steps=120, controller=ctrl)
    ref = vsmpc.simulate(s, steps=120)
    status = log["solver_status"]
    assert np.count_nonzero(status & Status.RETRIED) == 90  # calls 1–3 of every 4
    assert not np.any(status & (Status.FAILED | Status.FALLBACK))
    assert np.array_equal(log["selected"], ref["selected"])
    assert np.max(np.abs(log["u_camera"] - ref["u_camera"])) <= 1e-9
    assert MPCController(s, 22).retry_solver == "qp" and MPCController(s, 22, "qp").retry_solver == "dp"
    assert MPCController(s, 5, "cobyla").retry_solver is None
    m = metrics(log)  # the run says which solver solved the steps, and that the chosen one kept failing
    assert log.solver == "faulty" and m["steps_solved_by"] == {"faulty": 30, "qp": 90, "fallback": 0}
    assert solver_warning(m, "faulty") == (
        "the chosen solver faulty failed on 90 of 120 steps (75%); steps solved by: qp 90 "
        "(a damaged install or an ill-posed scenario: see the status flags)"
    )
    assert solver_warning(metrics(ref), "dp") is None


@pytest.mark.parametrize("solver", ["dp", "qp"])
def test_cold_start_with_the_landmark_first_reaches_it(solver):
    """crowd, round-robin selection: the landmark first, from a standstill. DAQP cycles there
    (exit −2) on the first steps; without a retry the camera stood still for 60 steps. With the
    retry (qp) or the chain solver (dp) the camera sees the landmark within a few steps."""
    s = load("crowd")
    log = vsmpc.simulate(s, steps=40, solver=solver, selection="round-robin")
    assert log["selected"][0] == 0
    first = np.flatnonzero(log["seen"][:, 0])
    assert first.size and first[0] <= 5
    assert not np.any(log["solver_status"] & Status.FALLBACK)


def test_dp_refuses_a_camera_it_cannot_solve():
    s = vsmpc.load("agile-uav")
    with pytest.raises(InputError, match=r"solver: solves the paper's per-axis chain only, not the double-integrator"):
        DPBackend(MPCProblem(s, 22))
    with pytest.raises(InputError, match=r"solver: .*chain only, not an altitude chosen by the MPC"):
        DPBackend(MPCProblem(vsmpc.load("altitude"), 22))


_THREADS_SCRIPT = """
import sys, numpy as np, vsmpc
from helpers import paper_copies
s = paper_copies(50)
for solver in ("dp", "qp"):
    log = vsmpc.simulate(s, horizon=200, steps=3, solver=solver)
    np.save(sys.argv[1] + solver + ".npy", np.concatenate([log["u_camera"].ravel(), log["objective"]]))
"""


@pytest.mark.slow
def test_results_do_not_depend_on_blas_threads(tmp_path):
    """N_r = 50, N = 200 (predictions by the compiled recursion, large dot products): the same
    bits with one BLAS thread and with two."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "run.py"
    script.write_text(_THREADS_SCRIPT)
    here = str(Path(__file__).parent)
    for threads in ("1", "2"):
        env = dict(
            os.environ,
            OPENBLAS_NUM_THREADS=threads,
            OMP_NUM_THREADS=threads,
            MKL_NUM_THREADS=threads,
            PYTHONPATH=here + os.pathsep + os.environ.get("PYTHONPATH", ""),
        )
        subprocess.run([sys.executable, str(script), str(tmp_path / f"t{threads}-")], check=True, env=env, timeout=300)
    for solver in ("dp", "qp"):
        one, two = (np.load(tmp_path / f"t{n}-{solver}.npy") for n in ("1", "2"))
        assert np.array_equal(one, two)


_CACHE_SCRIPT = """
import vsmpc
from vsmpc.backends import dp
vsmpc.simulate(vsmpc.paper_scenario(), steps=2, engine="python")  # the Python loop calls the lean step
st = dp._lean_step.stats
print(sum(st.cache_hits.values()), sum(st.cache_misses.values()))
"""


@pytest.mark.slow
def test_a_later_process_loads_the_compiled_step_from_the_cache(tmp_path):
    """The first process with an empty kernel cache compiles the lean step; the next one loads it
    (what every sweep worker does after the first run on a machine)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, VSMPC_CACHE_DIR=str(tmp_path / "cache"))
    counts = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", _CACHE_SCRIPT], env=env, capture_output=True, text=True, check=True, timeout=300
        ).stdout.split()
        counts.append((int(out[0]), int(out[1])))
    assert counts[0] == (0, 1) and counts[1] == (1, 0)


def test_vsmpc_run_says_loudly_when_the_chosen_solver_kept_failing(tmp_path, monkeypatch, capsys):
    """A dp that fails on every step (as a damaged install would): the run still flies (qp solves each
    step), and the summary, summary.json and stderr say which solver solved the steps."""
    import json

    from vsmpc.cli import main

    def broken(self, *args, **kwargs):
        raise RuntimeError("damaged")

    monkeypatch.setattr(DPBackend, "solve", broken)
    monkeypatch.setattr(DPBackend, "solve_step", broken)
    out = tmp_path / "r"
    assert main(["run", "--steps", "20", "--engine", "python", "--no-figures", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "steps solved by: dp 0, qp 20, fallback 0" in captured.out
    assert "WARNING: the chosen solver dp failed on 20 of 20 steps (100%)" in captured.err
    doc = json.loads((out / "summary.json").read_text())
    assert doc["retry_solver"] == "qp" and doc["metrics"]["steps_solved_by"] == {"dp": 0, "qp": 20, "fallback": 0}
