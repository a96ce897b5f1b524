"""The compiled loop's whole MPC step against the Python step, over N and N_r, with the growth exponent in N.

A *step* is what one MPC step of the closed loop costs: the robots' prediction over the horizon, the
vector update (boxes (21) with tolerances (22), the cost's linear term), the exact per-axis chain DP
and the plan's evaluation. Two ways of paying it, on the same states, side by side in one run:

- *compiled*: the compiled loop's step (``vsmpc.engine``): ``predict_point_robots`` and the dp
  backend's ``_lean_step`` in one compiled function, timed inside it with the monotonic clock (what
  the engine's loop pays per step, no Python call);
- *python*: :meth:`MPCController.plan` with ``dp`` (the Python loop's step: the prediction in NumPy,
  then the same compiled lean step, then the plan's checks).

States are recorded from a real ``dp`` closed loop (seed 0; benchmarks/common.py) of the paper's
scenario (N_r = 2) or of its copies spread on a grid (``spread_scenario``), cut after ``BUDGET`` s.
*bad* counts steps whose plan was not finite (the engine would leave them to Python) or, on the Python
path, steps that failed, fell back or were retried; none is allowed. *Δplan* is the largest difference
between the two paths' plans [m/s] (the engine's step is the Python step's arithmetic: 0 expected).
The growth exponent is the least-squares slope of log(median) on log(N) at N_r = 2 over N ≥ 200.

Targets (issue "Performance II"): N = 22 ≤ 15 µs; N = 200 with N_r ∈ {1, 2, 50} ≤ 0.3 ms; N = 1600,
N_r = 2 ≤ 3 ms; growth ≤ 1.2 (compiled medians).
"""

from __future__ import annotations

import time
from typing import Any

import numba
import numpy as np

import common
from vsmpc.backends.dp import _lean_step
from vsmpc.compiled import monotonic_ns
from vsmpc.controllers import MPCController
from vsmpc.engine import _mpc_const
from vsmpc.engine.prediction import predict_point_robots
from vsmpc.solution import Status

CASES = ((22, 2), (200, 1), (200, 2), (200, 50), (400, 2), (800, 2), (1600, 2))
TARGETS = {(22, 2): 15e-6, (200, 1): 0.3e-3, (200, 2): 0.3e-3, (200, 50): 0.3e-3, (1600, 2): 3e-3}
GROWTH_MAX = 1.2
BUDGET, MAX_STATES, REPS, PY_BUDGET = 3.0, 375, 20, 2.0
QUICK = {"budget": 0.5, "max_states": 40, "reps": 3, "py_budget": 0.3, "steps": 60}
BAD = Status.FAILED | Status.FALLBACK | Status.RETRIED


@numba.njit(cache=False)
def _replay(
    cms, rms, windows, targets, gains, tau, operator, ops, powers, groups, pred, vec, num, ws, work, plans, times
):  # pragma: no cover - compiled
    """Every state's compiled step ``times.shape[0]`` times; per-sample ns into ``times``; plans kept."""
    n_bad = 0
    plan = np.empty((plans.shape[1], 2))
    for r in range(times.shape[0]):
        for i in range(cms.shape[0]):
            t0 = monotonic_ns()
            predict_point_robots(rms[i], windows[i], gains, tau, operator, ops, powers, groups, pred)
            _lean_step(pred, targets[i], cms[i], vec, num, ws, work, plan)
            times[r, i] = monotonic_ns() - t0
            if r == 0:
                for t in range(plan.shape[0]):
                    for ax in range(2):
                        plans[i, t, ax] = plan[t, ax]
                        if not np.isfinite(plan[t, ax]):
                            n_bad += 1
    return n_bad


def _case(n: int, n_robots: int, quick: bool) -> dict[str, Any]:
    s = common.paper_scenario() if n_robots == 2 else common.spread_scenario(n_robots)
    budget = QUICK["budget"] if quick else BUDGET
    states = common.record(s, n, budget=budget, steps=QUICK["steps"] if quick else None)
    states = states[: QUICK["max_states"] if quick else MAX_STATES]
    ctrl = MPCController(s, n, "dp")
    vec, num, ws, work, pred, operator, ops, powers, groups = _mpc_const(ctrl, n, n_robots)
    cms = np.array([st.obs.camera_model for st in states])
    rms = np.array([st.obs.robots_model for st in states])
    windows = np.array([st.obs.desired_window for st in states])
    targets = np.array([st.target for st in states], dtype=np.int64)
    gains = np.array([r.gain for r in s.robots], dtype=float)
    reps = QUICK["reps"] if quick else REPS
    times = np.zeros((reps, len(states)), dtype=np.int64)
    plans = np.zeros((len(states), n, 2))
    args = (cms, rms, windows, targets, gains, float(s.tau), operator, ops, powers, groups, pred, vec, num, ws, work)
    _replay(*args, plans, times[:1])  # compile (not timed)
    bad = int(_replay(*args, plans, times))
    compiled = common.Stats.of(times.ravel() * 1e-9)
    # the Python step on the same states, in order, until its budget
    py_samples: list[float] = []
    py_bad, delta = 0, 0.0
    start = time.perf_counter()
    py_budget = QUICK["py_budget"] if quick else PY_BUDGET
    while True:
        for i, st in enumerate(states):
            dt, sol = common.timed(ctrl.plan, st.obs, st.target)
            py_samples.append(dt)
            py_bad += int(bool(sol.status & BAD))
            delta = max(delta, float(np.max(np.abs(sol.u - plans[i]))))
            if time.perf_counter() - start > py_budget and py_samples:
                break
        else:
            continue
        break
    python = common.Stats.of(py_samples)
    return {
        "n": n,
        "n_robots": n_robots,
        "states": len(states),
        "compiled": compiled,
        "python": python,
        "bad": bad,
        "python_bad": py_bad,
        "max_plan_delta": delta,
    }


def run(quick: bool = False) -> dict[str, Any]:
    rows = [_case(n, nr, quick) for n, nr in CASES]
    grow = [r for r in rows if r["n_robots"] == 2 and r["n"] >= 200]
    exponent = common.fit_exponent([r["n"] for r in grow], [r["compiled"].median for r in grow])
    return {"rows": rows, "growth_exponent": exponent}


def report(res: dict[str, Any]) -> str:
    rows = []
    for r in res["rows"]:
        limit = TARGETS.get((r["n"], r["n_robots"]))
        verdict = "-" if limit is None else ("ok" if r["compiled"].median <= limit and r["bad"] == 0 else "MISSED")
        rows.append(
            [
                f"N={r['n']} Nr={r['n_robots']}",
                r["states"],
                common.fmt_time(r["compiled"].median),
                common.fmt_time(r["compiled"].p99),
                common.fmt_time(r["python"].median),
                f"{r['python'].median / r['compiled'].median:.1f}x",
                r["bad"] + r["python_bad"],
                f"{r['max_plan_delta']:.1e}",
                "-" if limit is None else common.fmt_time(limit),
                verdict,
            ]
        )
    out = common.table(
        ["case", "states", "compiled", "p99", "python", "python/compiled", "bad", "Δplan", "target", ""],
        rows,
        "Whole MPC step (prediction + update + DP + evaluation), medians",
    )
    g = res["growth_exponent"]
    verdict = "ok" if g <= GROWTH_MAX else "MISSED"
    return out + f"\ngrowth exponent in N (N_r = 2, N = 200 … 1600): {g:.2f} (target ≤ {GROWTH_MAX}) {verdict}"


if __name__ == "__main__":
    common.main("bench_engine", __doc__, run, report)
