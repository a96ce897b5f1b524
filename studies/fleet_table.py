"""The tables of docs/results/fleets.md from the rows of studies/fleet_study.py.

    python studies/fleet_table.py eval.jsonl

Per fleet scenario and assignment: strict, held and success with Wilson 95 % intervals, the median path per
camera, the closest approach (median and least); the look-ahead paired against every other assignment on the
same seeds (McNemar's exact test on strict); on ``two-uavs`` against one camera on ``crowd`` (look-ahead +
search, the same robots and seeds): strict paired, and each camera's median path against the single camera's.
"""

from __future__ import annotations

import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from scipy.stats import binomtest

from vsmpc.stats import wilson


def _pct(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k}/{n} = {100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def mcnemar(a: dict[int, bool], b: dict[int, bool]) -> tuple[int, int, float]:
    """(runs strict in a only, in b only, exact two-sided p) over the seeds both ran."""
    seeds = sorted(set(a) & set(b))
    only_a = sum(1 for s in seeds if a[s] and not b[s])
    only_b = sum(1 for s in seeds if b[s] and not a[s])
    n = only_a + only_b
    p = 1.0 if n == 0 else float(binomtest(only_a, n, 0.5).pvalue)
    return only_a, only_b, p


def main() -> None:
    rows = [json.loads(line) for line in Path(sys.argv[1]).read_text().splitlines() if line.strip()]
    by: dict[tuple[str, str], dict[int, dict[str, Any]]] = defaultdict(dict)
    for r in rows:
        by[(r["scenario"], r["assignment"])][r["seed"]] = r
    seeds = sorted({r["seed"] for r in rows})
    print(f"seeds {seeds[0]}-{seeds[-1]} ({len(seeds)})\n")
    for scenario in ("two-uavs", "corridor", "fleet"):
        cells = {a: by[(scenario, a)] for s, a in by if s == scenario}
        if not cells:
            continue
        print(f"### {scenario}\n")
        head = "| assignment | strict | held | success | median path per camera [m] "
        print(head + "| closest approach [m] median / least |")
        print("|---|---|---|---|---|---|")
        for a in ("lookahead", "paper", "round-robin", "greedy"):
            c = cells.get(a)
            if not c:
                continue
            n = len(c)
            paths = [
                statistics.median(r["camera_distance"][i] for r in c.values())
                for i in range(len(next(iter(c.values()))["camera_distance"]))
            ]
            ca = [r["closest_approach"] for r in c.values()]
            print(
                f"| {a} | {_pct(sum(r['strict'] for r in c.values()), n)} "
                f"| {_pct(sum(r['held'] for r in c.values()), n)} "
                f"| {_pct(sum(r['success'] for r in c.values()), n)} | {', '.join(f'{p:.1f}' for p in paths)} "
                f"| {statistics.median(ca):.3f} / {min(ca):.4f} |"
            )
        look = {s: r["strict"] for s, r in cells.get("lookahead", {}).items()}
        print("\npaired on strict (McNemar, exact): look-ahead against")
        for a in ("paper", "round-robin", "greedy"):
            if a in cells:
                la, lb, p = mcnemar(look, {s: r["strict"] for s, r in cells[a].items()})
                print(f"- {a}: strict in look-ahead only {la}, in {a} only {lb}, p = {p:.3g}")
        if scenario == "two-uavs" and ("crowd", "single-lookahead") in by:
            single = by[("crowd", "single-lookahead")]
            la, lb, p = mcnemar(look, {s: r["strict"] for s, r in single.items()})
            n = len(single)
            med1 = statistics.median(r["camera_distance"][0] for r in single.values())
            print(
                "- one camera on crowd (look-ahead + search, same robots and seeds): strict "
                f"{_pct(sum(r['strict'] for r in single.values()), n)}; "
                f"two-uavs only {la}, crowd only {lb}, p = {p:.3g}; median path of the one camera {med1:.1f} m"
            )
        print()


if __name__ == "__main__":
    main()
