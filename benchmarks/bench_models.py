"""The vehicle and sensor models beyond the paper: the MPC step and the whole loop, against the paper's.

Each repetition runs one :func:`vsmpc.simulation.simulate` call (seed 0, 375 steps, the scenario's
own horizon) per configuration, alternating in one process run:

- ``paper`` with ``qp`` and with ``dp`` (the reference);
- ``agile-uav`` (double integrator) and ``altitude`` (the altitude chosen by the MPC), which only the
  dense QP of ``qp`` solves;
- ``unicycles`` with ``qp`` and with ``dp`` (only the robots' model differs from the paper's).

*solve* is the median over all steps and repetitions of the logged ``solve_time`` (the backend
call), *loop* the median wall time of the 375 steps (``RunLog.wall_time``); *loop/paper-qp* is that
median over the paper's with ``qp``, measured in the same run. Real time is 375 τ = 15 s. A first
warm-up run of each configuration is excluded.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import common
from vsmpc.horizon import resolve
from vsmpc.scenario_file import load
from vsmpc.simulation import simulate

CASES = (
    ("paper", "qp"),
    ("paper", "dp"),
    ("agile-uav", "qp"),
    ("altitude", "qp"),
    ("unicycles", "qp"),
    ("unicycles", "dp"),
)
REPS, QUICK_REPS = 7, 2


def run(quick: bool = False) -> dict[str, Any]:
    reps = QUICK_REPS if quick else REPS
    scenarios = {name: load(name) for name, _ in CASES}
    for name, solver in CASES:  # warm-up
        simulate(scenarios[name], solver=solver, seed=common.SEED)
    solve: dict[tuple[str, str], list[float]] = {c: [] for c in CASES}
    loop: dict[tuple[str, str], list[float]] = {c: [] for c in CASES}
    iters: dict[tuple[str, str], list[int]] = {c: [] for c in CASES}
    for _ in range(reps):
        for name, solver in CASES:
            log = simulate(scenarios[name], solver=solver, seed=common.SEED)
            solve[(name, solver)] += log["solve_time"].tolist()
            loop[(name, solver)].append(log.wall_time)
            iters[(name, solver)] += log["iterations"].tolist()
    rows = []
    for name, solver in CASES:
        s = scenarios[name]
        rows.append(
            {
                "scenario": name,
                "solver": solver,
                "horizon": resolve(s),
                "reps": reps,
                "solve": common.Stats.of(solve[(name, solver)]),
                "loop": common.Stats.of(loop[(name, solver)]),
                "iterations_median": float(np.median(iters[(name, solver)])),
                "realtime_factor": s.steps * s.tau / float(np.median(loop[(name, solver)])),
            }
        )
    ref = next(r for r in rows if r["scenario"] == "paper" and r["solver"] == "qp")["loop"].median
    for r in rows:
        r["loop_over_paper_qp"] = r["loop"].median / ref
    return {"rows": rows}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    body = [
        [
            r["scenario"],
            r["solver"],
            r["horizon"],
            r["reps"],
            f(r["solve"].median),
            f(r["solve"].p99),
            f"{r['iterations_median']:.0f}",
            f(r["loop"].median),
            f"{r['realtime_factor']:.0f}x",
            f"{r['loop_over_paper_qp']:.2f}",
        ]
        for r in res["rows"]
    ]
    return common.table(
        [
            "scenario",
            "solver",
            "N",
            "reps",
            "solve med",
            "solve p99",
            "iter med",
            "loop med",
            "faster than real time",
            "loop/paper-qp",
        ],
        body,
        f"375-step closed loops of the vehicle models, seed {common.SEED} (real time 15 s)",
    )


def main() -> None:
    common.main("bench_models", __doc__ or "bench_models", run, report)


if __name__ == "__main__":
    main()
