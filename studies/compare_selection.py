"""Selection policies and the search on a miss against round-robin, on paired runs: docs/results/scheduling.md.

Usage: first, per scenario, two sweeps on the same seeds (the tables of earlier versions: 500–699 and 300–499;
seeds 0–299 tuned the policy and the search)::

    vsmpc sweep SCENARIO --seeds 500:700 --selection paper,lookahead --search off,on --out DIR/SCENARIO-mpc
    vsmpc sweep SCENARIO --seeds 500:700 --controller round-robin --out DIR/SCENARIO-rr

then ``python studies/compare_selection.py DIR paper three-robots patrol crowd``. Per scenario and
policy: strict and success with 95 % Wilson intervals, the median camera path with a
distribution-free 95 % interval, the mean number of search phases; paired against round-robin on
the same seeds: McNemar's exact test on strict and on success, Wilcoxon's signed-rank test on the path.

``python studies/compare_selection.py --pooled DIR paper three-robots patrol crowd`` pools, per
scenario, every look-ahead + search run of ``DIR/SCENARIO-mpc`` and ``DIR/SCENARIO-las`` (more
seeds, the paper's estimator) and, apart, of ``DIR/SCENARIO-kalman`` (``--estimator kalman``), each
paired against the round-robin runs of ``DIR/SCENARIO-rr`` on the same seeds (the 1000-seed table of
docs/results/scheduling.md).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
from compare_estimators import mcnemar, quantile_ci
from scipy.stats import wilcoxon

from vsmpc.stats import wilson
from vsmpc.sweep import load_rows


def _rows(folder: Path) -> dict[str, dict[int, dict[str, Any]]]:
    out: dict[str, dict[int, dict[str, Any]]] = {}
    for r in load_rows(folder, repair=False):
        if r["status"] != "ok":
            continue
        c = r["cell"]
        if "controller" in c:
            label = c["controller"]
        else:
            label = c["controller.selection"] + (" + search" if c["controller.search"] else "")
        out.setdefault(label, {})[int(r["seed"])] = r["metrics"]
    return out


def _column(runs: dict[int, dict[str, Any]], seeds: list[int], key: str) -> np.ndarray:
    """One metric of the runs on ``seeds``, in that order."""
    return np.array([runs[s].get(key, 0) for s in seeds])


def _rate(flags: np.ndarray) -> tuple[int, float, float, float]:
    """(count, rate, Wilson 95 % low, high) of the True entries."""
    k = int(flags.sum())
    return (k, float(flags.mean()), *wilson(k, flags.size))


def table(root: Path, scenarios: list[str]) -> str:
    lines = [
        "| scenario | policy | strict [95 % CI] | success [95 % CI] | camera path median [CI] (m) | "
        "searches/run | paired p vs round-robin: strict / success / path |",
        "|" + "---|" * 7,
    ]
    for name in scenarios:
        data = _rows(root / f"{name}-mpc") | _rows(root / f"{name}-rr")
        rr = data["round-robin"]
        labels = ("paper", "paper + search", "lookahead", "lookahead + search", "round-robin")
        seeds = sorted(set.intersection(*(set(data[label]) for label in labels)))  # round-robin may have more
        for label in labels:
            runs = data[label]
            strict, success, path = (_column(runs, seeds, key) for key in ("strict", "success", "camera_distance"))
            med, lo, hi = quantile_ci(path, 0.5)
            if label == "round-robin":
                tests = ""
            else:
                rs, ru, rp = (_column(rr, seeds, key) for key in ("strict", "success", "camera_distance"))
                tests = f"{mcnemar(strict, rs):.2g} / {mcnemar(success, ru):.2g} / {wilcoxon(path, rp).pvalue:.2g}"
            _, st, sl, sh = _rate(strict)
            _, su, ul, uh = _rate(success)
            lines.append(
                f"| {name} | {label} | {st:.3f} [{sl:.3f}, {sh:.3f}] | "
                f"{su:.3f} [{ul:.3f}, {uh:.3f}] | {med:.1f} [{lo:.1f}, {hi:.1f}] | "
                f"{_column(runs, seeds, 'search_phases').mean():.2f} | {tests} |"
            )
    return "\n".join(lines)


def _pooled(root: Path, name: str, folders: list[str]) -> dict[int, dict[str, Any]]:
    runs: dict[int, dict[str, Any]] = {}
    for folder in folders:
        if (root / folder).is_dir():
            runs |= _rows(root / folder).get("lookahead + search", {})
    return runs


def pooled(root: Path, scenarios: list[str]) -> str:
    lines = [
        "| scenario | estimator | strict [95 % CI] | success [95 % CI] | camera path median (m) vs "
        "round-robin (Wilcoxon p) | round-robin strict (McNemar p) | searches/run |",
        "|" + "---|" * 7,
    ]
    for estimator, folders in (("paper", ["{}-mpc", "{}-las"]), ("kalman", ["{}-kalman"])):
        for name in scenarios:
            runs = _pooled(root, name, [f.format(name) for f in folders])
            rr = _rows(root / f"{name}-rr")["round-robin"]
            seeds = sorted(set(runs) & set(rr))
            if not seeds:
                continue
            n = len(seeds)
            strict, success, path = (_column(runs, seeds, key) for key in ("strict", "success", "camera_distance"))
            rs, rp = _column(rr, seeds, "strict"), _column(rr, seeds, "camera_distance")
            ks, st, sl, sh = _rate(strict)
            ku, su, ul, uh = _rate(success)
            lines.append(
                f"| {name} | {estimator} | {ks}/{n} = {st:.3f} [{sl:.3f}, {sh:.3f}] | "
                f"{ku}/{n} = {su:.3f} [{ul:.3f}, {uh:.3f}] | "
                f"{np.median(path):.1f} vs {np.median(rp):.1f} (p = {wilcoxon(path, rp).pvalue:.2g}) | "
                f"{int(rs.sum())}/{n} (p = {mcnemar(strict, rs):.2g}) | "
                f"{_column(runs, seeds, 'search_phases').mean():.2f} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    if sys.argv[1] == "--pooled":
        print(pooled(Path(sys.argv[2]), sys.argv[3:]))
    else:
        print(table(Path(sys.argv[1]), sys.argv[2:]))
