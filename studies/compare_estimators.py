"""The ``paper`` and ``kalman`` estimators side by side on paired runs (same seeds): docs/results/estimators.md.

Usage: first the sweeps (one folder per scenario; 500 seeds, N ∈ {1, 15, 22}, both estimators)::

    vsmpc sweep SCENARIO --seeds 0:500 --horizon 1,15,22 --estimator paper,kalman --out DIR/SCENARIO

then ``python studies/compare_estimators.py DIR/paper DIR/three-robots ...``, which prints one
Markdown table. Per scenario, N and estimator: success and strict rates with 95 % Wilson intervals;
the tracking error (per run, the largest over robots of max_k |r_i − r_i,nominal|) median and p95
with distribution-free 95 % intervals (order statistics of the binomial); the mean number of
visits per target with a normal 95 % interval. Paired tests between the estimators on the same
seeds: McNemar's exact test on success and on strict (binomial test on the discordant pairs), and
the Wilcoxon signed-rank test on the tracking error, both from :mod:`vsmpc.paired`; for one pair of
cells, ``vsmpc stats DIR/SCENARIO --pair horizon=22,estimator=paper horizon=22,estimator=kalman`` prints the
same tests.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binom

from vsmpc import paired
from vsmpc.stats import wilson
from vsmpc.sweep import load_rows

ESTIMATORS = ("paper", "kalman")


def quantile_ci(values: np.ndarray, q: float, level: float = 0.95) -> tuple[float, float, float]:
    """The q-quantile of ``values`` and a distribution-free ``level`` interval (order statistics)."""
    x = np.sort(values)
    n = x.size
    lo = int(binom.ppf((1 - level) / 2, n, q))
    hi = int(binom.ppf((1 + level) / 2, n, q))
    return float(np.quantile(x, q)), float(x[max(lo - 1, 0)]), float(x[min(hi, n - 1)])


def mcnemar(a: np.ndarray, b: np.ndarray) -> float:
    """Exact McNemar p-value for paired booleans (:func:`vsmpc.paired.mcnemar`, as ``vsmpc stats``)."""
    return paired.mcnemar(a, b).pvalue


def cells(folder: Path) -> dict[tuple[int, str], dict[int, dict[str, Any]]]:
    out: dict[tuple[int, str], dict[int, dict[str, Any]]] = {}
    for r in load_rows(folder, repair=False):
        if r["status"] == "ok":
            out.setdefault((int(r["cell"]["horizon"]), r["cell"]["estimator.kind"]), {})[int(r["seed"])] = r["metrics"]
    return out


def fmt_rate(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k / n:.3f} [{lo:.3f}, {hi:.3f}]"


def table(folders: list[Path]) -> str:
    head = (
        "| scenario | N | estimator | success [95 % CI] | strict [95 % CI] | track. err. median [CI] (m) | "
        "p95 [CI] (m) | visits/target [CI] | paired p: success / strict / error |"
    )
    lines = [head, "|" + "---|" * 9]
    for folder in folders:
        name = json.loads((folder / "sweep.json").read_text())["settings"]["scenario"]["name"]
        data = cells(folder)
        for n in sorted({h for h, _ in data}):
            seeds = sorted(set.intersection(*(set(data[(n, e)]) for e in ESTIMATORS)))
            per = {e: [data[(n, e)][s] for s in seeds] for e in ESTIMATORS}
            succ = {e: np.array([m["success"] for m in per[e]]) for e in ESTIMATORS}
            strict = {e: np.array([m["strict"] for m in per[e]]) for e in ESTIMATORS}
            err = {e: np.array([max(m["tracking_error_nominal"]) for m in per[e]]) for e in ESTIMATORS}
            vis = {e: np.array([np.mean(m["visits"]) for m in per[e]]) for e in ESTIMATORS}
            p_err = paired.signed_rank(err["paper"], err["kalman"]).pvalue
            tests = (
                f"{mcnemar(succ['paper'], succ['kalman']):.2g} / {mcnemar(strict['paper'], strict['kalman']):.2g}"
                f" / {p_err:.2g}"
            )
            for e in ESTIMATORS:
                k = len(seeds)
                med, mlo, mhi = quantile_ci(err[e], 0.5)
                p95, plo, phi = quantile_ci(err[e], 0.95)
                v, vs = vis[e].mean(), 1.96 * vis[e].std(ddof=1) / np.sqrt(k)
                lines.append(
                    f"| {name} | {n} | {e} | {fmt_rate(int(succ[e].sum()), k)} | {fmt_rate(int(strict[e].sum()), k)} "
                    f"| {med:.3f} [{mlo:.3f}, {mhi:.3f}] | {p95:.3f} [{plo:.3f}, {phi:.3f}] "
                    f"| {v:.1f} [{v - vs:.1f}, {v + vs:.1f}] | {tests if e == 'kalman' else ''} |"
                )
    return "\n".join(lines)


if __name__ == "__main__":
    print(table([Path(a) for a in sys.argv[1:]]))
