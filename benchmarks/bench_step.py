"""Per-step MPC time of the ``qp`` and ``cobyla`` backends on states recorded from a real closed loop.

For each N in {1, 5, 10, 22, 50} the paper's scenario is run once with ``qp`` (seed 0, 375 steps) and
every step's inputs are kept (benchmarks/common.py). One *step* is :meth:`MPCController.plan`: the
vector update of :class:`MPCProblem`, the backend's solve and the checks of the plan, exactly what the
closed loop pays; *solve* is the backend's own ``solve_time``. ``qp`` replays all recorded states in
order (its DAQP workspaces warm-start from the previous step, as in the loop), ``PASSES`` times;
``cobyla`` (up to 40 ms a call) is timed on ``COBYLA_STATES`` evenly spaced states, ``COBYLA_PASSES``
times, each call warm-started from the shifted previous plan of the recorded loop. The passes of the
two backends alternate in one process run; cobyla/qp is the ratio of the medians on the same states.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import common
from vsmpc.controllers import MPCController
from vsmpc.scenario import paper_scenario

HORIZONS = (1, 5, 10, 22, 50)
PASSES, COBYLA_STATES, COBYLA_PASSES = 20, 40, 3
QUICK = {"passes": 3, "cobyla_states": 8, "cobyla_passes": 1, "steps": 80}


def run(quick: bool = False) -> dict[str, Any]:
    s = paper_scenario()
    passes = QUICK["passes"] if quick else PASSES
    n_cob = QUICK["cobyla_states"] if quick else COBYLA_STATES
    cob_passes = QUICK["cobyla_passes"] if quick else COBYLA_PASSES
    steps = QUICK["steps"] if quick else None
    rows: list[dict[str, Any]] = []
    for n in HORIZONS:
        states = common.record(s, n, steps=steps)
        idx = common.subset(len(states), n_cob)
        qp, cob = MPCController(s, n, "qp"), MPCController(s, n, "cobyla")
        qp_step = np.empty((passes, len(states)))
        qp_solve = np.empty_like(qp_step)
        cob_step, cob_solve = [], []
        for r in range(max(passes, cob_passes)):
            if r < passes:
                for i in range(len(states)):
                    t, sol = common.timed(common.plan_state, qp, states, i)
                    qp_step[r, i], qp_solve[r, i] = t, sol.solve_time
            if r < cob_passes:
                for i in idx:
                    t, sol = common.timed(common.plan_state, cob, states, i)
                    cob_step.append(t)
                    cob_solve.append(sol.solve_time)
        q_all, q_sub = common.Stats.of(qp_step.ravel()), common.Stats.of(qp_step[:, idx].ravel())
        c_step = common.Stats.of(cob_step)
        rows.append(
            {
                "horizon": n,
                "states": len(states),
                "passes": passes,
                "cobyla_states": len(idx),
                "cobyla_passes": cob_passes,
                "qp_step": q_all,
                "qp_solve": common.Stats.of(qp_solve.ravel()),
                "qp_step_on_cobyla_states": q_sub,
                "cobyla_step": c_step,
                "cobyla_solve": common.Stats.of(cob_solve),
                "ratio_median": c_step.median / q_sub.median,
                "ratio_p99": c_step.p99 / q_sub.p99,
            }
        )
    return {"rows": rows}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    body = []
    for r in res["rows"]:
        q, qs, c = r["qp_step"], r["qp_step_on_cobyla_states"], r["cobyla_step"]
        body.append([
            r["horizon"], f(q.median), f(q.p99), f(r["qp_solve"].median), f(qs.median), f(c.median), f(c.p99),
            f"{r['ratio_median']:.0f}x", f"{r['ratio_p99']:.0f}x",
        ])
    r0 = res["rows"][0]
    title = (
        f"MPC step time, paper scenario, states of a qp closed loop (seed {common.SEED}); "
        f"qp: {r0['states']} states x {r0['passes']} passes, cobyla: {r0['cobyla_states']} states x "
        f"{r0['cobyla_passes']} passes"
    )
    headers = ["N", "qp step med", "qp step p99", "qp solve med", "qp med (cob. states)", "cobyla med",
               "cobyla p99", "cobyla/qp med", "cobyla/qp p99"]
    return common.table(headers, body, title)


def main() -> None:
    common.main("bench_step", __doc__ or "bench_step", run, report)


if __name__ == "__main__":
    main()
