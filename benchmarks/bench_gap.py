"""Objective gap QP − COBYLA on the same states recorded from a real closed loop, each one's violation, and dp = QP.

For each N in {1, 5, 10, 22, 50} the paper's scenario is run once with ``qp`` (seed 0) and every
step's inputs are kept. On each state (all of them, or ``--quick``'s evenly spaced subset) both
backends solve the same :class:`MPCProblem` step through :meth:`MPCController.plan`; COBYLA starts
from the warm start the loop gave that step (the previous plan, shifted). A plan is *feasible* when
its L1 violation of the boxes (21) is at most ``VIOLATION_TOL``. Where both are feasible we compare
the objective J (14): QP wins when J_qp ≤ J_cobyla (1 + 1e-9). Where neither is, we compare the L1
violation: QP wins when v_qp ≤ v_cobyla (1 + 1e-9). Objectives and violations are recomputed by
:meth:`MPCProblem.evaluate` on the paper's formulation (all targets' boxes), not taken from the solvers.
The ``dp`` backend solves every state too: its largest relative objective difference and largest
violation difference from the QP show that the two exact backends give the same plans.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import common
from vsmpc.controllers import MPCController
from vsmpc.problem import VIOLATION_TOL
from vsmpc.scenario import paper_scenario

HORIZONS = (1, 5, 10, 22, 50)
REL = 1e-9
QUICK = {"states": 25, "steps": 100}


def run(quick: bool = False) -> dict[str, Any]:
    s = paper_scenario()
    rows = []
    for n in HORIZONS:
        states = common.record(s, n, steps=QUICK["steps"] if quick else None)
        idx = common.subset(len(states), QUICK["states"]) if quick else list(range(len(states)))
        qp, cob, dp = MPCController(s, n, "qp"), MPCController(s, n, "cobyla"), MPCController(s, n, "dp")
        res = np.empty((len(idx), 8))
        for row, i in enumerate(idx):
            a, b, c = (common.plan_state(ctrl, states, i) for ctrl in (qp, cob, dp))
            o = states[i].obs
            da = qp.problem.update(o.k, o.camera_model, o.robots_model, states[i].target, o.desired_window)
            ea, eb, ec = (qp.problem.evaluate(da, x.u) for x in (a, b, c))
            res[row] = (
                ea.objective,
                eb.objective,
                ea.violation,
                eb.violation,
                a.bound_violation,
                b.bound_violation,
                ec.objective,
                ec.violation,
            )
        jq, jc, vq, vc, bq, bc, jd, vd = res.T
        fq, fc = vq <= VIOLATION_TOL, vc <= VIOLATION_TOL
        both, neither = fq & fc, ~fq & ~fc
        gap = jq - jc
        rel_gap = gap / np.maximum(np.abs(jc), 1e-300)
        vgap = vq - vc
        rows.append(
            {
                "horizon": n,
                "states": len(idx),
                "both_feasible": int(both.sum()),
                "qp_only_feasible": int((fq & ~fc).sum()),
                "cobyla_only_feasible": int((~fq & fc).sum()),
                "neither_feasible": int(neither.sum()),
                "qp_le_cobyla_objective": int((jq[both] <= jc[both] * (1 + REL)).sum()),
                "max_objective_gap": float(gap[both].max()) if both.any() else float("nan"),
                "max_relative_objective_gap": float(rel_gap[both].max()) if both.any() else float("nan"),
                "min_objective_gap": float(gap[both].min()) if both.any() else float("nan"),
                "qp_le_cobyla_violation": int((vq[neither] <= vc[neither] * (1 + REL)).sum()),
                "qp_lt_cobyla_violation": int((vq[neither] < vc[neither] * (1 - REL)).sum()),
                "max_violation_gap": float(vgap[neither].max()) if neither.any() else float("nan"),
                "qp_violation_median": float(np.median(vq)),
                "qp_violation_max": float(vq.max()),
                "cobyla_violation_median": float(np.median(vc)),
                "cobyla_violation_max": float(vc.max()),
                "qp_violation_total": float(vq.sum()),
                "cobyla_violation_total": float(vc.sum()),
                "qp_bound_violation_max": float(bq.max()),
                "cobyla_bound_violation_max": float(bc.max()),
                "dp_qp_max_relative_objective_difference": float(
                    np.max(np.abs(jd - jq) / np.maximum(np.abs(jq), 1e-300))
                ),
                "dp_qp_max_violation_difference": float(np.max(np.abs(vd - vq))),
            }
        )
    return {"rows": rows, "relative_tolerance": REL, "violation_tol": VIOLATION_TOL}


def report(res: dict[str, Any]) -> str:
    def frac(a: int, b: int) -> str:
        return f"{a}/{b}" if b else "-"

    body1, body2 = [], []
    for r in res["rows"]:
        body1.append(
            [
                r["horizon"],
                r["states"],
                r["both_feasible"],
                r["qp_only_feasible"],
                r["cobyla_only_feasible"],
                r["neither_feasible"],
                frac(r["qp_le_cobyla_objective"], r["both_feasible"]),
                f"{r['max_objective_gap']:.3g}",
                f"{r['max_relative_objective_gap']:.3g}",
                frac(r["qp_le_cobyla_violation"], r["neither_feasible"]),
                frac(r["qp_lt_cobyla_violation"], r["neither_feasible"]),
                f"{r['max_violation_gap']:.3g}",
            ]
        )
        body2.append(
            [
                r["horizon"],
                f"{r['qp_violation_median']:.3g}",
                f"{r['qp_violation_max']:.3g}",
                f"{r['qp_violation_total']:.4g}",
                f"{r['cobyla_violation_median']:.3g}",
                f"{r['cobyla_violation_max']:.3g}",
                f"{r['cobyla_violation_total']:.4g}",
                f"{r['cobyla_bound_violation_max']:.1g}",
                f"{r['dp_qp_max_relative_objective_difference']:.1e}",
                f"{r['dp_qp_max_violation_difference']:.1e}",
            ]
        )
    t1 = common.table(
        [
            "N",
            "states",
            "both feas.",
            "qp only",
            "cob. only",
            "neither",
            "J_qp<=J_cob",
            "max J gap",
            "max rel. gap",
            "v_qp<=v_cob",
            "v_qp<v_cob",
            "max v gap",
        ],
        body1,
        "Objective gap QP - COBYLA on recorded states (J [m^2] where both feasible; L1 violation v [m] where "
        f"neither; rel. tol {res['relative_tolerance']:g})",
    )
    t2 = common.table(
        [
            "N",
            "qp v median",
            "qp v max",
            "qp v sum",
            "cob. v median",
            "cob. v max",
            "cob. v sum",
            "cob. (16) viol.",
            "dp-qp max rel. J",
            "dp-qp max v",
        ],
        body2,
        "L1 violation of the boxes (21) [m], per state; dp against qp",
    )
    return t1 + "\n\n" + t2


def main() -> None:
    common.main("bench_gap", __doc__ or "bench_gap", run, report)


if __name__ == "__main__":
    main()
