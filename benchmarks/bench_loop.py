"""Whole closed loop of the paper's scenario (375 steps), ``dp`` against ``qp``: wall time and equality.

Timing: each repetition is one :func:`vsmpc.simulation.simulate` call (seed 0) per (solver, N),
N ∈ {1, 22}, the four alternating in one process run; *call* is its whole wall time (controller and
workspaces built, noise drawn, 375 steps, log assembled), *loop* the 375 steps alone
(``RunLog.wall_time``). Imports and a first warm-up run are excluded. Real time is 375 τ = 15 s.

Equality: seeds 0–9 at N ∈ {1, 22}, each run with both solvers: the largest |Δu| of the applied
camera velocities [m/s] over all steps, and whether the selected target is the same on every step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import common
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.simulation import RunLog, simulate

HORIZONS = (1, 22)
SOLVERS = ("dp", "qp")
SEEDS = range(10)
REPS, QUICK_REPS = 15, 3


def _loop(s: Scenario, n: int, solver: str) -> RunLog:
    return simulate(s, horizon=n, solver=solver, seed=common.SEED)


def run(quick: bool = False) -> dict[str, Any]:
    s = paper_scenario()
    reps = QUICK_REPS if quick else REPS
    cases = [(solver, n) for n in HORIZONS for solver in SOLVERS]
    for solver, n in cases:  # warm-up: first-call costs (imports inside backends, caches)
        simulate(s, horizon=n, solver=solver, seed=common.SEED)
    call: dict[tuple[str, int], list[float]] = {c: [] for c in cases}
    loop: dict[tuple[str, int], list[float]] = {c: [] for c in cases}
    for _ in range(reps):
        for solver, n in cases:
            t, log = common.timed(_loop, s, n, solver)
            call[(solver, n)].append(t)
            loop[(solver, n)].append(log.wall_time)
    real = s.steps * s.tau
    rows = []
    for solver, n in cases:
        c, lp = common.Stats.of(call[(solver, n)]), common.Stats.of(loop[(solver, n)])
        rows.append(
            {
                "solver": solver,
                "horizon": n,
                "steps": s.steps,
                "reps": reps,
                "call": c,
                "loop": lp,
                "per_step_median_s": lp.median / s.steps,
                "realtime_factor": real / c.median,
            }
        )
    for r in rows:
        qp = next(x for x in rows if x["solver"] == "qp" and x["horizon"] == r["horizon"])
        r["qp_over_this"] = qp["loop"].median / r["loop"].median
    equal = []
    for n in HORIZONS:
        du, same = 0.0, 0
        for seed in SEEDS:
            a, b = (simulate(s, horizon=n, solver=solver, seed=seed) for solver in SOLVERS)
            du = max(du, float(np.max(np.abs(a["u_camera"] - b["u_camera"]))))
            same += bool(np.array_equal(a["selected"], b["selected"]))
        equal.append({"horizon": n, "seeds": len(SEEDS), "max_abs_du": du, "same_selected_runs": same})
    return {"rows": rows, "real_time_s": real, "equality": equal}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    body = [
        [
            r["solver"],
            r["horizon"],
            r["reps"],
            f(r["call"].median),
            f(r["call"].p99),
            f(r["loop"].median),
            f(r["per_step_median_s"]),
            f"{r['realtime_factor']:.0f}x",
            f"{r['qp_over_this']:.1f}x",
        ]
        for r in res["rows"]
    ]
    t1 = common.table(
        ["solver", "N", "reps", "call med", "call p99", "loop med", "per step", "faster than real time", "qp/this"],
        body,
        f"375-step closed loop, paper scenario, seed {common.SEED} (real time {res['real_time_s']:g} s)",
    )
    body = [
        [e["horizon"], e["seeds"], f"{e['max_abs_du']:.1e}", f"{e['same_selected_runs']}/{e['seeds']}"]
        for e in res["equality"]
    ]
    t2 = common.table(
        ["N", "seeds", "max |u_dp - u_qp| [m/s]", "same selected"],
        body,
        "dp and qp closed loops, paper scenario, seeds 0-9",
    )
    return t1 + "\n\n" + t2


def main() -> None:
    common.main("bench_loop", __doc__ or "bench_loop", run, report)


if __name__ == "__main__":
    main()
