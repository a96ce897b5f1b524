"""Per-step cost of the ``lookahead`` selection policy against the MPC step, on the same recorded states.

For the paper's scenario, ``three-robots``, ``patrol`` and ``crowd`` (N_r = 2, 3, 3, 10) a real closed
loop with the look-ahead policy and the search on a miss (``dp``, seed 0, the scenario's horizon) is
recorded. Its states are then replayed in order, ``PASSES`` times, through a fresh policy, a fresh
search and a fresh :class:`MPCController`. *select* is ``LookaheadSelection.select`` (deadlines, leg
times, the compiled evaluation of every visiting order), *search* is ``Search.offset`` (the search's
per-step decision: waiting on the model, the cells, the learnt offset), *step* is
``MPCController.plan`` (the MPC step they sit beside), *paper* is rule (20). The ratios are of the
medians in the same run.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import common
from vsmpc.controllers import LookaheadSelection, MPCController, PaperSelection
from vsmpc.controllers.search import Search
from vsmpc.horizon import resolve
from vsmpc.scenario_file import load

SCENARIOS = ("paper", "three-robots", "patrol", "crowd")
PASSES, QUICK_PASSES = 10, 2


def run(quick: bool = False) -> dict[str, Any]:
    passes = QUICK_PASSES if quick else PASSES
    rows = []
    for name in SCENARIOS:
        s = load(name)
        s = s.with_(controller=dataclasses.replace(s.controller, search=True))
        n = resolve(s)
        states = common.record(s, n, steps=80 if quick else None, selection=LookaheadSelection(s))
        sel, step, paper, search = [], [], [], []
        for _ in range(passes):
            policy, rule, ctrl, finder = LookaheadSelection(s), PaperSelection(), MPCController(s, n), Search(s)
            for i, st in enumerate(states):
                t, _ = common.timed(policy.select, st.obs)
                sel.append(t)
                t, _ = common.timed(finder.offset, st.obs, st.target)
                search.append(t)
                t, _ = common.timed(rule.select, st.obs)
                paper.append(t)
                t, _ = common.timed(common.plan_state, ctrl, states, i)
                step.append(t)
        a, b, c, d = common.Stats.of(sel), common.Stats.of(step), common.Stats.of(paper), common.Stats.of(search)
        rows.append(
            {
                "scenario": name,
                "robots": s.n_robots,
                "horizon": n,
                "states": len(states),
                "passes": passes,
                "select": a,
                "step": b,
                "paper": c,
                "search": d,
                "select_over_step": a.median / b.median,
                "search_over_step": d.median / b.median,
            }
        )
    return {"rows": rows}


def report(res: dict[str, Any]) -> str:
    f = common.fmt_time
    body = [
        [
            r["scenario"],
            r["robots"],
            r["horizon"],
            r["states"],
            f(r["select"].median),
            f(r["select"].p99),
            f(r["search"].median),
            f(r["search"].p99),
            f(r["paper"].median),
            f(r["step"].median),
            f"{r['select_over_step']:.2f}",
            f"{r['search_over_step']:.2f}",
        ]
        for r in res["rows"]
    ]
    return common.table(
        [
            "scenario",
            "N_r",
            "N",
            "states",
            "lookahead med",
            "lookahead p99",
            "search med",
            "search p99",
            "rule (20) med",
            "MPC step med",
            "lookahead/step",
            "search/step",
        ],
        body,
        f"Selection and search cost per step, states of a lookahead + search loop "
        f"(seed {common.SEED}), "
        f"{res['rows'][0]['passes']} passes",
    )


def main() -> None:
    common.main("bench_selection", __doc__ or "bench_selection", run, report)


if __name__ == "__main__":
    main()
