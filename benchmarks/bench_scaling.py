"""Per-step ``qp`` time against the number of robots N_r and the horizon N, with log–log growth exponents.

Scenarios: the paper's, with N_r ∈ {1, 2, 5, 10, 20, 50} robots that are copies of its two circles,
pair p shifted by 0.6 m · (column, row) on a square grid (benchmarks/common.py ``spread_scenario``),
at N ∈ {10, 22, 50, 100, 200}. For each (N_r, N) a real ``qp`` closed loop (seed 0) is recorded, cut
after ``RECORD_BUDGET`` seconds when it is slow (the ``states`` column says how many steps it kept),
and its states are replayed in order through a fresh :class:`MPCController` for up to ``PASSES`` passes
or ``TIME_BUDGET`` seconds. *step* is ``plan`` (update + solve + checks), *update* the vector update
alone (the only part whose size grows with N_r: the QP has 3N variables per axis whatever N_r is).
The exponent is the least-squares slope of log(median) on log(N_r) at fixed N, or on log(N) at
fixed N_r. ``failed`` counts steps where DAQP stopped without a solution (iteration cap) and the
controller fell back to the shifted previous plan.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

import common
from vsmpc.controllers import MPCController
from vsmpc.solution import Status

ROBOTS = (1, 2, 5, 10, 20, 50)
HORIZONS = (10, 22, 50, 100, 200)
PASSES, RECORD_BUDGET, TIME_BUDGET = 5, 4.0, 4.0
QUICK = {"robots": (1, 2, 5, 20), "horizons": (10, 22, 100), "passes": 2, "record": 0.5, "time": 0.5,
         "steps": 60}


def measure(n_robots: int, horizon: int, passes: int, record_budget: float, time_budget: float,
            steps: int | None) -> dict[str, Any]:
    s = common.spread_scenario(n_robots)
    states = common.record(s, horizon, steps=steps, budget=record_budget)
    step, solve, iters, failed = [], [], [], 0
    done = 0
    start = time.perf_counter()
    while done < passes and (done == 0 or time.perf_counter() - start < time_budget):
        ctrl = MPCController(s, horizon, "qp")  # every pass starts from fresh workspaces, as the loop did
        for i in range(len(states)):
            t, sol = common.timed(common.plan_state, ctrl, states, i)
            step.append(t)
            solve.append(sol.solve_time)
            iters.append(sol.iterations)
            failed += bool(sol.status & Status.FAILED)
        done += 1
    upd = []
    others = 0
    for st in states:
        o = st.obs
        t, data = common.timed(ctrl.problem.update, o.k, o.camera_model, o.robots_model, st.target,
                               o.desired_window)
        upd.append(t)
        others += bool(data.others_active.any())
    return {
        "n_robots": n_robots,
        "horizon": horizon,
        "states": len(states),
        "passes": done,
        "step": common.Stats.of(step),
        "solve": common.Stats.of(solve),
        "update": common.Stats.of(upd),
        "iterations_median": float(np.median(iters)),
        "iterations_max": int(np.max(iters)),
        "failed": failed,
        "samples": len(step),
        "others_active_states": others,
    }


def run(quick: bool = False) -> dict[str, Any]:
    q = QUICK if quick else None
    robots = q["robots"] if q else ROBOTS
    horizons = q["horizons"] if q else HORIZONS
    cells = [
        measure(nr, n, q["passes"] if q else PASSES, q["record"] if q else RECORD_BUDGET,
                q["time"] if q else TIME_BUDGET, q["steps"] if q else None)
        for nr in robots
        for n in horizons
    ]
    get = {(c["n_robots"], c["horizon"]): c for c in cells}
    exp_robots = {
        n: {key: common.fit_exponent(robots, [get[(nr, n)][key].median for nr in robots])
            for key in ("step", "solve", "update")}
        for n in horizons
    }
    exp_horizon = {
        nr: {key: common.fit_exponent(horizons, [get[(nr, n)][key].median for n in horizons])
             for key in ("step", "solve", "update")}
        for nr in robots
    }
    return {"cells": cells, "robots": list(robots), "horizons": list(horizons),
            "exponent_in_robots": exp_robots, "exponent_in_horizon": exp_horizon}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    robots, horizons = res["robots"], res["horizons"]
    get = {(c["n_robots"], c["horizon"]): c for c in res["cells"]}
    out = []
    body = [[c["n_robots"], c["horizon"], c["states"], c["passes"], f(c["step"].median), f(c["step"].p99),
             f(c["solve"].median), f(c["update"].median), f"{c['iterations_median']:.0f}", c["iterations_max"],
             f"{c['failed']}/{c['samples']}"] for c in res["cells"]]
    out.append(common.table(
        ["N_r", "N", "states", "passes", "step med", "step p99", "solve med", "update med", "DAQP it. med",
         "it. max", "failed"], body, "Per-step qp time, copies of the paper's circles (seed 0)"))
    body = [[nr] + [f(get[(nr, n)]["step"].median) for n in horizons]
            + [f"{res['exponent_in_horizon'][nr]['step']:.2f}"] for nr in robots]
    body.append(["exp. in N_r"] + [f"{res['exponent_in_robots'][n]['step']:.2f}" for n in horizons] + [""])
    body.append(["(solve only)"] + [f"{res['exponent_in_robots'][n]['solve']:.2f}" for n in horizons] + [""])
    body.append(["(update only)"] + [f"{res['exponent_in_robots'][n]['update']:.2f}" for n in horizons] + [""])
    out.append(common.table(["N_r \\ N"] + [str(n) for n in horizons] + ["exp. in N"], body,
                            "Median step time, and growth exponents (slope on log-log)"))
    return "\n\n".join(out)


def main() -> None:
    common.main("bench_scaling", __doc__ or "bench_scaling", run, report)


if __name__ == "__main__":
    main()
