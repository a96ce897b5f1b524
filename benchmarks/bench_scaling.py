"""Per-step ``dp`` and ``qp`` time against the number of robots N_r and the horizon N, with growth exponents.

Scenarios: the paper's, with N_r ∈ {1, 2, 5, 10, 20, 50, 100} robots that are copies of its two
circles, pair p shifted by 0.6 m · (column, row) on a square grid (benchmarks/common.py
``spread_scenario``), at N ∈ {10, 22, 50, 100, 200, 400}. For each (N_r, N) a real ``dp`` closed
loop (seed 0) is recorded, cut after ``RECORD_BUDGET`` seconds when it is slow (the ``states``
column says how many steps it kept). Its states are replayed in order through a fresh
:class:`MPCController` per pass: ``dp`` for up to ``PASSES`` passes or ``DP_BUDGET`` seconds; ``qp``
(DAQP, no retry, so that its own failures show) from its first state on until ``QP_BUDGET`` seconds
are spent (at least one state: a DAQP step at N = 400, N_r = 100 takes seconds). *step* is
``plan`` (prediction, update, solve, checks), as the loop pays it. ``dp bad`` counts dp steps that
failed, fell back or were retried (none is allowed); ``qp failed`` counts DAQP steps that stopped
without a solution (iteration cap) and would have fallen back. The exponent is the least-squares
slope of log(median) on log(N) at fixed N_r.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

import common
from vsmpc.controllers import MPCController
from vsmpc.solution import Status

ROBOTS = (1, 2, 5, 10, 20, 50, 100)
HORIZONS = (10, 22, 50, 100, 200, 400)
PASSES, RECORD_BUDGET, DP_BUDGET, QP_BUDGET = 5, 2.0, 2.0, 2.0
QUICK = {"robots": (1, 2, 50), "horizons": (22, 200), "passes": 1, "record": 0.3, "dp": 0.3, "qp": 0.3, "steps": 60}
BAD = Status.FAILED | Status.FALLBACK | Status.RETRIED


def _replay(
    ctrl: MPCController, states: list[common.State], budget: float, start: float, samples: dict[str, list[float]]
) -> int:
    """Plan the states in order until ``budget`` seconds after ``start`` (at least one); bad steps."""
    bad = 0
    for i in range(len(states)):
        t, sol = common.timed(common.plan_state, ctrl, states, i)
        samples["step"].append(t)
        samples["iterations"].append(sol.iterations)
        bad += bool(sol.status & BAD)
        if time.perf_counter() - start > budget:
            break
    return bad


def measure(
    n_robots: int, horizon: int, passes: int, record: float, dp_budget: float, qp_budget: float, steps: int | None
) -> dict[str, Any]:
    s = common.spread_scenario(n_robots)
    states = common.record(s, horizon, steps=steps, budget=record)
    dp: dict[str, list[float]] = {"step": [], "iterations": []}
    dp_bad, done, start = 0, 0, time.perf_counter()
    while done < passes and (done == 0 or time.perf_counter() - start < dp_budget):
        dp_bad += _replay(MPCController(s, horizon, "dp"), states, float("inf"), start, dp)
        done += 1
    qp: dict[str, list[float]] = {"step": [], "iterations": []}
    qp_failed = _replay(MPCController(s, horizon, "qp", retry=None), states, qp_budget, time.perf_counter(), qp)
    dp_step, qp_step = common.Stats.of(dp["step"]), common.Stats.of(qp["step"])
    return {
        "n_robots": n_robots,
        "horizon": horizon,
        "states": len(states),
        "dp_passes": done,
        "dp_step": dp_step,
        "dp_bad": dp_bad,
        "dp_samples": len(dp["step"]),
        "qp_step": qp_step,
        "qp_failed": qp_failed,
        "qp_samples": len(qp["step"]),
        "qp_iterations_median": float(np.median(qp["iterations"])),
        "qp_over_dp": qp_step.median / dp_step.median,
    }


def run(quick: bool = False) -> dict[str, Any]:
    q = QUICK if quick else None
    robots = q["robots"] if q else ROBOTS
    horizons = q["horizons"] if q else HORIZONS
    cells = [
        measure(
            nr,
            n,
            q["passes"] if q else PASSES,
            q["record"] if q else RECORD_BUDGET,
            q["dp"] if q else DP_BUDGET,
            q["qp"] if q else QP_BUDGET,
            q["steps"] if q else None,
        )
        for nr in robots
        for n in horizons
    ]
    get = {(c["n_robots"], c["horizon"]): c for c in cells}
    exp_horizon = {
        nr: {
            key: common.fit_exponent(horizons, [get[(nr, n)][key].median for n in horizons])
            for key in ("dp_step", "qp_step")
        }
        for nr in robots
    }
    return {"cells": cells, "robots": list(robots), "horizons": list(horizons), "exponent_in_horizon": exp_horizon}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    robots, horizons = res["robots"], res["horizons"]
    get = {(c["n_robots"], c["horizon"]): c for c in res["cells"]}
    out = []
    body = [
        [
            c["n_robots"],
            c["horizon"],
            c["states"],
            f(c["dp_step"].median),
            f(c["dp_step"].p99),
            f"{c['dp_bad']}/{c['dp_samples']}",
            f(c["qp_step"].median),
            f"{c['qp_failed']}/{c['qp_samples']}",
            f"{c['qp_iterations_median']:.0f}",
            f"{c['qp_over_dp']:.0f}x",
        ]
        for c in res["cells"]
    ]
    out.append(
        common.table(
            [
                "N_r",
                "N",
                "states",
                "dp step med",
                "dp step p99",
                "dp bad",
                "qp step med",
                "qp failed",
                "DAQP it. med",
                "qp/dp",
            ],
            body,
            "Per-step time, dp and qp, copies of the paper's circles (states of a dp loop, seed 0)",
        )
    )
    body = [
        [nr]
        + [f(get[(nr, n)]["dp_step"].median) for n in horizons]
        + [f"{res['exponent_in_horizon'][nr]['dp_step']:.2f}", f"{res['exponent_in_horizon'][nr]['qp_step']:.2f}"]
        for nr in robots
    ]
    out.append(
        common.table(
            ["N_r \\ N"] + [str(n) for n in horizons] + ["dp exp. in N", "qp exp. in N"],
            body,
            "Median dp step time, and growth exponents in N (slope on log-log)",
        )
    )
    return "\n\n".join(out)


def main() -> None:
    common.main("bench_scaling", __doc__ or "bench_scaling", run, report)


if __name__ == "__main__":
    main()
