"""Per-step MPC time of the ``dp``, ``qp`` and ``cobyla`` backends on states recorded from a real closed loop.

For each N in {1, 5, 10, 22, 50} the paper's scenario is run once (``dp``, seed 0, 375 steps) and
every step's inputs are kept (benchmarks/common.py). One *step* is :meth:`MPCController.plan`:
the robots' prediction, the vector update, the backend's solve and the checks of the plan, exactly
what the closed loop pays (for ``dp`` the update and solve are one compiled call); *solve* is the
backend's own ``solve_time`` (for ``dp`` it includes the vector update). ``dp`` and ``qp`` replay
all recorded states in order (DAQP's workspaces warm-start from the previous step, as in the
loop), ``PASSES`` times, their passes alternating; ``cobyla`` (up to 40 ms a call) is timed on
``COBYLA_STATES`` evenly spaced states, ``COBYLA_PASSES`` times, each call warm-started from the
shifted previous plan of the recorded loop. qp/dp and cobyla/dp are ratios of medians on the
same states, measured in the same process run.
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
EXACT = ("dp", "qp")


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
        ctrls = {name: MPCController(s, n, name) for name in (*EXACT, "cobyla")}
        step = {name: np.empty((passes, len(states))) for name in EXACT}
        solve = {name: np.empty((passes, len(states))) for name in EXACT}
        cob_step, cob_solve = [], []
        for r in range(max(passes, cob_passes)):
            if r < passes:
                for name in EXACT:
                    for i in range(len(states)):
                        t, sol = common.timed(common.plan_state, ctrls[name], states, i)
                        step[name][r, i], solve[name][r, i] = t, sol.solve_time
            if r < cob_passes:
                for i in idx:
                    t, sol = common.timed(common.plan_state, ctrls["cobyla"], states, i)
                    cob_step.append(t)
                    cob_solve.append(sol.solve_time)
        row: dict[str, Any] = {
            "horizon": n,
            "states": len(states),
            "passes": passes,
            "cobyla_states": len(idx),
            "cobyla_passes": cob_passes,
        }
        for name in EXACT:
            row[f"{name}_step"] = common.Stats.of(step[name].ravel())
            row[f"{name}_solve"] = common.Stats.of(solve[name].ravel())
            row[f"{name}_step_on_cobyla_states"] = common.Stats.of(step[name][:, idx].ravel())
        row["cobyla_step"] = common.Stats.of(cob_step)
        row["cobyla_solve"] = common.Stats.of(cob_solve)
        row["qp_over_dp"] = row["qp_step"].median / row["dp_step"].median
        row["cobyla_over_dp"] = row["cobyla_step"].median / row["dp_step_on_cobyla_states"].median
        row["cobyla_over_qp"] = row["cobyla_step"].median / row["qp_step_on_cobyla_states"].median
        rows.append(row)
    return {"rows": rows}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    body = []
    for r in res["rows"]:
        d, q, c = r["dp_step"], r["qp_step"], r["cobyla_step"]
        body.append(
            [
                r["horizon"],
                f(d.median),
                f(d.p99),
                f(r["dp_solve"].median),
                f(q.median),
                f(q.p99),
                f(r["qp_solve"].median),
                f"{r['qp_over_dp']:.1f}x",
                f(c.median),
                f(c.p99),
                f"{r['cobyla_over_dp']:.0f}x",
                f"{r['cobyla_over_qp']:.0f}x",
            ]
        )
    r0 = res["rows"][0]
    title = (
        f"MPC step time, paper scenario, states of a dp closed loop (seed {common.SEED}); "
        f"dp, qp: {r0['states']} states x {r0['passes']} passes, cobyla: {r0['cobyla_states']} states x "
        f"{r0['cobyla_passes']} passes"
    )
    headers = [
        "N",
        "dp step med",
        "dp step p99",
        "dp solve med",
        "qp step med",
        "qp step p99",
        "qp solve med",
        "qp/dp",
        "cobyla med",
        "cobyla p99",
        "cobyla/dp",
        "cobyla/qp",
    ]
    return common.table(headers, body, title)


def main() -> None:
    common.main("bench_step", __doc__ or "bench_step", run, report)


if __name__ == "__main__":
    main()
