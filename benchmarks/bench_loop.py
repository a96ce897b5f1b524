"""Whole closed loop of the paper's scenario (375 steps) with ``qp``, wall time in-process, at N = 1 and N = 22.

Each repetition is one :func:`vsmpc.simulation.simulate` call (seed 0): *call* is its whole wall time
(controller and QP workspaces built, noise drawn, 375 steps, log assembled), *loop* the time of the
375 steps alone (``RunLog.wall_time``). Imports and a first warm-up run are excluded. The repetitions
of the two horizons alternate in one process run. Real time is 375 τ = 15 s.
"""

from __future__ import annotations

from typing import Any

import common
from vsmpc.scenario import Scenario, paper_scenario
from vsmpc.simulation import RunLog, simulate

HORIZONS = (1, 22)
REPS, QUICK_REPS = 15, 3


def _loop(s: Scenario, n: int) -> RunLog:
    return simulate(s, horizon=n, solver="qp", seed=common.SEED)


def run(quick: bool = False) -> dict[str, Any]:
    s = paper_scenario()
    reps = QUICK_REPS if quick else REPS
    for n in HORIZONS:  # warm-up: first-call costs (imports inside backends, caches)
        simulate(s, horizon=n, solver="qp", seed=common.SEED)
    call: dict[int, list[float]] = {n: [] for n in HORIZONS}
    loop: dict[int, list[float]] = {n: [] for n in HORIZONS}
    for _ in range(reps):
        for n in HORIZONS:
            t, log = common.timed(_loop, s, n)
            call[n].append(t)
            loop[n].append(log.wall_time)
    real = s.steps * s.tau
    rows = []
    for n in HORIZONS:
        c, lp = common.Stats.of(call[n]), common.Stats.of(loop[n])
        rows.append({"horizon": n, "steps": s.steps, "reps": reps, "call": c, "loop": lp,
                     "per_step_median_s": lp.median / s.steps, "realtime_factor": real / c.median})
    return {"rows": rows, "real_time_s": real}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    body = [[r["horizon"], r["reps"], f(r["call"].median), f(r["call"].p99), f(r["loop"].median), f(r["loop"].p99),
             f(r["per_step_median_s"]), f"{r['realtime_factor']:.0f}x"] for r in res["rows"]]
    return common.table(
        ["N", "reps", "call med", "call p99", "loop med", "loop p99", "per step", "faster than real time"],
        body,
        f"375-step closed loop, paper scenario, qp, seed {common.SEED} (real time {res['real_time_s']:g} s)",
    )


def main() -> None:
    common.main("bench_loop", __doc__ or "bench_loop", run, report)


if __name__ == "__main__":
    main()
