"""Issue 26's check of the look-ahead + search on every packaged scenario: paired against rule (20) and the
round-robin controller on the same seeds, with the truth-based ``held`` beside each estimator's ``strict``.

Usage: per scenario, three sweeps on the same seeds (docs/results/scheduling.md: seeds 50000–50999)::

    vsmpc sweep SCENARIO --seeds 50000:51000 --selection paper --search off --out DIR/SCENARIO-r20
    vsmpc sweep SCENARIO --seeds 50000:51000 --selection lookahead --search on --out DIR/SCENARIO-las
    vsmpc sweep SCENARIO --seeds 50000:51000 --controller round-robin --out DIR/SCENARIO-rr

then ``python studies/recheck_scheduling.py DIR SCENARIO...``. Per scenario and policy: strict, held and
success as counts with 95 % Wilson intervals, and McNemar's exact test of look-ahead + search against
each of the two others on strict (paired by seed); the schedulability verdict of ``vsmpc horizon``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
from compare_estimators import mcnemar

from vsmpc.stats import wilson
from vsmpc.sweep import load_rows

POLICIES = (("r20", "rule (20)"), ("las", "look-ahead + search"), ("rr", "round-robin controller"))


def runs(folder: Path) -> dict[int, dict[str, Any]]:
    return {int(r["seed"]): r["metrics"] for r in load_rows(folder, repair=False) if r["status"] == "ok"}


def rate(flags: np.ndarray) -> str:
    k, n = int(flags.sum()), flags.size
    lo, hi = wilson(k, n)
    return f"{k}/{n} [{lo:.3f}, {hi:.3f}]"


def verdict(name: str) -> str:
    try:
        import vsmpc
        from vsmpc.schedulability import check

        result = check(vsmpc.load(name))
    except Exception as exc:  # the test is optional in this table
        return f"({type(exc).__name__})"
    necessary = "holds" if result.necessary_holds else "fails"
    return f"necessary {necessary}, sufficient {'found' if result.sufficient_holds else 'not shown'}"


def table(root: Path, scenarios: list[str]) -> str:
    lines = [
        "| scenario | policy | strict [95 % CI] | held [95 % CI] | success [95 % CI] "
        "| McNemar p on strict: vs rule (20) / vs round-robin |",
        "|---|---|---|---|---|---|",
    ]
    for name in scenarios:
        data = {key: runs(root / f"{name}-{key}") for key, _ in POLICIES}
        seeds = sorted(set.intersection(*(set(d) for d in data.values())))
        col = {
            key: {m: np.array([bool(data[key][s].get(m)) for s in seeds]) for m in ("strict", "held", "success")}
            for key, _ in POLICIES
        }
        strict = {key: c["strict"] for key, c in col.items()}
        for key, label in POLICIES:
            p = ""
            if key == "las":
                p = f"{mcnemar(strict['las'], strict['r20']):.2g} / {mcnemar(strict['las'], strict['rr']):.2g}"
            c = col[key]
            lines.append(f"| {name} | {label} | {rate(c['strict'])} | {rate(c['held'])} | {rate(c['success'])} | {p} |")
    return "\n".join(lines)


if __name__ == "__main__":
    root, names = Path(sys.argv[1]), sys.argv[2:]
    print(table(root, names))
    for name in names:
        print(f"- {name}: {verdict(name)}")
